//! `p2t control`: run the NMPC controller on a system and record the episode.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::control::{oracle_episode, NmpcConfig};
use crate::env::Renderer;
use crate::report::{write_gif, GifFrame};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Environment preset: pendulum, double-pendulum or pendulum-gravity.
    #[arg(long, default_value = "pendulum")]
    pub env: String,
    /// Control with the true dynamics instead of a learned model (the oracle check).
    #[arg(long)]
    pub oracle: bool,
    /// Output CSV (`t,q1,w1,u1` or `t,q1,q2,w1,w2,u1,u2`); the animation goes beside it as
    /// `.gif`.
    #[arg(long)]
    pub out: PathBuf,
    /// Control periods to run, from rest.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub steps: u32,
    /// Seed of the first initial torque sequence.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Enlarge the animation this many times.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=32))]
    pub scale: u32,
}

pub fn run(args: Args) -> Result<()> {
    let (preset, config) = super::env_config(&args.env)?;
    if !args.oracle {
        bail!(
            "control needs a model: a learned one (--model DIR, written by `p2t learn`) is not \
             available in this version; pass --oracle to control {preset} with its true dynamics"
        );
    }
    let nmpc = NmpcConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let episode = oracle_episode(&config, &nmpc, args.steps as usize, &mut rng)
        .with_context(|| format!("oracle NMPC on {preset}"))?;
    episode.trajectory.write_csv(&args.out)?;
    let gif_path = args.out.with_extension("gif");
    let renderer = Renderer::new(&config);
    let frames: Vec<Vec<f32>> = (0..episode.trajectory.states.len())
        .map(|i| renderer.render(&episode.trajectory.absolute_angles(i)))
        .collect();
    let side = config.image_side;
    let gif_frames: Vec<GifFrame> = frames
        .iter()
        .map(|pixels| GifFrame {
            pixels,
            width: side,
            height: side,
        })
        .collect();
    write_gif(&gif_path, &gif_frames, config.dt, args.scale as usize)?;
    let mut iterations: Vec<usize> = episode.solves.iter().map(|s| s.iterations).collect();
    iterations.sort_unstable();
    let mut seconds: Vec<f64> = episode
        .solves
        .iter()
        .map(|s| s.elapsed.as_secs_f64())
        .collect();
    seconds.sort_by(f64::total_cmp);
    let median = |n: usize| n / 2;
    eprintln!(
        "{preset}: oracle NMPC (K = {}, λ = {}), {} steps from rest; median solve {} \
         iteration(s), {:.2} ms",
        nmpc.horizon,
        nmpc.lambda,
        args.steps,
        iterations
            .get(median(iterations.len()))
            .copied()
            .unwrap_or(0),
        seconds.get(median(seconds.len())).copied().unwrap_or(0.0) * 1e3,
    );
    println!(
        "final error {:.2}° (mean of the last {} steps) -> {}, {}",
        episode.final_error_deg(),
        episode.errors_deg.len().min(10),
        args.out.display(),
        gif_path.display()
    );
    Ok(())
}
