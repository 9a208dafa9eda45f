//! The DDM's figures: open-loop predictions against the truth (paper Fig. 3) and the learned
//! feature space along a full turn (paper Fig. 4).

use std::path::Path;

use plotters::prelude::*;

use super::plot::{angle_colour, drawing_error, ensure_font, Canvas, FONT_FAMILY};
use crate::ddm::{principal_plane, LatentSweep};
use crate::{Error, Result};

/// Frames of one open-loop prediction: the two input frames and the true and predicted frames
/// that follow them.
pub struct PredictionStrip<'a> {
    /// Side of the square frames.
    pub side: usize,
    /// `x_{t−1}`, `x_t`.
    pub inputs: [&'a [f32]; 2],
    /// `x_{t+1} … x_{t+K}`.
    pub truth: Vec<&'a [f32]>,
    /// `x̂_{t+1} … x̂_{t+K}`.
    pub predicted: Vec<&'a [f32]>,
    /// The title, e.g. which data and start row.
    pub title: String,
}

/// Writes paper Fig. 3: the true frames (top row) over the open-loop predicted frames (bottom
/// row), with the two input frames on the left and each column labelled with its time step.
pub fn write_prediction_strip(path: &Path, strip: &PredictionStrip<'_>) -> Result<()> {
    ensure_font()?;
    let k = strip.truth.len();
    if k == 0 || strip.predicted.len() != k {
        return Err(Error::invalid(
            "a prediction strip needs as many predicted frames as true ones, at least one",
        ));
    }
    let scale = (120 / strip.side).max(1);
    let cell = strip.side * scale;
    let (gap, left, top, gutter) = (6, 110, 70, 24);
    let columns = 2 + k;
    let width = left + columns * (cell + gap) + gutter + 10;
    let height = top + 2 * (cell + gap) + 50;
    let mut canvas = Canvas::new(width as u32, height as u32);
    let x_of = |c: usize| left + c * (cell + gap) + if c >= 2 { gutter } else { 0 };
    let rows = [(top, "true"), (top + cell + gap, "predicted")];
    for (c, frame) in strip.inputs.iter().enumerate() {
        canvas.paste_gray(frame, strip.side, scale, x_of(c), rows[0].0);
    }
    for c in 0..k {
        canvas.paste_gray(strip.truth[c], strip.side, scale, x_of(2 + c), rows[0].0);
        canvas.paste_gray(
            strip.predicted[c],
            strip.side,
            scale,
            x_of(2 + c),
            rows[1].0,
        );
    }
    {
        let root = canvas.backend().into_drawing_area();
        let err = |e| drawing_error(path, e);
        let font = |size| (FONT_FAMILY, size).into_font();
        root.draw_text(&strip.title, &font(20).color(&BLACK), (left as i32, 12))
            .map_err(err)?;
        for (y, label) in rows {
            let at = (10, (y + cell / 2 - 8) as i32);
            root.draw_text(label, &font(17).color(&BLACK), at)
                .map_err(err)?;
        }
        let header = |c: usize| match c {
            0 => "t−1".to_string(),
            1 => "t".to_string(),
            _ => format!("t+{}", c - 1),
        };
        for c in 0..columns {
            let at = (x_of(c) as i32 + cell as i32 / 2 - 12, top as i32 - 24);
            root.draw_text(&header(c), &font(15).color(&BLACK), at)
                .map_err(err)?;
        }
        let note = "left: the two input frames;  right: true frames (top) and the model's \
                    open-loop predictions from them under the same torques (bottom)";
        let at = (10, (top + 2 * (cell + gap) + 16) as i32);
        root.draw_text(note, &font(13).color(&RGBColor(80, 80, 80)), at)
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    canvas.write_png(path)
}

/// Writes paper Fig. 4: for each sweep a panel of the features `z` (in their principal plane, see [`principal_plane`]) of
/// frames at angles 0…360°, each point coloured by its angle and joined in angle order, and a
/// colour key of the angles beneath.
pub fn write_latent_figure(path: &Path, sweeps: &[LatentSweep], links: usize) -> Result<()> {
    ensure_font()?;
    if sweeps.is_empty() || sweeps.iter().any(|s| s.z.is_empty() || s.z[0].len() < 2) {
        return Err(Error::invalid(
            "a latent figure needs at least one sweep of features with two coordinates",
        ));
    }
    let panel = 520u32;
    let mut canvas = Canvas::new(panel * sweeps.len() as u32, panel + 110);
    {
        let root = canvas.backend().into_drawing_area();
        let err = |e| drawing_error(path, e);
        let (plots, key) = root.split_vertically(panel);
        for (area, sweep) in plots.split_evenly((1, sweeps.len())).iter().zip(sweeps) {
            draw_latent_panel(area, sweep, links).map_err(err)?;
        }
        draw_angle_key(&key, links).map_err(err)?;
        root.present().map_err(err)?;
    }
    canvas.write_png(path)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
type DrawResult<'a> =
    std::result::Result<(), DrawingAreaErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>>;

fn draw_latent_panel<'a>(area: &Area<'a>, sweep: &LatentSweep, links: usize) -> DrawResult<'a> {
    let (x_name, y_name) = if sweep.z.first().map_or(0, Vec::len) > 2 {
        (
            "first principal direction of z",
            "second principal direction of z",
        )
    } else {
        ("z₁", "z₂")
    };
    let points: Vec<(f64, f64)> = principal_plane(&sweep.z)
        .iter()
        .map(|p| (p[0] as f64, p[1] as f64))
        .collect();
    let xs = points.iter().map(|p| p.0);
    let ys = points.iter().map(|p| p.1);
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
        let pad = ((hi - lo) * 0.08).max(1e-3);
        (lo - pad)..(hi + pad)
    };
    let (x_range, y_range) = (range(&mut xs.clone()), range(&mut ys.clone()));
    let caption = if links == 1 {
        "features z of the pendulum at angles 0–360°".to_string()
    } else {
        let other = 2 - sweep.link;
        format!("link {} turned 0–360° (link {other} down)", sweep.link + 1)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT_FAMILY, 19))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, y_range)?;
    chart
        .configure_mesh()
        .x_desc(x_name)
        .y_desc(y_name)
        .axis_desc_style((FONT_FAMILY, 17))
        .label_style((FONT_FAMILY, 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let closed = points.iter().chain(points.first()).copied();
    chart.draw_series(LineSeries::new(closed, RGBColor(170, 170, 170)))?;
    chart.draw_series(
        points
            .iter()
            .zip(&sweep.angles_deg)
            .map(|(&p, &a)| Circle::new(p, 4, angle_colour(a).filled())),
    )?;
    Ok(())
}

fn draw_angle_key<'a>(area: &Area<'a>, links: usize) -> DrawResult<'a> {
    let label = if links == 1 {
        "colour: pendulum angle in degrees (0 = down, 180 = up)"
    } else {
        "colour: absolute angle of the turning link in degrees (0 = down, 180 = up)"
    };
    let mut key = ChartBuilder::on(area)
        .margin_left(80)
        .margin_right(80)
        .margin_bottom(8)
        .x_label_area_size(56)
        .build_cartesian_2d(0.0..360.0, 0.0..1.0)?;
    key.configure_mesh()
        .disable_mesh()
        .disable_y_axis()
        .x_labels(9)
        .x_label_formatter(&|v| format!("{v:.0}°"))
        .x_desc(label)
        .axis_desc_style((FONT_FAMILY, 15))
        .label_style((FONT_FAMILY, 13))
        .draw()?;
    key.draw_series((0..360).map(|d| {
        let d = d as f64;
        Rectangle::new([(d, 0.0), (d + 1.0, 1.0)], angle_colour(d + 0.5).filled())
    }))?;
    Ok(())
}
