//! The camera: a state becomes a small grayscale image (§2).

use super::EnvConfig;

/// Draws links as white antialiased segments on black, pivot at the image centre.
///
/// Intensity at a pixel is `clamp(w/2 + 0.5 − d, 0, 1)`, with `d` the distance from the pixel
/// centre to the nearest link segment: a one-pixel linear ramp that keeps frames smooth in the
/// angle, which is what makes neighbouring poses neighbours in PCA space.
#[derive(Debug, Clone)]
pub struct Renderer {
    side: usize,
    link_px: f64,
    line_width: f64,
}

impl Renderer {
    /// A renderer for `config`'s image side and link count; each link is `0.45·side/links`
    /// pixels long so that the arm stays inside the frame in every pose.
    pub fn new(config: &EnvConfig) -> Self {
        Renderer {
            side: config.image_side,
            link_px: 0.45 * config.image_side as f64 / config.links as f64,
            line_width: config.line_width,
        }
    }

    /// Side of the square image in pixels.
    pub fn side(&self) -> usize {
        self.side
    }

    /// The frame for the given *absolute* link angles (radians, 0 = down, counter-clockwise).
    pub fn render(&self, absolute_angles: &[f64]) -> Vec<f32> {
        render_links(self.side, self.link_px, self.line_width, absolute_angles)
    }
}

/// Renders a chain of equal links of `link_px` pixels into a `side × side` row-major image.
pub fn render_links(
    side: usize,
    link_px: f64,
    line_width: f64,
    absolute_angles: &[f64],
) -> Vec<f32> {
    let centre = side as f64 / 2.0;
    let mut segments = Vec::with_capacity(absolute_angles.len());
    let mut start = (centre, centre);
    for &angle in absolute_angles {
        // Image x grows to the right, y downwards: "down" is +y, 90° points right.
        let end = (
            start.0 + link_px * angle.sin(),
            start.1 + link_px * angle.cos(),
        );
        segments.push((start, end));
        start = end;
    }
    let half_width = line_width / 2.0;
    let mut frame = vec![0.0f32; side * side];
    for row in 0..side {
        for col in 0..side {
            let p = (col as f64 + 0.5, row as f64 + 0.5);
            let d = segments
                .iter()
                .map(|&(a, b)| distance_to_segment(p, a, b))
                .fold(f64::INFINITY, f64::min);
            frame[row * side + col] = (half_width + 0.5 - d).clamp(0.0, 1.0) as f32;
        }
    }
    frame
}

fn distance_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (cx, cy) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
    (cx * cx + cy * cy).sqrt()
}
