//! Long runs in flat memory: detections read frame by frame from a `det.txt`, and results written
//! as frames finish.
//!
//! [`DetectionStream`] checks the whole file once when it opens (every row, with the file and line
//! in errors, as [`crate::rows::read_detections`] does) without keeping it, then reads the rows of each
//! frame as the frame is asked for, so a 200,000-frame file takes no more memory than a short one.
//! A file whose rows are not in frame order (allowed by the format, rare in practice) is read whole
//! instead. [`ResultsWriter`] appends result rows to a temporary that replaces the results file
//! when the run commits it ([`crate::atomic::AtomicWriter`]): an interrupted or failed run never leaves a
//! torn file under the final name.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use rotrack_core::fs::{open_limited, read_text_limited, Limited};
use rotrack_core::{Detection, Error, Result, TrackOutput};

use crate::atomic::AtomicWriter;
use crate::rows::{format_result, parse_detections, parse_row, MotRow, RowFormat};
use rotrack_source::{strip_bom, MAX_SEQ_LENGTH};

/// The largest `det.txt`: [`rotrack_core::fs::MAX_TABLE_BYTES`] (2 GiB), streamed or, when its
/// rows are out of frame order, read whole.
pub const MAX_DETECTION_FILE_BYTES: u64 = rotrack_core::fs::MAX_TABLE_BYTES;

/// The rows of a `det.txt`, one line at a time, with 1-based line numbers.
struct Rows {
    path: PathBuf,
    format: RowFormat,
    lines: std::io::Lines<BufReader<Limited<File>>>,
    line: usize,
}

impl Rows {
    fn open(path: &Path, seq_length: Option<u32>) -> Result<Self> {
        Ok(Rows {
            path: path.to_path_buf(),
            format: RowFormat::Detections { seq_length },
            lines: BufReader::new(open_limited(path, MAX_DETECTION_FILE_BYTES)?).lines(),
            line: 0,
        })
    }

    fn next_row(&mut self) -> Result<Option<MotRow>> {
        loop {
            let Some(l) = self.lines.next() else {
                return Ok(None);
            };
            self.line += 1;
            let l = l.map_err(|e| Error::io(&self.path, e))?;
            let raw = if self.line == 1 { strip_bom(&l) } else { &l };
            let raw = raw.trim_ascii();
            if !raw.is_empty() {
                return parse_row(&self.path, self.line, raw, self.format).map(Some);
            }
        }
    }
}

enum Mode {
    /// Rows in frame order: read as frames are asked for.
    Stream {
        rows: Box<Rows>,
        pending: Option<MotRow>,
    },
    /// Rows out of order: the whole file, per frame (index 0 = frame 1).
    Whole(Vec<Vec<Detection>>),
}

/// The detections of a `det.txt`, frame by frame; see the [module docs](self).
pub struct DetectionStream {
    path: PathBuf,
    mode: Mode,
    last_frame: u32,
    min_score: Option<f64>,
}

impl DetectionStream {
    /// Opens and checks `path` (every row: errors name the file and line, as
    /// [`crate::rows::read_detections`]); `seq_length` bounds the frame numbers.
    pub fn open(path: &Path, seq_length: Option<u32>) -> Result<Self> {
        if let Some(n) = seq_length.filter(|&n| n > MAX_SEQ_LENGTH) {
            return Err(Error::parse(
                path,
                0,
                format!("seqLength {n} is out of range: must be at most {MAX_SEQ_LENGTH}"),
            ));
        }
        // One checking pass: every row parses, and are the frames non-decreasing?
        let mut rows = Rows::open(path, seq_length)?;
        let mut sorted = true;
        let mut prev = 0;
        while let Some(r) = rows.next_row()? {
            sorted &= r.frame >= prev;
            prev = r.frame;
        }
        let mode = if sorted {
            Mode::Stream {
                rows: Box::new(Rows::open(path, seq_length)?),
                pending: None,
            }
        } else {
            tracing::info!(
                path = %path.display(),
                "det.txt rows are not in frame order: reading the whole file"
            );
            let text = read_text_limited(path, MAX_DETECTION_FILE_BYTES)?;
            Mode::Whole(parse_detections(&text, path, seq_length)?)
        };
        Ok(DetectionStream {
            path: path.to_path_buf(),
            mode,
            last_frame: 0,
            min_score: None,
        })
    }

    /// Drops rows scoring below `min` from every frame.
    pub fn with_min_score(mut self, min: Option<f64>) -> Self {
        self.min_score = min;
        self
    }

    /// The detections of frame `frame` (1-based). Frames must be asked for in increasing order.
    pub fn frame(&mut self, frame: u32) -> Result<Vec<Detection>> {
        if frame <= self.last_frame && frame != 0 && matches!(self.mode, Mode::Stream { .. }) {
            return Err(Error::frame(
                frame,
                format!(
                    "detections of {} are read in frame order; frame {frame} was asked for after \
                     frame {}",
                    self.path.display(),
                    self.last_frame
                ),
            ));
        }
        self.last_frame = frame;
        let mut out = match &mut self.mode {
            Mode::Whole(frames) => frame
                .checked_sub(1)
                .and_then(|i| frames.get(i as usize))
                .cloned()
                .unwrap_or_default(),
            Mode::Stream { rows, pending } => {
                let mut out = Vec::new();
                loop {
                    let row = match pending.take() {
                        Some(r) => r,
                        None => match rows.next_row()? {
                            Some(r) => r,
                            None => break,
                        },
                    };
                    if row.frame < frame {
                        continue; // a frame that was never asked for
                    }
                    if row.frame > frame {
                        *pending = Some(row);
                        break;
                    }
                    out.push(Detection::new(row.bbox, row.conf));
                }
                out
            }
        };
        if let Some(min) = self.min_score {
            out.retain(|d| d.score >= min);
        }
        Ok(out)
    }

    /// Whether the file is streamed (rows in frame order) rather than held whole.
    pub fn is_streamed(&self) -> bool {
        matches!(self.mode, Mode::Stream { .. })
    }
}

impl std::fmt::Debug for DetectionStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DetectionStream")
            .field("path", &self.path)
            .field("streamed", &self.is_streamed())
            .field("last_frame", &self.last_frame)
            .finish()
    }
}

/// MOTChallenge results written as frames finish; see the [module docs](self).
pub struct ResultsWriter {
    file: AtomicWriter,
    rows: u64,
}

impl ResultsWriter {
    /// Starts the results file `path` (creating its folder).
    pub fn create(path: &Path) -> Result<Self> {
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        Ok(ResultsWriter {
            file: AtomicWriter::create(path)?,
            rows: 0,
        })
    }

    /// Appends the rows of `tracks`.
    pub fn write(&mut self, tracks: &[TrackOutput]) -> Result<()> {
        self.file.write_with(|w| {
            for t in tracks {
                writeln!(w, "{}", format_result(t))?;
            }
            Ok(())
        })?;
        self.rows += tracks.len() as u64;
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Makes the file appear under its final name, complete.
    pub fn commit(self) -> Result<()> {
        self.file.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rows::read_detections;

    fn tmp(name: &str, text: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rotrack-detstream-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn all(s: &mut DetectionStream, n: u32) -> Vec<Vec<Detection>> {
        (1..=n).map(|f| s.frame(f).unwrap()).collect()
    }

    #[test]
    fn streamed_and_whole_reads_agree_with_the_reader() {
        let sorted =
            "\u{feff}1,-1,1,2,3,4,0.9\n1,-1,5,6,7,8,0.4\n\n3,-1,1,1,2,2,0.8\n4,-1,2,2,2,2,0.7\n";
        let shuffled = "3,-1,1,1,2,2,0.8\n1,-1,1,2,3,4,0.9\n4,-1,2,2,2,2,0.7\n1,-1,5,6,7,8,0.4\n";
        for (name, text, streamed) in [("a.txt", sorted, true), ("b.txt", shuffled, false)] {
            let p = tmp(name, text);
            let want = read_detections(&p, Some(5)).unwrap();
            let mut s = DetectionStream::open(&p, Some(5)).unwrap();
            assert_eq!(s.is_streamed(), streamed);
            assert_eq!(all(&mut s, 5), want, "{name}");
            let mut s = DetectionStream::open(&p, Some(5))
                .unwrap()
                .with_min_score(Some(0.5));
            let got = all(&mut s, 5);
            assert_eq!(got[0].len(), 1, "{name}");
        }
        // Skipping frames is fine; going back is refused when streamed.
        let p = tmp("c.txt", sorted);
        let mut s = DetectionStream::open(&p, None).unwrap();
        assert_eq!(s.frame(3).unwrap().len(), 1);
        let e = s.frame(1).unwrap_err().to_string();
        assert!(e.contains("frame order"), "{e}");
    }

    #[test]
    fn bad_rows_are_found_when_the_stream_opens() {
        let p = tmp("d.txt", "1,-1,1,2,3,4,0.9\n2,-1,1,2,x,4,0.9\n");
        let e = DetectionStream::open(&p, None).unwrap_err().to_string();
        assert!(e.contains("d.txt:2"), "{e}");
        let p = tmp("e.txt", "1,-1,1,2,3,4,0.9\n9,-1,1,2,3,4,0.9\n");
        let e = DetectionStream::open(&p, Some(5)).unwrap_err().to_string();
        assert!(e.contains("e.txt:2"), "{e}");
        let e = DetectionStream::open(Path::new("/dev/zero"), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }

    #[test]
    fn results_appear_complete_on_commit_only() {
        let p = tmp("keep.txt", "");
        let out = p.with_file_name("results/seq.txt");
        let mut w = ResultsWriter::create(&out).unwrap();
        let t = TrackOutput {
            frame: 1,
            id: 2,
            bbox: rotrack_core::BBox::new(1.0, 2.0, 4.0, 6.0),
            score: 0.5,
            class_id: 0,
            det_index: None,
            point: None,
        };
        w.write(&[t, t]).unwrap();
        assert_eq!(w.rows(), 2);
        assert!(!out.exists());
        w.commit().unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        assert_eq!(text.lines().count(), 2);
        assert!(
            text.starts_with("1,2,1.0000,2.0000,3.0000,4.0000,0.5000"),
            "{text}"
        );
    }
}
