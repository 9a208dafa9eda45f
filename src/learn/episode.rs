//! Episodes under the latent NMPC controller, with what the controller saw and thought.

use rand::RngCore;

use crate::control::NmpcController;
use crate::data::{record_episode, Episode, Trajectory};
use crate::ddm::Ddm;
use crate::env::Env;
use crate::Result;

/// An episode driven by the controller, with what the controller saw and thought.
#[derive(Debug, Clone)]
pub struct ControlledEpisode {
    /// Frames, true states and applied torques.
    pub episode: Episode,
    /// Wall time of each control decision, milliseconds.
    pub control_ms: Vec<f64>,
    /// Final NMPC cost of each planned decision (random actions have none).
    pub costs: Vec<f64>,
    /// L-BFGS-B iterations of each planned decision.
    pub iterations: Vec<f64>,
    /// Cost-and-gradient evaluations of each planned decision.
    pub evaluations: Vec<f64>,
}

impl ControlledEpisode {
    /// Median decision time in milliseconds (0 for an empty episode).
    pub fn control_ms_median(&self) -> f64 {
        median(&self.control_ms)
    }

    /// Median solver iterations and evaluations of one planned decision (0 if none).
    pub fn solver_effort_median(&self) -> (f64, f64) {
        (median(&self.iterations), median(&self.evaluations))
    }

    /// The episode's states and torques in the `simulate` CSV layout (`links` joints, period
    /// `dt`), for p2t's arms.
    pub fn trajectory(&self, links: usize, dt: f64) -> Trajectory {
        let rows = |values: &[f64], width: usize| -> Vec<Vec<f64>> {
            values.chunks_exact(width).map(<[f64]>::to_vec).collect()
        };
        Trajectory {
            links,
            dt,
            states: rows(&self.episode.states, 2 * links),
            controls: rows(&self.episode.controls, links),
        }
    }

    /// Mean final cost of the planned decisions.
    pub fn mean_cost(&self) -> f64 {
        if self.costs.is_empty() {
            0.0
        } else {
            self.costs.iter().sum::<f64>() / self.costs.len() as f64
        }
    }
}

/// Runs one episode under `controller` acting on the encoder's features of the last two
/// frames (the first step uses `x_{−1} = x_0`, as in training, design §3). The system starts
/// as `start`, the episode's seeded stream, lets it; `rng` drives the controller (its first
/// start and ε). The learner sees frames only; the states recorded are for scoring.
/// `on_step(t)` is told after each of the `steps` decisions (progress).
#[allow(clippy::too_many_arguments)]
pub fn controlled_episode(
    env: &mut dyn Env,
    ddm: &Ddm,
    controller: &mut NmpcController,
    steps: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
    start: &mut dyn RngCore,
    mut on_step: impl FnMut(usize),
) -> Result<ControlledEpisode> {
    controller.reset();
    let frame_len = env.image_side() * env.image_side();
    let mut z_prev: Option<Vec<f32>> = None;
    let mut control_ms = Vec::with_capacity(steps);
    let mut costs = Vec::with_capacity(steps);
    let mut iterations = Vec::with_capacity(steps);
    let mut evaluations = Vec::with_capacity(steps);
    let episode = record_episode(env, steps, start, |t, frames| {
        let z_now = ddm.encode(&frames[t * frame_len..(t + 1) * frame_len]);
        let previous = z_prev.take().unwrap_or_else(|| z_now.clone());
        let action = controller.act(&previous, &z_now, rng)?;
        control_ms.push(action.elapsed.as_secs_f64() * 1e3);
        if let Some(solve) = &action.solve {
            costs.push(solve.cost);
            iterations.push(solve.iterations as f64);
            evaluations.push(solve.evaluations as f64);
        }
        z_prev = Some(z_now);
        on_step(t + 1);
        Ok(action.torques)
    })?;
    Ok(ControlledEpisode {
        episode,
        control_ms,
        costs,
        iterations,
        evaluations,
    })
}

/// The median of `values` (the mean of the middle two of an even count; 0 if empty).
pub(crate) fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let mid = v.len() / 2;
    if v.len() % 2 == 0 {
        (v[mid - 1] + v[mid]) / 2.0
    } else {
        v[mid]
    }
}
