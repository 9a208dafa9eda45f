//! p2t's errors as Python exceptions, and Python's exceptions carried through the Rust loop.
//!
//! When Python code that the loop calls raises (the environment's `step`, an interrupt that
//! `check_signals` turns into `KeyboardInterrupt`), the exception is kept in an
//! [`ErrorSlot`] and the loop sees a [`p2t::Error::External`]; when the loop returns, the
//! kept exception is raised as it was, with its type and traceback.

use std::sync::{Arc, Mutex, PoisonError};

use pyo3::exceptions::{
    PyFileNotFoundError, PyFloatingPointError, PyOSError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;

/// A p2t error as the Python exception a caller can act on: bad values and files are
/// `ValueError`, I/O failures `OSError` (`FileNotFoundError` for a missing file), non-finite
/// numbers `FloatingPointError`.
pub fn to_py(error: p2t::Error) -> PyErr {
    let message = error.to_string();
    match error {
        p2t::Error::Io { cause, .. } if cause.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(message)
        }
        p2t::Error::Io { .. } => PyOSError::new_err(message),
        p2t::Error::NonFinite(_) => PyFloatingPointError::new_err(message),
        p2t::Error::External(_) => PyRuntimeError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// [`to_py`] with `context` before the message, e.g. the run folder.
pub fn to_py_in(context: &str, error: p2t::Error) -> PyErr {
    let err = to_py(error);
    Python::attach(|py| {
        let message = err.value(py).to_string();
        let kind = err.get_type(py);
        PyErr::from_type(kind, format!("{context}: {message}"))
    })
}

/// The first Python exception raised inside a run, kept until the run returns.
#[derive(Clone, Default)]
pub struct ErrorSlot(Arc<Mutex<Option<PyErr>>>);

impl ErrorSlot {
    /// Keeps `err` (the first one wins: later ones are consequences) and returns the error the
    /// loop sees in its place.
    pub fn keep(&self, err: PyErr) -> p2t::Error {
        let message = Python::attach(|py| {
            format!(
                "{}: {}",
                err.get_type(py)
                    .name()
                    .map_or_else(|_| "exception".to_string(), |n| n.to_string()),
                err.value(py)
            )
        });
        let mut slot = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if slot.is_none() {
            *slot = Some(err);
        }
        p2t::Error::External(format!("raised in Python: {message}"))
    }

    /// Whether an exception is kept.
    pub fn is_set(&self) -> bool {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .is_some()
    }

    /// The kept exception, if any.
    pub fn take(&self) -> Option<PyErr> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).take()
    }

    /// The outcome of work that may have called Python: the kept exception if Python raised,
    /// otherwise `result` with its error in `context`.
    pub fn finish<T>(&self, context: &str, result: p2t::Result<T>) -> PyResult<T> {
        match (self.take(), result) {
            (Some(err), _) => Err(err),
            (None, Ok(value)) => Ok(value),
            (None, Err(e)) => Err(to_py_in(context, e)),
        }
    }
}
