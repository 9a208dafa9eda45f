//! The model rung of the ladder at the top: does the model know that an upright pole falls?
//!
//! A pole started a few degrees off upright, at rest and with no force, falls; the error grows
//! by a fixed factor each period (2.0-fold at the cart-pole's 0.1 s, linearised). A model that
//! predicts it staying cannot balance it, whatever the planner does, because the plan sees no
//! reason to push. This module starts the true system and the model from the same frames and
//! puts the two falls side by side, period by period, in degrees read off the frames the
//! model predicts and in the feature distance to the goal that the plan's cost sees.

use super::Ddm;
use crate::env::{off_upright_deg, pole_off_upright, wrapped_error_deg, Env};
use crate::{Error, Result};

/// One period of one fall, truth against model.
#[derive(Debug, Clone, PartialEq)]
pub struct FallRow {
    /// Where the pole started, degrees off upright.
    pub start_deg: f64,
    /// Periods since the start (1 is the first prediction).
    pub period: usize,
    /// The true pole's angle off upright, degrees, signed as the start.
    pub true_deg: f64,
    /// The angle of the library pose nearest the frame the model *encodes* from the true
    /// frame and decodes again: what the model sees of the truth, so that a reading error
    /// is not mistaken for a prediction error.
    pub seen_deg: f64,
    /// The angle of the library pose nearest the frame the model *predicts*, open loop from
    /// the two start frames.
    pub predicted_deg: f64,
    /// `‖z_k − z_goal‖`, the true frame's features' distance to the goal's.
    pub true_goal_distance: f64,
    /// `‖ẑ_k − z_goal‖`, the predicted features' distance to the goal's.
    pub predicted_goal_distance: f64,
    /// `‖ẑ_k − z_k‖`, the prediction's error in features.
    pub feature_error: f64,
}

/// Poses the readout compares a frame with: every whole degree of the pole, and for a cart
/// every 5 cm of the rail.
struct PoseLibrary {
    /// PCA coefficients of each pose's frame, `poses × pca_dim`.
    coefficients: Vec<f32>,
    /// The pole's angle off upright of each pose, degrees in `(−180, 180]`.
    offsets_deg: Vec<f64>,
    pca_dim: usize,
}

impl PoseLibrary {
    fn new(ddm: &Ddm, env: &mut dyn Env) -> Result<Self> {
        let cart_positions: Vec<f64> = match env.state_dim() {
            2 => vec![0.0],
            4 => (-20..=20).map(|i| i as f64 * 0.05).collect(),
            other => {
                return Err(Error::Unsupported(format!(
                    "the fall from the top needs one pole, alone (2 states) or on a cart (4), \
                     and '{}' has {other} states",
                    env.spec().name
                )))
            }
        };
        let mut frames = Vec::new();
        let mut offsets_deg = Vec::new();
        for &x in &cart_positions {
            for degree in -179..=180 {
                env.set_state(&pole_off_upright(env.state_dim(), degree as f64, x)?)?;
                frames.extend(env.render());
                offsets_deg.push(degree as f64);
            }
        }
        Ok(PoseLibrary {
            coefficients: ddm.pca().transform_batch(&frames),
            offsets_deg,
            pca_dim: ddm.pca().n_components(),
        })
    }

    /// The angle off upright of the pose whose PCA coefficients are nearest `coefficients`.
    fn nearest_deg(&self, coefficients: &[f32]) -> f64 {
        let distance = |pose: &[f32]| -> f32 {
            pose.iter()
                .zip(coefficients)
                .map(|(a, b)| (a - b).powi(2))
                .sum()
        };
        self.coefficients
            .chunks_exact(self.pca_dim)
            .map(distance)
            .zip(&self.offsets_deg)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(f64::NAN, |(_, &deg)| deg)
    }
}

/// For each start `offsets_deg` off upright (the cart, if any, at its mark), `periods`
/// periods of the true fall beside the model's open-loop prediction of it from the same two
/// frames (at rest, the previous frame is the same), with no torque before and `force` (N or
/// N·m, on every input) held over every period: 0 asks whether the model knows the top is
/// unstable, a push whether it knows what a force does there (the plan's lever). Needs a
/// system of one pole whose state can be set (p2t's single pendulums and cart-pole).
pub fn falls_from_the_top(
    ddm: &Ddm,
    env: &mut dyn Env,
    offsets_deg: &[f64],
    periods: usize,
    force: f64,
) -> Result<Vec<FallRow>> {
    if !force.is_finite() {
        return Err(Error::invalid(format!(
            "the force must be finite, got {force}"
        )));
    }
    if env.image_side() != ddm.image_side() {
        return Err(Error::invalid(format!(
            "the model reads {0}×{0} frames, the system renders {1}×{1}",
            ddm.image_side(),
            env.image_side()
        )));
    }
    let library = PoseLibrary::new(ddm, env)?;
    let goal = ddm.encode(&crate::env::required_target_frame(env)?);
    let no_force = vec![0.0; env.n_controls()];
    let pushed = vec![force; env.n_controls()];
    let distance = |a: &[f32], b: &[f32]| -> f64 {
        a.iter()
            .zip(b)
            .map(|(a, b)| ((a - b) as f64).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut rows = Vec::with_capacity(offsets_deg.len() * periods);
    for &start_deg in offsets_deg {
        env.set_state(&pole_off_upright(env.state_dim(), start_deg, 0.0)?)?;
        let start = env.render();
        let controls = vec![pushed.clone(); periods];
        let predicted = ddm.rollout_latent(&start, &start, &no_force, &controls);
        for (k, z_hat) in predicted.iter().enumerate() {
            env.step(&pushed)?;
            let theta = env.state().map_or(f64::NAN, |s| s[0]);
            let z = ddm.encode(&env.render());
            let decoder = ddm.nets().decoder();
            rows.push(FallRow {
                start_deg,
                period: k + 1,
                true_deg: off_upright_deg(theta),
                seen_deg: library.nearest_deg(&decoder.forward_one(&z)),
                predicted_deg: library.nearest_deg(&decoder.forward_one(z_hat)),
                true_goal_distance: distance(&z, &goal),
                predicted_goal_distance: distance(z_hat, &goal),
                feature_error: distance(z_hat, &z),
            });
        }
    }
    Ok(rows)
}

/// The mean over `rows` of how far the angle `read` gives (degrees off upright: the predicted
/// or the seen one) is from the true angle, the short way round: the rung's one number.
pub fn mean_gap_deg(rows: &[FallRow], read: impl Fn(&FallRow) -> f64) -> f64 {
    let gaps: f64 = rows
        .iter()
        .map(|r| wrapped_error_deg(read(r).to_radians(), r.true_deg.to_radians()))
        .sum();
    gaps / rows.len().max(1) as f64
}
