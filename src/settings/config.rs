//! The one configuration of a learning run, saved as `config.toml` in every run folder.

use serde::{Deserialize, Serialize};

use crate::control::NmpcConfig;
use crate::ddm::{DdmConfig, RewardConfig, TrainConfig};
use crate::env::SystemSpec;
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

/// How a trial picks its model (the rules: `model_choice.rs`, design §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelChoiceRule {
    /// Every trial uses its retrained model (the paper).
    #[default]
    Retrained,
    /// The previous model where it predicts the newest episodes better.
    BetterPrediction,
    /// The previous model where its data episodes ended nearer the target frame.
    BetterEpisodes,
    /// The previous model where, from the same start, its greedy data episode fell less
    /// short of the task than the retrained model's.
    BetterGreedy,
    /// The previous model where, in pairs of ε-greedy data episodes from one start, its
    /// episodes fell less short of the task than the retrained model's.
    PairedEpisodes,
}

impl ModelChoiceRule {
    /// The rule as a configuration names it.
    pub fn name(self) -> &'static str {
        match self {
            ModelChoiceRule::Retrained => "retrained",
            ModelChoiceRule::BetterPrediction => "better-prediction",
            ModelChoiceRule::BetterEpisodes => "better-episodes",
            ModelChoiceRule::BetterGreedy => "better-greedy",
            ModelChoiceRule::PairedEpisodes => "paired-episodes",
        }
    }

    /// Whether the rule runs (some of) the trial's data episodes to judge the models by.
    pub fn runs_data_episodes(self) -> bool {
        matches!(
            self,
            ModelChoiceRule::BetterEpisodes
                | ModelChoiceRule::BetterGreedy
                | ModelChoiceRule::PairedEpisodes
        )
    }
}

fn one() -> usize {
    1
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
    /// Greedy episodes per trial from a second set of starts, independent of the test
    /// episodes' (their own streams), each scored alone and none learned from
    /// ([`crate::learn::evaluate_model`]): how much of a trial's success or miss is its test
    /// episode's luck, as `trials.csv`'s `eval_*` columns (0: none; not experience, so
    /// `env_steps` leaves them out).
    #[serde(default)]
    pub evaluation_episodes: usize,
    /// Test-episode steps at the end whose mean error is the trial's score (§7: 10).
    pub score_steps: usize,
    /// Periods each random torque of the random trial is held for (1: a fresh draw every
    /// period, as the paper). Held torques swing a pendulum under gravity much higher
    /// (design §8); for the planar presets 1 already covers the whole circle.
    #[serde(default = "one")]
    pub explore_hold: usize,
    /// Add the target frame to the frames PCA is fitted on, so that its projection is exact.
    pub pca_include_target: bool,
    /// Blurs (pixels, 0 for none) among which each trial chooses what its PCA sees, by how
    /// well each view's distance to the goal frame agrees with the reward over the data so far
    /// (design §4; `trials.csv`'s `frame_blur`). Empty: the system's `frame_blur`, as for a
    /// system with no goal frame or no reward.
    #[serde(default)]
    pub blur_candidates: Vec<f32>,
    /// Which model each trial uses (design §7): `retrained` (the paper), `better-prediction`
    /// (the previous trial's model where it predicts the newest episodes better) or
    /// `better-episodes` (the previous model where its data episodes ended nearer the target
    /// frame than the retrained model's, or scored better by the rewards where the plan
    /// steers by them), `better-greedy` (the same judgement on one greedy data episode of
    /// each model from one start) or `paired-episodes` (the same on half the data episodes
    /// each, ε-greedy, in pairs from one start): guards against a retrained model that is
    /// worse.
    #[serde(default)]
    pub model_choice: ModelChoiceRule,
    /// Adam steps the model is trained on after each ε-greedy episode of a trial but its
    /// last, from its weights and with its PCA, on all data so far, so that the next
    /// episode plans with a model that has seen the previous one (0: the paper's one update
    /// per trial). The episodes then run one after another. The trial's test and its saved
    /// model are the trial's retrained one; the next trial retrains on all data as always.
    #[serde(default)]
    pub refit_steps: usize,
    /// Models trained each trial on all data, each from its own initialisation and
    /// minibatch order, and planned on together: every plan minimises the mean of their
    /// costs, so that it has to look good to all of them (design §6; 1: one model, the
    /// paper's). Each member costs a model's training.
    #[serde(default = "one")]
    pub ensemble: usize,
    /// The system and its camera: what recreates it, and its task measure. For a preset,
    /// `system.params` holds its physics (e.g. `--set system.params.friction=[0.1]`).
    pub system: SystemSpec,
    /// Architecture of the deep dynamical model.
    pub ddm: DdmConfig,
    /// How the model is trained.
    pub train: TrainConfig,
    /// The latent NMPC controller (its `epsilon` is used while collecting data).
    pub nmpc: NmpcConfig,
    /// The reward head, fitted after the model where the system reports a reward that varies
    /// (design §5.3); the plan uses it as `nmpc.cost` says.
    #[serde(default)]
    pub reward: RewardConfig,
}

impl LearnConfig {
    /// Rejects a configuration the loop cannot run, naming the key.
    pub fn validate(&self) -> Result<()> {
        let at_least_one = [
            ("trials", self.trials),
            ("episodes_per_trial", self.episodes_per_trial),
            ("episode_steps", self.episode_steps),
            ("test_steps", self.test_steps),
            ("test_episodes", self.test_episodes),
            ("score_steps", self.score_steps),
            ("explore_hold", self.explore_hold),
            ("ensemble", self.ensemble),
        ];
        for (name, v) in at_least_one {
            if v == 0 {
                return Err(Error::invalid(format!("{name} must be at least 1, got 0")));
            }
        }
        if let Some(bad) = self
            .blur_candidates
            .iter()
            .find(|b| !(b.is_finite() && **b >= 0.0))
        {
            return Err(Error::invalid(format!(
                "blur_candidates are blurs of 0 or more pixels, got {bad}"
            )));
        }
        if self.score_steps > self.test_steps {
            return Err(Error::invalid(format!(
                "score_steps ({}) cannot exceed test_steps ({})",
                self.score_steps, self.test_steps
            )));
        }
        if self.refit_steps > 0 && self.model_choice.runs_data_episodes() {
            return Err(Error::invalid(format!(
                "refit_steps ({}) needs model_choice = \"retrained\" or \"better-prediction\": \
                 \"{}\" judges the models by data episodes it runs itself, which refits would \
                 change",
                self.refit_steps,
                self.model_choice.name()
            )));
        }
        if self.refit_steps > 0 && self.ensemble > 1 {
            return Err(Error::invalid(format!(
                "refit_steps ({}) needs ensemble = 1: a refit trains one model, not {} members",
                self.refit_steps, self.ensemble
            )));
        }
        let section =
            |name: &str, r: Result<()>| r.map_err(|e| Error::invalid(format!("{name}.{e}")));
        section("system", self.system.validate())?;
        section("ddm", self.ddm.validate())?;
        section("train", self.train.validate())?;
        section("nmpc", self.nmpc.validate())?;
        section("reward", self.reward.validate())?;
        Ok(())
    }

    /// Frames recorded per trial: each episode records its start frame and one per step.
    pub fn frames_per_trial(&self) -> usize {
        self.episodes_per_trial * (self.episode_steps + 1)
    }
}
