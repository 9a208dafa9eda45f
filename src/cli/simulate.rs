//! `p2t simulate`: a system under a given torque sequence.

use std::path::PathBuf;

use anyhow::{Context, Result};

use p2t::data::{parse_number_list, read_controls_csv, Trajectory};
use p2t::env::make_env;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Environment preset: pendulum, double-pendulum, pendulum-gravity, pendulum-swingup
    /// or cartpole-swingup.
    #[arg(long, default_value = "pendulum")]
    pub env: String,
    /// Initial state in radians and rad/s: `q1,w1` (one link), `q1,q2,w1,w2` (two links) or
    /// `q1,w1,x,v` (cart-pole: the pole's angle and rate, the cart's metres and m/s).
    #[arg(long, allow_hyphen_values = true)]
    pub init: Option<String>,
    /// Torques, one row per 0.2 s period and one column per joint (optional header line).
    #[arg(long)]
    pub controls: PathBuf,
    /// Output CSV: `t,q1,w1,u1`, `t,q1,q2,w1,w2,u1,u2` or `t,q1,w1,x,v,u1`, one row per period
    /// boundary.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let (_, config) = super::env_config(&args.env)?;
    let mut env = make_env(&config)?;
    let init = match &args.init {
        Some(text) => parse_number_list(text, "--init")?,
        None => config.rest_state(),
    };
    if init.len() != env.state_dim() {
        let form = match (config.links, &config.cart) {
            (_, Some(_)) => "q1,w1,x,v",
            (1, None) => "q1,w1",
            _ => "q1,q2,w1,w2",
        };
        anyhow::bail!(
            "--init: {} expects {} values ({form}), got {}",
            args.env,
            env.state_dim(),
            init.len()
        );
    }
    let controls = read_controls_csv(&args.controls, env.n_controls())?;
    let trajectory = Trajectory::simulate(env.as_mut(), &init, &controls)
        .with_context(|| format!("simulating {}", args.controls.display()))?;
    trajectory.write_csv(&args.out)?;
    eprintln!(
        "simulated {} periods ({:.1} s) of {} -> {}",
        trajectory.steps(),
        trajectory.steps() as f64 * config.dt,
        args.env,
        args.out.display()
    );
    Ok(())
}
