//! The streamed files `imu.csv` and `times.txt`: checked line-by-line readers, the IMU stream cut into
//! per-frame windows, and whole-file reads for tools and tests.

use std::path::Path;

use rotrack_core::{Error, ImuSample, Result};

use crate::imu_stream::ImuStream;

use super::csv::{expect_header, CsvLines};
use super::IMU_HEADER;

/// Streams `imu.csv`, checking the header, finiteness and strictly increasing times.
struct ImuReader {
    csv: CsvLines,
    last_t: Option<f64>,
    done: bool,
}

impl ImuReader {
    fn open(path: &Path) -> Result<Self> {
        let mut csv = CsvLines::open(path)?;
        expect_header(&mut csv, IMU_HEADER)?;
        Ok(ImuReader {
            csv,
            last_t: None,
            done: false,
        })
    }

    fn next_sample(&mut self) -> Result<Option<ImuSample>> {
        if self.done {
            return Ok(None);
        }
        let Some((line, text)) = self.csv.next_line()? else {
            self.done = true;
            return Ok(None);
        };
        let v = self
            .csv
            .numbers(line, &text, &["t", "gx", "gy", "gz", "ax", "ay", "az"])?;
        if let Some(prev) = self.last_t {
            if v[0] <= prev {
                let what = if v[0] == prev {
                    "duplicate"
                } else {
                    "decreasing"
                };
                return Err(Error::parse(
                    &self.csv.path,
                    line,
                    format!("{what} IMU timestamp {} (previous sample at {prev}); times must increase strictly", v[0]),
                ));
            }
        }
        self.last_t = Some(v[0]);
        Ok(Some(ImuSample {
            t: v[0],
            gyro: [v[1], v[2], v[3]],
            accel: [v[4], v[5], v[6]],
        }))
    }
}

/// The IMU file cut into per-frame windows with bracketing samples ([`ImuStream`], fed from the
/// file as far as each window needs).
pub(super) struct ImuWindows {
    reader: ImuReader,
    stream: ImuStream,
}

impl ImuWindows {
    /// Opens `imu.csv` (checking its header); no sample is read yet.
    pub(super) fn open(path: &Path) -> Result<Self> {
        Ok(ImuWindows {
            reader: ImuReader::open(path)?,
            stream: ImuStream::new(),
        })
    }

    /// The samples of `[prev τ, tau]` with their brackets; advances the stream.
    pub(super) fn window(&mut self, tau: f64) -> Result<Vec<ImuSample>> {
        // Read until one sample lies at or after `tau` (the upper bracket) or the file ends.
        while self.stream.wants_more(tau) {
            match self.reader.next_sample()? {
                // The reader has checked the sample (with the file's line in its errors).
                Some(s) => self.stream.push(s)?,
                None => break,
            }
        }
        Ok(self.stream.window(tau))
    }
}

/// Streams `times.txt` (`frame,t`), checking frame order and increasing times.
pub(super) struct TimesReader {
    csv: CsvLines,
    last_t: Option<f64>,
}

impl TimesReader {
    /// Opens `times.txt`; no line is read yet.
    pub(super) fn open(path: &Path) -> Result<Self> {
        Ok(TimesReader {
            csv: CsvLines::open(path)?,
            last_t: None,
        })
    }

    /// The time of `frame`, the next line.
    pub(super) fn next_time(&mut self, frame: u32) -> Result<f64> {
        let Some((line, text)) = self.csv.next_line()? else {
            return Err(Error::parse(
                &self.csv.path,
                self.csv.line,
                format!("file ends before frame {frame} (seqinfo.ini promises more frames)"),
            ));
        };
        let [f, t] = self.csv.numbers(line, &text, &["frame", "t"])?;
        if f != frame as f64 {
            return Err(Error::parse(
                &self.csv.path,
                line,
                format!("expected frame {frame}, found `{f}`"),
            ));
        }
        if let Some(prev) = self.last_t {
            if t <= prev {
                return Err(Error::parse(
                    &self.csv.path,
                    line,
                    format!("frame {frame} time {t} does not increase (previous frame at {prev})"),
                ));
            }
        }
        self.last_t = Some(t);
        Ok(t)
    }
}

/// Reads a whole `imu.csv` (for tools and tests; the reader itself streams).
pub fn read_imu(path: &Path) -> Result<Vec<ImuSample>> {
    let mut r = ImuReader::open(path)?;
    let mut out = Vec::new();
    while let Some(s) = r.next_sample()? {
        out.push(s);
    }
    Ok(out)
}

/// Reads a whole `times.txt` into `(frame, t)` pairs, checking order.
pub fn read_times(path: &Path) -> Result<Vec<(u32, f64)>> {
    let mut r = TimesReader::open(path)?;
    let mut out = Vec::new();
    loop {
        let Some((line, text)) = r.csv.next_line()? else {
            return Ok(out);
        };
        let [f, t] = r.csv.numbers(line, &text, &["frame", "t"])?;
        let want = out.len() as u32 + 1;
        if f != want as f64 {
            return Err(Error::parse(
                path,
                line,
                format!("expected frame {want}, found `{f}`"),
            ));
        }
        if r.last_t.is_some_and(|p| t <= p) {
            return Err(Error::parse(
                path,
                line,
                format!("frame {want} time {t} does not increase"),
            ));
        }
        r.last_t = Some(t);
        out.push((want, t));
    }
}

#[cfg(test)]
mod tests {
    use rotrack_core::Frame;

    use crate::rgbd::fixtures::{expect_frame_error, sample, scratch, write_seq};
    use crate::rgbd::{CameraFile, ColorCamera, RgbdSequence, RgbdWriter, IMU_FILE, IMU_HEADER};
    use crate::source::FrameSource;

    #[test]
    fn frame_windows_cover_each_interval_once() {
        // Samples exactly on frame times are shared by both neighbouring frames.
        let dir = scratch("windows");
        let cam = CameraFile {
            color: ColorCamera {
                width: 2,
                height: 2,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut w = RgbdWriter::create(&dir, "W", 10.0, &cam).unwrap();
        for i in 0..=6 {
            w.write_imu(&sample(0.05 * i as f64)).unwrap();
        }
        for f in 1..=3u32 {
            w.write_frame(f, 0.1 * (f - 1) as f64, None, None).unwrap();
        }
        w.finish().unwrap();
        let mut seq = RgbdSequence::open(&dir).unwrap();
        let ts = |f: Frame| {
            f.imu
                .iter()
                .map(|s| (s.t * 100.0).round() as i32)
                .collect::<Vec<_>>()
        };
        assert_eq!(ts(seq.next_frame(false).unwrap().unwrap()), vec![0]);
        assert_eq!(ts(seq.next_frame(false).unwrap().unwrap()), vec![0, 5, 10]);
        assert_eq!(
            ts(seq.next_frame(false).unwrap().unwrap()),
            vec![10, 15, 20]
        );
        assert!(seq.next_frame(false).is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn rejects_bad_imu_rows_with_file_and_line() {
        for (body, needles) in [
            (
                "0.0,0,0,0,0,0,0\n0.1,NaN,0,0,0,0,0\n",
                &["imu.csv:3", "gx"][..],
            ),
            (
                "0.0,0,0,0,0,0,0\n0.1,inf,0,0,0,0,0\n",
                &["imu.csv:3", "not finite"][..],
            ),
            (
                "0.0,0,0,0,0,0,0\n0.0,0,0,0,0,0,0\n",
                &["imu.csv:3", "duplicate"][..],
            ),
            (
                "0.1,0,0,0,0,0,0\n0.05,0,0,0,0,0,0\n",
                &["imu.csv:3", "decreasing"][..],
            ),
            ("0.1,0,0,0,0,0\n", &["imu.csv:2", "7"][..]),
        ] {
            let dir = scratch("badimu");
            write_seq(&dir);
            std::fs::write(dir.join(IMU_FILE), format!("{IMU_HEADER}\n{body}")).unwrap();
            expect_frame_error(&dir, false, needles);
            let _ = std::fs::remove_dir_all(&dir);
        }
        let dir = scratch("badheader");
        write_seq(&dir);
        std::fs::write(dir.join(IMU_FILE), "time,gx\n").unwrap();
        let e = RgbdSequence::open(&dir).unwrap_err().to_string();
        assert!(e.contains("imu.csv:1") && e.contains("header"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
