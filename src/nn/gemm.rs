//! Safe row-major wrappers over `matrixmultiply::sgemm`.

/// `C ← alpha · op(A) · op(B) + beta · C` for row-major slices, `op(A)` being `m × k` and
/// `op(B)` `k × n`. With `trans_a`, `a` holds the `k × m` matrix `Aᵀ` (and likewise for `b`).
///
/// Transposes are expressed as strides, never copies: this is what keeps the layer passes of
/// [`Mlp`](super::Mlp) at one kernel call each.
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
    let (rsa, csa) = if trans_a { (1, m) } else { (k, 1) };
    let (rsb, csb) = if trans_b { (1, k) } else { (n, 1) };
    // SAFETY: the asserts above guarantee that every element addressed through these strides,
    // `i·rs + j·cs` for `i < rows, j < cols`, lies inside its slice, and `c` is borrowed
    // mutably, so it aliases neither `a` nor `b`.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            alpha,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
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
                let mut c = vec![1.0; m * n];
                sgemm(ta, tb, (m, k, n), 2.0, &a, &b, 0.5, &mut c);
                let want = naive(ta, tb, m, k, n, &a, &b);
                for (got, want) in c.iter().zip(&want) {
                    assert!((got - (2.0 * want + 0.5)).abs() < 1e-5);
                }
            }
        }
    }
}
