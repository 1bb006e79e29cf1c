//! A missing ONNX Runtime library is a clear error, never a panic.

use std::path::PathBuf;

use rotrack_infer::{BackendLoader, InferError};
use rotrack_infer_ort::{library_path, OrtConfig, OrtLoader};

#[test]
fn a_missing_library_is_reported_as_unavailable() {
    let cfg = OrtConfig {
        spin_wait: None,
        threads: 1,
        library: Some(PathBuf::from("/nonexistent/libonnxruntime.so")),
        ..Default::default()
    };
    let e = library_path(&cfg).unwrap_err();
    assert!(matches!(e, InferError::Unavailable { .. }), "{e}");
    assert!(
        e.to_string().contains("/nonexistent/libonnxruntime.so"),
        "{e}"
    );
    // Through the loader as well (this test binary never loads a real library).
    let model = tempfile::NamedTempFile::new().unwrap();
    let e = OrtLoader::new(cfg).load(model.path()).err().unwrap();
    assert!(matches!(e, InferError::Unavailable { .. }), "{e}");
}

#[test]
fn a_file_that_is_not_a_library_is_an_error() {
    let fake = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(fake.path(), b"not a shared object").unwrap();
    let model = tempfile::NamedTempFile::new().unwrap();
    let cfg = OrtConfig {
        spin_wait: None,
        threads: 1,
        library: Some(fake.path().to_path_buf()),
        ..Default::default()
    };
    let e = OrtLoader::new(cfg).load(model.path()).err().unwrap();
    assert!(matches!(e, InferError::Unavailable { .. }), "{e}");
}
