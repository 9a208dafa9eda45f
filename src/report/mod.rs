//! What a person looks at: frames as PNG, episodes as animated GIF, and figures.

mod figures;
mod image;
mod plot;
mod prediction;

pub use figures::{write_latent_figure, write_prediction_strip, PredictionStrip};
pub use image::{write_gif, write_gray_png, GifFrame};
pub use plot::{angle_colour, drawing_error, ensure_font, Canvas, FONT_FAMILY};
pub use prediction::{most_motion, write_dataset_prediction};
