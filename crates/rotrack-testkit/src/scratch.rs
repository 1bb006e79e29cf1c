//! Scratch folders for tests that write files.

use std::path::PathBuf;

/// A fresh, empty folder `<temp>/rotrack-<name>-<pid>`: whatever an earlier run left there is
/// removed first. The test removes it when done (or leaves it to look at after a failure).
///
/// # Panics
/// When the folder cannot be created (a test helper: the test fails with the reason).
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotrack-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    if let Err(e) = std::fs::create_dir_all(&d) {
        panic!("scratch folder {}: {e}", d.display());
    }
    d
}

#[cfg(test)]
mod tests {
    #[test]
    fn scratch_folders_start_empty() {
        let d = super::scratch("testkit-self");
        std::fs::write(d.join("x"), "1").unwrap();
        let again = super::scratch("testkit-self");
        assert_eq!(again, d);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        std::fs::remove_dir_all(d).unwrap();
    }
}
