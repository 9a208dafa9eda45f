//! Batched forward and backward passes of an [`Mlp`], one `sgemm` per layer and direction.
//!
//! Rows are samples: a batch of `b` inputs is a row-major `b × n_in` slice. A layer computes
//! `Y = X Wᵀ + 1 bᵀ`; its backward pass `dW += dYᵀ X`, `db += Σ_rows dY`, `dX = dY W`.
//! Everything the backward pass needs is kept in an [`MlpWorkspace`] that only ever grows, so a
//! training loop that reuses it allocates nothing after its first step.

use super::gemm::sgemm;
use super::Mlp;

/// Activations and back-propagated errors of one batched pass, reused from step to step.
#[derive(Debug, Clone, Default)]
pub struct MlpWorkspace {
    batch: usize,
    /// Output of each layer for the last forward batch, after its ReLU (none after the last).
    outputs: Vec<Vec<f32>>,
    /// Error signal at each layer's output during the backward pass.
    deltas: Vec<Vec<f32>>,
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
            for row in out.chunks_exact_mut(layer.n_out()) {
                row.copy_from_slice(layer.bias());
            }
            sgemm(
                false,
                true,
                (batch, layer.n_in(), layer.n_out()),
                1.0,
                input,
                layer.weight(),
                1.0,
                out,
            );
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
            sgemm(
                true,
                false,
                (layer.n_out(), batch, layer.n_in()),
                1.0,
                delta,
                input,
                1.0,
                g_weight,
            );
            for row in delta.chunks_exact(layer.n_out()) {
                g_bias.iter_mut().zip(row).for_each(|(b, d)| *b += d);
            }
            if i > 0 {
                let prev = &mut deltas_before[i - 1];
                let dims = (batch, layer.n_out(), layer.n_in());
                sgemm(false, false, dims, 1.0, delta, layer.weight(), 0.0, prev);
                // ReLU: the error passes only where the unit was active.
                prev.iter_mut().zip(&ws.outputs[i - 1]).for_each(|(d, &a)| {
                    if a <= 0.0 {
                        *d = 0.0
                    }
                });
            }
        }
        if let Some(d_in) = d_in {
            let layer = &self.layers()[0];
            assert_eq!(
                d_in.len(),
                batch * layer.n_in(),
                "backward_batch: d_in size"
            );
            let dims = (batch, layer.n_out(), layer.n_in());
            sgemm(
                false,
                false,
                dims,
                1.0,
                &ws.deltas[0],
                layer.weight(),
                0.0,
                d_in,
            );
        }
    }
}
