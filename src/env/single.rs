//! The single link: a uniform rod on a motorised joint (§2).

use rand::RngCore;

use super::{
    integrate_period, saturate, set_checked_state, Env, EnvConfig, Preset, Renderer, Step,
    SystemSpec,
};
use crate::{Error, Result};

/// A uniform rod of length `l` and mass `m` turning about one end:
/// `(m l²/3) θ̈ = u − b ω − (m g l / 2) sin θ`, with θ = 0 hanging down.
///
/// ## Reference
/// The pendulum of the authors' PILCO scenarios, with the paper's l = 1 m, m = 1 kg,
/// b = 1 N·m·s/rad and dt = 0.2 s (paper §5.1).
#[derive(Debug, Clone)]
pub struct Pendulum {
    config: EnvConfig,
    spec: SystemSpec,
    renderer: Renderer,
    state: [f64; 2],
}

impl Pendulum {
    /// A pendulum at rest, hanging down. Fails unless `config` describes one link.
    pub fn new(config: EnvConfig) -> Result<Self> {
        let spec = SystemSpec::preset(Preset::of(&config), &config)?;
        Self::with_spec(config, spec)
    }

    /// The arm of `config`, recorded as `spec` (a preset's name over possibly changed physics).
    pub(crate) fn with_spec(config: EnvConfig, spec: SystemSpec) -> Result<Self> {
        config.validate()?;
        if config.links != 1 {
            return Err(Error::invalid(format!(
                "a pendulum has 1 link, the configuration has {}",
                config.links
            )));
        }
        let renderer = Renderer::new(&config);
        Ok(Pendulum {
            config,
            spec,
            renderer,
            state: [0.0; 2],
        })
    }

    /// Moment of inertia about the pivot, `m l² / 3`.
    fn inertia(&self) -> f64 {
        self.config.mass[0] * self.config.length[0].powi(2) / 3.0
    }

    /// `[θ̇, ω̇]` under the torque `u`.
    fn derivative(&self, x: &[f64; 2], u: f64) -> [f64; 2] {
        let c = &self.config;
        let gravity_torque = c.mass[0] * c.gravity * c.length[0] / 2.0 * x[0].sin();
        [
            x[1],
            (u - c.friction[0] * x[1] - gravity_torque) / self.inertia(),
        ]
    }

    /// Total mechanical energy: kinetic `I ω²/2` plus potential `m g (l/2)(1 − cos θ)`.
    pub fn energy(&self) -> f64 {
        let c = &self.config;
        let [theta, omega] = self.state;
        0.5 * self.inertia() * omega * omega
            + c.mass[0] * c.gravity * c.length[0] / 2.0 * (1.0 - theta.cos())
    }

    /// The configuration this pendulum was built from.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }
}

impl Env for Pendulum {
    fn spec(&self) -> &SystemSpec {
        &self.spec
    }

    /// Every episode starts at rest, hanging down (design §3); the stream is not drawn from.
    fn reset(&mut self, _rng: &mut dyn RngCore) -> Result<()> {
        self.state = [0.0; 2];
        Ok(())
    }

    fn step(&mut self, torques: &[f64]) -> Result<Step> {
        let applied = saturate(torques, &self.config.u_max)?;
        self.state =
            integrate_period(&self.config, self.state, |s| self.derivative(s, applied[0]))?;
        Ok(Step::new(applied, 0.0))
    }

    fn render(&self) -> Vec<f32> {
        self.renderer.render(&[self.state[0]])
    }

    fn target_frame(&self) -> Option<Vec<f32>> {
        Some(self.renderer.render(&[std::f64::consts::PI]))
    }

    fn state(&self) -> Option<&[f64]> {
        Some(&self.state)
    }

    /// The absolute angles of the links (for two links `q1` and `q1 + q2`, design §7).
    fn link_angles(&self) -> Option<Vec<f64>> {
        Some(vec![self.state[0]])
    }

    fn render_pose(&self, angles: &[f64]) -> Option<Vec<f32>> {
        (angles.len() == 1).then(|| self.renderer.render(angles))
    }

    fn replica(&self) -> Option<Box<dyn Env>> {
        Some(Box::new(self.clone()))
    }

    fn set_state(&mut self, state: &[f64]) -> Result<()> {
        set_checked_state(&mut self.state, state, "a pendulum's state is (q1, w1)")
    }
}
