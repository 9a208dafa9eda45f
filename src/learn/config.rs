//! The one configuration of a learning run, saved as `config.toml` in every run folder.

use serde::{Deserialize, Serialize};

use super::model_choice::ModelChoiceRule;
use crate::control::NmpcConfig;
use crate::ddm::{DdmConfig, TrainConfig};
use crate::env::{Preset, SystemSpec};
use crate::{Error, Result};

/// Which defaults a preset is learned with: its own (the paper's settings and what was
/// measured on that system since), or the general learner every other system gets
/// ([`LearnConfig::for_system`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Learner {
    #[default]
    Preset,
    General,
}

impl std::str::FromStr for Learner {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "preset" => Ok(Learner::Preset),
            "general" => Ok(Learner::General),
            other => Err(Error::invalid(format!(
                "unknown learner '{other}' (known: preset, general)"
            ))),
        }
    }
}

fn one() -> usize {
    1
}

/// The loop's training of the one-link arm in the plane (`pendulum`): twice the paper's step
/// size, 4 000 steps, probes of 250, for about the paper's loss
/// at a fifth of the time (design §8.2, "step size and cap"; docs/results.md, the departures).
fn fast_training(preset: Preset) -> TrainConfig {
    TrainConfig {
        lr: 2e-3,
        max_steps: 4_000,
        init_probe_steps: 250,
        ..TrainConfig::for_preset(preset)
    }
}

/// The loop's training under gravity (`pendulum-gravity`, `pendulum-swingup`): the paper's
/// step size, 10 000 steps, probes of 1 000; the fast settings cost them their first
/// successes (design §8.2, "step size and cap").
fn full_training(preset: Preset) -> TrainConfig {
    TrainConfig {
        max_steps: 10_000,
        ..TrainConfig::for_preset(preset)
    }
}

/// The double pendulum's training: the paper's step size for 7 500 steps after probes of 250,
/// the cheapest that kept its first successes and its controllers' reliability (design §8.2;
/// `studies/double_steps.toml`, `studies/double_training.toml`; docs/results.md, "The double
/// pendulum").
fn double_training(preset: Preset) -> TrainConfig {
    TrainConfig {
        max_steps: 7_500,
        init_probe_steps: 250,
        ..TrainConfig::for_preset(preset)
    }
}

/// Everything that decides a learning run: with the same configuration (seed included) and the
/// same system the same machine produces the same numbers. Defaults come from the preset
/// (design §2's table, §7), or for every other system from the general learner
/// ([`LearnConfig::for_system`]).
///
/// ## Reference
/// Algorithm 1 and §5 of the paper; design §7.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnConfig {
    /// Seed of every random stream of the run (exploration, initialisation, minibatches).
    pub seed: u64,
    /// Controlled trials after the random one (paper: 10 for the pendulum, 7 for two links).
    pub trials: usize,
    /// Episodes per trial, each from rest (5 × 100 steps ≈ the paper's 500 frames per trial).
    pub episodes_per_trial: usize,
    /// Control periods per episode (the paper's 100 time steps).
    pub episode_steps: usize,
    /// Control periods of the greedy test episode that scores each trial (§7).
    pub test_steps: usize,
    /// Greedy test episodes per trial; the trial's score is their mean (1 for p2t's arms,
    /// which always start at rest; more for systems with random starts).
    #[serde(default = "one")]
    pub test_episodes: usize,
    /// Test-episode steps at the end whose mean error is the trial's score (§7: 10).
    pub score_steps: usize,
    /// Periods each random torque of the random trial is held for (1: a fresh draw every
    /// period, as the paper). Held torques swing a pendulum under gravity much higher
    /// (design §8); for the planar presets 1 already covers the whole circle.
    #[serde(default = "one")]
    pub explore_hold: usize,
    /// Add the target frame to the frames PCA is fitted on, so that its projection is exact.
    pub pca_include_target: bool,
    /// Start each trial's training from the previous trial's weights (carried across the PCA
    /// refit) instead of a fresh orthogonal initialisation.
    pub warm_start: bool,
    /// Which model each trial uses (design §7): `retrained` (the paper), `better-prediction`
    /// (the previous trial's model where it predicts the newest episodes better) or
    /// `better-episodes` (the previous model where its data episodes ended nearer the target
    /// frame than the retrained model's): guards against a retrained model that is worse.
    #[serde(default)]
    pub model_choice: ModelChoiceRule,
    /// Adam-step cap of warm-started trials (the first trial always uses `train.max_steps`).
    pub warm_max_steps: usize,
    /// The system and its camera: what recreates it, and its task measure. For a preset,
    /// `system.params` holds its physics (e.g. `--set system.params.friction=[0.1]`).
    pub system: SystemSpec,
    /// Architecture of the deep dynamical model.
    pub ddm: DdmConfig,
    /// How the model is trained.
    pub train: TrainConfig,
    /// The latent NMPC controller (its `epsilon` is used while collecting data).
    pub nmpc: NmpcConfig,
}

impl LearnConfig {
    /// The general learner: p2t's one configuration for every system that is not a paper
    /// preset, and for a preset run with [`Learner::General`]. Five episodes of 100 steps per
    /// trial; random torques held for 5 periods and the target frame in the PCA (a system
    /// under gravity is then seen near its goal); the paper's step size for 10 000 steps after
    /// probes of 1 000; a plan of 8 decisions, each solve started from the best of 256 sampled
    /// plans of torques held for 2 decisions, from the previous plan and from zero; each trial
    /// keeps the previous model where its data episodes ended nearer the target frame
    /// (design §8.5; docs/results.md, "The general learner").
    pub fn for_system(system: SystemSpec) -> Self {
        let base = Preset::Pendulum;
        LearnConfig {
            seed: 1,
            trials: 10,
            episodes_per_trial: 5,
            episode_steps: 100,
            test_steps: 100,
            test_episodes: 1,
            score_steps: 10,
            explore_hold: 5,
            pca_include_target: true,
            warm_start: false,
            model_choice: ModelChoiceRule::BetterEpisodes,
            warm_max_steps: 10_000,
            system,
            ddm: DdmConfig {
                previous_torque: true,
                ..DdmConfig::for_preset(base)
            },
            train: TrainConfig {
                max_steps: 10_000,
                init_probe_steps: 1_000,
                ..TrainConfig::for_preset(base)
            },
            nmpc: NmpcConfig {
                horizon: 8,
                multi_start: true,
                samples: 256,
                sample_hold: 2,
                ..NmpcConfig::for_preset(base)
            },
        }
    }

    /// The general learner for an environment with episodes of its own (a Gymnasium
    /// environment): episodes as long as the environment's own, `time_limit` steps of its
    /// clock over the decision's `steps_per_decision`, for data and evaluation alike, and 10
    /// evaluation episodes from its random starts, whose mean return is a trial's score (as
    /// the RL Zoo evaluates). `None` keeps the general learner's 100-decision episodes.
    pub fn for_episodic_system(system: SystemSpec, time_limit: Option<usize>) -> Result<Self> {
        let mut config = Self::for_system(system);
        config.test_episodes = 10;
        if let Some(limit) = time_limit {
            let skip = config.system.steps_per_decision;
            let decisions = limit / skip.max(1);
            if decisions == 0 {
                return Err(Error::invalid(format!(
                    "frame_skip {skip} exceeds {}'s whole episode of {limit} steps",
                    config.system.name
                )));
            }
            config.episode_steps = decisions;
            config.test_steps = decisions;
            config.score_steps = config.score_steps.min(decisions);
        }
        Ok(config)
    }

    /// A preset's defaults under its `learner`, then `key=value` overrides, with the system's
    /// summary fields derived again from its (possibly overridden) physics: the configuration
    /// `p2t learn --env PRESET [--learner general] --set …` runs, and each run of a study over
    /// that preset.
    pub fn for_preset_with(preset: Preset, learner: Learner, overrides: &[String]) -> Result<Self> {
        let defaults = Self::for_learner(preset, learner);
        let mut config = crate::config::apply_overrides(&defaults, overrides)?;
        config.system = config.system.rederived(&defaults.system)?;
        Ok(config)
    }

    /// A preset's system under the preset's own defaults or under the general learner.
    pub(crate) fn for_learner(preset: Preset, learner: Learner) -> Self {
        match learner {
            Learner::Preset => Self::for_preset(preset),
            Learner::General => Self::for_system(Self::for_preset(preset).system),
        }
    }

    /// The defaults of a preset.
    pub fn for_preset(preset: Preset) -> Self {
        let (trials, episodes_per_trial) = match preset {
            Preset::Pendulum => (10, 5),
            Preset::PendulumGravity | Preset::PendulumSwingup | Preset::CartpoleSwingup => (10, 5),
            Preset::DoublePendulum => (7, 10),
        };
        let env = preset.env_config();
        let under_gravity = matches!(
            preset,
            Preset::PendulumGravity | Preset::PendulumSwingup | Preset::CartpoleSwingup
        );
        LearnConfig {
            seed: 1,
            trials,
            episodes_per_trial,
            episode_steps: 100,
            test_steps: 100,
            test_episodes: 1,
            score_steps: 10,
            // Under gravity, white-noise torques never lift the rod past ~95° (the target's
            // feature is then an extrapolation); torques held for 5 periods reach 157–180°
            // (seeds 1–5), and the target frame in the PCA keeps its projection exact.
            explore_hold: if under_gravity { 5 } else { 1 },
            pca_include_target: under_gravity,
            warm_start: false,
            // On the swing-up a retrained model lost the top in 2 of the 29 trials after a
            // first success (seeds 1–5); keeping the previous model where it predicts the
            // newest episodes better lost it in 1 (`studies/swingup_model_choice.toml`).
            model_choice: if preset == Preset::PendulumSwingup {
                ModelChoiceRule::BetterPrediction
            } else {
                ModelChoiceRule::Retrained
            },
            warm_max_steps: 10_000,
            system: SystemSpec::preset(preset, &env)
                .expect("every preset's physics are valid (tests/suite/env.rs)"),
            ddm: DdmConfig {
                // Our addition, on by default for learning: the predictor also reads the
                // previous torque, without which two frames leave the rate undetermined
                // (docs/results.md, "The pendulum"). On `pendulum`, seeds 1–5, 3 trials: trial-1 successes
                // 1/5 → 4/5, trial-3 errors 4–39° → 0.03–0.4°.
                previous_torque: true,
                ..DdmConfig::for_preset(preset)
            },
            train: match preset {
                Preset::Pendulum => fast_training(preset),
                Preset::DoublePendulum => double_training(preset),
                Preset::PendulumGravity | Preset::PendulumSwingup | Preset::CartpoleSwingup => {
                    full_training(preset)
                }
            },
            nmpc: NmpcConfig::for_preset(preset),
        }
    }

    /// Rejects a configuration the loop cannot run, naming the key.
    pub fn validate(&self) -> Result<()> {
        let at_least_one = [
            ("trials", self.trials),
            ("episodes_per_trial", self.episodes_per_trial),
            ("episode_steps", self.episode_steps),
            ("test_steps", self.test_steps),
            ("test_episodes", self.test_episodes),
            ("score_steps", self.score_steps),
            ("warm_max_steps", self.warm_max_steps),
            ("explore_hold", self.explore_hold),
        ];
        for (name, v) in at_least_one {
            if v == 0 {
                return Err(Error::invalid(format!("{name} must be at least 1, got 0")));
            }
        }
        if self.score_steps > self.test_steps {
            return Err(Error::invalid(format!(
                "score_steps ({}) cannot exceed test_steps ({})",
                self.score_steps, self.test_steps
            )));
        }
        let section =
            |name: &str, r: Result<()>| r.map_err(|e| Error::invalid(format!("{name}.{e}")));
        section("system", self.system.validate())?;
        section("ddm", self.ddm.validate())?;
        section("train", self.train.validate())?;
        section("nmpc", self.nmpc.validate())?;
        Ok(())
    }

    /// Frames recorded per trial: each episode records its start frame and one per step.
    pub fn frames_per_trial(&self) -> usize {
        self.episodes_per_trial * (self.episode_steps + 1)
    }
}
