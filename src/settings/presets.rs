//! The table of presets: every setting that differs between p2t's systems, in one place. The
//! modules' own defaults (`DdmConfig`, `TrainConfig`, `NmpcConfig`) are the paper's for the
//! single pendulum; each row below says where a preset departs from them, with a link to the
//! measurement behind it. The general learner, the configuration of every other system, is
//! the last entry.

use super::config::{LearnConfig, Learner, ModelChoiceRule};
use crate::control::{CostTerms, NmpcConfig, REAL_TIME_MAX_ITER};
use crate::ddm::{DdmConfig, RewardConfig, TrainConfig};
use crate::env::{Preset, SystemSpec};
use crate::{Error, Result};

/// The paper's architecture for a preset: 26 404 parameters for one link, 440 008 for two.
pub fn paper_ddm(preset: Preset) -> DdmConfig {
    match preset {
        Preset::Pendulum | Preset::PendulumGravity | Preset::PendulumSwingup => {
            DdmConfig::default()
        }
        // Not the paper's: a latent of 4 for the cart's position and the pole's angle (a
        // cylinder needs 3 dimensions at least), wider layers for the two.
        Preset::CartpoleSwingup => DdmConfig {
            z_dim: 4,
            hidden: 100,
            ..DdmConfig::default()
        },
        Preset::DoublePendulum => DdmConfig {
            pca_dim: 512,
            z_dim: 4,
            hidden: 256,
            pred_hidden: 200,
            ..DdmConfig::default()
        },
    }
}

/// A preset's controller: the paper's, but K = 8 under gravity (5 for the cart-pole's learned
/// models) and twice the iteration cap for two links (design §8.2; docs/results.md, "The
/// swing-up under gravity" and "The double pendulum").
pub fn preset_nmpc(preset: Preset) -> NmpcConfig {
    match preset {
        Preset::PendulumSwingup | Preset::PendulumGravity => NmpcConfig {
            horizon: 8,
            ..NmpcConfig::default()
        },
        // A plan as long as the model's training rollout (5 periods, 0.5 s): planned on for
        // 12, the learned models' errors compound and no seed of 1-10 holds the pole; at 5
        // the first successes come (docs/results.md, "The cart-pole swing-up"). The true
        // dynamics need 12 ([`oracle_nmpc`]). The learned reward (minus the tip's distance)
        // beside the goal frame: at 5 periods the goal frame's distance alone can hold the
        // pole hanging, a plan that never leaves the bottom; with the reward the same
        // tuning-seed models end within 0.1 m from 39 of 50 starts against 16 of 50.
        Preset::CartpoleSwingup => NmpcConfig {
            horizon: 5,
            cost: CostTerms::GoalAndReward,
            ..NmpcConfig::default()
        },
        Preset::DoublePendulum => NmpcConfig {
            max_iter: 2 * REAL_TIME_MAX_ITER,
            ..NmpcConfig::default()
        },
        Preset::Pendulum => NmpcConfig::default(),
    }
}

/// The controller of a preset's oracle check: its learner's ([`preset_nmpc`]) but for the
/// cart-pole's horizon. On the true dynamics K = 12 (1.2 s at PILCO's 0.1-s period) swings the
/// pole up and holds it from each of 10 first sequences, where K = 8 lets it out again; the
/// learner plans 5 periods on its model, which is trained to be right over 5.
pub fn oracle_nmpc(preset: Preset) -> NmpcConfig {
    match preset {
        // The true dynamics' cost is the oracle's own; no learned reward is there to read.
        Preset::CartpoleSwingup => NmpcConfig {
            horizon: 12,
            cost: CostTerms::Goal,
            ..preset_nmpc(preset)
        },
        _ => preset_nmpc(preset),
    }
}

/// A preset's training in the loop (design §8.2, "step size and cap"): `pendulum` twice the
/// paper's step size for 4 000 steps; under gravity the paper's for 10 000 (the cart-pole's
/// with a 5-period rollout); two links the paper's for 7 500 (`studies/double_steps.toml`).
fn preset_training(preset: Preset) -> TrainConfig {
    let paper = TrainConfig::default();
    match preset {
        Preset::Pendulum => TrainConfig {
            lr: 2e-3,
            max_steps: 4_000,
            init_probe_steps: 250,
            ..paper
        },
        Preset::PendulumGravity | Preset::PendulumSwingup => TrainConfig {
            max_steps: 10_000,
            ..paper
        },
        // The predictor's own rollout over 5 periods: trained one step ahead, the models let
        // a pole at rest near the top fall 5–10 times too fast; held to 5 periods, they
        // predict the fall within a few degrees (docs/results.md, "The cart-pole swing-up").
        // Every episode also seen in a mirror: the camera is square-on to a left–right
        // symmetric system, and on seeds 1–5 the mirror brought the first successes earlier
        // and kept 6 of the 11 trials after them, where none stayed without it.
        Preset::CartpoleSwingup => TrainConfig {
            max_steps: 10_000,
            rollout_steps: 5,
            mirror: true,
            ..paper
        },
        Preset::DoublePendulum => TrainConfig {
            max_steps: 7_500,
            init_probe_steps: 250,
            ..paper
        },
    }
}

impl LearnConfig {
    /// The defaults of a preset.
    pub fn for_preset(preset: Preset) -> Self {
        let (trials, episodes_per_trial) = match preset {
            Preset::DoublePendulum => (7, 10),
            _ => (10, 5),
        };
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
            // The cart-pole's bar is about staying solved, which one test episode a trial
            // judges noisily: ten more from their own starts beside it (about 2 s a trial).
            evaluation_episodes: if preset == Preset::CartpoleSwingup {
                10
            } else {
                0
            },
            score_steps: 10,
            // Under gravity, held random torques lift the rod near the target, and the target
            // frame in the PCA keeps its projection exact (design §8.3).
            explore_hold: if under_gravity { 5 } else { 1 },
            pca_include_target: under_gravity,
            blur_candidates: Vec::new(),
            // `studies/swingup_model_choice.toml`; for the cart-pole, whose retrained models
            // lost the pole right after a first success,
            // `studies/cartpole_choice_return.toml` (judged by the reward it plans on).
            model_choice: match preset {
                Preset::PendulumSwingup => ModelChoiceRule::BetterPrediction,
                Preset::CartpoleSwingup => ModelChoiceRule::BetterEpisodes,
                _ => ModelChoiceRule::Retrained,
            },
            refit_steps: 0,
            ensemble: 1,
            system: SystemSpec::preset(preset, &preset.env_config())
                .expect("every preset's physics are valid (tests/suite/env.rs)"),
            ddm: DdmConfig {
                // Ours: the predictor also reads the previous torque (docs/results.md, "The
                // pendulum").
                previous_torque: true,
                ..paper_ddm(preset)
            },
            train: preset_training(preset),
            nmpc: preset_nmpc(preset),
            reward: RewardConfig::default(),
        }
    }

    /// The general learner: p2t's one configuration for every system that is not a paper
    /// preset, and for a preset run with [`Learner::General`]. Five episodes of 100 steps per
    /// trial; random torques held for 5 periods and the target frame in the PCA; the paper's
    /// step size for 10 000 steps after probes of 1 000; a plan of 8 decisions, each solve
    /// started from the best of 256 sampled plans of torques held for 2 decisions, from the
    /// previous plan and from zero, on the goal frame's cost, or the predicted reward's for a
    /// system without a goal frame (`nmpc.cost = "auto"`); each trial keeps the previous model where
    /// its data episodes ended nearer the target frame (design §8.5; docs/results.md, "The
    /// general learner").
    pub fn for_system(system: SystemSpec) -> Self {
        let base = Preset::Pendulum;
        LearnConfig {
            seed: 1,
            trials: 10,
            episodes_per_trial: 5,
            episode_steps: 100,
            test_steps: 100,
            test_episodes: 1,
            evaluation_episodes: 0,
            score_steps: 10,
            explore_hold: 5,
            pca_include_target: true,
            blur_candidates: Vec::new(),
            model_choice: ModelChoiceRule::BetterEpisodes,
            refit_steps: 0,
            ensemble: 1,
            system,
            ddm: DdmConfig {
                previous_torque: true,
                ..paper_ddm(base)
            },
            train: TrainConfig {
                max_steps: 10_000,
                init_probe_steps: 1_000,
                ..TrainConfig::default()
            },
            nmpc: NmpcConfig {
                horizon: 8,
                multi_start: true,
                samples: 256,
                sample_hold: 2,
                // The goal frame where the system gives one, else its reward (docs/results.md,
                // "The reward beside the goal").
                cost: CostTerms::Auto,
                ..preset_nmpc(base)
            },
            reward: RewardConfig::default(),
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

    /// A preset's system under the preset's own defaults or under the general learner.
    pub(crate) fn for_learner(preset: Preset, learner: Learner) -> Self {
        match learner {
            Learner::Preset => Self::for_preset(preset),
            Learner::General => Self::for_system(Self::for_preset(preset).system),
        }
    }
}
