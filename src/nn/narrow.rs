//! The passes of a layer with few inputs or few outputs, as plain dot products and row
//! updates.
//!
//! A general matrix product packs both operands into panels before it multiplies; for a layer
//! into or out of the two features (`50 × 2`, `2 × 50`) or out of the predictor's handful of
//! inputs, packing costs more than the product, and these layers ran at 7–9 GFLOP/s against
//! 60–130 for the wide ones (design §9). Here each output is one dot product along the wide
//! side, or each input row one scaled row added along it: no packing, and the wide side is what
//! the vector units run along.
//!
//! Every loop is plain `f32` multiplication and addition in a fixed order, so the result is the
//! same with or without the AVX2 build of these functions; AVX2 only widens the vectors.

/// A layer with at most this many inputs or outputs takes the passes of this module.
pub(crate) const NARROW: usize = 16;

/// Whether a layer of `n_in` inputs and `n_out` outputs is narrow enough for this module.
pub(crate) fn is_narrow(n_in: usize, n_out: usize) -> bool {
    n_in.min(n_out) <= NARROW
}

/// Whether the narrow side is the output side (then each output is a dot product along the
/// inputs); otherwise it is the input side.
fn narrow_out(n_in: usize, n_out: usize) -> bool {
    n_out <= n_in
}

use super::simd::with_avx2;

/// The shape of one layer pass: rows of the batch, inputs and outputs of the layer.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shape {
    pub batch: usize,
    pub n_in: usize,
    pub n_out: usize,
}

with_avx2! {
    /// `y = x Wᵀ + 1 bᵀ` for `x` (`batch × n_in`), `W` (`n_out × n_in`), `y` (`batch × n_out`).
    /// `scratch` holds `Wᵀ` where the inputs are the narrow side.
    pub(crate) fn forward => forward_avx2, forward_impl(
        shape: Shape, x: &[f32], weight: &[f32], bias: &[f32], y: &mut [f32], scratch: &mut Vec<f32>,
    )
}

with_avx2! {
    /// `gW += dYᵀ x` and `gb += Σ_rows dY`, with `dY` (`batch × n_out`). `scratch` collects
    /// `gWᵀ` where the inputs are the narrow side.
    pub(crate) fn weight_gradient => weight_gradient_avx2, weight_gradient_impl(
        shape: Shape, delta: &[f32], x: &[f32], g_weight: &mut [f32], g_bias: &mut [f32],
        scratch: &mut Vec<f32>,
    )
}

with_avx2! {
    /// `dX = dY W` (`batch × n_in`), overwriting `d_in`. `scratch` holds `Wᵀ` where the inputs
    /// are the narrow side.
    pub(crate) fn input_gradient => input_gradient_avx2, input_gradient_impl(
        shape: Shape, delta: &[f32], weight: &[f32], d_in: &mut [f32], scratch: &mut Vec<f32>,
    )
}

#[inline(always)]
fn forward_impl(
    Shape { batch, n_in, n_out }: Shape,
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    y: &mut [f32],
    scratch: &mut Vec<f32>,
) {
    let rows = x
        .chunks_exact(n_in)
        .zip(y.chunks_exact_mut(n_out))
        .take(batch);
    if narrow_out(n_in, n_out) {
        for (x_row, y_row) in rows {
            for ((y, w_row), b) in y_row.iter_mut().zip(weight.chunks_exact(n_in)).zip(bias) {
                *y = b + dot(x_row, w_row);
            }
        }
    } else {
        transpose(weight, n_out, n_in, scratch);
        for (x_row, y_row) in rows {
            y_row.copy_from_slice(bias);
            for (&x, wt_row) in x_row.iter().zip(scratch.chunks_exact(n_out)) {
                axpy(x, wt_row, y_row);
            }
        }
    }
}

#[inline(always)]
fn weight_gradient_impl(
    Shape { batch, n_in, n_out }: Shape,
    delta: &[f32],
    x: &[f32],
    g_weight: &mut [f32],
    g_bias: &mut [f32],
    scratch: &mut Vec<f32>,
) {
    let delta = &delta[..batch * n_out];
    let x = &x[..batch * n_in];
    if narrow_out(n_in, n_out) {
        for (o, (g_row, g_b)) in g_weight
            .chunks_exact_mut(n_in)
            .zip(g_bias.iter_mut())
            .enumerate()
        {
            let mut bias_sum = 0.0;
            for (d_row, x_row) in delta.chunks_exact(n_out).zip(x.chunks_exact(n_in)) {
                axpy(d_row[o], x_row, g_row);
                bias_sum += d_row[o];
            }
            *g_b += bias_sum;
        }
    } else {
        scratch.clear();
        scratch.resize(n_in * n_out, 0.0);
        for (d_row, x_row) in delta.chunks_exact(n_out).zip(x.chunks_exact(n_in)) {
            for (&x, gt_row) in x_row.iter().zip(scratch.chunks_exact_mut(n_out)) {
                axpy(x, d_row, gt_row);
            }
            axpy(1.0, d_row, g_bias);
        }
        for (o, g_row) in g_weight.chunks_exact_mut(n_in).enumerate() {
            for (k, g) in g_row.iter_mut().enumerate() {
                *g += scratch[k * n_out + o];
            }
        }
    }
}

#[inline(always)]
fn input_gradient_impl(
    Shape { batch, n_in, n_out }: Shape,
    delta: &[f32],
    weight: &[f32],
    d_in: &mut [f32],
    scratch: &mut Vec<f32>,
) {
    let rows = delta
        .chunks_exact(n_out)
        .zip(d_in.chunks_exact_mut(n_in))
        .take(batch);
    if narrow_out(n_in, n_out) {
        for (d_row, in_row) in rows {
            in_row.fill(0.0);
            for (&d, w_row) in d_row.iter().zip(weight.chunks_exact(n_in)) {
                axpy(d, w_row, in_row);
            }
        }
    } else {
        transpose(weight, n_out, n_in, scratch);
        for (d_row, in_row) in rows {
            for (v, wt_row) in in_row.iter_mut().zip(scratch.chunks_exact(n_out)) {
                *v = dot(d_row, wt_row);
            }
        }
    }
}

/// `out = Aᵀ` for a row-major `rows × cols` matrix `a`.
#[inline(always)]
fn transpose(a: &[f32], rows: usize, cols: usize, out: &mut Vec<f32>) {
    out.clear();
    out.resize(rows * cols, 0.0);
    for (r, a_row) in a.chunks_exact(cols).enumerate() {
        for (c, &v) in a_row.iter().enumerate() {
            out[c * rows + r] = v;
        }
    }
}

/// `y += alpha · x`.
#[inline(always)]
fn axpy(alpha: f32, x: &[f32], y: &mut [f32]) {
    y.iter_mut().zip(x).for_each(|(y, x)| *y += alpha * x);
}

/// `Σ a_i b_i` over eight interleaved partial sums, so that the compiler can keep them in one
/// vector register (a single running sum would force one addition after another).
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut partial = [0.0f32; LANES];
    let (a_chunks, b_chunks) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f32 = a_chunks
        .remainder()
        .iter()
        .zip(b_chunks.remainder())
        .map(|(a, b)| a * b)
        .sum();
    for (a, b) in a_chunks.zip(b_chunks) {
        for lane in 0..LANES {
            partial[lane] += a[lane] * b[lane];
        }
    }
    let [p0, p1, p2, p3, p4, p5, p6, p7] = partial;
    ((p0 + p4) + (p1 + p5)) + ((p2 + p6) + (p3 + p7)) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, phase: f32) -> Vec<f32> {
        (0..n).map(|i| (i as f32 * 0.37 + phase).sin()).collect()
    }

    /// Every pass against the plain definition, for a narrow output side and a narrow input side.
    #[test]
    fn the_passes_match_their_definitions() {
        for (n_in, n_out) in [(37, 2), (3, 29), (6, 100), (100, 2), (5, 5)] {
            let batch = 7;
            let shape = Shape { batch, n_in, n_out };
            let (x, w, b) = (
                values(batch * n_in, 0.1),
                values(n_out * n_in, 0.7),
                values(n_out, 1.3),
            );
            let delta = values(batch * n_out, 2.1);
            let mut scratch = Vec::new();

            let mut y = vec![0.0; batch * n_out];
            forward(shape, &x, &w, &b, &mut y, &mut scratch);
            let mut g_w = vec![0.5; n_out * n_in];
            let mut g_b = vec![0.25; n_out];
            weight_gradient(shape, &delta, &x, &mut g_w, &mut g_b, &mut scratch);
            let mut d_in = vec![9.0; batch * n_in];
            input_gradient(shape, &delta, &w, &mut d_in, &mut scratch);

            for r in 0..batch {
                for o in 0..n_out {
                    let want = b[o]
                        + (0..n_in)
                            .map(|k| x[r * n_in + k] * w[o * n_in + k])
                            .sum::<f32>();
                    assert!(
                        (y[r * n_out + o] - want).abs() < 1e-4,
                        "forward {n_in}×{n_out}"
                    );
                }
                for k in 0..n_in {
                    let want: f32 = (0..n_out)
                        .map(|o| delta[r * n_out + o] * w[o * n_in + k])
                        .sum();
                    assert!((d_in[r * n_in + k] - want).abs() < 1e-4, "input gradient");
                }
            }
            for o in 0..n_out {
                let want_b = 0.25 + (0..batch).map(|r| delta[r * n_out + o]).sum::<f32>();
                assert!((g_b[o] - want_b).abs() < 1e-4, "bias gradient");
                for k in 0..n_in {
                    let want = 0.5
                        + (0..batch)
                            .map(|r| delta[r * n_out + o] * x[r * n_in + k])
                            .sum::<f32>();
                    assert!((g_w[o * n_in + k] - want).abs() < 1e-4, "weight gradient");
                }
            }
        }
    }

    #[test]
    fn the_dot_product_covers_the_tail() {
        let a: Vec<f32> = (1..=11).map(|i| i as f32).collect();
        assert_eq!(dot(&a, &[1.0; 11]), 66.0);
    }
}
