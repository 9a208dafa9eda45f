//! The joint training objective of eq. 6 and its exact gradient, by hand, over batched passes.
//!
//! Per triple `(x_{t−1}, x_t, u_t, x_{t+1})`, in PCA space:
//! `R = ‖dec(z_t) − x_t‖²`, `P = ‖dec(ẑ_{t+1}) − x_{t+1}‖²`, `L = ‖ẑ_{t+1} − z_{t+1}‖²`, with
//! `z = enc(x)` and `ẑ_{t+1} = pred(z_{t−1}, z_t, u_t/u_max)`; the loss is `R + P + α L`,
//! averaged over the triples of a minibatch. The three frames of every triple go through the
//! encoder in one batched pass, and `z_t` and `ẑ_{t+1}` through the decoder in another.

use super::DdmNets;
use crate::nn::MlpWorkspace;

/// The terms of eq. 6, averaged over triples (or summed, while accumulating).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossTerms {
    /// Reconstruction error R = ‖x̃_t − x_t‖² (eq. 5a).
    pub reconstruction: f64,
    /// Prediction error P = ‖x̂_{t+1} − x_{t+1}‖² (eq. 5b).
    pub prediction: f64,
    /// Latent consistency error L = ‖ẑ_{t+1} − z_{t+1}‖² (eq. 5c).
    pub consistency: f64,
}

impl LossTerms {
    /// `R + P + α L` (eq. 6).
    pub fn total(&self, alpha: f64) -> f64 {
        self.reconstruction + self.prediction + alpha * self.consistency
    }

    /// Every term times `factor` (with 1/n, sums to means).
    pub(crate) fn scaled(&self, factor: f64) -> LossTerms {
        LossTerms {
            reconstruction: self.reconstruction * factor,
            prediction: self.prediction * factor,
            consistency: self.consistency * factor,
        }
    }

    /// Termwise sum.
    pub fn add(&self, other: &LossTerms) -> LossTerms {
        LossTerms {
            reconstruction: self.reconstruction + other.reconstruction,
            prediction: self.prediction + other.prediction,
            consistency: self.consistency + other.consistency,
        }
    }

    /// Whether every term is a finite number.
    pub fn is_finite(&self) -> bool {
        self.reconstruction.is_finite()
            && self.prediction.is_finite()
            && self.consistency.is_finite()
    }
}

/// How the loss is formed: α and whether the consistency target is a constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossOptions {
    /// Weight of L (paper: 1).
    pub alpha: f32,
    /// Treat `z_{t+1} = enc(x_{t+1})` in L as a constant.
    pub stop_gradient_target: bool,
}

/// A minibatch of triples in PCA space, laid out for the fused encoder pass.
#[derive(Debug, Clone, Copy)]
pub struct TripleBatch<'a> {
    /// Number of triples `b`.
    pub len: usize,
    /// `3b × pca_dim`: rows `0..b` are `x_{t−1}`, `b..2b` are `x_t`, `2b..3b` are `x_{t+1}`.
    pub frames: &'a [f32],
    /// `b × n_c`: the predictor's control input of each triple, `u_t / u_max` (`n_c = n_u`),
    /// or `u_{t−1} / u_max, u_t / u_max` with the previous-torque option (`n_c = 2 n_u`): the
    /// control blocks of [`PredictorInput`](super::PredictorInput), in the order of
    /// [`PredictorInput::extend_controls`](super::PredictorInput::extend_controls).
    pub controls: &'a [f32],
}

/// Buffers for evaluating the joint loss and its gradient; reused, they stop allocating after
/// the first minibatch.
#[derive(Debug, Clone, Default)]
pub struct JointLoss {
    encoder: MlpWorkspace,
    decoder: MlpWorkspace,
    predictor: MlpWorkspace,
    z: Vec<f32>,
    pred_in: Vec<f32>,
    dec_in: Vec<f32>,
    z_hat: Vec<f32>,
    d_dec_out: Vec<f32>,
    d_dec_in: Vec<f32>,
    d_z_hat: Vec<f32>,
    d_pred_in: Vec<f32>,
    d_z: Vec<f32>,
}

impl JointLoss {
    /// Empty buffers.
    pub fn new() -> Self {
        JointLoss::default()
    }

    /// The *summed* loss terms of `batch` and, with `grad`, adds `∂(Σ loss)/∂θ · scale` to it.
    ///
    /// `scale` is `1 / (triples in the whole minibatch)`, so that halves of a minibatch
    /// computed apart add up to the gradient of the minibatch mean.
    pub fn evaluate(
        &mut self,
        nets: &DdmNets,
        batch: TripleBatch<'_>,
        options: LossOptions,
        grad: Option<(&mut DdmNets, f32)>,
    ) -> LossTerms {
        let b = batch.len;
        let [encoder, decoder, predictor] = nets.nets();
        let input = nets.predictor_input();
        let p = encoder.n_in();
        let (z_dim, n_c, width) = (input.n_z(), input.control_width(), input.width());
        assert_eq!(batch.frames.len(), 3 * b * p, "triple batch frames");
        assert_eq!(batch.controls.len(), b * n_c, "triple batch controls");
        let (x_now, x_next) = (&batch.frames[b * p..2 * b * p], &batch.frames[2 * b * p..]);

        // Encode x_{t−1}, x_t, x_{t+1} in one pass.
        let z = encoder.forward_batch(batch.frames, 3 * b, &mut self.encoder);
        self.z.clear();
        self.z.extend_from_slice(z);
        let (z_prev, z_now, z_next) = (
            &self.z[..b * z_dim],
            &self.z[b * z_dim..2 * b * z_dim],
            &self.z[2 * b * z_dim..],
        );

        // ẑ_{t+1} = pred(z_{t−1}, z_t, u_t).
        self.pred_in.resize(b * width, 0.0);
        for (i, row) in self.pred_in.chunks_exact_mut(width).enumerate() {
            let z = i * z_dim..(i + 1) * z_dim;
            let controls = &batch.controls[i * n_c..(i + 1) * n_c];
            input.write(&z_prev[z.clone()], &z_now[z], controls, row);
        }
        let z_hat = predictor.forward_batch(&self.pred_in, b, &mut self.predictor);
        self.z_hat.clear();
        self.z_hat.extend_from_slice(z_hat);

        // Decode z_t (reconstruction) and ẑ_{t+1} (prediction) in one pass.
        self.dec_in.clear();
        self.dec_in.extend_from_slice(z_now);
        self.dec_in.extend_from_slice(&self.z_hat);
        let x_out = decoder.forward_batch(&self.dec_in, 2 * b, &mut self.decoder);

        let squared = |a: &[f32], b: &[f32]| -> f64 {
            a.iter().zip(b).map(|(a, b)| ((a - b) as f64).powi(2)).sum()
        };
        let terms = LossTerms {
            reconstruction: squared(&x_out[..b * p], x_now),
            prediction: squared(&x_out[b * p..], x_next),
            consistency: squared(&self.z_hat, z_next),
        };
        let Some((grad, scale)) = grad else {
            return terms;
        };
        let [g_encoder, g_decoder, g_predictor] = grad.nets_mut();

        // Decoder: ∂/∂x_out of Σ‖x_out − target‖², both halves at once.
        self.d_dec_out.clear();
        self.d_dec_out.extend(
            x_out
                .iter()
                .zip(x_now.iter().chain(x_next))
                .map(|(o, t)| 2.0 * scale * (o - t)),
        );
        self.d_dec_in.resize(2 * b * z_dim, 0.0);
        decoder.backward_batch(
            &self.dec_in,
            &mut self.decoder,
            &self.d_dec_out,
            g_decoder,
            Some(&mut self.d_dec_in),
        );

        // Predictor: ẑ receives the prediction error through the decoder and α L directly.
        let latent = 2.0 * scale * options.alpha;
        self.d_z_hat.clear();
        self.d_z_hat.extend(
            self.d_dec_in[b * z_dim..]
                .iter()
                .zip(self.z_hat.iter().zip(z_next))
                .map(|(d, (zh, zn))| d + latent * (zh - zn)),
        );
        self.d_pred_in.resize(b * width, 0.0);
        predictor.backward_batch(
            &self.pred_in,
            &mut self.predictor,
            &self.d_z_hat,
            g_predictor,
            Some(&mut self.d_pred_in),
        );

        // Encoder: z_{t−1} and z_t feed the predictor, z_t also the decoder, z_{t+1} is L's
        // target (unless it is held constant).
        self.d_z.resize(3 * b * z_dim, 0.0);
        let (d_prev, rest) = self.d_z.split_at_mut(b * z_dim);
        let (d_now, d_next) = rest.split_at_mut(b * z_dim);
        for i in 0..b {
            let row = &self.d_pred_in[i * width..(i + 1) * width];
            let dz = i * z_dim..(i + 1) * z_dim;
            d_prev[dz.clone()].copy_from_slice(&row[input.z_prev()]);
            d_now[dz.clone()]
                .iter_mut()
                .zip(&row[input.z_now()])
                .zip(&self.d_dec_in[dz])
                .for_each(|((d, from_pred), from_dec)| *d = from_pred + from_dec);
        }
        if options.stop_gradient_target {
            d_next.fill(0.0);
        } else {
            d_next
                .iter_mut()
                .zip(self.z_hat.iter().zip(z_next))
                .for_each(|(d, (zh, zn))| *d = -latent * (zh - zn));
        }
        encoder.backward_batch(batch.frames, &mut self.encoder, &self.d_z, g_encoder, None);
        terms
    }
}
