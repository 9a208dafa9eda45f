//! Row-major matrix products: the networks' large ones on the tile units where the CPU has
//! them, the rest over `faer`'s kernels.
//!
//! `faer` picks a kernel for the shape at hand; on the one-link step's small products
//! (`128 × 100 × 50` and the like) it took 0.64 ms per Adam step where `matrixmultiply`, which
//! packs both operands into panels first, took 0.71 (design §9). One thread per product: the
//! parallelism is the minibatch halves', and the result is the same on every run.
//!
//! The tile units ([`super::amx`]) win only on large products: packing the operands, padding
//! them to whole tiles and loading the tiles cost a fixed share. On the one-link nets'
//! products (`192 × 100 × 50`, `64 × 100 × 100`) and the two-link predictor's `64 × 200 × 200`
//! the FMA kernels took 0.3–1.05 of the tiles' time; from `128 × 256 × 256` to
//! `256 × 192 × 512` the tiles took 0.53–0.79 of theirs. So a product goes to the tiles when
//! all three of its dimensions are at least 128: every product of the one-link nets, in
//! training and evaluation, stays on the FMA kernels and keeps its numbers. Which kernels a
//! process uses is fixed when it starts, and `P2T_MATMUL=fma` keeps every product on the FMA
//! kernels, for numbers that match a machine without the tile units.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use std::sync::OnceLock;

/// Products whose three dimensions all reach this go to the tile units (see the module doc).
const TILE_DIM: usize = 128;

/// The kernels that run the networks' large matrix products in this process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatmulKernels {
    /// The AMX tile units, with operands split into two bf16 parts (about f32's accuracy).
    Tiles,
    /// The cores' FMA units in f32 (`faer`).
    Fma,
}

impl MatmulKernels {
    /// The kernels of this process: the tile units where the CPU and the OS offer them,
    /// unless `P2T_MATMUL=fma`. Decided once; a value of `P2T_MATMUL` other than `fma`,
    /// `tiles` or `auto` is reported on stderr and read as `auto`.
    pub fn in_use() -> MatmulKernels {
        static IN_USE: OnceLock<MatmulKernels> = OnceLock::new();
        *IN_USE.get_or_init(|| {
            let auto = if tiles_available() {
                MatmulKernels::Tiles
            } else {
                MatmulKernels::Fma
            };
            match std::env::var("P2T_MATMUL").unwrap_or_default().as_str() {
                "fma" => MatmulKernels::Fma,
                "" | "auto" => auto,
                "tiles" => {
                    if auto == MatmulKernels::Fma {
                        eprintln!(
                            "P2T_MATMUL=tiles: this CPU or OS offers no AMX tile units; using FMA"
                        );
                    }
                    auto
                }
                other => {
                    eprintln!("P2T_MATMUL={other:?} is not one of fma, tiles, auto; using auto");
                    auto
                }
            }
        })
    }

    /// `tiles` or `fma`, as `P2T_MATMUL` names them.
    pub fn name(self) -> &'static str {
        match self {
            MatmulKernels::Tiles => "tiles",
            MatmulKernels::Fma => "fma",
        }
    }

    /// A line for `p2t info`.
    pub fn describe(self) -> &'static str {
        match self {
            MatmulKernels::Tiles => {
                "AMX tiles (bf16 × 3) where all three dimensions are ≥ 128, f32 FMA for the rest \
                 (P2T_MATMUL=fma: f32 FMA only)"
            }
            MatmulKernels::Fma => "f32 FMA",
        }
    }
}

#[cfg(target_arch = "x86_64")]
fn tiles_available() -> bool {
    super::amx::available()
}

#[cfg(not(target_arch = "x86_64"))]
fn tiles_available() -> bool {
    false
}

/// `C ← alpha · op(A) · op(B) + beta · C` for row-major slices, `op(A)` being `m × k` and
/// `op(B)` `k × n`. With `trans_a`, `a` holds the `k × m` matrix `Aᵀ` (and likewise for `b`).
///
/// Transposes are expressed as strides, never copies: this is what keeps the layer passes of
/// [`Mlp`](super::Mlp) at one kernel call each. `beta` must be 0 or 1. Large products with
/// `alpha = 1` run on the tile units where [`MatmulKernels::in_use`] says so.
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
    #[cfg(target_arch = "x86_64")]
    if alpha == 1.0
        && m.min(k).min(n) >= TILE_DIM
        && MatmulKernels::in_use() == MatmulKernels::Tiles
    {
        check_shapes((m, k, n), a, b, c);
        return super::amx::gemm(trans_a, trans_b, (m, k, n), a, b, beta_accumulates(beta), c);
    }
    sgemm_f32(trans_a, trans_b, (m, k, n), alpha, a, b, beta, c)
}

fn check_shapes((m, k, n): (usize, usize, usize), a: &[f32], b: &[f32], c: &[f32]) {
    assert!(a.len() >= m * k, "sgemm: A holds {} < {m}×{k}", a.len());
    assert!(b.len() >= k * n, "sgemm: B holds {} < {k}×{n}", b.len());
    assert!(c.len() >= m * n, "sgemm: C holds {} < {m}×{n}", c.len());
}

/// β is 0 (overwrite) or 1 (accumulate) in every pass; anything else is a caller's bug.
fn beta_accumulates(beta: f32) -> bool {
    if beta == 0.0 {
        return false;
    }
    assert_eq!(beta, 1.0, "sgemm: beta must be 0 or 1");
    true
}

/// [`sgemm`] on the FMA kernels whatever the size: for the PCA's projections, whose inputs
/// are frames and whose outputs every later step reads, kept in f32 on every machine.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sgemm_f32(
    trans_a: bool,
    trans_b: bool,
    (m, k, n): (usize, usize, usize),
    alpha: f32,
    a: &[f32],
    b: &[f32],
    beta: f32,
    c: &mut [f32],
) {
    check_shapes((m, k, n), a, b, c);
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
    let accum = if beta_accumulates(beta) {
        Accum::Add
    } else {
        Accum::Replace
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
