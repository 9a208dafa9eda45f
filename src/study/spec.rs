//! The study file (`STUDY.toml`): a base configuration, named settings and a grid of
//! overrides, and the seeds every setting runs with.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::env::Preset;
use crate::learn::{check_distinct_seeds, parse_seeds_named, LearnConfig};
use crate::{Error, Result};

/// The file as written. `[[setting]]` tables keep their order (the report's rows follow it);
/// `[grid]` crosses every listed value of each key with every setting.
///
/// ```toml
/// description = "Does the previous torque help the predictor?"
/// env = "pendulum"          # a preset, or: gymnasium = "Pendulum-v1"
/// seeds = "1..5"            # or [1, 4, 7]
/// trials = 3
/// set = ["train.max_steps=3000"]   # for every run
///
/// [[setting]]
/// name = "previous-torque"
///
/// [[setting]]
/// name = "paper"
/// set = ["ddm.previous_torque=false"]
///
/// [grid]
/// "nmpc.horizon" = [8, 15]
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// What the study asks, one line (the report's title).
    #[serde(default)]
    pub description: String,
    /// A preset to study (`pendulum`, `double-pendulum`, …); its runs run in Rust.
    #[serde(default)]
    pub env: Option<String>,
    /// A Gymnasium environment id to study; its runs run in Python (`python -m p2t study`).
    #[serde(default)]
    pub gymnasium: Option<String>,
    /// The seeds of every setting: `"1..20"` (inclusive), `"1,4,7"` or a list.
    pub seeds: Seeds,
    /// Controlled trials per run (default: the base's own).
    #[serde(default)]
    pub trials: Option<usize>,
    /// Overrides of every run, before each setting's own.
    #[serde(default)]
    pub set: Vec<String>,
    /// Gymnasium only: environment steps per decision (default p2t's for the environment).
    #[serde(default)]
    pub frame_skip: Option<usize>,
    /// Gymnasium only: the mean return that counts as success (default p2t's).
    #[serde(default)]
    pub success_at: Option<f64>,
    /// The named settings, in the report's order.
    #[serde(default, rename = "setting")]
    pub settings: Vec<SettingFile>,
    /// Keys and their values, every combination crossed with every setting.
    #[serde(default)]
    pub grid: BTreeMap<String, Vec<toml::Value>>,
}

/// A seed list as a range, a comma list, or a TOML array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Seeds {
    Text(String),
    List(Vec<i64>),
}

/// One `[[setting]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettingFile {
    pub name: String,
    #[serde(default)]
    pub set: Vec<String>,
}

/// What every run of the study starts from.
#[derive(Debug, Clone, PartialEq)]
pub enum Base {
    Preset(Preset),
    Gymnasium {
        id: String,
        frame_skip: Option<usize>,
        success_at: Option<f64>,
    },
}

/// One setting: its name, the folder its runs live in, and all its overrides (the study's
/// common ones first).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    pub name: String,
    pub folder: String,
    pub overrides: Vec<String>,
}

/// One run of the study: a setting and a seed, in its own run folder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlannedRun {
    pub setting: String,
    pub seed: u64,
    pub dir: PathBuf,
    pub overrides: Vec<String>,
}

/// A study, read and checked: everything about it that can be known before a run starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    pub file: StudyFile,
    pub base: Base,
    pub seeds: Vec<u64>,
    pub settings: Vec<Setting>,
}

/// The copy of the study file a study folder keeps, so that running it again continues the
/// same study (and a different one is refused).
pub const STUDY_FILE: &str = "study.toml";

impl Study {
    /// Reads and checks a study file.
    pub fn read(path: &Path) -> Result<Study> {
        Study::read_with_text(path).map(|(_, study)| study)
    }

    /// Reads and checks a study file, and returns its text too (what a study folder keeps).
    pub fn read_with_text(path: &Path) -> Result<(String, Study)> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let study =
            Study::parse(&text).map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
        Ok((text, study))
    }

    /// Parses and checks a study file's text. For a preset every setting's configuration is
    /// resolved here, so an unknown key or a bad value is reported before anything runs.
    pub fn parse(text: &str) -> Result<Study> {
        let file: StudyFile =
            toml::from_str(text).map_err(|e| Error::invalid(e.message().trim().to_string()))?;
        let base = base_of(&file)?;
        let seeds = seeds_of(&file.seeds)?;
        let settings = settings_of(&file)?;
        let study = Study {
            file,
            base,
            seeds,
            settings,
        };
        if let Base::Preset(_) = study.base {
            for setting in &study.settings {
                study.preset_config(setting, study.seeds[0])?;
            }
        }
        Ok(study)
    }

    /// The controlled trials of a run of `setting`: its configuration's for a preset; for a
    /// Gymnasium environment the study's `trials`, a `trials=` override, or the learner's
    /// default.
    pub fn run_trials(&self, setting: &Setting, seed: u64) -> Result<usize> {
        if let Base::Preset(_) = self.base {
            return Ok(self.preset_config(setting, seed)?.trials);
        }
        let overridden = setting.overrides.iter().rev().find_map(|o| {
            let (key, value) = o.split_once('=')?;
            (key.trim() == "trials").then(|| value.trim().parse::<usize>().ok())?
        });
        Ok(self
            .file
            .trials
            .or(overridden)
            .unwrap_or(LearnConfig::for_preset(Preset::Pendulum).trials))
    }

    /// The configuration of one run over a preset: exactly what `p2t learn --env PRESET
    /// --seed SEED --trials T --set …` runs.
    pub fn preset_config(&self, setting: &Setting, seed: u64) -> Result<LearnConfig> {
        let Base::Preset(preset) = self.base else {
            return Err(Error::invalid(format!(
                "the study is of a Gymnasium environment ({}): its runs are configured in \
                 Python",
                self.base_name()
            )));
        };
        let mut config = LearnConfig::for_preset_with(preset, &setting.overrides)
            .map_err(|e| Error::invalid(format!("setting '{}': {e}", setting.name)))?;
        config.seed = seed;
        if let Some(trials) = self.file.trials {
            config.trials = trials;
        }
        config
            .validate()
            .map_err(|e| Error::invalid(format!("setting '{}': {e}", setting.name)))?;
        Ok(config)
    }

    /// Every run, setting by setting and seed by seed, in `out/<setting>/seed-<N>`.
    pub fn runs(&self, out: &Path) -> Vec<PlannedRun> {
        self.settings
            .iter()
            .flat_map(|setting| {
                self.seeds.iter().map(move |&seed| PlannedRun {
                    setting: setting.name.clone(),
                    seed,
                    dir: out.join(&setting.folder).join(format!("seed-{seed}")),
                    overrides: setting.overrides.clone(),
                })
            })
            .collect()
    }

    /// The setting of a name.
    pub fn setting(&self, name: &str) -> Result<&Setting> {
        self.settings
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| {
                Error::invalid(format!(
                    "the study has no setting '{name}' (it has: {})",
                    self.settings
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
    }

    /// The base's name, as the report writes it.
    pub fn base_name(&self) -> String {
        match &self.base {
            Base::Preset(preset) => preset.name().to_string(),
            Base::Gymnasium { id, .. } => id.clone(),
        }
    }
}

fn base_of(file: &StudyFile) -> Result<Base> {
    let gym_only = file.frame_skip.is_some() || file.success_at.is_some();
    match (&file.env, &file.gymnasium) {
        (Some(name), None) if gym_only => Err(Error::invalid(format!(
            "frame_skip and success_at are for a Gymnasium environment, not the preset {name}"
        ))),
        (Some(name), None) => Ok(Base::Preset(name.parse()?)),
        (None, Some(id)) if id.trim().is_empty() => {
            Err(Error::invalid("gymnasium names no environment id"))
        }
        (None, Some(id)) => Ok(Base::Gymnasium {
            id: id.clone(),
            frame_skip: file.frame_skip,
            success_at: file.success_at,
        }),
        (Some(_), Some(_)) => Err(Error::invalid(
            "a study has one base: env (a preset) or gymnasium (an environment id), not both",
        )),
        (None, None) => Err(Error::invalid(
            "a study needs a base: env = \"pendulum\" (a preset) or gymnasium = \"Pendulum-v1\"",
        )),
    }
}

fn seeds_of(seeds: &Seeds) -> Result<Vec<u64>> {
    match seeds {
        Seeds::Text(text) => parse_seeds_named(text, "seeds"),
        Seeds::List(list) => {
            if list.is_empty() {
                return Err(Error::invalid("seeds: the list is empty"));
            }
            let seeds = list
                .iter()
                .map(|&s| {
                    u64::try_from(s).map_err(|_| {
                        Error::invalid(format!("seeds: {s} is out of range (seeds are 0 or more)"))
                    })
                })
                .collect::<Result<Vec<u64>>>()?;
            check_distinct_seeds(&seeds, "seeds", &format!("{list:?}"))?;
            Ok(seeds)
        }
    }
}

/// The settings, each named setting crossed with every combination of the grid.
fn settings_of(file: &StudyFile) -> Result<Vec<Setting>> {
    if file.settings.is_empty() && file.grid.is_empty() {
        return Err(Error::invalid(
            "the study has no settings: add [[setting]] tables (name, set) or a [grid]",
        ));
    }
    let named: Vec<(String, Vec<String>)> = if file.settings.is_empty() {
        vec![(String::new(), Vec::new())]
    } else {
        file.settings
            .iter()
            .map(|s| (s.name.trim().to_string(), s.set.clone()))
            .collect()
    };
    let mut combinations: Vec<(String, Vec<String>)> = vec![(String::new(), Vec::new())];
    for (key, values) in &file.grid {
        if values.is_empty() {
            return Err(Error::invalid(format!(
                "grid: '{key}' lists no values (an empty grid axis runs nothing)"
            )));
        }
        combinations = combinations
            .into_iter()
            .flat_map(|(name, sets)| {
                values.iter().map(move |value| {
                    let item = format!("{key}={value}");
                    // A string value is named as a person writes it, without its quotes.
                    let shown = match value {
                        toml::Value::String(text) => format!("{key}={text}"),
                        _ => item.clone(),
                    };
                    let name = if name.is_empty() {
                        shown
                    } else {
                        format!("{name},{shown}")
                    };
                    let mut sets = sets.clone();
                    sets.push(item);
                    (name, sets)
                })
            })
            .collect();
    }
    let mut settings = Vec::new();
    for (name, own) in &named {
        if !file.settings.is_empty() && name.is_empty() {
            return Err(Error::invalid("a [[setting]] has an empty name"));
        }
        for (combo, grid_sets) in &combinations {
            let full = match (name.is_empty(), combo.is_empty()) {
                (true, _) => combo.clone(),
                (false, true) => name.clone(),
                (false, false) => format!("{name},{combo}"),
            };
            let overrides = file
                .set
                .iter()
                .chain(own)
                .chain(grid_sets)
                .cloned()
                .collect();
            settings.push(Setting {
                folder: folder_name(&full),
                name: full,
                overrides,
            });
        }
    }
    for (i, setting) in settings.iter().enumerate() {
        if let Some(other) = settings[..i].iter().find(|s| s.folder == setting.folder) {
            return Err(Error::invalid(format!(
                "settings '{}' and '{}' would share the folder '{}': rename one",
                other.name, setting.name, setting.folder
            )));
        }
    }
    Ok(settings)
}

/// A setting's name as a folder name: letters, digits and `._=,+-` kept, anything else `_`.
fn folder_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=,+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "env = \"pendulum\"\nseeds = \"1..2\"\ntrials = 1\n";

    fn parse(extra: &str) -> Result<Study> {
        Study::parse(&format!("{BASE}{extra}"))
    }

    #[test]
    fn settings_cross_the_grid_in_file_order() {
        let study = parse(
            "[[setting]]\nname = \"b\"\n[[setting]]\nname = \"a\"\nset = [\"ddm.previous_torque=false\"]\n\
             [grid]\n\"nmpc.horizon\" = [8, 15]\n",
        )
        .unwrap();
        let names: Vec<_> = study.settings.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "b,nmpc.horizon=8",
                "b,nmpc.horizon=15",
                "a,nmpc.horizon=8",
                "a,nmpc.horizon=15"
            ]
        );
        assert_eq!(
            study.settings[3].overrides,
            ["ddm.previous_torque=false", "nmpc.horizon=15"]
        );
        let runs = study.runs(Path::new("out"));
        assert_eq!(runs.len(), 8);
        assert_eq!(runs[1].dir, Path::new("out/b,nmpc.horizon=8/seed-2"));
    }

    #[test]
    fn a_grid_alone_names_its_settings_by_their_values() {
        let study = parse("[grid]\nexplore_hold = [1, 5]\n").unwrap();
        let names: Vec<_> = study.settings.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["explore_hold=1", "explore_hold=5"]);
        let study = parse("[grid]\nmodel_choice = [\"better-episodes\"]\n").unwrap();
        assert_eq!(study.settings[0].name, "model_choice=better-episodes");
        assert_eq!(
            study.settings[0].overrides.last().unwrap(),
            "model_choice=\"better-episodes\""
        );
    }

    #[test]
    fn bad_studies_are_refused_with_what_is_wrong() {
        let cases = [
            ("", "no settings"),
            ("[grid]\n\"nmpc.horizon\" = []\n", "lists no values"),
            (
                "[[setting]]\nname = \"x\"\nset = [\"nmpc.horizont=3\"]\n",
                "setting 'x'",
            ),
            ("[[setting]]\nname = \"\"\n", "empty name"),
            (
                "[[setting]]\nname = \"a b\"\n[[setting]]\nname = \"a_b\"\n",
                "share the folder",
            ),
        ];
        for (extra, expected) in cases {
            let err = parse(extra).unwrap_err().to_string();
            assert!(err.contains(expected), "{extra:?}: {err}");
        }
        let bad_seeds = [
            ("seeds = \"5..1\"", "empty"),
            ("seeds = [1, -2]", "out of range"),
            ("seeds = []", "empty"),
            ("seeds = \"1,1\"", "twice"),
        ];
        for (seeds, expected) in bad_seeds {
            let text = format!("env = \"pendulum\"\n{seeds}\n[grid]\nexplore_hold = [1]\n");
            let err = Study::parse(&text).unwrap_err().to_string();
            assert!(err.contains(expected), "{seeds}: {err}");
        }
        let err = Study::parse("env = \"pendulum\"\ngymnasium = \"Pendulum-v1\"\nseeds = \"1\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("not both"), "{err}");
        let err = Study::parse("env = \"cartpole\"\nseeds = \"1\"\n[grid]\nexplore_hold = [1]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("cartpole"), "{err}");
    }

    #[test]
    fn a_preset_run_is_configured_as_p2t_learn_configures_it() {
        let study = parse("[[setting]]\nname = \"k8\"\nset = [\"nmpc.horizon=8\"]\n").unwrap();
        let config = study.preset_config(&study.settings[0], 2).unwrap();
        let mut expected =
            LearnConfig::for_preset_with(Preset::Pendulum, &["nmpc.horizon=8".into()]).unwrap();
        expected.seed = 2;
        expected.trials = 1;
        assert_eq!(config, expected);
    }
}
