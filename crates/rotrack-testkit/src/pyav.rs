//! The independent H.264 codec of the video tests: a Python with PyAV (`scripts/video-venv.sh`).

use std::path::PathBuf;

/// The variable naming the Python with PyAV.
pub const PYAV_ENV: &str = "ROTRACK_PYAV_PYTHON";

/// The Python interpreter with PyAV from [`PYAV_ENV`]; `None` after a `SKIP` line when it is not
/// set, and a panic (the test fails) when it is not set under `ROTRACK_REQUIRE_PYTHON=1` (CI).
pub fn pyav_python() -> Option<PathBuf> {
    match std::env::var_os(PYAV_ENV) {
        Some(p) if !p.is_empty() => Some(PathBuf::from(p)),
        _ => {
            let why =
                format!("video tests against PyAV: {PYAV_ENV} is not set (scripts/video-venv.sh)");
            if std::env::var("ROTRACK_REQUIRE_PYTHON").as_deref() == Ok("1") {
                panic!("{why} (ROTRACK_REQUIRE_PYTHON=1)");
            }
            rotrack_core::skip!("{why}");
            None
        }
    }
}

/// The codec script (`crates/rotrack-video/tests/pyav_codec.py`: `encode`, `decode`).
pub fn pyav_codec_script() -> PathBuf {
    crate::shared::workspace_root().join("crates/rotrack-video/tests/pyav_codec.py")
}
