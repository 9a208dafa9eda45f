//! `p2t._p2t`, the compiled half of the Python package `p2t`: a thin skin over the core crate.
//!
//! Every part of the method lives in the core crate `p2t`; this crate only carries Python's
//! objects to it and back: a Gymnasium environment as a [`p2t::env::Env`] ([`gym_env`]), the
//! learning loop with progress and Ctrl-C ([`learn`], [`observer`]), images as frames
//! ([`images`]), a learned model and its controller ([`model`]), and p2t's presets for the
//! package's own Gymnasium environments ([`system`]). The Python modules beside it
//! (`python/p2t/`) add the documented, typed surface.

mod errors;
mod gym_env;
mod images;
mod learn;
mod model;
mod observer;
mod study;
mod system;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;

/// The learner's frame of `image` (any size; gray or colour; uint8, or floats in [0, 1]):
/// its luma, area-averaged to `(side, side)` float32 values in [0, 1].
#[pyfunction]
fn frame<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    side: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let values = images::frame_of(image, side, "the image")?;
    PyArray1::from_vec(py, values).reshape([side, side])
}

/// The compiled part of p2t (see the package `p2t` for its documented surface).
#[pymodule]
fn _p2t(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(frame, m)?)?;
    m.add_function(wrap_pyfunction!(learn::learn, m)?)?;
    m.add_function(wrap_pyfunction!(learn::resume, m)?)?;
    m.add_function(wrap_pyfunction!(learn::saved_system, m)?)?;
    m.add_function(wrap_pyfunction!(learn::write_seeds_report, m)?)?;
    m.add_function(wrap_pyfunction!(learn::default_out, m)?)?;
    m.add_function(wrap_pyfunction!(learn::parse_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(learn::seed_table, m)?)?;
    m.add_function(wrap_pyfunction!(study::study_plan, m)?)?;
    m.add_function(wrap_pyfunction!(study::study_prepare, m)?)?;
    m.add_function(wrap_pyfunction!(study::study_run_preset, m)?)?;
    m.add_function(wrap_pyfunction!(study::study_report, m)?)?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<model::PyController>()?;
    m.add_class::<system::PySystem>()?;
    m.add("GYMNASIUM_MAKER", gym_env::GYMNASIUM_MAKER)?;
    Ok(())
}
