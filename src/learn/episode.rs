//! Episodes under the latent NMPC controller, and how a test episode is scored (§7).

use crate::control::NmpcController;
use crate::data::{record_episode, Episode, Trajectory};
use crate::ddm::Ddm;
use crate::env::{wrapped_error_deg, Env};
use crate::Result;

use super::progress::{Event, Observer};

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
    /// `dt`).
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

/// Runs one episode from rest under `controller` acting on the encoder's features of the last
/// two frames (the first step uses `x_{−1} = x_0`, as in training, §3). The learner sees frames
/// only; the states recorded in the episode are for scoring.
pub fn controlled_episode(
    env: &mut dyn Env,
    ddm: &Ddm,
    controller: &mut NmpcController,
    steps: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
    label: &str,
    observer: &mut dyn Observer,
) -> Result<ControlledEpisode> {
    controller.reset();
    let frame_len = env.image_side() * env.image_side();
    let mut z_prev: Option<Vec<f32>> = None;
    let mut control_ms = Vec::with_capacity(steps);
    let mut costs = Vec::with_capacity(steps);
    let mut iterations = Vec::with_capacity(steps);
    let mut evaluations = Vec::with_capacity(steps);
    let episode = record_episode(env, steps, |t, frames| {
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
        observer.on(Event::Episode {
            label,
            step: t + 1,
            steps,
        });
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

/// The score of a test episode (§7, paper Fig. 5).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeScore {
    /// Per link: mean absolute angle error to "up" over the last `score_steps` states, degrees.
    pub link_error_deg: Vec<f64>,
    /// The larger of the links' errors: the trial's test error.
    pub error_deg: f64,
    /// Per link: the largest angle from "down" reached, degrees.
    pub max_angle_deg: Vec<f64>,
}

/// Scores an episode by the *absolute* link angles (for two links `q1` and `q1 + q2`).
pub fn score_episode(episode: &Episode, links: usize, score_steps: usize) -> EpisodeScore {
    let angles = absolute_angles(episode, links);
    let rows = angles.len();
    let tail = score_steps.min(rows).max(1);
    let link_error_deg: Vec<f64> = (0..links)
        .map(|k| {
            angles[rows - tail..]
                .iter()
                .map(|a| wrapped_error_deg(a[k], std::f64::consts::PI))
                .sum::<f64>()
                / tail as f64
        })
        .collect();
    let max_angle_deg = max_angles_deg(&angles, links);
    EpisodeScore {
        error_deg: link_error_deg.iter().copied().fold(0.0, f64::max),
        link_error_deg,
        max_angle_deg,
    }
}

/// Per row, the absolute link angles of an episode.
fn absolute_angles(episode: &Episode, links: usize) -> Vec<Vec<f64>> {
    let dim = 2 * links;
    episode
        .states
        .chunks_exact(dim)
        .map(|s| {
            let mut acc = 0.0;
            s[..links]
                .iter()
                .map(|q| {
                    acc += q;
                    acc
                })
                .collect()
        })
        .collect()
}

/// Per link, the largest wrapped distance from "down" over rows of absolute angles, degrees.
pub(crate) fn max_angles_deg(angles: &[Vec<f64>], links: usize) -> Vec<f64> {
    (0..links)
        .map(|k| {
            angles
                .iter()
                .map(|a| wrapped_error_deg(a[k], 0.0))
                .fold(0.0, f64::max)
        })
        .collect()
}

/// Largest angle from "down" per link over all states of a dataset's `[N, 2·links]` states.
pub(crate) fn data_max_angles_deg(states: &[f64], links: usize) -> Vec<f64> {
    let episode = Episode {
        frames: Vec::new(),
        states: states.to_vec(),
        controls: Vec::new(),
    };
    max_angles_deg(&absolute_angles(&episode, links), links)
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
