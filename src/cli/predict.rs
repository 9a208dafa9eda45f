//! `p2t predict`: open-loop predicted frames under the recorded torques against the true ones
//! (paper Fig. 3).

use std::path::PathBuf;

use anyhow::{bail, Result};

use p2t::data::Dataset;
use p2t::ddm::Ddm;
use p2t::report::{most_motion, write_dataset_prediction};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Model folder written by `p2t train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Dataset folder to take frames and torques from.
    #[arg(long)]
    pub data: PathBuf,
    /// Number of steps to predict.
    #[arg(long, default_value_t = 8)]
    pub steps: usize,
    /// Row of the dataset to predict from (x_t); by default the row whose next frames move most.
    #[arg(long)]
    pub start: Option<usize>,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let ddm = Ddm::load(&args.model)?;
    let data = Dataset::load(&args.data)?;
    if data.frame_len() != ddm.pca().input_dim() || data.n_controls() != ddm.n_controls() {
        bail!(
            "{} holds {}-pixel frames with {} control(s); the model expects {} and {}",
            args.data.display(),
            data.frame_len(),
            data.n_controls(),
            ddm.pca().input_dim(),
            ddm.n_controls()
        );
    }
    if args.steps == 0 {
        bail!("--steps must be at least 1");
    }
    let valid = |t: usize| {
        data.episodes()
            .any(|rows| t > rows.start && t + args.steps < rows.end)
    };
    let start = match args.start {
        Some(t) if valid(t) => t,
        Some(t) => bail!(
            "--start {t}: needs a previous frame and {} following frames in the same episode",
            args.steps
        ),
        None => most_motion(&data, args.steps, &data.episodes().collect::<Vec<_>>()).ok_or_else(
            || anyhow::anyhow!("no episode has {} frames to predict", args.steps + 2),
        )?,
    };
    let title = format!(
        "{}-step open-loop prediction from row {start} of {}",
        args.steps,
        args.data.display()
    );
    write_dataset_prediction(&args.out, &ddm, &data, start, args.steps, title)?;
    eprintln!("prediction from row {start} -> {}", args.out.display());
    Ok(())
}
