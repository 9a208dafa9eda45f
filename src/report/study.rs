//! `study.png`: the settings of a study side by side — per setting the median score with its
//! inter-quartile band across seeds, and the fraction of seeds that succeed, trial by trial.

use std::ops::Range;
use std::path::Path;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;

use super::curves::{
    draw_legend, draw_success_line, value_label, write_value_chart, Axis, CurveBand, ValueChart,
};
use super::plot::{CATEGORY_COLOURS, FONT_FAMILY};
use crate::env::Measure;
use crate::Result;

/// One setting's curve across its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingBands {
    pub name: String,
    pub bands: Vec<CurveBand>,
}

/// Writes the study figure: median and inter-quartile band of the score per setting (upper),
/// success rate per setting (lower), against the controlled trial.
pub(crate) fn write_study_figure(
    path: &Path,
    settings: &[SettingBands],
    measure: &Measure,
    title: &str,
) -> Result<()> {
    let values = settings
        .iter()
        .flat_map(|s| s.bands.iter().flat_map(|b| [b.q1, b.median, b.q3]));
    let axis = Axis::for_values(measure, values);
    let figure = StudyFigure {
        settings,
        measure,
        title,
        axis,
    };
    write_value_chart(path, (960, 800), axis, &figure)
}

struct StudyFigure<'a> {
    settings: &'a [SettingBands],
    measure: &'a Measure,
    title: &'a str,
    axis: Axis,
}

impl ValueChart for StudyFigure<'_> {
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
        let (upper, lower) = root.split_vertically(520);
        let trials = self
            .settings
            .iter()
            .map(|s| s.bands.len())
            .max()
            .unwrap_or(0)
            .max(1);
        let x_range: Range<f64> = 0.5..trials as f64 + 0.5;
        // Settings sit side by side within a trial, so that their bands and bars do not hide
        // each other.
        let width = 0.6 / self.settings.len().max(1) as f64;
        let offset = |i: usize| -0.3 + width * (i as f64 + 0.5);
        let axis = self.axis;
        let mut chart = ChartBuilder::on(&upper)
            .caption(self.title, (FONT_FAMILY, 22))
            .margin(18)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range.clone(), y)?;
        chart
            .configure_mesh()
            .x_labels(trials + 1)
            .x_label_formatter(&|x| format!("{}", x.round()))
            .y_desc(format!("{}: median, quartiles", self.measure.label()))
            .y_label_formatter(&value_label)
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 17))
            .draw()?;
        for (i, setting) in self.settings.iter().enumerate() {
            let colour = CATEGORY_COLOURS[i % CATEGORY_COLOURS.len()];
            let dx = offset(i);
            chart.draw_series(setting.bands.iter().map(|b| {
                let x = b.trial as f64 + dx;
                PathElement::new(
                    [(x, axis.clamp(b.q1)), (x, axis.clamp(b.q3))],
                    colour.stroke_width(2),
                )
            }))?;
            let median: Vec<(f64, f64)> = setting
                .bands
                .iter()
                .map(|b| (b.trial as f64 + dx, axis.clamp(b.median)))
                .collect();
            chart
                .draw_series(LineSeries::new(median.clone(), colour.stroke_width(2)))?
                .label(setting.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3))
                });
            chart.draw_series(median.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
        }
        draw_success_line(&mut chart, self.measure, trials as f64)?;
        draw_legend(&mut chart)?;

        let mut rate = ChartBuilder::on(&lower)
            .margin(18)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range, 0.0..1.05)?;
        rate.configure_mesh()
            .x_labels(trials + 1)
            .x_label_formatter(&|x| format!("{}", x.round()))
            .y_labels(3)
            .x_desc("controlled trial")
            .y_desc("seeds succeeding")
            .label_style((FONT_FAMILY, 15))
            .axis_desc_style((FONT_FAMILY, 17))
            .draw()?;
        for (i, setting) in self.settings.iter().enumerate() {
            let colour = CATEGORY_COLOURS[i % CATEGORY_COLOURS.len()];
            let dx = offset(i);
            rate.draw_series(setting.bands.iter().map(|b| {
                let x = b.trial as f64 + dx;
                Rectangle::new(
                    [(x - width / 2.0, 0.0), (x + width / 2.0, b.success_rate)],
                    colour.mix(0.7).filled(),
                )
            }))?;
        }
        Ok(())
    }
}
