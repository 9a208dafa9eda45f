//! The animation of a greedy test episode: what the camera showed the agent beside what its
//! model predicted for that moment one step earlier.

use std::path::Path;

use super::{write_gif, GifFrame};
use crate::data::Episode;
use crate::ddm::Ddm;
use crate::Result;

/// `test_trial.gif`: each frame the agent saw (left) beside the frame its model predicted one
/// step earlier for that moment (right; the first is the reconstruction of the start frame).
pub(crate) fn write_test_gif(path: &Path, ddm: &Ddm, test: &Episode, dt: f64) -> Result<()> {
    let side = ddm.image_side();
    let frame_len = side * side;
    let frames = &test.frames;
    let n = frames.len() / frame_len;
    let n_u = ddm.n_controls();
    let z = ddm.encode_batch(frames);
    let n_z = ddm.z_dim();
    let gap = 2;
    let width = 2 * side + gap;
    let mut composed = Vec::with_capacity(n);
    for t in 0..n {
        let predicted = if t == 0 {
            ddm.decode(&z[..n_z])
        } else {
            let prev = t.saturating_sub(2);
            let u = &test.controls[(t - 1) * n_u..t * n_u];
            let u_prev = if t >= 2 {
                test.controls[(t - 2) * n_u..(t - 1) * n_u].to_vec()
            } else {
                vec![0.0; n_u]
            };
            let z_next = ddm.predict(
                &z[prev * n_z..(prev + 1) * n_z],
                &z[(t - 1) * n_z..t * n_z],
                &u_prev,
                u,
            );
            ddm.decode(&z_next)
        };
        let seen = &frames[t * frame_len..(t + 1) * frame_len];
        let mut image = vec![0.35f32; width * side];
        for row in 0..side {
            image[row * width..row * width + side]
                .copy_from_slice(&seen[row * side..(row + 1) * side]);
            image[row * width + side + gap..(row + 1) * width]
                .copy_from_slice(&predicted[row * side..(row + 1) * side]);
        }
        composed.push(image);
    }
    let gif_frames: Vec<GifFrame> = composed
        .iter()
        .map(|pixels| GifFrame {
            pixels,
            width,
            height: side,
        })
        .collect();
    write_gif(path, &gif_frames, dt, 4)
}
