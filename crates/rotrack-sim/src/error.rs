//! The simulator's error type.

use std::path::PathBuf;

/// Everything that can go wrong while loading a scenario or writing a sequence.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario file that does not parse, has an unknown field or an out-of-range value.
    #[error("scenario {}: {message}", path.display())]
    Scenario {
        /// The scenario file (or `<inline>`).
        path: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
    /// An I/O error on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An error from the shared readers and writers (image encoding).
    #[error(transparent)]
    Core(#[from] rotrack_core::Error),
}

impl SimError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SimError::Io {
            path: path.into(),
            source,
        }
    }

    /// A scenario problem in `path`.
    pub fn scenario(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        SimError::Scenario {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Result with [`SimError`].
pub type Result<T, E = SimError> = std::result::Result<T, E>;
