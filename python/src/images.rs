//! Images from Python (NumPy arrays, or anything `numpy.asarray` accepts) into the learner's
//! frames, by the core crate's conversion ([`p2t::env::frame_from_image`]).

use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use p2t::env::{frame_from_image, CameraImage, Pixels};

use crate::errors::to_py;

/// The shape `(height, width, channels)` of an image array: `(h, w)` is gray.
fn image_shape(shape: &[usize], what: &str) -> PyResult<(usize, usize, usize)> {
    match *shape {
        [h, w] => Ok((h, w, 1)),
        [h, w, c] => Ok((h, w, c)),
        _ => Err(PyValueError::new_err(format!(
            "{what} must be an image of shape (height, width) or (height, width, channels), \
             got shape {}",
            shape_text(shape)
        ))),
    }
}

/// A shape as Python writes it, e.g. `(500, 500, 3)`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The shape of `image` as an array (after `numpy.asarray`), for comparing camera images.
pub fn array_shape(image: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    let array = as_array(image)?;
    let shape: Vec<usize> = array.getattr("shape")?.extract()?;
    Ok(shape)
}

fn as_array<'py>(image: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    image
        .py()
        .import("numpy")?
        .call_method1("asarray", (image,))
}

/// The `side × side` frame of `image` (gray or colour, uint8 or float in [0, 1], any size).
/// `what` names the image in error messages ("the target image", "a frame").
pub fn frame_of(image: &Bound<'_, PyAny>, side: usize, what: &str) -> PyResult<Vec<f32>> {
    let array = as_array(image)?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    let convert = |result: p2t::Result<Vec<f32>>| {
        result.map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
    };
    if let Ok(bytes) = array.extract::<PyReadonlyArrayDyn<'_, u8>>() {
        let (height, width, channels) = image_shape(bytes.shape(), what)?;
        let view = bytes.as_array();
        let values = view.as_standard_layout();
        let pixels = values.as_slice().ok_or_else(not_contiguous)?;
        return convert(frame_from_image(
            &CameraImage {
                height,
                width,
                channels,
                pixels: Pixels::U8(pixels),
            },
            side,
        ));
    }
    if kind == "f" || kind == "b" {
        let floats = array.call_method1("astype", ("float32",))?;
        let floats: PyReadonlyArrayDyn<'_, f32> = floats.extract()?;
        let (height, width, channels) = image_shape(floats.shape(), what)?;
        let view = floats.as_array();
        let values = view.as_standard_layout();
        let pixels = values.as_slice().ok_or_else(not_contiguous)?;
        return convert(frame_from_image(
            &CameraImage {
                height,
                width,
                channels,
                pixels: Pixels::F32(pixels),
            },
            side,
        ));
    }
    let dtype: String = array.getattr("dtype")?.str()?.extract()?;
    Err(PyTypeError::new_err(format!(
        "{what} must hold uint8 values (0–255) or floats in [0, 1], got dtype {dtype}"
    )))
}

fn not_contiguous() -> PyErr {
    to_py(p2t::Error::invalid(
        "an image's values could not be laid out row by row",
    ))
}
