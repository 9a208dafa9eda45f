//! The cart-pole: a uniform pole on a cart that runs on a rail with stops, one force on the
//! cart (§2).

use rand::RngCore;

use super::config::{CartConfig, STOP_DAMPING, STOP_STIFFNESS};
use super::{
    integrate_period, saturate, set_checked_state, Env, EnvConfig, Preset, Renderer, Step,
    SystemSpec,
};
use crate::{Error, Result};

/// A uniform pole of length `l` and mass `m` on a pivot on a cart of mass `M`, pushed along a
/// rail by a force `u`. With θ the pole's angle from "down" (counter-clockwise, 90° pointing
/// along +x) and x the cart's position from the mark, Lagrange's equations are
///
/// ```text
/// (M + m) ẍ + (m l/2) cos θ θ̈ − (m l/2) sin θ θ̇² = u − b ẋ + F_stop
/// (m l/2) cos θ ẍ + (m l²/3) θ̈ + (m g l/2) sin θ   = −b_p θ̇
/// ```
///
/// with `b` the cart's friction and `b_p` the pole joint's. The rail ends in stops at
/// `±rail_half_length`: past one, a stiff, about critically damped bumper
/// (`F_stop = −k p − c ṗ` while it pushes, `p` the depth; [`STOP_STIFFNESS`], [`STOP_DAMPING`])
/// stops the cart within a few centimetres and nearly without rebound, and the pole swings on
/// from the jolt. A smooth force rather than an impact rule, so the simulator stays an ODE that
/// RK4 integrates and the oracle differentiates.
///
/// State `(θ, θ̇, x, ẋ)`: the pole's angle and rate first, as a pendulum's, then the cart's.
///
/// ## Reference
/// The cart-pole swing-up of PILCO (Deisenroth & Rasmussen, ICML 2011), with their parameters.
#[derive(Debug, Clone)]
pub struct CartPole {
    config: EnvConfig,
    cart: CartConfig,
    spec: SystemSpec,
    renderer: Renderer,
    state: [f64; 4],
}

impl CartPole {
    /// A cart-pole at rest, the pole hanging down and the cart at its mark. Fails unless
    /// `config` describes a cart and one pole.
    pub fn new(config: EnvConfig) -> Result<Self> {
        let spec = SystemSpec::preset(Preset::of(&config), &config)?;
        Self::with_spec(config, spec)
    }

    /// The cart-pole of `config`, recorded as `spec`.
    pub(crate) fn with_spec(config: EnvConfig, spec: SystemSpec) -> Result<Self> {
        config.validate()?;
        let Some(cart) = config.cart.clone() else {
            return Err(Error::invalid(
                "a cart-pole needs a cart: the configuration has no [cart] table",
            ));
        };
        let renderer = Renderer::new(&config);
        Ok(CartPole {
            config,
            cart,
            spec,
            renderer,
            state: [0.0; 4],
        })
    }

    /// The rail's stop force on the cart at position `x` and velocity `v`: zero on the rail,
    /// a push back towards the centre past a stop.
    fn stop_force(&self, x: f64, v: f64) -> f64 {
        let depth = x.abs() - self.cart.rail_half_length;
        if depth <= 0.0 {
            return 0.0;
        }
        let outward = x.signum();
        let push = (STOP_STIFFNESS * depth + STOP_DAMPING * v * outward).max(0.0);
        -outward * push
    }

    /// `[θ̇, θ̈, ẋ, ẍ]` under the force `u`.
    fn derivative(&self, s: &[f64; 4], u: f64) -> [f64; 4] {
        let c = &self.config;
        let (l, m, g) = (c.length[0], c.mass[0], c.gravity);
        let big_m = self.cart.mass;
        let [theta, omega, x, v] = *s;
        let (sin, cos) = theta.sin_cos();
        let half = m * l / 2.0;
        let force = u - self.cart.friction * v + self.stop_force(x, v) + half * sin * omega * omega;
        let torque = -c.friction[0] * omega - half * g * sin;
        // [[M + m, half cos], [half cos, m l²/3]] [ẍ, θ̈] = [force, torque]
        let (a, b, d) = (big_m + m, half * cos, m * l * l / 3.0);
        let det = a * d - b * b;
        let x_acc = (d * force - b * torque) / det;
        let theta_acc = (a * torque - b * force) / det;
        [omega, theta_acc, v, x_acc]
    }

    /// Total mechanical energy: kinetic, potential of the pole (zero hanging), and the
    /// stops' springs.
    pub fn energy(&self) -> f64 {
        let c = &self.config;
        let (l, m, g) = (c.length[0], c.mass[0], c.gravity);
        let [theta, omega, x, v] = self.state;
        let kinetic = 0.5 * (self.cart.mass + m) * v * v
            + 0.5 * m * l * theta.cos() * v * omega
            + 0.5 * m * l * l / 3.0 * omega * omega;
        let depth = (x.abs() - self.cart.rail_half_length).max(0.0);
        kinetic + m * g * l / 2.0 * (1.0 - theta.cos()) + 0.5 * STOP_STIFFNESS * depth * depth
    }

    /// Distance of the pole's tip to where it stands upright above the mark, metres: the
    /// quantity PILCO's cost is a function of, and the task measure (design §7).
    pub(crate) fn tip_distance(&self) -> f64 {
        let l = self.config.length[0];
        let [theta, _, x, _] = self.state;
        let dx = x + l * theta.sin();
        let dy = -l * theta.cos() - l;
        dx.hypot(dy)
    }

    /// The configuration this cart-pole was built from.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }
}

impl Env for CartPole {
    fn spec(&self) -> &SystemSpec {
        &self.spec
    }

    /// Every episode starts at rest, the pole hanging down over the mark; the stream is not
    /// drawn from.
    fn reset(&mut self, _rng: &mut dyn RngCore) -> Result<()> {
        self.state = [0.0; 4];
        Ok(())
    }

    /// Holds the force for one period; the reward is minus the tip's distance to its goal
    /// after it, which the task measure averages (design §7).
    fn step(&mut self, force: &[f64]) -> Result<Step> {
        let applied = saturate(force, &self.config.u_max)?;
        self.state =
            integrate_period(&self.config, self.state, |s| self.derivative(s, applied[0]))?;
        Ok(Step::new(applied, -self.tip_distance()))
    }

    fn render(&self) -> Vec<f32> {
        self.renderer.render_at(&[self.state[0]], self.state[2])
    }

    /// The pole upright above the mark.
    fn target_frame(&self) -> Option<Vec<f32>> {
        Some(self.renderer.render_at(&[std::f64::consts::PI], 0.0))
    }

    fn state(&self) -> Option<&[f64]> {
        Some(&self.state)
    }

    fn link_angles(&self) -> Option<Vec<f64>> {
        Some(vec![self.state[0]])
    }

    /// The pole at `angles`, the cart at its mark.
    fn render_pose(&self, angles: &[f64]) -> Option<Vec<f32>> {
        (angles.len() == 1).then(|| self.renderer.render(angles))
    }

    fn replica(&self) -> Option<Box<dyn Env>> {
        Some(Box::new(self.clone()))
    }

    fn set_state(&mut self, state: &[f64]) -> Result<()> {
        set_checked_state(
            &mut self.state,
            state,
            "a cart-pole's state is (q1, w1, x, v)",
        )
    }
}
