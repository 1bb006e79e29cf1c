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

/// A fresh, empty folder `<temp>/rotrack-<name>-<pid>-<n>` that no other call of this process
/// returns (`n` counts the calls), for tests that run in parallel with the same name.
///
/// # Panics
/// When the folder cannot be created.
pub fn unique_scratch(name: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    scratch(&format!("{name}-{}", N.fetch_add(1, Ordering::Relaxed)))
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
        let (a, b) = (
            super::unique_scratch("testkit-u"),
            super::unique_scratch("testkit-u"),
        );
        assert_ne!(a, b);
        assert!(a.is_dir() && b.is_dir());
        std::fs::remove_dir_all(a).unwrap();
        std::fs::remove_dir_all(b).unwrap();
    }
}
