//! The error type of the evaluation crate.

use std::path::PathBuf;

/// Result with [`EvalError`].
pub type Result<T, E = EvalError> = std::result::Result<T, E>;

/// Everything that can go wrong while reading or evaluating tracking results.
///
/// Every variant names where the problem is: a file and line, or a sequence.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A malformed or inadmissible row of a ground-truth or results file.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file (or `<gt>` / `<results>` for rows given in memory).
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong, naming the field.
        message: String,
    },
    /// An I/O error on a named file or folder.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A problem with a whole sequence (e.g. an unreadable `seqinfo.ini`).
    #[error("sequence {sequence}: {message}")]
    Sequence {
        /// The sequence name.
        sequence: String,
        /// What is wrong.
        message: String,
    },
    /// A 3D point record that cannot be scored.
    #[error("3D point of track {id} on frame {frame}: {message}")]
    Point {
        /// 1-based frame.
        frame: u32,
        /// Track id.
        id: u64,
        /// What is wrong.
        message: String,
    },
    /// Reading a ground-truth file through the readers (`rotrack-mot`, `rotrack-rgbd`) (e.g. `gt/points.csv`); the message names
    /// the file.
    #[error(transparent)]
    Read(#[from] rotrack_core::Error),
}

impl EvalError {
    /// A parse error at `path:line`.
    pub fn parse(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        EvalError::Parse {
            path: path.into(),
            line,
            message: message.into(),
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EvalError::Io {
            path: path.into(),
            source,
        }
    }
}
