//! The errors of the node and the player.

/// Why the node or the player stopped.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// DDS, names or options could not be set up.
    #[error("{0}")]
    Setup(String),
    /// The tracker config or a component failed.
    #[error(transparent)]
    Track(#[from] rotrack_core::Error),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}
