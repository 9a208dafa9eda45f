//! The learned predictor as a [`LatentModel`]: a batch-1, allocation-free forward pass and
//! adjoint over the paper's `Linear–ReLU–Linear–ReLU–Linear` network.

use super::LatentModel;
use crate::ddm::PredictorInput;
use crate::nn::Mlp;
use crate::{Error, Result};

/// One affine layer held twice, in the two layouts its two uses stream through.
///
/// The forward pass `y = W x + b` is accumulated as `y += x_i · W[:, i]` over inputs, and the
/// adjoint `g_x = Wᵀ g_y` as `g_x += g_y,o · W[o, :]` over outputs. Both are then axpy loops
/// over contiguous memory, which the compiler vectorises; a dot-product form would be a
/// floating-point reduction, which it may not reorder and so leaves scalar (see
/// [`accumulate_rows`] for the blocking and the skipping of zeros).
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
        let (n_in, n_out) = (layer.n_in(), layer.n_out());
        let by_output: Vec<f64> = layer.weight().iter().map(|&w| f64::from(w)).collect();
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
            bias: layer.bias().iter().map(|&b| f64::from(b)).collect(),
        }
    }

    /// `out = W x + b`.
    #[inline(always)]
    fn forward<const FMA: bool>(&self, x: &[f64], out: &mut [f64], nonzero: &mut [usize]) {
        out.copy_from_slice(&self.bias);
        accumulate_rows::<FMA>(out, x, &self.by_input, nonzero);
    }

    /// `g_in = Wᵀ g_out`.
    #[inline(always)]
    fn backward<const FMA: bool>(&self, g_out: &[f64], g_in: &mut [f64], nonzero: &mut [usize]) {
        g_in.fill(0.0);
        accumulate_rows::<FMA>(g_in, g_out, &self.by_output, nonzero);
    }
}

/// `y += Σ_i c_i · M[i, :]` for the row-major `M` with `c.len()` rows of `y.len()` values.
///
/// Rows with `c_i = 0` are skipped: about half of them after a ReLU or its mask. Which ones
/// is data-dependent, so instead of a branch per row (mispredicted half the time, which cost
/// more than the row) the non-zero indices are first gathered without branches into
/// `nonzero`. The rows are then added four at a time, so `y` is loaded and stored once per
/// four rows rather than once per row.
#[inline(always)]
fn accumulate_rows<const FMA: bool>(y: &mut [f64], c: &[f64], m: &[f64], nonzero: &mut [usize]) {
    let n = y.len();
    let mut count = 0;
    for (i, &ci) in c.iter().enumerate() {
        nonzero[count] = i;
        count += usize::from(ci != 0.0);
    }
    let row = |i: usize| &m[i * n..(i + 1) * n];
    let mut blocks = nonzero[..count].chunks_exact(4);
    for block in &mut blocks {
        let (i0, i1, i2, i3) = (block[0], block[1], block[2], block[3]);
        let (a0, a1, a2, a3) = (c[i0], c[i1], c[i2], c[i3]);
        let (r0, r1, r2, r3) = (row(i0), row(i1), row(i2), row(i3));
        let rows = r0.iter().zip(r1).zip(r2).zip(r3);
        for (y, (((&w0, &w1), &w2), &w3)) in y.iter_mut().zip(rows) {
            *y = if FMA {
                a3.mul_add(w3, a2.mul_add(w2, a1.mul_add(w1, a0.mul_add(w0, *y))))
            } else {
                *y + a0 * w0 + a1 * w1 + a2 * w2 + a3 * w3
            };
        }
    }
    for &i in blocks.remainder() {
        let (a, r) = (c[i], row(i));
        for (y, &w) in y.iter_mut().zip(r) {
            *y = if FMA { a.mul_add(w, *y) } else { *y + a * w };
        }
    }
}

/// The instruction set the layer loops are compiled for, chosen once at construction.
///
/// The crate is built for baseline x86-64 (SSE2: two `f64` per instruction, no FMA); with
/// AVX2 and FMA, detected at run time, the same loops process four per fused instruction and
/// one evaluation takes about a third of the time (see `benches/nmpc.rs`). The two differ
/// only in rounding (fused or not), so results can differ in the last bits between machines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kernel {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
}

impl Kernel {
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return Kernel::Avx2Fma;
        }
        Kernel::Portable
    }
}

/// Forward pass through all layers: `acts` holds the input, receives each hidden layer's
/// ReLU output after it, and the last layer writes `out`.
#[inline(always)]
fn forward_layers<const FMA: bool>(
    layers: &[DenseLayer],
    acts: &mut [f64],
    out: &mut [f64],
    nonzero: &mut [usize],
) {
    let Some((last, hidden)) = layers.split_last() else {
        return;
    };
    let mut offset = 0;
    for layer in hidden {
        let (inputs, rest) = acts[offset..].split_at_mut(layer.n_in);
        let h = &mut rest[..layer.n_out];
        layer.forward::<FMA>(inputs, h, nonzero);
        h.iter_mut().for_each(|v| *v = v.max(0.0));
        offset += layer.n_in;
    }
    last.forward::<FMA>(&acts[offset..offset + last.n_in], out, nonzero);
}

/// Reverse pass through all layers: `g_out` holds `∂J/∂output` on entry; returns which of the
/// two scratch buffers holds `∂J/∂input` on exit (`true`: `g_out`).
#[inline(always)]
fn backward_layers<const FMA: bool>(
    layers: &[DenseLayer],
    acts: &[f64],
    g_out: &mut [f64],
    g_in: &mut [f64],
    nonzero: &mut [usize],
) -> bool {
    let (mut g_out, mut g_in) = (g_out, g_in);
    let mut offset: usize = layers.iter().map(|l| l.n_in).sum();
    let mut result_in_first = true;
    for (index, layer) in layers.iter().enumerate().rev() {
        offset -= layer.n_in;
        layer.backward::<FMA>(&g_out[..layer.n_out], &mut g_in[..layer.n_in], nonzero);
        if index > 0 {
            // This layer's input is the ReLU output of the one before: the gradient passes
            // only where that unit was active.
            for (g, &a) in g_in[..layer.n_in].iter_mut().zip(&acts[offset..]) {
                if a <= 0.0 {
                    *g = 0.0;
                }
            }
        }
        std::mem::swap(&mut g_out, &mut g_in);
        result_in_first = !result_in_first;
    }
    // An odd number of swaps leaves the input gradient in the second buffer.
    result_in_first
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_layers_avx2(
    layers: &[DenseLayer],
    acts: &mut [f64],
    out: &mut [f64],
    nonzero: &mut [usize],
) {
    forward_layers::<true>(layers, acts, out, nonzero)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn backward_layers_avx2(
    layers: &[DenseLayer],
    acts: &[f64],
    g_out: &mut [f64],
    g_in: &mut [f64],
    nonzero: &mut [usize],
) -> bool {
    backward_layers::<true>(layers, acts, g_out, g_in, nonzero)
}

/// The learned predictor `ẑ_{k+1} = f_pred(z_{k−1}, z_k, u_k/u_max)` (design §5), or
/// `f_pred(z_{k−1}, z_k, u_{k−1}/u_max, u_k/u_max)` when trained with the previous torque
/// (see [`LatentModel`] for why), evaluated in `f64` from its `f32` weights.
///
/// Evaluating in `f64` makes the cost and its gradient smooth to ~1e-15, so L-BFGS-B's line
/// search and its relative cost-reduction test (scipy's `factr·ε`) behave as on exact
/// arithmetic; with `f32` activations the cost is noisy at ~1e-7 and solves end in
/// line-search failures near the optimum. The `f32` weights are represented exactly.
///
/// ## Reference
/// Paper eq. 3c and §3.3 (`5×100×100×2` single, `10×200×200×4` double); design §6, §8
/// (inputs `u/u_max`).
#[derive(Debug, Clone)]
pub struct MlpPredictor {
    layers: Vec<DenseLayer>,
    /// Where `z_prev`, `z_now`, `u_prev/u_max` (if taken) and `u/u_max` sit in the input, and
    /// so in its adjoint.
    input: PredictorInput,
    inv_u_max: Vec<f64>,
    /// Widest layer, the size of the adjoint scratch vectors.
    widest: usize,
    kernel: Kernel,
    /// Scratch for the indices of non-zero rows, see [`accumulate_rows`].
    nonzero: Vec<usize>,
    g_a: Vec<f64>,
    g_b: Vec<f64>,
}

/// The activations of one step: the input `[z_prev, z_now, u/u_max]` (or `[z_prev, z_now,
/// u_prev/u_max, u/u_max]`, see [`PredictorInput`]) and each hidden layer's output after its
/// ReLU, concatenated.
#[derive(Debug, Clone)]
pub struct MlpTape {
    activations: Vec<f64>,
}

impl MlpPredictor {
    /// Wraps `predictor` (output `z_next`) for torque limits `u_max` (one per torque, N·m).
    ///
    /// The input layout is read off the widths ([`PredictorInput::from_widths`]), with `n_z`
    /// the output width and `n_u` the number of limits: `2·n_z + n_u` inputs are the paper's
    /// `[z_prev, z_now, u/u_max]`, `2·n_z + 2·n_u` are `[z_prev, z_now, u_prev/u_max,
    /// u/u_max]`. Fails on any other width,
    /// on non-finite weights or on limits that are not finite and positive; that the layers
    /// chain and hold as many weights as their widths say is [`Mlp`]'s own invariant.
    pub fn new(predictor: &Mlp, u_max: &[f64]) -> Result<Self> {
        let n_u = u_max.len();
        let n_z = predictor.n_out();
        if predictor.layers().is_empty() {
            return Err(Error::invalid("the predictor has no layers"));
        }
        if n_u == 0 {
            return Err(Error::invalid("u_max needs at least one torque limit"));
        }
        let input = PredictorInput::from_widths(predictor.n_in(), n_z, n_u)?;
        Self::with_layout(predictor, u_max, input)
    }

    /// A network read with an explicit input layout, its output of any width: the reward
    /// head's `[z_t, z_{t+1}, u_t/u_max] → r̂` ([`crate::ddm::RewardHead::input`]), whose
    /// output is not a feature. Checked as [`MlpPredictor::new`] checks.
    pub fn with_layout(predictor: &Mlp, u_max: &[f64], input: PredictorInput) -> Result<Self> {
        let n_u = u_max.len();
        if predictor.layers().is_empty() {
            return Err(Error::invalid("the network has no layers"));
        }
        if n_u == 0 || input.n_u() != n_u || predictor.n_in() != input.width() {
            return Err(Error::invalid(format!(
                "a network of {} input(s) does not read {} feature(s) and {n_u} torque(s) as \
                 laid out ({} inputs)",
                predictor.n_in(),
                input.n_z(),
                input.width()
            )));
        }
        if !predictor.tensors().flatten().all(|v| v.is_finite()) {
            return Err(Error::NonFinite("a predictor weight".into()));
        }
        if let Some(&bad) = u_max.iter().find(|&&u| !(u.is_finite() && u > 0.0)) {
            return Err(Error::invalid(format!(
                "u_max must be finite and > 0, got {bad}"
            )));
        }
        let layers: Vec<DenseLayer> = predictor
            .layers()
            .iter()
            .map(DenseLayer::from_linear)
            .collect();
        let widest = predictor.sizes().into_iter().max().unwrap_or(0);
        Ok(MlpPredictor {
            layers,
            input,
            inv_u_max: u_max.iter().map(|u| 1.0 / u).collect(),
            widest,
            kernel: Kernel::detect(),
            nonzero: vec![0; widest],
            g_a: vec![0.0; widest],
            g_b: vec![0.0; widest],
        })
    }

    /// The same predictor on the portable kernel (baseline SSE2, no fused multiply–add) even
    /// where AVX2 and FMA are available: bit-identical results across x86-64 machines, and a
    /// way to compare the two.
    pub fn portable(mut self) -> Self {
        self.kernel = Kernel::Portable;
        self
    }

    /// The same predictor, its network giving the change from the constant-velocity guess
    /// `2 z_k − z_{k−1}` when `change` ([`DdmConfig::predict_change`](crate::ddm::DdmConfig::predict_change)),
    /// which its widths cannot tell.
    pub fn predicting_change(mut self, change: bool) -> Self {
        self.input = self.input.predicting_change(change);
        self
    }

    /// Whether the input holds the previous torque `u_prev/u_max` (`2·n_z + 2·n_u` inputs)
    /// rather than the paper's `[z_prev, z_now, u/u_max]` alone.
    pub fn uses_previous_torque(&self) -> bool {
        self.input.uses_previous_torque()
    }

    /// Where layer `layer`'s input starts inside a tape; `layers.len()` gives the tape length.
    fn input_offset(&self, layer: usize) -> usize {
        self.layers[..layer].iter().map(|l| l.n_in).sum()
    }
}

impl LatentModel for MlpPredictor {
    type Tape = MlpTape;

    fn n_z(&self) -> usize {
        self.input.n_z()
    }

    fn n_u(&self) -> usize {
        self.input.n_u()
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
        u_prev: &[f64],
        u: &[f64],
        z_next: &mut [f64],
        tape: &mut MlpTape,
    ) -> Result<()> {
        let input = self.input;
        let acts = &mut tape.activations;
        acts[input.z_prev()].copy_from_slice(z_prev);
        acts[input.z_now()].copy_from_slice(z_now);
        // Empty in the paper's layout, which ignores `u_prev`.
        scale_into(&mut acts[input.u_prev()], u_prev, &self.inv_u_max);
        scale_into(&mut acts[input.u()], u, &self.inv_u_max);
        match self.kernel {
            Kernel::Portable => {
                forward_layers::<false>(&self.layers, acts, z_next, &mut self.nonzero)
            }
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx2Fma` is chosen only when the CPU reports AVX2 and FMA.
            Kernel::Avx2Fma => unsafe {
                forward_layers_avx2(&self.layers, acts, z_next, &mut self.nonzero)
            },
        }
        input.add_guess(z_prev, z_now, z_next);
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
        g_u_prev: &mut [f64],
        g_u: &mut [f64],
    ) {
        debug_assert!(self.widest >= g_next.len());
        self.g_a[..g_next.len()].copy_from_slice(g_next);
        let (layers, acts) = (&self.layers, &tape.activations);
        let in_first = match self.kernel {
            Kernel::Portable => backward_layers::<false>(
                layers,
                acts,
                &mut self.g_a,
                &mut self.g_b,
                &mut self.nonzero,
            ),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx2Fma` is chosen only when the CPU reports AVX2 and FMA.
            Kernel::Avx2Fma => unsafe {
                backward_layers_avx2(
                    layers,
                    acts,
                    &mut self.g_a,
                    &mut self.g_b,
                    &mut self.nonzero,
                )
            },
        };
        let g_out = if in_first { &self.g_a } else { &self.g_b };
        let input = self.input;
        add_into(g_prev, &g_out[input.z_prev()]);
        add_into(g_now, &g_out[input.z_now()]);
        input.add_guess_adjoint(g_next, g_prev, g_now);
        // The torques enter scaled by 1/u_max, so their adjoints leave scaled by it too.
        add_scaled_into(g_u_prev, &g_out[input.u_prev()], &self.inv_u_max);
        add_scaled_into(g_u, &g_out[input.u()], &self.inv_u_max);
    }
}

fn add_into(acc: &mut [f64], values: &[f64]) {
    for (a, v) in acc.iter_mut().zip(values) {
        *a += v;
    }
}

/// `out_j = values_j · scale_j`.
fn scale_into(out: &mut [f64], values: &[f64], scale: &[f64]) {
    for ((o, &v), &s) in out.iter_mut().zip(values).zip(scale) {
        *o = v * s;
    }
}

/// `acc_j += values_j · scale_j`.
fn add_scaled_into(acc: &mut [f64], values: &[f64], scale: &[f64]) {
    for ((a, &v), &s) in acc.iter_mut().zip(values).zip(scale) {
        *a += v * s;
    }
}
