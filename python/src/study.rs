//! Studies from Python: the plan of a study file, its folder, one preset run, and the report.
//! Which executor runs the runs (a process pool, Ray) is Python's business (`p2t.study`);
//! what a study is and what its report says are the core crate's.

use std::path::{Path, PathBuf};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use p2t::study::{
    prepare_folder, run_preset, run_status, saved_study, write_report, Base, RunStatus, Study,
};

use crate::errors::{to_py, ErrorSlot};
use crate::observer::PyObserver;

/// A JSON-serialisable value as a Python object.
fn to_python(py: Python<'_>, value: &serde_json::Value) -> PyResult<Py<PyAny>> {
    let json = serde_json::to_string(value)
        .map_err(|e| PyValueError::new_err(format!("cannot read the study: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (json,))?.unbind())
}

fn read_study(path: &Path) -> PyResult<(String, Study)> {
    Study::read_with_text(path).map_err(to_py)
}

/// A system as the plan gives it to Python.
fn base_json(base: &Base) -> serde_json::Value {
    match base {
        Base::Preset(preset) => serde_json::json!({"kind": "preset", "name": preset.name()}),
        Base::Gymnasium {
            id,
            frame_skip,
            success_at,
        } => serde_json::json!({
            "kind": "gymnasium", "id": id, "frame_skip": frame_skip, "success_at": success_at,
        }),
    }
}

/// The plan of the study file `path` in the folder `out`, checked, with nothing written: its
/// systems' names, settings and runs, each run with its system, folder, trials, state
/// (`new`, `partial`, `done`) and, for a preset, its configuration (`config.toml`'s text).
#[pyfunction]
pub fn study_plan(py: Python<'_>, path: PathBuf, out: PathBuf) -> PyResult<Py<PyAny>> {
    let (_, study) = read_study(&path)?;
    let mut runs = Vec::new();
    for run in study.runs(&out) {
        let setting = study.setting(&run.setting).map_err(to_py)?;
        let trials = study.run_trials(setting, run.seed).map_err(to_py)?;
        let status = match run_status(&run.dir, trials).map_err(to_py)? {
            RunStatus::New => "new",
            RunStatus::Partial { .. } => "partial",
            RunStatus::Done => "done",
        };
        // A preset run's configuration, as `p2t learn --dry-run` prints it; a Gymnasium
        // environment's is made in Python, where the environment is (`p2t.learn`).
        let config = match setting.base {
            Base::Preset(_) => Some(
                study
                    .preset_config(setting, run.seed)
                    .and_then(|c| p2t::config::to_toml(&c))
                    .map_err(to_py)?,
            ),
            Base::Gymnasium { .. } => None,
        };
        runs.push(serde_json::json!({
            "config": config,
            "setting": run.setting,
            "seed": run.seed,
            "dir": run.dir,
            "overrides": run.overrides,
            "trials": trials,
            "status": status,
            "base": base_json(&setting.base),
        }));
    }
    let plan = serde_json::json!({
        "description": study.file.description,
        "base_name": study.base_name(),
        "trials": study.file.trials,
        "seeds": study.seeds,
        "settings": study.settings,
        "runs": runs,
    });
    to_python(py, &plan)
}

/// Makes (or reopens) the study folder `out` for the study file `path`; refuses a folder
/// that holds another study or anything else.
#[pyfunction]
pub fn study_prepare(path: PathBuf, out: PathBuf) -> PyResult<()> {
    let (text, study) = read_study(&path)?;
    prepare_folder(&text, &study, &out).map_err(to_py)
}

/// Runs (or continues) the run of `setting` and `seed` of the preset study kept in `out`,
/// with the interpreter released; returns its summary. What a local worker or a Ray task
/// runs: the study folder is all it needs.
#[pyfunction]
#[pyo3(signature = (out, setting, seed, *, quiet=true))]
pub fn study_run_preset(
    py: Python<'_>,
    out: PathBuf,
    setting: String,
    seed: u64,
    quiet: bool,
) -> PyResult<Py<PyAny>> {
    let study = saved_study(&out).map_err(to_py)?;
    let run = study
        .runs(&out)
        .into_iter()
        .find(|r| r.setting == setting && r.seed == seed)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "the study in {} has no run of setting '{setting}' seed {seed}",
                out.display()
            ))
        })?;
    let errors = ErrorSlot::default();
    let label = format!("{setting} seed {seed}");
    let mut observer = PyObserver::new(label, quiet, errors.clone())?;
    let summary = py.detach(|| run_preset(&study, &run, &mut observer));
    drop(observer);
    let summary = errors.finish(&format!("run {}", run.dir.display()), summary)?;
    let value = serde_json::to_value(&summary)
        .map_err(|e| PyValueError::new_err(format!("cannot read the summary: {e}")))?;
    to_python(py, &value)
}

/// Writes the report of the study kept in `out` (`study.csv`, `summary.md`, `study.png`) from
/// its run folders, and returns `summary.md`.
#[pyfunction]
pub fn study_report(py: Python<'_>, out: PathBuf) -> PyResult<String> {
    let study = saved_study(&out).map_err(to_py)?;
    let report = py.detach(|| write_report(&study, &out)).map_err(to_py)?;
    Ok(report.summary_md)
}
