//! What a person looks at: frames as PNG, episodes as animated GIF, learning curves and the
//! model's figures. Nothing here depends on the learning loop: it draws plain data.

mod curves;
mod episode_gif;
mod figures;
mod image;
mod plot;
mod prediction;

pub use curves::{
    write_learning_curve, write_learning_curves, write_step_curves, CurveBand, CurvePoint,
    StepCurve,
};
pub use episode_gif::write_test_gif;
pub use figures::{write_latent_figure, write_prediction_strip, PredictionStrip};
pub use image::{write_gif, write_gray_png, GifFrame};
pub use plot::{angle_colour, drawing_error, ensure_font, Canvas, FONT_FAMILY};
pub use prediction::{most_motion, write_dataset_prediction};
