//! Keeping the previous trial's model when the retrained one predicts worse (design §7): an
//! option for staying solved once solved, decided from what the agent observed only.
//!
//! A retrained model can be worse than the one it replaces — another fold of the feature
//! circle, a predictor that drifts near the target — and a controller that held the target
//! then loses it. The agent cannot see its test score while it decides, but it has just
//! recorded the newest episodes: both models predict them open loop over the controller's
//! own horizon, frames decoded to pixels (each model through its own PCA), and the one that
//! predicts them better is kept. The retrained model has trained on those episodes and the
//! previous one has not, so the comparison leans toward the new model: the previous one is
//! kept only where the new one is worse even on data it has seen.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::ddm::Ddm;

/// What the choice saw: both models' open-loop errors on the newest episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelChoice {
    /// Mean squared pixel error of the retrained model's open-loop predictions.
    pub retrained_error: f64,
    /// The same for the previous trial's model.
    pub previous_error: f64,
    /// Whether the previous model was kept (its error was the lower).
    pub kept_previous: bool,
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
    let mut sum = 0.0f64;
    let mut count = 0usize;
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
                let truth = data.frame(t + 1 + k);
                let squared: f64 = frame
                    .iter()
                    .zip(truth)
                    .map(|(&a, &b)| ((a - b) as f64).powi(2))
                    .sum();
                sum += squared / truth.len() as f64;
                count += 1;
            }
        }
    }
    if count == 0 {
        f64::NAN
    } else {
        sum / count as f64
    }
}

/// The rows of the last `count` episodes of `data`: the newest experience.
pub fn newest_episodes(data: &Dataset, count: usize) -> Vec<Range<usize>> {
    let all: Vec<Range<usize>> = data.episodes().collect();
    all[all.len().saturating_sub(count)..].to_vec()
}

/// The model to use this trial: `retrained`, unless `previous` predicts the newest
/// `episodes` open loop over `horizon` periods (fewer, where episodes are shorter) strictly
/// better.
pub fn choose_model(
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
    // Episodes shorter than the horizon are compared over as many periods as they hold.
    let shortest = newest.iter().map(|r| r.len()).min().unwrap_or(0);
    let horizon = horizon.min(shortest.saturating_sub(2)).max(1);
    let retrained_error = open_loop_error(&retrained, data, &newest, horizon);
    let previous_error = open_loop_error(&previous, data, &newest, horizon);
    let kept_previous = previous_error < retrained_error;
    let choice = ModelChoice {
        retrained_error,
        previous_error,
        kept_previous,
    };
    if kept_previous {
        (previous, Some(choice))
    } else {
        (retrained, Some(choice))
    }
}
