//! What a person looks at: frames as PNG, episodes as animated GIF, learning curves, the
//! model's figures and a study's comparison. Nothing here depends on the learning loop: it draws plain data.

mod curves;
mod episode_gif;
mod figures;
mod image;
mod plot;
mod prediction;
mod study;

pub use curves::{
    write_learning_curve, write_learning_curves, write_step_curves, CurveBand, CurvePoint,
    StepCurve,
};
pub use episode_gif::write_test_gif;
pub use figures::{write_latent_figure, write_prediction_strip, PredictionStrip};
pub use image::{write_gif, write_gray_png, GifFrame};
pub use plot::{angle_colour, drawing_error, ensure_font, Canvas, FONT_FAMILY};
pub use prediction::{most_motion, write_dataset_prediction};
pub use study::{write_study_figure, SettingBands};
