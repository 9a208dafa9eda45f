//! Shared by the control tests and the NMPC benchmark: predictors of the paper's sizes with
//! orthogonal-ish random weights, like the ones training starts from (design §5).

#![allow(dead_code)]

use p2t::nn::{Linear, Mlp};
use rand::Rng;
use rand_distr::StandardNormal;

/// The paper's predictor widths: single link `5×100×100×2`, two links `10×200×200×4`.
pub fn predictor_sizes(links: usize) -> Vec<usize> {
    if links == 1 {
        vec![5, 100, 100, 2]
    } else {
        vec![10, 200, 200, 4]
    }
}

/// The paper's widths with the previous torque as an input too (`6×100×100×2`,
/// `12×200×200×4`) when `previous_torque`, else [`predictor_sizes`].
pub fn predictor_sizes_for(links: usize, previous_torque: bool) -> Vec<usize> {
    let mut sizes = predictor_sizes(links);
    if previous_torque {
        sizes[0] += links;
    }
    sizes
}

/// An MLP of the given widths whose weight matrices have orthonormal rows (or columns, when
/// taller than wide) and whose biases are small and random.
pub fn orthogonal_predictor(sizes: &[usize], rng: &mut impl Rng) -> Mlp {
    let layers = sizes
        .windows(2)
        .map(|w| {
            let (n_in, n_out) = (w[0], w[1]);
            let weight = orthogonal(n_out, n_in, rng);
            let bias = (0..n_out)
                .map(|_| 0.1 * rng.random_range(-1.0..1.0f32))
                .collect();
            Linear::from_parts(n_in, n_out, weight, bias).expect("a layer of consistent shape")
        })
        .collect();
    Mlp::from_layers(layers).expect("widths that chain")
}

/// A row-major `rows × cols` matrix with orthonormal rows (rows ≤ cols) or columns, by
/// Gram–Schmidt on a Gaussian draw.
fn orthogonal(rows: usize, cols: usize, rng: &mut impl Rng) -> Vec<f32> {
    let (count, len) = if rows <= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut vectors: Vec<Vec<f64>> = Vec::with_capacity(count);
    while vectors.len() < count {
        let mut v: Vec<f64> = (0..len).map(|_| rng.sample(StandardNormal)).collect();
        for q in &vectors {
            let d: f64 = v.iter().zip(q).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(q).for_each(|(a, b)| *a -= d * b);
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm > 1e-8 {
            vectors.push(v.into_iter().map(|a| a / norm).collect());
        }
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            out[r * cols + c] = if rows <= cols {
                vectors[r][c]
            } else {
                vectors[c][r]
            } as f32;
        }
    }
    out
}

/// `n` values uniform in `[-1, 1]`.
pub fn random_vector(n: usize, rng: &mut impl Rng) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}
