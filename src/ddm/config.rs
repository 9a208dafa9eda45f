//! The DDM's architecture and training parameters (§5), as serde structs the run
//! configuration of `p2t learn` embeds and `--set key=value` overrides.

use serde::{Deserialize, Serialize};

use super::PredictorInput;
use crate::nn::AdamConfig;
use crate::{Error, Result};

/// Widths of the encoder, decoder and predictor (paper §5.1, §5.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DdmConfig {
    /// Principal components a frame is reduced to before the encoder (paper §5: 100 for the
    /// pendulum, 512 for the double pendulum).
    pub pca_dim: usize,
    /// Dimension of the latent feature z (paper: 2 per link, enough for a periodic angle).
    pub z_dim: usize,
    /// Width of both hidden layers of the encoder and of the decoder (paper: 50, 256).
    pub hidden: usize,
    /// Width of both hidden layers of the predictor (paper: 100, 200).
    pub pred_hidden: usize,
    /// Also feed the predictor the previous period's torque, `(z_{t−1}, z_t, u_{t−1}, u_t)`.
    /// With a torque held over each period, two frames do not determine the rate at frame t:
    /// it depends on `u_{t−1}` too, which the agent knows because it applied it. Not in the
    /// paper (false: its `(z_{t−1}, z_t, u_t)`), adds `n_u · pred_hidden` weights.
    #[serde(default)]
    pub previous_torque: bool,
    /// The predictor's network gives the change from the constant-velocity guess,
    /// `ẑ_{t+1} = 2 z_t − z_{t−1} + f(z_{t−1}, z_t, u)`, rather than `ẑ_{t+1}` itself: what is
    /// left for it to learn is the acceleration, which gravity and the force set. Not in the
    /// paper (false).
    #[serde(default)]
    pub predict_change: bool,
}

impl Default for DdmConfig {
    /// The paper's architecture of the single pendulum (26 404 parameters); each preset's own
    /// is in the table of presets (`learn/presets.rs`).
    fn default() -> Self {
        DdmConfig {
            pca_dim: 100,
            z_dim: 2,
            hidden: 50,
            pred_hidden: 100,
            previous_torque: false,
            predict_change: false,
        }
    }
}

impl DdmConfig {
    /// Rejects zero widths, naming the field.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("pca_dim", self.pca_dim),
            ("z_dim", self.z_dim),
            ("hidden", self.hidden),
            ("pred_hidden", self.pred_hidden),
        ] {
            if v == 0 {
                return Err(Error::invalid(format!("{name} must be at least 1, got 0")));
            }
        }
        Ok(())
    }

    /// Encoder widths `pca_dim × hidden × hidden × z_dim`.
    pub fn encoder_sizes(&self) -> [usize; 4] {
        [self.pca_dim, self.hidden, self.hidden, self.z_dim]
    }

    /// Decoder widths `z_dim × hidden × hidden × pca_dim`.
    pub fn decoder_sizes(&self) -> [usize; 4] {
        [self.z_dim, self.hidden, self.hidden, self.pca_dim]
    }

    /// Predictor widths `(2 z_dim + n_u) × pred_hidden × pred_hidden × z_dim`, or
    /// `(2 z_dim + 2 n_u) × …` with [`previous_torque`](Self::previous_torque): the input is
    /// laid out by [`DdmConfig::predictor_input`].
    pub fn predictor_sizes(&self, n_u: usize) -> [usize; 4] {
        [
            self.predictor_input(n_u).width(),
            self.pred_hidden,
            self.pred_hidden,
            self.z_dim,
        ]
    }

    /// The predictor's input layout for `n_u` controls: `(z_{t−1}, z_t, u_t / u_max)`
    /// (eq. 3c), with `u_{t−1} / u_max` before `u_t` when
    /// [`previous_torque`](Self::previous_torque) is on.
    pub(crate) fn predictor_input(&self, n_u: usize) -> PredictorInput {
        PredictorInput::new(self.z_dim, n_u, self.previous_torque)
            .predicting_change(self.predict_change)
    }

    /// Trainable parameters of the three networks for `n_u` controls.
    pub fn n_params(&self, n_u: usize) -> usize {
        let count = |s: [usize; 4]| s.windows(2).map(|w| w[0] * w[1] + w[1]).sum::<usize>();
        count(self.encoder_sizes()) + count(self.decoder_sizes()) + count(self.predictor_sizes(n_u))
    }
}

/// How the DDM is trained: the loss of eq. 6, Adam, minibatches, validation and budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Adam step size.
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub lr: f32,
    /// Adam decay of the gradient mean.
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub beta1: f32,
    /// Adam decay of the squared-gradient mean.
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub beta2: f32,
    /// Adam's stabiliser added to the root of the second moment.
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub eps: f32,
    /// Decoupled weight decay per step, relative to lr (AdamW; 0: the paper's plain Adam).
    /// A regulariser for the few hundred triples of the first trials.
    #[serde(default)]
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub weight_decay: f32,
    /// The step size at `max_steps`, as a fraction of `lr`: the step size falls from `lr` to
    /// `lr · lr_final` along a half cosine over `max_steps` (1: constant, the paper's Adam).
    /// A falling step settles into the minimum the constant one keeps circling, so fewer steps
    /// reach the same validation loss.
    #[serde(default = "default_lr_final")]
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub lr_final: f32,
    /// Triples per minibatch.
    pub batch_size: usize,
    /// Weight α of the latent consistency term L (eq. 6; the paper uses 1).
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub alpha: f32,
    /// Treat the consistency target enc(x_{t+1}) as a constant, so that L trains only the
    /// predictor and the encoder of x_t, x_{t−1} (the authors' own code does this); the paper's
    /// eq. 6 differentiates through it (false).
    pub stop_gradient_target: bool,
    /// Hard cap on Adam steps.
    pub max_steps: usize,
    /// Evaluate the validation loss every this many steps.
    pub eval_every: usize,
    /// Stop after this many evaluations without a new best validation loss (0: never stop
    /// early); the best weights are kept.
    pub patience: usize,
    /// Fraction of the triples held out for validation, drawn at random (0: none, then
    /// training runs to max_steps and keeps the last weights).
    pub validation_fraction: f64,
    /// Orthogonal initialisations tried by a cold start ([`train_fresh`](super::train_fresh)):
    /// each is trained for `init_probe_steps` and the one with the lowest validation loss is
    /// trained on. An unlucky initial projection can fold the feature curve of a full turn into
    /// a figure eight, a local minimum training does not undo; 1 is the paper's single start.
    #[serde(default = "default_init_candidates")]
    pub init_candidates: usize,
    /// Adam steps each candidate initialisation is trained for before the choice.
    #[serde(default = "default_init_probe_steps")]
    pub init_probe_steps: usize,
    /// Split each minibatch into two halves computed on two threads; the halves are summed in
    /// a fixed order, so the result is the same with either setting.
    pub parallel: bool,
    /// Periods H the predictor is trained to predict on its own: from `ẑ_{t+1}` it runs on
    /// for `H − 1` more, each error against the encoded frame added to the loss (1: the
    /// paper's one step; see [`Ahead`](super::Ahead)).
    #[serde(default = "default_rollout_steps")]
    pub rollout_steps: usize,
    /// Weight β of the rollout's errors beyond the first step.
    #[serde(default = "default_rollout_weight")]
    #[serde(serialize_with = "crate::config::f32_as_typed")]
    pub rollout_weight: f32,
    /// Fit the PCA and train on every episode and its mirror image (frames flipped left to
    /// right, inputs negated; [`Dataset::with_mirror`](crate::data::Dataset::with_mirror)):
    /// for a camera square-on to a left–right symmetric system, twice the data and a model
    /// with no side to prefer at a symmetric goal (false: the data as recorded).
    #[serde(default)]
    pub mirror: bool,
}

impl Default for TrainConfig {
    /// Adam (lr 1e-3, Kingma & Ba's betas) at batch 128, α = 1, a 10 % validation split
    /// evaluated every 200 steps, stopping after 15 evaluations (3 000 steps) without a new
    /// best, at most 20 000 steps.
    ///
    /// Measured on `pendulum`, 1 000 random frames, seed 1 (validation R + P + L):
    /// lr 1e-3 gave 36.5 at 1k steps, 27.9 at 10k (the best), 30.1 at 20k, while the training
    /// loss kept falling (design §8) — so the budget is set by early stopping, with 20k as the
    /// cap (about 16 s here). lr 3e-4 reached 28.7 at 10k (lower P, higher R), lr 3e-3 no
    /// better at 4k, batch 32 28.8 at 10k, α = 50 or a stopped consistency gradient did not
    /// lower P on held-out data.
    fn default() -> Self {
        TrainConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
            lr_final: default_lr_final(),
            batch_size: 128,
            alpha: 1.0,
            stop_gradient_target: false,
            max_steps: 20_000,
            eval_every: 200,
            patience: 15,
            validation_fraction: 0.1,
            init_candidates: default_init_candidates(),
            init_probe_steps: default_init_probe_steps(),
            parallel: true,
            rollout_steps: default_rollout_steps(),
            rollout_weight: default_rollout_weight(),
            mirror: false,
        }
    }
}

fn default_lr_final() -> f32 {
    1.0
}

fn default_rollout_steps() -> usize {
    1
}

fn default_rollout_weight() -> f32 {
    1.0
}

fn default_init_candidates() -> usize {
    4
}

fn default_init_probe_steps() -> usize {
    1000
}

impl TrainConfig {
    /// Adam's parameters.
    pub fn adam(&self) -> AdamConfig {
        AdamConfig {
            lr: self.lr,
            beta1: self.beta1,
            beta2: self.beta2,
            eps: self.eps,
            weight_decay: self.weight_decay,
        }
    }

    /// The step size of Adam step `step` (0-based): `lr` falling to `lr · lr_final` along a
    /// half cosine over `max_steps`.
    pub(crate) fn lr_at(&self, step: usize) -> f32 {
        if self.lr_final >= 1.0 {
            return self.lr;
        }
        let progress = (step as f64 / self.max_steps.max(1) as f64).min(1.0);
        let fall = 0.5 * (1.0 + (std::f64::consts::PI * progress).cos());
        let fraction = self.lr_final as f64 + (1.0 - self.lr_final as f64) * fall;
        (self.lr as f64 * fraction) as f32
    }

    /// The most Adam steps a cold start takes: every initialisation probe, then `max_steps`.
    pub fn cold_start_budget(&self) -> usize {
        let probes = if self.init_candidates > 1 {
            self.init_candidates * self.init_probe_steps
        } else {
            0
        };
        probes + self.max_steps
    }

    /// Rejects values the training cannot run with, naming the field.
    pub fn validate(&self) -> Result<()> {
        self.adam().validate()?;
        for (name, v) in [
            ("batch_size", self.batch_size),
            ("max_steps", self.max_steps),
            ("eval_every", self.eval_every),
            ("init_candidates", self.init_candidates),
            ("init_probe_steps", self.init_probe_steps),
            ("rollout_steps", self.rollout_steps),
        ] {
            if v == 0 {
                return Err(Error::invalid(format!("{name} must be at least 1, got 0")));
            }
        }
        if !(self.lr_final.is_finite() && self.lr_final > 0.0 && self.lr_final <= 1.0) {
            return Err(Error::invalid(format!(
                "lr_final must be in (0, 1], got {}",
                self.lr_final
            )));
        }
        if !(self.alpha.is_finite() && self.alpha >= 0.0) {
            return Err(Error::invalid(format!(
                "alpha must be finite and ≥ 0, got {}",
                self.alpha
            )));
        }
        if !(self.rollout_weight.is_finite() && self.rollout_weight >= 0.0) {
            return Err(Error::invalid(format!(
                "rollout_weight must be finite and ≥ 0, got {}",
                self.rollout_weight
            )));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return Err(Error::invalid(format!(
                "validation_fraction must be in [0, 1), got {}",
                self.validation_fraction
            )));
        }
        Ok(())
    }
}
