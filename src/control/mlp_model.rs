//! The learned predictor as a [`LatentModel`]: a batch-1, allocation-free forward pass and
//! adjoint over the paper's `Linear–ReLU–Linear–ReLU–Linear` network.

use super::LatentModel;
use crate::nn::Mlp;
use crate::{Error, Result};

/// One affine layer held twice, in the two layouts its two uses stream through.
///
/// The forward pass `y = W x + b` is accumulated as `y += x_i · W[:, i]` over inputs, and the
/// adjoint `g_x = Wᵀ g_y` as `g_x += g_y,o · W[o, :]` over outputs. Both are then axpy loops
/// over contiguous memory, which the compiler vectorises; a dot-product form would be a
/// floating-point reduction, which it may not reorder and so leaves scalar. Both loops also
/// skip exact zeros, which after a ReLU (forward) or its mask (adjoint) are about half the
/// terms.
#[derive(Debug, Clone)]
struct DenseLayer {
    n_in: usize,
    n_out: usize,
    /// `n_in × n_out`: row `i` holds the weights out of input `i` (the transpose of `nn`'s).
    by_input: Vec<f64>,
    /// `n_out × n_in`: row `o` holds the weights into output `o` (as `nn` stores them).
    by_output: Vec<f64>,
    bias: Vec<f64>,
}

impl DenseLayer {
    fn from_linear(layer: &crate::nn::Linear) -> Self {
        let (n_in, n_out) = (layer.n_in, layer.n_out);
        let by_output: Vec<f64> = layer.weight.iter().map(|&w| f64::from(w)).collect();
        let mut by_input = vec![0.0; n_in * n_out];
        for o in 0..n_out {
            for i in 0..n_in {
                by_input[i * n_out + o] = by_output[o * n_in + i];
            }
        }
        DenseLayer {
            n_in,
            n_out,
            by_input,
            by_output,
            bias: layer.bias.iter().map(|&b| f64::from(b)).collect(),
        }
    }

    /// `out = W x + b`.
    fn forward(&self, x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.bias);
        for (&xi, row) in x.iter().zip(self.by_input.chunks_exact(self.n_out)) {
            if xi != 0.0 {
                axpy(out, xi, row);
            }
        }
    }

    /// `g_in = Wᵀ g_out`.
    fn backward(&self, g_out: &[f64], g_in: &mut [f64]) {
        g_in.fill(0.0);
        for (&g, row) in g_out.iter().zip(self.by_output.chunks_exact(self.n_in)) {
            if g != 0.0 {
                axpy(g_in, g, row);
            }
        }
    }
}

/// `y += a · x`.
#[inline]
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (y, &x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// The learned predictor `ẑ_{k+1} = f_pred(z_{k−1}, z_k, u_k/u_max)` (DESIGN §5), evaluated in
/// `f64` from its `f32` weights.
///
/// Evaluating in `f64` makes the cost and its gradient smooth to ~1e-15, so L-BFGS-B's line
/// search and its relative cost-reduction test (scipy's `factr·ε`) behave as on exact
/// arithmetic; with `f32` activations the cost is noisy at ~1e-7 and solves end in
/// line-search failures near the optimum. The `f32` weights are represented exactly.
///
/// ## Reference
/// Paper eq. 3c and §3.3 (`5×100×100×2` single, `10×200×200×4` double); DESIGN §6, §8
/// (inputs `u/u_max`).
#[derive(Debug, Clone)]
pub struct MlpPredictor {
    layers: Vec<DenseLayer>,
    n_z: usize,
    n_u: usize,
    inv_u_max: Vec<f64>,
    /// Widest layer, the size of the adjoint scratch vectors.
    widest: usize,
    g_a: Vec<f64>,
    g_b: Vec<f64>,
}

/// The activations of one step: the input `[z_prev, z_now, u/u_max]` and each hidden layer's
/// output after its ReLU, concatenated.
#[derive(Debug, Clone)]
pub struct MlpTape {
    activations: Vec<f64>,
}

impl MlpPredictor {
    /// Wraps `predictor` (input `[z_prev, z_now, u/u_max]`, output `z_next`) for torque limits
    /// `u_max` (one per torque, N·m). Fails when the widths do not fit that reading.
    pub fn new(predictor: &Mlp, u_max: &[f64]) -> Result<Self> {
        let n_u = u_max.len();
        let n_z = predictor.n_out();
        if predictor.layers.is_empty() {
            return Err(Error::invalid("the predictor has no layers"));
        }
        if n_u == 0 {
            return Err(Error::invalid("u_max needs at least one torque limit"));
        }
        if predictor.n_in() != 2 * n_z + n_u {
            return Err(Error::invalid(format!(
                "a predictor with {n_z} output feature(s) and {n_u} torque(s) needs {} inputs \
                 (z_prev, z_now, u), got {}",
                2 * n_z + n_u,
                predictor.n_in()
            )));
        }
        for (i, pair) in predictor.layers.windows(2).enumerate() {
            if pair[0].n_out != pair[1].n_in {
                return Err(Error::invalid(format!(
                    "predictor layer {} has {} outputs but layer {} takes {} inputs",
                    i,
                    pair[0].n_out,
                    i + 1,
                    pair[1].n_in
                )));
            }
        }
        for layer in &predictor.layers {
            if layer.weight.len() != layer.n_in * layer.n_out || layer.bias.len() != layer.n_out {
                return Err(Error::invalid(format!(
                    "a {}×{} layer needs {} weights and {} biases, got {} and {}",
                    layer.n_out,
                    layer.n_in,
                    layer.n_in * layer.n_out,
                    layer.n_out,
                    layer.weight.len(),
                    layer.bias.len()
                )));
            }
            if !layer
                .weight
                .iter()
                .chain(&layer.bias)
                .all(|v| v.is_finite())
            {
                return Err(Error::NonFinite("a predictor weight".into()));
            }
        }
        if let Some(&bad) = u_max.iter().find(|&&u| !(u.is_finite() && u > 0.0)) {
            return Err(Error::invalid(format!(
                "u_max must be finite and > 0, got {bad}"
            )));
        }
        let layers: Vec<DenseLayer> = predictor
            .layers
            .iter()
            .map(DenseLayer::from_linear)
            .collect();
        let widest = predictor.sizes().into_iter().max().unwrap_or(0);
        Ok(MlpPredictor {
            layers,
            n_z,
            n_u,
            inv_u_max: u_max.iter().map(|u| 1.0 / u).collect(),
            widest,
            g_a: vec![0.0; widest],
            g_b: vec![0.0; widest],
        })
    }

    /// Where layer `layer`'s input starts inside a tape; `layers.len()` gives the tape length.
    fn input_offset(&self, layer: usize) -> usize {
        self.layers[..layer].iter().map(|l| l.n_in).sum()
    }
}

impl LatentModel for MlpPredictor {
    type Tape = MlpTape;

    fn n_z(&self) -> usize {
        self.n_z
    }

    fn n_u(&self) -> usize {
        self.n_u
    }

    fn new_tape(&self) -> MlpTape {
        MlpTape {
            activations: vec![0.0; self.input_offset(self.layers.len())],
        }
    }

    fn step(
        &mut self,
        z_prev: &[f64],
        z_now: &[f64],
        u: &[f64],
        z_next: &mut [f64],
        tape: &mut MlpTape,
    ) -> Result<()> {
        let n_z = self.n_z;
        let acts = &mut tape.activations;
        acts[..n_z].copy_from_slice(z_prev);
        acts[n_z..2 * n_z].copy_from_slice(z_now);
        for ((a, &u), &s) in acts[2 * n_z..2 * n_z + self.n_u]
            .iter_mut()
            .zip(u)
            .zip(&self.inv_u_max)
        {
            *a = u * s;
        }
        let last = self.layers.len() - 1;
        let mut offset = 0;
        for layer in &self.layers[..last] {
            let (inputs, rest) = acts[offset..].split_at_mut(layer.n_in);
            let out = &mut rest[..layer.n_out];
            layer.forward(inputs, out);
            out.iter_mut().for_each(|v| *v = v.max(0.0));
            offset += layer.n_in;
        }
        self.layers[last].forward(&acts[offset..], z_next);
        if z_next.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(Error::NonFinite(format!("predicted feature {z_next:?}")))
        }
    }

    fn step_vjp(
        &mut self,
        tape: &MlpTape,
        g_next: &[f64],
        g_prev: &mut [f64],
        g_now: &mut [f64],
        g_u: &mut [f64],
    ) {
        debug_assert!(self.widest >= g_next.len());
        let (mut g_out, mut g_in) = (&mut self.g_a, &mut self.g_b);
        g_out[..g_next.len()].copy_from_slice(g_next);
        for (index, layer) in self.layers.iter().enumerate().rev() {
            layer.backward(&g_out[..layer.n_out], &mut g_in[..layer.n_in]);
            if index > 0 {
                // The input of this layer is the ReLU output of the one before: pass the
                // gradient only where that unit was active.
                let offset: usize = self.layers[..index].iter().map(|l| l.n_in).sum();
                let active = &tape.activations[offset..offset + layer.n_in];
                for (g, &a) in g_in[..layer.n_in].iter_mut().zip(active) {
                    if a <= 0.0 {
                        *g = 0.0;
                    }
                }
            }
            std::mem::swap(&mut g_out, &mut g_in);
        }
        // After the last swap the input gradient of layer 0 sits in `g_out`.
        let n_z = self.n_z;
        add_into(g_prev, &g_out[..n_z]);
        add_into(g_now, &g_out[n_z..2 * n_z]);
        for ((g, &d), &s) in g_u
            .iter_mut()
            .zip(&g_out[2 * n_z..2 * n_z + self.n_u])
            .zip(&self.inv_u_max)
        {
            *g += d * s;
        }
    }
}

fn add_into(acc: &mut [f64], values: &[f64]) {
    for (a, v) in acc.iter_mut().zip(values) {
        *a += v;
    }
}
