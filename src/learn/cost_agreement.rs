//! Does the controller's cost agree with the task? A diagnostic of every trial (design §7).
//!
//! The NMPC minimises the squared distance of predicted features to the goal frame's
//! features. That leads to the goal only where frames nearer the goal in the task's own
//! terms also lie nearer it in feature space. A feature map that folds (a thin pole, whose
//! hanging frames look as unlike the goal as frames 30° off it) breaks this, and no planner
//! or horizon mends it. So each trial ranks the frames it trained on by both and reports how
//! well the two orders agree: Spearman's ρ, +1 where the feature distance orders the frames
//! exactly as the task does.

use crate::data::Dataset;
use crate::ddm::feature_distance_sq;
use crate::env::{wrapped_error_deg, Measure};

/// Spearman's rank correlation of the feature distance to the goal, `‖enc(x) − z_ref‖²`, with
/// the task's own cost of each frame of `data` (`z` its encodings, row-major): for systems
/// scored by link angles the largest link's angle error to "up", for others minus the reward
/// of the period that led to the frame (episode starts, which no step led to, are left out).
/// NaN where the data hold no such cost or fewer than two frames.
pub fn cost_agreement(data: &Dataset, z: &[f32], z_ref: &[f32], measure: &Measure) -> f64 {
    let n_z = z_ref.len().max(1);
    let distance = |row: usize| feature_distance_sq(&z[row * n_z..(row + 1) * n_z], z_ref);
    let (mut feature, mut task) = (Vec::new(), Vec::new());
    match measure {
        Measure::AngleError => {
            let links = data.n_links();
            if links == 0 {
                return f64::NAN;
            }
            for (row, angles) in data.angles().chunks_exact(links).enumerate() {
                let error = angles
                    .iter()
                    .map(|&a| wrapped_error_deg(a, std::f64::consts::PI))
                    .fold(0.0, f64::max);
                feature.push(distance(row));
                task.push(error);
            }
        }
        Measure::FinalCost { .. } | Measure::Return { .. } => {
            let rewards = data.rewards();
            for row in data.rewarded_rows() {
                feature.push(distance(row));
                task.push(-rewards[row]);
            }
        }
    }
    rank_correlation(&feature, &task)
}

/// Spearman's ρ of two samples: the Pearson correlation of their ranks, ties given the mean of
/// the ranks they span. NaN for fewer than two pairs or a constant sample.
pub(crate) fn rank_correlation(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() || a.len() < 2 {
        return f64::NAN;
    }
    pearson(&ranks(a), &ranks(b))
}

/// Ranks from 0, ties sharing the mean of the ranks they span.
fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
    let mut ranks = vec![0.0; values.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        let shared = (start + end - 1) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = shared;
        }
        start = end;
    }
    ranks
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (mean_a, mean_b) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        ab += (x - mean_a) * (y - mean_b);
        aa += (x - mean_a).powi(2);
        bb += (y - mean_b).powi(2);
    }
    if aa == 0.0 || bb == 0.0 {
        return f64::NAN;
    }
    ab / (aa * bb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_correlation_is_one_for_any_increasing_map_and_minus_one_reversed() {
        let a = [0.1, 3.0, 2.0, 7.5, -1.0];
        let cubed: Vec<f64> = a.iter().map(|x| x * x * x + 4.0).collect();
        assert!((rank_correlation(&a, &cubed) - 1.0).abs() < 1e-12);
        let reversed: Vec<f64> = a.iter().map(|x| -x.exp()).collect();
        assert!((rank_correlation(&a, &reversed) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn ties_share_their_mean_rank() {
        assert_eq!(ranks(&[5.0, 1.0, 5.0, 3.0]), vec![2.5, 0.0, 2.5, 1.0]);
        // The textbook case: ρ of (1, 2, 3, 4, 5) and (2, 1, 4, 3, 5) is 0.8.
        let rho = rank_correlation(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 1.0, 4.0, 3.0, 5.0]);
        assert!((rho - 0.8).abs() < 1e-12, "{rho}");
    }

    #[test]
    fn too_little_or_constant_data_has_no_correlation() {
        assert!(rank_correlation(&[1.0], &[2.0]).is_nan());
        assert!(rank_correlation(&[1.0, 2.0, 3.0], &[4.0, 4.0, 4.0]).is_nan());
        assert!(rank_correlation(&[1.0, 2.0], &[1.0]).is_nan());
    }
}
