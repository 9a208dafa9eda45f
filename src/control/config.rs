//! The NMPC settings a run is configured with (embedded in the run config of `p2t learn`).

use serde::{Deserialize, Serialize};

use super::SolverSettings;
use crate::env::Preset;
use crate::{Error, Result};

/// Settings of the latent NMPC controller; independent of any seed (the random draws come
/// from the generator passed to [`NmpcController::act`](super::NmpcController::act)).
///
/// ## Reference
/// Paper §5 (K = 15, λ = 0.01, ε = 0.2); design §6, §8 (warm start, non-zero first start).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NmpcConfig {
    /// Prediction horizon K in control periods (paper: 15; 8 for `pendulum-swingup`, see
    /// [`NmpcConfig::for_preset`]).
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
}

/// The default iteration cap of one NMPC solve.
///
/// Each solve starts from the previous plan, so the optimisation continues across control
/// periods (a "real-time iteration" scheme): a solve need not converge to scipy's tolerances
/// within one period. With trained predictors an uncapped solve took a median of 70–100
/// iterations and 140–220 evaluations, creeping along flat valleys; capped at 20 it takes
/// about 25 evaluations, under 1 ms for one link. Replayed on models that succeed, the test
/// errors stayed within 0.25° (one link) and 0.7° (two links) of the uncapped ones, and in
/// `p2t learn` (seeds 1–5) the first successes were the same on `pendulum`, earlier on
/// `pendulum-gravity`, and all by trial 4 on `double-pendulum` (docs/results.md, `nmpc.max_iter`).
pub const REAL_TIME_MAX_ITER: usize = 20;

/// The double pendulum's iteration cap: twice [`REAL_TIME_MAX_ITER`].
///
/// Its early models need the better-converged plans. Six trial-2 models (seeds 1, 4 and 5 of
/// two screening runs, each replayed from 10 controller seeds) failed 43 of 60 episodes with
/// solves of 20, most holding the arm 10–13° off the top, against 17 of 60 with 40 and 15 with
/// 60. In `p2t learn`, seeds 1–10 first succeeded at trial 2 six times against twice (24
/// trials to a first success in all, against 29), and 45 of their 46 later trials stayed
/// within 10° (`studies/double_iterations.toml`; docs/results.md, "The double pendulum"). A decision
/// takes about 2 ms more: seed 1's run took 3 min 42 s against 3 min 23 s.
pub(crate) const DOUBLE_PENDULUM_MAX_ITER: usize = 40;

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

    /// The controller for a preset: the paper's (the default) everywhere except under
    /// gravity, `pendulum-swingup` and `pendulum-gravity`, which plan over K = 8 periods
    /// (1.6 s) instead of 15 (3 s).
    ///
    /// Why shorter there: the rod must arrive at "up" slowly enough to be caught, and near
    /// that unstable equilibrium a prediction error grows about 2.1-fold per period
    /// (`e^{s·dt}`, with `s = 3.7 s⁻¹` the upright rod's unstable eigenvalue), so a learned
    /// model's open-loop predictions along the swing-up are 5.5–9.1° off 5 periods ahead but
    /// 52–83° 10 ahead and 91–123° 15 ahead (five models after 10 trials). A 3-s plan is then
    /// mostly ranked by noise. Eight periods
    /// still span a swing (the small-angle period is 1.64 s): on the true dynamics K = 7–12
    /// pump the rod up as K = 15 does, two learned models that fail at K = 15 hold it within
    /// 0.6° at K = 7–8, and in `p2t learn` seeds 1–4 first succeed at trials 4, 3, 4, 3,
    /// where with K = 15 seeds 1–2 never did in 10 trials (design §8.2).
    ///
    /// `pendulum-gravity` plans over 8 periods too: its rod is as unstable at the top, and
    /// with K = 8 seeds 1–5 first succeed at trials 2, 3, 2, 5, 2 and all 36 later trials stay
    /// below 1.2°, where with K = 15 they first succeed at 4, 4, 4, 8, 3 and 4 of 27 later
    /// trials lose the top (`studies/gravity_horizon.toml`).
    ///
    /// `double-pendulum` solves for up to [`DOUBLE_PENDULUM_MAX_ITER`] iterations instead of
    /// 20: its early models hold the arm up only with the better-converged plans.
    pub fn for_preset(preset: Preset) -> Self {
        match preset {
            Preset::PendulumSwingup | Preset::PendulumGravity | Preset::CartpoleSwingup => {
                NmpcConfig {
                    horizon: 8,
                    ..NmpcConfig::default()
                }
            }
            Preset::DoublePendulum => NmpcConfig {
                max_iter: DOUBLE_PENDULUM_MAX_ITER,
                ..NmpcConfig::default()
            },
            Preset::Pendulum => NmpcConfig::default(),
        }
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
