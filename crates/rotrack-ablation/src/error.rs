//! The error of the ablation runner, its report and calibration.

/// Errors of the ablation runner.
#[derive(Debug, thiserror::Error)]
pub enum AblationError {
    /// A pipeline or I/O error.
    #[error(transparent)]
    Core(#[from] rotrack_core::Error),
    /// An evaluation error.
    #[error(transparent)]
    Eval(#[from] rotrack_eval::EvalError),
    /// Writing the report.
    #[error("{path}: {message}")]
    Report {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The plan is wrong (a config index outside it).
    #[error("ablation: {0}")]
    Plan(String),
    /// Calibration could not be done.
    #[error("calibration: {0}")]
    Calibration(String),
}

/// Result with [`AblationError`].
pub type Result<T, E = AblationError> = std::result::Result<T, E>;
