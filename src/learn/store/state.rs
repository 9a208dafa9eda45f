//! What a run has committed so far (`state.json`), how each trial is committed atomically, and
//! the random streams every draw of a run comes from.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::records::{trials_csv, Summary, TrialRecord};
use super::run_dir::RunDir;
use crate::data::Dataset;
use crate::ddm::Ddm;
use crate::learn::config::LearnConfig;
use crate::learn::episode::ControlledEpisode;
use crate::{Error, Result};

/// Layout version of a run folder; a resume refuses any other (2: the system's spec in
/// `config.toml`, scores under the system's measure).
const RUN_FORMAT_VERSION: u32 = 2;

const STATE_FILE: &str = "state.json";
pub const CONFIG_FILE: &str = "config.toml";
const DATASET_DIR: &str = "dataset";

/// The purposes random draws serve; each gets its own ChaCha stream per trial, so that a
/// resumed trial draws exactly what an uninterrupted one would.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Torques of the random trial and the ε of ε-greedy episodes.
    Explore = 1,
    /// Greedy test episodes (the controller's first, non-zero start).
    Test = 2,
    /// Orthogonal initialisation of fresh networks.
    Init = 3,
    /// Validation split and minibatch order.
    Train = 4,
    /// Where the system starts each data episode (for systems with random starts).
    Start = 5,
    /// Where the system starts each greedy test episode.
    TestStart = 6,
}

/// The generator for `stream` of `trial` (and its `index`-th episode), from the run's seed.
pub(crate) fn stream_rng(seed: u64, stream: Stream, trial: usize, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((trial as u64) << 32) | (index << 8) | stream as u64);
    rng
}

impl Stream {
    /// This stream's generator for `trial` and episode `index`, from `seed`.
    pub fn rng(self, seed: u64, trial: usize, index: u64) -> ChaCha8Rng {
        stream_rng(seed, self, trial, index)
    }
}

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
    pub(crate) fn load_or_start(run: &RunDir, config: &LearnConfig) -> Result<Self> {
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

    /// The run's saved configuration (`config.toml`), for resuming.
    pub fn saved_config(run: &RunDir) -> Result<LearnConfig> {
        let path = run.join(CONFIG_FILE);
        let config: LearnConfig = crate::config::read_toml(&path).map_err(|e| {
            if is_earlier_layout(&path) {
                Error::Corrupt {
                    path: path.clone(),
                    message: "written by an earlier p2t (a preset and [env] instead of \
                              [system]); this version cannot continue it"
                        .into(),
                }
            } else {
                e
            }
        })?;
        config.validate()?;
        Ok(config)
    }

    /// The generator for `stream` of `trial` from this run's seed.
    pub fn rng(&self, stream: Stream, trial: usize, index: u64) -> ChaCha8Rng {
        stream_rng(self.seed, stream, trial, index)
    }

    /// The dataset as committed, or `None` before the random trial was committed. Rows that a
    /// crashed trial appended after the last commit are dropped.
    pub(crate) fn load_dataset(&self, run: &RunDir) -> Result<Option<Dataset>> {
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
    pub(crate) fn load_model(&self, run: &RunDir) -> Result<Option<Ddm>> {
        if self.completed_trials == 0 {
            return Ok(None);
        }
        Ddm::load(&checkpoint_dir(run, self.completed_trials)).map(Some)
    }

    /// Commits the random trial's data.
    pub(crate) fn commit_random_trial(
        &mut self,
        run: &RunDir,
        data: &Dataset,
        started: Instant,
    ) -> Result<()> {
        save_dataset(run, data)?;
        self.dataset_rows = data.len();
        self.dataset_episodes = data.episode_starts().len();
        self.commit_state(run, started)
    }

    /// Commits a controlled trial: its checkpoint, its test episode, the grown dataset, then
    /// (the commit point) the state, then the derived tables.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn commit_trial(
        &mut self,
        run: &RunDir,
        config: &LearnConfig,
        data: &Dataset,
        ddm: &Ddm,
        test: &ControlledEpisode,
        record: TrialRecord,
        started: Instant,
    ) -> Result<()> {
        let trial = record.trial;
        save_checkpoint(run, ddm, trial)?;
        write_test_csv(run, config, test, trial)?;
        save_dataset(run, data)?;
        self.completed_trials = trial;
        self.dataset_rows = data.len();
        self.dataset_episodes = data.episode_starts().len();
        self.records.push(record);
        self.commit_state(run, started)?;
        remove_stale_checkpoints(run, trial)?;
        Ok(())
    }

    fn commit_state(&mut self, run: &RunDir, started: Instant) -> Result<()> {
        self.wall_seconds = self.session_base + started.elapsed().as_secs_f64();
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid(format!("cannot write the run state: {e}")))?;
        run.write(STATE_FILE, json.as_bytes())?;
        self.write_tables(run)
    }

    /// `trials.csv` and `summary.json`, derived from the records.
    pub(crate) fn write_tables(&self, run: &RunDir) -> Result<()> {
        let config = RunState::saved_config(run)?;
        let links = self
            .records
            .first()
            .map_or(0, |r| r.test_max_angle_deg.len());
        let csv = trials_csv(&self.records, &config.system.measure, links);
        run.write("trials.csv", csv.as_bytes())?;
        let summary = self.summary(&config);
        let json = serde_json::to_string_pretty(&summary)
            .map_err(|e| Error::invalid(format!("cannot write the summary: {e}")))?;
        run.write("summary.json", json.as_bytes())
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
fn checkpoint_dir(run: &RunDir, trial: usize) -> std::path::PathBuf {
    run.join(format!("checkpoints/trial-{trial}"))
}

/// Where a learned model is: a run folder (its latest checkpoint, with the run's
/// configuration: its system and NMPC settings) or a checkpoint folder itself
/// (`RUN/checkpoints/trial-K`, or `p2t train --out`).
#[derive(Debug, Clone)]
pub struct ModelSource {
    /// The checkpoint folder ([`Ddm::load`] reads it).
    pub checkpoint: PathBuf,
    /// The run's configuration, when `path` was a run folder.
    pub run_config: Option<LearnConfig>,
}

impl ModelSource {
    /// The model at `path`: a run folder (it holds `config.toml`) or a checkpoint folder.
    pub fn find(path: &Path) -> Result<Self> {
        if !path.is_dir() {
            return Err(Error::invalid(format!(
                "{}: no such folder",
                path.display()
            )));
        }
        let config = path.join(CONFIG_FILE);
        if !config.is_file() {
            return Ok(ModelSource {
                checkpoint: path.to_path_buf(),
                run_config: None,
            });
        }
        let run_config: LearnConfig = crate::config::read_toml(&config)?;
        Ok(ModelSource {
            checkpoint: latest_checkpoint(path)?,
            run_config: Some(run_config),
        })
    }
}

/// The checkpoint of the last completed trial of the run in `root` (the `trial-K` folder
/// with the largest K).
pub(crate) fn latest_checkpoint(root: &Path) -> Result<PathBuf> {
    let dir = root.join("checkpoints");
    let none_yet = || {
        Error::invalid(format!(
            "{} has no checkpoint yet (no trial completed)",
            root.display()
        ))
    };
    let entries = match fs::read_dir(&dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(none_yet()),
        Err(e) => return Err(Error::io(&dir, e)),
    };
    let mut best: Option<(usize, PathBuf)> = None;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(&dir, e))?;
        let name = entry.file_name();
        let Some(k) = name
            .to_str()
            .and_then(|n| n.strip_prefix("trial-"))
            .and_then(|k| k.parse::<usize>().ok())
        else {
            continue;
        };
        if best.as_ref().is_none_or(|(b, _)| k > *b) {
            best = Some((k, entry.path()));
        }
    }
    best.map(|(_, p)| p).ok_or_else(none_yet)
}

/// Saves a checkpoint into a temporary folder and renames it into place, so a checkpoint
/// folder is always complete.
fn save_checkpoint(run: &RunDir, ddm: &Ddm, trial: usize) -> Result<()> {
    run.ensure_dir("checkpoints")?;
    let dir = checkpoint_dir(run, trial);
    let tmp = run.join(format!("checkpoints/trial-{trial}.tmp"));
    remove_dir_if_present(&tmp)?;
    remove_dir_if_present(&dir)?;
    ddm.save(&tmp)?;
    rename(&tmp, &dir)
}

/// Removes every checkpoint but the one of `keep`.
fn remove_stale_checkpoints(run: &RunDir, keep: usize) -> Result<()> {
    let dir = run.join("checkpoints");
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
fn save_dataset(run: &RunDir, data: &Dataset) -> Result<()> {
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

/// `tests/trial-<k>.csv`: the first greedy test episode, for p2t's arms in the `simulate`
/// CSV format, for other systems as `t, state…, u…, reward`.
fn write_test_csv(
    run: &RunDir,
    config: &LearnConfig,
    test: &ControlledEpisode,
    trial: usize,
) -> Result<()> {
    run.ensure_dir("tests")?;
    let system = &config.system;
    let csv = if system.is_preset() {
        test.trajectory(system.n_controls, system.dt).to_csv()
    } else {
        crate::data::episode_csv(&test.episode, system.n_controls, system.dt)
    };
    run.write(format!("tests/trial-{trial}.csv"), csv.as_bytes())
}

/// Whether the configuration file at `path` has the layout of format 1 (`preset` and `[env]`).
fn is_earlier_layout(path: &Path) -> bool {
    fs::read_to_string(path)
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("preset") && t.contains_key("env"))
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
