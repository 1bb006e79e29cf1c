//! Bounded reads of input files: every text file the tools read goes through here.
//!
//! A path given on the command line or in a config may name anything: a device (`/dev/zero` never
//! ends), a FIFO (blocks until a writer comes, maybe never), a folder, or a file far larger than the
//! format allows. [`open_regular`] refuses what is not a regular file *before* opening it, and
//! [`read_text_limited`] / [`read_bytes_limited`] / [`open_limited`] refuse a file above a stated
//! limit, counting the bytes actually read (at most `limit + 1`), so a file that grows while it is
//! read is caught too. Errors are [`Error::Io`] values naming the file, and for the limit its size
//! and the limit.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The largest config file, and each file of its `base` chain: 4 MiB (real configs are a few KiB).
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;

/// The largest small description file: `seqinfo.ini`, `camera.toml`, a EuRoC `sensor.yaml`, a
/// scenario: 1 MiB (real ones are below 1 KiB).
pub const MAX_DESCRIPTION_BYTES: u64 = 1 << 20;

/// The largest table of rows: `det.txt`, `gt.txt`, results, `times.txt`, `imu.csv`, the EuRoC and
/// TUM lists, points and masks CSVs: 2 GiB (a 10-million-frame sequence with a few rows per frame).
pub const MAX_TABLE_BYTES: u64 = 2 << 30;

/// Opens `path` for reading after checking (without opening it) that it is a regular file, or a
/// symbolic link to one. A device, a FIFO, a socket or a folder is refused with an error naming the
/// file: reading a device or a pipe may never end, and opening a FIFO blocks.
pub fn open_regular(path: &Path) -> Result<File> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let ft = meta.file_type();
    if !ft.is_file() {
        let what = if ft.is_dir() {
            "a folder"
        } else {
            "a device, pipe or socket"
        };
        return Err(Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("not a regular file ({what}); expected a text file"),
            ),
        ));
    }
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    // The name may have been replaced between the check and the open.
    let now = file.metadata().map_err(|e| Error::io(path, e))?;
    if !now.is_file() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file"),
        ));
    }
    Ok(file)
}

fn over_limit(path: &Path, size: Option<u64>, limit: u64) -> Error {
    let size = match size {
        Some(s) if s > limit => format!("{s} bytes"),
        _ => format!("more than {limit} bytes"),
    };
    Error::io(
        path,
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("file is {size}, over the limit of {limit} bytes for this kind of file"),
        ),
    )
}

/// The whole of the regular file `path` (see [`open_regular`]), refused when it holds more than
/// `limit` bytes: the error names the file, its size and the limit.
pub fn read_bytes_limited(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let file = open_regular(path)?;
    let size = file.metadata().ok().map(|m| m.len());
    if let Some(s) = size.filter(|&s| s > limit) {
        return Err(over_limit(path, Some(s), limit));
    }
    let mut buf = Vec::with_capacity(size.unwrap_or(0).min(limit) as usize);
    file.take(limit.saturating_add(1))
        .read_to_end(&mut buf)
        .map_err(|e| Error::io(path, e))?;
    if buf.len() as u64 > limit {
        return Err(over_limit(path, None, limit));
    }
    Ok(buf)
}

/// The whole of the regular file `path` as UTF-8 text, refused above `limit` bytes; see
/// [`read_bytes_limited`]. Text that is not UTF-8 is an error naming the file.
pub fn read_text_limited(path: &Path, limit: u64) -> Result<String> {
    let bytes = read_bytes_limited(path, limit)?;
    String::from_utf8(bytes).map_err(|_| {
        Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "stream did not contain valid UTF-8",
            ),
        )
    })
}

/// The regular file `path` as a reader that fails (an [`std::io::Error`] naming the limit) once
/// more than `limit` bytes were read: for readers that stream a file line by line.
pub fn open_limited(path: &Path, limit: u64) -> Result<Limited<File>> {
    let file = open_regular(path)?;
    if let Some(s) = file.metadata().ok().map(|m| m.len()).filter(|&s| s > limit) {
        return Err(over_limit(path, Some(s), limit));
    }
    Ok(Limited {
        inner: file,
        left: limit,
        limit,
        path: path.to_path_buf(),
    })
}

/// A reader that fails once more than its limit was read; see [`open_limited`].
#[derive(Debug)]
pub struct Limited<R> {
    inner: R,
    left: u64,
    limit: u64,
    path: PathBuf,
}

impl<R: Read> Read for Limited<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        // Read one byte past the limit, to tell "exactly the limit" from "more".
        let want = (buf.len() as u64).min(self.left.saturating_add(1)) as usize;
        if want == 0 {
            return Ok(0);
        }
        let n = self.inner.read(&mut buf[..want])?;
        if n as u64 > self.left {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!(
                    "{}: file is more than {} bytes, over the limit for this kind of file",
                    self.path.display(),
                    self.limit
                ),
            ));
        }
        self.left -= n as u64;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str, bytes: &[u8]) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rotrack-core-fs-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn devices_folders_and_fifos_are_refused_before_reading() {
        for p in ["/dev/zero", "/dev/null"] {
            let e = read_text_limited(Path::new(p), 10).unwrap_err().to_string();
            assert!(e.contains(p) && e.contains("not a regular file"), "{e}");
        }
        let dir = std::env::temp_dir();
        let e = read_text_limited(&dir, 10).unwrap_err().to_string();
        assert!(e.contains("not a regular file (a folder)"), "{e}");
        #[cfg(unix)]
        {
            let fifo =
                std::env::temp_dir().join(format!("rotrack-core-fifo-{}", std::process::id()));
            let _ = std::fs::remove_file(&fifo);
            let ok = std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                // Opening a FIFO without a writer would block: the check comes first.
                let e = read_text_limited(&fifo, 10).unwrap_err().to_string();
                assert!(e.contains("not a regular file"), "{e}");
                let e = open_limited(&fifo, 10).unwrap_err().to_string();
                assert!(e.contains("not a regular file"), "{e}");
                std::fs::remove_file(&fifo).unwrap();
            }
        }
    }

    #[test]
    fn files_over_the_limit_are_refused_naming_size_and_limit() {
        let p = tmp("big.txt", b"0123456789");
        assert_eq!(read_text_limited(&p, 10).unwrap(), "0123456789");
        let e = read_text_limited(&p, 9).unwrap_err().to_string();
        assert!(
            e.contains("big.txt") && e.contains("10 bytes") && e.contains("limit of 9 bytes"),
            "{e}"
        );
        assert_eq!(read_bytes_limited(&p, 10).unwrap().len(), 10);
        let mut s = String::new();
        open_limited(&p, 10)
            .unwrap()
            .read_to_string(&mut s)
            .unwrap();
        assert_eq!(s, "0123456789");
        assert!(open_limited(&p, 9).is_err());
        // A reader past its limit fails, as for a file that grew after it was opened.
        let mut r = Limited {
            inner: &b"0123456789"[..],
            left: 4,
            limit: 4,
            path: p.clone(),
        };
        let e = r.read_to_string(&mut s).unwrap_err().to_string();
        assert!(e.contains("more than 4 bytes"), "{e}");
        let p = tmp("bad.txt", b"\xff\xfe");
        let e = read_text_limited(&p, 10).unwrap_err().to_string();
        assert!(e.contains("bad.txt") && e.contains("UTF-8"), "{e}");
    }
}
