//! The NMPC controller: at each frame, solve eq. 7 from the latest two features and apply the
//! first torque (or, with probability ε, a random one).

use std::time::{Duration, Instant};

use rand::Rng;

use super::{
    minimize_bounded, Ensemble, LatentModel, MlpPredictor, NmpcConfig, NmpcProblem, SolveReport,
    SolverSettings,
};
use crate::nn::Mlp;
use crate::{Error, Result};

/// What the controller did at one control step.
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    /// The torques to apply, one per joint, inside `±u_max`.
    pub torques: Vec<f64>,
    /// Whether they were drawn at random (the ε of ε-greedy) rather than planned.
    pub random: bool,
    /// The kept solve's report; `None` for a random action, for which nothing is solved.
    pub solve: Option<SolveReport>,
    /// Wall time of all solves of this step (several with multi-start).
    pub elapsed: Duration,
}

/// A planned torque sequence and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// `u_0 … u_{K−1}`, step-major (`K · n_u` values).
    pub torques: Vec<f64>,
    /// One report per initial sequence tried, in the order tried.
    pub solves: Vec<SolveReport>,
    /// Index into `solves` of the kept (lowest-cost) solution.
    pub best: usize,
}

/// Receding-horizon control on a latent model (Algorithm 1's "ε-greedy NMPC policy").
///
/// Warm start: each solve starts from the previous plan shifted by one period, its last step
/// repeated, because the optimum moves little between frames. The first solve of an episode
/// starts from a random sequence instead: at rest, with a model symmetric about "down", the
/// gradient at the zero sequence is exactly zero and L-BFGS-B would stop there (design §8).
/// With `multi_start`, the constant sequences `±u_max` are tried too and the best kept.
///
/// The controller remembers the torques its last [`NmpcController::act`] returned, planned or
/// random, and gives them to the problem as `u_{−1}`, the torque applied over the period
/// that just ended, for a predictor that takes it (see [`LatentModel`]). It keeps torques
/// inside `±u_max`, so they are what the system applied; [`NmpcController::reset`] sets them
/// to zero, as for a system at rest.
///
/// ## Reference
/// Paper §4.1 (apply `u_0*`, re-plan at the next frame), §4.2 and Algorithm 1 (ε-greedy);
/// design §6, §8.
#[derive(Clone)]
pub struct NmpcController<M: LatentModel = Ensemble<MlpPredictor>> {
    problem: NmpcProblem<M>,
    settings: SolverSettings,
    multi_start: bool,
    samples: usize,
    sample_hold: usize,
    epsilon: f64,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The last plan, aligned so that its first step is due now; `None` at an episode start.
    plan: Option<Vec<f64>>,
    /// The torques the last `act` returned, zero at an episode start.
    u_prev: Vec<f64>,
    z_prev: Vec<f64>,
    z_now: Vec<f64>,
}

impl NmpcController<MlpPredictor> {
    /// The controller the learning loop uses: the learned `predictor` (input
    /// `[z_prev, z_now, u/u_max]`, or `[z_prev, z_now, u_prev/u_max, u/u_max]`, see
    /// [`MlpPredictor::new`] and [`PredictorInput`](crate::ddm::PredictorInput)), torque
    /// limits `u_max` (N·m), and `z_ref`, the encoding of the target frame.
    pub fn from_predictor(
        predictor: &Mlp,
        u_max: &[f64],
        z_ref: Vec<f32>,
        config: &NmpcConfig,
    ) -> Result<Self> {
        let model = MlpPredictor::new(predictor, u_max)?;
        Self::from_model(model, u_max, z_ref, config)
    }

    fn from_model(
        model: MlpPredictor,
        u_max: &[f64],
        z_ref: Vec<f32>,
        config: &NmpcConfig,
    ) -> Result<Self> {
        let z_ref: Vec<f64> = z_ref.into_iter().map(f64::from).collect();
        NmpcController::new(model, u_max, &z_ref, config)
    }
}

impl NmpcController<Ensemble<MlpPredictor>> {
    /// The controller of a learned model toward `target`, the goal frame (`None` for a
    /// system without one): the model's predictor as its configuration says it predicts
    /// ([`MlpPredictor::predicting_change`]), beside its companions' where it has any, which
    /// then plan on the mean of their costs ([`Ensemble`], design §6).
    ///
    /// The cost's terms are `config.cost`'s for this goal and model
    /// ([`CostTerms::resolve`](super::CostTerms::resolve)): the predicted reward where they
    /// ask for it, the goal's distance where they ask for that.
    pub fn from_ddm(
        ddm: &crate::ddm::Ddm,
        target: Option<&[f32]>,
        config: &NmpcConfig,
    ) -> Result<Self> {
        let (with_goal, with_reward) = config
            .cost
            .resolve(target.is_some(), ddm.reward().is_some())?;
        let predictors = ddm
            .members()
            .map(|m| {
                MlpPredictor::new(m.predictor(), m.u_max())
                    .map(|p| p.predicting_change(m.config().predict_change))
            })
            .collect::<Result<Vec<_>>>()?;
        let model = Ensemble::new(predictors)?;
        let z_ref: Vec<f64> = match target {
            Some(frame) => ddm.plan_features(frame),
            None => vec![0.0; model.n_z()],
        }
        .into_iter()
        .map(f64::from)
        .collect();
        let mut controller = NmpcController::new(model, ddm.u_max(), &z_ref, config)?;
        if with_reward {
            let heads = ddm
                .members()
                .map(|m| {
                    m.reward()
                        .map(|head| (head, m.z_dim()))
                        .ok_or_else(|| Error::invalid("a companion lacks the reward head"))
                })
                .collect::<Result<Vec<_>>>()?;
            controller.problem =
                controller
                    .problem
                    .with_rewards(&heads, config.reward_weight, with_goal)?;
        }
        // Over one member the mean is that member's cost exactly (each term times 1.0).
        controller.problem = controller.problem.averaged_over(ddm.members().count())?;
        Ok(controller)
    }
}

impl<M: LatentModel> NmpcController<M> {
    /// A controller for any [`LatentModel`].
    pub fn new(model: M, u_max: &[f64], z_ref: &[f64], config: &NmpcConfig) -> Result<Self> {
        config.validate()?;
        let (n_z, n_u) = (model.n_z(), model.n_u());
        let problem = NmpcProblem::new(model, config.horizon, config.lambda, u_max, z_ref)?
            .with_rate_weight(config.rate_weight)?;
        let (lower, upper) = problem.bounds();
        Ok(NmpcController {
            problem,
            settings: config.solver_settings(),
            multi_start: config.multi_start,
            samples: config.samples,
            sample_hold: config.sample_hold,
            epsilon: config.epsilon,
            lower,
            upper,
            plan: None,
            u_prev: vec![0.0; n_u],
            z_prev: vec![0.0; n_z],
            z_now: vec![0.0; n_z],
        })
    }

    /// Forgets the plan and the last torques: the next solve starts afresh, as at the start
    /// of an episode from rest.
    pub fn reset(&mut self) {
        self.plan = None;
        self.u_prev.fill(0.0);
    }

    /// Changes ε, e.g. to 0 for a greedy test episode.
    pub fn set_epsilon(&mut self, epsilon: f64) -> Result<()> {
        if !(0.0..=1.0).contains(&epsilon) {
            return Err(Error::invalid(format!(
                "epsilon must be between 0 and 1, got {epsilon}"
            )));
        }
        self.epsilon = epsilon;
        Ok(())
    }

    /// The torques the last [`NmpcController::act`] returned (zero after a reset): the
    /// `u_{−1}` of the next solve.
    pub fn last_torques(&self) -> &[f64] {
        &self.u_prev
    }

    /// The NMPC problem, e.g. for the predictions of the last solve.
    pub fn problem(&self) -> &NmpcProblem<M> {
        &self.problem
    }

    /// One control step from the encoder's features of the previous and the current frame:
    /// with probability ε a uniform random torque in the bounds, otherwise the first torque
    /// of the planned sequence. Either is remembered as the next step's previous torque.
    pub fn act<R: Rng + ?Sized>(
        &mut self,
        z_prev: &[f32],
        z_now: &[f32],
        rng: &mut R,
    ) -> Result<Action> {
        let n_z = self.problem.n_z();
        for (name, z) in [("z_prev", z_prev), ("z_now", z_now)] {
            if z.len() != n_z {
                return Err(Error::invalid(format!(
                    "{name} must have {n_z} value(s), got {}",
                    z.len()
                )));
            }
        }
        let widen = |dst: &mut Vec<f64>, src: &[f32]| {
            dst.iter_mut()
                .zip(src)
                .for_each(|(d, &s)| *d = f64::from(s))
        };
        // Borrow the buffers out of `self` for the call, and put them back.
        let (mut prev, mut now) = (
            std::mem::take(&mut self.z_prev),
            std::mem::take(&mut self.z_now),
        );
        widen(&mut prev, z_prev);
        widen(&mut now, z_now);
        let action = self.act_f64(&prev, &now, rng);
        (self.z_prev, self.z_now) = (prev, now);
        action
    }

    /// [`NmpcController::act`] for `f64` features (e.g. the oracle's exact ones).
    pub(crate) fn act_f64<R: Rng + ?Sized>(
        &mut self,
        z_prev: &[f64],
        z_now: &[f64],
        rng: &mut R,
    ) -> Result<Action> {
        let n_u = self.problem.n_u();
        if self.epsilon > 0.0 && rng.random::<f64>() < self.epsilon {
            // Keep the plan aligned with time so the next solve still warm-starts well.
            if let Some(plan) = self.plan.as_mut() {
                shift_one_period(plan, n_u);
            }
            let torques: Vec<f64> = self
                .problem
                .u_max()
                .iter()
                .map(|&u| rng.random_range(-u..=u))
                .collect();
            self.u_prev.copy_from_slice(&torques);
            return Ok(Action {
                torques,
                random: true,
                solve: None,
                elapsed: Duration::ZERO,
            });
        }
        let started = Instant::now();
        let plan = self.plan(z_prev, z_now, rng)?;
        self.u_prev.copy_from_slice(&plan.torques[..n_u]);
        Ok(Action {
            torques: plan.torques[..n_u].to_vec(),
            random: false,
            solve: Some(plan.solves[plan.best]),
            elapsed: started.elapsed(),
        })
    }

    /// Solves eq. 7 from the features `(z_{−1}, z_0)` and the torques the last `act` returned,
    /// and keeps the solution as the next warm start; `rng` draws the first initial sequence
    /// of an episode. Planning alone applies nothing, so it leaves the last torques as they are.
    pub fn plan<R: Rng + ?Sized>(
        &mut self,
        z_prev: &[f64],
        z_now: &[f64],
        rng: &mut R,
    ) -> Result<Plan> {
        self.problem.set_features(z_prev, z_now, &self.u_prev)?;
        let n_u = self.problem.n_u();
        let first = match self.plan.take() {
            Some(mut previous) => {
                shift_one_period(&mut previous, n_u);
                previous
            }
            None => self
                .lower
                .iter()
                .zip(&self.upper)
                .map(|(&lo, &hi)| rng.random_range(lo..=hi))
                .collect(),
        };
        let first = self.cheapest_of_samples(first, rng)?;
        let mut starts = vec![first];
        if self.multi_start {
            starts.push(self.upper.clone());
            starts.push(self.lower.clone());
        }
        let mut best: Option<(Vec<f64>, usize, f64)> = None;
        let mut solves = Vec::with_capacity(starts.len());
        for start in &starts {
            let solution = minimize_bounded(
                &mut self.problem,
                start,
                &self.lower,
                &self.upper,
                &self.settings,
            )?;
            if best.as_ref().is_none_or(|b| solution.report.cost < b.2) {
                best = Some((solution.x, solves.len(), solution.report.cost));
            }
            solves.push(solution.report);
        }
        let (torques, best, _) =
            best.ok_or_else(|| Error::invalid("no initial sequence to solve from"))?;
        self.plan = Some(torques.clone());
        Ok(Plan {
            torques,
            solves,
            best,
        })
    }
}

impl<M: LatentModel> NmpcController<M> {
    /// `start`, or the cheapest of the configured number of random sequences where one costs
    /// less: each torque uniform in its bounds and held for `sample_hold` periods.
    fn cheapest_of_samples<R: Rng + ?Sized>(
        &mut self,
        start: Vec<f64>,
        rng: &mut R,
    ) -> Result<Vec<f64>> {
        if self.samples == 0 {
            return Ok(start);
        }
        let n_u = self.problem.n_u();
        let mut best_cost = self.problem.cost(&start)?;
        let mut best = start;
        let mut sample = vec![0.0; best.len()];
        for _ in 0..self.samples {
            for i in 0..sample.len() {
                let (k, j) = (i / n_u, i % n_u);
                sample[i] = if k % self.sample_hold == 0 {
                    rng.random_range(self.lower[i]..=self.upper[i])
                } else {
                    sample[(k - 1) * n_u + j]
                };
            }
            let cost = self.problem.cost(&sample)?;
            if cost < best_cost {
                best_cost = cost;
                best.copy_from_slice(&sample);
            }
        }
        Ok(best)
    }
}

/// Drops the step just applied and repeats the last one: `[u_1, …, u_{K−1}, u_{K−1}]`.
fn shift_one_period(plan: &mut [f64], n_u: usize) {
    let len = plan.len();
    if len > n_u {
        plan.copy_within(n_u.., 0);
        plan.copy_within(len - 2 * n_u..len - n_u, len - n_u);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A predictor that ignores its inputs (zero weights): every sequence predicts the same
    /// features, so a sequence's cost is its torque penalty plus a constant.
    fn blind_controller(samples: usize, sample_hold: usize) -> NmpcController<MlpPredictor> {
        let mlp = Mlp::zeros(&[5, 8, 8, 2]);
        let config = NmpcConfig {
            horizon: 6,
            samples,
            sample_hold,
            epsilon: 0.0,
            ..NmpcConfig::default()
        };
        NmpcController::from_predictor(&mlp, &[6.0], vec![0.5, -0.5], &config).unwrap()
    }

    #[test]
    fn sampled_starts_keep_the_cheapest_of_the_warm_start_and_the_samples() {
        let mut controller = blind_controller(16, 2);
        let start = vec![5.0, -5.0, 5.0, -5.0, 5.0, -5.0];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let chosen = controller
            .cheapest_of_samples(start.clone(), &mut rng)
            .unwrap();
        let start_cost = controller.problem.cost(&start).unwrap();
        let chosen_cost = controller.problem.cost(&chosen).unwrap();
        assert!(
            chosen_cost < start_cost,
            "{chosen_cost} against {start_cost}"
        );
        // Held for two periods, inside the bounds.
        for pair in chosen.chunks_exact(2) {
            assert_eq!(pair[0], pair[1], "{chosen:?}");
        }
        assert!(chosen.iter().all(|u| u.abs() <= 6.0));
        // No sample beats the one kept: replay the stream and compare every draw.
        let mut replay = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..16 {
            let draw: Vec<f64> = (0..3)
                .map(|_| replay.random_range(-6.0..=6.0))
                .flat_map(|u| [u, u])
                .collect();
            assert!(controller.problem.cost(&draw).unwrap() >= chosen_cost);
        }
        // A start cheaper than any sample is kept as it is.
        let zero = vec![0.0; 6];
        let kept = controller
            .cheapest_of_samples(zero.clone(), &mut rng)
            .unwrap();
        assert_eq!(kept, zero);
    }

    #[test]
    fn without_samples_the_start_is_untouched_and_nothing_is_drawn() {
        let mut controller = blind_controller(0, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let start = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(
            controller
                .cheapest_of_samples(start.clone(), &mut rng)
                .unwrap(),
            start
        );
        let mut fresh = ChaCha8Rng::seed_from_u64(9);
        assert_eq!(rng.random::<u64>(), fresh.random::<u64>());
    }
}
