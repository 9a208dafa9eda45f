//! `p2t collect`: random-torque episodes from rest, saved as a dataset folder (§3).

use std::path::PathBuf;

use anyhow::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use p2t::data::{collect_random_held, Dataset};
use p2t::env::make_env;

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
    let mut env = make_env(&config)?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut start = p2t::learn::Stream::Start.rng(args.seed, 0, 0);
    let mut dataset = Dataset::for_env(env.as_ref(), args.seed)?;
    dataset.extend(collect_random_held(
        env.as_mut(),
        args.episodes,
        args.steps,
        args.hold as usize,
        &mut rng,
        &mut start,
    )?)?;
    dataset.save(&args.out)?;
    eprintln!(
        "collected {} episodes, {} frames of {preset} -> {}",
        args.episodes,
        dataset.len(),
        args.out.display()
    );
    Ok(())
}
