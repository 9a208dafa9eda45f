//! `p2t evaluate`: a finished run's last model on a second, independent set of starts, so that
//! a reader sees how much of its last trial's score is the one test episode's luck.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use p2t::learn::{evaluate_model, tally};
use p2t::runs::{read_summary, ModelSource};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run folder of `p2t learn`: its last trial's model, with the run's system and settings.
    #[arg(long)]
    pub run: PathBuf,
    /// Evaluation episodes, each from its own start (the run's seed, streams no trial draws
    /// from): what the run's `evaluation_episodes` would have recorded for its last trial.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub episodes: u32,
    /// Override one NMPC setting for the evaluation, e.g. `--set nmpc.multi_start=true` (the
    /// keys of a run's config.toml, `nmpc.*`; repeatable): the same model and starts under
    /// another plan, which separates the planner from the model.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write one row per episode (`trial,episode,score,success`) here; default
    /// RUN/evaluation-trial-K.csv.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let source = ModelSource::find(&args.run).context("--run")?;
    let Some(mut config) = source.run_config else {
        bail!(
            "--run {}: a run folder of `p2t learn` (it holds config.toml), not a checkpoint: \
             the evaluation draws its starts from the run's seed",
            args.run.display()
        );
    };
    let summary = read_summary(&args.run)?
        .with_context(|| format!("{}: no trial completed yet", args.run.display()))?;
    let Some(last) = summary.trials.last() else {
        bail!("{}: no controlled trial completed yet", args.run.display());
    };
    config.nmpc = config.nmpc.with_overrides(&args.set)?;
    let (_, ddm) = super::load_model(&args.run, "--run")?;
    let mut env = p2t::env::make(&config.system).with_context(|| {
        format!(
            "system '{}': p2t evaluates the systems it can recreate (its presets); a system of \
             your own evaluates from Rust with p2t::learn::evaluate_model",
            config.system
        )
    })?;
    let episodes = args.episodes as usize;
    let evaluated = evaluate_model(&config, &ddm, env.as_mut(), last.trial, episodes, |i| {
        eprint!("\r  evaluation episode {i}/{episodes}");
        Ok(())
    })?;
    eprintln!();

    let mut csv = String::from("trial,episode,score,success\n");
    for e in &evaluated {
        let _ = writeln!(
            csv,
            "{},{},{:.4},{}",
            last.trial, e.episode, e.score, e.success
        );
    }
    let out = args.out.unwrap_or_else(|| {
        args.run
            .join(format!("evaluation-trial-{}.csv", last.trial))
    });
    std::fs::write(&out, csv).with_context(|| format!("writing {}", out.display()))?;

    let measure = &config.system.measure;
    let t = tally(&evaluated);
    let verdict = if last.success { "a success" } else { "a miss" };
    let planned = if args.set.is_empty() {
        String::new()
    } else {
        format!(" under {}", args.set.join(", "))
    };
    println!(
        "{}, seed {}, trial {}: its test episode scored {} {:.3} ({verdict}); {} of {} \
         evaluation episodes{planned} succeed, median {} {:.3} (rows in {})",
        config.system,
        config.seed,
        last.trial,
        measure.name(),
        last.score,
        t.successes,
        t.episodes,
        measure.name(),
        t.score_median,
        out.display()
    );
    Ok(())
}
