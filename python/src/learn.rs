//! `p2t.learn` on a Gymnasium environment: the configuration of a run, its folder (a new one,
//! or the same run continued), and the loop itself, with the interpreter released while Rust
//! works.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use p2t::env::Env;
use p2t::runs::{default_run_dir, summary_table, RunFolder};
use p2t::settings::{assemble, LearnConfig, Request, SystemSource};

use crate::errors::{to_py, to_py_in, ErrorSlot};
use crate::gym_env::{GymEnv, Target, View};
use crate::observer::{write_line, PyObserver};

/// Side of the learner's frames unless a configuration says otherwise (the pendulum's, §2.3).
const DEFAULT_SIDE: usize = 40;

/// Learns `env` from its frames: see the Python `p2t.learn` for the arguments. Returns the
/// run's summary (as `summary.json` holds it), its table and its folder (`out`, or the
/// default folder named after the system and the run's seed); with `dry_run`, checks every
/// argument, writes nothing and returns the configuration the run would have, as its
/// `config.toml` (how a study checks its settings before any run starts). `label` names the
/// run in progress lines (default `seed N`).
#[pyfunction]
#[pyo3(signature = (env, *, out, target, frame_skip, seed=None, trials=None, dt=None, success_at=None, frame_blur=0.0, overrides=Vec::new(), quiet=false, label=None, dry_run=false))]
#[allow(clippy::too_many_arguments)]
pub fn learn(
    py: Python<'_>,
    env: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
    target: &Bound<'_, PyAny>,
    frame_skip: usize,
    seed: Option<u64>,
    trials: Option<usize>,
    dt: Option<f64>,
    success_at: Option<f64>,
    frame_blur: f32,
    overrides: Vec<String>,
    quiet: bool,
    label: Option<String>,
    dry_run: bool,
) -> PyResult<Py<PyAny>> {
    let errors = ErrorSlot::default();
    let view = View {
        frame_skip,
        image_side: DEFAULT_SIDE,
        dt,
        decision_dt: None,
        success_at,
        frame_blur,
    };
    let mut gym = GymEnv::new(env, target_of(target), &view, errors.clone())?;
    let fresh = assemble(&Request {
        overrides: &overrides,
        seed,
        trials,
        ..Request::new(SystemSource::Episodic {
            spec: gym.spec().clone(),
            time_limit: gym.max_episode_steps(),
        })
    })
    .map_err(to_py)?;
    gym.set_view(&fresh.system)?;
    p2t::learn::check_what_steers(&fresh, &gym).map_err(to_py)?;
    if dry_run {
        let text = p2t::config::to_toml(&fresh).map_err(to_py)?;
        return Ok(text.into_pyobject(py)?.into_any().unbind());
    }
    let out = out.unwrap_or_else(|| default_run_dir(&fresh.system.name, fresh.seed));
    // Everything is checked: only now is the folder created or opened.
    let opened = RunFolder::open_or_continue(&out, fresh, trials.is_some()).map_err(to_py)?;
    let label = label.unwrap_or_else(|| format!("seed {}", opened.config.seed));
    let (summary, table) = run_loop(
        py,
        gym,
        &opened.folder,
        &opened.config,
        opened.continued,
        (quiet, label),
        errors,
    )?;
    Ok((summary, table, out).into_pyobject(py)?.into_any().unbind())
}

/// Continues the run in `out` on `env`, the environment it records, made again, with the
/// configuration it was started with (`trials` may raise its number of trials).
#[pyfunction]
#[pyo3(signature = (env, *, out, target, trials=None, quiet=false))]
pub fn resume(
    py: Python<'_>,
    env: &Bound<'_, PyAny>,
    out: PathBuf,
    target: &Bound<'_, PyAny>,
    trials: Option<usize>,
    quiet: bool,
) -> PyResult<(Py<PyAny>, String)> {
    let errors = ErrorSlot::default();
    let run = RunFolder::open(&out).map_err(to_py)?;
    let mut config = run
        .saved_config()
        .map_err(|e| to_py_in(&out.display().to_string(), e))?;
    if let Some(trials) = trials {
        config.trials = trials;
        config.validate().map_err(to_py)?;
    }
    let system = &config.system;
    let frame_skip = system.steps_per_decision;
    let view = View {
        frame_skip,
        image_side: system.image_side,
        dt: None,
        decision_dt: Some(system.dt),
        success_at: system.measure.threshold(),
        frame_blur: system.frame_blur,
    };
    let mut gym = GymEnv::new(env, target_of(target), &view, errors.clone())?;
    gym.set_view(system)?;
    let label = format!("seed {}", config.seed);
    run_loop(py, gym, &run, &config, true, (quiet, label), errors)
}

/// An image, or a function that makes one; `None` for no goal frame (the reward alone).
fn target_of<'py>(target: &Bound<'py, PyAny>) -> Option<Target<'py>> {
    if target.is_none() {
        None
    } else if target.is_callable() {
        Some(Target::Function(target.clone()))
    } else {
        Some(Target::Image(target.clone()))
    }
}

/// Runs the loop with the interpreter released (Rust works alone, and calls back into Python
/// for the environment and for Ctrl-C), and returns the summary and its table.
fn run_loop(
    py: Python<'_>,
    mut gym: GymEnv,
    run: &RunFolder,
    config: &LearnConfig,
    resumed: bool,
    (quiet, label): (bool, String),
    errors: ErrorSlot,
) -> PyResult<(Py<PyAny>, String)> {
    let out = run.root().display().to_string();
    let mut observer = PyObserver::new(label, quiet, errors.clone())?;
    if !quiet {
        let verb = if resumed { "continuing" } else { "learning" };
        write_line(
            &errors,
            &format!(
                "p2t: {verb} {} seed {} -> {out}",
                config.system, config.seed
            ),
        );
    }
    let result = py.detach(|| p2t::learn::learn(config, run, &mut gym, &mut observer));
    drop(observer);
    let summary = errors.finish(&format!("run {out}"), result)?;
    let json = serde_json::to_string(&summary)
        .map_err(|e| PyValueError::new_err(format!("cannot read the summary: {e}")))?;
    let summary_dict = py.import("json")?.call_method1("loads", (json,))?;
    Ok((summary_dict.unbind(), summary_table(&summary)))
}

/// The system a run folder records (its spec, as `config.toml`'s `[system]` holds it), or
/// `None` for a folder that holds no run: how a run is recreated to be continued.
#[pyfunction]
pub fn saved_system(py: Python<'_>, out: PathBuf) -> PyResult<Option<Py<PyAny>>> {
    if !RunFolder::holds_run(&out) {
        return Ok(None);
    }
    let config = RunFolder::open(&out)
        .and_then(|run| run.saved_config())
        .map_err(|e| to_py_in(&out.display().to_string(), e))?;
    let json = serde_json::to_string(&config.system)
        .map_err(|e| PyValueError::new_err(format!("cannot read the system: {e}")))?;
    Ok(Some(
        py.import("json")?.call_method1("loads", (json,))?.unbind(),
    ))
}

/// The summaries of finished run folders, in the order of their seeds.
fn read_summaries(runs: &[PathBuf]) -> PyResult<Vec<p2t::runs::Summary>> {
    let mut summaries = Vec::with_capacity(runs.len());
    for run in runs {
        let summary = p2t::runs::read_summary(run)
            .map_err(to_py)?
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "{} holds no finished run (no summary.json)",
                    run.display()
                ))
            })?;
        summaries.push(summary);
    }
    summaries.sort_by_key(|s| s.seed);
    Ok(summaries)
}

/// The table of several seeds' runs (`runs`, finished run folders), as `p2t learn --seeds`
/// prints it, with a column for the steps to each score of `also_at`.
#[pyfunction]
#[pyo3(signature = (runs, also_at=Vec::new()))]
pub fn seed_table(runs: Vec<PathBuf>, also_at: Vec<f64>) -> PyResult<String> {
    Ok(p2t::runs::seed_table(&read_summaries(&runs)?, &also_at))
}

/// Writes the multi-seed report of the runs in `runs` (each a finished run folder) into
/// `out`: `aggregate.json`, `learning_curves.png` and, for returns, `returns.png` against the
/// environment steps, with a dashed line at the success threshold and at each of `lines`.
/// Returns the aggregate (as `aggregate.json` holds it).
#[pyfunction]
#[pyo3(signature = (out, runs, lines=Vec::new()))]
pub fn write_seeds_report(
    py: Python<'_>,
    out: PathBuf,
    runs: Vec<PathBuf>,
    lines: Vec<f64>,
) -> PyResult<Py<PyAny>> {
    if runs.is_empty() {
        return Err(PyValueError::new_err("no runs to report on"));
    }
    let summaries = read_summaries(&runs)?;
    std::fs::create_dir_all(&out).map_err(|e| to_py(p2t::Error::io(&out, e)))?;
    let aggregate = py
        .detach(|| p2t::learn::write_seeds_report(&out, &summaries, &lines))
        .map_err(to_py)?;
    let json = serde_json::to_string(&aggregate)
        .map_err(|e| PyValueError::new_err(format!("cannot read the aggregate: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (json,))?.unbind())
}

/// `runs/<system>-seed<N>-<time>`, or with several `seeds` `runs/<system>-seeds<first>-<last>-<time>`:
/// where a run goes unless told, named as the command line names it.
#[pyfunction]
#[pyo3(signature = (system, seeds))]
pub fn default_out(system: &str, seeds: Vec<u64>) -> PyResult<PathBuf> {
    match seeds.as_slice() {
        [] => Err(PyValueError::new_err("no seeds to name a folder for")),
        [seed] => Ok(p2t::runs::default_run_dir(system, *seed)),
        many => Ok(p2t::runs::default_seeds_dir(system, many)),
    }
}

/// A seed list as a person writes it: `1..5` (inclusive), `1..=5` or `1,4,7`.
#[pyfunction]
pub fn parse_seeds(text: &str) -> PyResult<Vec<u64>> {
    p2t::runs::parse_seeds(text).map_err(to_py)
}
