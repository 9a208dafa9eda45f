//! The NMPC problem of eq. 7: cost of a torque sequence under a latent model, and its exact
//! gradient by reverse mode through the rollout. It knows nothing of the optimiser.

use super::{Ensemble, EnsembleTape, LatentModel, MlpPredictor, MlpTape, Objective};
use crate::ddm::RewardHead;
use crate::{Error, Result};

/// `J(u) = Σ_{k=1..K} ‖ẑ_k − z_ref‖² + λ Σ_{k=0..K−1} ‖u_k‖²`, with `ẑ_{k+1} =
/// f(ẑ_{k−1}, ẑ_k, u_{k−1}, u_k)` rolled out from the two latest features `(z_{−1}, z_0)`
/// and the torque `u_{−1}` applied over the period between them.
///
/// `u_{−1}` is a fixed input, like the features; from step 1 on, a step's previous torque is
/// the decision variable of the step before, so the gradient with respect to `u_k` collects
/// the paths through steps `k` and `k + 1`. A model that ignores the previous torque (the
/// paper's, see [`LatentModel`]) contributes nothing along the second.
///
/// The decision variable is the horizon's torques, step-major (`u[k·n_u + j]` is torque `j` at
/// step `k`), in physical units (N·m); the bounds are `|u| ≤ u_max`. Every buffer the
/// rollout and the adjoint touch is allocated here, once: an evaluation allocates nothing.
///
/// The paper writes the state sum over `k = 0..K−1`; `ẑ_0 = z_0` does not depend on the
/// torques, so we follow design §6 and sum the predictions `k = 1..K` instead, which also
/// rewards the last torque.
///
/// ## Reference
/// Paper eq. 7 and §4.1; design §6 (K = 15, λ = 0.01, exact reverse-mode gradient).
#[derive(Clone)]
pub struct NmpcProblem<M: LatentModel> {
    model: M,
    horizon: usize,
    lambda: f64,
    /// Weight μ of the feature-rate penalty `μ Σ_{k=1..K} ‖ẑ_k − ẑ_{k−1}‖²` (0: eq. 7 as is).
    rate_weight: f64,
    u_max: Vec<f64>,
    z_ref: Vec<f64>,
    /// Features `z_{−1}, z_0, ẑ_1 … ẑ_K`, one row of `n_z` each: row `k + 1` holds `z_k`.
    z: Vec<f64>,
    /// `u_{−1}`, the torque applied over the period that ended at `z_0`.
    u_prev: Vec<f64>,
    /// `∂J/∂z_k` in the same layout.
    adjoint: Vec<f64>,
    /// `∂J/∂u_{−1}`, which the reverse sweep computes but nobody decides: scratch.
    g_u_prev: Vec<f64>,
    tapes: Vec<M::Tape>,
    /// Weight of the goal term `Σ‖ẑ_k − z_ref‖²` (1, or 0 in a plan on the reward alone).
    goal_weight: f64,
    /// The predicted reward's term, where the cost has one.
    reward: Option<RewardTerm>,
}

/// The predicted reward's part of the cost, `−Σ_j w_j Σ_{k=0..K−1} r̂_j(ẑ_k, ẑ_{k+1}, u_k)`,
/// with `r̂_j` member `j`'s reward head's standardised output on its own slice of the feature
/// and `ẑ_0 = z_0` (design §6.2); one head per member of an ensemble (design §6).
#[derive(Clone)]
struct RewardTerm {
    /// The heads' networks on the predictor's kernels: each one's `z_prev` slot takes its
    /// member's `ẑ_k`, its `z_now` slot `ẑ_{k+1}`.
    heads: Ensemble<MlpPredictor>,
    /// `w_j`, one per head.
    weights: Vec<f64>,
    /// `−w_j`: `∂J/∂r̂_j`, what the reverse sweep sends into each head.
    adjoints: Vec<f64>,
    /// The heads' outputs at one step, one value each.
    rewards: Vec<f64>,
    /// Each head's `Σ_k r̂_j` over the horizon so far, weighted once at the end as one
    /// head's sum always was.
    sums: Vec<f64>,
    tapes: Vec<EnsembleTape<MlpTape>>,
}

impl<M: LatentModel> NmpcProblem<M> {
    /// The problem for `model` with horizon `K`, torque weight `λ`, limits `u_max` (N·m, one
    /// per torque) and target feature `z_ref`; the initial features and the last torque are
    /// zero until [`NmpcProblem::set_features`].
    pub fn new(
        model: M,
        horizon: usize,
        lambda: f64,
        u_max: &[f64],
        z_ref: &[f64],
    ) -> Result<Self> {
        let (n_z, n_u) = (model.n_z(), model.n_u());
        if horizon == 0 {
            return Err(Error::invalid("horizon must be at least 1, got 0"));
        }
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(Error::invalid(format!(
                "lambda must be finite and ≥ 0, got {lambda}"
            )));
        }
        if u_max.len() != n_u {
            return Err(Error::invalid(format!(
                "the model takes {n_u} torque(s) but {} torque limit(s) were given",
                u_max.len()
            )));
        }
        if let Some(&bad) = u_max.iter().find(|&&u| !(u.is_finite() && u > 0.0)) {
            return Err(Error::invalid(format!(
                "u_max must be finite and > 0, got {bad}"
            )));
        }
        let tapes = (0..horizon).map(|_| model.new_tape()).collect();
        let mut problem = NmpcProblem {
            model,
            horizon,
            lambda,
            rate_weight: 0.0,
            u_max: u_max.to_vec(),
            z_ref: vec![0.0; n_z],
            z: vec![0.0; (horizon + 2) * n_z],
            u_prev: vec![0.0; n_u],
            adjoint: vec![0.0; (horizon + 2) * n_z],
            g_u_prev: vec![0.0; n_u],
            tapes,
            goal_weight: 1.0,
            reward: None,
        };
        problem.set_reference(z_ref)?;
        Ok(problem)
    }

    /// The same problem with the feature-rate penalty `μ Σ_{k=1..K} ‖ẑ_k − ẑ_{k−1}‖²` added
    /// (`ẑ_0 = z_0`, the current frame's features): the cost a frame's features lack of the
    /// system's rates, as the oracle's rate features carry (design §6).
    pub fn with_rate_weight(mut self, rate_weight: f64) -> Result<Self> {
        if !(rate_weight.is_finite() && rate_weight >= 0.0) {
            return Err(Error::invalid(format!(
                "rate_weight must be finite and ≥ 0, got {rate_weight}"
            )));
        }
        self.rate_weight = rate_weight;
        Ok(self)
    }

    /// The same problem with the reward head's term `−reward_weight · s · Σ_k r̂(ẑ_k, ẑ_{k+1},
    /// u_k)` (`s`, the head's goal scale; `r̂`, standardised), and the goal term kept where
    /// `with_goal` or dropped. The head must read this problem's features and torques.
    pub fn with_reward(
        self,
        head: &RewardHead,
        reward_weight: f64,
        with_goal: bool,
    ) -> Result<Self> {
        let n_z = self.n_z();
        self.with_rewards(&[(head, n_z)], reward_weight, with_goal)
    }

    /// [`NmpcProblem::with_reward`] for an ensemble's members: `heads` holds each member's
    /// reward head with the width of that member's feature, in the order the members' features
    /// lie in this problem's, which they must fill.
    pub fn with_rewards(
        mut self,
        heads: &[(&RewardHead, usize)],
        reward_weight: f64,
        with_goal: bool,
    ) -> Result<Self> {
        if !(reward_weight.is_finite() && reward_weight >= 0.0) {
            return Err(Error::invalid(format!(
                "reward_weight must be finite and ≥ 0, got {reward_weight}"
            )));
        }
        let widths: usize = heads.iter().map(|(_, n_z)| n_z).sum();
        if widths != self.n_z() {
            return Err(Error::invalid(format!(
                "the reward heads read {widths} feature(s), the problem has {}",
                self.n_z()
            )));
        }
        let models = heads
            .iter()
            .map(|&(head, n_z)| {
                let input = RewardHead::input(n_z, self.n_u());
                MlpPredictor::with_layout(head.net(), &self.u_max, input)
            })
            .collect::<Result<Vec<_>>>()?;
        let heads_model = Ensemble::with_outputs(models, &vec![1; heads.len()])?;
        let tapes = (0..self.horizon).map(|_| heads_model.new_tape()).collect();
        self.goal_weight = if with_goal { 1.0 } else { 0.0 };
        let weights: Vec<f64> = heads
            .iter()
            .map(|(head, _)| reward_weight * head.goal_scale())
            .collect();
        self.reward = Some(RewardTerm {
            heads: heads_model,
            adjoints: weights.iter().map(|w| -w).collect(),
            weights,
            rewards: vec![0.0; heads.len()],
            sums: vec![0.0; heads.len()],
            tapes,
        });
        Ok(self)
    }

    /// The same problem with every state term (the goal's distance, the reward, the feature
    /// rate) divided by `members`: the mean of an ensemble's members' costs rather than their
    /// sum, so that the torque penalty weighs against it as against one model's (design §6).
    pub fn averaged_over(mut self, members: usize) -> Result<Self> {
        if members == 0 {
            return Err(Error::invalid("an average over no member"));
        }
        let share = 1.0 / members as f64;
        self.goal_weight *= share;
        self.rate_weight *= share;
        if let Some(term) = &mut self.reward {
            term.weights.iter_mut().for_each(|w| *w *= share);
            term.adjoints = term.weights.iter().map(|w| -w).collect();
        }
        Ok(self)
    }

    /// Sets the target feature `z_ref` (the encoding of the target frame).
    pub(crate) fn set_reference(&mut self, z_ref: &[f64]) -> Result<()> {
        self.check_feature(z_ref, "z_ref")?;
        self.z_ref.copy_from_slice(z_ref);
        Ok(())
    }

    /// Sets the two latest features `z_{−1}` (previous frame) and `z_0` (current frame), and
    /// `u_prev = u_{−1}`, the torques (N·m) applied between them: zero at an episode start,
    /// when the system starts at rest.
    pub fn set_features(&mut self, z_prev: &[f64], z_now: &[f64], u_prev: &[f64]) -> Result<()> {
        self.check_feature(z_prev, "z_prev")?;
        self.check_feature(z_now, "z_now")?;
        if u_prev.len() != self.n_u() {
            return Err(Error::invalid(format!(
                "u_prev must have {} value(s), got {}",
                self.n_u(),
                u_prev.len()
            )));
        }
        if !u_prev.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite(format!("u_prev {u_prev:?}")));
        }
        let n_z = self.n_z();
        self.z[..n_z].copy_from_slice(z_prev);
        self.z[n_z..2 * n_z].copy_from_slice(z_now);
        self.u_prev.copy_from_slice(u_prev);
        Ok(())
    }

    fn check_feature(&self, z: &[f64], name: &str) -> Result<()> {
        if z.len() != self.n_z() {
            return Err(Error::invalid(format!(
                "{name} must have {} value(s), got {}",
                self.n_z(),
                z.len()
            )));
        }
        if z.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(Error::NonFinite(format!("{name} {z:?}")))
        }
    }

    /// Feature dimension.
    pub fn n_z(&self) -> usize {
        self.model.n_z()
    }

    /// Torques per step.
    pub fn n_u(&self) -> usize {
        self.model.n_u()
    }

    /// Prediction horizon `K`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Number of decision variables, `K · n_u`.
    pub fn dim(&self) -> usize {
        self.horizon * self.n_u()
    }

    /// Torque limits, one per torque.
    pub fn u_max(&self) -> &[f64] {
        &self.u_max
    }

    /// The target feature.
    pub fn z_ref(&self) -> &[f64] {
        &self.z_ref
    }

    /// The torques `u_{−1}` of the last [`NmpcProblem::set_features`].
    pub fn u_prev(&self) -> &[f64] {
        &self.u_prev
    }

    /// The model, e.g. to inspect an oracle's simulator.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Lower and upper bounds of every decision variable, `∓u_max` repeated over the horizon.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let upper: Vec<f64> = (0..self.horizon)
            .flat_map(|_| self.u_max.iter().copied())
            .collect();
        let lower = upper.iter().map(|u| -u).collect();
        (lower, upper)
    }

    /// The predictions `ẑ_1 … ẑ_K` (row-major, `K × n_z`) of the last evaluation.
    pub fn predictions(&self) -> &[f64] {
        &self.z[2 * self.n_z()..]
    }

    /// The cost `J(u)` of eq. 7.
    pub fn cost(&mut self, u: &[f64]) -> Result<f64> {
        self.check_controls(u)?;
        self.rollout(u)
    }

    /// The cost `J(u)` and its gradient `∂J/∂u` (written into `gradient`, `K · n_u` values),
    /// by one forward rollout and one reverse sweep of vector–Jacobian products.
    pub fn cost_and_gradient(&mut self, u: &[f64], gradient: &mut [f64]) -> Result<f64> {
        self.check_controls(u)?;
        if gradient.len() != u.len() {
            return Err(Error::invalid(format!(
                "gradient buffer has {} value(s), expected {}",
                gradient.len(),
                u.len()
            )));
        }
        let cost = self.rollout(u)?;
        self.reverse_sweep(u, gradient);
        Ok(cost)
    }

    fn check_controls(&self, u: &[f64]) -> Result<()> {
        if u.len() != self.dim() {
            return Err(Error::invalid(format!(
                "a horizon of {} step(s) with {} torque(s) needs {} control value(s), got {}",
                self.horizon,
                self.n_u(),
                self.dim(),
                u.len()
            )));
        }
        if u.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(Error::NonFinite(format!("torque sequence {u:?}")))
        }
    }

    /// Predicts `ẑ_1 … ẑ_K` into `self.z` (recording the tapes) and returns the cost.
    fn rollout(&mut self, u: &[f64]) -> Result<f64> {
        let (n_z, n_u) = (self.n_z(), self.n_u());
        let mut state_cost = 0.0;
        if let Some(term) = &mut self.reward {
            term.sums.fill(0.0);
        }
        for k in 0..self.horizon {
            // Rows k, k+1 hold z_{k−1}, z_k; row k+2 receives z_{k+1}.
            let (history, ahead) = self.z.split_at_mut((k + 2) * n_z);
            let z_prev = &history[k * n_z..(k + 1) * n_z];
            let z_now = &history[(k + 1) * n_z..];
            let z_next = &mut ahead[..n_z];
            let u_prev = match k {
                0 => &self.u_prev[..],
                _ => &u[(k - 1) * n_u..k * n_u],
            };
            let u_k = &u[k * n_u..(k + 1) * n_u];
            self.model
                .step(z_prev, z_now, u_prev, u_k, z_next, &mut self.tapes[k])?;
            state_cost += squared_distance(z_next, &self.z_ref);
            if let Some(term) = &mut self.reward {
                term.heads.step(
                    z_now,
                    z_next,
                    &[],
                    u_k,
                    &mut term.rewards,
                    &mut term.tapes[k],
                )?;
                for (sum, r) in term.sums.iter_mut().zip(&term.rewards) {
                    *sum += r;
                }
            }
        }
        let control_cost: f64 = u.iter().map(|v| v * v).sum();
        let reward = self.reward.as_ref().map_or(0.0, |t| {
            t.weights.iter().zip(&t.sums).map(|(w, sum)| w * sum).sum()
        });
        let cost = self.goal_weight * state_cost - reward + self.lambda * control_cost;
        if self.rate_weight == 0.0 {
            return Ok(cost);
        }
        let rows = &self.z[n_z..];
        let rate_cost: f64 = rows
            .chunks_exact(n_z)
            .zip(rows.chunks_exact(n_z).skip(1))
            .map(|(before, after)| squared_distance(after, before))
            .sum();
        Ok(cost + self.rate_weight * rate_cost)
    }

    /// Back-propagates `J` through the recorded rollout into `gradient`.
    fn reverse_sweep(&mut self, u: &[f64], gradient: &mut [f64]) {
        let (n_z, n_u) = (self.n_z(), self.n_u());
        // Direct terms: ∂/∂ẑ_k of ‖ẑ_k − z_ref‖² for k = 1..K, and 2λu for the torques.
        self.adjoint[..2 * n_z].fill(0.0);
        for (row, z) in self.adjoint[2 * n_z..]
            .chunks_exact_mut(n_z)
            .zip(self.z[2 * n_z..].chunks_exact(n_z))
        {
            for ((a, &z), &r) in row.iter_mut().zip(z).zip(&self.z_ref) {
                *a = 2.0 * self.goal_weight * (z - r);
            }
        }
        if self.rate_weight > 0.0 {
            // ∂/∂ẑ_k and ∂/∂ẑ_{k−1} of μ‖ẑ_k − ẑ_{k−1}‖², rows k + 1 and k; row 1 (z_0) is
            // fixed, its adjoint scratch.
            for k in 1..=self.horizon {
                for j in 0..n_z {
                    let d =
                        2.0 * self.rate_weight * (self.z[(k + 1) * n_z + j] - self.z[k * n_z + j]);
                    self.adjoint[(k + 1) * n_z + j] += d;
                    self.adjoint[k * n_z + j] -= d;
                }
            }
        }
        for (g, &v) in gradient.iter_mut().zip(u) {
            *g = 2.0 * self.lambda * v;
        }
        if let Some(term) = &mut self.reward {
            // Step k's reward reads ẑ_k (row k + 1; row 1, z_0, is fixed: scratch), ẑ_{k+1}
            // (row k + 2) and u_k.
            for k in 0..self.horizon {
                let (earlier, later) = self.adjoint.split_at_mut((k + 2) * n_z);
                let g_prev = &mut earlier[(k + 1) * n_z..];
                let g_now = &mut later[..n_z];
                let g_u = &mut gradient[k * n_u..(k + 1) * n_u];
                term.heads
                    .step_vjp(&term.tapes[k], &term.adjoints, g_prev, g_now, &mut [], g_u);
            }
        }
        // Step k maps (z_{k−1}, z_k, u_{k−1}, u_k) to z_{k+1}; z_{k+1} feeds only steps k+1
        // and k+2, already swept, so its adjoint is complete when step k is reached. u_k
        // feeds steps k+1 (as its u_prev, already added) and k.
        for k in (0..self.horizon).rev() {
            let (earlier, later) = self.adjoint.split_at_mut((k + 2) * n_z);
            let (g_prev, g_now) = earlier[k * n_z..].split_at_mut(n_z);
            let g_next = &later[..n_z];
            let (g_u_prev, g_u) = match k {
                0 => {
                    self.g_u_prev.fill(0.0);
                    (&mut self.g_u_prev[..], &mut gradient[..n_u])
                }
                _ => gradient[(k - 1) * n_u..(k + 1) * n_u].split_at_mut(n_u),
            };
            self.model
                .step_vjp(&self.tapes[k], g_next, g_prev, g_now, g_u_prev, g_u);
        }
    }
}

impl<M: LatentModel> Objective for NmpcProblem<M> {
    fn dim(&self) -> usize {
        NmpcProblem::dim(self)
    }

    fn cost(&mut self, x: &[f64]) -> Result<f64> {
        NmpcProblem::cost(self, x)
    }

    fn cost_and_gradient(&mut self, x: &[f64], gradient: &mut [f64]) -> Result<f64> {
        NmpcProblem::cost_and_gradient(self, x, gradient)
    }
}

fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}
