//! `p2t study`: a grid of settings × seeds as one command, each run an ordinary run folder,
//! and one report over them.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};

use p2t::progress::{ProgressDisplay, RunProgress};
use p2t::runs::Summary;
use p2t::study::{
    prepare_folder, run_local, saved_study, write_report, Base, PlannedRun, Study, STUDY_FILE,
};

#[derive(Debug, clap::Args)]
#[command(after_help = "\
A study file names a base, the seeds and the settings (see studies/ for examples):

  description = \"Does the previous torque help the predictor?\"
  env = \"pendulum\"                # a preset; or gymnasium = \"Pendulum-v1\"
  seeds = \"1..5\"                  # or \"1,4,7\", or [1, 4, 7]
  trials = 3                      # controlled trials per run (default: the base's)
  set = [\"train.max_steps=3000\"]  # overrides of every run (optional)

  [[setting]]
  name = \"previous-torque\"        # runs in OUT/previous-torque/seed-N
  [[setting]]
  name = \"paper\"
  set = [\"ddm.previous_torque=false\"]

  [grid]                          # optional: every value crossed with every setting
  \"nmpc.horizon\" = [8, 15]

A setting may name its own system (an env or gymnasium key in its table), and
learner = \"general\" gives the presets the general learner instead of their own defaults;
studies/suite.toml runs the general learner over every system, each by its own measure.

Running the same command again skips finished runs and continues unfinished ones.
A Gymnasium environment, or --ray, runs through the Python package (python -m p2t study):
set P2T_PYTHON to the interpreter that has it (default python3).")]
pub struct Args {
    /// The study file (TOML).
    pub study: PathBuf,
    /// The study folder: one run folder per setting × seed, study.csv, summary.md, study.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Runs at a time on this machine (default: its cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Run each run as a task on the Ray cluster at ADDRESS (e.g. `auto` on a cluster node,
    /// or `HEAD_IP:6379`); OUT must be on storage every node shares.
    #[arg(long, value_name = "ADDRESS")]
    pub ray: Option<String>,
    /// Only write the report from the run folders already in OUT; run nothing.
    #[arg(long)]
    pub report_only: bool,
}

pub fn run(args: Args) -> Result<()> {
    let (text, study) = Study::read_with_text(&args.study)?;
    if args.workers == Some(0) {
        bail!("--workers must be at least 1");
    }
    if args.report_only {
        let saved = saved_study(&args.out)?;
        if saved.file != study.file {
            bail!(
                "{} holds another study (its {STUDY_FILE} differs from {})",
                args.out.display(),
                args.study.display()
            );
        }
        return report(&saved, &args.out);
    }
    if args.ray.is_some() || study.needs_python() {
        return run_in_python(&args, &study);
    }
    prepare_folder(&text, &study, &args.out)?;
    let runs = study.runs(&args.out);
    let workers = args.workers.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(runs.len())
    });
    eprintln!(
        "p2t study: {} × {} of {} on {workers} core(s) -> {}",
        count(study.settings.len(), "setting"),
        count(study.seeds.len(), "seed"),
        study.base_name(),
        args.out.display()
    );
    let display = ProgressDisplay::auto();
    let total = runs.len();
    let count = std::sync::atomic::AtomicUsize::new(0);
    let outcome = run_local(
        &study,
        &args.out,
        workers,
        &|run: &PlannedRun| {
            Box::new(RunProgress::new(
                format!("{} seed {}", run.setting, run.seed),
                display.clone(),
            ))
        },
        &|run: &PlannedRun, result: &p2t::Result<Summary>, seconds: f64| {
            let n = count.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
            eprintln!("{}", finished_line(run, result, seconds, n, total));
        },
    )?;
    if outcome.skipped > 0 {
        eprintln!(
            "p2t study: {} of {total} runs were already finished and were skipped",
            outcome.skipped
        );
    }
    report(&study, &args.out)?;
    if !outcome.failures.is_empty() {
        for (run, error) in &outcome.failures {
            eprintln!("{} seed {} failed: {error}", run.setting, run.seed);
        }
        bail!(
            "{} of {} runs failed; run the same command again to retry them",
            outcome.failures.len(),
            outcome.ran
        );
    }
    Ok(())
}

/// `n` things, in words: "1 seed", "5 seeds".
fn count(n: usize, thing: &str) -> String {
    format!("{n} {thing}{}", if n == 1 { "" } else { "s" })
}

/// One line per finished run, in the order they finish.
fn finished_line(
    run: &PlannedRun,
    result: &p2t::Result<Summary>,
    seconds: f64,
    n: usize,
    total: usize,
) -> String {
    let what = match result {
        Ok(s) => {
            let first = s.first_success_trial.map_or("no success".to_string(), |k| {
                format!("first success trial {k}")
            });
            let last = s.final_score.map_or(String::new(), |v| {
                format!(", final {} {v:.2}", s.measure.name())
            });
            format!("{first}{last}")
        }
        Err(e) => format!("failed: {e}"),
    };
    format!(
        "[{n}/{total}] {} seed {}: {what} ({seconds:.0} s)",
        run.setting, run.seed
    )
}

fn report(study: &Study, out: &Path) -> Result<()> {
    let report = write_report(study, out)?;
    println!("{}", report.summary_md);
    println!(
        "report in {} (study.csv, summary.md, study.png)",
        out.display()
    );
    Ok(())
}

/// A Gymnasium environment among its systems, or a Ray cluster: the Python package runs the study (the environment, or
/// Ray, lives there), with the same folder and the same report.
fn run_in_python(args: &Args, study: &Study) -> Result<()> {
    let python = std::env::var("P2T_PYTHON").unwrap_or_else(|_| "python3".to_string());
    let needs = if args.ray.is_some() {
        "p2t, ray"
    } else {
        "p2t"
    };
    let gymnasium: Vec<String> = study
        .bases()
        .into_iter()
        .filter(|b| b.is_gymnasium())
        .map(Base::name)
        .collect();
    let why = if gymnasium.is_empty() {
        "a study on Ray".to_string()
    } else {
        format!(
            "a study of the Gymnasium environment {}",
            gymnasium.join(", ")
        )
    };
    let found = Command::new(&python)
        .args(["-c", &format!("import {needs}")])
        .output();
    if !found.is_ok_and(|o| o.status.success()) {
        bail!(
            "{why} runs in Python, and {python} cannot import {needs}: install the package \
             (pip install ./python{}), or set P2T_PYTHON to an interpreter that has it",
            if args.ray.is_some() { " ray" } else { "" }
        );
    }
    let mut command = Command::new(&python);
    command.args(["-m", "p2t", "study"]).arg(&args.study);
    command.arg("--out").arg(&args.out);
    if let Some(address) = &args.ray {
        command.args(["--ray", address]);
    }
    if let Some(workers) = args.workers {
        command.args(["--workers", &workers.to_string()]);
    }
    let status = command
        .status()
        .with_context(|| format!("cannot start {python}"))?;
    if !status.success() {
        std::process::exit(status.code().unwrap_or(1));
    }
    Ok(())
}
