//! Running a study's runs: the study folder, the state of each run folder in it, one preset
//! run, and the local executor (as many runs at a time as there are cores).

use std::path::Path;
use std::time::Instant;

use super::spec::{PlannedRun, Study, STUDY_FILE};
use crate::learn::{learn, Observer};
use crate::runs::{on_workers, read_summary, RunFolder, Summary};
use crate::{Error, Result};

/// Where a run of the study stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// No run folder yet.
    New,
    /// Started; `completed` controlled trials of `trials` are committed.
    Partial { completed: usize },
    /// Every trial is done: the study skips it.
    Done,
}

/// The state of the run folder `dir` of a run of `trials` controlled trials.
pub fn run_status(dir: &Path, trials: usize) -> Result<RunStatus> {
    if !RunFolder::holds_run(dir) {
        return Ok(RunStatus::New);
    }
    let completed = read_summary(dir)?.map_or(0, |s| s.trials.len());
    Ok(if completed >= trials {
        RunStatus::Done
    } else {
        RunStatus::Partial { completed }
    })
}

/// Makes (or reopens) the study folder `out`: a new or empty folder gets a copy of the study
/// file; a folder holding this same study is continued; one holding another study, or
/// anything else, is refused.
pub fn prepare_folder(study_text: &str, study: &Study, out: &Path) -> Result<()> {
    let saved = out.join(STUDY_FILE);
    if saved.is_file() {
        let text = std::fs::read_to_string(&saved).map_err(|e| Error::io(&saved, e))?;
        let earlier = Study::parse(&text).map_err(|e| Error::Corrupt {
            path: saved.clone(),
            message: e.to_string(),
        })?;
        if earlier.file != study.file {
            return Err(Error::invalid(format!(
                "{} holds another study (its {STUDY_FILE} differs from this one): choose a new \
                 --out, or run that study's own file",
                out.display()
            )));
        }
        return Ok(());
    }
    RunFolder::create(out)
        .map_err(|_| {
            Error::invalid(format!(
                "{} is not empty and holds no study: choose a new --out",
                out.display()
            ))
        })?
        .write(STUDY_FILE, study_text.as_bytes())
}

/// The study kept in a study folder.
pub fn saved_study(out: &Path) -> Result<Study> {
    let path = out.join(STUDY_FILE);
    if !path.is_file() {
        return Err(Error::invalid(format!(
            "{} holds no study (no {STUDY_FILE})",
            out.display()
        )));
    }
    Study::read(&path)
}

/// Runs (or continues) one run of a preset study in its folder, as `p2t learn` would: a new
/// folder is created, a started one continues after its last committed trial. A folder
/// holding a run of another configuration is refused.
pub fn run_preset(study: &Study, run: &PlannedRun, observer: &mut dyn Observer) -> Result<Summary> {
    let setting = study.setting(&run.setting)?;
    let config = study.preset_config(setting, run.seed)?;
    let opened = RunFolder::open_or_continue(&run.dir, config, true)
        .map_err(|e| Error::invalid(format!("setting '{}' seed {}: {e}", run.setting, run.seed)))?;
    let mut env = crate::env::make(&opened.config.system)?;
    learn(&opened.config, &opened.folder, env.as_mut(), observer)
}

/// What the local executor did: the runs it skipped as done, and the failures.
#[derive(Debug, Default)]
pub struct LocalOutcome {
    pub skipped: usize,
    pub ran: usize,
    pub failures: Vec<(PlannedRun, String)>,
}

/// Runs every unfinished run of a preset study, `workers` at a time, each on its own thread
/// (the training's parallel parts share one pool, so results are the same as alone).
/// `observer_for` makes each run's progress display; `finished` hears of each run that ends.
pub fn run_local(
    study: &Study,
    out: &Path,
    workers: usize,
    observer_for: &(dyn Fn(&PlannedRun) -> Box<dyn Observer> + Sync),
    finished: &(dyn Fn(&PlannedRun, &Result<Summary>, f64) + Sync),
) -> Result<LocalOutcome> {
    let mut pending = Vec::new();
    let mut skipped = 0;
    for run in study.runs(out) {
        let trials = study.run_trials(study.setting(&run.setting)?, run.seed)?;
        match run_status(&run.dir, trials)? {
            RunStatus::Done => skipped += 1,
            _ => pending.push(run),
        }
    }
    let workers = workers.clamp(1, pending.len().max(1));
    let results = on_workers(&pending, workers, |run| {
        let mut observer = observer_for(run);
        let started = Instant::now();
        let result = run_preset(study, run, observer.as_mut());
        drop(observer);
        finished(run, &result, started.elapsed().as_secs_f64());
        result.err().map(|e| (run.clone(), e.to_string()))
    });
    Ok(LocalOutcome {
        skipped,
        ran: pending.len(),
        failures: results.into_iter().flatten().collect(),
    })
}

#[cfg(test)]
mod tests {
    /// A report's numbers are the runs' own: a score read back from `summary.json` is the
    /// one written, to the last bit (serde_json's `float_roundtrip`; without it this score
    /// came back 1 ulp off).
    #[test]
    fn scores_read_back_from_a_summary_are_the_ones_written() {
        for score in [-1388.3167751259123_f64, 0.1 + 0.2, 1e-300, 735.4] {
            let text = serde_json::to_string(&score).unwrap();
            assert_eq!(
                serde_json::from_str::<f64>(&text).unwrap().to_bits(),
                score.to_bits()
            );
        }
    }
}
