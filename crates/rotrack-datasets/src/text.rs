//! Text helpers the dataset readers share: whole-file reads, nanosecond stamps, frame-list row
//! checks and file names that stay inside their folder.

use std::path::{Component, Path};

use rotrack_core::{Error, Result};
use rotrack_source::MAX_SEQ_LENGTH;

/// The whole text of a table file (a frame list, a `data.csv`): a regular file of at most
/// [`MAX_TABLE_BYTES`](rotrack_core::fs::MAX_TABLE_BYTES), with the file named in the error.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    rotrack_core::fs::read_text_limited(path, rotrack_core::fs::MAX_TABLE_BYTES)
}

/// The whole text of a description file (a `sensor.yaml`): a regular file of at most
/// [`MAX_DESCRIPTION_BYTES`](rotrack_core::fs::MAX_DESCRIPTION_BYTES).
pub(crate) fn read_description(path: &Path) -> Result<String> {
    rotrack_core::fs::read_text_limited(path, rotrack_core::fs::MAX_DESCRIPTION_BYTES)
}

/// A whole, non-negative number of nanoseconds (digits only).
pub(crate) fn parse_ns(s: &str) -> std::result::Result<u64, String> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!(
            "timestamp `{s}` is not a whole number of nanoseconds"
        ));
    }
    s.parse::<u64>()
        .map_err(|_| format!("timestamp `{s}` is too large"))
}

/// The checks every row of a frame list gets: its time comes strictly after the previous row's
/// (`prev`: that row's line and time), and the list stays within [`MAX_SEQ_LENGTH`] `what`.
pub(crate) fn check_next_row<T: PartialOrd + std::fmt::Display>(
    path: &Path,
    line: usize,
    t: T,
    prev: Option<(usize, T)>,
    rows: usize,
    what: &str,
) -> Result<()> {
    if let Some((prev_line, prev_t)) = prev {
        if t <= prev_t {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "timestamp {t} does not increase (line {prev_line} has {prev_t}); times must increase strictly"
                ),
            ));
        }
    }
    if rows >= MAX_SEQ_LENGTH as usize {
        return Err(Error::parse(
            path,
            line,
            format!("more than {MAX_SEQ_LENGTH} {what}"),
        ));
    }
    Ok(())
}

/// A file name that stays inside its folder: relative, no `..`, not empty.
pub(crate) fn check_relative_file(file: &str) -> std::result::Result<(), String> {
    if file.is_empty() {
        return Err("the file name is empty".into());
    }
    let p = Path::new(file);
    if !p
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!(
            "file name `{file}` must be a relative path inside the folder (no `..`, not absolute)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod bounded_tests {
    use super::*;

    #[test]
    fn devices_are_refused_before_reading() {
        for read in [read_text, read_description] {
            let e = read(Path::new("/dev/zero")).unwrap_err().to_string();
            assert!(
                e.contains("/dev/zero") && e.contains("not a regular file"),
                "{e}"
            );
        }
    }
}
