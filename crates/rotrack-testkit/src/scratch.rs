//! Scratch folders for tests that write files.
//!
//! Every folder lives under one parent, `<temp>/rotrack-scratch/`, named `<name>-<pid>`. Tests
//! leave theirs behind to be looked at after a failure, so the first [`scratch`] call of a process
//! removes the folders of test processes that have ended (their pid is no longer running; Linux's
//! `/proc` tells), and /tmp holds at most the last run's folders instead of every run's.

use std::path::{Path, PathBuf};
use std::sync::Once;

/// The parent of every scratch folder.
pub fn scratch_root() -> PathBuf {
    std::env::temp_dir().join("rotrack-scratch")
}

/// A fresh, empty folder `<temp>/rotrack-scratch/<name>-<pid>`: whatever an earlier run left there
/// is removed first. The test may remove it when done, or leave it to look at after a failure
/// (the next test process removes it).
///
/// # Panics
/// When the folder cannot be created (a test helper: the test fails with the reason).
pub fn scratch(name: &str) -> PathBuf {
    static SWEEP: Once = Once::new();
    SWEEP.call_once(|| {
        sweep(&scratch_root());
    });
    let d = scratch_root().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    if let Err(e) = std::fs::create_dir_all(&d) {
        panic!("scratch folder {}: {e}", d.display());
    }
    d
}

/// A fresh, empty folder `<temp>/rotrack-scratch/<name>-<n>-<pid>` that no other call of this
/// process returns (`n` counts the calls), for tests that run in parallel with the same name.
///
/// # Panics
/// When the folder cannot be created.
pub fn unique_scratch(name: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    scratch(&format!("{name}-{}", N.fetch_add(1, Ordering::Relaxed)))
}

/// Removes the folders in `root` whose name ends in `-<pid>` of a process that no longer runs.
/// Does nothing where `/proc` does not list processes (it cannot tell, so it keeps everything).
/// Returns how many it removed.
pub fn sweep(root: &Path) -> usize {
    if !Path::new("/proc/self").is_dir() {
        return 0;
    }
    let Ok(entries) = std::fs::read_dir(root) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.rsplit('-').next())
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if !Path::new("/proc").join(pid.to_string()).exists()
            && std::fs::remove_dir_all(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    #[test]
    fn scratch_folders_start_empty() {
        let d = super::scratch("testkit-self");
        assert!(d.starts_with(super::scratch_root()), "{d:?}");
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

    /// Folders of ended processes go, this process's and unrelated names stay.
    #[test]
    fn the_sweep_removes_only_folders_of_ended_processes() {
        if !std::path::Path::new("/proc/self").is_dir() {
            rotrack_core::skip!("no /proc: the sweep keeps everything here");
            return;
        }
        let root = std::env::temp_dir().join(format!("rotrack-sweep-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        // A pid above the kernel's limit never runs.
        let max: u64 = std::fs::read_to_string("/proc/sys/kernel/pid_max")
            .ok()
            .and_then(|t| t.trim().parse().ok())
            .unwrap_or(4_194_304);
        let dead = root.join(format!("old-run-3-{}", max + 1));
        let alive = root.join(format!("this-run-{}", std::process::id()));
        let other = root.join("not-a-scratch-folder");
        for d in [&dead, &alive, &other] {
            std::fs::create_dir_all(d).unwrap();
            std::fs::write(d.join("f"), "x").unwrap();
        }
        assert_eq!(super::sweep(&root), 1);
        assert!(!dead.exists());
        assert!(alive.join("f").is_file() && other.join("f").is_file());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
