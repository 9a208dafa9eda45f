//! A run's folder, the one place that knows its layout: every file name, making a folder or
//! opening one, the rule for continuing a run ([`RunFolder::open_or_continue`]), its saved
//! configuration, its summary, and where its model is. What a run commits in it, and how, is
//! [`super::state`]'s.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use super::records::Summary;
use crate::settings::{read_config, LearnConfig};
use crate::{Error, Result};

/// The run's configuration, every setting of it: what marks a folder as a run's.
pub const CONFIG_FILE: &str = "config.toml";
/// What the run has committed (`RunState`): the point a killed run continues from.
pub(crate) const STATE_FILE: &str = "state.json";
/// The run at a glance ([`Summary`]), rewritten at every commit.
pub const SUMMARY_FILE: &str = "summary.json";
/// One row per controlled trial ([`super::TrialRecord`]).
pub const TRIALS_FILE: &str = "trials.csv";
/// Every frame, torque and reward of the data episodes ([`crate::data::Dataset`]).
pub(crate) const DATASET_DIR: &str = "dataset";
/// The model of the last completed trial, `checkpoints/trial-K`.
pub(crate) const CHECKPOINTS_DIR: &str = "checkpoints";
/// Each trial's first greedy test episode, `tests/trial-K.csv`.
pub(crate) const TESTS_DIR: &str = "tests";

/// A run's folder on disk: written so that a crash loses at most the trial in progress.
#[derive(Debug, Clone)]
pub struct RunFolder {
    root: PathBuf,
}

/// A run's folder opened for [`crate::learn::learn`], with the configuration to run.
#[derive(Debug)]
pub struct OpenedRun {
    pub folder: RunFolder,
    /// The configuration to run: the one asked for, or the saved one it equals.
    pub config: LearnConfig,
    /// Whether the folder held the run already (it continues).
    pub continued: bool,
}

impl RunFolder {
    /// Creates `root` for a new run. A missing or empty folder is fine; a non-empty one is
    /// refused, never written into (continuing a run is [`RunFolder::open_or_continue`]).
    pub fn create(root: &Path) -> Result<Self> {
        if root.exists() {
            if !root.is_dir() {
                return Err(Error::invalid(format!(
                    "{} exists and is not a folder",
                    root.display()
                )));
            }
            let mut entries = fs::read_dir(root).map_err(|e| Error::io(root, e))?;
            if entries.next().is_some() {
                return Err(Error::invalid(format!(
                    "{} is not empty and holds no p2t run: choose a new folder",
                    root.display()
                )));
            }
        }
        fs::create_dir_all(root).map_err(|e| Error::io(root, e))?;
        Ok(RunFolder {
            root: root.to_path_buf(),
        })
    }

    /// Opens the folder of an earlier run (one that holds its `config.toml`).
    pub fn open(root: &Path) -> Result<Self> {
        if !root.is_dir() {
            return Err(Error::invalid(format!(
                "cannot resume {}: no such folder",
                root.display()
            )));
        }
        if !Self::holds_run(root) {
            return Err(Error::invalid(format!(
                "cannot resume {}: it holds no {CONFIG_FILE}, so it is not a p2t run folder",
                root.display()
            )));
        }
        Ok(RunFolder {
            root: root.to_path_buf(),
        })
    }

    /// Whether `dir` holds a run (started, perhaps not finished).
    pub fn holds_run(dir: &Path) -> bool {
        dir.join(CONFIG_FILE).is_file()
    }

    /// Opens `out` for the run of `config`: a new run in a missing or empty folder, or the run
    /// the folder holds, continued, where that run's configuration is `config`. Only the number
    /// of trials may differ: where `trials_given`, `config`'s number extends (or keeps) the run's;
    /// otherwise the run keeps its own. Splitting minibatches over two threads (`train.parallel`)
    /// changes speed, never results, so it follows `config`.
    pub fn open_or_continue(
        out: &Path,
        config: LearnConfig,
        trials_given: bool,
    ) -> Result<OpenedRun> {
        if !Self::holds_run(out) {
            return Ok(OpenedRun {
                folder: RunFolder::create(out)?,
                config,
                continued: false,
            });
        }
        let folder = RunFolder::open(out)?;
        let mut saved = folder.saved_config()?;
        let mut asked = config;
        // Speed only, never results: the caller's choice.
        saved.train.parallel = asked.train.parallel;
        if trials_given {
            saved.trials = asked.trials;
        } else {
            asked.trials = saved.trials;
        }
        let tree = |c: &LearnConfig| {
            toml::Value::try_from(c).map_err(|e| Error::invalid(format!("configuration: {e}")))
        };
        if let Some((key, there, here)) = first_difference(&tree(&saved)?, &tree(&asked)?, "") {
            return Err(Error::invalid(format!(
                "{} holds a run whose {key} is {there}, not {here}: give the arguments it was \
                 started with to continue it, or choose another folder",
                out.display()
            )));
        }
        Ok(OpenedRun {
            folder,
            config: saved,
            continued: true,
        })
    }

    /// The run's saved configuration (`config.toml`), for continuing it.
    pub fn saved_config(&self) -> Result<LearnConfig> {
        let path = self.join(CONFIG_FILE);
        let config = read_config(&path).map_err(|e| {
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

    /// Writes the run's summary.
    pub(crate) fn write_summary(&self, summary: &Summary) -> Result<()> {
        let json = serde_json::to_string_pretty(summary)
            .map_err(|e| Error::invalid(format!("cannot write the summary: {e}")))?;
        self.write(SUMMARY_FILE, json.as_bytes())
    }

    /// The folder itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// A path inside the folder.
    pub fn join(&self, relative: impl AsRef<Path>) -> PathBuf {
        self.root.join(relative)
    }

    /// Creates a sub-folder (and its parents) if missing.
    pub(crate) fn ensure_dir(&self, relative: impl AsRef<Path>) -> Result<PathBuf> {
        let path = self.join(relative);
        fs::create_dir_all(&path).map_err(|e| Error::io(&path, e))?;
        Ok(path)
    }

    /// Writes a file inside the folder atomically.
    pub fn write(&self, relative: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
        write_atomic(&self.join(relative), bytes)
    }
}

/// A run folder's `summary.json`, if it has one yet.
pub fn read_summary(dir: &Path) -> Result<Option<Summary>> {
    let path = dir.join(SUMMARY_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let text = fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::Corrupt {
            path,
            message: format!("not a run summary: {e}"),
        })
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
        if !RunFolder::holds_run(path) {
            return Ok(ModelSource {
                checkpoint: path.to_path_buf(),
                run_config: None,
            });
        }
        let run_config = read_config(&path.join(CONFIG_FILE))?;
        Ok(ModelSource {
            checkpoint: latest_checkpoint(path)?,
            run_config: Some(run_config),
        })
    }
}

/// The checkpoint of the last completed trial of the run in `root` (the `trial-K` folder
/// with the largest K).
pub(crate) fn latest_checkpoint(root: &Path) -> Result<PathBuf> {
    let dir = root.join(CHECKPOINTS_DIR);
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

/// Writes `bytes` to `path` so that readers see the old content or the new, never a part: the
/// data go to a temporary file beside it, are flushed to disk, and the file is renamed over
/// `path` (a rename within a folder is atomic on POSIX file systems).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let file_name = path
        .file_name()
        .ok_or_else(|| Error::invalid(format!("{} is not a file path", path.display())))?;
    let mut tmp_name = file_name.to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let mut file = fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    file.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    file.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(file);
    fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Whether the configuration file at `path` has the layout of format 1 (`preset` and `[env]`).
fn is_earlier_layout(path: &Path) -> bool {
    fs::read_to_string(path)
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("preset") && t.contains_key("env"))
}

/// The first dotted key whose values differ between two TOML trees, with both values.
fn first_difference(
    a: &toml::Value,
    b: &toml::Value,
    prefix: &str,
) -> Option<(String, String, String)> {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match (a, b) {
        (toml::Value::Table(ta), toml::Value::Table(tb)) => {
            let keys = ta.keys().chain(tb.keys().filter(|k| !ta.contains_key(*k)));
            for k in keys {
                match (ta.get(k), tb.get(k)) {
                    (Some(va), Some(vb)) => {
                        if let Some(found) = first_difference(va, vb, &key(k)) {
                            return Some(found);
                        }
                    }
                    (va, vb) => {
                        let text =
                            |v: Option<&toml::Value>| v.map_or("unset".into(), |v| v.to_string());
                        return Some((key(k), text(va), text(vb)));
                    }
                }
            }
            None
        }
        _ if a == b => None,
        _ => Some((prefix.to_string(), a.to_string(), b.to_string())),
    }
}

/// `runs/<system>-seed<N>-<UTC time>`: where a run goes unless told (`system` as a file name:
/// a Gymnasium id's slashes become dashes).
pub fn default_run_dir(system: &str, seed: u64) -> PathBuf {
    stamped(&format!("{}-seed{seed}", file_name(system)))
}

/// `runs/<system>-seeds<first>-<last>-<UTC time>`: where several seeds' runs go unless told.
pub fn default_seeds_dir(system: &str, seeds: &[u64]) -> PathBuf {
    let (first, last) = (seeds.first().copied(), seeds.last().copied());
    stamped(&format!(
        "{}-seeds{}-{}",
        file_name(system),
        first.unwrap_or(0),
        last.unwrap_or(0)
    ))
}

fn file_name(system: &str) -> String {
    system.replace(['/', '\\'], "-")
}

fn stamped(name: &str) -> PathBuf {
    PathBuf::from("runs").join(format!("{name}-{}", timestamp_utc(SystemTime::now())))
}

/// A UTC timestamp `YYYYMMDD-HHMMSS` for naming run folders.
fn timestamp_utc(time: SystemTime) -> String {
    let secs = time
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// Days since 1970-01-01 to a proleptic Gregorian date (Howard Hinnant's algorithm).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_non_empty_folder_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("x"), b"1").unwrap();
        let err = RunFolder::create(dir.path()).unwrap_err().to_string();
        assert!(err.contains("not empty"), "{err}");
        let empty = tempfile::tempdir().unwrap();
        assert!(RunFolder::create(empty.path()).is_ok());
    }

    #[test]
    fn timestamps_are_calendar_dates() {
        assert_eq!(timestamp_utc(UNIX_EPOCH), "19700101-000000");
        let t = UNIX_EPOCH + Duration::from_secs(1_797_210_061);
        assert_eq!(timestamp_utc(t), "20261214-010101");
        let leap = UNIX_EPOCH + Duration::from_secs(951_782_400);
        assert_eq!(timestamp_utc(leap), "20000229-000000");
    }

    #[test]
    fn default_folders_name_the_system_and_seeds() {
        let one = default_run_dir("dm_control/pendulum-swingup-v0", 3);
        let name = one.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with("dm_control-pendulum-swingup-v0-seed3-"),
            "{name}"
        );
        let many = default_seeds_dir("pendulum", &[1, 2, 5]);
        assert!(many.to_string_lossy().contains("pendulum-seeds1-5-"));
    }

    #[test]
    fn a_run_continues_under_its_own_configuration_only() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let config = LearnConfig::for_preset(crate::env::Preset::Pendulum);
        let first = RunFolder::open_or_continue(&out, config.clone(), false).unwrap();
        assert!(!first.continued);
        first
            .folder
            .write(
                CONFIG_FILE,
                crate::config::to_toml(&config).unwrap().as_bytes(),
            )
            .unwrap();

        let again = RunFolder::open_or_continue(&out, config.clone(), false).unwrap();
        assert!(again.continued);
        let longer = LearnConfig {
            trials: config.trials + 2,
            ..config.clone()
        };
        let extended = RunFolder::open_or_continue(&out, longer.clone(), true).unwrap();
        assert_eq!(extended.config.trials, longer.trials);
        let kept = RunFolder::open_or_continue(&out, longer, false).unwrap();
        assert_eq!(
            kept.config.trials, config.trials,
            "trials not given: the run's own"
        );

        let other = LearnConfig { seed: 9, ..config };
        let err = RunFolder::open_or_continue(&out, other, false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("whose seed is 1, not 9"), "{err}");
    }
}
