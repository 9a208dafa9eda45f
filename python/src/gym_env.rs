//! A Gymnasium environment seen through its own camera: the [`Env`] that lets p2t's loop learn
//! any environment that renders `rgb_array` frames and takes a continuous `Box` action.
//!
//! The learner reads the rendered frames only, never the observation vector, which is kept
//! as the "true state" for the records (test-episode CSVs, datasets), as p2t's arms keep
//! theirs.
//!
//! **Frame skip.** One decision is held for `frame_skip` environment steps, and only the
//! decision's frames are rendered: Pendulum-v1 steps 0.05 s, the method's period is 0.2 s.
//! A decision's reward is the sum of its steps' rewards, so an episode's return is the
//! environment's own.
//!
//! **Episode ends.** p2t records episodes of a fixed number of decisions. The loop checks
//! before it starts that they fit the environment's time limit (`max_episode_steps`); a
//! truncation at the end of a decision ends the episode, and stepping on after it is an
//! error, as is a truncation inside a decision. A termination (the task's own end, e.g.
//! reaching a goal) makes the rest of the episode absorbing: the environment is not stepped
//! again, the frame stays, and the remaining decisions earn 0.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rand::RngCore;

use p2t::env::{Env, Measure, Step, SystemSpec};

use crate::errors::ErrorSlot;
use crate::images::{array_shape, frame_of, shape_text};

/// The maker recorded in a run's spec: a run with it is recreated from its `params.id`.
pub const GYMNASIUM_MAKER: &str = "gymnasium";

/// What the learner is told to aim at: an image of the goal, or a function that puts the
/// environment into the goal and returns its frame.
pub enum Target<'py> {
    Image(Bound<'py, PyAny>),
    Function(Bound<'py, PyAny>),
}

/// How to view an environment: what the caller chose beyond the environment itself.
pub struct View {
    /// Environment steps per decision.
    pub frame_skip: usize,
    /// Side of the learner's frames, pixels.
    pub image_side: usize,
    /// Seconds per environment step, if the environment does not say (`unwrapped.dt`).
    pub dt: Option<f64>,
    /// Seconds per decision as a run recorded it (continuing a run), which then wins over
    /// the environment's step duration.
    pub decision_dt: Option<f64>,
    /// The return that counts as success, if any.
    pub success_at: Option<f64>,
    /// Pixels by which the camera's frames are blurred before the PCA sees them (its spec's
    /// `frame_blur`; 0 for none).
    pub frame_blur: f32,
}

/// A Gymnasium environment as an [`Env`].
pub struct GymEnv {
    env: Py<PyAny>,
    spec: SystemSpec,
    frame_skip: usize,
    /// Shape and dtype of an action, from the action space.
    action_shape: Vec<usize>,
    action_dtype: Py<PyAny>,
    /// The environment's time limit in steps, if it has one.
    max_episode_steps: Option<usize>,
    /// Width of the observation kept as the state (0: not a flat numeric observation).
    state_dim: usize,
    /// Shape of the rendered images; the target image must match it.
    camera_shape: Vec<usize>,
    /// The camera image of the goal, kept so that the frame can be made at another side
    /// (none where the caller gave no goal: the learner steers by the reward alone).
    target_image: Option<Py<PyAny>>,
    frame: Vec<f32>,
    target: Option<Vec<f32>>,
    state: Vec<f64>,
    /// Steps since the last reset.
    steps: usize,
    terminated: bool,
    truncated: bool,
    errors: ErrorSlot,
}

impl GymEnv {
    /// Checks `env` (render mode, action space, camera, target) and builds its spec. Nothing
    /// of the environment's episodes is drawn yet: it is reset once, with seed 0, to see the
    /// first frame's shape and to render the target.
    pub fn new(
        env: &Bound<'_, PyAny>,
        target: Option<Target<'_>>,
        view: &View,
        errors: ErrorSlot,
    ) -> PyResult<Self> {
        let py = env.py();
        check_render_mode(env)?;
        if view.frame_skip == 0 {
            return Err(PyValueError::new_err(
                "frame_skip must be at least 1, got 0",
            ));
        }
        let (u_max, action_shape, action_dtype) = action_limits(env)?;
        let (name, id, kwargs) = identity(env)?;
        let max_episode_steps = time_limit(env)?;
        let dt = match view.decision_dt {
            Some(dt) => dt,
            None => step_seconds(env, view.dt)? * view.frame_skip as f64,
        };

        env.call_method("reset", (), Some(&seed_kwargs(py, 0)?))?;
        let first = env.call_method0("render")?;
        let camera_shape = array_shape(&first)?;
        let target_image = match target {
            Some(Target::Image(image)) => Some(image),
            Some(Target::Function(f)) => Some(f.call1((env,))?),
            None => None,
        };
        let target = match &target_image {
            Some(image) => {
                let target_shape = array_shape(image)?;
                if target_shape != camera_shape {
                    return Err(PyValueError::new_err(format!(
                        "the target image has shape {}, but {name} renders images of shape \
                         {}: pass an image as env.render() returns it",
                        shape_text(&target_shape),
                        shape_text(&camera_shape)
                    )));
                }
                Some(frame_of(image, view.image_side, "the target image")?)
            }
            None => None,
        };
        let first_frame = frame_of(&first, view.image_side, "a rendered frame")?;
        let state_dim = observation_width(env)?;

        let mut params = toml::Table::new();
        params.insert("frame_skip".into(), (view.frame_skip as i64).into());
        if let Some(id) = id {
            params.insert("id".into(), id.into());
        }
        if !kwargs.is_empty() {
            params.insert("kwargs".into(), toml::Value::Table(kwargs));
        }
        let spec = SystemSpec {
            name,
            maker: GYMNASIUM_MAKER.into(),
            n_controls: u_max.len(),
            u_max,
            dt,
            steps_per_decision: view.frame_skip,
            image_side: view.image_side,
            measure: Measure::Return {
                success_at: view.success_at,
            },
            frame_blur: view.frame_blur,
            params,
        };
        spec.validate().map_err(|e| {
            PyValueError::new_err(format!("the environment cannot be learned: {e}"))
        })?;
        Ok(GymEnv {
            env: env.clone().unbind(),
            frame_skip: view.frame_skip,
            action_shape,
            action_dtype,
            max_episode_steps,
            state_dim,
            camera_shape,
            target_image: target_image.map(Bound::unbind),
            frame: first_frame,
            target,
            state: vec![0.0; state_dim],
            spec,
            steps: 0,
            terminated: false,
            truncated: false,
            errors,
        })
    }

    /// The environment's time limit in steps, if it has one.
    pub fn max_episode_steps(&self) -> Option<usize> {
        self.max_episode_steps
    }

    /// Adopts the camera (frame side, blur) and measure a configuration chose (`--set
    /// system.image_side=…`): the target frame is made again at the new side.
    pub fn set_view(&mut self, configured: &SystemSpec) -> PyResult<()> {
        let image_side = configured.image_side;
        if image_side != self.spec.image_side {
            if let Some(image) = &self.target_image {
                self.target = Some(Python::attach(|py| {
                    frame_of(image.bind(py), image_side, "the target image")
                })?);
            }
            self.spec.image_side = image_side;
        }
        self.spec.measure = configured.measure.clone();
        self.spec.frame_blur = configured.frame_blur;
        Ok(())
    }

    /// The current frame of the environment's camera.
    fn render_frame(&self, py: Python<'_>) -> PyResult<Vec<f32>> {
        let image = self.env.bind(py).call_method0("render")?;
        let shape = array_shape(&image)?;
        if shape != self.camera_shape {
            return Err(PyValueError::new_err(format!(
                "{} rendered an image of shape {} after rendering {}",
                self.spec.name,
                shape_text(&shape),
                shape_text(&self.camera_shape)
            )));
        }
        frame_of(&image, self.spec.image_side, "a rendered frame")
    }

    /// Keeps the observation as the recorded state, where it is a flat numeric vector.
    fn keep_observation(&mut self, observation: &Bound<'_, PyAny>) -> PyResult<()> {
        if self.state_dim > 0 {
            let np = observation.py().import("numpy")?;
            let flat = np
                .call_method1("asarray", (observation, "float64"))?
                .call_method0("ravel")?;
            let values: Vec<f64> = flat.call_method0("tolist")?.extract()?;
            if values.len() == self.state_dim {
                self.state = values;
            }
        }
        Ok(())
    }

    /// One decision: `inputs` held for `frame_skip` steps (fewer if the episode terminates);
    /// its reward, and whether the environment terminated the episode.
    fn step_py(&mut self, py: Python<'_>, inputs: &[f64]) -> PyResult<(f64, bool)> {
        if self.truncated {
            return Err(PyValueError::new_err(format!(
                "{} was truncated after {} steps, and the episode asks for more: episode_steps \
                 or test_steps × frame_skip exceed its time limit",
                self.spec.name, self.steps
            )));
        }
        if self.terminated {
            return Err(PyValueError::new_err(format!(
                "{} terminated its episode after {} steps, and was stepped again",
                self.spec.name, self.steps
            )));
        }
        let np = py.import("numpy")?;
        let action = np
            .call_method1("asarray", (inputs.to_vec(), self.action_dtype.bind(py)))?
            .call_method1("reshape", (PyTuple::new(py, &self.action_shape)?,))?;
        let env = self.env.bind(py).clone();
        let mut reward = 0.0;
        for k in 0..self.frame_skip {
            let outcome = env.call_method1("step", (&action,))?;
            let (observation, r, terminated, truncated, _info): (
                Bound<'_, PyAny>,
                f64,
                bool,
                bool,
                Bound<'_, PyAny>,
            ) = outcome.extract().map_err(|_| {
                PyTypeError::new_err(
                    "env.step() must return (observation, reward, terminated, truncated, info)",
                )
            })?;
            self.steps += 1;
            reward += r;
            self.keep_observation(&observation)?;
            if terminated {
                self.terminated = true;
                break;
            }
            if truncated {
                if k + 1 < self.frame_skip {
                    return Err(PyValueError::new_err(format!(
                        "{} was truncated after {} steps, inside a decision of {} steps: make \
                         the episodes' decisions × frame_skip fit its time limit",
                        self.spec.name, self.steps, self.frame_skip
                    )));
                }
                self.truncated = true;
            }
        }
        self.frame = self.render_frame(py)?;
        Ok((reward, self.terminated))
    }
}

impl Env for GymEnv {
    fn spec(&self) -> &SystemSpec {
        &self.spec
    }

    /// Gymnasium's own seeded reset, its seed drawn from the episode's stream, so that every
    /// episode is reproducible by the run's seed.
    fn reset(&mut self, rng: &mut dyn RngCore) -> p2t::Result<()> {
        let seed = rng.next_u32();
        let errors = self.errors.clone();
        Python::attach(|py| -> PyResult<()> {
            let outcome =
                self.env
                    .bind(py)
                    .call_method("reset", (), Some(&seed_kwargs(py, seed)?))?;
            let (observation, _info): (Bound<'_, PyAny>, Bound<'_, PyAny>) = outcome
                .extract()
                .map_err(|_| PyTypeError::new_err("env.reset() must return (observation, info)"))?;
            self.steps = 0;
            self.terminated = false;
            self.truncated = false;
            self.keep_observation(&observation)?;
            self.frame = self.render_frame(py)?;
            Ok(())
        })
        .map_err(|e| errors.keep(e))
    }

    fn step(&mut self, inputs: &[f64]) -> p2t::Result<Step> {
        if inputs.len() != self.spec.n_controls || inputs.iter().any(|u| !u.is_finite()) {
            return Err(p2t::Error::invalid(format!(
                "{} takes {} finite input(s), got {inputs:?}",
                self.spec.name, self.spec.n_controls
            )));
        }
        let applied: Vec<f64> = inputs
            .iter()
            .zip(&self.spec.u_max)
            .map(|(&u, &limit)| u.clamp(-limit, limit))
            .collect();
        let errors = self.errors.clone();
        let (reward, terminated) =
            Python::attach(|py| self.step_py(py, &applied)).map_err(|e| errors.keep(e))?;
        Ok(Step {
            applied,
            reward,
            terminated,
        })
    }

    fn render(&self) -> Vec<f32> {
        self.frame.clone()
    }

    fn target_frame(&self) -> Option<Vec<f32>> {
        self.target.clone()
    }

    fn state(&self) -> Option<&[f64]> {
        (self.state_dim > 0).then_some(self.state.as_slice())
    }
}

fn seed_kwargs(py: Python<'_>, seed: u32) -> PyResult<Bound<'_, PyDict>> {
    let kwargs = PyDict::new(py);
    kwargs.set_item("seed", seed)?;
    Ok(kwargs)
}

/// p2t learns from frames: the environment must render them as arrays.
fn check_render_mode(env: &Bound<'_, PyAny>) -> PyResult<()> {
    let mode = env.getattr("render_mode")?;
    let mode_text: Option<String> = mode.extract().ok();
    if mode_text.as_deref() != Some("rgb_array") {
        return Err(PyValueError::new_err(format!(
            "p2t learns from the environment's frames: make it with render_mode=\"rgb_array\" \
             (gymnasium.make(id, render_mode=\"rgb_array\")); this one has render_mode={}",
            mode.repr()?
        )));
    }
    Ok(())
}

/// The symmetric limits `u_max` of a continuous `Box` action space, its shape and dtype.
fn action_limits(env: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<usize>, Py<PyAny>)> {
    let py = env.py();
    let space = env.getattr("action_space")?;
    let box_type = py.import("gymnasium.spaces")?.getattr("Box")?;
    if !space.is_instance(&box_type)? {
        return Err(PyTypeError::new_err(format!(
            "p2t controls continuous inputs: the action space must be a gymnasium.spaces.Box, \
             got {}",
            space.repr()?
        )));
    }
    let dtype = space.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if kind != "f" {
        return Err(PyTypeError::new_err(format!(
            "p2t controls continuous inputs: the action space's dtype must be a float, got {}",
            dtype.str()?
        )));
    }
    let shape: Vec<usize> = space.getattr("shape")?.extract()?;
    let flat = |name: &str| -> PyResult<Vec<f64>> {
        space
            .getattr(name)?
            .call_method1("astype", ("float64",))?
            .call_method0("ravel")?
            .call_method0("tolist")?
            .extract()
    };
    let (low, high) = (flat("low")?, flat("high")?);
    if low.is_empty() {
        return Err(PyValueError::new_err(
            "the action space has no dimensions: there is nothing to control",
        ));
    }
    let symmetric = low
        .iter()
        .zip(&high)
        .all(|(&l, &h)| h.is_finite() && h > 0.0 && l == -h);
    if !symmetric {
        return Err(PyValueError::new_err(format!(
            "p2t's inputs lie in symmetric, finite limits ±u_max, but the action space is {}: \
             wrap the environment in gymnasium.wrappers.RescaleAction(env, min_action=-1.0, \
             max_action=1.0)",
            space.repr()?
        )));
    }
    Ok((high, shape, dtype.unbind()))
}

/// The environment's name (its registered id, or its class), the id that recreates it, and
/// the keyword arguments it was made with (those TOML can hold).
fn identity(env: &Bound<'_, PyAny>) -> PyResult<(String, Option<String>, toml::Table)> {
    let spec = env.getattr("spec")?;
    if spec.is_none() {
        let class = env.getattr("unwrapped")?.get_type().name()?.to_string();
        return Ok((class, None, toml::Table::new()));
    }
    let id: String = spec.getattr("id")?.extract()?;
    let mut kwargs = toml::Table::new();
    let given = spec.getattr("kwargs")?;
    let given = given.cast::<PyDict>()?;
    let mut unrecorded = Vec::new();
    for (key, value) in given.iter() {
        let key: String = key.extract()?;
        if key == "render_mode" {
            continue;
        }
        match toml_value(&value) {
            Some(v) => {
                kwargs.insert(key, v);
            }
            None => unrecorded.push(toml::Value::String(key)),
        }
    }
    if !unrecorded.is_empty() {
        // Recreating from the id would give another environment: say so when it is tried.
        kwargs.insert("_unrecorded".into(), toml::Value::Array(unrecorded));
    }
    Ok((id.clone(), Some(id), kwargs))
}

/// A Python value as TOML, where TOML can hold it (numbers, strings, booleans, lists, dicts).
fn toml_value(value: &Bound<'_, PyAny>) -> Option<toml::Value> {
    if let Ok(b) = value.extract::<bool>() {
        return Some(b.into());
    }
    if let Ok(i) = value.extract::<i64>() {
        return Some(i.into());
    }
    if let Ok(f) = value.extract::<f64>() {
        return Some(f.into());
    }
    if let Ok(s) = value.extract::<String>() {
        return Some(s.into());
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in dict.iter() {
            table.insert(k.extract::<String>().ok()?, toml_value(&v)?);
        }
        return Some(toml::Value::Table(table));
    }
    if let Ok(items) = value.extract::<Vec<Bound<'_, PyAny>>>() {
        return items
            .iter()
            .map(toml_value)
            .collect::<Option<Vec<_>>>()
            .map(toml::Value::Array);
    }
    None
}

/// `env.spec.max_episode_steps`, if the environment has a time limit.
fn time_limit(env: &Bound<'_, PyAny>) -> PyResult<Option<usize>> {
    let spec = env.getattr("spec")?;
    if spec.is_none() {
        return Ok(None);
    }
    spec.getattr("max_episode_steps")?.extract()
}

/// Seconds per environment step: `given`, else the environment's own `unwrapped.dt`, else
/// one over its `metadata["render_fps"]`.
fn step_seconds(env: &Bound<'_, PyAny>, given: Option<f64>) -> PyResult<f64> {
    let valid = |dt: f64| dt.is_finite() && dt > 0.0;
    if let Some(dt) = given {
        if !valid(dt) {
            return Err(PyValueError::new_err(format!(
                "dt must be a positive number of seconds, got {dt}"
            )));
        }
        return Ok(dt);
    }
    let unwrapped = env.getattr("unwrapped")?;
    if let Ok(dt) = unwrapped.getattr("dt").and_then(|d| d.extract::<f64>()) {
        if valid(dt) {
            return Ok(dt);
        }
    }
    let fps = env
        .getattr("metadata")
        .and_then(|m| m.get_item("render_fps"))
        .and_then(|f| f.extract::<f64>());
    match fps {
        Ok(fps) if valid(fps) => Ok(1.0 / fps),
        _ => Err(PyValueError::new_err(
            "the environment names no step duration (no unwrapped.dt, no metadata[\"render_fps\"]): \
             pass dt=, seconds per environment step",
        )),
    }
}

/// Width of the observation kept as the state: the size of a numeric `Box` observation
/// space, else 0.
fn observation_width(env: &Bound<'_, PyAny>) -> PyResult<usize> {
    let py = env.py();
    let space = env.getattr("observation_space")?;
    let box_type = py.import("gymnasium.spaces")?.getattr("Box")?;
    if !space.is_instance(&box_type)? {
        return Ok(0);
    }
    let shape: Vec<usize> = space.getattr("shape")?.extract()?;
    let size: usize = shape.iter().product();
    // An image observation is not a state worth recording beside every frame.
    Ok(if shape.len() == 1 { size } else { 0 })
}
