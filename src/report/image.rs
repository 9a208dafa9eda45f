//! Grayscale frames to PNG and animated GIF.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use crate::{Error, Result};

/// Converts a `[0, 1]` intensity to an 8-bit gray level.
fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Nearest-neighbour upscaling of a `width × height` image by an integer factor.
fn upscale(pixels: &[u8], width: usize, height: usize, scale: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(pixels.len() * scale * scale);
    for row in 0..height * scale {
        let src = &pixels[(row / scale) * width..(row / scale + 1) * width];
        for &p in src {
            out.extend(std::iter::repeat_n(p, scale));
        }
    }
    out
}

/// Writes a `width × height` grayscale image (values in `[0, 1]`) as an 8-bit gray PNG,
/// enlarged `scale` times.
pub fn write_gray_png(
    path: &Path,
    pixels: &[f32],
    width: usize,
    height: usize,
    scale: usize,
) -> Result<()> {
    if pixels.len() != width * height || scale == 0 {
        return Err(Error::invalid(format!(
            "image of {} pixels is not {width}×{height} (scale {scale})",
            pixels.len()
        )));
    }
    let gray: Vec<u8> = pixels.iter().map(|&v| to_u8(v)).collect();
    let data = upscale(&gray, width, height, scale);
    let file = File::create(path).map_err(|e| Error::io(path, e))?;
    let mut encoder = png::Encoder::new(
        BufWriter::new(file),
        (width * scale) as u32,
        (height * scale) as u32,
    );
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    let io_err = |e: png::EncodingError| Error::io(path, std::io::Error::other(e));
    let mut writer = encoder.write_header().map_err(io_err)?;
    writer.write_image_data(&data).map_err(io_err)?;
    writer.finish().map_err(io_err)
}

/// One frame of an animation: a grayscale image in `[0, 1]`.
pub struct GifFrame<'a> {
    pub pixels: &'a [f32],
    pub width: usize,
    pub height: usize,
}

/// Writes frames as a looping animated GIF with a 256-level gray palette, each frame shown for
/// `frame_seconds`, enlarged `scale` times.
pub fn write_gif(
    path: &Path,
    frames: &[GifFrame<'_>],
    frame_seconds: f64,
    scale: usize,
) -> Result<()> {
    let first = frames
        .first()
        .ok_or_else(|| Error::invalid("an animation needs at least one frame"))?;
    let (width, height) = (first.width * scale, first.height * scale);
    if width > u16::MAX as usize || height > u16::MAX as usize || scale == 0 {
        return Err(Error::invalid(format!(
            "animation size {width}×{height} is not possible"
        )));
    }
    let palette: Vec<u8> = (0..=255u8).flat_map(|g| [g, g, g]).collect();
    let file = File::create(path).map_err(|e| Error::io(path, e))?;
    let io_err = |e: gif::EncodingError| Error::io(path, std::io::Error::other(e));
    let mut encoder =
        gif::Encoder::new(BufWriter::new(file), width as u16, height as u16, &palette)
            .map_err(io_err)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(io_err)?;
    let delay = (frame_seconds * 100.0).round().clamp(1.0, u16::MAX as f64) as u16;
    for frame in frames {
        if frame.width * scale != width
            || frame.height * scale != height
            || frame.pixels.len() != frame.width * frame.height
        {
            return Err(Error::invalid(
                "all frames of an animation must have the same size",
            ));
        }
        let gray: Vec<u8> = frame.pixels.iter().map(|&v| to_u8(v)).collect();
        let gif_frame = gif::Frame {
            width: width as u16,
            height: height as u16,
            buffer: upscale(&gray, frame.width, frame.height, scale).into(),
            delay,
            ..gif::Frame::default()
        };
        encoder.write_frame(&gif_frame).map_err(io_err)?;
    }
    Ok(())
}
