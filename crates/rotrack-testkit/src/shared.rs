//! The shared reference data folder and the skip-or-fail rule for tests that need it, and the
//! ONNX Runtime library check of the tests that run it.

use std::path::{Path, PathBuf};

/// The variable naming the shared data folder.
pub const SHARED_ENV: &str = "ROTRACK_SHARED";

/// The variable that, set to `1`, makes missing shared data a test failure instead of a skip.
pub const REQUIRE_SHARED_ENV: &str = "ROTRACK_REQUIRE_SHARED";

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shared data folder: `$ROTRACK_SHARED`, else `shared/` beside the checkout. It may not exist.
pub fn shared_dir() -> PathBuf {
    std::env::var_os(SHARED_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("../shared"))
}

/// Whether `ROTRACK_REQUIRE_SHARED=1` is set (CI sets it: there, a test that cannot find its
/// shared data fails instead of passing as a skip).
pub fn require_shared() -> bool {
    std::env::var_os(REQUIRE_SHARED_ENV).is_some_and(|v| v == "1")
}

/// Reports that a test cannot run for lack of shared data: a `SKIP: <reason>` line on stderr, or,
/// under `ROTRACK_REQUIRE_SHARED=1`, a panic with the reason (the test fails).
pub fn skip_or_fail(reason: &str) {
    if require_shared() {
        panic!("{reason} ({REQUIRE_SHARED_ENV}=1: missing shared data is a failure)");
    }
    rotrack_core::skip!("{reason}");
}

/// The shared data folder when it holds `testdata/`; otherwise `None` after [`skip_or_fail`]
/// naming `what` (a panic under `ROTRACK_REQUIRE_SHARED=1`).
pub fn shared_or_skip(what: &str) -> Option<PathBuf> {
    let dir = shared_dir();
    if dir.join("testdata").is_dir() {
        Some(dir)
    } else {
        skip_or_fail(&format!(
            "{what}: shared test data not found at {} (set {SHARED_ENV})",
            dir.display()
        ));
        None
    }
}

/// The ONNX Runtime library `ORT_DYLIB_PATH` names, when it is a file (`scripts/install-ort.sh`
/// installs it; `scripts/test.sh` sets it).
pub fn ort_library() -> Option<PathBuf> {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .filter(|p| p.is_file())
}

/// Whether the ONNX Runtime library is there ([`ort_library`]); when not, a `SKIP: <what>: ...`
/// line on stderr says so.
pub fn ort_library_or_skip(what: &str) -> bool {
    let found = ort_library().is_some();
    if !found {
        rotrack_core::skip!("{what}: ORT_DYLIB_PATH unset or missing (run scripts/install-ort.sh)");
    }
    found
}

/// The shared data folder when every one of `files` (paths relative to it) exists; otherwise
/// `None` after [`skip_or_fail`] naming `what` and the first missing file.
pub fn shared_files_or_skip(what: &str, files: &[&str]) -> Option<PathBuf> {
    let dir = shared_dir();
    match files.iter().find(|f| !dir.join(f).exists()) {
        None => Some(dir),
        Some(missing) => {
            skip_or_fail(&format!(
                "{what}: shared {missing} not found at {} (set {SHARED_ENV})",
                dir.display()
            ));
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The environment is the process's: these checks only read it, and what they assert holds
    // with and without ROTRACK_SHARED / ROTRACK_REQUIRE_SHARED set.
    #[test]
    fn missing_files_skip_or_fail_by_the_switch() {
        let missing = "no/such/file-for-the-testkit";
        let got = std::panic::catch_unwind(|| shared_files_or_skip("kit self-test", &[missing]));
        match got {
            Ok(dir) => {
                assert!(!require_shared());
                assert_eq!(dir, None);
            }
            Err(e) => {
                assert!(require_shared());
                let msg = e.downcast_ref::<String>().cloned().unwrap_or_default();
                assert!(
                    msg.contains(missing) && msg.contains(REQUIRE_SHARED_ENV),
                    "{msg}"
                );
            }
        }
        assert_eq!(
            shared_files_or_skip("kit self-test", &[]),
            Some(shared_dir())
        );
        assert!(workspace_root().join("Cargo.toml").is_file());
    }
}
