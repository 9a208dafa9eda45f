//! The learned feature space along a full turn of a link (paper Fig. 4): encodings of frames
//! rendered at angles 0…360°, and how often their curve winds around its centre.

use super::Ddm;
use crate::env::{EnvConfig, Renderer};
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
/// link at 0 ("down").
pub fn latent_sweep(ddm: &Ddm, env: &EnvConfig, link: usize, n: usize) -> Result<LatentSweep> {
    if link >= env.links {
        return Err(Error::invalid(format!(
            "link {link} does not exist: the system has {} link(s)",
            env.links
        )));
    }
    if env.image_side != ddm.image_side() {
        return Err(Error::invalid(format!(
            "the model reads {0}×{0} frames, the environment renders {1}×{1}",
            ddm.image_side(),
            env.image_side
        )));
    }
    let renderer = Renderer::new(env);
    let angles_deg: Vec<f64> = (0..n).map(|i| 360.0 * i as f64 / n as f64).collect();
    let frames: Vec<f32> = angles_deg
        .iter()
        .flat_map(|&a| {
            let mut absolute = vec![0.0; env.links];
            absolute[link] = a.to_radians();
            renderer.render(&absolute)
        })
        .collect();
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
