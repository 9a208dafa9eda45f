//! What a person looks at: frames as PNG, episodes as animated GIF, and figures.

mod image;

pub use image::{write_gif, write_gray_png, GifFrame};
