//! The study file (`STUDY.toml`): a base configuration (a system: a preset or a Gymnasium
//! environment, which a setting may name for itself), named settings and a grid of
//! overrides, and the seeds every setting runs with.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::env::Preset;
use crate::runs::{check_distinct_seeds, parse_seeds_named};
use crate::settings::{assemble, LearnConfig, Learner, Request, SystemSource};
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
///
/// A setting may name its own system (`env = "…"` or `gymnasium = "…"` in its table), so
/// that one study runs one learner over several systems (`studies/suite.toml`).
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
    /// A preset's defaults: its own (`"preset"`, the default) or the general learner's
    /// (`"general"`), as `p2t learn --learner`. A Gymnasium environment always has the
    /// general learner's.
    #[serde(default)]
    pub learner: Option<Learner>,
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
    /// This setting's system, a preset, instead of the study's.
    #[serde(default)]
    pub env: Option<String>,
    /// This setting's system, a Gymnasium environment id, instead of the study's.
    #[serde(default)]
    pub gymnasium: Option<String>,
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

impl Base {
    /// The system's name, as reports write it.
    pub fn name(&self) -> String {
        match self {
            Base::Preset(preset) => preset.name().to_string(),
            Base::Gymnasium { id, .. } => id.clone(),
        }
    }

    /// Whether its runs need the Python package (a Gymnasium environment's).
    pub fn is_gymnasium(&self) -> bool {
        matches!(self, Base::Gymnasium { .. })
    }
}

/// One setting: its name, the folder its runs live in, all its overrides (the study's
/// common ones first) and its system.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    pub name: String,
    pub folder: String,
    pub overrides: Vec<String>,
    #[serde(skip)]
    pub base: Base,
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
        let settings = settings_of(&file, base.as_ref())?;
        check_gymnasium_only_keys(&file, &settings)?;
        let study = Study {
            file,
            seeds,
            settings,
        };
        for setting in &study.settings {
            if let Base::Preset(_) = setting.base {
                study.preset_config(setting, study.seeds[0])?;
            }
        }
        Ok(study)
    }

    /// The controlled trials of a run of `setting`: its configuration's for a preset; for a
    /// Gymnasium environment the study's `trials`, a `trials=` override, or the learner's
    /// default.
    pub fn run_trials(&self, setting: &Setting, seed: u64) -> Result<usize> {
        if let Base::Preset(_) = setting.base {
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
        let Base::Preset(preset) = setting.base else {
            return Err(Error::invalid(format!(
                "setting '{}' is of a Gymnasium environment ({}): its runs are configured in \
                 Python",
                setting.name,
                setting.base.name()
            )));
        };
        assemble(&Request {
            learner: self.file.learner,
            overrides: &setting.overrides,
            seed: Some(seed),
            trials: self.file.trials,
            ..Request::new(SystemSource::Preset(preset))
        })
        .map_err(|e| Error::invalid(format!("setting '{}': {e}", setting.name)))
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

    /// The systems of the study's settings, each once, in the settings' order.
    pub fn bases(&self) -> Vec<&Base> {
        let mut bases: Vec<&Base> = Vec::new();
        for setting in &self.settings {
            if !bases.contains(&&setting.base) {
                bases.push(&setting.base);
            }
        }
        bases
    }

    /// Whether some of its runs need the Python package (a Gymnasium environment's).
    pub fn needs_python(&self) -> bool {
        self.settings.iter().any(|s| s.base.is_gymnasium())
    }

    /// The systems' names, as the report writes them.
    pub fn base_name(&self) -> String {
        self.bases()
            .iter()
            .map(|b| b.name())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A system named by `env` (a preset) or `gymnasium` (an environment id), if either is;
/// `whose` says where, in errors. The study's `frame_skip` and `success_at` go with a
/// Gymnasium environment.
fn named_base(
    file: &StudyFile,
    env: &Option<String>,
    gymnasium: &Option<String>,
    whose: &str,
) -> Result<Option<Base>> {
    match (env, gymnasium) {
        (Some(name), None) => Ok(Some(Base::Preset(name.parse()?))),
        (None, Some(id)) if id.trim().is_empty() => Err(Error::invalid(format!(
            "{whose}gymnasium names no environment id"
        ))),
        (None, Some(id)) if file.learner == Some(Learner::Preset) => Err(Error::invalid(format!(
            "{id} has no preset's defaults: a Gymnasium environment is learned with the general \
             learner (leave learner out)"
        ))),
        (None, Some(id)) => Ok(Some(Base::Gymnasium {
            id: id.clone(),
            frame_skip: file.frame_skip,
            success_at: file.success_at,
        })),
        (Some(_), Some(_)) => Err(Error::invalid(format!(
            "{whose}one system: env (a preset) or gymnasium (an environment id), not both"
        ))),
        (None, None) => Ok(None),
    }
}

/// The study's own system, which every setting that names none of its own runs.
fn base_of(file: &StudyFile) -> Result<Option<Base>> {
    named_base(file, &file.env, &file.gymnasium, "a study has ")
}

/// `frame_skip` and `success_at` describe a Gymnasium environment: a study that runs none
/// is told so.
fn check_gymnasium_only_keys(file: &StudyFile, settings: &[Setting]) -> Result<()> {
    let gym_only = file.frame_skip.is_some() || file.success_at.is_some();
    if gym_only && !settings.iter().any(|s| s.base.is_gymnasium()) {
        return Err(Error::invalid(
            "frame_skip and success_at are for a Gymnasium environment, and the study runs \
             only presets",
        ));
    }
    Ok(())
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
fn settings_of(file: &StudyFile, study_base: Option<&Base>) -> Result<Vec<Setting>> {
    if file.settings.is_empty() && file.grid.is_empty() {
        if study_base.is_none() {
            return Err(no_base(""));
        }
        return Err(Error::invalid(
            "the study has no settings: add [[setting]] tables (name, set) or a [grid]",
        ));
    }
    let named: Vec<(String, Vec<String>, Base)> = if file.settings.is_empty() {
        vec![(
            String::new(),
            Vec::new(),
            study_base.cloned().ok_or_else(|| no_base(""))?,
        )]
    } else {
        file.settings
            .iter()
            .map(|s| {
                let name = s.name.trim().to_string();
                let own = named_base(file, &s.env, &s.gymnasium, &format!("setting '{name}': "))?;
                let base = own
                    .or_else(|| study_base.cloned())
                    .ok_or_else(|| no_base(&name))?;
                Ok((name, s.set.clone(), base))
            })
            .collect::<Result<_>>()?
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
    for (name, own, base) in &named {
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
                base: base.clone(),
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

/// The error of a study, or of its setting `name`, that names no system.
fn no_base(name: &str) -> Error {
    let whose = if name.is_empty() {
        "a study".to_string()
    } else {
        format!("setting '{name}' runs no system: it, or the study,")
    };
    Error::invalid(format!(
        "{whose} needs a base: env = \"pendulum\" (a preset) or gymnasium = \"Pendulum-v1\""
    ))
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
        let err = Study::parse(
            "gymnasium = \"Pendulum-v1\"\nlearner = \"preset\"\nseeds = \"1\"\n[grid]\nexplore_hold = [1]\n",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("general learner"), "{err}");
        let err = Study::parse("env = \"pendulum\"\nlearner = \"paper\"\nseeds = \"1\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("expected `preset` or `general`"), "{err}");
    }

    #[test]
    fn a_setting_may_name_its_own_system() {
        let text = "seeds = \"1\"\nset = [\"trials=2\"]\n\
                    [[setting]]\nname = \"arm\"\nenv = \"pendulum\"\n\
                    [[setting]]\nname = \"gym\"\ngymnasium = \"Pendulum-v1\"\n\
                    [[setting]]\nname = \"cart\"\nenv = \"cartpole-swingup\"\n";
        let study = Study::parse(text).unwrap();
        let names: Vec<String> = study.bases().iter().map(|b| b.name()).collect();
        assert_eq!(names, ["pendulum", "Pendulum-v1", "cartpole-swingup"]);
        assert!(study.needs_python());
        assert_eq!(study.base_name(), "pendulum, Pendulum-v1, cartpole-swingup");
        let cart = study.setting("cart").unwrap();
        assert_eq!(
            study.preset_config(cart, 1).unwrap().system.name,
            "cartpole-swingup"
        );
        let err = study
            .preset_config(study.setting("gym").unwrap(), 1)
            .unwrap_err();
        assert!(err.to_string().contains("setting 'gym'"), "{err}");
        // A study's own system is the default of settings that name none.
        let study = Study::parse(
            "env = \"pendulum-gravity\"\nseeds = \"1\"\n[[setting]]\nname = \"a\"\n\
             [[setting]]\nname = \"b\"\nenv = \"pendulum\"\n",
        )
        .unwrap();
        let systems: Vec<String> = study.settings.iter().map(|s| s.base.name()).collect();
        assert_eq!(systems, ["pendulum-gravity", "pendulum"]);
        assert!(!study.needs_python());
        for (text, expected) in [
            (
                "seeds = \"1\"\n[[setting]]\nname = \"a\"\nenv = \"pendulum\"\n[[setting]]\nname = \"b\"\n",
                "setting 'b' runs no system",
            ),
            (
                "seeds = \"1\"\n[[setting]]\nname = \"a\"\nenv = \"pendulum\"\ngymnasium = \"Pendulum-v1\"\n",
                "setting 'a': one system",
            ),
            (
                "seeds = \"1\"\nframe_skip = 2\n[[setting]]\nname = \"a\"\nenv = \"pendulum\"\n",
                "runs only presets",
            ),
            (
                "seeds = \"1\"\nlearner = \"preset\"\n[[setting]]\nname = \"a\"\ngymnasium = \"Pendulum-v1\"\n",
                "general learner",
            ),
        ] {
            let err = Study::parse(text).unwrap_err().to_string();
            assert!(err.contains(expected), "{text}: {err}");
        }
    }

    #[test]
    fn a_study_of_a_preset_under_the_general_learner_runs_the_general_learner() {
        let text = "env = \"double-pendulum\"\nlearner = \"general\"\nseeds = \"3\"\n\
                    [[setting]]\nname = \"general\"\n";
        let study = Study::parse(text).unwrap();
        let config = study.preset_config(&study.settings[0], 3).unwrap();
        let mut expected =
            LearnConfig::for_system(LearnConfig::for_preset(Preset::DoublePendulum).system);
        expected.seed = 3;
        assert_eq!(config, expected);
        assert_ne!(
            config.nmpc,
            LearnConfig::for_preset(Preset::DoublePendulum).nmpc
        );
    }

    #[test]
    fn a_study_s_seeds_and_trials_beat_its_overrides_as_p2t_learn_s_flags_do() {
        let study = parse(
            "[[setting]]\nname = \"k8\"\nset = [\"nmpc.horizon=8\", \"seed=5\", \"trials=4\"]\n",
        )
        .unwrap();
        let config = study.preset_config(&study.settings[0], 2).unwrap();
        assert_eq!(
            (config.seed, config.trials),
            (2, 1),
            "the seed list's and trials'"
        );
        assert_eq!(config.nmpc.horizon, 8);
    }
}
