//! The Adam optimiser (Kingma & Ba 2015), as the paper trains the DDM (paper §3.3).

use rayon::prelude::*;

use super::simd::with_avx2;
use crate::{Error, Result};

/// Adam's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Step size.
    pub lr: f32,
    /// Decay of the running mean of gradients.
    pub beta1: f32,
    /// Decay of the running mean of squared gradients.
    pub beta2: f32,
    /// Added to the root of the second moment so that flat directions take bounded steps.
    pub eps: f32,
    /// Decoupled weight decay (AdamW, Loshchilov & Hutter 2019): each step also shrinks every
    /// parameter by `lr · weight_decay` of itself. 0 is plain Adam.
    pub weight_decay: f32,
}

impl Default for AdamConfig {
    /// Kingma & Ba's defaults with a step of 1e-3.
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }
}

impl AdamConfig {
    /// Rejects values for which Adam does not converge or is undefined, naming the field.
    pub fn validate(&self) -> Result<()> {
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::invalid(format!(
                "lr must be finite and > 0, got {}",
                self.lr
            )));
        }
        for (name, b) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(Error::invalid(format!("{name} must be in [0, 1), got {b}")));
            }
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return Err(Error::invalid(format!(
                "weight_decay must be finite and ≥ 0, got {}",
                self.weight_decay
            )));
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(Error::invalid(format!(
                "eps must be finite and > 0, got {}",
                self.eps
            )));
        }
        Ok(())
    }
}

/// Adam's state for a fixed list of parameter tensors, visited in the same order every step.
#[derive(Debug, Clone)]
pub struct Adam {
    config: AdamConfig,
    step: u64,
    m: Vec<f32>,
    v: Vec<f32>,
}

impl Adam {
    /// Fresh moments for `n_params` parameters in total.
    pub fn new(config: AdamConfig, n_params: usize) -> Self {
        Adam {
            config,
            step: 0,
            m: vec![0.0; n_params],
            v: vec![0.0; n_params],
        }
    }

    /// Changes the step size from the next update on (a schedule).
    pub(crate) fn set_lr(&mut self, lr: f32) {
        self.config.lr = lr;
    }

    /// Number of updates applied so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One update `θ ← θ − lr · m̂ / (√v̂ + eps)` of every `(parameters, gradient)` pair, with
    /// bias-corrected moments. The pairs must cover exactly the `n_params` of [`Adam::new`].
    pub fn update<'a>(&mut self, tensors: impl IntoIterator<Item = (&'a mut [f32], &'a [f32])>) {
        self.update_pieces(tensors.into_iter().map(|(p, g)| (p, g, None)));
    }

    /// As [`Adam::update`] with the gradient `a + b` of each `(parameters, a, b)`, summed as
    /// it is read: a minibatch's halves, computed apart, need no pass of their own over every
    /// weight to be added. The same numbers as adding `b` to `a` first.
    pub fn update_summed<'a>(
        &mut self,
        tensors: impl IntoIterator<Item = (&'a mut [f32], &'a [f32], &'a [f32])>,
    ) {
        self.update_pieces(tensors.into_iter().map(|(p, a, b)| (p, a, Some(b))));
    }

    fn update_pieces<'a>(
        &mut self,
        tensors: impl Iterator<Item = (&'a mut [f32], &'a [f32], Option<&'a [f32]>)>,
    ) {
        self.step += 1;
        let coefficients = self.coefficients();
        // Pieces of at most `PIECE` parameters, updated on all cores: every parameter's update
        // reads only its own gradient and moments, so the split changes no number.
        const PIECE: usize = 8192;
        let mut pieces = Vec::new();
        let (mut m_rest, mut v_rest) = (self.m.as_mut_slice(), self.v.as_mut_slice());
        for (params, grads, more) in tensors {
            assert_eq!(params.len(), grads.len(), "adam: tensor and gradient sizes");
            if let Some(more) = more {
                assert_eq!(more.len(), grads.len(), "adam: gradient halves' sizes");
            }
            assert!(
                params.len() <= m_rest.len(),
                "adam: parameters exceed the state"
            );
            let (m, m_tail) = std::mem::take(&mut m_rest).split_at_mut(params.len());
            let (v, v_tail) = std::mem::take(&mut v_rest).split_at_mut(params.len());
            (m_rest, v_rest) = (m_tail, v_tail);
            let more = more.map(|more| more.chunks(PIECE));
            let mut more = more.into_iter().flatten();
            let chunks = params
                .chunks_mut(PIECE)
                .zip(grads.chunks(PIECE))
                .zip(m.chunks_mut(PIECE).zip(v.chunks_mut(PIECE)));
            for ((p, g), (m, v)) in chunks {
                pieces.push((p, g, more.next(), m, v));
            }
        }
        assert!(m_rest.is_empty(), "adam: parameters do not cover the state");
        pieces
            .into_par_iter()
            .for_each(|(p, g, more, m, v)| match more {
                None => update_tensor(p, g, (m, v), coefficients),
                Some(more) => update_tensor_summed(p, (g, more), (m, v), coefficients),
            });
    }

    fn coefficients(&self) -> Coefficients {
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
            weight_decay,
        } = self.config;
        let t = self.step as i32;
        let correction1 = 1.0 - beta1.powi(t);
        let correction2 = 1.0 - beta2.powi(t);
        Coefficients {
            beta1,
            beta2,
            eps,
            shrink: 1.0 - lr * weight_decay,
            step_size: lr / correction1,
            inv_sqrt_c2: 1.0 / correction2.sqrt(),
        }
    }
}

/// The scalars of one update, the same for every tensor.
#[derive(Debug, Clone, Copy)]
struct Coefficients {
    beta1: f32,
    beta2: f32,
    eps: f32,
    shrink: f32,
    step_size: f32,
    inv_sqrt_c2: f32,
}

with_avx2! {
    /// One tensor's update: a square root and a division per parameter, which the AVX2 build
    /// runs eight at a time (it was a tenth of a step at four).
    fn update_tensor => update_tensor_avx2, update_tensor_impl(
        params: &mut [f32], grads: &[f32], moments: (&mut [f32], &mut [f32]), c: Coefficients,
    )
}

with_avx2! {
    /// [`update_tensor`] of the gradient `a + b`.
    fn update_tensor_summed => update_tensor_summed_avx2, update_tensor_summed_impl(
        params: &mut [f32], grads: (&[f32], &[f32]), moments: (&mut [f32], &mut [f32]),
        c: Coefficients,
    )
}

#[inline(always)]
fn update_tensor_impl(
    params: &mut [f32],
    grads: &[f32],
    (m, v): (&mut [f32], &mut [f32]),
    c: Coefficients,
) {
    for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
        update_one(p, g, (m, v), c);
    }
}

#[inline(always)]
fn update_tensor_summed_impl(
    params: &mut [f32],
    (a, b): (&[f32], &[f32]),
    (m, v): (&mut [f32], &mut [f32]),
    c: Coefficients,
) {
    for ((((p, &a), &b), m), v) in params.iter_mut().zip(a).zip(b).zip(m).zip(v) {
        update_one(p, a + b, (m, v), c);
    }
}

#[inline(always)]
fn update_one(p: &mut f32, g: f32, (m, v): (&mut f32, &mut f32), c: Coefficients) {
    *m = c.beta1 * *m + (1.0 - c.beta1) * g;
    *v = c.beta2 * *v + (1.0 - c.beta2) * g * g;
    *p = *p * c.shrink - c.step_size * *m / (v.sqrt() * c.inv_sqrt_c2 + c.eps);
}
