//! How a trial's greedy test episodes are scored: by the system's own task measure (design §7).

use crate::data::Episode;
use crate::env::{wrapped_error_deg, Measure};
use crate::{Error, Result};

/// The score of a trial's test episodes under the system's measure.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeScore {
    /// The measure's value, averaged over the test episodes: the trial's score.
    pub score: f64,
    /// For the angle error, the same per link (paper Fig. 5); empty for other measures.
    pub per_link: Vec<f64>,
    /// Per link: the largest angle from "down" reached in the first test episode, degrees
    /// (empty for a system without link angles).
    pub max_angle_deg: Vec<f64>,
}

/// Scores `episodes` (at least one) under `measure`; `n_links` is the width of their angle
/// rows and `score_steps` the tail the angle error and final cost average over.
pub fn score_episodes(
    episodes: &[&Episode],
    measure: &Measure,
    n_links: usize,
    score_steps: usize,
) -> Result<EpisodeScore> {
    let Some(first) = episodes.first() else {
        return Err(Error::invalid("no test episode to score"));
    };
    let per_episode: Vec<Vec<f64>> = episodes
        .iter()
        .map(|e| score_one(e, measure, n_links, score_steps))
        .collect::<Result<_>>()?;
    let width = per_episode[0].len();
    let n = per_episode.len() as f64;
    let mean: Vec<f64> = (0..width)
        .map(|k| per_episode.iter().map(|v| v[k]).sum::<f64>() / n)
        .collect();
    let (score, per_link) = match measure {
        Measure::AngleError => (mean.iter().copied().fold(0.0, f64::max), mean),
        _ => (mean[0], Vec::new()),
    };
    Ok(EpisodeScore {
        score,
        per_link,
        max_angle_deg: max_angles_deg(&first.angles, n_links),
    })
}

/// One episode's values: per link for the angle error, a single value otherwise.
fn score_one(
    episode: &Episode,
    measure: &Measure,
    n_links: usize,
    score_steps: usize,
) -> Result<Vec<f64>> {
    match measure {
        Measure::AngleError => {
            if n_links == 0 {
                return Err(Error::Unsupported(
                    "the angle-error measure needs a system with link angles".into(),
                ));
            }
            let rows = episode.angles.len() / n_links;
            let tail = score_steps.min(rows).max(1);
            let tail_rows = &episode.angles[(rows - tail) * n_links..];
            Ok((0..n_links)
                .map(|k| {
                    tail_rows
                        .chunks_exact(n_links)
                        .map(|a| wrapped_error_deg(a[k], std::f64::consts::PI))
                        .sum::<f64>()
                        / tail as f64
                })
                .collect())
        }
        Measure::FinalCost { .. } => {
            // Row 0's reward is the episode start's, not a step's.
            let steps = episode.rewards.get(1..).unwrap_or_default();
            if steps.is_empty() {
                return Err(Error::invalid(
                    "a test episode of no steps has no final cost",
                ));
            }
            let last = &steps[steps.len() - score_steps.clamp(1, steps.len())..];
            Ok(vec![-last.iter().sum::<f64>() / last.len() as f64])
        }
        Measure::Return { .. } => Ok(vec![episode.total_reward()]),
    }
}

/// How far `episode` fell short of the task by the system's measure, read from the rewards it
/// reported alone (lower is better): a final cost as it is, a return negated; `None` for the
/// angle error, which is read from the state and not from anything the agent observes.
pub(crate) fn shortfall(episode: &Episode, measure: &Measure, score_steps: usize) -> Option<f64> {
    match measure {
        Measure::AngleError => None,
        Measure::FinalCost { .. } => score_one(episode, measure, 0, score_steps)
            .ok()
            .map(|v| v[0]),
        Measure::Return { .. } => Some(-episode.total_reward()),
    }
}

/// Per link, the largest wrapped distance from "down" over rows of absolute angles, degrees.
pub(crate) fn max_angles_deg(angles: &[f64], n_links: usize) -> Vec<f64> {
    if n_links == 0 {
        return Vec::new();
    }
    (0..n_links)
        .map(|k| {
            angles
                .chunks_exact(n_links)
                .map(|a| wrapped_error_deg(a[k], 0.0))
                .fold(0.0, f64::max)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(angles: &[f64], rewards: &[f64]) -> Episode {
        Episode {
            angles: angles.to_vec(),
            rewards: rewards.to_vec(),
            ..Episode::default()
        }
    }

    #[test]
    fn the_angle_error_is_the_larger_links_tail_mean() {
        let pi = std::f64::consts::PI;
        // Two links; the last two rows count: link 1 exactly up, link 2 10° and 20° off.
        let e = episode(
            &[
                0.0,
                0.0,
                pi,
                pi + 10f64.to_radians(),
                pi,
                pi - 20f64.to_radians(),
            ],
            &[0.0; 3],
        );
        let s = score_episodes(&[&e], &Measure::AngleError, 2, 2).unwrap();
        assert!((s.per_link[0] - 0.0).abs() < 1e-9, "{s:?}");
        assert!((s.per_link[1] - 15.0).abs() < 1e-9, "{s:?}");
        assert!((s.score - 15.0).abs() < 1e-9);
        assert!((s.max_angle_deg[0] - 180.0).abs() < 1e-9, "{s:?}");
        assert!((s.max_angle_deg[1] - 170.0).abs() < 1e-9, "{s:?}");
    }

    #[test]
    fn final_cost_and_return_read_the_rewards() {
        let e = episode(&[], &[0.0, -4.0, -2.0, -1.0]);
        let cost = Measure::FinalCost {
            name: "distance_m".into(),
            success_below: 0.1,
        };
        let s = score_episodes(&[&e], &cost, 0, 2).unwrap();
        assert_eq!(s.score, 1.5);
        assert!(s.per_link.is_empty() && s.max_angle_deg.is_empty());
        let r = Measure::Return { success_at: None };
        let other = episode(&[], &[0.0, -1.0, -1.0, -1.0]);
        assert_eq!(score_episodes(&[&e, &other], &r, 0, 2).unwrap().score, -5.0);
    }

    #[test]
    fn the_angle_error_needs_angles() {
        let e = episode(&[], &[0.0, 1.0]);
        assert!(score_episodes(&[&e], &Measure::AngleError, 0, 1).is_err());
        assert!(score_episodes(&[], &Measure::AngleError, 1, 1).is_err());
    }
}
