//! The Python exception of the package and how Rust errors become it.

use pyo3::prelude::*;

pyo3::create_exception!(
    rotrack,
    RotrackError,
    pyo3::exceptions::PyException,
    "An error reported by the Rust library (bad config, bad frame, unreadable file); the message \
     is the library's."
);

/// The message of a Rust error with its chain of causes (as the CLI prints them), each cause
/// appended unless the message already contains it.
pub(crate) fn message(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let s = c.to_string();
        if !text.contains(&s) {
            text.push_str(": ");
            text.push_str(&s);
        }
        cause = c.source();
    }
    // A wheel without the ONNX engines has no backend kind: say how to get them.
    if !cfg!(feature = "engines") && text.contains("unknown kind") && text.contains("backend") {
        text.push_str(
            " (this rotrack wheel was built without the ONNX engines; reinstall it with \
             MATURIN_PEP517_ARGS=\"--features engines\" pip install ./crates/rotrack-py)",
        );
    }
    text
}

/// A Rust error as a `rotrack.RotrackError` with the same message.
pub(crate) fn to_py(e: impl std::error::Error + 'static) -> PyErr {
    RotrackError::new_err(message(&e))
}
