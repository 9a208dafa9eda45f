//! Statistics over several seeds of the same configuration (`aggregate.json`).

use serde::{Deserialize, Serialize};

use super::records::Summary;
use crate::env::Measure;
use crate::report::CurveBand;

/// Score statistics of one trial index across seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialStats {
    pub trial: usize,
    /// Frames trained on (the same for every seed).
    pub frames: usize,
    /// Seeds that reached this trial.
    pub runs: usize,
    pub median_score: f64,
    /// First and third quartile of the score.
    pub q1_score: f64,
    pub q3_score: f64,
    pub min_score: f64,
    pub max_score: f64,
    /// Fraction of seeds whose score at this trial is a success.
    pub success_rate: f64,
}

/// `aggregate.json`: every seed's outcome and the per-trial statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    pub system: String,
    pub measure: Measure,
    pub seeds: Vec<u64>,
    pub per_trial: Vec<TrialStats>,
    /// Per seed: first successful trial (null if never).
    pub first_success_trial: Vec<Option<usize>>,
    /// Per seed: score of its last trial.
    pub final_score: Vec<Option<f64>>,
    pub wall_seconds: Vec<f64>,
}

impl Aggregate {
    /// Statistics over the summaries of several seeds.
    pub(crate) fn from_summaries(summaries: &[Summary]) -> Self {
        let trials = summaries.iter().map(|s| s.trials.len()).max().unwrap_or(0);
        let per_trial = (0..trials)
            .map(|i| {
                let runs: Vec<_> = summaries.iter().filter_map(|s| s.trials.get(i)).collect();
                let mut scores: Vec<f64> = runs.iter().map(|t| t.score).collect();
                scores.sort_by(f64::total_cmp);
                TrialStats {
                    trial: runs[0].trial,
                    frames: runs[0].frames,
                    runs: runs.len(),
                    median_score: quantile(&scores, 0.5),
                    q1_score: quantile(&scores, 0.25),
                    q3_score: quantile(&scores, 0.75),
                    min_score: scores[0],
                    max_score: scores[scores.len() - 1],
                    success_rate: runs.iter().filter(|t| t.success).count() as f64
                        / runs.len() as f64,
                }
            })
            .collect();
        Aggregate {
            system: summaries
                .first()
                .map(|s| s.system.clone())
                .unwrap_or_default(),
            measure: summaries
                .first()
                .map_or(Measure::AngleError, |s| s.measure.clone()),
            seeds: summaries.iter().map(|s| s.seed).collect(),
            per_trial,
            first_success_trial: summaries.iter().map(|s| s.first_success_trial).collect(),
            final_score: summaries.iter().map(|s| s.final_score).collect(),
            wall_seconds: summaries.iter().map(|s| s.wall_seconds).collect(),
        }
    }
}

impl Aggregate {
    /// The per-trial statistics as the figures draw them.
    pub(crate) fn bands(&self) -> Vec<CurveBand> {
        self.per_trial
            .iter()
            .map(|t| CurveBand {
                trial: t.trial,
                frames: t.frames,
                median: t.median_score,
                q1: t.q1_score,
                q3: t.q3_score,
                success_rate: t.success_rate,
            })
            .collect()
    }
}

/// Linear-interpolation quantile of sorted values.
pub(crate) fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
    }
}
