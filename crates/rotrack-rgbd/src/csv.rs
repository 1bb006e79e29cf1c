//! The line reader shared by the `imu.csv`, `times.txt` and ground-truth readers: numeric CSV rows one
//! line at a time, with errors naming the file and line.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use rotrack_core::fs::{open_limited, MAX_TABLE_BYTES};
use rotrack_core::{Error, Result};

/// Streams numeric CSV rows of a file (or of a text, for parsing without a file), one line at a
/// time, with 1-based line numbers.
pub(super) struct CsvLines {
    pub(super) path: PathBuf,
    lines: std::io::Lines<Box<dyn BufRead + Send>>,
    pub(super) line: usize,
}

impl CsvLines {
    /// Opens `path`: a regular file of at most [`MAX_TABLE_BYTES`] (a device or a pipe is
    /// refused before it is opened).
    pub(super) fn open(path: &Path) -> Result<Self> {
        let file = open_limited(path, MAX_TABLE_BYTES)?;
        Ok(Self::from_reader(path, Box::new(BufReader::new(file))))
    }

    /// Rows of `text`; `path` names it in errors.
    pub(super) fn from_text(path: &Path, text: &str) -> Self {
        let cursor = std::io::Cursor::new(text.as_bytes().to_vec());
        Self::from_reader(path, Box::new(cursor))
    }

    fn from_reader(path: &Path, r: Box<dyn BufRead + Send>) -> Self {
        CsvLines {
            path: path.to_path_buf(),
            lines: r.lines(),
            line: 0,
        }
    }

    /// The next non-empty line, trimmed, with its number.
    pub(super) fn next_line(&mut self) -> Result<Option<(usize, String)>> {
        loop {
            let Some(l) = self.lines.next() else {
                return Ok(None);
            };
            self.line += 1;
            let l = l.map_err(|e| Error::io(&self.path, e))?;
            let t = l.trim();
            if !t.is_empty() {
                return Ok(Some((self.line, t.to_string())));
            }
        }
    }

    /// Parses `n` comma-separated finite numbers (extra columns are an error too).
    pub(super) fn numbers<const N: usize>(
        &self,
        line: usize,
        text: &str,
        names: &[&str; N],
    ) -> Result<[f64; N]> {
        let cols: Vec<&str> = text.split(',').map(str::trim).collect();
        self.parse_fields(line, &cols, names, "comma-separated")
    }

    /// Like [`Self::numbers`], but a row without a comma is split at runs of spaces and tabs.
    pub(super) fn numbers_or_spaced<const N: usize>(
        &self,
        line: usize,
        text: &str,
        names: &[&str; N],
    ) -> Result<[f64; N]> {
        if text.contains(',') {
            return self.numbers(line, text, names);
        }
        let cols: Vec<&str> = text.split_whitespace().collect();
        self.parse_fields(line, &cols, names, "comma- or space-separated")
    }

    fn parse_fields<const N: usize>(
        &self,
        line: usize,
        cols: &[&str],
        names: &[&str; N],
        how: &str,
    ) -> Result<[f64; N]> {
        if cols.len() != N {
            return Err(Error::parse(
                &self.path,
                line,
                format!(
                    "expected {N} {how} fields ({}), found {}",
                    names.join(","),
                    cols.len()
                ),
            ));
        }
        let mut out = [0.0; N];
        for (i, c) in cols.iter().enumerate() {
            let v: f64 = c.parse().map_err(|_| {
                Error::parse(
                    &self.path,
                    line,
                    format!("field `{}` is not a number: `{c}`", names[i]),
                )
            })?;
            if !v.is_finite() {
                return Err(Error::parse(
                    &self.path,
                    line,
                    format!("field `{}` is not finite: `{c}`", names[i]),
                ));
            }
            out[i] = v;
        }
        Ok(out)
    }
}

/// Reads the first non-empty line and checks that it is `header` (spaces ignored).
pub(super) fn expect_header(csv: &mut CsvLines, header: &str) -> Result<()> {
    expect_one_header(csv, &[header]).map(|_| ())
}

/// Reads the first non-empty line and checks that it is one of `headers` (spaces ignored, a leading
/// UTF-8 byte order mark skipped); returns which.
pub(super) fn expect_one_header(csv: &mut CsvLines, headers: &[&str]) -> Result<usize> {
    let wanted = headers
        .iter()
        .map(|h| format!("`{h}`"))
        .collect::<Vec<_>>()
        .join(" or ");
    match csv.next_line()? {
        Some((line, h)) => {
            let got = h.trim_start_matches('\u{feff}').replace(' ', "");
            headers.iter().position(|w| *w == got).ok_or_else(|| {
                Error::parse(
                    &csv.path,
                    line,
                    format!("expected the header {wanted}, found `{h}`"),
                )
            })
        }
        None => Err(Error::parse(
            &csv.path,
            0,
            format!("empty file; expected the header {wanted}"),
        )),
    }
}

/// `v` as a whole number >= 0; `what` names the field in the error.
pub(super) fn whole(path: &Path, line: usize, v: f64, what: &str) -> Result<u64> {
    if v.fract() != 0.0 || v < 0.0 {
        return Err(Error::parse(
            path,
            line,
            format!("`{what}` must be a whole number >= 0, found {v}"),
        ));
    }
    Ok(v as u64)
}
