//! Putting a run's settings together, once for every front end (the precedence: the
//! module's documentation).

use std::path::Path;

use super::config::{LearnConfig, Learner};
use super::legacy::read_table;
use crate::env::{Preset, SystemSpec, PRESET_MAKER};
use crate::{Error, Result};

/// The system a run learns, as its front end knows it.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemSource {
    /// One of p2t's presets (`p2t learn --env`, a study's `env`), under the request's learner.
    Preset(Preset),
    /// A system that describes itself (an [`crate::env::Env`] of one's own, in Rust): the
    /// general learner over its spec.
    Own(SystemSpec),
    /// An environment with episodes of its own (a Gymnasium environment): the general learner
    /// over its spec, with episodes as long as its time limit (steps of its own clock), where
    /// it has one ([`LearnConfig::for_episodic_system`]).
    Episodic {
        spec: SystemSpec,
        time_limit: Option<usize>,
    },
}

/// What a front end knows of a run before it starts: the system, whose defaults, and the
/// three layers above them (the precedence: the module's documentation).
#[derive(Debug, Clone)]
pub struct Request<'a> {
    pub system: SystemSource,
    /// Whose defaults: `None` for the system's own (a preset's, or the general learner's for
    /// any other system); a preset may be given the general learner's.
    pub learner: Option<Learner>,
    /// A TOML file with any part of the configuration (as a run's `config.toml`).
    pub file: Option<&'a Path>,
    /// `key=value` overrides, in order (the keys of `config.toml`).
    pub overrides: &'a [String],
    /// The seed, where given explicitly (`--seed`, `seed=`, a study's seed list).
    pub seed: Option<u64>,
    /// The number of controlled trials, where given explicitly.
    pub trials: Option<usize>,
}

impl<'a> Request<'a> {
    /// A request for `system`'s defaults alone.
    pub fn new(system: SystemSource) -> Self {
        Request {
            system,
            learner: None,
            file: None,
            overrides: &[],
            seed: None,
            trials: None,
        }
    }
}

/// The configuration of the run `request` describes: the system's defaults, then the file,
/// then the overrides, then the explicit seed and trials; the system's derived fields made
/// to agree with its (perhaps overridden) description; checked whole. The one way every
/// front end makes a run's settings.
pub fn assemble(request: &Request<'_>) -> Result<LearnConfig> {
    let defaults = defaults_of(&request.system, request.learner)?;
    let mut config = defaults.clone();
    if let Some(path) = request.file {
        let mut table = read_table(path)?;
        table.remove("preset");
        let sets = flatten("", &toml::Value::Table(table));
        // The file's own errors name the file.
        config = crate::config::apply_overrides(&config, &sets)
            .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
    }
    config = crate::config::apply_overrides(&config, request.overrides)?;
    if let Some(seed) = request.seed {
        config.seed = seed;
    }
    if let Some(trials) = request.trials {
        config.trials = trials;
    }
    config.system = match &request.system {
        SystemSource::Preset(_) => config.system.rederived(&defaults.system)?,
        SystemSource::Own(_) | SystemSource::Episodic { .. } => {
            check_described_fields(&defaults.system, &config.system)?;
            config.system
        }
    };
    config.validate()?;
    if let SystemSource::Episodic {
        time_limit: Some(limit),
        ..
    } = request.system
    {
        check_time_limit(&config, limit)?;
    }
    Ok(config)
}

/// The defaults of `system` under `learner`.
fn defaults_of(system: &SystemSource, learner: Option<Learner>) -> Result<LearnConfig> {
    let general_only = |spec: &SystemSpec| {
        if learner == Some(Learner::Preset) {
            return Err(Error::invalid(format!(
                "{} has no preset's defaults: a system of one's own is learned with the general \
                 learner",
                spec.name
            )));
        }
        Ok(())
    };
    match system {
        SystemSource::Preset(preset) => Ok(LearnConfig::for_learner(
            *preset,
            learner.unwrap_or_default(),
        )),
        SystemSource::Own(spec) => {
            general_only(spec)?;
            Ok(LearnConfig::for_system(spec.clone()))
        }
        SystemSource::Episodic { spec, time_limit } => {
            general_only(spec)?;
            LearnConfig::for_episodic_system(spec.clone(), *time_limit)
        }
    }
}

/// A system that describes itself fixes its own spec: of it only the camera's side, blur and
/// the measure a run scores by may be configured.
fn check_described_fields(own: &SystemSpec, configured: &SystemSpec) -> Result<()> {
    let expected = SystemSpec {
        image_side: configured.image_side,
        measure: configured.measure.clone(),
        frame_blur: configured.frame_blur,
        ..own.clone()
    };
    match expected.first_difference(configured) {
        None => Ok(()),
        Some(field) => Err(Error::invalid(format!(
            "system.{field} follows from the environment and cannot be set; of the system only \
             image_side, frame_blur and measure can"
        ))),
    }
}

/// Refuses episodes longer than the environment's time limit, before anything is run.
fn check_time_limit(config: &LearnConfig, limit: usize) -> Result<()> {
    let skip = config.system.steps_per_decision;
    for (key, decisions) in [
        ("episode_steps", config.episode_steps),
        ("test_steps", config.test_steps),
    ] {
        if decisions * skip > limit {
            return Err(Error::invalid(format!(
                "{key} = {decisions} decisions × frame_skip {skip} = {} steps exceed {}'s time \
                 limit of {limit} steps (max_episode_steps): set {key} to at most {}",
                decisions * skip,
                config.system.name,
                limit / skip
            )));
        }
    }
    Ok(())
}

/// The preset a configuration file names (`preset = "…"`, or the name of its `[system]`), so
/// that its defaults apply beneath the file's values; `None` where it names none.
pub fn preset_named_in(path: &Path) -> Result<Option<Preset>> {
    let table = read_table(path)?;
    let system = table.get("system").and_then(toml::Value::as_table);
    if let Some(system) = system {
        let maker = system.get("maker").and_then(toml::Value::as_str);
        if let Some(maker) = maker.filter(|m| *m != PRESET_MAKER) {
            return Err(Error::invalid(format!(
                "{}: its system was made by {maker}, not by p2t; run it from the program that \
                 defines it",
                path.display()
            )));
        }
    }
    let name = table
        .get("preset")
        .or_else(|| system.and_then(|s| s.get("name")));
    match name {
        Some(toml::Value::String(name)) => Ok(Some(name.parse()?)),
        Some(_) => Err(Error::invalid(format!(
            "{}: the preset's name must be a string",
            path.display()
        ))),
        None => Ok(None),
    }
}

/// A TOML tree as `key=value` overrides, so that a partial file changes only what it names.
fn flatten(prefix: &str, value: &toml::Value) -> Vec<String> {
    match value {
        toml::Value::Table(t) => t
            .iter()
            .flat_map(|(k, v)| {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v)
            })
            .collect(),
        leaf => vec![format!("{prefix}={leaf}")],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn explicit_arguments_beat_overrides_which_beat_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("partial.toml");
        std::fs::write(&file, "seed = 7\ntrials = 9\n[nmpc]\nhorizon = 11\n").unwrap();
        let overrides = strings(&["seed=5", "nmpc.horizon=12"]);
        let request = Request {
            file: Some(&file),
            overrides: &overrides,
            seed: Some(1),
            ..Request::new(SystemSource::Preset(Preset::Pendulum))
        };
        let config = assemble(&request).unwrap();
        assert_eq!(
            config.seed, 1,
            "the explicit seed beats seed=5 and the file's 7"
        );
        assert_eq!(config.trials, 9, "no explicit trials: the file's");
        assert_eq!(config.nmpc.horizon, 12, "the override beats the file");

        let no_explicit = Request {
            seed: None,
            ..request.clone()
        };
        assert_eq!(assemble(&no_explicit).unwrap().seed, 5);
        let file_only = Request {
            overrides: &[],
            ..no_explicit
        };
        assert_eq!(assemble(&file_only).unwrap().seed, 7);
    }

    #[test]
    fn a_described_system_keeps_its_spec_but_its_camera_and_measure() {
        let spec = LearnConfig::for_preset(Preset::Pendulum).system;
        let own = SystemSpec {
            maker: "rig".into(),
            params: toml::Table::new(),
            ..spec
        };
        let blurred = strings(&["system.frame_blur=4", "system.image_side=32"]);
        let config = assemble(&Request {
            overrides: &blurred,
            ..Request::new(SystemSource::Own(own.clone()))
        })
        .unwrap();
        assert_eq!(
            (config.system.frame_blur, config.system.image_side),
            (4.0, 32)
        );
        let physics = strings(&["system.dt=0.1"]);
        let err = assemble(&Request {
            overrides: &physics,
            ..Request::new(SystemSource::Own(own.clone()))
        })
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("system.dt follows from the environment"),
            "{err}"
        );
        let err = assemble(&Request {
            learner: Some(Learner::Preset),
            ..Request::new(SystemSource::Own(own))
        })
        .unwrap_err()
        .to_string();
        assert!(err.contains("no preset's defaults"), "{err}");
    }

    #[test]
    fn episodes_longer_than_the_time_limit_are_refused() {
        let spec = SystemSpec {
            maker: "gymnasium".into(),
            steps_per_decision: 4,
            params: toml::Table::new(),
            ..LearnConfig::for_preset(Preset::Pendulum).system
        };
        let source = SystemSource::Episodic {
            spec,
            time_limit: Some(200),
        };
        let config = assemble(&Request::new(source.clone())).unwrap();
        assert_eq!(config.episode_steps, 50);
        let longer = strings(&["test_steps=51"]);
        let err = assemble(&Request {
            overrides: &longer,
            ..Request::new(source)
        })
        .unwrap_err()
        .to_string();
        assert!(err.contains("set test_steps to at most 50"), "{err}");
    }
}
