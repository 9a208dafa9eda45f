//! The figures of a run: the learning curve (paper Fig. 5), its multi-seed version, and the
//! animation of the last greedy test episode (seen frames beside predicted frames).

use std::path::Path;

use plotters::prelude::*;

use super::aggregate::Aggregate;
use super::episode::ControlledEpisode;
use super::records::{Summary, TrialRecord, SUCCESS_DEG};
use crate::ddm::Ddm;
use crate::report::{drawing_error, ensure_font, Canvas, FONT_FAMILY};
use crate::report::{write_gif, GifFrame};
use crate::Result;

const LINK_COLOURS: [RGBColor; 2] = [RGBColor(200, 90, 20), RGBColor(30, 130, 60)];

/// The error axis: up to the largest error seen (at least 30°, at most 180°).
fn error_axis_top(errors: impl Iterator<Item = f64>) -> f64 {
    errors.fold(30.0, f64::max).min(180.0) * 1.05
}

/// `learning_curve.png`: test error per trial with the frames trained on, and the 10° line.
pub fn write_learning_curve(path: &Path, records: &[TrialRecord], title: &str) -> Result<()> {
    ensure_font()?;
    let mut canvas = Canvas::new(900, 560);
    {
        let root = canvas.backend().into_drawing_area();
        draw_curve(&root, records, title).map_err(|e| drawing_error(path, e))?;
        root.present().map_err(|e| drawing_error(path, e))?;
    }
    canvas.write_png(path)
}

fn draw_curve<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    records: &[TrialRecord],
    title: &str,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let trials = records.len().max(1) as f64;
    let top = error_axis_top(records.iter().map(|r| r.test_error_deg));
    let frames: Vec<(usize, usize)> = records.iter().map(|r| (r.trial, r.frames)).collect();
    let label = move |x: &f64| {
        let k = x.round() as usize;
        match frames.iter().find(|(t, _)| *t == k) {
            Some((t, f)) if (x - k as f64).abs() < 1e-6 => format!("{t} ({f})"),
            _ => String::new(),
        }
    };
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT_FAMILY, 22))
        .margin(18)
        .x_label_area_size(60)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..trials + 0.5, 0.0..top)?;
    chart
        .configure_mesh()
        .x_labels(records.len().max(1) + 1)
        .x_label_formatter(&label)
        .x_desc("controlled trial (frames trained on)")
        .y_desc("test error (degrees)")
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17))
        .draw()?;
    chart
        .draw_series(DashedLineSeries::new(
            [(0.5, SUCCESS_DEG), (trials + 0.5, SUCCESS_DEG)],
            8,
            6,
            BLACK.stroke_width(1),
        ))?
        .label("10° (success)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    let links = records.first().map_or(1, |r| r.test_error_link_deg.len());
    if links > 1 {
        for (k, colour) in LINK_COLOURS.iter().enumerate().take(links) {
            let points: Vec<(f64, f64)> = records
                .iter()
                .map(|r| (r.trial as f64, r.test_error_link_deg[k]))
                .collect();
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(1)))?
                .label(format!("link {}", k + 1))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], *colour));
        }
    }
    let points: Vec<(f64, f64)> = records
        .iter()
        .map(|r| (r.trial as f64, r.test_error_deg))
        .collect();
    chart
        .draw_series(LineSeries::new(points.clone(), BLUE.stroke_width(2)))?
        .label(if links > 1 {
            "test error (larger link)"
        } else {
            "test error"
        })
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart.draw_series(points.iter().map(|&(x, y)| {
        let style = if y < SUCCESS_DEG {
            BLUE.filled()
        } else {
            BLUE.stroke_width(2)
        };
        Circle::new((x, y), 5, style)
    }))?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font((FONT_FAMILY, 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

/// `learning_curves.png`: every seed's curve, the median with its inter-quartile band, and the
/// success rate per trial.
pub fn write_learning_curves(
    path: &Path,
    summaries: &[Summary],
    aggregate: &Aggregate,
) -> Result<()> {
    ensure_font()?;
    let mut canvas = Canvas::new(900, 760);
    {
        let root = canvas.backend().into_drawing_area();
        draw_curves(&root, summaries, aggregate).map_err(|e| drawing_error(path, e))?;
        root.present().map_err(|e| drawing_error(path, e))?;
    }
    canvas.write_png(path)
}

fn draw_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    summaries: &[Summary],
    aggregate: &Aggregate,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (upper, lower) = root.split_vertically(540);
    let trials = aggregate.per_trial.len().max(1) as f64;
    let top = error_axis_top(
        summaries
            .iter()
            .flat_map(|s| s.trials.iter().map(|t| t.test_error_deg)),
    );
    let title = format!(
        "{}: test error over {} seeds",
        aggregate.env,
        summaries.len()
    );
    let mut chart = ChartBuilder::on(&upper)
        .caption(title, (FONT_FAMILY, 22))
        .margin(18)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..trials + 0.5, 0.0..top)?;
    chart
        .configure_mesh()
        .x_labels(aggregate.per_trial.len().max(1) + 1)
        .x_label_formatter(&|x| format!("{}", x.round()))
        .y_desc("test error (degrees)")
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17))
        .draw()?;
    let band: Vec<(f64, f64)> = aggregate
        .per_trial
        .iter()
        .map(|t| (t.trial as f64, t.q3_error_deg))
        .chain(
            aggregate
                .per_trial
                .iter()
                .rev()
                .map(|t| (t.trial as f64, t.q1_error_deg)),
        )
        .collect();
    chart
        .draw_series(std::iter::once(Polygon::new(band, BLUE.mix(0.18).filled())))?
        .label("inter-quartile range")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], BLUE.mix(0.18).filled()));
    for (i, s) in summaries.iter().enumerate() {
        let points: Vec<(f64, f64)> = s
            .trials
            .iter()
            .map(|t| (t.trial as f64, t.test_error_deg))
            .collect();
        let series = chart.draw_series(LineSeries::new(
            points,
            RGBColor(150, 150, 150).stroke_width(1),
        ))?;
        if i == 0 {
            series
                .label("one seed")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RGBColor(150, 150, 150)));
        }
    }
    chart
        .draw_series(DashedLineSeries::new(
            [(0.5, SUCCESS_DEG), (trials + 0.5, SUCCESS_DEG)],
            8,
            6,
            BLACK.stroke_width(1),
        ))?
        .label("10° (success)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    let median: Vec<(f64, f64)> = aggregate
        .per_trial
        .iter()
        .map(|t| (t.trial as f64, t.median_error_deg))
        .collect();
    chart
        .draw_series(LineSeries::new(median.clone(), BLUE.stroke_width(3)))?
        .label("median")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(3)));
    chart.draw_series(median.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font((FONT_FAMILY, 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;

    let frames: Vec<(usize, usize)> = aggregate
        .per_trial
        .iter()
        .map(|t| (t.trial, t.frames))
        .collect();
    let label = move |x: &f64| {
        let k = x.round() as usize;
        frames
            .iter()
            .find(|(t, _)| *t == k)
            .map_or(String::new(), |(t, f)| format!("{t} ({f})"))
    };
    let mut rate = ChartBuilder::on(&lower)
        .margin(18)
        .x_label_area_size(60)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..trials + 0.5, 0.0..1.05)?;
    rate.configure_mesh()
        .x_labels(aggregate.per_trial.len().max(1) + 1)
        .x_label_formatter(&label)
        .y_labels(3)
        .x_desc("controlled trial (frames trained on)")
        .y_desc("success rate")
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17))
        .draw()?;
    rate.draw_series(aggregate.per_trial.iter().map(|t| {
        let x = t.trial as f64;
        Rectangle::new(
            [(x - 0.3, 0.0), (x + 0.3, t.success_rate)],
            GREEN.mix(0.6).filled(),
        )
    }))?;
    Ok(())
}

/// `test_trial.gif`: each frame the agent saw (left) beside the frame its model predicted one
/// step earlier for that moment (right; the first is the reconstruction of the start frame).
pub fn write_test_gif(path: &Path, ddm: &Ddm, test: &ControlledEpisode, dt: f64) -> Result<()> {
    let side = ddm.image_side();
    let frame_len = side * side;
    let frames = &test.episode.frames;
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
            let u = &test.episode.controls[(t - 1) * n_u..t * n_u];
            let u_before = if t >= 2 {
                test.episode.controls[(t - 2) * n_u..(t - 1) * n_u].to_vec()
            } else {
                vec![0.0; n_u]
            };
            let z_next = ddm.predict(
                &z[prev * n_z..(prev + 1) * n_z],
                &z[(t - 1) * n_z..t * n_z],
                &u_before,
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

/// Every figure of a finished run, from its last model: `learning_curve.png`,
/// `prediction.png` (paper Fig. 3, from the last recorded episode), `latent.png` (Fig. 4) and
/// `test_trial.gif`.
pub fn write_run_figures(
    run: &super::RunDir,
    config: &super::LearnConfig,
    records: &[TrialRecord],
    ddm: &Ddm,
    data: &crate::data::Dataset,
    test: &ControlledEpisode,
) -> Result<()> {
    let title = format!(
        "{} seed {}: learning from pixels",
        config.preset, config.seed
    );
    write_learning_curve(&run.join("learning_curve.png"), records, &title)?;
    write_test_gif(&run.join("test_trial.gif"), ddm, test, config.env.dt)?;
    write_prediction(&run.join("prediction.png"), ddm, data)?;
    let sweeps = (0..config.env.links)
        .map(|link| crate::ddm::latent_sweep(ddm, &config.env, link, 72))
        .collect::<Result<Vec<_>>>()?;
    crate::report::write_latent_figure(&run.join("latent.png"), &sweeps, config.env.links)
}

/// Steps of the open-loop prediction strip (paper Fig. 3 shows eight).
const STRIP_STEPS: usize = 8;

/// The prediction strip from the start in the last episode of `data` with the most motion.
fn write_prediction(path: &Path, ddm: &Ddm, data: &crate::data::Dataset) -> Result<()> {
    let Some(last) = data.episodes().last() else {
        return Ok(());
    };
    let Some(start) = crate::report::most_motion(data, STRIP_STEPS, &[last]) else {
        return Ok(());
    };
    let title = format!("open-loop prediction from frame {start} of the last episode");
    crate::report::write_dataset_prediction(path, ddm, data, start, STRIP_STEPS, title)
}
