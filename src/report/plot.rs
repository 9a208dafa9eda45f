//! Figure plumbing shared by every plot: the bundled font, an RGB canvas that `plotters` draws
//! into, PNG output, and a cyclic colour map for angles.
//!
//! `plotters` is built without its system-font and image features (no fontconfig, no image
//! crate; design §9), so the font is the bundled DejaVu Sans registered with its `ab_glyph`
//! support, and the PNG is written here with the `png` crate.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::{Error, Result};

/// The bundled font (assets/DejaVuSans.ttf, see assets/DejaVuSans.LICENSE).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The family name figures use for text.
pub(crate) const FONT_FAMILY: &str = "sans-serif";

/// Colours for curves told apart by colour alone (seeds, a study's settings): distinct hues,
/// readable on white; they repeat after ten.
pub(crate) const CATEGORY_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

/// Registers the bundled font under [`FONT_FAMILY`] (once per process). Failure would mean a
/// broken bundled file, which the tests would catch; it is reported, not panicked on.
pub(crate) fn ensure_font() -> Result<()> {
    static REGISTER: Once = Once::new();
    let mut result = Ok(());
    REGISTER.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            if register_font(FONT_FAMILY, style, FONT).is_err() {
                result = Err(Error::invalid("the bundled font could not be read"));
            }
        }
    });
    result
}

/// A white RGB canvas of `width × height` pixels, 3 bytes per pixel.
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// A white canvas.
    pub fn new(width: u32, height: u32) -> Self {
        Canvas {
            width,
            height,
            rgb: vec![255; (width * height * 3) as usize],
        }
    }

    /// A `plotters` backend drawing into this canvas.
    pub(crate) fn backend(&mut self) -> BitMapBackend<'_> {
        BitMapBackend::with_buffer(&mut self.rgb, (self.width, self.height))
    }

    /// Pastes a grayscale image (values in `[0, 1]`) enlarged `scale` times with its top-left
    /// corner at `(x, y)`.
    pub(crate) fn paste_gray(
        &mut self,
        pixels: &[f32],
        side: usize,
        scale: usize,
        x: usize,
        y: usize,
    ) {
        for row in 0..side * scale {
            for col in 0..side * scale {
                let (cx, cy) = (x + col, y + row);
                if cx >= self.width as usize || cy >= self.height as usize {
                    continue;
                }
                let v = pixels[(row / scale) * side + col / scale];
                let g = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                let at = (cy * self.width as usize + cx) * 3;
                self.rgb[at..at + 3].copy_from_slice(&[g, g, g]);
            }
        }
    }

    /// Writes the canvas as an 8-bit RGB PNG.
    pub(crate) fn write_png(&self, path: &Path) -> Result<()> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut encoder = png::Encoder::new(BufWriter::new(file), self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let io_err = |e: png::EncodingError| Error::io(path, std::io::Error::other(e));
        let mut writer = encoder.write_header().map_err(io_err)?;
        writer.write_image_data(&self.rgb).map_err(io_err)?;
        writer.finish().map_err(io_err)
    }
}

/// A drawing error as a library error naming the figure.
pub(crate) fn drawing_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::invalid(format!("drawing {}: {e}", path.display()))
}

/// The colour of an angle on a cyclic hue wheel, so that 0° and 360° meet: red at 0°, green at
/// 120°, blue at 240°.
pub(crate) fn angle_colour(degrees: f64) -> RGBColor {
    let h = degrees.rem_euclid(360.0) / 60.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    // Slightly darkened, so that yellow and cyan stay visible on white.
    let c = |v: f64| (v * 220.0).round() as u8;
    RGBColor(c(r), c(g), c(b))
}
