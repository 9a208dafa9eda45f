//! `p2t latent`: the learned feature space along a full turn (paper Fig. 4).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use p2t::ddm::{latent_sweep, principal_plane, winding_number, Ddm};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Model folder written by `p2t train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Environment preset whose camera renders the frames; by default the model's.
    #[arg(long)]
    pub env: Option<String>,
    /// Frames per full turn.
    #[arg(long, default_value_t = 72)]
    pub points: usize,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let ddm = Ddm::load(&args.model)?;
    if args.points < 3 {
        bail!("--points must be at least 3");
    }
    let env = match &args.env {
        Some(name) => p2t::env::make_env(&super::env_config(name)?.1)?,
        None => p2t::env::make(ddm.system())
            .context("pass --env for a preset whose camera renders the turn")?,
    };
    let links = env.n_links();
    if links == 0 {
        bail!("system '{}' has no link angles to turn", env.spec().name);
    }
    let sweeps = (0..links)
        .map(|link| latent_sweep(&ddm, env.as_ref(), link, args.points))
        .collect::<p2t::Result<Vec<_>>>()?;
    p2t::report::write_latent_figure(&args.out, &sweeps, links)?;
    let plane = if ddm.z_dim() > 2 {
        " in its principal plane"
    } else {
        ""
    };
    for s in &sweeps {
        eprintln!(
            "link {}: the feature curve winds {:.2} times around its centre{plane}",
            s.link + 1,
            winding_number(&principal_plane(&s.z))
        );
    }
    eprintln!("latent figure -> {}", args.out.display());
    Ok(())
}
