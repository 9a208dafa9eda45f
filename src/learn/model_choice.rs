//! Which model a trial uses: the retrained one, or the previous trial's where that one looks
//! better (design §7). Options for staying solved once solved, decided from what the agent
//! observed only — frames and torques, never the state or the test score.
//!
//! A retrained model can be worse than the one it replaces (another fold of the feature
//! circle, a predictor that drifts near the target), and a controller that held the target
//! then loses it. Two rules compare the models:
//! - `better-prediction`: both predict the newest episodes open loop over the controller's
//!   horizon, decoded to pixels (each model through its own PCA). The retrained model has
//!   trained on those episodes and the previous one has not, so this leans to the new model.
//! - `better-episodes`: the retrained model drives the trial's ε-greedy data episodes first;
//!   how far their last frames are from the target frame, in pixels, is compared with the same
//!   for the episodes of the model in use before. The worse of the two is not used for the
//!   trial's test.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::data::{Dataset, Episode};
use crate::ddm::Ddm;

/// How a trial picks its model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelChoiceRule {
    /// Every trial uses its retrained model (the paper).
    #[default]
    Retrained,
    /// The previous model where it predicts the newest episodes better.
    BetterPrediction,
    /// The previous model where its data episodes ended nearer the target frame.
    BetterEpisodes,
}

/// What a choice saw: both models' errors under the rule, and which was kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelChoice {
    /// The retrained model's error: the mean squared pixel error of its open-loop
    /// predictions (`better-prediction`), or its episodes' mean squared pixel distance to the
    /// target frame over their last frames (`better-episodes`).
    pub retrained_error: f64,
    /// The same for the previous model, where there is one.
    pub previous_error: Option<f64>,
    /// Whether the previous model was used (its error was the lower).
    pub kept_previous: bool,
}

impl ModelChoice {
    /// The error of the model the trial used.
    pub fn used_error(&self) -> Option<f64> {
        if self.kept_previous {
            self.previous_error
        } else {
            Some(self.retrained_error)
        }
    }
}

/// The mean squared pixel error of `ddm`'s open-loop predictions, 1 to `horizon` periods
/// ahead under the recorded torques, from every start of `episodes` that has the frames; NaN
/// if none has.
pub fn open_loop_error(
    ddm: &Ddm,
    data: &Dataset,
    episodes: &[Range<usize>],
    horizon: usize,
) -> f64 {
    let mut errors = Vec::new();
    for rows in episodes {
        let last_start = rows.end.saturating_sub(horizon + 1);
        for t in rows.start + 1..=last_start {
            let controls: Vec<Vec<f64>> =
                (t..t + horizon).map(|i| data.control(i).to_vec()).collect();
            let predicted = ddm.rollout(
                data.frame(t - 1),
                data.frame(t),
                data.control(t - 1),
                &controls,
            );
            for (k, frame) in predicted.iter().enumerate() {
                errors.push(mean_squared(frame, data.frame(t + 1 + k)));
            }
        }
    }
    mean(&errors)
}

/// The mean squared pixel distance of the last `last` frames of each episode to `target`,
/// averaged over the episodes: how near the target they ended, as the camera saw it.
pub fn distance_to_target(episodes: &[Episode], target: &[f32], last: usize) -> f64 {
    let d = target.len();
    let distances: Vec<f64> = episodes
        .iter()
        .flat_map(|e| {
            let frames = e.frames.len() / d.max(1);
            (frames.saturating_sub(last)..frames)
                .map(move |i| mean_squared(&e.frames[i * d..(i + 1) * d], target))
        })
        .collect();
    mean(&distances)
}

fn mean_squared(a: &[f32], b: &[f32]) -> f64 {
    let sum: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| ((x - y) as f64).powi(2))
        .sum();
    sum / b.len().max(1) as f64
}

fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// The rows of the last `count` episodes of `data`: the newest experience.
pub fn newest_episodes(data: &Dataset, count: usize) -> Vec<Range<usize>> {
    let all: Vec<Range<usize>> = data.episodes().collect();
    all[all.len().saturating_sub(count)..].to_vec()
}

/// `better-prediction`: `retrained`, unless `previous` predicts the newest `episodes` open
/// loop over `horizon` periods (fewer, where episodes are shorter) strictly better.
pub fn choose_by_prediction(
    retrained: Ddm,
    previous: Option<Ddm>,
    data: &Dataset,
    episodes: usize,
    horizon: usize,
) -> (Ddm, Option<ModelChoice>) {
    let Some(previous) = previous else {
        return (retrained, None);
    };
    let newest = newest_episodes(data, episodes);
    let shortest = newest.iter().map(|r| r.len()).min().unwrap_or(0);
    let horizon = horizon.min(shortest.saturating_sub(2)).max(1);
    let retrained_error = open_loop_error(&retrained, data, &newest, horizon);
    let previous_error = open_loop_error(&previous, data, &newest, horizon);
    pick(retrained, previous, retrained_error, previous_error)
}

/// `better-episodes`: `retrained`, unless the model in use before it (`previous`, whose
/// episodes' distance to the target the last trial recorded as `previous_error`) ended its
/// episodes strictly nearer the target than `retrained` ended `fresh`.
pub fn choose_by_episodes(
    retrained: Ddm,
    previous: Option<(Ddm, Option<f64>)>,
    fresh: &[Episode],
    target: &[f32],
    last: usize,
) -> (Ddm, Option<ModelChoice>) {
    let retrained_error = distance_to_target(fresh, target, last);
    match previous {
        Some((previous, Some(previous_error))) => {
            pick(retrained, previous, retrained_error, previous_error)
        }
        _ => (
            retrained,
            Some(ModelChoice {
                retrained_error,
                previous_error: None,
                kept_previous: false,
            }),
        ),
    }
}

fn pick(
    retrained: Ddm,
    previous: Ddm,
    retrained_error: f64,
    previous_error: f64,
) -> (Ddm, Option<ModelChoice>) {
    let kept_previous = previous_error < retrained_error;
    let choice = ModelChoice {
        retrained_error,
        previous_error: Some(previous_error),
        kept_previous,
    };
    (
        if kept_previous { previous } else { retrained },
        Some(choice),
    )
}
