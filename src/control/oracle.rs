//! The oracle check: the same NMPC problem, solver and controller driven by the true
//! dynamics instead of a learned model. If this fails to swing the arm up, no learned model
//! could be blamed.

use rand::Rng;

use super::{LatentModel, NmpcConfig, NmpcController, SolveReport};
use crate::data::Trajectory;
use crate::env::{angle_errors_deg, make_env, Env, EnvConfig, Measure};
use crate::{Error, Result};

/// The simulator as a [`LatentModel`] on hand-made features of the true state.
///
/// Features, per link `i` with absolute angle `θ_i` and absolute rate `ω_i`:
/// `(cos θ_1, sin θ_1, …, cos θ_n, sin θ_n, w·ω_1, …, w·ω_n)` with the rate weight `w`; for a
/// cart-pole then `(w_x·x, w·v)`, the cart's position (weight [`ORACLE_CART_WEIGHT`]) and
/// velocity.
/// On (cos, sin) the squared distance to the target is `2 − 2 cos(θ − π)`, wrap-free like an
/// image, and like the learned latent it is symmetric about "down", so the oracle also
/// exercises the non-zero first start of design §8. The prediction ignores `z_prev` and
/// `u_prev`: the features hold the whole state.
///
/// **Gradients by finite differences through the simulator.** The step map
/// `z ↦ φ(simulate(φ⁻¹(z), u))` is smooth (fixed-step RK4 of a smooth ODE, with `φ⁻¹`
/// through `atan2`), so central differences with `h = 1e-5` are accurate to about
/// `h² + ε/h ≈ 1e-10`, far inside what L-BFGS-B's line search needs. Torques saturate at
/// `±u_max` inside the simulator, which would halve a central difference taken at a bound;
/// there the difference is one-sided, towards the inside. An exact adjoint would need the
/// simulator's Jacobians, which the [`Env`] trait does not expose (and need not: the oracle
/// is a check, not the hot path).
///
/// ## Reference
/// design §8 (with true dynamics, K = 15, λ = 0.01 and L-BFGS-B lift `pendulum-gravity`).
pub struct SimulatorModel {
    env: Box<dyn Env>,
    links: usize,
    cart: bool,
    rate_weight: f64,
    u_max: Vec<f64>,
    state: Vec<f64>,
    features: Vec<f64>,
    z_plus: Vec<f64>,
    z_minus: Vec<f64>,
    u_work: Vec<f64>,
}

/// The Jacobians of one oracle step, `∂z_next/∂z_now` (`n_z × n_z`) and `∂z_next/∂u`
/// (`n_z × n_u`), row-major.
#[derive(Debug, Clone)]
pub struct SimulatorTape {
    d_z: Vec<f64>,
    d_u: Vec<f64>,
}

/// Step of the central differences, in feature and torque units.
const FD_STEP: f64 = 1e-5;

impl SimulatorModel {
    /// The oracle for the system `config` describes, with rate weight `rate_weight` (> 0).
    pub fn new(config: &EnvConfig, rate_weight: f64) -> Result<Self> {
        if !(rate_weight.is_finite() && rate_weight > 0.0) {
            return Err(Error::invalid(format!(
                "rate_weight must be finite and > 0, got {rate_weight}"
            )));
        }
        let env = make_env(config)?;
        let links = config.links;
        let cart = config.cart.is_some();
        let n_z = feature_count(links, cart);
        Ok(SimulatorModel {
            u_max: env.torque_limits().to_vec(),
            env,
            links,
            cart,
            rate_weight,
            state: vec![0.0; config.state_dim()],
            features: vec![0.0; n_z],
            z_plus: vec![0.0; n_z],
            z_minus: vec![0.0; n_z],
            u_work: vec![0.0; links],
        })
    }

    /// The features of a true state (angles then rates, `q2` relative to link 1, then a
    /// cart's position and velocity).
    pub fn features(&self, state: &[f64]) -> Vec<f64> {
        let mut z = vec![0.0; self.n_z()];
        self.write_features(state, &mut z);
        z
    }

    /// The features of the target: every link up (absolute angle π), at rest, a cart at its
    /// mark.
    pub fn target_features(&self) -> Vec<f64> {
        let mut up = vec![0.0; self.state.len()];
        up[0] = std::f64::consts::PI;
        self.features(&up)
    }

    fn write_features(&self, state: &[f64], z: &mut [f64]) {
        let n = self.links;
        let (mut theta, mut omega) = (0.0, 0.0);
        for i in 0..n {
            // Joint angles and rates are relative to the previous link; features use absolute.
            theta += state[i];
            omega += state[n + i];
            z[2 * i] = theta.cos();
            z[2 * i + 1] = theta.sin();
            z[2 * n + i] = self.rate_weight * omega;
        }
        if self.cart {
            z[3 * n] = ORACLE_CART_WEIGHT * state[2 * n];
            z[3 * n + 1] = self.rate_weight * state[2 * n + 1];
        }
    }

    fn write_state(&self, z: &[f64], state: &mut [f64]) {
        let n = self.links;
        let (mut previous_theta, mut previous_omega) = (0.0, 0.0);
        for i in 0..n {
            let theta = z[2 * i + 1].atan2(z[2 * i]);
            let omega = z[2 * n + i] / self.rate_weight;
            state[i] = theta - previous_theta;
            state[n + i] = omega - previous_omega;
            (previous_theta, previous_omega) = (theta, omega);
        }
        if self.cart {
            state[2 * n] = z[3 * n] / ORACLE_CART_WEIGHT;
            state[2 * n + 1] = z[3 * n + 1] / self.rate_weight;
        }
    }

    /// `z_next = φ(simulate(φ⁻¹(z), u))`.
    fn transition(&mut self, z: &[f64], u: &[f64], z_next: &mut [f64]) -> Result<()> {
        let mut state = std::mem::take(&mut self.state);
        self.write_state(z, &mut state);
        self.env.set_state(&state)?;
        self.env.step(u)?;
        state.copy_from_slice(true_state(self.env.as_ref())?);
        self.write_features(&state, z_next);
        self.state = state;
        Ok(())
    }
}

impl LatentModel for SimulatorModel {
    type Tape = SimulatorTape;

    fn n_z(&self) -> usize {
        feature_count(self.links, self.cart)
    }

    fn n_u(&self) -> usize {
        self.links
    }

    fn new_tape(&self) -> SimulatorTape {
        let n_z = self.n_z();
        SimulatorTape {
            d_z: vec![0.0; n_z * n_z],
            d_u: vec![0.0; n_z * self.links],
        }
    }

    fn step(
        &mut self,
        _z_prev: &[f64],
        z_now: &[f64],
        _u_prev: &[f64],
        u: &[f64],
        z_next: &mut [f64],
        tape: &mut SimulatorTape,
    ) -> Result<()> {
        let n_z = self.n_z();
        self.transition(z_now, u, z_next)?;
        let mut z = std::mem::take(&mut self.features);
        let (mut plus, mut minus) = (
            std::mem::take(&mut self.z_plus),
            std::mem::take(&mut self.z_minus),
        );
        z.copy_from_slice(z_now);
        for j in 0..n_z {
            z[j] = z_now[j] + FD_STEP;
            self.transition(&z, u, &mut plus)?;
            z[j] = z_now[j] - FD_STEP;
            self.transition(&z, u, &mut minus)?;
            z[j] = z_now[j];
            for r in 0..n_z {
                tape.d_z[r * n_z + j] = (plus[r] - minus[r]) / (2.0 * FD_STEP);
            }
        }
        let mut v = std::mem::take(&mut self.u_work);
        let u_max = std::mem::take(&mut self.u_max);
        let columns = force_columns(
            u,
            &u_max,
            FD_STEP,
            [&mut v, &mut plus, &mut minus],
            &mut tape.d_u,
            |v, out| self.transition(z_now, v, out),
        );
        (
            self.features,
            self.z_plus,
            self.z_minus,
            self.u_work,
            self.u_max,
        ) = (z, plus, minus, v, u_max);
        columns
    }

    fn step_vjp(
        &mut self,
        tape: &SimulatorTape,
        g_next: &[f64],
        _g_prev: &mut [f64],
        g_now: &mut [f64],
        _g_u_prev: &mut [f64],
        g_u: &mut [f64],
    ) {
        dense_vjp(&tape.d_z, &tape.d_u, g_next, g_now, g_u);
    }
}

/// An episode of the oracle controller: the trajectory, the error and every solve.
#[derive(Debug, Clone)]
pub struct OracleEpisode {
    /// States and applied torques, in the `simulate` CSV layout.
    pub trajectory: Trajectory,
    /// After each step, the largest absolute link-angle error to "up", in degrees (§7).
    pub errors_deg: Vec<f64>,
    /// Each step's reward (for a cart-pole, minus the pole tip's distance to its goal).
    pub rewards: Vec<f64>,
    /// One report per control step.
    pub solves: Vec<SolveReport>,
}

impl OracleEpisode {
    /// The paper's metric: mean of the error over the last 10 steps (design §7).
    pub fn final_error_deg(&self) -> f64 {
        tail_mean(&self.errors_deg)
    }

    /// The episode's score under the system's measure, over the last 10 steps: the angle
    /// error, or the mean final cost (minus the rewards) for a system scored by one.
    pub fn final_score(&self, measure: &Measure) -> f64 {
        match measure {
            Measure::FinalCost { .. } => -tail_mean(&self.rewards),
            _ => self.final_error_deg(),
        }
    }
}

/// Mean of the last 10 values (NaN for none).
fn tail_mean(values: &[f64]) -> f64 {
    let tail = &values[values.len().saturating_sub(10)..];
    if tail.is_empty() {
        f64::NAN
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    }
}

/// Rate weight of the oracle features: near the target a rate of 1 rad/s costs as much as
/// an angle error of 0.3 rad. With 0.1 the rod arrives sooner but overshoots; with 1 the
/// swing-up takes three times as long; 0.3 lifts `pendulum-gravity` in 8 steps, as in design §8.
///
/// The rate term is a cost the learned features of a single frame do not have, and it makes
/// the oracle stricter than the learner on short plans: on `pendulum-swingup` it cannot pump
/// with a horizon of 6 periods or fewer, which with a weight of 0.01 it does from 3 (design §6).
pub(crate) const ORACLE_RATE_WEIGHT: f64 = 0.3;

/// The cart-pole's rate weight. Its 0.5-m pole passes the bottom of a swing that reaches the
/// top at √(6g/l) ≈ 10.9 rad/s, where a weight of 0.3 costs more than hanging still (4): with
/// it the oracle left the pole hanging, with 0.1 it swings it up and holds it from each of 10
/// first sequences (design §6; measured on the 0.6-m pole, and again on the 0.5-m one).
pub(crate) const ORACLE_CARTPOLE_RATE_WEIGHT: f64 = 0.1;

/// Weight of a cart's position in the oracle features: a cart 1 m from its mark costs 0.25,
/// as much as a pole 29° from upright.
pub(crate) const ORACLE_CART_WEIGHT: f64 = 0.5;

/// Features of `links` links, and of a cart's position and velocity where there is one.
fn feature_count(links: usize, cart: bool) -> usize {
    3 * links + if cart { 2 } else { 0 }
}

/// Runs `steps` greedy NMPC steps (ε = 0) on the true dynamics of `env_config` from rest,
/// with `nmpc`'s horizon, weight and solver settings; `rng` draws the first initial sequence.
pub fn oracle_episode<R: Rng + ?Sized>(
    env_config: &EnvConfig,
    nmpc: &NmpcConfig,
    steps: usize,
    rng: &mut R,
) -> Result<OracleEpisode> {
    oracle_episode_exploring(env_config, nmpc, 0.0, steps, rng)
}

/// [`oracle_episode`] with a uniform random torque instead of the plan in a fraction
/// `epsilon` of the steps, drawn from `rng`: the oracle's own data with the excitation a
/// model needs to tell what the force does from what the state does (a controller's force
/// near its goal is a function of the state).
pub fn oracle_episode_exploring<R: Rng + ?Sized>(
    env_config: &EnvConfig,
    nmpc: &NmpcConfig,
    epsilon: f64,
    steps: usize,
    rng: &mut R,
) -> Result<OracleEpisode> {
    let rate_weight = match env_config.cart {
        Some(_) => ORACLE_CARTPOLE_RATE_WEIGHT,
        None => ORACLE_RATE_WEIGHT,
    };
    let model = SimulatorModel::new(env_config, rate_weight)?;
    let z_ref = model.target_features();
    let greedy = NmpcConfig {
        epsilon,
        ..nmpc.clone()
    };
    let mut env = make_env(env_config)?;
    env.set_state(&env_config.rest_state())?;
    let features = SimulatorModel::new(env_config, rate_weight)?;
    let controller = NmpcController::new(model, env.torque_limits(), &z_ref, &greedy)?;
    run_on_truth(env.as_mut(), controller, steps, rng, |env| {
        true_state(env).map(|state| features.features(state))
    })
}

/// `steps` decisions of `controller` on `env`, from where `env` is, each on the features
/// `features` makes of its true state; the episode as [`OracleEpisode`] records it.
pub(crate) fn run_on_truth<M: LatentModel, R: Rng + ?Sized>(
    env: &mut dyn Env,
    mut controller: NmpcController<M>,
    steps: usize,
    rng: &mut R,
    mut features: impl FnMut(&dyn Env) -> Result<Vec<f64>>,
) -> Result<OracleEpisode> {
    let mut trajectory = Trajectory::starting_at(env);
    let mut z_prev = features(env)?;
    let mut errors_deg = Vec::with_capacity(steps);
    let mut rewards = Vec::with_capacity(steps);
    let mut solves = Vec::with_capacity(steps);
    for _ in 0..steps {
        let z_now = features(env)?;
        let action = controller.act_f64(&z_prev, &z_now, rng)?;
        rewards.push(trajectory.record_step(env, &action.torques)?);
        errors_deg.push(angle_errors_deg(env).into_iter().fold(0.0, f64::max));
        solves.extend(action.solve);
        z_prev = z_now;
    }
    Ok(OracleEpisode {
        trajectory,
        errors_deg,
        rewards,
        solves,
    })
}

/// Writes `∂z_next/∂u` of one step into `d_u` (`n_z × n_u`, row-major) by central
/// differences of `next(v, out)`, the step's outcome under the forces `v`, with `step` in force
/// units. A difference is one-sided at a bound, where the simulator would clamp the perturbed
/// force. `work` is scratch: the perturbed forces and the two outcomes.
pub(crate) fn force_columns(
    u: &[f64],
    u_max: &[f64],
    step: f64,
    work: [&mut Vec<f64>; 3],
    d_u: &mut [f64],
    mut next: impl FnMut(&[f64], &mut [f64]) -> Result<()>,
) -> Result<()> {
    let [v, plus, minus] = work;
    let n_u = u.len();
    v.clear();
    v.extend_from_slice(u);
    for j in 0..n_u {
        let up = step.min(u_max[j] - u[j]).max(0.0);
        let down = step.min(u_max[j] + u[j]).max(0.0);
        v[j] = u[j] + up;
        next(v, plus)?;
        v[j] = u[j] - down;
        next(v, minus)?;
        v[j] = u[j];
        for (r, (p, m)) in plus.iter().zip(minus.iter()).enumerate() {
            d_u[r * n_u + j] = (p - m) / (up + down);
        }
    }
    Ok(())
}

/// `g_now += g_nextᵀ d_z` and `g_u += g_nextᵀ d_u` for a step's dense Jacobians
/// (`d_z`: `n_z × n_z`, `d_u`: `n_z × n_u`, row-major): the adjoint of a model whose tape holds
/// them, as the finite-difference models' do.
pub(crate) fn dense_vjp(
    d_z: &[f64],
    d_u: &[f64],
    g_next: &[f64],
    g_now: &mut [f64],
    g_u: &mut [f64],
) {
    let (n_z, n_u) = (g_now.len(), g_u.len());
    for (r, &g) in g_next.iter().enumerate() {
        for (acc, &d) in g_now.iter_mut().zip(&d_z[r * n_z..(r + 1) * n_z]) {
            *acc += g * d;
        }
        for (acc, &d) in g_u.iter_mut().zip(&d_u[r * n_u..(r + 1) * n_u]) {
            *acc += g * d;
        }
    }
}

/// The arm's true state (the oracle's privilege: p2t's arms always report it).
fn true_state(env: &dyn Env) -> Result<&[f64]> {
    env.state().ok_or_else(|| {
        Error::Unsupported("the oracle needs a system that reports its state".into())
    })
}
