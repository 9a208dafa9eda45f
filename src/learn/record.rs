//! The record of a finished trial, from what the trial saw (the row it adds to the run
//! folder's `trials.csv`).

use crate::data::{Dataset, Episode};
use crate::ddm::{Ddm, TrainReport};
use crate::env::{Measure, SystemSpec};
use crate::runs::{ModelChoice, TrialRecord};

use super::cost_agreement::cost_agreement;
use super::episode::ControlledEpisode;
use super::score::{max_angles_deg, EpisodeScore};

/// Where a trial's wall time went, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TrialTimes {
    pub pca: f64,
    pub train: f64,
    pub control: f64,
}

/// The record of a finished trial. `data` is what the model was trained on (before this
/// trial's episodes are appended); `consulted`, the trial's own episodes whose outcome chose
/// the model it was tested with (a model choice's), which its experience counts too;
/// `test` is its first test episode.
#[allow(clippy::too_many_arguments)]
pub(crate) fn trial_record(
    trial: usize,
    data: &Dataset,
    consulted: &[Episode],
    ddm: &Ddm,
    z_ref: Option<&[f32]>,
    report: &TrainReport,
    alpha: f64,
    times: TrialTimes,
    test: &ControlledEpisode,
    score: &EpisodeScore,
    measure: &Measure,
    model_choice: Option<ModelChoice>,
) -> TrialRecord {
    let (iterations, evaluations) = test.solver_effort_median();
    let z = ddm.encode_batch(data.frames());
    let agreement = z_ref.map_or(f64::NAN, |z_ref| cost_agreement(data, &z, z_ref, measure));
    TrialRecord {
        trial,
        frames: data.len() + consulted.iter().map(Episode::len).sum::<usize>(),
        env_steps: data.env_steps()
            + consulted
                .iter()
                .map(|e| e.len().saturating_sub(1) * data.system().steps_per_decision)
                .sum::<usize>(),
        pca_seconds: times.pca,
        train_seconds: times.train,
        train_steps: report.steps,
        alpha,
        train_loss: report.train,
        val_loss: report.validation.unwrap_or_default(),
        control_ms_median: test.control_ms_median(),
        control_iterations_median: iterations,
        control_evaluations_median: evaluations,
        control_seconds: times.control,
        score: score.score,
        score_per_link: score.per_link.clone(),
        success: measure.is_success(score.score),
        test_max_angle_deg: score.max_angle_deg.clone(),
        data_max_angle_deg: max_angles_deg(data.angles(), data.n_links()),
        target_feature_gap: z_ref
            .map(|z_ref| target_feature_gap(&z, z_ref))
            .filter(|gap| gap.is_finite()),
        control_cost_mean: test.mean_cost(),
        cost_agreement: agreement.is_finite().then_some(agreement),
        model_choice,
        reward_fit: ddm.reward().map(|head| *head.fit()),
        evaluation: None,
        frame_blur: ddm.pca().blur(),
    }
}

/// `tests/trial-K.csv`: a trial's first greedy test episode, for p2t's arms in the `simulate`
/// CSV format, for other systems as `t, state…, u…, reward`.
pub(crate) fn test_csv(system: &SystemSpec, test: &ControlledEpisode) -> String {
    if system.is_preset() {
        test.trajectory(system.n_controls, system.dt).to_csv()
    } else {
        crate::data::episode_csv(&test.episode, system.n_controls, system.dt)
    }
}

/// Distance from `z_ref` to the nearest of the features `z` (row-major, `z_ref.len()` wide),
/// in units of the features' RMS distance to their mean. Near 0: the target looks like frames
/// the model has seen; ≫ 1: `z_ref` is an extrapolation (design §8).
pub(crate) fn target_feature_gap(z: &[f32], z_ref: &[f32]) -> f64 {
    let n_z = z_ref.len();
    let rows = z.len() / n_z.max(1);
    if rows == 0 {
        return f64::NAN;
    }
    let mut mean = vec![0.0f64; n_z];
    for row in z.chunks_exact(n_z) {
        for (m, &v) in mean.iter_mut().zip(row) {
            *m += v as f64 / rows as f64;
        }
    }
    let dist2 = |row: &[f32], c: &dyn Fn(usize) -> f64| -> f64 {
        row.iter()
            .enumerate()
            .map(|(i, &v)| (v as f64 - c(i)).powi(2))
            .sum()
    };
    let spread = (z
        .chunks_exact(n_z)
        .map(|r| dist2(r, &|i| mean[i]))
        .sum::<f64>()
        / rows as f64)
        .sqrt();
    let nearest = z
        .chunks_exact(n_z)
        .map(|r| crate::ddm::feature_distance_sq(r, z_ref))
        .fold(f64::INFINITY, f64::min)
        .sqrt();
    nearest / spread.max(f64::MIN_POSITIVE)
}
