//! The reward head: the environment's reward of a period, predicted from the features at its
//! two ends and the input held over it, `r̂(z_t, z_{t+1}, u_t)` (design §5.3).
//!
//! **Why both ends.** Environments differ in when they charge a period: Gymnasium's
//! Pendulum-v1 charges the state it starts from (`θ² + 0.1 θ̇² + 0.001 u²` before the step),
//! dm_control's tasks the state it ends in. A head that reads both ends and the input fits
//! either, and over a decision of several environment steps (a frame skip) the sum of their
//! rewards depends on both.
//!
//! **Why after the DDM, on its frozen features.** The NMPC plans on the features the DDM's
//! encoder and predictor give, so the head must be right on *those*; fitting it afterwards
//! leaves the DDM exactly as it was (a run whose cost ignores the reward is unchanged, bit for
//! bit) and costs a fraction of a second. The pixel agents (PlaNet, Dreamer) train the head
//! jointly; that would also shape the features, and is not measured here.
//!
//! The head predicts the reward standardised by its mean and spread over the data, so that
//! its weight in the plan's cost means the same on every environment.

use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{Ddm, PredictorInput};
use crate::data::Dataset;
use crate::nn::{Adam, AdamConfig, Mlp, MlpWorkspace};
use crate::{Error, Result};

/// How the reward head is sized and fitted (a run's `[reward]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Width of the head's two hidden layers.
    pub hidden: usize,
    /// Adam steps of the fit.
    pub steps: usize,
    /// Adam's step size.
    pub lr: f32,
    /// Periods per minibatch.
    pub batch_size: usize,
    /// Fraction of the periods held out to choose the kept weights and to report the error.
    pub validation_fraction: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            hidden: 64,
            steps: 3_000,
            lr: 1e-3,
            batch_size: 128,
            validation_fraction: 0.1,
        }
    }
}

/// Evaluations of the held-out periods during a fit: the kept weights are the best of them.
const EVALUATIONS: usize = 15;

impl RewardConfig {
    /// Rejects settings the fit cannot run with, naming the field.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("hidden", self.hidden),
            ("steps", self.steps),
            ("batch_size", self.batch_size),
        ] {
            if v == 0 {
                return Err(Error::invalid(format!("{name} must be at least 1, got 0")));
            }
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::invalid(format!(
                "lr must be finite and > 0, got {}",
                self.lr
            )));
        }
        if !(0.0..0.5).contains(&self.validation_fraction) {
            return Err(Error::invalid(format!(
                "validation_fraction must be in [0, 0.5), got {}",
                self.validation_fraction
            )));
        }
        Ok(())
    }
}

/// The fitted head: a `Linear–ReLU–Linear–ReLU–Linear` network from `[z_t, z_{t+1},
/// u_t/u_max]` to the standardised reward, and what turns its output back into reward.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardHead {
    net: Mlp,
    /// Mean and spread of the rewards it was fitted to: `r = mean + scale · output`.
    mean: f64,
    scale: f64,
    /// Mean of the goal cost `‖z − z_ref‖²` over the frames it was fitted on (1 where no goal
    /// was given): what one unit of standardised reward is worth beside the goal cost in a
    /// plan that uses both ([`crate::control::CostTerms`]).
    goal_scale: f64,
    /// How well it predicted the periods held out of its fit.
    fit: RewardFit,
}

/// How well a fitted head predicts the held-out periods' rewards.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RewardFit {
    /// Root-mean-square error of a period's predicted reward, in the environment's units.
    pub rmse: f64,
    /// `1 − MSE / variance` of the held-out rewards: 1 is exact, 0 no better than their mean.
    pub r2: f64,
    /// Periods fitted on and held out.
    pub train_periods: usize,
    pub validation_periods: usize,
}

impl RewardHead {
    /// A head from its parts, as a checkpoint stores them; the network must take `[z_t,
    /// z_{t+1}, u_t]` of `n_z` features and `n_u` inputs and give one value.
    pub fn from_parts(
        net: Mlp,
        n_z: usize,
        n_u: usize,
        mean: f64,
        scale: f64,
        goal_scale: f64,
        fit: RewardFit,
    ) -> Result<Self> {
        let width = Self::input(n_z, n_u).width();
        if net.n_in() != width || net.n_out() != 1 {
            return Err(Error::invalid(format!(
                "a reward head of {n_z} feature(s) and {n_u} input(s) maps {width} values to 1, \
                 this network {} to {}",
                net.n_in(),
                net.n_out()
            )));
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(mean.is_finite() && positive(scale) && positive(goal_scale)) {
            return Err(Error::invalid(format!(
                "a reward head needs a finite mean and positive scales, got mean {mean}, scale \
                 {scale}, goal scale {goal_scale}"
            )));
        }
        Ok(RewardHead {
            net,
            mean,
            scale,
            goal_scale,
            fit,
        })
    }

    /// The layout of the head's input row: the predictor's own, without the previous input,
    /// its `z_prev` slot holding `z_t` and its `z_now` slot `z_{t+1}`.
    pub fn input(n_z: usize, n_u: usize) -> PredictorInput {
        PredictorInput::new(n_z, n_u, false)
    }

    /// The network, its output the standardised reward.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// Mean of the rewards fitted to.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Spread (standard deviation) of the rewards fitted to.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// How well it predicted the periods held out of its fit.
    pub fn fit(&self) -> &RewardFit {
        &self.fit
    }

    /// Mean goal cost over the frames fitted on (see the field).
    pub fn goal_scale(&self) -> f64 {
        self.goal_scale
    }

    /// The predicted reward of a period from `z_now` to `z_next` under `u_scaled` (the input
    /// over its limit, as [`Ddm`] scales it), in the environment's units.
    pub fn predict(&self, z_now: &[f32], z_next: &[f32], u_scaled: &[f32]) -> f64 {
        let input = Self::input(z_now.len(), u_scaled.len());
        let mut row = vec![0.0; input.width()];
        input.write(z_now, z_next, u_scaled, &mut row);
        self.mean + self.scale * f64::from(self.net.forward_one(&row)[0])
    }
}

/// The periods of `data` as the head's rows: `[z_t, z_{t+1}, u_t/u_max]` and the reward of
/// the period (the one recorded with frame `t + 1`), for every period inside an episode.
fn periods(ddm: &Ddm, data: &Dataset, z: &[f32]) -> (Vec<f32>, Vec<f64>) {
    let (n_z, n_u) = (ddm.z_dim(), ddm.n_controls());
    let input = RewardHead::input(n_z, n_u);
    let width = input.width();
    let (mut rows, mut rewards) = (Vec::new(), Vec::new());
    let mut row = vec![0.0; width];
    for episode in data.episodes() {
        for t in episode.start..episode.end.saturating_sub(1) {
            let u = ddm.normalize_control(data.control(t));
            input.write(
                &z[t * n_z..(t + 1) * n_z],
                &z[(t + 1) * n_z..(t + 2) * n_z],
                &u,
                &mut row,
            );
            rows.extend_from_slice(&row);
            rewards.push(data.rewards()[t + 1]);
        }
    }
    (rows, rewards)
}

/// Fits a reward head to the periods of `data` on `ddm`'s features (`z_ref`, the goal's, if
/// one is given). `None` where the rewards carry nothing to learn: fewer than 10 periods, or
/// the same reward for all of them (p2t's presets, which report none).
pub fn fit_reward_head<R: Rng + ?Sized>(
    ddm: &Ddm,
    data: &Dataset,
    z_ref: Option<&[f32]>,
    config: &RewardConfig,
    rng: &mut R,
) -> Result<Option<RewardHead>> {
    config.validate()?;
    let (n_z, n_u) = (ddm.z_dim(), ddm.n_controls());
    let z = ddm.encode_batch(data.frames());
    let (rows, rewards) = periods(ddm, data, &z);
    let n = rewards.len();
    let mean = rewards.iter().sum::<f64>() / n.max(1) as f64;
    let variance = rewards.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n.max(1) as f64;
    let scale = variance.sqrt();
    let varies = scale.is_finite() && scale > 1e-9 * mean.abs().max(1.0);
    if n < 10 || !varies {
        return Ok(None);
    }
    let targets: Vec<f32> = rewards
        .iter()
        .map(|r| ((r - mean) / scale) as f32)
        .collect();
    let width = RewardHead::input(n_z, n_u).width();

    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(rng);
    let held_out = ((n as f64 * config.validation_fraction).round() as usize).min(n - 1);
    let (validation, train) = order.split_at(held_out);
    let gather = |ids: &[usize]| -> (Vec<f32>, Vec<f32>) {
        let mut x = Vec::with_capacity(ids.len() * width);
        for &i in ids {
            x.extend_from_slice(&rows[i * width..(i + 1) * width]);
        }
        (x, ids.iter().map(|&i| targets[i]).collect())
    };
    let (val_x, val_y) = gather(validation);
    let judged = if validation.is_empty() {
        gather(train)
    } else {
        (val_x, val_y)
    };

    let hidden = config.hidden;
    let mut net = Mlp::orthogonal(&[width, hidden, hidden, 1], rng);
    let mut grad = Mlp::zeros(&net.sizes());
    let adam_config = AdamConfig {
        lr: config.lr,
        ..AdamConfig::default()
    };
    let mut adam = Adam::new(adam_config, net.n_params());
    let mut ws = MlpWorkspace::new();
    let batch = config.batch_size.min(train.len());
    let mut shuffled = train.to_vec();
    let mut at = shuffled.len();
    let every = config.steps.div_ceil(EVALUATIONS).max(1);
    let mut best = (mean_squared_error(&net, &judged, &mut ws), net.clone());
    let mut d_out = vec![0.0f32; batch];
    for step in 1..=config.steps {
        if at + batch > shuffled.len() {
            shuffled.shuffle(rng);
            at = 0;
        }
        let (x, y) = gather(&shuffled[at..at + batch]);
        at += batch;
        let out = net.forward_batch(&x, batch, &mut ws);
        for ((d, &o), &t) in d_out.iter_mut().zip(out).zip(&y) {
            *d = 2.0 * (o - t) / batch as f32;
        }
        grad.fill_zero();
        net.backward_batch(&x, &mut ws, &d_out, &mut grad, None);
        adam.update(net.tensors_mut().zip(grad.tensors()));
        if step % every == 0 || step == config.steps {
            let error = mean_squared_error(&net, &judged, &mut ws);
            if error < best.0 {
                best = (error, net.clone());
            }
        }
    }
    let (error, net) = best;
    if !net.tensors().flatten().all(|v| v.is_finite()) {
        return Err(Error::NonFinite("a reward head weight".into()));
    }
    let spread = variance_of(&judged.1);
    let goal_scale = z_ref.map_or(1.0, |z_ref| mean_goal_cost(&z, z_ref));
    let fit = RewardFit {
        rmse: scale * error.sqrt(),
        r2: if spread > 0.0 {
            1.0 - error / spread
        } else {
            0.0
        },
        train_periods: train.len(),
        validation_periods: validation.len(),
    };
    let head = RewardHead::from_parts(net, n_z, n_u, mean, scale, goal_scale.max(1e-12), fit)?;
    Ok(Some(head))
}

/// Mean squared error of `net` on the rows and targets `set`, in standardised units.
fn mean_squared_error(net: &Mlp, set: &(Vec<f32>, Vec<f32>), ws: &mut MlpWorkspace) -> f64 {
    let (x, y) = set;
    let out = net.forward_batch(x, y.len(), ws);
    let total: f64 = out
        .iter()
        .zip(y)
        .map(|(&o, &t)| f64::from(o - t).powi(2))
        .sum();
    total / y.len().max(1) as f64
}

fn variance_of(values: &[f32]) -> f64 {
    let n = values.len().max(1) as f64;
    let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    values
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / n
}

/// Mean of `‖z − z_ref‖²` over the rows of `z`.
fn mean_goal_cost(z: &[f32], z_ref: &[f32]) -> f64 {
    let n_z = z_ref.len().max(1);
    let rows = z.len() / n_z;
    let total: f64 = z
        .chunks_exact(n_z)
        .map(|row| super::feature_distance_sq(row, z_ref))
        .sum();
    total / rows.max(1) as f64
}
