//! `p2t curves`: the learning curves of finished runs, drawn from their `summary.json` files
//! alone, so that a page's figure is made from the small files a results folder keeps
//! (`scripts/results-tables` draws the pages' figures with it).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use p2t::runs::{read_summary, Summary};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run folders, or folders of seeds (`DIR/seed-N`, as `p2t learn --seeds` writes them and
    /// results/ keeps them); every seed is drawn on one chart.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// The figure to write (PNG).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let mut summaries = Vec::new();
    for dir in &args.runs {
        summaries.extend(summaries_in(dir)?);
    }
    p2t::learn::write_curves_figure(&args.out, &summaries)
        .with_context(|| format!("drawing {}", args.out.display()))?;
    eprintln!(
        "p2t curves: {} seed(s) -> {}",
        summaries.len(),
        args.out.display()
    );
    Ok(())
}

/// The summary of the run at `dir`, or of each of its `seed-N` folders in the order of N.
fn summaries_in(dir: &Path) -> Result<Vec<Summary>> {
    if let Some(summary) = read_summary(dir)? {
        return Ok(vec![summary]);
    }
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    let mut seeds: Vec<(u64, PathBuf)> = Vec::new();
    for entry in entries {
        let path = entry
            .with_context(|| format!("reading {}", dir.display()))?
            .path();
        let seed = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("seed-"))
            .and_then(|n| n.parse().ok());
        if let Some(seed) = seed {
            seeds.push((seed, path));
        }
    }
    seeds.sort();
    let mut summaries = Vec::new();
    for (_, path) in seeds {
        if let Some(summary) = read_summary(&path)? {
            summaries.push(summary);
        }
    }
    if summaries.is_empty() {
        bail!(
            "{}: neither a run folder (summary.json) nor a folder of seeds with one \
             (seed-N/summary.json)",
            dir.display()
        );
    }
    Ok(summaries)
}
