//! The advisory lock on a report folder: two `rotrack ablate` runs writing the same `--out` at once
//! would interleave their results and report, so the second is refused.
//!
//! The lock is the file [`LOCK_FILE`] in the folder, holding the pid of the run that holds it, and
//! locked with [`std::fs::File::try_lock`] (`flock` on unix) for as long as the [`OutLock`] lives.
//! The operating system releases that lock when the process ends however it ends, so a lock file
//! left by a run that was killed is stale: the next run takes it over with a warning.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name in the report folder.
pub const LOCK_FILE: &str = ".rotrack-ablate.lock";

/// Why the report folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process holds the lock.
    #[error(
        "{} is locked by another `rotrack ablate` (pid {}) writing the same report folder; wait for \
         it to end, or pick another --out",
        path.display(),
        pid.map_or_else(|| "unknown".to_string(), |p| p.to_string())
    )]
    Held {
        /// The lock file.
        path: PathBuf,
        /// The holder's pid, as its file states.
        pid: Option<u32>,
    },
    /// The lock file could not be created, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// The held lock on a report folder; released (and its file removed) when dropped.
#[derive(Debug)]
pub struct OutLock {
    file: File,
    path: PathBuf,
    /// The pid of a stale lock that was taken over (its process had gone).
    pub took_over: Option<u32>,
}

impl OutLock {
    /// Locks `out` (which must exist) for this process, or says which process holds it. A lock
    /// file whose process is gone is taken over ([`OutLock::took_over`] names that pid).
    pub fn acquire(out: &Path) -> Result<OutLock, LockError> {
        let path = out.join(LOCK_FILE);
        let io = |source| LockError::Io {
            path: path.clone(),
            source,
        };
        // A few tries: a holder that ends between our open and our lock removes the file we opened.
        for _ in 0..8 {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    return Err(LockError::Held {
                        pid: read_pid(&mut file),
                        path,
                    })
                }
                Err(TryLockError::Error(e)) => return Err(io(e)),
            }
            if !same_inode(&file, &path) {
                continue;
            }
            let previous = read_pid(&mut file).filter(|&p| p != std::process::id());
            file.set_len(0).map_err(io)?;
            file.seek(SeekFrom::Start(0)).map_err(io)?;
            writeln!(file, "{}", std::process::id()).map_err(io)?;
            file.sync_all().map_err(io)?;
            return Ok(OutLock {
                file,
                path,
                took_over: previous,
            });
        }
        Err(io(std::io::Error::other(
            "the lock file kept being replaced",
        )))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for OutLock {
    fn drop(&mut self) {
        // Removed while still locked; a run that opened the old file finds it gone and retries.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

fn read_pid(file: &mut File) -> Option<u32> {
    let mut s = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.read_to_string(&mut s).ok()?;
    s.trim().parse().ok()
}

/// Whether the open `file` is still the one at `path` (not removed or replaced since it was opened).
fn same_inode(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        path.exists()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        rotrack_testkit::scratch(&format!("ablation-lock-{name}"))
    }

    #[test]
    fn a_held_lock_refuses_a_second_taker_and_is_removed_when_dropped() {
        let d = tmp("held");
        let lock = OutLock::acquire(&d).unwrap();
        assert_eq!(lock.took_over, None);
        let text = std::fs::read_to_string(d.join(LOCK_FILE)).unwrap();
        assert_eq!(text.trim(), std::process::id().to_string());
        // flock locks belong to the open file, so a second open in this process is refused too.
        let e = OutLock::acquire(&d).unwrap_err().to_string();
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        drop(lock);
        assert!(!d.join(LOCK_FILE).exists());
        let again = OutLock::acquire(&d).unwrap();
        drop(again);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_stale_lock_file_is_taken_over_naming_its_pid() {
        let d = tmp("stale");
        std::fs::write(d.join(LOCK_FILE), "4999999\n").unwrap();
        let lock = OutLock::acquire(&d).unwrap();
        assert_eq!(lock.took_over, Some(4_999_999));
        let text = std::fs::read_to_string(d.join(LOCK_FILE)).unwrap();
        assert_eq!(text.trim(), std::process::id().to_string());
        drop(lock);
        let _ = std::fs::remove_dir_all(&d);
    }
}
