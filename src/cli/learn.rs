//! `p2t learn`: the adaptive loop from pixels, one seed or many.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use p2t::env::Preset;
use p2t::learn::learn;
use p2t::progress::{ProgressDisplay, RunProgress};
use p2t::runs::{
    default_run_dir, default_seeds_dir, on_workers, parse_seeds, seed_table, RunFolder, Summary,
};
use p2t::settings::{assemble, preset_named_in, LearnConfig, Request, SystemSource};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Environment preset: pendulum, double-pendulum, pendulum-gravity, pendulum-swingup
    /// or cartpole-swingup.
    #[arg(long)]
    pub env: Option<String>,
    /// Whose defaults: the preset's own (`preset`, the paper's settings and what was measured
    /// on that system since) or `general`, the one learner of every system of one's own and
    /// of Gymnasium's (docs/results.md, "The general learner").
    #[arg(long, default_value = "preset", value_parser = ["preset", "general"], conflicts_with = "resume")]
    pub learner: String,
    /// Seed of every random stream of the run.
    #[arg(long, conflicts_with = "seeds")]
    pub seed: Option<u64>,
    /// Several seeds, run in parallel on the available cores: `1..10` (inclusive) or `1,4,7`.
    #[arg(long)]
    pub seeds: Option<String>,
    /// Controlled trials after the random one (preset default: 10, or 7 for two links).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Run folder: a new or empty one, or one holding a run of these same arguments, which
    /// then continues (a larger --trials extends it). Default: runs/<env>-seed<N>-<time>/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A TOML file with any part of the run configuration (see a run's config.toml).
    #[arg(long, conflicts_with = "resume")]
    pub config: Option<PathBuf>,
    /// Override one configuration value, e.g. `--set train.max_steps=5000` or, for the
    /// system's physics, `--set system.params.friction=[0.1]` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with = "resume")]
    pub overrides: Vec<String>,
    /// Continue the run in this folder after its last completed trial (with --trials, up to
    /// that many trials).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["env", "seed", "seeds", "out"])]
    pub resume: Option<PathBuf>,
    /// Check the arguments and print the configuration the run would have (its config.toml);
    /// write nothing.
    #[arg(long, conflicts_with_all = ["resume", "seeds"])]
    pub dry_run: bool,
}

pub fn run(args: Args) -> Result<()> {
    if let Some(dir) = &args.resume {
        return resume(dir, args.trials);
    }
    let config = resolve_config(&args)?;
    if args.dry_run {
        print!("{}", p2t::config::to_toml(&config)?);
        return Ok(());
    }
    let trials_given = args.trials.is_some();
    match &args.seeds {
        Some(text) => run_seeds(
            config,
            &parse_seeds(text)?,
            args.out.as_deref(),
            trials_given,
        ),
        None => {
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| default_run_dir(&config.system.name, config.seed));
            let mut env = p2t::env::make(&config.system)?;
            let opened = RunFolder::open_or_continue(&out, config, trials_given)?;
            let verb = if opened.continued {
                "continuing"
            } else {
                "learning"
            };
            eprintln!(
                "p2t learn: {verb} {} seed {} -> {}",
                opened.config.system,
                opened.config.seed,
                out.display()
            );
            learn_one(&opened.config, &opened.folder, env.as_mut())
        }
    }
}

/// One run in the foreground, with progress, then its table.
fn learn_one(config: &LearnConfig, run: &RunFolder, env: &mut dyn p2t::env::Env) -> Result<()> {
    let mut progress = RunProgress::new(format!("seed {}", config.seed), ProgressDisplay::auto());
    let summary = learn(config, run, env, &mut progress);
    drop(progress); // the bars leave the terminal before the table is printed
    let summary = summary.with_context(|| format!("run {}", run.root().display()))?;
    print_summary(&summary, run.root());
    Ok(())
}

/// The run's settings from the arguments, in the one precedence of every front end
/// ([`p2t::settings`]): the preset's defaults, then the config file, then `--set`, then
/// `--seed` and `--trials`.
fn resolve_config(args: &Args) -> Result<LearnConfig> {
    let preset: Preset = match (&args.env, &args.config) {
        (Some(name), _) => name.parse()?,
        (None, Some(path)) => preset_named_in(path)?.unwrap_or(Preset::Pendulum),
        (None, None) => Preset::Pendulum,
    };
    Ok(assemble(&Request {
        learner: Some(args.learner.parse()?),
        file: args.config.as_deref(),
        overrides: &args.overrides,
        seed: args.seed,
        trials: args.trials,
        ..Request::new(SystemSource::Preset(preset))
    })?)
}

fn resume(dir: &Path, trials: Option<usize>) -> Result<()> {
    let run = RunFolder::open(dir)?;
    let mut config = run.saved_config()?;
    if let Some(trials) = trials {
        config.trials = trials;
        config.validate()?;
    }
    let mut env =
        p2t::env::make(&config.system).with_context(|| format!("resuming {}", dir.display()))?;
    eprintln!("p2t learn: resuming {}", dir.display());
    learn_one(&config, &run, env.as_mut())
}

/// Runs each seed in its own sub-folder `seed-N`, as many at a time as there are cores, then
/// writes `aggregate.json` and `learning_curves.png` in the parent folder. A seed whose folder
/// holds its run already continues it (the rule of [`p2t::runs`]).
fn run_seeds(
    config: LearnConfig,
    seeds: &[u64],
    out: Option<&Path>,
    trials_given: bool,
) -> Result<()> {
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| default_seeds_dir(&config.system.name, seeds));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(seeds.len());
    // Each seed makes its own system; making one now refuses a system p2t cannot recreate
    // before any folder is written.
    p2t::env::make(&config.system)?;
    eprintln!(
        "p2t learn: {} seeds {:?} on {workers} core(s) -> {}",
        config.system,
        seeds,
        out.display()
    );
    let display = ProgressDisplay::auto();
    let results = on_workers(seeds, workers, |&seed| {
        let mut seed_config = config.clone();
        seed_config.seed = seed;
        // One core per seed: splitting each minibatch as well would only
        // oversubscribe the cores (results are identical either way).
        seed_config.train.parallel = workers == 1 && config.train.parallel;
        let result = RunFolder::open_or_continue(
            &out.join(format!("seed-{seed}")),
            seed_config,
            trials_given,
        )
        .and_then(|opened| {
            let mut env = p2t::env::make(&opened.config.system)?;
            learn(
                &opened.config,
                &opened.folder,
                env.as_mut(),
                &mut RunProgress::new(format!("seed {seed}"), display.clone()),
            )
        })
        .map_err(anyhow::Error::from);
        (seed, result)
    });
    let mut summaries = Vec::new();
    for (seed, result) in results {
        match result {
            Ok(summary) => summaries.push(summary),
            Err(e) => eprintln!("seed {seed} failed: {e}"),
        }
    }
    summaries.sort_by_key(|s| s.seed);
    if summaries.is_empty() {
        bail!("every seed failed");
    }
    p2t::learn::write_seeds_report(&out, &summaries, &[])?;
    print_seed_table(&summaries, &out);
    if summaries.len() < seeds.len() {
        bail!(
            "{} of {} seeds failed",
            seeds.len() - summaries.len(),
            seeds.len()
        );
    }
    Ok(())
}

fn print_summary(summary: &Summary, out: &Path) {
    println!(
        "{}; results in {}",
        p2t::runs::summary_table(summary),
        out.display()
    );
}

fn print_seed_table(summaries: &[Summary], out: &Path) {
    println!("{}", seed_table(summaries, &[]));
    println!("aggregate in {}", out.join("aggregate.json").display());
}
