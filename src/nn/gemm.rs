//! Row-major matrix products over `faer`'s kernels.
//!
//! `faer` picks a kernel for the shape at hand; on the one-link step's small products
//! (`128 × 100 × 50` and the like) it took 0.64 ms per Adam step where `matrixmultiply`, which
//! packs both operands into panels first, took 0.71 (design §9). One thread per product: the
//! parallelism is the minibatch halves', and the result is the same on every run.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `C ← alpha · op(A) · op(B) + beta · C` for row-major slices, `op(A)` being `m × k` and
/// `op(B)` `k × n`. With `trans_a`, `a` holds the `k × m` matrix `Aᵀ` (and likewise for `b`).
///
/// Transposes are expressed as strides, never copies: this is what keeps the layer passes of
/// [`Mlp`](super::Mlp) at one kernel call each. `beta` must be 0 or 1.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sgemm(
    trans_a: bool,
    trans_b: bool,
    (m, k, n): (usize, usize, usize),
    alpha: f32,
    a: &[f32],
    b: &[f32],
    beta: f32,
    c: &mut [f32],
) {
    assert!(a.len() >= m * k, "sgemm: A holds {} < {m}×{k}", a.len());
    assert!(b.len() >= k * n, "sgemm: B holds {} < {k}×{n}", b.len());
    assert!(c.len() >= m * n, "sgemm: C holds {} < {m}×{n}", c.len());
    if m == 0 || n == 0 {
        return;
    }
    let a = if trans_a {
        MatRef::from_row_major_slice(&a[..m * k], k, m).transpose()
    } else {
        MatRef::from_row_major_slice(&a[..m * k], m, k)
    };
    let b = if trans_b {
        MatRef::from_row_major_slice(&b[..k * n], n, k).transpose()
    } else {
        MatRef::from_row_major_slice(&b[..k * n], k, n)
    };
    let c = MatMut::from_row_major_slice_mut(&mut c[..m * n], m, n);
    // β is 0 (overwrite) or 1 (accumulate) in every pass; anything else is a caller's bug.
    let accum = if beta == 0.0 {
        Accum::Replace
    } else {
        assert_eq!(beta, 1.0, "sgemm: beta must be 0 or 1");
        Accum::Add
    };
    matmul(c, accum, a, b, alpha, Par::Seq);
}

#[cfg(test)]
mod tests {
    use super::sgemm;

    fn naive(ta: bool, tb: bool, m: usize, k: usize, n: usize, a: &[f32], b: &[f32]) -> Vec<f32> {
        let at = |i: usize, l: usize| if ta { a[l * m + i] } else { a[i * k + l] };
        let bt = |l: usize, j: usize| if tb { b[j * k + l] } else { b[l * n + j] };
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|l| at(i, l) * bt(l, j)).sum();
            }
        }
        c
    }

    #[test]
    fn all_transpose_combinations_match_the_naive_product() {
        let (m, k, n) = (3, 5, 4);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.71).cos()).collect();
        for ta in [false, true] {
            for tb in [false, true] {
                for beta in [0.0, 1.0] {
                    let mut c = vec![1.0; m * n];
                    sgemm(ta, tb, (m, k, n), 2.0, &a, &b, beta, &mut c);
                    let want = naive(ta, tb, m, k, n, &a, &b);
                    for (got, want) in c.iter().zip(&want) {
                        assert!((got - (2.0 * want + beta)).abs() < 1e-5);
                    }
                }
            }
        }
    }
}
