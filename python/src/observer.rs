//! Progress for a Python user: the loop's own progress display, on the terminal when Python's
//! standard error is one and as lines through `sys.stderr` otherwise (a notebook shows those,
//! not the process's standard error), and Ctrl-C checked at every progress point.

use pyo3::exceptions::PyException;
use pyo3::prelude::*;

use p2t::learn::{Event, Observer, Quiet};
use p2t::progress::{LineSink, ProgressDisplay, RunProgress};

use crate::errors::ErrorSlot;

/// The observer of a run started from Python.
pub struct PyObserver {
    inner: Box<dyn Observer>,
    errors: ErrorSlot,
}

impl PyObserver {
    /// Progress labelled `label` (shown unless `quiet`), interrupts kept in `errors`.
    pub fn new(label: String, quiet: bool, errors: ErrorSlot) -> PyResult<Self> {
        let inner: Box<dyn Observer> = if quiet {
            Box::new(Quiet)
        } else {
            Box::new(RunProgress::new(label, display(&errors)?))
        };
        Ok(PyObserver { inner, errors })
    }
}

impl Observer for PyObserver {
    fn on(&mut self, event: Event<'_>) {
        self.inner.on(event);
    }

    /// Python's signal handlers run here: Ctrl-C becomes a `KeyboardInterrupt`, kept and
    /// raised when the loop returns. An interrupt that surfaced elsewhere (while a progress
    /// line was written) stops the run here too.
    fn proceed(&mut self) -> p2t::Result<()> {
        if self.errors.is_set() {
            return Err(p2t::Error::External(
                "stopped by an exception raised in Python".into(),
            ));
        }
        Python::attach(|py| py.check_signals()).map_err(|e| self.errors.keep(e))
    }
}

/// Bars when Python writes to a terminal, lines through `sys.stderr` otherwise (an interrupt
/// raised while writing one is kept in `errors`).
pub fn display(errors: &ErrorSlot) -> PyResult<ProgressDisplay> {
    Python::attach(|py| {
        let stderr = py.import("sys")?.getattr("stderr")?;
        let terminal = !stderr.is_none()
            && stderr
                .call_method0("isatty")
                .and_then(|t| t.extract::<bool>())
                .unwrap_or(false);
        let errors = errors.clone();
        Ok(if terminal {
            ProgressDisplay::auto()
        } else {
            ProgressDisplay::LinesTo(LineSink::new(move |line| write_line(&errors, line)))
        })
    })
}

/// Writes `line` to Python's `sys.stderr`. A line that cannot be written is dropped, as a
/// progress line on a closed stream would be; but an interrupt that Python raises during the
/// write (Ctrl-C while it waits on the stream) is kept in `errors`, not lost with the line.
pub fn write_line(errors: &ErrorSlot, line: &str) {
    Python::attach(|py| {
        let written = py.import("sys").and_then(|sys| {
            let stderr = sys.getattr("stderr")?;
            if !stderr.is_none() {
                stderr.call_method1("write", (format!("{line}\n"),))?;
                stderr.call_method0("flush")?;
            }
            Ok(())
        });
        if let Err(err) = written {
            if !err.is_instance_of::<PyException>(py) {
                errors.keep(err);
            }
        }
    });
}
