//! The ladder's middle rung: the true dynamics planned on with a learned model's cost.
//!
//! The oracle ([`super::oracle`]) plans on the true dynamics with a cost on the true state; the
//! learner plans on its model with a cost on its features. Between the two, this plans on the
//! true dynamics with the learner's cost, `‖enc(x(s)) − enc(x_goal)‖²` of the frames the true
//! states would give: where it holds the goal and the learner does not, the model is to blame;
//! where it fails too, the cost (what the features make of the frames) is.

use rand::Rng;

use super::oracle::{dense_vjp, force_columns, run_on_truth, OracleEpisode};
use super::{LatentModel, NmpcConfig, NmpcController};
use crate::ddm::Ddm;
use crate::env::{make_env, Env, EnvConfig};
use crate::{Error, Result};

/// How much of the cost the true state carried along beside the features may take: the state
/// rides in the feature vector, scaled by this, so that it costs nothing next to the features
/// (a state 1 from the goal costs 1e-8) while the rollout still carries it from step to step.
const CARRIED_STATE_WEIGHT: f64 = 1e-4;

/// Step of the central differences in the true state (radians, metres, per second).
const STATE_FD_STEP: f64 = 1e-4;

/// Step of the central differences in the force (N or N·m).
const FORCE_FD_STEP: f64 = 1e-4;

/// The true dynamics as a [`LatentModel`] whose features are a learned model's:
/// `z = [enc(x(s)), w·s]`, the encoding of the frame the true state `s` renders and, scaled
/// by a weight `w` too small to cost anything, the state itself, which the step reads,
/// simulates one period and renders again. The features take no part in the step, so their
/// columns of the Jacobian are zero; the state's and the force's are central differences.
pub struct TrueDynamicsLearnedCost {
    env: Box<dyn Env>,
    ddm: Ddm,
    n_features: usize,
    n_state: usize,
    u_max: Vec<f64>,
}

/// The Jacobians of one step, `∂z_next/∂z_now` and `∂z_next/∂u`, row-major.
#[derive(Debug, Clone)]
pub struct LearnedCostTape {
    d_z: Vec<f64>,
    d_u: Vec<f64>,
}

impl TrueDynamicsLearnedCost {
    /// The system `config` describes, seen through `ddm`'s camera features; refuses a model of
    /// another camera.
    pub fn new(config: &EnvConfig, ddm: Ddm) -> Result<Self> {
        let env = make_env(config)?;
        if ddm.image_side() != env.image_side() || ddm.n_controls() != env.n_controls() {
            return Err(Error::invalid(format!(
                "the model reads {0}×{0} frames and {1} input(s), the system gives {2}×{2} and {3}",
                ddm.image_side(),
                ddm.n_controls(),
                env.image_side(),
                env.n_controls()
            )));
        }
        Ok(TrueDynamicsLearnedCost {
            n_features: ddm.config().z_dim,
            n_state: config.state_dim(),
            u_max: env.torque_limits().to_vec(),
            env,
            ddm,
        })
    }

    /// `[enc(x(s)), w·s]` of the true state `s`.
    pub fn features(&mut self, state: &[f64]) -> Result<Vec<f64>> {
        self.env.set_state(state)?;
        let mut z: Vec<f64> = self
            .ddm
            .encode(&self.env.render())
            .into_iter()
            .map(f64::from)
            .collect();
        z.extend(state.iter().map(|s| CARRIED_STATE_WEIGHT * s));
        Ok(z)
    }

    /// One period from the state `state` under `u`: the features of where it ends.
    fn transition(&mut self, state: &[f64], u: &[f64]) -> Result<Vec<f64>> {
        self.env.set_state(state)?;
        self.env.step(u)?;
        let next = self
            .env
            .state()
            .ok_or_else(|| {
                Error::Unsupported("the rung needs a system that reports its state".into())
            })?
            .to_vec();
        self.features(&next)
    }

    fn carried_state(&self, z: &[f64]) -> Vec<f64> {
        z[self.n_features..]
            .iter()
            .map(|v| v / CARRIED_STATE_WEIGHT)
            .collect()
    }
}

impl LatentModel for TrueDynamicsLearnedCost {
    type Tape = LearnedCostTape;

    fn n_z(&self) -> usize {
        self.n_features + self.n_state
    }

    fn n_u(&self) -> usize {
        self.u_max.len()
    }

    fn new_tape(&self) -> LearnedCostTape {
        LearnedCostTape {
            d_z: vec![0.0; self.n_z() * self.n_z()],
            d_u: vec![0.0; self.n_z() * self.n_u()],
        }
    }

    fn step(
        &mut self,
        _z_prev: &[f64],
        z_now: &[f64],
        _u_prev: &[f64],
        u: &[f64],
        z_next: &mut [f64],
        tape: &mut LearnedCostTape,
    ) -> Result<()> {
        let n_z = self.n_z();
        let state = self.carried_state(z_now);
        z_next.copy_from_slice(&self.transition(&state, u)?);
        tape.d_z.fill(0.0);
        let mut s = state.clone();
        for j in 0..self.n_state {
            s[j] = state[j] + STATE_FD_STEP;
            let plus = self.transition(&s, u)?;
            s[j] = state[j] - STATE_FD_STEP;
            let minus = self.transition(&s, u)?;
            s[j] = state[j];
            // z_now's block j is w·s_j: ∂/∂z = ∂/∂s / w.
            let column = self.n_features + j;
            for r in 0..n_z {
                tape.d_z[r * n_z + column] =
                    (plus[r] - minus[r]) / (2.0 * STATE_FD_STEP * CARRIED_STATE_WEIGHT);
            }
        }
        let u_max = std::mem::take(&mut self.u_max);
        let (mut v, mut plus, mut minus) = (Vec::new(), vec![0.0; n_z], vec![0.0; n_z]);
        let columns = force_columns(
            u,
            &u_max,
            FORCE_FD_STEP,
            [&mut v, &mut plus, &mut minus],
            &mut tape.d_u,
            |v, out| {
                out.copy_from_slice(&self.transition(&state, v)?);
                Ok(())
            },
        );
        self.u_max = u_max;
        columns
    }

    fn step_vjp(
        &mut self,
        tape: &LearnedCostTape,
        g_next: &[f64],
        _g_prev: &mut [f64],
        g_now: &mut [f64],
        _g_u_prev: &mut [f64],
        g_u: &mut [f64],
    ) {
        dense_vjp(&tape.d_z, &tape.d_u, g_next, g_now, g_u);
    }
}

/// `steps` greedy NMPC steps on the true dynamics of `env_config` from `start` (a true state),
/// with `nmpc`'s settings and `ddm`'s cost: the distance of the features of the frames the
/// plan's true states would give to the features of the goal frame. `rng` draws the first
/// initial sequence.
pub fn learned_cost_episode<R: Rng + ?Sized>(
    env_config: &EnvConfig,
    ddm: &Ddm,
    nmpc: &NmpcConfig,
    start: &[f64],
    steps: usize,
    rng: &mut R,
) -> Result<OracleEpisode> {
    let model = TrueDynamicsLearnedCost::new(env_config, ddm.clone())?;
    // The same camera and encoder, for the features of where the system is.
    let mut camera = TrueDynamicsLearnedCost::new(env_config, ddm.clone())?;
    let mut env = make_env(env_config)?;
    let mut goal = start.to_vec();
    goal.iter_mut().for_each(|v| *v = 0.0);
    goal[0] = std::f64::consts::PI;
    let mut z_ref: Vec<f64> = ddm
        .encode(&crate::env::required_target_frame(env.as_ref())?)
        .into_iter()
        .map(f64::from)
        .collect();
    z_ref.extend(goal.iter().map(|s| CARRIED_STATE_WEIGHT * s));
    let greedy = NmpcConfig {
        epsilon: 0.0,
        ..nmpc.clone()
    };
    env.set_state(start)?;
    let controller = NmpcController::new(model, env.torque_limits(), &z_ref, &greedy)?;
    run_on_truth(env.as_mut(), controller, steps, rng, |env| {
        let state = env.state().map(<[f64]>::to_vec).unwrap_or_default();
        camera.features(&state)
    })
}
