//! Environments (design §2): the systems the agent learns to control, and the camera that is
//! all it ever sees of them.
//!
//! [`Env`] is the boundary: any system that can describe itself ([`SystemSpec`]), start an
//! episode, take an input for one control period and show a frame can be learned, whether it
//! is one of p2t's presets, another crate's simulator or a rig with a camera.
//!
//! p2t's own systems are uniform rods with viscous joint friction and saturating actuators,
//! driven by a torque held constant over each control period (zero-order hold) and integrated
//! with fixed-step RK4. Angles are measured from the start pose "down", counter-clockwise; the
//! target is "up" (180°). The true state is exposed for evaluation and plots only — the learner
//! never sees it.

mod cartpole;
mod config;
mod double;
mod image;
mod posed;
mod render;
mod rk4;
mod single;
mod spec;

pub use cartpole::CartPole;
pub use config::{CartConfig, EnvConfig, Preset};
pub use double::DoublePendulum;
pub use image::{frame_from_image, CameraImage, Pixels};
pub use posed::{off_upright_deg, periods_within_upright, pole_off_upright, StartedOffUpright};
pub use render::Renderer;
pub use rk4::rk4_step;
pub use single::Pendulum;
pub(crate) use spec::PRESET_MAKER;
pub use spec::{Measure, SystemSpec};

use rand::RngCore;

use crate::{Error, Result};

/// What one control period did: the inputs actually applied (after saturation), the reward
/// the system reports for it (0 for systems scored by angles alone), and whether the system
/// ended the episode itself.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The applied inputs, clamped to the limits.
    pub applied: Vec<f64>,
    /// The system's reward for this period (design §2: read by the task measure only, never
    /// by the learner).
    pub reward: f64,
    /// The system ended the episode in this period (a body fell, a pole left its band;
    /// Gymnasium's `terminated`): the frame after it is the episode's last, nothing is stepped
    /// after it, and the next episode starts from `reset`. A time limit is not an end.
    pub terminated: bool,
}

impl Step {
    /// A period that did not end the episode.
    pub fn new(applied: Vec<f64>, reward: f64) -> Self {
        Step {
            applied,
            reward,
            terminated: false,
        }
    }
}

/// A controllable system seen through a camera: the boundary between the learner and the
/// world (design §2).
///
/// The required core is small, as Gymnasium's: a [`SystemSpec`] that describes the system,
/// `reset` to start an episode, `step` to apply an input for one control period, `render` for
/// the camera frame and `target_frame` for the image of the goal — the only description of the
/// task the learner gets. Everything else is optional and has a default: a system need not
/// report its true state, have link angles, or be put into a given state. The learner never
/// reads any of the optional parts; they serve scoring, records and figures.
pub trait Env: Send {
    /// What this system is; recorded with every run, dataset and model.
    fn spec(&self) -> &SystemSpec;

    /// Starts an episode. `rng` is the episode's own seeded stream: a system that starts where
    /// it likes (random starts) draws from it, so runs stay reproducible by seed. p2t's arms
    /// start at rest, hanging down, and draw nothing.
    fn reset(&mut self, rng: &mut dyn RngCore) -> Result<()>;

    /// Applies `inputs` (clamped to the limits) for one control period. A non-finite input or
    /// state is an error, never propagated.
    fn step(&mut self, inputs: &[f64]) -> Result<Step>;

    /// The camera image of the current state: `side²` values in `[0, 1]`, row-major, row 0 at
    /// the top.
    fn render(&self) -> Vec<f32>;

    /// The camera image of the target, the learner's description of the task beside the
    /// reward. `None` for a system with no image of its goal (a target placed anew each
    /// episode, "run forward"): the learner then steers by the reward it reports alone, and a
    /// system that gives neither is refused.
    fn target_frame(&self) -> Option<Vec<f32>>;

    /// Optional: the true state, recorded for evaluation and plots only. `None` (the default)
    /// for a system that does not report one.
    fn state(&self) -> Option<&[f64]> {
        None
    }

    /// Optional: the absolute angle of each link (radians, 0 = down, counter-clockwise), for
    /// the angle-error measure and the figures drawn over angles. `None` (the default) for a
    /// system that is not a chain of links.
    fn link_angles(&self) -> Option<Vec<f64>> {
        None
    }

    /// Optional: the camera image of the pose with absolute link angles `angles`, for the
    /// latent-space figure (paper Fig. 4). `None` (the default) where poses cannot be drawn.
    fn render_pose(&self, angles: &[f64]) -> Option<Vec<f32>> {
        let _ = angles;
        None
    }

    /// Optional: an independent copy of this system, so that episodes which do not depend on
    /// each other (a trial's ε-greedy episodes, each started by [`Env::reset`] from its own
    /// stream) can run side by side on the cores, with the numbers they give one after
    /// another. `None` (the default) for a system that cannot be copied — a rig with a
    /// camera, a Gymnasium process — whose episodes then run one after another.
    fn replica(&self) -> Option<Box<dyn Env>> {
        None
    }

    /// Optional: puts the system into `state` (as [`Env::state`] reports it), for simulation
    /// and the oracle. Systems without a settable state keep the default, an error.
    fn set_state(&mut self, state: &[f64]) -> Result<()> {
        let _ = state;
        Err(Error::Unsupported(format!(
            "system '{}' cannot be put into a given state",
            self.spec().name
        )))
    }

    /// Number of inputs, from the spec.
    fn n_controls(&self) -> usize {
        self.spec().n_controls
    }

    /// Input limits, from the spec.
    fn torque_limits(&self) -> &[f64] {
        &self.spec().u_max
    }

    /// Control period in seconds, from the spec.
    fn dt(&self) -> f64 {
        self.spec().dt
    }

    /// Side of the camera image, from the spec.
    fn image_side(&self) -> usize {
        self.spec().image_side
    }

    /// Values of the true state (0 for a system without one).
    fn state_dim(&self) -> usize {
        self.state().map_or(0, <[f64]>::len)
    }

    /// Number of link angles (0 for a system without them).
    fn n_links(&self) -> usize {
        self.link_angles().map_or(0, |a| a.len())
    }
}

/// Builds p2t's system that `config` describes (an arm of one or two links, or a cart-pole),
/// named after `preset`.
pub fn make_arm(preset: Preset, config: &EnvConfig) -> Result<Box<dyn Env>> {
    arm_of_spec(config, SystemSpec::preset(preset, config)?)
}

/// The arm of `config`, described by `spec` (its own, perhaps with a camera blur).
fn arm_of_spec(config: &EnvConfig, spec: SystemSpec) -> Result<Box<dyn Env>> {
    config.validate()?;
    Ok(match (config.links, &config.cart) {
        (_, Some(_)) => Box::new(CartPole::with_spec(config.clone(), spec)?),
        (1, None) => Box::new(Pendulum::with_spec(config.clone(), spec)?),
        _ => Box::new(DoublePendulum::with_spec(config.clone(), spec)?),
    })
}

/// Builds the arm a configuration describes, named after the preset it is ([`Preset::of`]).
pub fn make_env(config: &EnvConfig) -> Result<Box<dyn Env>> {
    make_arm(Preset::of(config), config)
}

/// Builds the system `spec` describes again: p2t's presets from their parameters. A system
/// made outside p2t cannot be recreated here ([`Error::CannotRecreate`]): its maker must hand
/// its `Env` to the loop itself.
pub fn make(spec: &SystemSpec) -> Result<Box<dyn Env>> {
    let (preset, config) = spec.preset_parts()?;
    let own = SystemSpec {
        frame_blur: spec.frame_blur,
        ..SystemSpec::preset(preset, &config)?
    };
    arm_of_spec(&config, own)
}

/// The system's goal frame, checked against its spec's image size; `None` where it gives no
/// image of its goal.
pub fn checked_target_frame(env: &dyn Env) -> Result<Option<Vec<f32>>> {
    let Some(target) = env.target_frame() else {
        return Ok(None);
    };
    let frame_len = env.spec().frame_len();
    if target.len() != frame_len || target.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "system '{}' gave a target frame of {} values, expected {frame_len} finite ones",
            env.spec().name,
            target.len()
        )));
    }
    Ok(Some(target))
}

/// The goal frame of a system a tool needs one of (the rungs of the ladder, `p2t control`):
/// an error naming the system where it gives none.
pub fn required_target_frame(env: &dyn Env) -> Result<Vec<f32>> {
    checked_target_frame(env)?.ok_or_else(|| {
        Error::invalid(format!(
            "system '{}' gives no goal frame, and this needs one",
            env.spec().name
        ))
    })
}

/// Absolute angle error of each link of `env` to "up", degrees in `[0, 180]` (empty for a
/// system without link angles).
pub fn angle_errors_deg(env: &dyn Env) -> Vec<f64> {
    env.link_angles()
        .unwrap_or_default()
        .iter()
        .map(|&a| wrapped_error_deg(a, std::f64::consts::PI))
        .collect()
}

/// Distance of `angle` (radians) to `target` (radians) on the circle, in degrees in `[0, 180]`.
pub(crate) fn wrapped_error_deg(angle: f64, target: f64) -> f64 {
    let d = (angle - target).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d).to_degrees()
}

/// Clamps each torque to its limit, rejecting non-finite values.
pub(crate) fn saturate(torques: &[f64], limits: &[f64]) -> Result<Vec<f64>> {
    if torques.len() != limits.len() {
        return Err(Error::invalid(format!(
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
                Err(Error::NonFinite(format!("torque {u}")))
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

/// Puts `state` into a system's state array, after checking its length against `what`'s
/// layout (e.g. "a pendulum's state is (q1, w1)") and that it is finite.
pub(crate) fn set_checked_state<const N: usize>(
    target: &mut [f64; N],
    state: &[f64],
    what: &str,
) -> Result<()> {
    if state.len() != N {
        return Err(Error::invalid(format!(
            "{what}, got {} value(s)",
            state.len()
        )));
    }
    check_finite_state(state, "initial state")?;
    target.copy_from_slice(state);
    Ok(())
}

/// Rejects a state that holds NaN or infinity.
pub(crate) fn check_finite_state(state: &[f64], what: &str) -> Result<()> {
    if state.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite(format!("{what} {state:?}")))
    }
}
