//! Orthogonal weight initialisation (Saxe, McClelland & Ganguli 2014), which the paper found
//! trained the DDM most efficiently (paper §3.3).

use faer::Mat;
use rand::Rng;
use rand_distr::StandardNormal;

use super::Mlp;

/// A `rows × cols` matrix with orthonormal rows (if `rows ≤ cols`) or columns (otherwise),
/// row-major: the Q factor of a Gaussian matrix's QR decomposition, signs fixed by `diag(R)`
/// so that the result is uniformly (Haar) distributed, as PyTorch's `orthogonal_` does.
pub(crate) fn orthogonal_matrix<R: Rng + ?Sized>(
    rows: usize,
    cols: usize,
    rng: &mut R,
) -> Vec<f32> {
    let (tall, wide) = (rows.max(cols), rows.min(cols));
    let gaussian = Mat::<f64>::from_fn(tall, wide, |_, _| rng.sample(StandardNormal));
    let qr = gaussian.qr();
    let q = qr.compute_thin_Q();
    let r = qr.thin_R();
    let sign: Vec<f64> = (0..wide)
        .map(|j| if r[(j, j)] < 0.0 { -1.0 } else { 1.0 })
        .collect();
    let mut out = vec![0.0f32; rows * cols];
    for i in 0..rows {
        for j in 0..cols {
            // q is tall × wide; a wide result is its transpose.
            let (qi, qj) = if rows >= cols { (i, j) } else { (j, i) };
            out[i * cols + j] = (q[(qi, qj)] * sign[qj]) as f32;
        }
    }
    out
}

impl Mlp {
    /// A network with the given layer widths, orthogonal weights and zero biases (§5).
    pub fn orthogonal<R: Rng + ?Sized>(sizes: &[usize], rng: &mut R) -> Self {
        let mut mlp = Mlp::zeros(sizes);
        // Layer by layer, input first: the order of the draws from `rng` is part of the seed's
        // meaning.
        for ((weight, _), w) in mlp.params_mut().zip(sizes.windows(2)) {
            weight.copy_from_slice(&orthogonal_matrix(w[1], w[0], rng));
        }
        mlp
    }
}

#[cfg(test)]
mod tests {
    use super::orthogonal_matrix;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn assert_orthonormal_rows(m: &[f32], rows: usize, cols: usize) {
        for a in 0..rows {
            for b in 0..rows {
                let dot: f32 = (0..cols).map(|j| m[a * cols + j] * m[b * cols + j]).sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-5, "rows {a},{b}: {dot}");
            }
        }
    }

    #[test]
    fn wide_matrices_have_orthonormal_rows_and_tall_ones_orthonormal_columns() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let wide = orthogonal_matrix(3, 8, &mut rng);
        assert_orthonormal_rows(&wide, 3, 8);
        let tall = orthogonal_matrix(8, 3, &mut rng);
        let transposed: Vec<f32> = (0..3)
            .flat_map(|j| (0..8).map(move |i| (i, j)))
            .map(|(i, j)| tall[i * 3 + j])
            .collect();
        assert_orthonormal_rows(&transposed, 3, 8);
    }
}
