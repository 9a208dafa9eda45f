//! The joint training objective of eq. 6 and its exact gradient, by hand, over batched passes.
//!
//! Per triple `(x_{t−1}, x_t, u_t, x_{t+1})`, in PCA space:
//! `R = ‖dec(z_t) − x_t‖²`, `P = ‖dec(ẑ_{t+1}) − x_{t+1}‖²`, `L = ‖ẑ_{t+1} − z_{t+1}‖²`, with
//! `z = enc(x)` and `ẑ_{t+1} = pred(z_{t−1}, z_t, u_t/u_max)`; the loss is `R + P + α L`,
//! averaged over the triples of a minibatch. The three frames of every triple go through the
//! encoder in one batched pass, and `z_t` and `ẑ_{t+1}` through the decoder in another.
//!
//! With a rollout ([`Ahead`]; not in the paper) the predictor also runs on from `ẑ_{t+1}` on its
//! own predictions, `â_{j+1} = pred(â_{j−1}, â_j, u_{t+j})` with `â_0 = z_t`, `â_1 = ẑ_{t+1}`,
//! and the loss adds `β Σ_{j=2..H} ‖â_j − enc(x_{t+j})‖²` (targets held constant), its gradient
//! taken through every step. One-step training leaves an error that grows by the system's own
//! factor each period unpunished; near an unstable top it is what decides the plan.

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
    /// The rollout's error `β Σ_j ‖â_j − z_{t+j}‖²` as it enters the loss, its weight β
    /// included (0 without a rollout; not in the paper).
    #[serde(default)]
    pub rollout: f64,
}

impl LossTerms {
    /// `R + P + α L` (eq. 6), and the rollout's term where there is one.
    pub fn total(&self, alpha: f64) -> f64 {
        self.reconstruction + self.prediction + alpha * self.consistency + self.rollout
    }

    /// Every term times `factor` (with 1/n, sums to means).
    pub(crate) fn scaled(&self, factor: f64) -> LossTerms {
        LossTerms {
            reconstruction: self.reconstruction * factor,
            prediction: self.prediction * factor,
            consistency: self.consistency * factor,
            rollout: self.rollout * factor,
        }
    }

    /// Termwise sum.
    pub fn add(&self, other: &LossTerms) -> LossTerms {
        LossTerms {
            reconstruction: self.reconstruction + other.reconstruction,
            prediction: self.prediction + other.prediction,
            consistency: self.consistency + other.consistency,
            rollout: self.rollout + other.rollout,
        }
    }

    /// Whether every term is a finite number.
    pub fn is_finite(&self) -> bool {
        self.reconstruction.is_finite()
            && self.prediction.is_finite()
            && self.consistency.is_finite()
            && self.rollout.is_finite()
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
    /// The frames the predictor's rollout is held to beyond `x_{t+1}`; `None` for eq. 6 alone.
    pub ahead: Option<Ahead<'a>>,
}

/// The periods of a rollout beyond `x_{t+1}`, for each triple of a [`TripleBatch`]: step `j`
/// (1-based) predicts `x_{t+1+j}` from the two predictions before it.
#[derive(Debug, Clone, Copy)]
pub struct Ahead<'a> {
    /// Steps beyond `x_{t+1}`, `H − 1`.
    pub steps: usize,
    /// `steps × b × pca_dim`, step-major: `x_{t+1+j}` of every triple for `j = 1..=steps`.
    pub frames: &'a [f32],
    /// `steps × b × n_c`, step-major: the control block of step `j`'s prediction, from
    /// `u_{t+j}` (and `u_{t+j−1}` with the previous torque).
    pub controls: &'a [f32],
    /// `steps × b`: 1 where `x_{t+1+j}` lies in the triple's episode, 0 past its end.
    pub present: &'a [f32],
    /// β, the weight of the rollout's term.
    pub weight: f32,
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
    rollout: RolloutBuffers,
}

/// The rollout's buffers: per step its input rows and the predictor's workspace (the
/// backward pass needs both), the sequence `â_0 … â_H` and its gradient.
#[derive(Debug, Clone, Default)]
struct RolloutBuffers {
    encoder: MlpWorkspace,
    targets: Vec<f32>,
    inputs: Vec<Vec<f32>>,
    workspaces: Vec<MlpWorkspace>,
    sequence: Vec<f32>,
    d_sequence: Vec<f32>,
    d_in: Vec<f32>,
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
        for (i, z_hat) in self.z_hat.chunks_exact_mut(z_dim).enumerate() {
            let z = i * z_dim..(i + 1) * z_dim;
            input.add_guess(&z_prev[z.clone()], &z_now[z], z_hat);
        }

        // Decode z_t (reconstruction) and ẑ_{t+1} (prediction) in one pass.
        self.dec_in.clear();
        self.dec_in.extend_from_slice(z_now);
        self.dec_in.extend_from_slice(&self.z_hat);
        let x_out = decoder.forward_batch(&self.dec_in, 2 * b, &mut self.decoder);

        let squared = |a: &[f32], b: &[f32]| -> f64 {
            a.iter().zip(b).map(|(a, b)| ((a - b) as f64).powi(2)).sum()
        };
        let mut terms = LossTerms {
            reconstruction: squared(&x_out[..b * p], x_now),
            prediction: squared(&x_out[b * p..], x_next),
            consistency: squared(&self.z_hat, z_next),
            rollout: 0.0,
        };
        if let Some(ahead) = batch.ahead {
            terms.rollout = self.rollout.forward(nets, ahead, z_now, &self.z_hat, b);
        }
        let Some((grad, scale)) = grad else {
            return terms;
        };
        let [g_encoder, g_decoder, g_predictor] = grad.nets_mut();
        // The rollout's gradient reaches z_t and ẑ_{t+1}: â_0 and â_1 of its sequence.
        if let Some(ahead) = batch.ahead {
            self.rollout
                .backward(nets, ahead, b, scale, &mut *g_predictor);
        }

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
        if batch.ahead.is_some() {
            let d_first = &self.rollout.d_sequence[b * z_dim..2 * b * z_dim];
            self.d_z_hat
                .iter_mut()
                .zip(d_first)
                .for_each(|(d, r)| *d += r);
        }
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
                .zip(&self.d_dec_in[dz.clone()])
                .for_each(|((d, from_pred), from_dec)| *d = from_pred + from_dec);
            input.add_guess_adjoint(
                &self.d_z_hat[dz.clone()],
                &mut d_prev[dz.clone()],
                &mut d_now[dz],
            );
        }
        if batch.ahead.is_some() {
            let d_start = &self.rollout.d_sequence[..b * z_dim];
            d_now.iter_mut().zip(d_start).for_each(|(d, r)| *d += r);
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

impl RolloutBuffers {
    /// Runs the predictor `ahead.steps` times on from `â_0 = z_t`, `â_1 = ẑ_{t+1}` and returns
    /// the *summed* weighted squared error of its predictions against the encoded frames
    /// ahead, those past an episode's end left out.
    fn forward(
        &mut self,
        nets: &DdmNets,
        ahead: Ahead<'_>,
        z_now: &[f32],
        z_hat: &[f32],
        b: usize,
    ) -> f64 {
        let [encoder, _, predictor] = nets.nets();
        let input = nets.predictor_input();
        let (z_dim, n_c, width, steps) = (
            input.n_z(),
            input.control_width(),
            input.width(),
            ahead.steps,
        );
        assert_eq!(
            ahead.frames.len(),
            steps * b * encoder.n_in(),
            "rollout frames"
        );
        assert_eq!(ahead.controls.len(), steps * b * n_c, "rollout controls");
        assert_eq!(ahead.present.len(), steps * b, "rollout presence");
        let targets = encoder.forward_batch(ahead.frames, steps * b, &mut self.encoder);
        self.targets.clear();
        self.targets.extend_from_slice(targets);
        self.sequence.clear();
        self.sequence.extend_from_slice(z_now);
        self.sequence.extend_from_slice(z_hat);
        self.inputs.resize_with(steps, Vec::new);
        self.workspaces.resize_with(steps, MlpWorkspace::new);
        let row_block = b * z_dim;
        let mut error = 0.0;
        for j in 0..steps {
            let rows = &mut self.inputs[j];
            rows.resize(b * width, 0.0);
            let (before, now) = (j * row_block, (j + 1) * row_block);
            for (i, row) in rows.chunks_exact_mut(width).enumerate() {
                let z = i * z_dim..(i + 1) * z_dim;
                let controls = &ahead.controls[(j * b + i) * n_c..(j * b + i + 1) * n_c];
                input.write(
                    &self.sequence[before + z.start..before + z.end],
                    &self.sequence[now + z.start..now + z.end],
                    controls,
                    row,
                );
            }
            let output = predictor.forward_batch(rows, b, &mut self.workspaces[j]);
            self.sequence.extend_from_slice(output);
            let [before, now, next] = step_blocks(&mut self.sequence, j, row_block);
            for ((p, n), o) in before
                .chunks_exact(z_dim)
                .zip(now.chunks_exact(z_dim))
                .zip(next.chunks_exact_mut(z_dim))
            {
                input.add_guess(p, n, o);
            }
            let target = &self.targets[j * row_block..(j + 1) * row_block];
            for (i, (zn, zt)) in next
                .chunks_exact(z_dim)
                .zip(target.chunks_exact(z_dim))
                .enumerate()
            {
                let present = ahead.present[j * b + i] as f64;
                let e: f64 = zn
                    .iter()
                    .zip(zt)
                    .map(|(a, t)| ((a - t) as f64).powi(2))
                    .sum();
                error += present * e;
            }
        }
        ahead.weight as f64 * error
    }

    /// The gradient of the last [`RolloutBuffers::forward`] times `scale`: adds the
    /// predictor's to `g_predictor` and leaves `∂/∂â_s` in `d_sequence` (its first two blocks
    /// are what z_t and ẑ_{t+1} receive).
    fn backward(
        &mut self,
        nets: &DdmNets,
        ahead: Ahead<'_>,
        b: usize,
        scale: f32,
        g_predictor: &mut crate::nn::Mlp,
    ) {
        let predictor = nets.predictor();
        let input = nets.predictor_input();
        let (z_dim, width, steps) = (input.n_z(), input.width(), ahead.steps);
        let row_block = b * z_dim;
        self.d_sequence.clear();
        self.d_sequence.resize((steps + 2) * row_block, 0.0);
        let direct = 2.0 * scale * ahead.weight;
        for j in (0..steps).rev() {
            // â_{j+2} is step j's output; its error against the target, then what came back
            // to it from the steps after.
            let out = (j + 2) * row_block;
            let target = &self.targets[j * row_block..(j + 1) * row_block];
            for i in 0..b {
                let present = ahead.present[j * b + i];
                for k in 0..z_dim {
                    let at = i * z_dim + k;
                    self.d_sequence[out + at] +=
                        direct * present * (self.sequence[out + at] - target[at]);
                }
            }
            self.d_in.resize(b * width, 0.0);
            predictor.backward_batch(
                &self.inputs[j],
                &mut self.workspaces[j],
                &self.d_sequence[out..out + row_block],
                g_predictor,
                Some(&mut self.d_in),
            );
            let (before, now) = (j * row_block, (j + 1) * row_block);
            for (i, row) in self.d_in.chunks_exact(width).enumerate() {
                let z = i * z_dim;
                for (k, (dp, dn)) in row[input.z_prev()]
                    .iter()
                    .zip(&row[input.z_now()])
                    .enumerate()
                {
                    self.d_sequence[before + z + k] += dp;
                    self.d_sequence[now + z + k] += dn;
                }
            }
            let [d_before, d_now, d_next] = step_blocks(&mut self.d_sequence, j, row_block);
            for ((p, n), g) in d_before
                .chunks_exact_mut(z_dim)
                .zip(d_now.chunks_exact_mut(z_dim))
                .zip(d_next.chunks_exact(z_dim))
            {
                input.add_guess_adjoint(g, p, n);
            }
        }
    }
}

/// Step `j`'s three blocks of `row_block` values in a rollout's sequence (or its gradient):
/// its inputs `â_j`, `â_{j+1}` and its output `â_{j+2}`, apart so that one can be written
/// from the others.
fn step_blocks(sequence: &mut [f32], j: usize, row_block: usize) -> [&mut [f32]; 3] {
    let (before, rest) = sequence[j * row_block..(j + 3) * row_block].split_at_mut(row_block);
    let (now, next) = rest.split_at_mut(row_block);
    [before, now, next]
}
