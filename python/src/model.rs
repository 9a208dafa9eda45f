//! A learned model and its controller, for a loop of one's own: load a run's model, encode
//! frames, predict features, and drive a system frame by frame with the run's NMPC.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use p2t::control::NmpcConfig;
use p2t::ddm::Ddm;
use p2t::learn::PixelController;
use p2t::runs::ModelSource;

use crate::errors::{to_py, to_py_in};
use crate::images::frame_of;

/// A learned deep dynamical model (encoder, decoder, predictor, with its PCA), loaded from a
/// run folder (its last trial's model) or a checkpoint folder.
#[pyclass(name = "Model", module = "p2t", frozen)]
pub struct PyModel {
    ddm: Arc<Ddm>,
    /// The NMPC settings of the run it came from (the defaults for a bare checkpoint).
    nmpc: NmpcConfig,
}

#[pymethods]
impl PyModel {
    /// Loads the model in `path`: a run folder of `p2t.learn` (its latest checkpoint) or a
    /// checkpoint folder (`RUN/checkpoints/trial-K`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let source = ModelSource::find(&path).map_err(to_py)?;
        let ddm = Ddm::load(&source.checkpoint)
            .map_err(|e| to_py_in(&format!("loading the model in {}", path.display()), e))?;
        let nmpc = source.run_config.map(|c| c.nmpc).unwrap_or_default();
        Ok(PyModel {
            ddm: Arc::new(ddm),
            nmpc,
        })
    }

    /// Side of the frames the model reads, pixels.
    #[getter]
    fn image_side(&self) -> usize {
        self.ddm.image_side()
    }

    /// Number of inputs (torques) of the system.
    #[getter]
    fn n_controls(&self) -> usize {
        self.ddm.n_controls()
    }

    /// The inputs' limits: each input lies in `[-u_max[i], u_max[i]]`.
    #[getter]
    fn u_max(&self) -> Vec<f64> {
        self.ddm.u_max().to_vec()
    }

    /// Width of a feature `z`.
    #[getter]
    fn latent_dim(&self) -> usize {
        self.ddm.z_dim()
    }

    /// Whether the predictor also reads the previous input `u_prev`.
    #[getter]
    fn uses_previous_input(&self) -> bool {
        self.ddm.uses_previous_torque()
    }

    /// The system the model was trained on, as its run records it (name, maker, limits, period,
    /// frame side, measure, parameters).
    #[getter]
    fn system(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let json = serde_json::to_string(self.ddm.system())
            .map_err(|e| PyValueError::new_err(format!("cannot read the system: {e}")))?;
        Ok(py.import("json")?.call_method1("loads", (json,))?.unbind())
    }

    /// The frame the model reads for `image` (any size, gray or colour, uint8 or floats in
    /// [0, 1]): `(side, side)` float32 values in [0, 1].
    fn frame<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let side = self.ddm.image_side();
        let frame = frame_of(image, side, "the image")?;
        square(py, frame, side)
    }

    /// The feature `z` of one image (converted as [`Model.frame`] does).
    fn encode<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let frame = frame_of(image, self.ddm.image_side(), "the image")?;
        Ok(PyArray1::from_vec(py, self.ddm.encode(&frame)))
    }

    /// The features of a sequence of images, one row each.
    fn encode_batch<'py>(
        &self,
        py: Python<'py>,
        images: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let side = self.ddm.image_side();
        let mut frames = Vec::new();
        let mut count = 0;
        for (i, image) in images.try_iter()?.enumerate() {
            frames.extend(frame_of(&image?, side, &format!("image {i}"))?);
            count += 1;
        }
        let z = self.ddm.encode_batch(&frames);
        rows(py, z, count, self.ddm.z_dim())
    }

    /// The frame a feature `z` stands for: `(side, side)` float32.
    fn decode<'py>(&self, py: Python<'py>, z: Vec<f32>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.check_feature("z", &z)?;
        let side = self.ddm.image_side();
        let frame: Vec<f32> = self
            .ddm
            .decode(&z)
            .iter()
            .map(|v| v.clamp(0.0, 1.0))
            .collect();
        square(py, frame, side)
    }

    /// The predicted next feature `ẑ_{t+1}` from the features of the previous and the current
    /// frame and the input `u` held over the next period; `u_prev`, the input of the period
    /// before (zero for a system at rest), is read by a model that uses it.
    #[pyo3(signature = (z_prev, z_now, u, u_prev=None))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        z_prev: Vec<f32>,
        z_now: Vec<f32>,
        u: Vec<f64>,
        u_prev: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.check_feature("z_prev", &z_prev)?;
        self.check_feature("z_now", &z_now)?;
        let n_u = self.ddm.n_controls();
        let u_prev = u_prev.unwrap_or_else(|| vec![0.0; n_u]);
        for (name, values) in [("u", &u), ("u_prev", &u_prev)] {
            if values.len() != n_u || values.iter().any(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "{name} must hold {n_u} finite value(s), got {values:?}"
                )));
            }
        }
        Ok(PyArray1::from_vec(
            py,
            self.ddm.predict(&z_prev, &z_now, &u_prev, &u),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Model({} inputs, {}×{} frames, {} features, {} parameters)",
            self.ddm.n_controls(),
            self.ddm.image_side(),
            self.ddm.image_side(),
            self.ddm.z_dim(),
            self.ddm.n_params()
        )
    }
}

impl PyModel {
    fn check_feature(&self, name: &str, z: &[f32]) -> PyResult<()> {
        let n_z = self.ddm.z_dim();
        if z.len() != n_z || z.iter().any(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{name} must hold {n_z} finite value(s), got {}",
                z.len()
            )));
        }
        Ok(())
    }
}

/// A model's greedy NMPC controller, fed one camera image at a time: `act(image)` returns the
/// inputs to hold over the next control period. It remembers the previous frame and inputs
/// between calls; `reset()` starts a new episode.
#[pyclass(name = "Controller", module = "p2t", frozen)]
pub struct PyController {
    inner: Mutex<PixelController>,
}

#[pymethods]
impl PyController {
    /// The controller of `model` toward `target`, an image of the goal as the camera would see
    /// it. Its NMPC settings are those of the model's run (`overrides` such as
    /// `"nmpc.max_iter=50"`, the keys of the run's config.toml, change them); `seed` draws
    /// each episode's first initial plan.
    #[new]
    #[pyo3(signature = (model, target, *, seed=0, overrides=Vec::new()))]
    fn new(
        model: &PyModel,
        target: &Bound<'_, PyAny>,
        seed: u64,
        overrides: Vec<String>,
    ) -> PyResult<Self> {
        let nmpc = model.nmpc.with_overrides(&overrides).map_err(to_py)?;
        let target = match target.is_none() {
            true => None,
            false => Some(frame_of(
                target,
                model.ddm.image_side(),
                "the target image",
            )?),
        };
        let inner = PixelController::new((*model.ddm).clone(), &nmpc, target.as_deref(), seed)
            .map_err(to_py)?;
        Ok(PyController {
            inner: Mutex::new(inner),
        })
    }

    /// The inputs for the newest camera image, to hold over the next control period.
    fn act<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        let frame = frame_of(image, inner.model().image_side(), "the image")?;
        let action = inner.act(&frame).map_err(to_py)?;
        Ok(PyArray1::from_vec(py, action.torques))
    }

    /// Starts a new episode: forgets the previous frame, the last inputs and the plan.
    fn reset(&self) {
        self.inner
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .reset();
    }
}

/// `values` as a `(side, side)` array.
fn square(py: Python<'_>, values: Vec<f32>, side: usize) -> PyResult<Bound<'_, PyArray2<f32>>> {
    rows(py, values, side, side)
}

/// `values` as an `(n, width)` array.
fn rows(
    py: Python<'_>,
    values: Vec<f32>,
    n: usize,
    width: usize,
) -> PyResult<Bound<'_, PyArray2<f32>>> {
    PyArray1::from_vec(py, values).reshape([n, width])
}
