//! The error of the tuner.

/// Errors of `rotrack tune`.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// A pipeline, config or I/O error.
    #[error(transparent)]
    Core(#[from] rotrack_core::Error),
    /// The search space file is wrong: the file, the key (dotted path) and what is wrong.
    #[error("{file}: `{key}`: {message}")]
    Space {
        /// The space file.
        file: String,
        /// The dotted key (`associator.match_thresh`), or empty for the whole file.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The study cannot start or go on (no sequences, a sequence without ground truth, a trial
    /// result that does not belong to the study, ...).
    #[error("tune: {0}")]
    Study(String),
    /// Writing a plot (the ablation report's PNG writer).
    #[error(transparent)]
    Plot(#[from] rotrack_ablation::AblationError),
    /// Writing an output file.
    #[error("{path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Result with [`TuneError`].
pub type Result<T, E = TuneError> = std::result::Result<T, E>;
