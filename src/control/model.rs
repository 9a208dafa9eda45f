//! What the NMPC problem needs of a predictor: one step forward, and its transpose-Jacobian.

use crate::Result;

/// A one-step latent predictor `z_{k+1} = f(z_{k−1}, z_k, u_{k−1}, u_k)` with a
/// vector–Jacobian product, the interface the NMPC problem rolls out and differentiates.
///
/// **Why the previous torque.** The torque is held over each period and a fresh one applied
/// every period, so the angular rate at frame `k` depends on `u_{k−1}` as well as on where
/// the two frames `z_{k−1}, z_k` put the arm: two frames give the mean rate over the last
/// period, not the rate at its end (on the pendulum about ±0.9 rad/s of spread that no
/// function of the two frames can remove). The agent knows the torque it applied, so the
/// interface passes it; the paper's `f(z_{k−1}, z_k, u_k)` is the model that ignores it, and
/// a model that does adds nothing to its gradient.
///
/// The problem owns one [`LatentModel::Tape`] per step of the horizon, so a model keeps in it
/// whatever its backward pass needs (activations, Jacobians) and the rollout allocates
/// nothing. Torques are passed in physical units (N·m); a model that wants them scaled
/// (the learned predictor takes `u/u_max`, design §8) scales them itself, so its gradient is
/// with respect to the physical torque.
///
/// Implemented by [`MlpPredictor`](super::MlpPredictor) (the learned model) and
/// [`SimulatorModel`](super::SimulatorModel) (the true dynamics, for the oracle check).
///
/// ## Reference
/// Paper eq. 3c (`ẑ_{t+1} = f_pred(z_{t−1}, z_t, u_t)`) and §4.1; the previous-torque input
/// is ours, not the paper's.
pub trait LatentModel {
    /// Per-step record of the forward pass, read by [`LatentModel::step_vjp`]; `Clone`, so that
    /// a controller can be copied for an episode run beside another.
    type Tape: Clone;

    /// Dimension of a feature `z`.
    fn n_z(&self) -> usize;

    /// Number of torques `u`.
    fn n_u(&self) -> usize;

    /// A tape with room for one step.
    fn new_tape(&self) -> Self::Tape;

    /// Writes `f(z_prev, z_now, u_prev, u)` into `z_next` and records what the backward pass
    /// needs; `u_prev` is the torque applied over the period that ended at `z_now`.
    fn step(
        &mut self,
        z_prev: &[f64],
        z_now: &[f64],
        u_prev: &[f64],
        u: &[f64],
        z_next: &mut [f64],
        tape: &mut Self::Tape,
    ) -> Result<()>;

    /// Given `g_next = ∂J/∂z_next` at the step recorded in `tape`, *adds* `g_nextᵀ ∂f/∂z_prev`
    /// to `g_prev`, `g_nextᵀ ∂f/∂z_now` to `g_now`, `g_nextᵀ ∂f/∂u_prev` to `g_u_prev` and
    /// `g_nextᵀ ∂f/∂u` to `g_u`.
    fn step_vjp(
        &mut self,
        tape: &Self::Tape,
        g_next: &[f64],
        g_prev: &mut [f64],
        g_now: &mut [f64],
        g_u_prev: &mut [f64],
        g_u: &mut [f64],
    );
}
