//! Learning curves (paper Fig. 5): a run's score per trial, and many seeds' curves with their
//! median, inter-quartile band and success rate.
//!
//! Errors and costs are drawn on a log axis: a linear one squeezes everything between 0.01°
//! and 1° — where a held target lives — into one pixel row. Returns, which may be negative,
//! keep a linear axis.

use std::ops::Range;
use std::path::Path;

use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::plot::{drawing_error, ensure_font, Canvas, CATEGORY_COLOURS, FONT_FAMILY};
use crate::env::Measure;
use crate::Result;

const LINK_COLOURS: [RGBColor; 2] = [RGBColor(200, 90, 20), RGBColor(30, 130, 60)];

/// One trial of one run, as the curves draw it.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    pub trial: usize,
    /// Frames the trial's model was trained on.
    pub frames: usize,
    pub score: f64,
    /// The angle error per link (drawn for two links or more; empty otherwise).
    pub per_link: Vec<f64>,
}

/// One trial across seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveBand {
    pub trial: usize,
    pub frames: usize,
    pub median: f64,
    pub q1: f64,
    pub q3: f64,
    pub success_rate: f64,
}

/// The value axis of a measure: log from `floor` for errors and costs, linear for returns.
#[derive(Debug, Clone, Copy)]
pub(super) enum Axis {
    Log { floor: f64, top: f64 },
    Linear { bottom: f64, top: f64 },
}

impl Axis {
    pub(super) fn for_values(measure: &Measure, values: impl Iterator<Item = f64> + Clone) -> Axis {
        let finite = values.filter(|v| v.is_finite());
        let threshold = measure.threshold();
        match measure {
            Measure::AngleError => Axis::Log {
                floor: 0.005,
                top: 200.0,
            },
            Measure::FinalCost { .. } => {
                let positive = finite.clone().filter(|&v| v > 0.0);
                let low = positive
                    .clone()
                    .fold(threshold.unwrap_or(1.0), f64::min)
                    .max(f64::MIN_POSITIVE);
                let high = positive.fold(threshold.unwrap_or(1.0), f64::max);
                Axis::Log {
                    floor: low / 2.0,
                    top: high * 2.0,
                }
            }
            Measure::Return { .. } => {
                let all = finite.chain(threshold);
                let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
                let (lo, hi) = if lo.is_finite() {
                    (lo, hi)
                } else {
                    (-1.0, 0.0)
                };
                let pad = ((hi - lo) * 0.05).max(1e-6);
                Axis::Linear {
                    bottom: lo - pad,
                    top: hi + pad,
                }
            }
        }
    }

    /// A value as drawn: on a log axis, clamped into its range.
    pub(super) fn clamp(self, v: f64) -> f64 {
        match self {
            Axis::Log { floor, top } => v.clamp(floor, top),
            Axis::Linear { .. } => v,
        }
    }
}

/// `learning_curve.png`: a run's score per trial with the frames trained on and the success
/// line of its measure.
pub(crate) fn write_learning_curve(
    path: &Path,
    points: &[CurvePoint],
    measure: &Measure,
    title: &str,
) -> Result<()> {
    ensure_font()?;
    let axis = Axis::for_values(measure, points.iter().map(|p| p.score));
    let mut canvas = Canvas::new(900, 560);
    {
        let root = canvas.backend().into_drawing_area();
        match axis {
            Axis::Log { floor, top } => draw_curve(
                &root,
                points,
                measure,
                title,
                axis,
                (floor..top).log_scale(),
            ),
            Axis::Linear { bottom, top } => {
                draw_curve(&root, points, measure, title, axis, bottom..top)
            }
        }
        .map_err(|e| drawing_error(path, e))?;
        root.present().map_err(|e| drawing_error(path, e))?;
    }
    canvas.write_png(path)
}

/// A value axis label as a person writes it: `0.01`, `1`, `100`, `-250`.
pub(super) fn value_label(v: &f64) -> String {
    if *v != 0.0 && v.abs() < 0.001 {
        return format!("{v:.0e}");
    }
    let text = format!("{v:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The x axis labels: `trial (frames)` at each trial.
fn trial_labels(frames: Vec<(usize, usize)>) -> impl Fn(&f64) -> String {
    move |x: &f64| {
        let k = x.round() as usize;
        match frames.iter().find(|(t, _)| *t == k) {
            Some((t, f)) if (x - k as f64).abs() < 1e-6 => format!("{t} ({f})"),
            _ => String::new(),
        }
    }
}

fn draw_curve<DB: DrawingBackend, Y>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    points: &[CurvePoint],
    measure: &Measure,
    title: &str,
    axis: Axis,
    y: Y,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    root.fill(&WHITE)?;
    let trials = points.len().max(1) as f64;
    let label = trial_labels(points.iter().map(|p| (p.trial, p.frames)).collect());
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT_FAMILY, 22))
        .margin(18)
        .x_label_area_size(60)
        .y_label_area_size(70)
        .build_cartesian_2d(0.5..trials + 0.5, y)?;
    chart
        .configure_mesh()
        .x_labels(points.len().max(1) + 1)
        .x_label_formatter(&label)
        .x_desc("controlled trial (frames trained on)")
        .y_desc(measure.label())
        .y_label_formatter(&value_label)
        .label_style((FONT_FAMILY, 15))
        .axis_desc_style((FONT_FAMILY, 17))
        .draw()?;
    draw_success_line(&mut chart, measure, trials)?;
    let links = points.first().map_or(0, |p| p.per_link.len());
    if links > 1 {
        for (k, colour) in LINK_COLOURS.iter().enumerate().take(links) {
            let series: Vec<(f64, f64)> = points
                .iter()
                .map(|p| (p.trial as f64, axis.clamp(p.per_link[k])))
                .collect();
            chart
                .draw_series(LineSeries::new(series, colour.stroke_width(1)))?
                .label(format!("link {}", k + 1))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], *colour));
        }
    }
    let series: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.trial as f64, axis.clamp(p.score)))
        .collect();
    let name = if links > 1 {
        "test error (larger link)".to_string()
    } else {
        measure.label()
    };
    chart
        .draw_series(LineSeries::new(series.clone(), BLUE.stroke_width(2)))?
        .label(name)
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart.draw_series(points.iter().zip(&series).map(|(p, &xy)| {
        let style = if measure.is_success(p.score) {
            BLUE.filled()
        } else {
            BLUE.stroke_width(2)
        };
        Circle::new(xy, 5, style)
    }))?;
    draw_legend(&mut chart)
}

/// The measure's success threshold as a dashed line across the trials, with its legend entry.
pub(super) fn draw_success_line<'a, DB: DrawingBackend + 'a, Y: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    measure: &Measure,
    trials: f64,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    if let Some(threshold) = measure.threshold() {
        chart
            .draw_series(DashedLineSeries::new(
                [(0.5, threshold), (trials + 0.5, threshold)],
                8,
                6,
                BLACK.stroke_width(1),
            ))?
            .label(format!("{} (success)", measure.success_rule()))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    }
    Ok(())
}

/// The legend box of a curve chart, in its upper right corner.
pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a, Y: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font((FONT_FAMILY, 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
}

/// `learning_curves.png`: every seed's curve, the median with its inter-quartile band, and the
/// success rate per trial.
pub(crate) fn write_learning_curves(
    path: &Path,
    seeds: &[Vec<CurvePoint>],
    band: &[CurveBand],
    measure: &Measure,
    title: &str,
) -> Result<()> {
    let values = seeds.iter().flatten().map(|p| p.score);
    let axis = Axis::for_values(measure, values);
    let curves = Curves {
        seeds,
        band,
        measure,
        title,
        axis,
    };
    write_value_chart(path, (900, 760), axis, &curves)
}

/// A figure whose value axis is an [`Axis`]: drawn once for whichever kind the axis is.
pub(super) trait ValueChart {
    fn draw<DB: DrawingBackend, Y>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        y: Y,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>>
    where
        Y: AsRangedCoord<Value = f64>,
        Y::CoordDescType: ValueFormatter<f64>;
}

/// Draws `chart` on a canvas of `size` with the value axis `axis`, and writes it as PNG.
pub(super) fn write_value_chart(
    path: &Path,
    (width, height): (u32, u32),
    axis: Axis,
    chart: &impl ValueChart,
) -> Result<()> {
    ensure_font()?;
    let mut canvas = Canvas::new(width, height);
    {
        let root = canvas.backend().into_drawing_area();
        match axis {
            Axis::Log { floor, top } => chart.draw(&root, (floor..top).log_scale()),
            Axis::Linear { bottom, top } => chart.draw(&root, bottom..top),
        }
        .map_err(|e| drawing_error(path, e))?;
        root.present().map_err(|e| drawing_error(path, e))?;
    }
    canvas.write_png(path)
}

/// What the multi-seed figure draws.
struct Curves<'a> {
    seeds: &'a [Vec<CurvePoint>],
    band: &'a [CurveBand],
    measure: &'a Measure,
    title: &'a str,
    axis: Axis,
}

impl ValueChart for Curves<'_> {
    fn draw<DB: DrawingBackend, Y>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        y: Y,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>>
    where
        Y: AsRangedCoord<Value = f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        root.fill(&WHITE)?;
        let (upper, lower) = root.split_vertically(540);
        let trials = self.band.len().max(1) as f64;
        let x_range: Range<f64> = 0.5..trials + 0.5;
        let axis = self.axis;
        let mut chart = ChartBuilder::on(&upper)
            .caption(self.title, (FONT_FAMILY, 22))
            .margin(18)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range.clone(), y)?;
        chart
            .configure_mesh()
            .x_labels(self.band.len().max(1) + 1)
            .x_label_formatter(&|x| format!("{}", x.round()))
            .y_desc(self.measure.label())
            .y_label_formatter(&value_label)
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 17))
            .draw()?;
        let outline: Vec<(f64, f64)> = self
            .band
            .iter()
            .map(|t| (t.trial as f64, axis.clamp(t.q3)))
            .chain(
                self.band
                    .iter()
                    .rev()
                    .map(|t| (t.trial as f64, axis.clamp(t.q1))),
            )
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                BLUE.mix(0.18).filled(),
            )))?
            .label("inter-quartile range")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], BLUE.mix(0.18).filled())
            });
        for (i, seed) in self.seeds.iter().enumerate() {
            let points: Vec<(f64, f64)> = seed
                .iter()
                .map(|p| (p.trial as f64, axis.clamp(p.score)))
                .collect();
            let grey = RGBColor(150, 150, 150);
            let series = chart.draw_series(LineSeries::new(points, grey.stroke_width(1)))?;
            if i == 0 {
                series
                    .label("one seed")
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], grey));
            }
        }
        draw_success_line(&mut chart, self.measure, trials)?;
        let median: Vec<(f64, f64)> = self
            .band
            .iter()
            .map(|t| (t.trial as f64, axis.clamp(t.median)))
            .collect();
        chart
            .draw_series(LineSeries::new(median.clone(), BLUE.stroke_width(3)))?
            .label("median")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(3)));
        chart.draw_series(median.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))?;
        draw_legend(&mut chart)?;

        let label = trial_labels(self.band.iter().map(|t| (t.trial, t.frames)).collect());
        let mut rate = ChartBuilder::on(&lower)
            .margin(18)
            .x_label_area_size(60)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range, 0.0..1.05)?;
        rate.configure_mesh()
            .x_labels(self.band.len().max(1) + 1)
            .x_label_formatter(&label)
            .y_labels(3)
            .x_desc("controlled trial (frames trained on)")
            .y_desc("success rate")
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 17))
            .draw()?;
        rate.draw_series(self.band.iter().map(|t| {
            let x = t.trial as f64;
            Rectangle::new(
                [(x - 0.3, 0.0), (x + 0.3, t.success_rate)],
                GREEN.mix(0.6).filled(),
            )
        }))?;
        Ok(())
    }
}

/// One seed's curve against the environment steps of experience behind each trial's model.
#[derive(Debug, Clone, PartialEq)]
pub struct StepCurve {
    pub seed: u64,
    /// `(environment steps, score)` per trial, in trial order.
    pub points: Vec<(usize, f64)>,
}

/// The multi-seed figure against environment steps (e.g. `returns.png`): one coloured curve
/// per seed, a dot per trial (filled where it is a success), and a dashed horizontal line at
/// each of `lines`: black for the measure's success threshold, grey for any other (e.g. a
/// looser bar), labelled with its value.
pub(crate) fn write_step_curves(
    path: &Path,
    seeds: &[StepCurve],
    measure: &Measure,
    lines: &[f64],
    title: &str,
) -> Result<()> {
    let values = seeds
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .chain(lines.iter().copied());
    let axis = Axis::for_values(measure, values.collect::<Vec<_>>().into_iter());
    let curves = StepCurves {
        seeds,
        measure,
        lines,
        title,
        axis,
    };
    write_value_chart(path, (900, 560), axis, &curves)
}

/// What the figure against environment steps draws.
struct StepCurves<'a> {
    seeds: &'a [StepCurve],
    measure: &'a Measure,
    lines: &'a [f64],
    title: &'a str,
    axis: Axis,
}

impl ValueChart for StepCurves<'_> {
    fn draw<DB: DrawingBackend, Y>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
        y: Y,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>>
    where
        Y: AsRangedCoord<Value = f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        root.fill(&WHITE)?;
        let last = self
            .seeds
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        let x_range: Range<f64> = 0.0..last * 1.04;
        let axis = self.axis;
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT_FAMILY, 22))
            .margin(18)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range.clone(), y)?;
        chart
            .configure_mesh()
            .x_labels(12)
            .x_label_formatter(&|x| format!("{}", x.round()))
            .x_desc("environment steps of experience behind the model")
            .y_desc(self.measure.label())
            .y_label_formatter(&value_label)
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 17))
            .draw()?;
        let grey = RGBColor(120, 120, 120);
        for &line in self.lines {
            let success = self.measure.threshold() == Some(line);
            let (colour, label) = if success {
                (BLACK, format!("{} (success)", self.measure.success_rule()))
            } else {
                (grey, value_label(&line))
            };
            chart
                .draw_series(DashedLineSeries::new(
                    [(x_range.start, line), (x_range.end, line)],
                    if success { 8 } else { 3 },
                    if success { 6 } else { 4 },
                    colour.stroke_width(1),
                ))?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
        }
        for (i, seed) in self.seeds.iter().enumerate() {
            let colour = CATEGORY_COLOURS[i % CATEGORY_COLOURS.len()];
            let points: Vec<(f64, f64)> = seed
                .points
                .iter()
                .map(|&(x, v)| (x as f64, axis.clamp(v)))
                .collect();
            // A 2-pixel curve as 1-pixel lines shifted by a pixel each way: plotters draws some
            // segments of a wide line (stroke_width > 1) one pixel thin.
            let mut strokes = Vec::new();
            for pair in points.windows(2) {
                let (x0, y0) = chart.backend_coord(&pair[0]);
                let (x1, y1) = chart.backend_coord(&pair[1]);
                for (dx, dy) in [(0, 0), (0, 1), (1, 0), (0, -1), (-1, 0)] {
                    strokes.push(
                        EmptyElement::at(pair[0])
                            + PathElement::new(
                                vec![(dx, dy), (x1 - x0 + dx, y1 - y0 + dy)],
                                colour,
                            ),
                    );
                }
            }
            chart
                .draw_series(strokes)?
                .label(format!("seed {}", seed.seed))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart.draw_series(seed.points.iter().zip(&points).map(|(&(_, v), &xy)| {
                let style = if self.measure.is_success(v) {
                    colour.filled()
                } else {
                    colour.stroke_width(2)
                };
                Circle::new(xy, 4, style)
            }))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT_FAMILY, 15))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
    }
}

#[cfg(test)]
mod tests {
    use super::{value_label, write_step_curves, StepCurve};
    use crate::env::Measure;

    #[test]
    fn curves_against_environment_steps_are_written_with_their_lines() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("returns.png");
        let seeds: Vec<StepCurve> = (1..=3)
            .map(|seed| StepCurve {
                seed,
                points: (1..=4)
                    .map(|k| (k * 1000, -1200.0 + 250.0 * k as f64 - 10.0 * seed as f64))
                    .collect(),
            })
            .collect();
        let measure = Measure::Return {
            success_at: Some(-200.0),
        };
        write_step_curves(&path, &seeds, &measure, &[-200.0, -250.0], "returns").unwrap();
        let png = std::fs::read(&path).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        // One seed, one trial, no success threshold: still a figure.
        let one = [StepCurve {
            seed: 7,
            points: vec![(200, -900.0)],
        }];
        let plain = Measure::Return { success_at: None };
        write_step_curves(&path, &one, &plain, &[], "one").unwrap();
    }

    #[test]
    fn axis_labels_are_written_as_a_person_writes_them() {
        assert_eq!(value_label(&100.0), "100");
        assert_eq!(value_label(&0.01), "0.01");
        assert_eq!(value_label(&-250.0), "-250");
        assert_eq!(value_label(&0.0001), "1e-4");
        assert_eq!(value_label(&0.0), "0");
    }
}
