//! Batched forward and backward passes of an [`Mlp`], one `sgemm` per layer and direction.
//!
//! Rows are samples: a batch of `b` inputs is a row-major `b × n_in` slice. A layer computes
//! `Y = X Wᵀ + 1 bᵀ`; its backward pass `dW += dYᵀ X`, `db += Σ_rows dY`, `dX = dY W`.
//! Everything the backward pass needs is kept in an [`MlpWorkspace`] that only ever grows, so a
//! training loop that reuses it allocates nothing after its first step.

use super::gemm::sgemm;
use super::narrow::{self, Shape};
use super::{Linear, Mlp};

/// Activations and back-propagated errors of one batched pass, reused from step to step.
#[derive(Debug, Clone, Default)]
pub struct MlpWorkspace {
    batch: usize,
    /// Output of each layer for the last forward batch, after its ReLU (none after the last).
    outputs: Vec<Vec<f32>>,
    /// Error signal at each layer's output during the backward pass.
    deltas: Vec<Vec<f32>>,
    /// A transposed weight or gradient of a narrow layer ([`narrow`]).
    scratch: Vec<f32>,
}

impl MlpWorkspace {
    /// An empty workspace; it sizes itself on first use.
    pub fn new() -> Self {
        MlpWorkspace::default()
    }

    /// Number of rows of the last forward pass.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// The network output of the last forward pass, `batch × n_out`.
    pub fn output(&self) -> &[f32] {
        self.outputs.last().map_or(&[], |o| o.as_slice())
    }

    fn prepare(&mut self, mlp: &Mlp, batch: usize) {
        self.batch = batch;
        let n = mlp.layers().len();
        self.outputs.resize_with(n, Vec::new);
        self.deltas.resize_with(n, Vec::new);
        for (i, layer) in mlp.layers().iter().enumerate() {
            self.outputs[i].resize(batch * layer.n_out(), 0.0);
            self.deltas[i].resize(batch * layer.n_out(), 0.0);
        }
    }
}

impl Mlp {
    /// Forward pass of `batch` rows of `x`; returns the `batch × n_out` output, which stays in
    /// `ws` for a following [`Mlp::backward_batch`].
    pub fn forward_batch<'w>(
        &self,
        x: &[f32],
        batch: usize,
        ws: &'w mut MlpWorkspace,
    ) -> &'w [f32] {
        assert_eq!(x.len(), batch * self.n_in(), "forward_batch: input size");
        ws.prepare(self, batch);
        let last = self.layers().len().saturating_sub(1);
        for (i, layer) in self.layers().iter().enumerate() {
            let (before, rest) = ws.outputs.split_at_mut(i);
            let input: &[f32] = if i == 0 { x } else { &before[i - 1] };
            let out = &mut rest[0];
            layer_forward(layer, input, batch, out, &mut ws.scratch);
            if i < last {
                out.iter_mut().for_each(|v| *v = v.max(0.0));
            }
        }
        ws.output()
    }

    /// Backward pass for the batch of the last [`Mlp::forward_batch`] on the same `x`:
    /// *adds* `∂loss/∂θ` to `grad` (a network of this shape) given `d_out = ∂loss/∂output`,
    /// and, if asked, writes `∂loss/∂x` into `d_in`.
    ///
    /// Accumulating lets one gradient collect several passes (the decoder is used for both
    /// reconstruction and prediction, eq. 6) and lets batch halves be summed in a fixed order.
    pub fn backward_batch(
        &self,
        x: &[f32],
        ws: &mut MlpWorkspace,
        d_out: &[f32],
        grad: &mut Mlp,
        d_in: Option<&mut [f32]>,
    ) {
        let batch = ws.batch;
        let n = self.layers().len();
        assert_eq!(x.len(), batch * self.n_in(), "backward_batch: input size");
        assert_eq!(
            d_out.len(),
            batch * self.n_out(),
            "backward_batch: d_out size"
        );
        debug_assert_eq!(grad.sizes(), self.sizes());
        ws.deltas[n - 1].copy_from_slice(d_out);
        for i in (0..n).rev() {
            let layer = &self.layers()[i];
            let (g_weight, g_bias) = grad.layer_params_mut(i);
            let (deltas_before, deltas_rest) = ws.deltas.split_at_mut(i);
            let delta = &deltas_rest[0];
            let input: &[f32] = if i == 0 { x } else { &ws.outputs[i - 1] };
            layer_weight_gradient(
                layer,
                delta,
                input,
                batch,
                g_weight,
                g_bias,
                &mut ws.scratch,
            );
            if i > 0 {
                let prev = &mut deltas_before[i - 1];
                layer_input_gradient(layer, delta, batch, prev, &mut ws.scratch);
                // ReLU: the error passes only where the unit was active.
                // Written as a select, not a conditional store, so that it compiles to a
                // vector mask instead of a branch per element (it was a quarter of a step).
                prev.iter_mut()
                    .zip(&ws.outputs[i - 1])
                    .for_each(|(d, &a)| *d = if a > 0.0 { *d } else { 0.0 });
            }
        }
        if let Some(d_in) = d_in {
            let layer = &self.layers()[0];
            assert_eq!(
                d_in.len(),
                batch * layer.n_in(),
                "backward_batch: d_in size"
            );
            layer_input_gradient(layer, &ws.deltas[0], batch, d_in, &mut ws.scratch);
        }
    }
}

fn shape(layer: &Linear, batch: usize) -> Shape {
    Shape {
        batch,
        n_in: layer.n_in(),
        n_out: layer.n_out(),
    }
}

/// `out = X Wᵀ + 1 bᵀ`: one matrix product, or the narrow passes for a layer into or out of a
/// few units.
fn layer_forward(layer: &Linear, x: &[f32], batch: usize, out: &mut [f32], scratch: &mut Vec<f32>) {
    let (n_in, n_out) = (layer.n_in(), layer.n_out());
    if narrow::is_narrow(n_in, n_out) {
        return narrow::forward(
            shape(layer, batch),
            x,
            layer.weight(),
            layer.bias(),
            out,
            scratch,
        );
    }
    for row in out.chunks_exact_mut(n_out) {
        row.copy_from_slice(layer.bias());
    }
    sgemm(
        false,
        true,
        (batch, n_in, n_out),
        1.0,
        x,
        layer.weight(),
        1.0,
        out,
    );
}

/// `gW += dYᵀ X`, `gb += Σ_rows dY`.
fn layer_weight_gradient(
    layer: &Linear,
    delta: &[f32],
    x: &[f32],
    batch: usize,
    g_weight: &mut [f32],
    g_bias: &mut [f32],
    scratch: &mut Vec<f32>,
) {
    let (n_in, n_out) = (layer.n_in(), layer.n_out());
    if narrow::is_narrow(n_in, n_out) {
        let shape = shape(layer, batch);
        return narrow::weight_gradient(shape, delta, x, g_weight, g_bias, scratch);
    }
    sgemm(
        true,
        false,
        (n_out, batch, n_in),
        1.0,
        delta,
        x,
        1.0,
        g_weight,
    );
    for row in delta.chunks_exact(n_out) {
        g_bias.iter_mut().zip(row).for_each(|(b, d)| *b += d);
    }
}

/// `dX = dY W`, overwriting `d_in`.
fn layer_input_gradient(
    layer: &Linear,
    delta: &[f32],
    batch: usize,
    d_in: &mut [f32],
    scratch: &mut Vec<f32>,
) {
    let (n_in, n_out) = (layer.n_in(), layer.n_out());
    if narrow::is_narrow(n_in, n_out) {
        return narrow::input_gradient(shape(layer, batch), delta, layer.weight(), d_in, scratch);
    }
    sgemm(
        false,
        false,
        (batch, n_out, n_in),
        1.0,
        delta,
        layer.weight(),
        0.0,
        d_in,
    );
}
