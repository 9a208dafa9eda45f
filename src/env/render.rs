//! The camera: a state becomes a small grayscale image (§2).

use super::EnvConfig;

/// Draws links as white antialiased segments on black, pivot at the image centre; a cart-pole
/// side on, its cart a grey block on a dim rail.
///
/// Intensity at a pixel is `clamp(w/2 + 0.5 − d, 0, 1)`, with `d` the distance from the pixel
/// centre to the nearest link segment: a one-pixel linear ramp that keeps frames smooth in the
/// angle, which is what makes neighbouring poses neighbours in PCA space.
#[derive(Debug, Clone)]
pub struct Renderer {
    side: usize,
    link_px: f64,
    line_width: f64,
    cart: Option<CartView>,
}

/// How the camera sees a cart-pole: metres to pixels, and the rail's extent.
#[derive(Debug, Clone)]
struct CartView {
    px_per_m: f64,
    rail_half_length: f64,
}

/// Grey level of the cart: the white pole stays distinct where it crosses the cart.
const CART_LEVEL: f64 = 0.5;
/// Grey level of the rail and its stops (static: PCA's mean takes them out).
const RAIL_LEVEL: f64 = 0.25;
/// The cart's size in metres, drawn as a block centred on the pole's pivot.
const CART_WIDTH_M: f64 = 0.3;
const CART_HEIGHT_M: f64 = 0.15;
/// Room beyond each stop, metres: the cart against a stop is still whole in the frame.
const RAIL_MARGIN_M: f64 = 0.2;

impl Renderer {
    /// A renderer for `config`'s image side and link count; each link is `0.45·side/links`
    /// pixels long so that the arm stays inside the frame in every pose. A cart-pole is drawn
    /// to scale, the rail and a margin beyond its stops spanning the frame's width.
    pub fn new(config: &EnvConfig) -> Self {
        let side = config.image_side as f64;
        let cart = config.cart.as_ref().map(|c| CartView {
            px_per_m: side / (2.0 * (c.rail_half_length + RAIL_MARGIN_M)),
            rail_half_length: c.rail_half_length,
        });
        let link_px = match &cart {
            Some(view) => view.px_per_m * config.length[0],
            None => 0.45 * side / config.links as f64,
        };
        Renderer {
            side: config.image_side,
            link_px,
            line_width: config.line_width,
            cart,
        }
    }

    /// Side of the square image in pixels.
    pub fn side(&self) -> usize {
        self.side
    }

    /// The frame for the given *absolute* link angles (radians, 0 = down, counter-clockwise),
    /// a cart-pole's cart at its mark.
    pub fn render(&self, absolute_angles: &[f64]) -> Vec<f32> {
        self.render_at(absolute_angles, 0.0)
    }

    /// The frame for the given absolute link angles with a cart-pole's cart at `cart_position`
    /// metres from the mark (ignored for an arm on a fixed base).
    pub fn render_at(&self, absolute_angles: &[f64], cart_position: f64) -> Vec<f32> {
        let Some(view) = &self.cart else {
            return render_links(self.side, self.link_px, self.line_width, absolute_angles);
        };
        let centre = self.side as f64 / 2.0;
        let pivot = (centre + view.px_per_m * cart_position, centre);
        let mut frame = vec![0.0f32; self.side * self.side];
        draw_rail(&mut frame, self.side, view);
        draw_block(
            &mut frame,
            self.side,
            pivot,
            (
                view.px_per_m * CART_WIDTH_M / 2.0,
                view.px_per_m * CART_HEIGHT_M / 2.0,
            ),
            CART_LEVEL,
        );
        draw_chain(
            &mut frame,
            self.side,
            pivot,
            self.link_px,
            self.line_width,
            absolute_angles,
        );
        frame
    }
}

/// The rail, a one-pixel line at the pivot's height between the stops, with a tick at each.
fn draw_rail(frame: &mut [f32], side: usize, view: &CartView) {
    let centre = side as f64 / 2.0;
    let end_px = view.px_per_m * view.rail_half_length;
    let half_length = (end_px, 0.5);
    draw_block(frame, side, (centre, centre), half_length, RAIL_LEVEL);
    let tick = (0.5, view.px_per_m * CART_HEIGHT_M);
    for x in [centre - end_px, centre + end_px] {
        draw_block(frame, side, (x, centre), tick, RAIL_LEVEL);
    }
}

/// An axis-aligned block of `level`, centred at `centre` with half sizes `half` (pixels), its
/// edges antialiased by the same one-pixel ramp as the links; kept where brighter.
fn draw_block(frame: &mut [f32], side: usize, centre: (f64, f64), half: (f64, f64), level: f64) {
    for row in 0..side {
        let cover_y = (half.1 + 0.5 - (row as f64 + 0.5 - centre.1).abs()).clamp(0.0, 1.0);
        if cover_y == 0.0 {
            continue;
        }
        for col in 0..side {
            let cover_x = (half.0 + 0.5 - (col as f64 + 0.5 - centre.0).abs()).clamp(0.0, 1.0);
            let value = (level * cover_x * cover_y) as f32;
            let pixel = &mut frame[row * side + col];
            *pixel = pixel.max(value);
        }
    }
}

/// Renders a chain of equal links of `link_px` pixels into a `side × side` row-major image.
pub(crate) fn render_links(
    side: usize,
    link_px: f64,
    line_width: f64,
    absolute_angles: &[f64],
) -> Vec<f32> {
    let centre = side as f64 / 2.0;
    let mut frame = vec![0.0f32; side * side];
    draw_chain(
        &mut frame,
        side,
        (centre, centre),
        link_px,
        line_width,
        absolute_angles,
    );
    frame
}

/// Draws a chain of equal links from `pivot` into `frame`, kept where brighter.
fn draw_chain(
    frame: &mut [f32],
    side: usize,
    pivot: (f64, f64),
    link_px: f64,
    line_width: f64,
    absolute_angles: &[f64],
) {
    let mut segments = Vec::with_capacity(absolute_angles.len());
    let mut start = pivot;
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
    for row in 0..side {
        for col in 0..side {
            let p = (col as f64 + 0.5, row as f64 + 0.5);
            let d = segments
                .iter()
                .map(|&(a, b)| distance_to_segment(p, a, b))
                .fold(f64::INFINITY, f64::min);
            let value = (half_width + 0.5 - d).clamp(0.0, 1.0) as f32;
            let pixel = &mut frame[row * side + col];
            *pixel = pixel.max(value);
        }
    }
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
