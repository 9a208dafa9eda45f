//! Environments (§2): the physical systems the agent learns to control, and the camera that is
//! all it ever sees of them.
//!
//! Both systems are uniform rods with viscous joint friction and saturating actuators, driven by
//! a torque held constant over each control period (zero-order hold) and integrated with
//! fixed-step RK4. Angles are measured from the start pose "down", counter-clockwise; the target
//! is "up" (180°). The true state is exposed for evaluation and plots only — the learner never
//! sees it.

mod config;
mod double;
mod render;
mod rk4;
mod single;

pub use config::{EnvConfig, Preset};
pub use double::DoublePendulum;
pub use render::{render_links, Renderer};
pub use rk4::rk4_step;
pub use single::Pendulum;

use crate::Result;

/// A controllable system seen through a camera.
///
/// Implement this for your own system to let the learner work on it: it needs only to be reset
/// to a state, stepped with a torque vector, and photographed. The state is used to score the
/// learner, never to inform it.
pub trait Env: Send {
    /// Number of torque inputs (one per actuated joint).
    fn n_controls(&self) -> usize;

    /// Dimension of the true state (angles then rates).
    fn state_dim(&self) -> usize;

    /// Symmetric torque limits `|u_i| ≤ limit_i`; torques beyond them are clamped (saturation).
    fn torque_limits(&self) -> &[f64];

    /// Control period in seconds.
    fn dt(&self) -> f64;

    /// Side of the square camera image in pixels.
    fn image_side(&self) -> usize;

    /// Puts the system into `state` (angles then rates, radians and rad/s).
    fn reset(&mut self, state: &[f64]) -> Result<()>;

    /// Applies `torques` (clamped to the limits) for one control period and returns the torques
    /// actually applied. A non-finite torque or state is an error, never propagated.
    fn step(&mut self, torques: &[f64]) -> Result<Vec<f64>>;

    /// The true state: angles then rates.
    fn state(&self) -> &[f64];

    /// The camera image of the current state: `side²` values in `[0, 1]`, row-major, row 0 at
    /// the top.
    fn render(&self) -> Vec<f32>;

    /// The camera image of the target pose, the only description of the task the learner gets.
    fn target_frame(&self) -> Vec<f32>;

    /// Absolute angle error of each link to its target, in degrees, wrapped to `[0, 180]`.
    fn angle_errors_deg(&self) -> Vec<f64>;
}

/// Builds the environment a configuration describes.
pub fn make_env(config: &EnvConfig) -> Result<Box<dyn Env>> {
    config.validate()?;
    Ok(match config.links {
        1 => Box::new(Pendulum::new(config.clone())?),
        _ => Box::new(DoublePendulum::new(config.clone())?),
    })
}

/// Distance of `angle` (radians) to `target` (radians) on the circle, in degrees in `[0, 180]`.
pub fn wrapped_error_deg(angle: f64, target: f64) -> f64 {
    let d = (angle - target).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d).to_degrees()
}

/// Clamps each torque to its limit, rejecting non-finite values.
pub(crate) fn saturate(torques: &[f64], limits: &[f64]) -> Result<Vec<f64>> {
    if torques.len() != limits.len() {
        return Err(crate::Error::invalid(format!(
            "expected {} torque(s), got {}",
            limits.len(),
            torques.len()
        )));
    }
    torques
        .iter()
        .zip(limits)
        .map(|(&u, &lim)| {
            if u.is_finite() {
                Ok(u.clamp(-lim, lim))
            } else {
                Err(crate::Error::NonFinite(format!("torque {u}")))
            }
        })
        .collect()
}

/// Integrates `ẋ = f(x)` over one control period with the configured RK4 sub-steps (the torque
/// inside `f` is held constant: zero-order hold), rejecting a non-finite result.
pub(crate) fn integrate_period<const N: usize>(
    config: &EnvConfig,
    x: [f64; N],
    f: impl Fn(&[f64; N]) -> [f64; N],
) -> Result<[f64; N]> {
    let h = config.dt / config.substeps as f64;
    let mut x = x;
    for _ in 0..config.substeps {
        x = rk4_step(&f, &x, h);
    }
    check_finite_state(&x, "state after step")?;
    Ok(x)
}

/// Rejects a state that holds NaN or infinity.
pub(crate) fn check_finite_state(state: &[f64], what: &str) -> Result<()> {
    if state.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(crate::Error::NonFinite(format!("{what} {state:?}")))
    }
}
