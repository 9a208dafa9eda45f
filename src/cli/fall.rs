//! `p2t fall`: the model rung of the ladder at the top. From a few angles off upright, at rest
//! and with no force (or a held push, `--force`), the true fall beside the one the model
//! predicts.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use p2t::ddm::{falls_from_the_top, mean_gap_deg, FallRow};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A learned model: a run folder of `p2t learn` (its latest checkpoint), a checkpoint
    /// folder (`RUN/checkpoints/trial-K`) or a model folder of `p2t train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Starting angles off upright, degrees (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 3.0, 6.0, 10.0])]
    pub offsets: Vec<f64>,
    /// Periods to follow each fall.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub periods: u32,
    /// A force (N, or N·m for a pendulum) held over every period instead of none: whether the
    /// model knows what a push does near the top, the lever the plan pulls (the true force is
    /// clamped to the system's limit).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub force: f64,
    /// Also write the rows as CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    if args
        .offsets
        .iter()
        .any(|d| !d.is_finite() || d.abs() > 180.0)
    {
        bail!("--offsets are degrees off upright, each within ±180");
    }
    let (_, ddm) = super::load_model(&args.model, "--model")?;
    let mut env = p2t::env::make(ddm.system())
        .context("the fall from the top needs a system p2t can simulate")?;
    let rows = falls_from_the_top(
        &ddm,
        env.as_mut(),
        &args.offsets,
        args.periods as usize,
        args.force,
    )?;
    print!("{}", markdown_table(&rows, ddm.system().dt, args.force));
    println!(
        "\nmean |predicted − true| {:.1}° (what the model sees of the true frames: {:.1}°) over \
         {} starts × {} periods",
        mean_gap_deg(&rows, |r| r.predicted_deg),
        mean_gap_deg(&rows, |r| r.seen_deg),
        args.offsets.len(),
        args.periods
    );
    if let Some(path) = &args.csv {
        std::fs::write(path, csv_rows(&rows))
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!("rows -> {}", path.display());
    }
    Ok(())
}

fn markdown_table(rows: &[FallRow], dt: f64, force: f64) -> String {
    let push = if force == 0.0 {
        "no force".to_string()
    } else {
        format!("a force of {force} held")
    };
    let mut out = format!(
        "Falls from the top at rest, {push} ({dt} s a period): degrees off upright, true, as \
         the model sees the true frame, as it predicts; feature distance to the goal, true and \
         predicted; prediction error in features.\n\n\
         | start | period | true ° | seen ° | predicted ° | true ‖z−goal‖ | predicted ‖ẑ−goal‖ | ‖ẑ−z‖ |\n\
         |---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "| {:.0}° | {} | {:.1} | {:.0} | {:.0} | {:.2} | {:.2} | {:.2} |",
            r.start_deg,
            r.period,
            r.true_deg,
            r.seen_deg,
            r.predicted_deg,
            r.true_goal_distance,
            r.predicted_goal_distance,
            r.feature_error
        );
    }
    out
}

fn csv_rows(rows: &[FallRow]) -> String {
    let mut out = String::from(
        "start_deg,period,true_deg,seen_deg,predicted_deg,true_goal_distance,predicted_goal_distance,feature_error\n",
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{},{},{:.3},{},{},{:.4},{:.4},{:.4}",
            r.start_deg,
            r.period,
            r.true_deg,
            r.seen_deg,
            r.predicted_deg,
            r.true_goal_distance,
            r.predicted_goal_distance,
            r.feature_error
        );
    }
    out
}
