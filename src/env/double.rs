//! The two-link arm: two uniform rods, a torque at each joint (§2).

use rand::RngCore;

use super::{
    integrate_period, saturate, set_checked_state, Env, EnvConfig, Preset, Renderer, Step,
    SystemSpec,
};
use crate::{Error, Result};
use std::f64::consts::PI;

/// Two uniform rods in series; `q1` is the absolute angle of link 1 from "down", `q2` the angle
/// of link 2 relative to link 1. Manipulator equation `M(q) q̈ + c(q, q̇) + G(q) = u − B q̇`
/// with centres of mass at mid-link and `I = m l²/12` about them (§2).
///
/// ## Reference
/// The paper's planar double pendulum (§5.2): links of 1 m and 1 kg, friction 1 N·m·s/rad.
#[derive(Debug, Clone)]
pub struct DoublePendulum {
    config: EnvConfig,
    spec: SystemSpec,
    renderer: Renderer,
    state: [f64; 4],
}

/// Mass matrix, velocity terms and gravity terms at one configuration.
struct Dynamics {
    m: [[f64; 2]; 2],
    c: [f64; 2],
    g: [f64; 2],
}

impl DoublePendulum {
    /// An arm at rest, hanging down. Fails unless `config` describes two links.
    pub fn new(config: EnvConfig) -> Result<Self> {
        let spec = SystemSpec::preset(Preset::of(&config), &config)?;
        Self::with_spec(config, spec)
    }

    /// The arm of `config`, recorded as `spec` (a preset's name over possibly changed physics).
    pub(crate) fn with_spec(config: EnvConfig, spec: SystemSpec) -> Result<Self> {
        config.validate()?;
        if config.links != 2 {
            return Err(Error::invalid(format!(
                "a double pendulum has 2 links, the configuration has {}",
                config.links
            )));
        }
        let renderer = Renderer::new(&config);
        Ok(DoublePendulum {
            config,
            spec,
            renderer,
            state: [0.0; 4],
        })
    }

    fn dynamics(&self, x: &[f64; 4]) -> Dynamics {
        let c = &self.config;
        let (l1, m1, m2) = (c.length[0], c.mass[0], c.mass[1]);
        let (lc1, lc2) = (c.length[0] / 2.0, c.length[1] / 2.0);
        let i1 = m1 * c.length[0].powi(2) / 12.0;
        let i2 = m2 * c.length[1].powi(2) / 12.0;
        let (q1, q2, w1, w2) = (x[0], x[1], x[2], x[3]);
        let m11 = i1 + i2 + m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * q2.cos());
        let m12 = i2 + m2 * (lc2 * lc2 + l1 * lc2 * q2.cos());
        let m22 = i2 + m2 * lc2 * lc2;
        let h = m2 * l1 * lc2 * q2.sin();
        let g = c.gravity;
        Dynamics {
            m: [[m11, m12], [m12, m22]],
            c: [-h * w2 * (2.0 * w1 + w2), h * w1 * w1],
            g: [
                (m1 * lc1 + m2 * l1) * g * q1.sin() + m2 * lc2 * g * (q1 + q2).sin(),
                m2 * lc2 * g * (q1 + q2).sin(),
            ],
        }
    }

    /// `[q̇1, q̇2, q̈1, q̈2]` under the torques `u`.
    fn derivative(&self, x: &[f64; 4], u: &[f64]) -> [f64; 4] {
        let d = self.dynamics(x);
        let b = &self.config.friction;
        let rhs = [
            u[0] - b[0] * x[2] - d.c[0] - d.g[0],
            u[1] - b[1] * x[3] - d.c[1] - d.g[1],
        ];
        let det = d.m[0][0] * d.m[1][1] - d.m[0][1] * d.m[1][0];
        let a1 = (d.m[1][1] * rhs[0] - d.m[0][1] * rhs[1]) / det;
        let a2 = (d.m[0][0] * rhs[1] - d.m[1][0] * rhs[0]) / det;
        [x[2], x[3], a1, a2]
    }

    /// Total mechanical energy `q̇ᵀ M q̇ / 2 + V(q)`, with `V = 0` when both links hang down.
    pub fn energy(&self) -> f64 {
        let c = &self.config;
        let d = self.dynamics(&self.state);
        let w = [self.state[2], self.state[3]];
        let kinetic = 0.5
            * (d.m[0][0] * w[0] * w[0] + 2.0 * d.m[0][1] * w[0] * w[1] + d.m[1][1] * w[1] * w[1]);
        let (q1, q2) = (self.state[0], self.state[1]);
        let (lc1, lc2) = (c.length[0] / 2.0, c.length[1] / 2.0);
        let potential = (c.mass[0] * lc1 + c.mass[1] * c.length[0]) * c.gravity * (1.0 - q1.cos())
            + c.mass[1] * lc2 * c.gravity * (1.0 - (q1 + q2).cos());
        kinetic + potential
    }

    /// The configuration this arm was built from.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }
}

impl Env for DoublePendulum {
    fn spec(&self) -> &SystemSpec {
        &self.spec
    }

    /// Every episode starts at rest, hanging down (design §3); the stream is not drawn from.
    fn reset(&mut self, _rng: &mut dyn RngCore) -> Result<()> {
        self.state = [0.0; 4];
        Ok(())
    }

    fn step(&mut self, torques: &[f64]) -> Result<Step> {
        let applied = saturate(torques, &self.config.u_max)?;
        self.state = integrate_period(&self.config, self.state, |s| self.derivative(s, &applied))?;
        Ok(Step::new(applied, 0.0))
    }

    fn render(&self) -> Vec<f32> {
        self.renderer
            .render(&[self.state[0], self.state[0] + self.state[1]])
    }

    fn target_frame(&self) -> Option<Vec<f32>> {
        Some(self.renderer.render(&[PI, PI]))
    }

    fn state(&self) -> Option<&[f64]> {
        Some(&self.state)
    }

    /// The absolute angles of the links (for two links `q1` and `q1 + q2`, design §7).
    fn link_angles(&self) -> Option<Vec<f64>> {
        Some(vec![self.state[0], self.state[0] + self.state[1]])
    }

    fn render_pose(&self, angles: &[f64]) -> Option<Vec<f32>> {
        (angles.len() == 2).then(|| self.renderer.render(angles))
    }

    fn replica(&self) -> Option<Box<dyn Env>> {
        Some(Box::new(self.clone()))
    }

    fn set_state(&mut self, state: &[f64]) -> Result<()> {
        set_checked_state(
            &mut self.state,
            state,
            "a double pendulum's state is (q1, q2, w1, w2)",
        )
    }
}
