//! The error type of model resolution and inference.

use std::path::PathBuf;

/// Result with [`InferError`].
pub type Result<T, E = InferError> = std::result::Result<T, E>;

/// Everything that can go wrong while finding, loading or running a model.
#[derive(Debug, thiserror::Error)]
pub enum InferError {
    /// No file for the model was found in any searched place.
    #[error("model `{name}` not found; searched: {}{hint}", join_paths(searched))]
    ModelNotFound {
        /// The model name or path from the config.
        name: String,
        /// Every place that was looked at, in order.
        searched: Vec<PathBuf>,
        /// What the user can do (e.g. run `rotrack models fetch`), with a leading separator.
        hint: String,
    },
    /// A model file whose sha256 is not one of the accepted ones.
    #[error("{}: sha256 {actual} does not match the expected {}", path.display(), expected.join(" or "))]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The accepted hashes (lowercase hex).
        expected: Vec<String>,
        /// The hash of the file.
        actual: String,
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
    /// The backend could not parse or prepare the model (truncated file, unsupported operator, ...).
    #[error("{backend}: cannot load model {}: {message}", path.display())]
    InvalidModel {
        /// The backend kind.
        backend: String,
        /// The model file.
        path: PathBuf,
        /// The backend's explanation.
        message: String,
    },
    /// Inputs that do not match the model's signature (name, rank or fixed dimension).
    #[error("bad input `{input}`: {message}")]
    BadInput {
        /// The input name.
        input: String,
        /// What is wrong.
        message: String,
    },
    /// A tensor whose data length does not match its shape.
    #[error("tensor of shape {shape:?} needs {expected} values, got {actual}")]
    TensorSize {
        /// The shape.
        shape: Vec<usize>,
        /// The product of the shape.
        expected: usize,
        /// The data length.
        actual: usize,
    },
    /// A backend that cannot be used here (library missing, built without its feature, ...).
    #[error("backend `{backend}` is unavailable: {message}")]
    Unavailable {
        /// The backend kind.
        backend: String,
        /// Why.
        message: String,
    },
    /// A failure while running the model.
    #[error("{backend}: inference failed: {message}")]
    Run {
        /// The backend kind.
        backend: String,
        /// The backend's explanation.
        message: String,
    },
    /// Downloading or unpacking a model from an upstream source failed.
    #[error("fetching `{name}` from {source_desc}: {message}")]
    Fetch {
        /// The model name.
        name: String,
        /// The source (URL or package).
        source_desc: String,
        /// What went wrong.
        message: String,
    },
}

fn join_paths(paths: &[PathBuf]) -> String {
    if paths.is_empty() {
        return "(nothing)".into();
    }
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

impl InferError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        InferError::Io {
            path: path.into(),
            source,
        }
    }

    /// Wraps this error as a core error naming the component (e.g. `detector yolox`).
    pub fn into_core(self, component: impl Into<String>) -> rotrack_core::Error {
        rotrack_core::Error::plugin(component, self)
    }
}
