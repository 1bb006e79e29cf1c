//! The streamed files `imu.csv` and `times.txt`: checked line-by-line readers (with the time unit
//! declared or detected), the IMU stream cut into per-frame windows, and whole-file reads and
//! parses for tools and tests.

use std::path::Path;

use rotrack_core::{Error, ImuSample, Result};

use rotrack_source::imu_stream::ImuStream;

use crate::camera::{TimeUnit, TIME_UNIT_RULE};
use crate::csv::{expect_one_header, CsvLines};
use crate::names::{IMU_GYRO_HEADER, IMU_HEADER};

/// Times at or above this (in magnitude) are nanoseconds when the unit is detected.
const NS_THRESHOLD: f64 = 1e11;
/// In a file detected as seconds, a step this large between rows means the file is nanoseconds.
const MAX_SECONDS_STEP: f64 = 1e5;

/// Turns one file's time column into seconds, in the declared unit or the one its first row shows
/// ([`TIME_UNIT_RULE`]).
struct TimeColumn {
    declared: TimeUnit,
    /// Seconds per unit, once known.
    scale: Option<f64>,
    prev_raw: Option<f64>,
}

impl TimeColumn {
    fn new(declared: TimeUnit) -> Self {
        let scale = match declared {
            TimeUnit::Auto => None,
            TimeUnit::S => Some(1.0),
            TimeUnit::Ns => Some(1e-9),
        };
        TimeColumn {
            declared,
            scale,
            prev_raw: None,
        }
    }

    /// `raw` (row `line` of `path`) in seconds.
    fn seconds(&mut self, path: &Path, line: usize, raw: f64) -> Result<f64> {
        let ambiguous = |why: String| {
            Error::parse(
                path,
                line,
                format!(
                    "cannot tell the time unit: {why}; the rule: {TIME_UNIT_RULE}; declare `time_unit = \"s\"` or `\"ns\"` in camera.toml ([times] for times.txt, [imu] for imu.csv)"
                ),
            )
        };
        let scale = match self.scale {
            Some(s) => s,
            None => {
                let s = if raw.abs() < NS_THRESHOLD {
                    1.0
                } else if raw.fract() == 0.0 {
                    1e-9
                } else {
                    return Err(ambiguous(format!(
                        "the first time {raw} is at least 1e11 but not a whole number"
                    )));
                };
                self.scale = Some(s);
                s
            }
        };
        if self.declared.is_auto() && scale == 1.0 {
            if let Some(p) = self.prev_raw {
                if raw - p >= MAX_SECONDS_STEP {
                    return Err(ambiguous(format!(
                        "read as seconds, the step from {p} to {raw} is 1e5 or more (nanoseconds from a small origin?)"
                    )));
                }
            }
            self.prev_raw = Some(raw);
        }
        Ok(raw * scale)
    }
}

/// Streams `imu.csv`, checking the header, finiteness and strictly increasing times. A gyro-only
/// file (header `t,gx,gy,gz`) gives samples with zero acceleration.
struct ImuReader {
    csv: CsvLines,
    clock: TimeColumn,
    has_accel: bool,
    last_t: Option<f64>,
    done: bool,
}

impl ImuReader {
    fn new(mut csv: CsvLines, unit: TimeUnit) -> Result<Self> {
        let which = expect_one_header(&mut csv, &[IMU_HEADER, IMU_GYRO_HEADER])?;
        Ok(ImuReader {
            csv,
            clock: TimeColumn::new(unit),
            has_accel: which == 0,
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
        let (raw_t, gyro, accel) = if self.has_accel {
            let v = self
                .csv
                .numbers(line, &text, &["t", "gx", "gy", "gz", "ax", "ay", "az"])?;
            (v[0], [v[1], v[2], v[3]], [v[4], v[5], v[6]])
        } else {
            let v = self.csv.numbers(line, &text, &["t", "gx", "gy", "gz"])?;
            (v[0], [v[1], v[2], v[3]], [0.0; 3])
        };
        let t = self.clock.seconds(&self.csv.path, line, raw_t)?;
        if let Some(prev) = self.last_t {
            if t <= prev {
                let what = if t == prev { "duplicate" } else { "decreasing" };
                return Err(Error::parse(
                    &self.csv.path,
                    line,
                    format!("{what} IMU timestamp {t} s (previous sample at {prev} s); times must increase strictly"),
                ));
            }
        }
        self.last_t = Some(t);
        Ok(Some(ImuSample { t, gyro, accel }))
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
    pub(super) fn open(path: &Path, unit: TimeUnit) -> Result<Self> {
        Ok(ImuWindows {
            reader: ImuReader::new(CsvLines::open(path)?, unit)?,
            stream: ImuStream::new(),
        })
    }

    /// Whether the file has accelerometer columns (false for a gyro-only file).
    pub(super) fn has_accel(&self) -> bool {
        self.reader.has_accel
    }

    /// See [`ImuStream::set_lookahead`].
    pub(super) fn set_lookahead(&mut self, seconds: f64) {
        self.stream.set_lookahead(seconds);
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

    /// Reads the rest of the file through the same checks (after the last frame), so that a bad
    /// row after the last frame's window is an error too; the samples are not kept.
    pub(super) fn check_rest(&mut self) -> Result<()> {
        while self.reader.next_sample()?.is_some() {}
        Ok(())
    }
}

/// Streams `times.txt` (`frame,t` or `frame t`), checking frame order and increasing times.
pub(super) struct TimesReader {
    csv: CsvLines,
    clock: TimeColumn,
    last_t: Option<f64>,
    /// The last frame read.
    last_frame: u32,
}

impl TimesReader {
    /// Opens `times.txt`; no line is read yet.
    pub(super) fn open(path: &Path, unit: TimeUnit) -> Result<Self> {
        Ok(Self::new(CsvLines::open(path)?, unit))
    }

    fn new(csv: CsvLines, unit: TimeUnit) -> Self {
        TimesReader {
            csv,
            clock: TimeColumn::new(unit),
            last_t: None,
            last_frame: 0,
        }
    }

    /// Reads the rows after the last frame through the same checks (frame numbers that go on
    /// from the last frame's, increasing times, two numbers per row), so that a bad row anywhere
    /// in `times.txt` is an error, those beyond `seqLength` included; the times are not kept.
    pub(super) fn check_rest(&mut self) -> Result<()> {
        loop {
            let want = self
                .last_frame
                .checked_add(1)
                .ok_or_else(|| Error::parse(&self.csv.path, self.csv.line, "too many frames"))?;
            if self.next_row(want)?.is_none() {
                return Ok(());
            }
        }
    }

    /// The next row as `(frame, t in seconds)`, checking that frame is `want` and t increases;
    /// `None` at the end of the file.
    fn next_row(&mut self, want: u32) -> Result<Option<(usize, f64)>> {
        let Some((line, text)) = self.csv.next_line()? else {
            return Ok(None);
        };
        let [f, raw] = self.csv.numbers_or_spaced(line, &text, &["frame", "t"])?;
        if f != want as f64 {
            return Err(Error::parse(
                &self.csv.path,
                line,
                format!("expected frame {want}, found `{f}`"),
            ));
        }
        let t = self.clock.seconds(&self.csv.path, line, raw)?;
        if let Some(prev) = self.last_t {
            if t <= prev {
                return Err(Error::parse(
                    &self.csv.path,
                    line,
                    format!(
                        "frame {want} time {t} s does not increase (previous frame at {prev} s)"
                    ),
                ));
            }
        }
        self.last_t = Some(t);
        self.last_frame = want;
        Ok(Some((line, t)))
    }

    /// The time of `frame`, the next line, in seconds.
    pub(super) fn next_time(&mut self, frame: u32) -> Result<f64> {
        match self.next_row(frame)? {
            Some((_, t)) => Ok(t),
            None => Err(Error::parse(
                &self.csv.path,
                self.csv.line,
                format!("file ends before frame {frame} (seqinfo.ini promises more frames)"),
            )),
        }
    }

    fn read_all(mut self) -> Result<Vec<(u32, f64)>> {
        let mut out = Vec::new();
        loop {
            let want = out.len() as u32 + 1;
            match self.next_row(want)? {
                Some((_, t)) => out.push((want, t)),
                None => return Ok(out),
            }
        }
    }
}

fn read_all_imu(mut r: ImuReader) -> Result<Vec<ImuSample>> {
    let mut out = Vec::new();
    while let Some(s) = r.next_sample()? {
        out.push(s);
    }
    Ok(out)
}

/// Reads a whole `imu.csv` (for tools and tests; the reader itself streams), its time unit detected
/// ([`TimeUnit::Auto`]).
pub fn read_imu(path: &Path) -> Result<Vec<ImuSample>> {
    read_imu_with(path, TimeUnit::Auto)
}

/// Reads a whole `imu.csv` whose `t` column is in `unit` (`[imu] time_unit` of `camera.toml`).
pub fn read_imu_with(path: &Path, unit: TimeUnit) -> Result<Vec<ImuSample>> {
    read_all_imu(ImuReader::new(CsvLines::open(path)?, unit)?)
}

/// Parses the text of an `imu.csv` (`t,gx,gy,gz,ax,ay,az` or gyro-only `t,gx,gy,gz`, times in
/// `unit`, returned in seconds); `path` names it in errors.
pub fn parse_imu(text: &str, path: &Path, unit: TimeUnit) -> Result<Vec<ImuSample>> {
    read_all_imu(ImuReader::new(CsvLines::from_text(path, text), unit)?)
}

/// Reads a whole `times.txt` into `(frame, t)` pairs, checking order, its time unit detected
/// ([`TimeUnit::Auto`]).
pub fn read_times(path: &Path) -> Result<Vec<(u32, f64)>> {
    read_times_with(path, TimeUnit::Auto)
}

/// Reads a whole `times.txt` whose `t` column is in `unit` (`[times] time_unit` of `camera.toml`).
pub fn read_times_with(path: &Path, unit: TimeUnit) -> Result<Vec<(u32, f64)>> {
    TimesReader::open(path, unit)?.read_all()
}

/// Parses the text of a `times.txt` (rows `frame,t` or `frame t`, times in `unit`, returned in
/// seconds); `path` names it in errors.
pub fn parse_times(text: &str, path: &Path, unit: TimeUnit) -> Result<Vec<(u32, f64)>> {
    TimesReader::new(CsvLines::from_text(path, text), unit).read_all()
}

#[cfg(test)]
mod tests {
    use rotrack_core::Frame;

    use crate::fixtures::{expect_frame_error, sample, scratch, write_seq};
    use crate::{CameraFile, ColorCamera, RgbdSequence, RgbdWriter, IMU_FILE, IMU_HEADER};
    use rotrack_source::FrameSource;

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

#[cfg(test)]
mod unit_tests {
    use std::path::Path;

    use super::{parse_imu, parse_times};
    use crate::fixtures::{scratch, write_seq};
    use crate::{CameraFile, RgbdSequence, TimeUnit, CAMERA_FILE, IMU_FILE, TIMES_FILE};
    use rotrack_source::FrameSource;

    const T: &str = "seq/times.txt";
    const I: &str = "seq/imu.csv";

    #[test]
    fn times_in_nanoseconds_declared_or_detected() {
        let p = Path::new(T);
        // Declared: any magnitude is nanoseconds.
        let ns = "1,0\n2,33333333\n3,66666667\n";
        let got = parse_times(ns, p, TimeUnit::Ns).unwrap();
        assert_eq!(got[1], (2, 0.033333333));
        // Detected: a whole first time of at least 1e11 (here since the epoch), space-separated too.
        let epoch = "1 1700000000000000000\n2\t1700000000033333333\n3, 1700000000066666667\n";
        let got = parse_times(epoch, p, TimeUnit::Auto).unwrap();
        assert!((got[0].1 - 1.7e9).abs() < 1e-6);
        assert!((got[1].1 - got[0].1 - 0.0333333).abs() < 1e-6, "{got:?}");
        // Seconds stay seconds, detected or declared.
        let s = "1,0\n2,0.5\n3,1\n";
        assert_eq!(parse_times(s, p, TimeUnit::Auto).unwrap()[2], (3, 1.0));
        assert_eq!(parse_times(s, p, TimeUnit::S).unwrap()[2], (3, 1.0));
        // Declared seconds are trusted even when large.
        assert!(parse_times("1,1700000000000000000\n", p, TimeUnit::S).is_ok());
    }

    #[test]
    fn ambiguous_times_are_refused_naming_file_and_rule() {
        let p = Path::new(T);
        for (text, line, why) in [
            // At least 1e11 but fractional: neither plausible seconds nor nanoseconds.
            (
                "1,123456789012.5\n2,123456789013.5\n",
                "times.txt:1",
                "not a whole number",
            ),
            // Nanoseconds from a small origin: the first time reads as seconds, the step does not.
            ("1,0\n2,33333333\n", "times.txt:2", "step"),
            ("1,5000000000\n2,5033333333\n", "times.txt:2", "step"),
        ] {
            let e = parse_times(text, p, TimeUnit::Auto)
                .unwrap_err()
                .to_string();
            for needle in [line, why, "the rule", "1e11", "time_unit", "[times]"] {
                assert!(e.contains(needle), "`{e}` lacks `{needle}`");
            }
        }
        // The same rule for imu.csv, pointing at [imu].
        let imu = "t,gx,gy,gz\n0,0,0,0\n5000000,0,0,0\n";
        let e = parse_imu(imu, Path::new(I), TimeUnit::Auto)
            .unwrap_err()
            .to_string();
        assert!(e.contains("imu.csv:3") && e.contains("[imu]"), "{e}");
        assert!(parse_imu(imu, Path::new(I), TimeUnit::Ns).is_ok());
    }

    #[test]
    fn gyro_only_and_nanosecond_imu() {
        let p = Path::new(I);
        let got = parse_imu(
            "t, gx, gy, gz\n0.0,0.1,0.2,0.3\n0.005,1,2,3\n",
            p,
            TimeUnit::Auto,
        )
        .unwrap();
        assert_eq!(got.len(), 2);
        assert_eq!(got[1].gyro, [1.0, 2.0, 3.0]);
        assert_eq!(got[1].accel, [0.0; 3]);
        let e = parse_imu("t,gx,gy,gz\n0,1,2,3,4,5,6\n", p, TimeUnit::Auto)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("imu.csv:2") && e.contains("4 comma-separated"),
            "{e}"
        );
        let e = parse_imu("t,gx,gy\n", p, TimeUnit::Auto)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t,gx,gy,gz,ax,ay,az") && e.contains("`t,gx,gy,gz`"),
            "{e}"
        );
        let ns = "t,gx,gy,gz,ax,ay,az\n1700000000000000000,0,0,0,0,-9.8,0\n1700000000005000000,0,0,0,0,-9.8,0\n";
        let got = parse_imu(ns, p, TimeUnit::Ns).unwrap();
        assert!((got[1].t - got[0].t - 0.005).abs() < 1e-6);
        assert_eq!(parse_imu(ns, p, TimeUnit::Auto).unwrap(), got);
    }

    #[test]
    fn a_folder_with_nanosecond_streams_and_a_gyro_only_imu() {
        let dir = scratch("ns");
        let samples = write_seq(&dir);
        // Frames 0.1 s apart from 1 s after boot (below 1e11 ns, so it must be declared); IMU in ns
        // since the same origin, gyro only.
        let times: String = (1..=4)
            .map(|f| format!("{f},{}\n", 1_000_000_000u64 + (f - 1) * 100_000_000))
            .collect();
        std::fs::write(dir.join(TIMES_FILE), times).unwrap();
        let imu: String = samples
            .iter()
            .map(|s| {
                let ns = ((s.t + 1.0) * 1e9).round() as i64;
                format!("{ns},{},{},{}\n", s.gyro[0], s.gyro[1], s.gyro[2])
            })
            .collect();
        std::fs::write(dir.join(IMU_FILE), format!("t,gx,gy,gz\n{imu}")).unwrap();
        // Undeclared: refused at the second IMU row (which frame 1 reads first), not read as seconds.
        let mut seq = RgbdSequence::open(&dir).unwrap();
        let e = seq.next_frame(false).unwrap().unwrap_err().to_string();
        assert!(
            e.contains("imu.csv:3") && e.contains("cannot tell the time unit"),
            "{e}"
        );
        assert!(seq.next_frame(false).is_none());
        let mut cam = CameraFile::read(&dir.join(CAMERA_FILE)).unwrap();
        cam.times.time_unit = TimeUnit::Ns;
        cam.imu.time_unit = TimeUnit::Ns;
        cam.write(&dir.join(CAMERA_FILE)).unwrap();
        let mut seq = RgbdSequence::open(&dir).unwrap();
        assert_eq!(seq.imu_has_accel(), Some(false));
        let mut n = 0;
        while let Some(f) = seq.next_frame(false) {
            let f = f.unwrap();
            n += 1;
            assert!((f.timestamp - (1.0 + 0.1 * (n - 1) as f64)).abs() < 1e-9);
            assert!(f.imu.iter().all(|s| s.accel == [0.0; 3]));
            let tau = f.timestamp + 0.004;
            assert!(f.imu.last().unwrap().t >= tau - 1e-9);
        }
        assert_eq!(n, 4);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
