//! Principal component analysis of frames (§4), the fixed linear front end of the DDM.
//!
//! Frames are centred and projected on the top-`k` right singular vectors of the centred data
//! matrix, *not* whitened: squared error in PCA space is then squared pixel error inside the
//! principal subspace, so the DDM's loss (eq. 6) keeps its meaning in pixels.
//!
//! ## Reference
//! Paper §5: "we applied PCA prior to model learning as a pre-processing step" (100 components
//! for the pendulum, 512 for the double pendulum).

use faer::{Mat, Side};

use crate::nn::sgemm_f32;
use crate::{Error, Result};

/// A fitted projection `y = C (x − μ)` with orthonormal rows `C` (`k × d`) and its inverse
/// `x̂ = Cᵀ y + μ`; with a blur `B` (see [`Pca::fit_blurred`]), `y = C (B x − μ)`, fitted to
/// blurred frames, and `x̂` a blurred frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Pca {
    dim: usize,
    mean: Vec<f32>,
    components: Vec<f32>,
    explained_variance: Vec<f64>,
    /// `C μ`, subtracted after projecting raw frames so that `x` need not be copied to centre.
    mean_projected: Vec<f32>,
    /// The Gaussian blur's σ in pixels, 0 for none.
    blur: f32,
    /// The factor blurred frames are scaled by so that their total variance is the raw
    /// frames' (1 without a blur).
    blur_gain: f32,
    /// `C B`, which projects a raw frame as its blurred self (`B` is symmetric, so its rows
    /// are the blurred components); `None` without a blur, where it is `C`.
    projector: Option<Vec<f32>>,
}

impl Pca {
    /// Fits `k` components to the `n × d` row-major `frames`.
    ///
    /// Uses the symmetric eigendecomposition of the `d × d` covariance when `n ≥ d` and of the
    /// `n × n` Gram matrix otherwise, whichever is smaller, in f32, then makes the components
    /// orthonormal in f64 (see [`orthonormalize`]). For 2 000 frames of
    /// 40×40 this takes about a second here; a thin SVD of the data matrix took several times
    /// longer. Each component's sign is fixed so that its largest entry is positive, which makes
    /// a fit a function of the data alone.
    pub fn fit(frames: &[f32], d: usize, k: usize) -> Result<Self> {
        Pca::fit_with_extra(frames, &[], d, k)
    }

    /// Fits on `frames` together with `extra` frames (e.g. the target frame, §8), both
    /// row-major with `d` values per frame.
    pub fn fit_with_extra(frames: &[f32], extra: &[f32], d: usize, k: usize) -> Result<Self> {
        if d == 0 || !frames.len().is_multiple_of(d) || !extra.len().is_multiple_of(d) {
            return Err(Error::invalid(format!(
                "pca: frame data of {} + {} values is not a whole number of frames of {d}",
                frames.len(),
                extra.len()
            )));
        }
        let n = (frames.len() + extra.len()) / d;
        if k == 0 || k > n.min(d) {
            return Err(Error::invalid(format!(
                "pca dim must be between 1 and min(frames, pixels) = {}, got {k}",
                n.min(d)
            )));
        }
        let row = |i: usize| -> &[f32] {
            let f = frames.len() / d;
            if i < f {
                &frames[i * d..(i + 1) * d]
            } else {
                &extra[(i - f) * d..(i - f + 1) * d]
            }
        };
        if (0..n).any(|i| row(i).iter().any(|v| !v.is_finite())) {
            return Err(Error::NonFinite(
                "pca: a frame holds NaN or infinity".into(),
            ));
        }
        let mut mean = vec![0.0f64; d];
        for i in 0..n {
            mean.iter_mut()
                .zip(row(i))
                .for_each(|(m, &v)| *m += v as f64);
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        // f32 halves the time of the product and the eigendecomposition (5 050 frames of 1 600
        // pixels: 0.66 s against 1.29 s); the leading eigenpairs of real frames agree with f64
        // to 6e-6 (relative), and the f64 orthonormalisation below keeps the basis orthonormal.
        let centred = Mat::<f32>::from_fn(n, d, |i, j| (row(i)[j] as f64 - mean[j]) as f32);
        let denominator = (n.max(2) - 1) as f64;
        let (mut components, variances) = if n >= d {
            top_eigenvectors(&covariance_sum(&centred), k)?
        } else {
            // Right singular vectors from the left ones: v = Xᵀu / ‖Xᵀu‖.
            let (left, variances) = top_eigenvectors(&(&centred * centred.transpose()), k)?;
            let right = right_singular_vectors(&centred, &left, k);
            (right, variances)
        };
        orthonormalize(&mut components, d);
        for c in components.chunks_exact_mut(d) {
            fix_sign(c);
        }
        let components: Vec<f32> = components.drain(..).map(|v| v as f32).collect();
        let mean: Vec<f32> = mean.iter().map(|&m| m as f32).collect();
        let explained_variance = variances.iter().map(|l| l.max(0.0) / denominator).collect();
        Ok(Pca::from_parts(d, mean, components, explained_variance))
    }

    /// Fits `k` components to `frames` and `extra` (as [`Pca::fit_with_extra`]) after blurring
    /// each by a Gaussian of `blur` pixels (0: none, exactly [`Pca::fit_with_extra`]) and
    /// scaling them so that their total variance is that of the raw frames.
    ///
    /// Why: the controller's cost is a distance in features learned from PCA space, and for a
    /// thin rod the pixel distance to the goal frame does not grow with the angle to it: poses
    /// that do not overlap are all about equally far apart, so hanging is as near "up" as 30°
    /// off. Blurred, neighbouring poses overlap and the distance grows with the angle
    /// (docs/results.md, "dm_control's pendulum swing-up: the ladder"). Blurring is linear, so
    /// it folds into the projection and costs nothing per frame. The scale is kept because the controller
    /// weighs feature distances against its torque penalty: blurred by 16 pixels, a thin rod's
    /// frames keep a few per cent of their variance, and the features shrank with them until
    /// the penalty alone decided (the pole left hanging).
    pub fn fit_blurred(
        frames: &[f32],
        extra: &[f32],
        d: usize,
        k: usize,
        blur: f32,
    ) -> Result<Self> {
        if blur == 0.0 {
            return Pca::fit_with_extra(frames, extra, d, k);
        }
        check_blur(blur)?;
        let kernel = GaussianBlur::new(square_side(d)?, blur);
        let blurred = |x: &[f32]| -> Vec<f32> {
            x.chunks_exact(d)
                .flat_map(|frame| kernel.apply(frame))
                .collect()
        };
        let (blurred_frames, blurred_extra) = (blurred(frames), blurred(extra));
        let raw = total_variance(frames, extra, d);
        let smooth = total_variance(&blurred_frames, &blurred_extra, d);
        let gain = if smooth > 0.0 {
            (raw / smooth).sqrt() as f32
        } else {
            1.0
        };
        let scaled = |x: Vec<f32>| -> Vec<f32> { x.into_iter().map(|v| v * gain).collect() };
        Pca::fit_with_extra(&scaled(blurred_frames), &scaled(blurred_extra), d, k)?
            .with_blur(blur, gain)
    }

    /// The same projection applied to frames blurred by `blur` pixels and scaled by `gain`,
    /// for parts that were fitted to such frames (a checkpoint of [`Pca::fit_blurred`]).
    pub(crate) fn with_blur(mut self, blur: f32, gain: f32) -> Result<Self> {
        if blur == 0.0 {
            self.blur = 0.0;
            self.blur_gain = 1.0;
            self.projector = None;
            return Ok(self);
        }
        check_blur(blur)?;
        if !(gain.is_finite() && gain > 0.0) {
            return Err(Error::invalid(format!(
                "pca: a blur's gain must be a positive number, got {gain}"
            )));
        }
        let kernel = GaussianBlur::new(square_side(self.dim)?, blur);
        let projector = self
            .components
            .chunks_exact(self.dim)
            .flat_map(|c| kernel.apply(c))
            .map(|v| v * gain)
            .collect();
        self.blur = blur;
        self.blur_gain = gain;
        self.projector = Some(projector);
        Ok(self)
    }

    /// The Gaussian blur's σ in pixels that frames get before projection (0: none).
    pub fn blur(&self) -> f32 {
        self.blur
    }

    /// The factor blurred frames are scaled by before projection (1 without a blur).
    pub fn blur_gain(&self) -> f32 {
        self.blur_gain
    }

    /// A projection from stored parts (a checkpoint): `mean` of `d`, `components` `k × d`.
    pub fn from_parts(
        d: usize,
        mean: Vec<f32>,
        components: Vec<f32>,
        explained_variance: Vec<f64>,
    ) -> Self {
        let k = explained_variance.len();
        debug_assert_eq!(mean.len(), d);
        debug_assert_eq!(components.len(), k * d);
        let mean_projected = components
            .chunks_exact(d)
            .map(|c| c.iter().zip(&mean).map(|(a, b)| a * b).sum())
            .collect();
        Pca {
            dim: d,
            mean,
            components,
            explained_variance,
            mean_projected,
            blur: 0.0,
            blur_gain: 1.0,
            projector: None,
        }
    }

    /// Number of pixels of a frame, `d`.
    pub fn input_dim(&self) -> usize {
        self.dim
    }

    /// Number of components, `k`.
    pub fn n_components(&self) -> usize {
        self.explained_variance.len()
    }

    /// The mean frame `μ`.
    pub fn mean(&self) -> &[f32] {
        &self.mean
    }

    /// The components, `k × d` row-major, orthonormal rows, in order of explained variance.
    pub fn components(&self) -> &[f32] {
        &self.components
    }

    /// Variance of the data along each component, descending.
    pub fn explained_variance(&self) -> &[f64] {
        &self.explained_variance
    }

    /// Projects one frame: `C (x − μ)` (`C (B x − μ)` with a blur).
    pub fn transform(&self, frame: &[f32]) -> Vec<f32> {
        self.transform_batch(frame)
    }

    /// Projects `n` frames (`n × d` row-major) to `n × k`.
    pub fn transform_batch(&self, frames: &[f32]) -> Vec<f32> {
        let (d, k) = (self.dim, self.n_components());
        assert_eq!(frames.len() % d, 0, "pca: frames of {d} pixels expected");
        let n = frames.len() / d;
        let mut out = vec![0.0f32; n * k];
        sgemm_f32(
            false,
            true,
            (n, d, k),
            1.0,
            frames,
            self.projector.as_deref().unwrap_or(&self.components),
            0.0,
            &mut out,
        );
        for row in out.chunks_exact_mut(k) {
            row.iter_mut()
                .zip(&self.mean_projected)
                .for_each(|(y, m)| *y -= m);
        }
        out
    }

    /// Maps `n` points (`n × k`) back to `n × d` frames.
    pub fn inverse_batch(&self, y: &[f32]) -> Vec<f32> {
        let (d, k) = (self.dim, self.n_components());
        assert_eq!(y.len() % k, 0, "pca: points of {k} components expected");
        let n = y.len() / k;
        let mut out: Vec<f32> = self.mean.repeat(n);
        sgemm_f32(
            false,
            false,
            (n, k, d),
            1.0,
            y,
            &self.components,
            1.0,
            &mut out,
        );
        out
    }
}

/// The side of a square frame of `d` pixels, which a blur needs.
fn square_side(d: usize) -> Result<usize> {
    let side = (d as f64).sqrt().round() as usize;
    if side * side != d {
        return Err(Error::invalid(format!(
            "pca: a blur needs square frames, and {d} pixels are not a square"
        )));
    }
    Ok(side)
}

/// The sum over pixels of the variance of `frames` and `extra` together (`d` pixels a frame).
fn total_variance(frames: &[f32], extra: &[f32], d: usize) -> f64 {
    let n = (frames.len() + extra.len()) / d;
    if n < 2 {
        return 0.0;
    }
    let rows = || frames.chunks_exact(d).chain(extra.chunks_exact(d));
    let mut mean = vec![0.0f64; d];
    rows().for_each(|r| {
        mean.iter_mut()
            .zip(r)
            .for_each(|(m, &v)| *m += f64::from(v))
    });
    mean.iter_mut().for_each(|m| *m /= n as f64);
    let squares: f64 = rows()
        .map(|r| {
            r.iter()
                .zip(&mean)
                .map(|(&v, m)| (f64::from(v) - m).powi(2))
                .sum::<f64>()
        })
        .sum();
    squares / (n - 1) as f64
}

/// Rejects a blur that is negative or not finite.
fn check_blur(blur: f32) -> Result<()> {
    if !blur.is_finite() || blur < 0.0 {
        return Err(Error::invalid(format!(
            "frame_blur must be 0 or more pixels, got {blur}"
        )));
    }
    Ok(())
}

/// A Gaussian blur of `side × side` frames: each frame `F` becomes `K F Kᵀ`, with `K` the
/// `side × side` matrix of the kernel (cut at 3σ, summing to 1, pixels beyond the border
/// taken as 0). `K` is symmetric and not renormalised at the border, so the operator on
/// frames is a symmetric matrix, which [`Pca::with_blur`] relies on; as two small products it
/// costs `4 side³` operations a frame, whatever σ.
pub struct GaussianBlur {
    side: usize,
    kernel: Vec<f64>,
}

impl GaussianBlur {
    /// The blur of `sigma` pixels (more than 0) for frames of `side × side`.
    pub fn new(side: usize, sigma: f32) -> Self {
        let sigma = f64::from(sigma);
        let radius = (3.0 * sigma).ceil();
        let total: f64 = (-(radius as i64)..=radius as i64)
            .map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp())
            .sum();
        let kernel = (0..side * side)
            .map(|at| {
                let offset = (at / side) as f64 - (at % side) as f64;
                if offset.abs() <= radius {
                    (-0.5 * (offset / sigma).powi(2)).exp() / total
                } else {
                    0.0
                }
            })
            .collect();
        GaussianBlur { side, kernel }
    }

    /// The blurred `frame` (`side × side`, row-major).
    pub fn apply(&self, frame: &[f32]) -> Vec<f32> {
        let n = self.side;
        let k = |i: usize, j: usize| self.kernel[i * n + j];
        // Rows first (F Kᵀ), then columns (K ·).
        let mut rows = vec![0.0f64; n * n];
        for r in 0..n {
            for c in 0..n {
                rows[r * n + c] = (0..n).map(|j| f64::from(frame[r * n + j]) * k(c, j)).sum();
            }
        }
        let mut out = vec![0.0f32; n * n];
        for r in 0..n {
            for c in 0..n {
                out[r * n + c] = (0..n).map(|i| k(r, i) * rows[i * n + c]).sum::<f64>() as f32;
            }
        }
        out
    }
}

/// `XᵀX` of the centred `n × d` data, as the sum of the products of its two halves of rows,
/// computed on two threads (the larger share of a fit, with the eigendecomposition, of 5 050
/// frames). The halves are fixed by `n`, so the sum is the same on any machine load.
fn covariance_sum(centred: &Mat<f32>) -> Mat<f32> {
    let half = centred.nrows() / 2;
    let (top, bottom) = (
        centred.subrows(0, half),
        centred.subrows(half, centred.nrows() - half),
    );
    let (a, b) = rayon::join(|| top.transpose() * top, || bottom.transpose() * bottom);
    a + b
}

/// The eigenvectors of the `k` largest eigenvalues of a symmetric matrix, as rows of a
/// row-major `k × size` vector, and those eigenvalues, descending.
fn top_eigenvectors(symmetric: &Mat<f32>, k: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let size = symmetric.nrows();
    let Ok(eigen) = symmetric.self_adjoint_eigen(Side::Lower) else {
        // The f32 iteration can fail to converge (the 2 304 × 2 304 covariance of two-link
        // frames did); f64 then decides, on the same matrix, so a fit stays a function of the
        // data.
        let wide = Mat::<f64>::from_fn(size, size, |i, j| symmetric[(i, j)] as f64);
        return top_eigenvectors_f64(&wide, k);
    };
    let (vectors, values) = (eigen.U(), eigen.S().column_vector());
    Ok(leading(
        size,
        k,
        |i, col| vectors[(i, col)] as f64,
        |c| values[c] as f64,
    ))
}

/// [`top_eigenvectors`] in f64.
fn top_eigenvectors_f64(symmetric: &Mat<f64>, k: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let eigen = symmetric
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| Error::invalid(format!("pca: eigendecomposition failed: {e:?}")))?;
    let (vectors, values) = (eigen.U(), eigen.S().column_vector());
    Ok(leading(
        symmetric.nrows(),
        k,
        |i, col| vectors[(i, col)],
        |c| values[c],
    ))
}

/// The `k` eigenvectors of largest eigenvalue, as rows of a row-major `k × size` vector, and
/// those eigenvalues, descending, from a decomposition of `size` pairs that faer sorts
/// ascending (so they are taken from the end). `vector(i, col)` is entry `i` of eigenvector
/// `col`, `value(col)` its eigenvalue.
fn leading(
    size: usize,
    k: usize,
    vector: impl Fn(usize, usize) -> f64,
    value: impl Fn(usize) -> f64,
) -> (Vec<f64>, Vec<f64>) {
    let order: Vec<usize> = (0..k).map(|c| size - 1 - c).collect();
    let mut rows = vec![0.0f64; k * size];
    for (c, &col) in order.iter().enumerate() {
        for i in 0..size {
            rows[c * size + i] = vector(i, col);
        }
    }
    (rows, order.iter().map(|&col| value(col)).collect())
}

/// The right singular vectors `v_c = Xᵀu_c / ‖Xᵀu_c‖` of the centred `n × d` data `X` from its
/// left ones `u_c` (rows of the row-major `k × n` `left`), as rows of a `k × d` vector.
///
/// Each `v_c` is summed over the frames in order, as a plain triple loop would (so the result
/// is the same to the last bit), but eight components share one pass over `X` stored by rows:
/// with 512 components of 2 304-pixel frames, one pass per component streamed the whole matrix
/// from memory 512 times and took longer than the eigendecomposition.
fn right_singular_vectors(centred: &Mat<f32>, left: &[f64], k: usize) -> Vec<f64> {
    const BLOCK: usize = 8;
    let (n, d) = (centred.nrows(), centred.ncols());
    let mut rows = vec![0.0f64; n * d];
    for (i, row) in rows.chunks_exact_mut(d).enumerate() {
        row.iter_mut()
            .enumerate()
            .for_each(|(j, x)| *x = centred[(i, j)] as f64);
    }
    let mut right = vec![0.0f64; k * d];
    for (block, vs) in right.chunks_mut(BLOCK * d).enumerate() {
        let first = block * BLOCK;
        for (i, row) in rows.chunks_exact(d).enumerate() {
            for (offset, v) in vs.chunks_exact_mut(d).enumerate() {
                let ui = left[(first + offset) * n + i];
                v.iter_mut().zip(row).for_each(|(vj, &x)| *vj += x * ui);
            }
        }
    }
    for v in right.chunks_exact_mut(d) {
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 0.0 {
            v.iter_mut().for_each(|x| *x /= norm);
        }
    }
    right
}

/// Makes the rows of the row-major `k × d` `components` orthonormal, in order (modified
/// Gram–Schmidt in f64): each row loses its parts along the rows before it and is scaled to
/// unit length.
///
/// The f32 eigenvectors are orthonormal only to about 1e-7 of the largest eigenvalue: the
/// leading components, which carry the frames, are unchanged to that precision, but
/// components of tiny variance can come out far from orthogonal (1e-3 in the property tests),
/// and an unorthogonal basis no longer reconstructs better with more components. A row that
/// vanishes (a component inside the span of those before it) is left at zero.
fn orthonormalize(components: &mut [f64], d: usize) {
    for i in 0..components.len() / d {
        let (before, rest) = components.split_at_mut(i * d);
        let row = &mut rest[..d];
        for previous in before.chunks_exact(d) {
            let along = dot(row, previous);
            row.iter_mut()
                .zip(previous)
                .for_each(|(a, b)| *a -= along * b);
        }
        let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 0.0 {
            row.iter_mut().for_each(|x| *x /= norm);
        }
    }
}

/// `Σ a_i b_i` over four interleaved partial sums, which the compiler keeps in one vector
/// register (with one running sum every addition waits for the one before).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut partial = [0.0f64; 4];
    let (a_chunks, b_chunks) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = a_chunks
        .remainder()
        .iter()
        .zip(b_chunks.remainder())
        .map(|(a, b)| a * b)
        .sum();
    for (a, b) in a_chunks.zip(b_chunks) {
        for lane in 0..4 {
            partial[lane] += a[lane] * b[lane];
        }
    }
    (partial[0] + partial[2]) + (partial[1] + partial[3]) + tail
}

/// Flips `v` so that its entry of largest magnitude is positive.
fn fix_sign(v: &mut [f64]) {
    let largest = v.iter().copied().fold(
        0.0f64,
        |best, x| if x.abs() > best.abs() { x } else { best },
    );
    if largest < 0.0 {
        v.iter_mut().for_each(|x| *x = -*x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(n: usize, side: usize) -> Vec<f32> {
        // A bright pixel moving along the diagonal, over a faint gradient.
        (0..n)
            .flat_map(|i| {
                (0..side * side).map(move |p| {
                    let (r, c) = (p / side, p % side);
                    let spot = if r == (i * 3) % side && c == (i * 5) % side {
                        1.0
                    } else {
                        0.0
                    };
                    spot + 0.01 * (r + c) as f32
                })
            })
            .collect()
    }

    #[test]
    fn the_blur_is_a_symmetric_operator_that_keeps_the_total_inside() {
        let side = 12;
        let x = frames(1, side);
        let y: Vec<f32> = frames(7, side)[6 * side * side..].to_vec();
        let blur = GaussianBlur::new(side, 1.5);
        let (bx, by) = (blur.apply(&x), blur.apply(&y));
        let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f32>();
        assert!((dot(&bx, &y) - dot(&x, &by)).abs() < 1e-5);
        // A spot far from the border keeps its mass, spread over its neighbours.
        let mut spot = vec![0.0f32; side * side];
        spot[6 * side + 6] = 1.0;
        let blurred = GaussianBlur::new(side, 1.0).apply(&spot);
        assert!((blurred.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!(blurred[6 * side + 7] > 0.5 * blurred[6 * side + 6]);
    }

    #[test]
    fn a_blurred_fit_projects_raw_frames_as_their_blurred_selves() {
        let (side, n, k) = (10, 30, 5);
        let d = side * side;
        let data = frames(n, side);
        let pca = Pca::fit_blurred(&data, &[], d, k, 2.0).unwrap();
        let gain = pca.blur_gain();
        let blurred: Vec<f32> = data
            .chunks_exact(d)
            .flat_map(|f| GaussianBlur::new(side, 2.0).apply(f))
            .map(|v| v * gain)
            .collect();
        // The scale of the raw frames is kept: the blurred frames, scaled, vary as much.
        assert!(
            gain > 1.0,
            "a blur lowers the variance, so the gain raises it: {gain}"
        );
        let ratio = total_variance(&blurred, &[], d) / total_variance(&data, &[], d);
        assert!((ratio - 1.0).abs() < 1e-4, "{ratio}");
        let plain = Pca::fit(&blurred, d, k).unwrap();
        let (a, b) = (pca.transform_batch(&data), plain.transform_batch(&blurred));
        assert!(a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-4));
        assert_eq!(pca.blur(), 2.0);
        // Stored parts and the blur give the same projection back (a checkpoint).
        let restored = Pca::from_parts(
            d,
            pca.mean().to_vec(),
            pca.components().to_vec(),
            pca.explained_variance().to_vec(),
        )
        .with_blur(2.0, gain)
        .unwrap();
        assert_eq!(restored.transform_batch(&data), a);
    }

    #[test]
    fn no_blur_is_the_plain_fit_and_bad_blurs_are_refused() {
        let data = frames(20, 8);
        assert_eq!(
            Pca::fit_blurred(&data, &[], 64, 4, 0.0).unwrap(),
            Pca::fit(&data, 64, 4).unwrap()
        );
        let negative = Pca::fit_blurred(&data, &[], 64, 4, -1.0).unwrap_err();
        assert!(negative.to_string().contains("frame_blur"), "{negative}");
        let not_square = Pca::fit_blurred(&data[..20 * 32], &[], 32, 4, 1.0).unwrap_err();
        assert!(not_square.to_string().contains("square"), "{not_square}");
    }
}
