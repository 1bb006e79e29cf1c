//! Writing a file so that it is either complete under its final name or not there at all.
//!
//! [`write_atomic`] writes into `<name>.tmp-<pid>-<n>` in the same folder, flushes and fsyncs it, then
//! renames it over `<name>`. On any error the temporary is removed and the error names the final
//! path, so a full disk or a failing writer never leaves a truncated file under the final name.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use rotrack_core::{Error, Result};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary beside `path` that [`write_atomic`] writes first (unique within this process).
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!("{name}.tmp-{}-{n}", std::process::id()))
}

/// Writes `path` atomically: `write` fills a buffered writer on a temporary in the same folder, which
/// is flushed, fsynced and renamed over `path`. The folder must exist. On error nothing is left
/// under `path` (an older file there is kept) and the temporary is removed; the error names `path`.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let tmp = temporary_path(path);
    let result = (|| -> std::io::Result<()> {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    match result {
        Ok(()) => {
            // Best effort: make the rename itself durable.
            if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                if let Ok(d) = File::open(dir) {
                    let _ = d.sync_all();
                }
            }
            Ok(())
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(Error::io(path, e))
        }
    }
}

/// A file written piece by piece (results as frames finish) that appears under its final name only
/// when [`AtomicWriter::commit`] succeeds: until then the rows go to a temporary beside it, which is
/// removed if the writer is dropped uncommitted or a write fails. Memory stays flat however long
/// the file grows.
pub struct AtomicWriter {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
}

impl AtomicWriter {
    /// Starts writing `path` (its folder must exist).
    pub fn create(path: &Path) -> Result<Self> {
        let tmp = temporary_path(path);
        let file = File::create(&tmp).map_err(|e| Error::io(path, e))?;
        Ok(AtomicWriter {
            path: path.to_path_buf(),
            tmp,
            out: Some(BufWriter::with_capacity(1 << 16, file)),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes with `f` to the temporary; an error names the final path.
    pub fn write_with<F>(&mut self, f: F) -> Result<()>
    where
        F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
    {
        let Some(out) = self.out.as_mut() else {
            return Err(Error::io(
                &self.path,
                std::io::Error::other("the writer was already committed"),
            ));
        };
        f(out).map_err(|e| Error::io(&self.path, e))
    }

    /// Flushes, fsyncs and renames the temporary over the final path.
    pub fn commit(mut self) -> Result<()> {
        let Some(out) = self.out.take() else {
            return Ok(());
        };
        let result = (|| -> std::io::Result<()> {
            let file = out.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            drop(file);
            std::fs::rename(&self.tmp, &self.path)
        })();
        match result {
            Ok(()) => {
                if let Some(dir) = self.path.parent().filter(|p| !p.as_os_str().is_empty()) {
                    if let Ok(d) = File::open(dir) {
                        let _ = d.sync_all();
                    }
                }
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_file(&self.tmp);
                Err(Error::io(&self.path, e))
            }
        }
    }
}

impl Drop for AtomicWriter {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// [`write_atomic`] of a byte string.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(name: &str) -> PathBuf {
        rotrack_testkit::scratch(&format!("atomic-{name}"))
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_the_whole_file_and_leaves_no_temporary() {
        let dir = tmp_dir("ok");
        let path = dir.join("a.txt");
        write_atomic(&path, |w| writeln!(w, "hello")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "hello\n");
        write_atomic_bytes(&path, b"again").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "again");
        assert_eq!(entries(&dir), ["a.txt"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failing_writer_leaves_nothing_under_the_final_name() {
        let dir = tmp_dir("fail");
        let path = dir.join("r.txt");
        let err = write_atomic(&path, |w| {
            writeln!(w, "half a file")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err()
        .to_string();
        assert!(err.contains("r.txt") && err.contains("disk full"), "{err}");
        assert!(entries(&dir).is_empty(), "{:?}", entries(&dir));
        // An older complete file is kept.
        write_atomic_bytes(&path, b"old").unwrap();
        assert!(write_atomic(&path, |_| Err(std::io::Error::other("no space"))).is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(entries(&dir), ["r.txt"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_folder_is_an_error_naming_the_final_path() {
        let dir = tmp_dir("missing");
        let path = dir.join("nope").join("m.csv");
        let err = write_atomic_bytes(&path, b"x").unwrap_err().to_string();
        assert!(err.contains("nope/m.csv"), "{err}");
        assert!(!path.exists());
        assert!(entries(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_atomic_writer_appears_only_when_committed() {
        let dir = tmp_dir("writer");
        let path = dir.join("r.txt");
        let mut w = AtomicWriter::create(&path).unwrap();
        w.write_with(|o| writeln!(o, "1,2")).unwrap();
        assert!(!path.exists(), "visible before commit");
        w.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "1,2\n");
        assert_eq!(entries(&dir), vec!["r.txt".to_string()]);
        // Dropped without commit: the old file stays, the temporary goes.
        let mut w = AtomicWriter::create(&path).unwrap();
        w.write_with(|o| writeln!(o, "torn")).unwrap();
        drop(w);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "1,2\n");
        assert_eq!(entries(&dir), vec!["r.txt".to_string()]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
