//! What a person looks at: frames as PNG, episodes as animated GIF, learning curves, the
//! model's figures and a study's comparison. Nothing here depends on the learning loop: it draws plain data.

mod curves;
mod episode_gif;
mod figures;
mod image;
mod plot;
mod prediction;
mod study;

pub(crate) use curves::{write_learning_curve, write_learning_curves, write_step_curves};
pub use curves::{CurveBand, CurvePoint, StepCurve};
pub(crate) use episode_gif::write_test_gif;
pub use figures::PredictionStrip;
pub use figures::{write_latent_figure, write_prediction_strip};
pub use image::GifFrame;
pub use image::{write_gif, write_gray_png};
pub use plot::Canvas;
pub use prediction::{most_motion, write_dataset_prediction};
pub(crate) use study::write_study_figure;
pub use study::SettingBands;
