//! `p2t collect`: random-torque episodes from rest, saved as a dataset folder (§3).

use std::path::PathBuf;

use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use p2t::control::oracle_episode_exploring;
use p2t::data::{collect_random_held, record_episode, Dataset, Episode};
use p2t::env::{make_env, EnvConfig, Preset};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Environment preset: pendulum, double-pendulum, pendulum-gravity, pendulum-swingup
    /// or cartpole-swingup.
    #[arg(long, default_value = "pendulum")]
    pub env: String,
    /// Number of episodes, each starting at rest.
    #[arg(long, default_value_t = 5)]
    pub episodes: usize,
    /// Control periods per episode (each episode records steps + 1 frames).
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Seed of the random torques.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Hold each random torque for this many periods (1: a fresh draw every period).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub hold: u64,
    /// Record the oracle instead of random torques: the preset's NMPC on the true dynamics,
    /// each episode from its own first torque sequence (seed + episode). What a model trained
    /// on the data a controller needs would see.
    #[arg(long, conflicts_with = "hold")]
    pub oracle: bool,
    /// With --oracle: the fraction of steps that take a uniform random force instead of the
    /// plan, so that the data show what the force does near the goal too.
    #[arg(long, default_value_t = 0.0, requires = "oracle")]
    pub epsilon: f64,
    /// Output folder (frames.npy, controls.npy, rewards.npy, states.npy, angles.npy,
    /// episodes.npy, meta.json).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let (preset, config) = super::env_config(&args.env)?;
    if args.episodes == 0 || args.steps == 0 {
        anyhow::bail!("--episodes and --steps must be at least 1");
    }
    if !(0.0..=1.0).contains(&args.epsilon) {
        anyhow::bail!("--epsilon must be between 0 and 1, got {}", args.epsilon);
    }
    let mut env = make_env(&config)?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut start = p2t::learn::Stream::Start.rng(args.seed, 0, 0);
    let mut dataset = Dataset::for_env(env.as_ref(), args.seed)?;
    let episodes = if args.oracle {
        oracle_episodes(&args, preset, &config, env.as_mut(), &mut start)?
    } else {
        collect_random_held(
            env.as_mut(),
            args.episodes,
            args.steps,
            args.hold as usize,
            &mut rng,
            &mut start,
        )?
    };
    dataset.extend(episodes)?;
    dataset.save(&args.out)?;
    eprintln!(
        "collected {} {} episodes, {} frames of {preset} -> {}",
        args.episodes,
        if args.oracle { "oracle" } else { "random" },
        dataset.len(),
        args.out.display()
    );
    Ok(())
}

/// The oracle's episodes: each planned on the true dynamics from rest, then played again on
/// `env` under the same forces (the simulator is deterministic from rest), so that they are
/// recorded, frames and all, by the one recorder random episodes use.
fn oracle_episodes(
    args: &Args,
    preset: Preset,
    config: &EnvConfig,
    env: &mut dyn p2t::env::Env,
    start: &mut dyn rand::RngCore,
) -> Result<Vec<Episode>> {
    let nmpc = p2t::settings::oracle_nmpc(preset);
    (0..args.episodes)
        .map(|i| {
            let mut first = ChaCha8Rng::seed_from_u64(args.seed + i as u64);
            let planned =
                oracle_episode_exploring(config, &nmpc, args.epsilon, args.steps, &mut first)
                    .with_context(|| format!("oracle episode {i} of {preset}"))?;
            let forces = planned.trajectory.controls;
            let episode = record_episode(env, args.steps, start, |t, _| Ok(forces[t].clone()))?;
            let replayed = &episode.states[episode.states.len() - env.state_dim()..];
            let planned_end = &planned.trajectory.states[args.steps];
            anyhow::ensure!(
                replayed
                    .iter()
                    .zip(planned_end)
                    .all(|(a, b)| (a - b).abs() < 1e-9),
                "oracle episode {i} played again ended elsewhere ({replayed:?} against \
                 {planned_end:?}): {preset} does not start at rest"
            );
            Ok(episode)
        })
        .collect()
}
