//! What a run has committed so far (`state.json`), and how each trial is committed
//! atomically in its folder, so that a run killed at any moment continues to the same numbers.

use std::fs;
use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::folder::{
    RunFolder, CHECKPOINTS_DIR, CONFIG_FILE, DATASET_DIR, STATE_FILE, TESTS_DIR, TRIALS_FILE,
};
use super::records::{trials_csv, Summary, TrialRecord};
use crate::data::Dataset;
use crate::ddm::Ddm;
use crate::settings::LearnConfig;
use crate::{Error, Result};

/// Layout version of a run folder; a resume refuses any other (2: the system's spec in
/// `config.toml`, scores under the system's measure).
const RUN_FORMAT_VERSION: u32 = 2;

/// A run's committed progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunState {
    pub format_version: u32,
    pub seed: u64,
    /// Controlled trials completed; 0 after the random trial.
    pub completed_trials: usize,
    /// Rows and episodes of the dataset as committed with the last trial.
    pub dataset_rows: usize,
    pub dataset_episodes: usize,
    /// Trainable parameters of the DDM.
    pub parameters: usize,
    /// One record per completed controlled trial.
    pub records: Vec<TrialRecord>,
    /// Wall time of the committed work, summed over resumed parts, seconds.
    pub wall_seconds: f64,
    #[serde(skip)]
    session_base: f64,
}

impl RunState {
    /// The committed state of `run`, or a new one (writing `config.toml`) for a fresh folder.
    pub(crate) fn load_or_start(run: &RunFolder, config: &LearnConfig) -> Result<Self> {
        let path = run.join(STATE_FILE);
        if path.is_file() {
            let text = fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
            let mut state: RunState = serde_json::from_str(&text).map_err(|e| Error::Corrupt {
                path: path.clone(),
                message: format!("not a run state: {e}"),
            })?;
            if state.format_version != RUN_FORMAT_VERSION {
                return Err(Error::Corrupt {
                    path,
                    message: format!(
                        "run format version {} is not the supported {RUN_FORMAT_VERSION}",
                        state.format_version
                    ),
                });
            }
            state.session_base = state.wall_seconds;
            return Ok(state);
        }
        run.write(CONFIG_FILE, crate::config::to_toml(config)?.as_bytes())?;
        Ok(RunState {
            format_version: RUN_FORMAT_VERSION,
            seed: config.seed,
            completed_trials: 0,
            dataset_rows: 0,
            dataset_episodes: 0,
            parameters: config.ddm.n_params(config.system.n_controls),
            records: Vec::new(),
            wall_seconds: 0.0,
            session_base: 0.0,
        })
    }

    /// The dataset as committed, or `None` before the random trial was committed. Rows that a
    /// crashed trial appended after the last commit are dropped.
    pub(crate) fn load_dataset(&self, run: &RunFolder) -> Result<Option<Dataset>> {
        if self.dataset_rows == 0 {
            return Ok(None);
        }
        let dir = run.join(DATASET_DIR);
        let old = run.join(format!("{DATASET_DIR}.old"));
        if !dir.is_dir() && old.is_dir() {
            rename(&old, &dir)?;
        }
        let data = first_episodes(&Dataset::load(&dir)?, self.dataset_episodes)?;
        if data.len() != self.dataset_rows {
            return Err(Error::Corrupt {
                path: dir,
                message: format!(
                    "holds {} frames in {} episodes, the run committed {}",
                    data.len(),
                    self.dataset_episodes,
                    self.dataset_rows
                ),
            });
        }
        Ok(Some(data))
    }

    /// The model of the last completed trial, if any.
    pub(crate) fn load_model(&self, run: &RunFolder) -> Result<Option<Ddm>> {
        if self.completed_trials == 0 {
            return Ok(None);
        }
        Ddm::load(&checkpoint_dir(run, self.completed_trials)).map(Some)
    }

    /// Commits the random trial's data.
    pub(crate) fn commit_random_trial(
        &mut self,
        run: &RunFolder,
        data: &Dataset,
        started: Instant,
    ) -> Result<()> {
        save_dataset(run, data)?;
        self.dataset_rows = data.len();
        self.dataset_episodes = data.episode_starts().len();
        self.commit_state(run, started)
    }

    /// Commits a controlled trial: its checkpoint, its test episode (`test_csv`, the CSV of
    /// `tests/trial-K.csv`), the grown dataset, then (the commit point) the state, then the
    /// derived tables.
    pub(crate) fn commit_trial(
        &mut self,
        run: &RunFolder,
        data: &Dataset,
        ddm: &Ddm,
        test_csv: &str,
        record: TrialRecord,
        started: Instant,
    ) -> Result<()> {
        let trial = record.trial;
        save_checkpoint(run, ddm, trial)?;
        run.ensure_dir(TESTS_DIR)?;
        run.write(
            format!("{TESTS_DIR}/trial-{trial}.csv"),
            test_csv.as_bytes(),
        )?;
        save_dataset(run, data)?;
        self.completed_trials = trial;
        self.dataset_rows = data.len();
        self.dataset_episodes = data.episode_starts().len();
        self.records.push(record);
        self.commit_state(run, started)?;
        remove_stale_checkpoints(run, trial)?;
        Ok(())
    }

    fn commit_state(&mut self, run: &RunFolder, started: Instant) -> Result<()> {
        self.wall_seconds = self.session_base + started.elapsed().as_secs_f64();
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid(format!("cannot write the run state: {e}")))?;
        run.write(STATE_FILE, json.as_bytes())?;
        self.write_tables(run)
    }

    /// `trials.csv` and `summary.json`, derived from the records.
    pub(crate) fn write_tables(&self, run: &RunFolder) -> Result<()> {
        let config = run.saved_config()?;
        let links = self
            .records
            .first()
            .map_or(0, |r| r.test_max_angle_deg.len());
        let csv = trials_csv(&self.records, &config.system.measure, links);
        run.write(TRIALS_FILE, csv.as_bytes())?;
        run.write_summary(&self.summary(&config))
    }

    /// The run's summary.
    pub fn summary(&self, config: &LearnConfig) -> Summary {
        Summary::from_records(
            &config.system.name,
            &config.system.measure,
            config.seed,
            self.parameters,
            config.frames_per_trial(),
            &self.records,
            self.wall_seconds,
        )
    }
}

/// The first `n` episodes of `data` (a crashed trial may have saved more than it committed).
fn first_episodes(data: &Dataset, n: usize) -> Result<Dataset> {
    if data.episode_starts().len() == n {
        return Ok(data.clone());
    }
    let mut out = data.empty_like();
    for rows in data.episodes().take(n) {
        out.push_episode(data.episode(rows))?;
    }
    Ok(out)
}

/// Folder of trial `trial`'s checkpoint.
fn checkpoint_dir(run: &RunFolder, trial: usize) -> std::path::PathBuf {
    run.join(format!("{CHECKPOINTS_DIR}/trial-{trial}"))
}

/// Saves a checkpoint into a temporary folder and renames it into place, so a checkpoint
/// folder is always complete.
fn save_checkpoint(run: &RunFolder, ddm: &Ddm, trial: usize) -> Result<()> {
    run.ensure_dir(CHECKPOINTS_DIR)?;
    let dir = checkpoint_dir(run, trial);
    let tmp = run.join(format!("{CHECKPOINTS_DIR}/trial-{trial}.tmp"));
    remove_dir_if_present(&tmp)?;
    remove_dir_if_present(&dir)?;
    ddm.save(&tmp)?;
    rename(&tmp, &dir)
}

/// Removes every checkpoint but the one of `keep`.
fn remove_stale_checkpoints(run: &RunFolder, keep: usize) -> Result<()> {
    let dir = run.join(CHECKPOINTS_DIR);
    let keep_name = format!("trial-{keep}");
    for entry in fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))? {
        let entry = entry.map_err(|e| Error::io(&dir, e))?;
        if entry.file_name() != keep_name.as_str() {
            remove_dir_if_present(&entry.path())?;
        }
    }
    Ok(())
}

/// Writes the dataset into `dataset.tmp/`, then swaps it in for `dataset/` with two renames; a
/// crash between them leaves `dataset.old/`, which loading restores.
fn save_dataset(run: &RunFolder, data: &Dataset) -> Result<()> {
    let dir = run.join(DATASET_DIR);
    let tmp = run.join(format!("{DATASET_DIR}.tmp"));
    let old = run.join(format!("{DATASET_DIR}.old"));
    remove_dir_if_present(&tmp)?;
    data.save(&tmp)?;
    remove_dir_if_present(&old)?;
    if dir.is_dir() {
        rename(&dir, &old)?;
    }
    rename(&tmp, &dir)?;
    remove_dir_if_present(&old)
}

fn rename(from: &Path, to: &Path) -> Result<()> {
    fs::rename(from, to).map_err(|e| Error::io(to, e))
}

fn remove_dir_if_present(path: &Path) -> Result<()> {
    match fs::remove_dir_all(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(path, e)),
        _ => Ok(()),
    }
}
