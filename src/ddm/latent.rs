//! The learned feature space along a full turn of a link (paper Fig. 4): encodings of frames
//! rendered at angles 0…360°, and how often their curve winds around its centre.

use super::Ddm;
use crate::env::Env;
use crate::{Error, Result};

/// Features of frames rendered at evenly spaced angles of one link.
#[derive(Debug, Clone, PartialEq)]
pub struct LatentSweep {
    /// Which link turned (0-based); the other link, if any, hangs down.
    pub link: usize,
    /// The link's absolute angle of each frame, degrees in `[0, 360)`.
    pub angles_deg: Vec<f64>,
    /// `z` of each frame.
    pub z: Vec<Vec<f32>>,
}

/// Encodes `n` frames of `env` with link `link` at absolute angles `360°·i/n` and every other
/// link at 0 ("down"). Needs a system that can draw a given pose ([`Env::render_pose`]).
pub fn latent_sweep(ddm: &Ddm, env: &dyn Env, link: usize, n: usize) -> Result<LatentSweep> {
    let links = env.n_links();
    if link >= links {
        return Err(Error::invalid(format!(
            "link {link} does not exist: the system has {links} link(s)"
        )));
    }
    if env.image_side() != ddm.image_side() {
        return Err(Error::invalid(format!(
            "the model reads {0}×{0} frames, the environment renders {1}×{1}",
            ddm.image_side(),
            env.image_side()
        )));
    }
    let angles_deg: Vec<f64> = (0..n).map(|i| 360.0 * i as f64 / n as f64).collect();
    let mut frames: Vec<f32> = Vec::with_capacity(n * env.image_side().pow(2));
    for &a in &angles_deg {
        let mut absolute = vec![0.0; links];
        absolute[link] = a.to_radians();
        let frame = env.render_pose(&absolute).ok_or_else(|| {
            Error::Unsupported(format!(
                "system '{}' cannot draw a given pose",
                env.spec().name
            ))
        })?;
        frames.extend(frame);
    }
    let z = ddm
        .encode_batch(&frames)
        .chunks_exact(ddm.z_dim())
        .map(<[f32]>::to_vec)
        .collect();
    Ok(LatentSweep {
        link,
        angles_deg,
        z,
    })
}

/// The points `z` in a plane: as they are for two-dimensional features; for more, projected
/// on their two directions of largest spread (the principal plane about their mean), so that a
/// loop in four dimensions is not drawn, or its winding counted, with crossings that only the
/// choice of two coordinates made. The directions' signs are arbitrary, and with them the
/// sign of a winding number.
pub fn principal_plane(z: &[Vec<f32>]) -> Vec<Vec<f32>> {
    let dim = z.first().map_or(0, Vec::len);
    if dim <= 2 || z.len() < 2 {
        return z.to_vec();
    }
    let n = z.len() as f64;
    let mean: Vec<f64> = (0..dim)
        .map(|j| z.iter().map(|v| v[j] as f64).sum::<f64>() / n)
        .collect();
    let covariance = faer::Mat::<f64>::from_fn(dim, dim, |a, b| {
        z.iter()
            .map(|v| (v[a] as f64 - mean[a]) * (v[b] as f64 - mean[b]))
            .sum::<f64>()
            / n
    });
    let Ok(eigen) = covariance.self_adjoint_eigen(faer::Side::Lower) else {
        return z.iter().map(|v| v[..2].to_vec()).collect();
    };
    // Eigenvalues ascend: the last two eigenvectors span the principal plane.
    let u = eigen.U();
    let project = |v: &[f32], column: usize| -> f32 {
        (0..dim)
            .map(|j| (v[j] as f64 - mean[j]) * u[(j, column)])
            .sum::<f64>() as f32
    };
    z.iter()
        .map(|v| vec![project(v, dim - 1), project(v, dim - 2)])
        .collect()
}

/// Signed number of turns the closed polygon `points` (first two coordinates) makes around its
/// centroid: ±1 for a curve that represents an angle the way Fig. 4 shows, 0 for one that folds
/// back. Each step's turn is wrapped to `(−π, π]`, so the points must be dense along the curve.
pub fn winding_number(points: &[Vec<f32>]) -> f64 {
    let n = points.len();
    if n < 3 || points.iter().any(|p| p.len() < 2) {
        return 0.0;
    }
    let cx = points.iter().map(|p| p[0] as f64).sum::<f64>() / n as f64;
    let cy = points.iter().map(|p| p[1] as f64).sum::<f64>() / n as f64;
    let angle = |p: &Vec<f32>| (p[1] as f64 - cy).atan2(p[0] as f64 - cx);
    let total: f64 = (0..n)
        .map(|i| {
            let d = angle(&points[(i + 1) % n]) - angle(&points[i]);
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        })
        .sum();
    total / std::f64::consts::TAU
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A circle of radius 3 in the plane of two orthonormal directions of R⁴, off-centre, with
    /// a small wobble along a third direction.
    fn tilted_circle(turns: f64, n: usize) -> Vec<Vec<f32>> {
        let a = [0.5, 0.5, 0.5, 0.5];
        let b = [0.5, -0.5, 0.5, -0.5];
        let c = [0.5, 0.5, -0.5, -0.5];
        (0..n)
            .map(|i| {
                let t = std::f64::consts::TAU * turns * i as f64 / n as f64;
                (0..4)
                    .map(|j| {
                        (1.0 + 3.0 * t.cos() * a[j]
                            + 3.0 * t.sin() * b[j]
                            + 0.2 * (3.0 * t).sin() * c[j]) as f32
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_circle_in_four_dimensions_winds_once_in_its_principal_plane() {
        let z = tilted_circle(1.0, 72);
        let plane = principal_plane(&z);
        assert!(plane.iter().all(|p| p.len() == 2));
        // Distances from the centre are kept: the circle's radius, up to the wobble.
        for p in &plane {
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!((r - 3.0).abs() < 0.15, "radius {r}");
        }
        assert!((winding_number(&plane).abs() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn two_dimensional_features_are_left_as_they_are() {
        let z = vec![vec![1.0, 2.0], vec![3.0, -1.0], vec![0.5, 0.5]];
        assert_eq!(principal_plane(&z), z);
    }
}
