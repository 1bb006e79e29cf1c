//! The engine's own error, turned into the backend error at the backend boundary.

/// What can go wrong inside the engine; turned into `rotrack_infer::InferError` at the backend boundary.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The file cannot be used as a whole (not ONNX, no graph, unsupported element type...).
    #[error("{0}")]
    Model(String),
    /// One node cannot be run (unsupported operator or attribute, shapes that do not fit).
    #[error("{node}: {message}")]
    Node {
        /// The node, by operator and name.
        node: String,
        /// What is wrong.
        message: String,
    },
}
