//! Paper Fig. 3 from a dataset: the model's open-loop prediction under recorded torques.

use std::ops::Range;
use std::path::Path;

use super::{write_prediction_strip, PredictionStrip};
use crate::data::Dataset;
use crate::ddm::Ddm;
use crate::Result;

/// Draws `steps` open-loop predicted frames from row `start` (x_t, with x_{t−1} the row
/// before) of `data` under the torques recorded there, over the true frames.
pub fn write_dataset_prediction(
    path: &Path,
    ddm: &Ddm,
    data: &Dataset,
    start: usize,
    steps: usize,
    title: String,
) -> Result<()> {
    let controls: Vec<Vec<f64>> = (start..start + steps)
        .map(|i| data.control(i).to_vec())
        .collect();
    let predicted = ddm.rollout(
        data.frame(start - 1),
        data.frame(start),
        data.control(start - 1),
        &controls,
    );
    let strip = PredictionStrip {
        side: data.image_side(),
        inputs: [data.frame(start - 1), data.frame(start)],
        truth: (1..=steps).map(|k| data.frame(start + k)).collect(),
        predicted: predicted.iter().map(Vec::as_slice).collect(),
        title,
    };
    write_prediction_strip(path, &strip)
}

/// The start row, within `episodes`, whose following `steps` frames differ most from it: a
/// start with motion, so the figure does not show a resting arm. `None` if no episode has a
/// previous frame and `steps` following ones.
pub fn most_motion(data: &Dataset, steps: usize, episodes: &[Range<usize>]) -> Option<usize> {
    let change = |t: usize| -> f64 {
        (1..=steps)
            .map(|k| {
                data.frame(t)
                    .iter()
                    .zip(data.frame(t + k))
                    .map(|(a, b)| ((a - b) as f64).powi(2))
                    .sum::<f64>()
            })
            .sum()
    };
    episodes
        .iter()
        .flat_map(|rows| rows.start + 1..rows.end.saturating_sub(steps))
        .map(|t| (t, change(t)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(t, _)| t)
}
