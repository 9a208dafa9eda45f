//! A run's folder: its default name, and whether a folder starts a run or continues one
//! (the rule in the module's documentation).

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::learn::{LearnConfig, RunDir, RunState, Summary, CONFIG_FILE};
use crate::{Error, Result};

/// A run's folder, opened for [`crate::learn::learn`].
#[derive(Debug)]
pub struct OpenedRun {
    pub run: RunDir,
    /// The configuration to run: the one asked for, or the saved one it equals.
    pub config: LearnConfig,
    /// Whether the folder held the run already (it continues).
    pub continued: bool,
}

/// Opens `out` for the run of `config`: a new run in a missing or empty folder, or the run
/// the folder holds, continued, where that run's configuration is `config`. Only the number
/// of trials may differ: where `trials_given`, `config`'s number extends (or keeps) the run's;
/// otherwise the run keeps its own. Splitting minibatches over two threads (`train.parallel`)
/// changes speed, never results, so it follows `config`.
pub fn open_or_continue(out: &Path, config: LearnConfig, trials_given: bool) -> Result<OpenedRun> {
    if !out.join(CONFIG_FILE).is_file() {
        return Ok(OpenedRun {
            run: RunDir::create(out)?,
            config,
            continued: false,
        });
    }
    let run = RunDir::open(out, CONFIG_FILE)?;
    let mut saved = RunState::saved_config(&run)?;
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
        run,
        config: saved,
        continued: true,
    })
}

/// A run folder's `summary.json`, if it has one yet.
pub fn read_summary(dir: &Path) -> Result<Option<Summary>> {
    let path = dir.join("summary.json");
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::Corrupt {
            path,
            message: format!("not a run summary: {e}"),
        })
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
        let first = open_or_continue(&out, config.clone(), false).unwrap();
        assert!(!first.continued);
        first
            .run
            .write(
                CONFIG_FILE,
                crate::config::to_toml(&config).unwrap().as_bytes(),
            )
            .unwrap();

        let again = open_or_continue(&out, config.clone(), false).unwrap();
        assert!(again.continued);
        let longer = LearnConfig {
            trials: config.trials + 2,
            ..config.clone()
        };
        let extended = open_or_continue(&out, longer.clone(), true).unwrap();
        assert_eq!(extended.config.trials, longer.trials);
        let kept = open_or_continue(&out, longer, false).unwrap();
        assert_eq!(
            kept.config.trials, config.trials,
            "trials not given: the run's own"
        );

        let other = LearnConfig { seed: 9, ..config };
        let err = open_or_continue(&out, other, false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("whose seed is 1, not 9"), "{err}");
    }
}
