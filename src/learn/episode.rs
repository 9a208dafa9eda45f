//! Episodes under the latent NMPC controller, with what the controller saw and thought.

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::control::{Action, NmpcConfig, NmpcController};
use crate::data::{record_episode, Episode, Trajectory};
use crate::ddm::Ddm;
use crate::env::Env;
use crate::{Error, Result};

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

    /// The episode's states and torques in the `simulate` CSV layout (`links` inputs, period
    /// `dt`), for p2t's presets.
    pub fn trajectory(&self, links: usize, dt: f64) -> Trajectory {
        let rows = |values: &[f64], width: usize| -> Vec<Vec<f64>> {
            values.chunks_exact(width).map(<[f64]>::to_vec).collect()
        };
        let n_rows = self.episode.controls.len() / links.max(1);
        let state_dim = self.episode.states.len() / n_rows.max(1);
        Trajectory {
            links,
            cart: crate::data::has_cart(links, state_dim),
            dt,
            states: rows(&self.episode.states, state_dim.max(1)),
            controls: rows(&self.episode.controls, links),
        }
    }

    /// Mean final cost of the planned decisions.
    pub(crate) fn mean_cost(&self) -> f64 {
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
/// `on_step(t)` is told after each of the `steps` decisions (progress); an error it returns
/// (the caller wants to stop) ends the episode and is returned.
#[allow(clippy::too_many_arguments)]
pub fn controlled_episode(
    env: &mut dyn Env,
    ddm: &Ddm,
    controller: &mut NmpcController,
    steps: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
    start: &mut dyn RngCore,
    mut on_step: impl FnMut(usize) -> Result<()>,
) -> Result<ControlledEpisode> {
    controller.reset();
    let frame_len = env.image_side() * env.image_side();
    let mut z_prev: Option<Vec<f32>> = None;
    let mut control_ms = Vec::with_capacity(steps);
    let mut costs = Vec::with_capacity(steps);
    let mut iterations = Vec::with_capacity(steps);
    let mut evaluations = Vec::with_capacity(steps);
    let episode = record_episode(env, steps, start, |t, frames| {
        let frame = &frames[t * frame_len..(t + 1) * frame_len];
        let action = decide(ddm, controller, &mut z_prev, frame, rng)?;
        control_ms.push(action.elapsed.as_secs_f64() * 1e3);
        if let Some(solve) = &action.solve {
            costs.push(solve.cost);
            iterations.push(solve.iterations as f64);
            evaluations.push(solve.evaluations as f64);
        }
        on_step(t + 1)?;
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

/// One decision from a camera frame: its feature paired with the previous frame's, which
/// `z_prev` keeps between calls (`x_{−1} = x_0` at an episode's first frame, as in training,
/// design §3).
fn decide<R: Rng + ?Sized>(
    ddm: &Ddm,
    controller: &mut NmpcController,
    z_prev: &mut Option<Vec<f32>>,
    frame: &[f32],
    rng: &mut R,
) -> Result<Action> {
    let z_now = ddm.plan_features(frame);
    let previous = z_prev.take().unwrap_or_else(|| z_now.clone());
    let action = controller.act(&previous, &z_now, rng)?;
    *z_prev = Some(z_now);
    Ok(action)
}

/// The greedy (ε = 0) controller of a model with the settings `nmpc`: latent NMPC toward
/// `target`, the goal frame (`None` for a system without one).
pub fn greedy_controller(
    nmpc: &NmpcConfig,
    ddm: &Ddm,
    target: Option<&[f32]>,
) -> Result<NmpcController> {
    let mut controller = NmpcController::from_ddm(ddm, target, nmpc)?;
    controller.set_epsilon(0.0)?;
    Ok(controller)
}

/// A learned model's greedy controller driven one camera frame at a time, for a loop of
/// one's own (a rig, another simulator): give it each new frame, apply the torques it
/// returns for one control period. It keeps what the learning loop's episodes keep between
/// frames — the previous frame's feature and the last torques, the plan to warm-start from —
/// so a frame sequence gets the decisions a test episode of `p2t learn` would make.
pub struct PixelController {
    ddm: Ddm,
    controller: NmpcController,
    z_prev: Option<Vec<f32>>,
    rng: ChaCha8Rng,
}

impl PixelController {
    /// The greedy (ε = 0) NMPC of `ddm` with the settings `nmpc`, toward `target`, the frame
    /// of the goal (`side²` values in `[0, 1]`). `seed` draws each episode's first initial
    /// plan (design §6).
    pub fn new(ddm: Ddm, nmpc: &NmpcConfig, target: Option<&[f32]>, seed: u64) -> Result<Self> {
        if let Some(target) = target {
            check_frame(&ddm, target, "the target frame")?;
        }
        let controller = greedy_controller(nmpc, &ddm, target)?;
        Ok(PixelController {
            ddm,
            controller,
            z_prev: None,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The decision for the newest frame (`side²` values in `[0, 1]`): the torques to hold
    /// over the next control period, with the solver's report.
    pub fn act(&mut self, frame: &[f32]) -> Result<Action> {
        check_frame(&self.ddm, frame, "a frame")?;
        decide(
            &self.ddm,
            &mut self.controller,
            &mut self.z_prev,
            frame,
            &mut self.rng,
        )
    }

    /// Starts a new episode: forgets the previous frame, the last torques and the plan, as
    /// for a system at rest.
    pub fn reset(&mut self) {
        self.z_prev = None;
        self.controller.reset();
    }

    /// The model it plans with.
    pub fn model(&self) -> &Ddm {
        &self.ddm
    }
}

/// Rejects a frame of the wrong size or with values outside `[0, 1]` before the model reads it.
fn check_frame(ddm: &Ddm, frame: &[f32], what: &str) -> Result<()> {
    let side = ddm.image_side();
    if frame.len() != side * side {
        return Err(Error::invalid(format!(
            "{what} has {} values, the model reads {side}×{side} = {}",
            frame.len(),
            side * side
        )));
    }
    if let Some(bad) = frame.iter().find(|v| !(0.0..=1.0).contains(*v)) {
        return Err(Error::invalid(format!(
            "{what} holds {bad}, outside [0, 1]"
        )));
    }
    Ok(())
}

/// The median of `values` (the mean of the middle two of an even count; 0 if empty).
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let mid = v.len() / 2;
    if v.len().is_multiple_of(2) {
        (v[mid - 1] + v[mid]) / 2.0
    } else {
        v[mid]
    }
}
