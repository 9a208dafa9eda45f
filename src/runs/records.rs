//! What a run records per trial (`trials.csv`) and as a whole (`summary.json`).

use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

use crate::ddm::{LossTerms, RewardFit};
use crate::env::Measure;
use crate::nn::MatmulKernels;

/// What a choice saw: both models' errors under the rule, and which was kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelChoice {
    /// The retrained model's error: the mean squared pixel error of its open-loop
    /// predictions (`better-prediction`), or its episodes' mean squared pixel distance to the
    /// target frame over their last frames (`better-episodes`; where the plan steers by the
    /// reward, the system's measure on their rewards, lower better: a final cost, or minus a
    /// return); the same for its one greedy data episode (`better-greedy`).
    pub retrained_error: f64,
    /// The same for the previous model, where there is one.
    pub previous_error: Option<f64>,
    /// Whether the previous model was used (its error was the lower).
    pub kept_previous: bool,
}

impl ModelChoice {
    /// The error of the model the trial used.
    pub(crate) fn used_error(&self) -> Option<f64> {
        if self.kept_previous {
            self.previous_error
        } else {
            Some(self.retrained_error)
        }
    }
}

/// A model choice's error as `trials.csv` shows it: six decimals, or four significant digits
/// below 0.001 (a blurred view's distances are 10⁻⁵–10⁻⁴, which six decimals show as zero).
fn model_error(e: f64) -> String {
    if e != 0.0 && e.abs() < 1e-3 {
        format!("{e:.3e}")
    } else {
        format!("{e:.6}")
    }
}

/// One controlled trial: the model trained on everything before it, and its greedy test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Trial index, 1 for the first controlled trial.
    pub trial: usize,
    /// Frames behind the trial's score: those its model was trained on, and those of the
    /// trial's own episodes whose outcome chose the model it was tested with (under
    /// `better-episodes`, which runs them before the test, and `better-greedy`'s two judged
    /// episodes). Evaluation episodes, which nothing
    /// learns from, do not count.
    pub frames: usize,
    /// Steps of the system's own clock behind those frames (each frame but an episode's first,
    /// times `steps_per_decision`): the experience counted whole, the random trial's included.
    #[serde(default)]
    pub env_steps: usize,
    /// Wall time of fitting the PCA, seconds.
    #[serde(default)]
    pub pca_seconds: f64,
    /// Wall time of DDM training (initialisation probes included, and a trial's refits
    /// between its episodes where `refit_steps` asks for them), seconds.
    pub train_seconds: f64,
    /// Adam steps taken (early stopping may end before the cap).
    pub train_steps: usize,
    /// Weight α of the latent term in the totals below.
    pub alpha: f64,
    /// Per-term losses of eq. 6 (mean per triple) on the training split at the kept weights.
    pub train_loss: LossTerms,
    /// The same on the held-out split (zeros without one).
    pub val_loss: LossTerms,
    /// Median wall time of one NMPC decision in the test episode, milliseconds.
    pub control_ms_median: f64,
    /// Median L-BFGS-B iterations of one decision in the test episode.
    #[serde(default)]
    pub control_iterations_median: f64,
    /// Median cost-and-gradient evaluations of one decision in the test episode.
    #[serde(default)]
    pub control_evaluations_median: f64,
    /// Wall time of the test and ε-greedy episodes (simulation, encoding, NMPC), seconds.
    #[serde(default)]
    pub control_seconds: f64,
    /// The trial's score under the system's measure (design §7): for p2t's arms the test
    /// error, the larger link's mean angle error over the last 10 steps, in degrees.
    pub score: f64,
    /// The angle error per link (empty for other measures).
    pub score_per_link: Vec<f64>,
    /// Whether the score is a success under the system's measure.
    pub success: bool,
    /// Largest angle from "down" (degrees, per link) reached in the test episode (empty for a
    /// system without link angles).
    pub test_max_angle_deg: Vec<f64>,
    /// Largest angle from "down" (degrees, per link) in all data the model was trained on.
    pub data_max_angle_deg: Vec<f64>,
    /// Distance from `z_ref` to the nearest training feature, in units of the features' RMS
    /// spread about their mean: ≫ 1 means the target is an extrapolation.
    /// None for a system without a goal frame.
    pub target_feature_gap: Option<f64>,
    /// Mean final NMPC cost in the test episode (eq. 7).
    pub control_cost_mean: f64,
    /// Whether the controller's cost agrees with the task on the frames trained on: Spearman's
    /// ρ of each frame's feature distance to the goal with its task cost (+1: the same order;
    /// [`cost_agreement`](crate::learn::cost_agreement)). None where the data hold no
    /// task cost; absent from runs written before it existed.
    #[serde(default)]
    pub cost_agreement: Option<f64>,
    /// Under a `model_choice` rule other than `retrained`: both models' errors under the
    /// rule, and which the trial used (none where there was nothing to compare).
    #[serde(default)]
    pub model_choice: Option<ModelChoice>,
    /// How well the tested model's reward head predicted the periods held out of its fit
    /// (none where the system reports no reward that varies; absent from runs written
    /// before it existed).
    #[serde(default)]
    pub reward_fit: Option<RewardFit>,
    /// The tested model's evaluation episodes (`evaluation_episodes`), where the run asks
    /// for them.
    #[serde(default)]
    pub evaluation: Option<EvaluationTally>,
    /// Pixels by which the tested model's PCA blurs the frames: the system's `frame_blur`, or
    /// the blur a trial chose among `blur_candidates` (absent from runs written before it).
    #[serde(default)]
    pub frame_blur: f32,
}

/// A trial's evaluation episodes at a glance: a second, independent set of starts for the
/// model its test episodes scored.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvaluationTally {
    pub episodes: usize,
    /// How many of them are a success under the system's measure.
    pub successes: usize,
    /// The median of their scores.
    pub score_median: f64,
}

/// Header of `trials.csv` for a system scored by `measure` with `links` link angles.
fn trials_csv_header(measure: &Measure, links: usize) -> String {
    let mut cols: Vec<String> = [
        "trial",
        "frames",
        "env_steps",
        "pca_seconds",
        "train_seconds",
        "train_steps",
        "train_loss",
        "train_r",
        "train_p",
        "train_l",
        "val_loss",
        "val_r",
        "val_p",
        "val_l",
        "control_ms_median",
        "control_iterations_median",
        "control_evaluations_median",
        "control_seconds",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    cols.push(format!("test_{}", measure.name()));
    if links > 1 && *measure == Measure::AngleError {
        cols.extend((1..=links).map(|k| format!("test_error_link{k}_deg")));
    }
    cols.extend((1..=links).map(|k| format!("test_max_angle{k}_deg")));
    cols.extend((1..=links).map(|k| format!("data_max_angle{k}_deg")));
    cols.push("target_feature_gap".into());
    cols.push("control_cost_mean".into());
    cols.extend(
        [
            "retrained_model_error",
            "previous_model_error",
            "kept_previous_model",
            "cost_agreement",
            "reward_rmse",
            "reward_r2",
            "eval_episodes",
            "eval_successes",
            "eval_score_median",
            "frame_blur",
        ]
        .map(String::from),
    );
    cols.join(",")
}

/// `trials.csv`: one row per controlled trial, its score in the column the measure names.
pub(crate) fn trials_csv(records: &[TrialRecord], measure: &Measure, links: usize) -> String {
    let mut out = trials_csv_header(measure, links);
    out.push('\n');
    for r in records {
        let mut row = format!(
            "{},{},{},{:.3},{:.3},{}",
            r.trial, r.frames, r.env_steps, r.pca_seconds, r.train_seconds, r.train_steps
        );
        for l in [r.train_loss, r.val_loss] {
            let _ = write!(
                row,
                ",{:.6},{:.6},{:.6},{:.6}",
                l.total(r.alpha),
                l.reconstruction,
                l.prediction,
                l.consistency
            );
        }
        let _ = write!(
            row,
            ",{:.4},{:.1},{:.1},{:.3},{:.3}",
            r.control_ms_median,
            r.control_iterations_median,
            r.control_evaluations_median,
            r.control_seconds,
            r.score
        );
        if links > 1 {
            for e in &r.score_per_link {
                let _ = write!(row, ",{e:.3}");
            }
        }
        for a in r.test_max_angle_deg.iter().chain(&r.data_max_angle_deg) {
            let _ = write!(row, ",{a:.2}");
        }
        let gap = r
            .target_feature_gap
            .map_or(String::new(), |g| format!("{g:.4}"));
        let _ = write!(row, ",{gap},{:.6}", r.control_cost_mean);
        match &r.model_choice {
            Some(c) => {
                let previous = c.previous_error.map_or(String::new(), model_error);
                let _ = write!(
                    row,
                    ",{},{previous},{}",
                    model_error(c.retrained_error),
                    c.kept_previous
                );
            }
            None => row.push_str(",,,"),
        }
        if let Some(rho) = r.cost_agreement {
            let _ = write!(row, ",{rho:.4}");
        } else {
            row.push(',');
        }
        match &r.reward_fit {
            Some(fit) => {
                let _ = write!(row, ",{},{:.4}", model_error(fit.rmse), fit.r2);
            }
            None => row.push_str(",,"),
        }
        match &r.evaluation {
            Some(e) => {
                let _ = write!(row, ",{},{},{:.3}", e.episodes, e.successes, e.score_median);
            }
            None => row.push_str(",,,"),
        }
        let _ = write!(row, ",{}", r.frame_blur);
        out.push_str(&row);
        out.push('\n');
    }
    out
}

/// One trial's line of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSummary {
    pub trial: usize,
    pub frames: usize,
    /// Steps of the system's own clock behind those frames (see [`TrialRecord::env_steps`]).
    #[serde(default)]
    pub env_steps: usize,
    /// The score under the run's measure.
    pub score: f64,
    /// The angle error per link (empty for other measures).
    pub score_per_link: Vec<f64>,
    pub success: bool,
    pub train_seconds: f64,
    pub control_ms_median: f64,
    /// The trial's evaluation episodes, where the run asked for them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation: Option<EvaluationTally>,
}

/// `summary.json`: the run at a glance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The system's name.
    pub system: String,
    /// The measure the scores hold, and its success rule.
    pub measure: Measure,
    pub seed: u64,
    /// Trainable parameters of the DDM.
    pub parameters: usize,
    pub frames_per_trial: usize,
    pub trials: Vec<TrialSummary>,
    /// First controlled trial whose score is a success, if any.
    pub first_success_trial: Option<usize>,
    /// Frames the model of that trial was trained on.
    pub frames_to_success: Option<usize>,
    /// Steps of the system's own clock behind those frames.
    #[serde(default)]
    pub env_steps_to_success: Option<usize>,
    /// Score of the last trial.
    pub final_score: Option<f64>,
    /// Wall time of the whole run (summed over resumed parts), seconds.
    pub wall_seconds: f64,
    /// The kernels that ran the networks' large products in the process that wrote this
    /// (`tiles` or `fma`, [`MatmulKernels`]): the same seed gives the same numbers on the
    /// same kernels.
    #[serde(default)]
    pub matmul: Option<String>,
}

impl Summary {
    /// The summary of `records` of a run of `system` scored by `measure`.
    pub(crate) fn from_records(
        system: &str,
        measure: &Measure,
        seed: u64,
        parameters: usize,
        frames_per_trial: usize,
        records: &[TrialRecord],
        wall_seconds: f64,
    ) -> Self {
        let first = records.iter().find(|r| r.success);
        Summary {
            system: system.to_string(),
            measure: measure.clone(),
            seed,
            parameters,
            frames_per_trial,
            trials: records
                .iter()
                .map(|r| TrialSummary {
                    trial: r.trial,
                    frames: r.frames,
                    env_steps: r.env_steps,
                    score: r.score,
                    score_per_link: r.score_per_link.clone(),
                    success: r.success,
                    train_seconds: r.train_seconds,
                    control_ms_median: r.control_ms_median,
                    evaluation: r.evaluation,
                })
                .collect(),
            first_success_trial: first.map(|r| r.trial),
            frames_to_success: first.map(|r| r.frames),
            env_steps_to_success: first.map(|r| r.env_steps),
            final_score: records.last().map(|r| r.score),
            wall_seconds,
            matmul: Some(MatmulKernels::in_use().name().to_string()),
        }
    }
}

/// The table a finished run prints: one line per trial (frames, score, success) and the
/// first success.
pub fn summary_table(summary: &Summary) -> String {
    let measure = &summary.measure;
    let mut out = format!(
        "trial  frames  {:>12}\n",
        format!("test {}", measure.name())
    );
    for t in &summary.trials {
        let mark = if t.success {
            format!("  {}", measure.success_rule())
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "{:>5}  {:>6}  {:>12.2}{mark}",
            t.trial, t.frames, t.score
        );
    }
    match summary.first_success_trial {
        Some(k) => {
            let _ = write!(
                out,
                "first success at trial {k} ({} frames); {:.0} s in all",
                summary.frames_to_success.unwrap_or(0),
                summary.wall_seconds
            );
        }
        None => {
            let _ = write!(
                out,
                "no trial succeeded ({} {}); {:.0} s in all",
                measure.name(),
                measure.success_rule(),
                summary.wall_seconds
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::model_error;

    #[test]
    fn a_model_choices_small_errors_keep_their_digits() {
        assert_eq!(model_error(0.005148), "0.005148");
        assert_eq!(model_error(2.3456e-5), "2.346e-5");
        assert_eq!(model_error(0.0), "0.000000");
    }
}
