//! The library's error type: variants a caller can act on, messages that name the problem.

use std::path::PathBuf;

/// Everything that can go wrong inside the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter or input value is outside what the method accepts.
    #[error("{0}")]
    Invalid(String),
    /// A number became NaN or infinite; it is reported, never propagated.
    #[error("non-finite value: {0}")]
    NonFinite(String),
    /// A file could not be parsed.
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A file could not be read or written. The cause is part of the message (not a separate
    /// `source`), so an error chain prints it once.
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A stored file (checkpoint, dataset) is inconsistent with what it claims to hold.
    #[error("{path}: {message}")]
    Corrupt { path: PathBuf, message: String },
    /// A system asked for a capability it does not have (a settable state, angles, a pose
    /// renderer): those are optional parts of [`crate::env::Env`].
    #[error("{0}")]
    Unsupported(String),
    /// A run, dataset or model names a system this process cannot make again: one defined
    /// outside p2t, whose maker must hand the loop its `Env` itself.
    #[error(
        "system '{name}' was made by {maker}, not by p2t: it cannot be recreated here; \
         continue it from the program that defines it (pass its Env to p2t::learn::learn)"
    )]
    CannotRecreate { name: String, maker: String },
    /// Something outside p2t failed or stopped the work: a system's own code reported an
    /// error (a Python environment raised, a rig's driver failed), or the program hosting the
    /// loop asked it to stop (an interrupt). The message names which.
    #[error("{0}")]
    External(String),
}

/// The library's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`Error::Invalid`] from anything printable.
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid(message.into())
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause: source,
        }
    }
}
