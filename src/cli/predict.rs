//! `p2t predict`: open-loop predicted frames under the recorded torques against the true ones
//! (paper Fig. 3).

use std::path::PathBuf;

use anyhow::{bail, Result};

use crate::data::Dataset;
use crate::ddm::Ddm;
use crate::report::{write_prediction_strip, PredictionStrip};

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
        None => most_motion(&data, args.steps).ok_or_else(|| {
            anyhow::anyhow!("no episode has {} frames to predict", args.steps + 2)
        })?,
    };
    let controls: Vec<Vec<f64>> = (start..start + args.steps)
        .map(|i| data.control(i).to_vec())
        .collect();
    let predicted = ddm.rollout(data.frame(start - 1), data.frame(start), &controls);
    let strip = PredictionStrip {
        side: data.image_side(),
        inputs: [data.frame(start - 1), data.frame(start)],
        truth: (1..=args.steps).map(|k| data.frame(start + k)).collect(),
        predicted: predicted.iter().map(Vec::as_slice).collect(),
        title: format!(
            "{}-step open-loop prediction from row {start} of {}",
            args.steps,
            args.data.display()
        ),
    };
    write_prediction_strip(&args.out, &strip)?;
    eprintln!("prediction from row {start} -> {}", args.out.display());
    Ok(())
}

/// The start row whose following `steps` frames differ most from it (a start with motion).
fn most_motion(data: &Dataset, steps: usize) -> Option<usize> {
    let change = |t: usize| -> f64 {
        (1..=steps)
            .map(|k| {
                data.frame(t)
                    .iter()
                    .zip(data.frame(t + k))
                    .map(|(a, b)| ((a - b) as f64).powi(2))
                    .sum::<f64>()
            })
            .sum()
    };
    data.episodes()
        .flat_map(|rows| (rows.start + 1..rows.end.saturating_sub(steps)).collect::<Vec<_>>())
        .map(|t| (t, change(t)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(t, _)| t)
}
