//! Camera images into the learner's frames (design §2.4's format): a system that films itself
//! — a Gymnasium environment's `render()`, a rig's camera — hands over images of any size, in
//! gray or colour, and the learner reads `side × side` gray values in `[0, 1]`.
//!
//! Colour becomes gray by its luma (ITU-R BT.601: `0.299 R + 0.587 G + 0.114 B`, as PIL's
//! `"L"` mode), and the image is resized by area averaging: each output pixel is the mean of
//! the input area it covers, partial pixels weighted by the part covered. Averaging keeps a
//! thin rod visible at any reduction, where sampling every n-th pixel would lose it between
//! the samples, and it makes a frame a smooth function of the pose, which PCA relies on
//! (§2.4). Each axis is scaled on its own, so a non-square image is squeezed, not cropped:
//! the learner needs consistent frames, not true proportions. Enlarging repeats pixels.

use crate::{Error, Result};

/// The pixel values of a camera image, row-major, channels last.
#[derive(Debug, Clone, Copy)]
pub enum Pixels<'a> {
    /// 8-bit values, 0 = black, 255 = white (what `render()` returns).
    U8(&'a [u8]),
    /// Values in `[0, 1]`.
    F32(&'a [f32]),
}

impl Pixels<'_> {
    fn len(&self) -> usize {
        match self {
            Pixels::U8(v) => v.len(),
            Pixels::F32(v) => v.len(),
        }
    }
}

/// A camera image: `height × width` pixels of `channels` values each (1 gray, 3 RGB, or 4
/// RGBA, whose alpha is ignored).
#[derive(Debug, Clone, Copy)]
pub struct CameraImage<'a> {
    pub height: usize,
    pub width: usize,
    pub channels: usize,
    pub pixels: Pixels<'a>,
}

impl CameraImage<'_> {
    /// Rejects an image whose sizes and values do not agree.
    fn validate(&self) -> Result<()> {
        if self.height == 0 || self.width == 0 {
            return Err(Error::invalid(format!(
                "an image needs at least one pixel, got {}×{}",
                self.height, self.width
            )));
        }
        if ![1, 3, 4].contains(&self.channels) {
            return Err(Error::invalid(format!(
                "an image has 1 (gray), 3 (RGB) or 4 (RGBA) channels, got {}",
                self.channels
            )));
        }
        let expected = self.height * self.width * self.channels;
        if self.pixels.len() != expected {
            return Err(Error::invalid(format!(
                "a {}×{}×{} image has {expected} values, got {}",
                self.height,
                self.width,
                self.channels,
                self.pixels.len()
            )));
        }
        Ok(())
    }
}

/// The learner's frame of `image`: its luma, area-averaged to `side × side`, row-major, row 0
/// at the top, values in `[0, 1]`. Float pixels outside `[0, 1]` (or not finite) are an
/// error that names the first of them: an image in 0…255 must come as 8-bit values.
pub fn frame_from_image(image: &CameraImage<'_>, side: usize) -> Result<Vec<f32>> {
    image.validate()?;
    if side == 0 {
        return Err(Error::invalid(
            "a frame's side must be at least 1 pixel, got 0",
        ));
    }
    let gray = luma(image)?;
    let columns = area_weights(image.width, side);
    let rows = area_weights(image.height, side);
    // Columns first: each input row becomes `side` values, then rows are averaged.
    let mut narrow = vec![0.0f64; image.height * side];
    for (r, row) in gray.chunks_exact(image.width).enumerate() {
        for (out, weights) in narrow[r * side..(r + 1) * side].iter_mut().zip(&columns) {
            *out = weights.iter().map(|&(j, w)| w * f64::from(row[j])).sum();
        }
    }
    let mut frame = Vec::with_capacity(side * side);
    for weights in &rows {
        for c in 0..side {
            let v: f64 = weights.iter().map(|&(r, w)| w * narrow[r * side + c]).sum();
            frame.push(v.clamp(0.0, 1.0) as f32);
        }
    }
    Ok(frame)
}

/// Gray values in `[0, 1]` of each pixel of `image`, row-major.
fn luma(image: &CameraImage<'_>) -> Result<Vec<f32>> {
    const WEIGHTS: [f32; 3] = [0.299, 0.587, 0.114];
    let c = image.channels;
    let gray = |px: &mut dyn Iterator<Item = f32>| -> f32 {
        if c == 1 {
            px.next().unwrap_or(0.0)
        } else {
            px.zip(WEIGHTS).map(|(v, w)| v * w).sum()
        }
    };
    match image.pixels {
        Pixels::U8(values) => Ok(values
            .chunks_exact(c)
            .map(|px| gray(&mut px.iter().map(|&v| f32::from(v) / 255.0)))
            .collect()),
        Pixels::F32(values) => {
            if let Some((i, bad)) = values
                .iter()
                .enumerate()
                .find(|(_, v)| !(0.0..=1.0).contains(*v))
            {
                return Err(Error::invalid(format!(
                    "image value {bad} at pixel {} is outside [0, 1]: pass 8-bit images as \
                     uint8, float images scaled to [0, 1]",
                    i / c
                )));
            }
            Ok(values
                .chunks_exact(c)
                .map(|px| gray(&mut px.iter().copied()))
                .collect())
        }
    }
}

/// For each of `m` output pixels along an axis of `n` input pixels, the input pixels it covers
/// and their weights (the part of each it covers over the output's extent; they sum to 1).
fn area_weights(n: usize, m: usize) -> Vec<Vec<(usize, f64)>> {
    let scale = n as f64 / m as f64;
    (0..m)
        .map(|i| {
            let (lo, hi) = (i as f64 * scale, (i + 1) as f64 * scale);
            let first = lo.floor() as usize;
            let last = (hi.ceil() as usize).min(n);
            let covered: Vec<(usize, f64)> = (first..last)
                .map(|j| (j, (hi.min(j as f64 + 1.0) - lo.max(j as f64)).max(0.0)))
                .filter(|&(_, w)| w > 0.0)
                .collect();
            let total: f64 = covered.iter().map(|&(_, w)| w).sum();
            covered.into_iter().map(|(j, w)| (j, w / total)).collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gray(height: usize, width: usize, values: &[f32]) -> CameraImage<'_> {
        CameraImage {
            height,
            width,
            channels: 1,
            pixels: Pixels::F32(values),
        }
    }

    #[test]
    fn area_averaging_weighs_partly_covered_pixels() {
        // 5 → 2: each output covers 2.5 inputs, the middle one shared half and half.
        let v = [1.0, 1.0, 0.5, 0.0, 0.0];
        let column: Vec<f32> = v.to_vec();
        let frame = frame_from_image(&gray(5, 1, &column), 1).unwrap();
        assert!((frame[0] - 0.5).abs() < 1e-6, "{frame:?}");
        let w = area_weights(5, 2);
        assert_eq!(w[0], vec![(0, 0.4), (1, 0.4), (2, 0.2)]);
        assert_eq!(w[1], vec![(2, 0.2), (3, 0.4), (4, 0.4)]);
    }

    #[test]
    fn a_frame_is_the_mean_of_the_area_it_covers() {
        // 4×4 with a bright top-left quadrant → 2×2.
        let mut values = vec![0.0f32; 16];
        for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            values[r * 4 + c] = 1.0;
        }
        values[2 * 4 + 3] = 0.8;
        let frame = frame_from_image(&gray(4, 4, &values), 2).unwrap();
        assert_eq!(frame, vec![1.0, 0.0, 0.0, 0.2]);
    }

    #[test]
    fn colour_becomes_its_luma() {
        let rgb: Vec<u8> = vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255];
        let image = CameraImage {
            height: 2,
            width: 2,
            channels: 3,
            pixels: Pixels::U8(&rgb),
        };
        let frame = frame_from_image(&image, 2).unwrap();
        for (got, want) in frame.iter().zip([0.299, 0.587, 0.114, 1.0]) {
            assert!((got - want).abs() < 1e-6, "{frame:?}");
        }
    }

    #[test]
    fn enlarging_repeats_pixels_and_the_same_side_changes_nothing() {
        let values = [0.1, 0.9];
        assert_eq!(
            frame_from_image(&gray(1, 2, &values), 4).unwrap()[..4],
            [0.1, 0.1, 0.9, 0.9]
        );
        let square: Vec<f32> = (0..9).map(|i| i as f32 / 8.0).collect();
        assert_eq!(frame_from_image(&gray(3, 3, &square), 3).unwrap(), square);
    }

    #[test]
    fn bad_images_are_refused_with_what_is_wrong() {
        let values = [0.0f32; 6];
        let message = |image: CameraImage<'_>| frame_from_image(&image, 2).unwrap_err().to_string();
        assert!(message(gray(2, 2, &values)).contains("a 2×2×1 image has 4 values, got 6"));
        let two = CameraImage {
            channels: 2,
            ..gray(1, 3, &values)
        };
        assert!(message(two).contains("1 (gray), 3 (RGB) or 4 (RGBA) channels, got 2"));
        let bright = [0.0, 255.0];
        assert!(message(gray(1, 2, &bright)).contains("outside [0, 1]"));
        let nan = [f32::NAN, 0.0];
        assert!(message(gray(1, 2, &nan)).contains("NaN"));
    }
}
