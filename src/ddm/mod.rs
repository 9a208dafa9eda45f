//! The deep dynamical model (§5): a fixed PCA front end, then an encoder to low-dimensional
//! features, a predictor of the next feature from two features and a torque, and a decoder
//! back to frames, trained jointly on the loss of eq. 6.
//!
//! - [`DdmConfig`], [`TrainConfig`]: architecture and training parameters, per preset.
//! - [`Ddm`]: `encode`, `decode`, `predict`, open-loop `rollout`; the predictor's weights are
//!   readable ([`Ddm::predictor`]) for the NMPC's own fused rollout.
//! - [`DdmNets`]: the three networks, whose widths are checked against the configuration when
//!   they are built and cannot be changed after.
//! - [`train`]: joint training with Adam, validation and early stopping.
//! - [`JointLoss`]: eq. 6 and its exact gradient over batched passes.
//! - [`PredictorInput`]: the order of the predictor's inputs, for everything that builds them
//!   or reads their gradient.
//! - checkpoints ([`Ddm::save`], [`Ddm::load`]) and the latent sweeps of paper Fig. 4.
//! - [`RewardHead`], [`fit_reward_head`]: the environment's reward of a period predicted from
//!   the features at its two ends, fitted after the DDM on its features.
//! - [`falls_from_the_top`]: the model rung at the top, a pole's fall from near upright,
//!   predicted against true.
//!
//! ## Reference
//! Paper §3 (eq. 3–7) and §5; design §5.

mod checkpoint;
mod config;
mod fall;
mod input;
mod latent;
mod loss;
mod model;
mod reward;
mod train;

pub use config::{DdmConfig, TrainConfig};
pub use fall::{falls_from_the_top, mean_gap_deg, FallRow};
pub use input::PredictorInput;
pub use latent::principal_plane;
pub use latent::{latent_sweep, winding_number, LatentSweep};
pub use loss::{Ahead, JointLoss, LossOptions, LossTerms, TripleBatch};
pub use model::{Ddm, DdmNets};
pub use reward::{fit_reward_head, RewardConfig, RewardFit, RewardHead};

/// `‖a − b‖²` of two feature vectors, summed in f64: the goal cost's term (the paper's eq. 7)
/// wherever it is read off encoded frames rather than planned on.
pub fn feature_distance_sq(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum()
}
pub use train::{
    train, train_fresh, training_data, ColdStartProgress, EpochReport, TrainReport, TrainingStop,
};
