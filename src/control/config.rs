//! The NMPC settings a run is configured with (embedded in the run config of `p2t learn`).

use serde::{Deserialize, Serialize};

use super::SolverSettings;
use crate::{Error, Result};

/// Settings of the latent NMPC controller; independent of any seed (the random draws come
/// from the generator passed to [`NmpcController::act`](super::NmpcController::act)).
///
/// ## Reference
/// Paper §5 (K = 15, λ = 0.01, ε = 0.2); design §6, §8 (warm start, non-zero first start).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NmpcConfig {
    /// Prediction horizon K in control periods (paper: 15; each preset's in the table of
    /// presets, `learn/presets.rs`).
    pub horizon: usize,
    /// Weight λ of the torque penalty λ Σ‖u_k‖², torques in N·m (paper: 0.01).
    pub lambda: f64,
    /// Weight μ of a penalty on the predicted features' steps, `μ Σ ‖ẑ_k − ẑ_{k−1}‖²` (0, the
    /// paper's eq. 7, for every preset but the cart-pole): the rate cost a single frame's
    /// features lack, so that a plan arrives at the target slowly enough to stay (design §6).
    pub rate_weight: f64,
    /// Most L-BFGS-B iterations per solve (default [`REAL_TIME_MAX_ITER`]).
    pub max_iter: usize,
    /// Stop a solve when the largest bound-clipped gradient component is at most this
    /// (scipy's `pgtol`).
    pub gradient_tolerance: f64,
    /// Stop a solve when a step lowers the cost by at most this times `max(|J|, 1)`
    /// (scipy's `factr · ε`).
    pub cost_tolerance: f64,
    /// Curvature pairs L-BFGS-B keeps (scipy's `m`).
    pub memory: usize,
    /// Also solve from the two constant full-torque sequences `±u_max` and keep the best of
    /// the three solutions (a guard against poor local minima, at three times the cost).
    pub multi_start: bool,
    /// Random torque sequences whose cost is compared with the warm start before each solve;
    /// the cheapest is where L-BFGS-B starts (0: none, the warm start alone). A sampling
    /// planner's global look that the gradient refines: from rest a plan that pumps is far
    /// from the warm start, past a ridge of higher cost (design §6).
    pub samples: usize,
    /// Periods each torque of a sampled sequence is held for: held torques pump where
    /// white noise cancels out.
    pub sample_hold: usize,
    /// Probability ε of applying a uniform random torque instead of the NMPC torque
    /// (paper: 0.2 while collecting data; 0 for test episodes).
    pub epsilon: f64,
    /// What the plan's cost is made of: the goal frame's feature distance, the predicted
    /// reward, or both ([`CostTerms`]). A configuration written before this existed meant
    /// the goal alone.
    #[serde(default = "CostTerms::goal_only")]
    pub cost: CostTerms,
    /// Weight of the predicted reward where the cost uses it: the plan's cost is reduced by
    /// `reward_weight · s · Σ_k r̂_k`, with `r̂` the reward in units of its spread over the
    /// data and `s` the goal cost's mean over the data (1 without a goal), so that at 1 a
    /// standard deviation of reward weighs as much as the goal cost's mean (design §6.2).
    pub reward_weight: f64,
}

/// The terms of the plan's cost, chosen by the sources of information a system gives.
///
/// - `goal`: `Σ‖ẑ_k − z_ref‖²`, the distance to the goal frame's features (the paper's eq. 7);
/// - `reward`: minus the reward head's predicted reward ([`crate::ddm::RewardHead`]);
/// - `goal+reward`: both, weighted by `reward_weight`;
/// - `auto`: the goal frame where the system gives one, else the reward (a system with no
///   image of its goal). With both given it keeps the goal alone: `goal+reward` improved
///   Pendulum-v1's final return on the tuning seeds but not its steps to −200, and is not
///   measured on dm_control (docs/results.md, "The reward beside the goal").
///
/// Each adds the torque penalty `λ Σ‖u_k‖²` and the rate penalty as configured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CostTerms {
    #[serde(rename = "goal")]
    Goal,
    #[serde(rename = "reward")]
    Reward,
    #[serde(rename = "goal+reward")]
    GoalAndReward,
    #[serde(rename = "auto")]
    Auto,
}

impl CostTerms {
    /// `goal`: what a configuration without the key meant.
    pub fn goal_only() -> Self {
        CostTerms::Goal
    }

    /// Whether the goal term and the reward term are used, for a system with a goal frame
    /// (`has_goal`) and a model with a reward head (`has_reward`); an error naming what is
    /// missing where the terms ask for something there is not.
    pub fn resolve(self, has_goal: bool, has_reward: bool) -> Result<(bool, bool)> {
        let (goal, reward) = match self {
            CostTerms::Goal => (true, false),
            CostTerms::Reward => (false, true),
            CostTerms::GoalAndReward => (true, true),
            CostTerms::Auto => (has_goal, !has_goal && has_reward),
        };
        if !goal && !reward {
            return Err(Error::invalid(
                "nothing to steer by: the system gives no goal frame, and the model has no \
                 reward head (the system reports no reward that varies)",
            ));
        }
        if goal && !has_goal {
            return Err(Error::invalid(format!(
                "nmpc.cost = \"{}\" needs a goal frame, and the system gives none (set \
                 nmpc.cost = \"reward\" or \"auto\")",
                self.name()
            )));
        }
        if reward && !has_reward {
            return Err(Error::invalid(format!(
                "nmpc.cost = \"{}\" needs the reward, and the model has no reward head: the \
                 system reports no reward that varies (set nmpc.cost = \"goal\")",
                self.name()
            )));
        }
        Ok((goal, reward))
    }

    /// The name a configuration gives it.
    pub fn name(self) -> &'static str {
        match self {
            CostTerms::Goal => "goal",
            CostTerms::Reward => "reward",
            CostTerms::GoalAndReward => "goal+reward",
            CostTerms::Auto => "auto",
        }
    }
}

/// The default iteration cap of one NMPC solve.
///
/// Each solve starts from the previous plan, so the optimisation continues across control
/// periods (a "real-time iteration" scheme): a solve need not converge to scipy's tolerances
/// within one period; capped at 20 a solve costs about 25 evaluations, under 1 ms for one link,
/// and first successes stayed as uncapped (docs/results.md, `nmpc.max_iter`).
pub const REAL_TIME_MAX_ITER: usize = 20;

impl Default for NmpcConfig {
    fn default() -> Self {
        let solver = SolverSettings::default();
        NmpcConfig {
            horizon: 15,
            lambda: 0.01,
            rate_weight: 0.0,
            max_iter: REAL_TIME_MAX_ITER,
            gradient_tolerance: solver.gradient_tolerance,
            cost_tolerance: solver.cost_tolerance,
            memory: solver.memory,
            multi_start: false,
            samples: 0,
            sample_hold: 2,
            epsilon: 0.2,
            cost: CostTerms::Goal,
            reward_weight: 1.0,
        }
    }
}

impl NmpcConfig {
    /// These settings under `key=value` overrides with the keys of a run's `config.toml`
    /// (`nmpc.max_iter=20`), validated: what `p2t control --set` and Python's
    /// `Controller(overrides=…)` take, in the dialect of `p2t learn --set`.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<NmpcConfig> {
        /// The `nmpc` section of a run's configuration, alone.
        #[derive(Serialize, Deserialize)]
        struct Section {
            nmpc: NmpcConfig,
        }
        let section = Section { nmpc: self.clone() };
        let config = crate::config::apply_overrides(&section, overrides)?.nmpc;
        config
            .validate()
            .map_err(|e| Error::invalid(format!("nmpc.{e}")))?;
        Ok(config)
    }

    /// Rejects settings the method cannot run with, naming the field.
    pub fn validate(&self) -> Result<()> {
        if self.horizon == 0 {
            return Err(Error::invalid("horizon must be at least 1, got 0"));
        }
        if self.max_iter == 0 {
            return Err(Error::invalid("max_iter must be at least 1, got 0"));
        }
        if self.memory == 0 {
            return Err(Error::invalid("memory must be at least 1, got 0"));
        }
        if self.sample_hold == 0 {
            return Err(Error::invalid("sample_hold must be at least 1, got 0"));
        }
        for (name, value) in [
            ("lambda", self.lambda),
            ("rate_weight", self.rate_weight),
            ("reward_weight", self.reward_weight),
            ("gradient_tolerance", self.gradient_tolerance),
            ("cost_tolerance", self.cost_tolerance),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::invalid(format!(
                    "{name} must be finite and ≥ 0, got {value}"
                )));
            }
        }
        if !(0.0..=1.0).contains(&self.epsilon) {
            return Err(Error::invalid(format!(
                "epsilon must be between 0 and 1, got {}",
                self.epsilon
            )));
        }
        Ok(())
    }

    /// The solver's stopping rules.
    pub fn solver_settings(&self) -> SolverSettings {
        SolverSettings {
            max_iter: self.max_iter,
            gradient_tolerance: self.gradient_tolerance,
            cost_tolerance: self.cost_tolerance,
            memory: self.memory,
        }
    }
}
