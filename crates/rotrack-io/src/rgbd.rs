//! The RGB-D + IMU sequence format of `docs/FORMAT.md`: the camera file, a streaming reader and a writer.
//!
//! A sequence is a MOTChallenge folder plus `camera.toml`, `times.txt`, `imu.csv`, `depth/` and the
//! simulator's extra ground truth under `gt/`. This module is the only code that knows those files.
//!
//! # Reading
//! [`RgbdSequence::open`] reads `seqinfo.ini` and `camera.toml` and then streams: each call of
//! [`FrameSource::next_frame`] reads one line of `times.txt`, as many lines of `imu.csv` as the frame
//! needs, one depth PNG and (when asked) one colour image. Nothing is loaded for the whole sequence.
//! Each [`Frame`] carries:
//! - `timestamp`: from `times.txt` (camera clock), or `(index - 1) / frameRate` without that file;
//! - `depth`: always, when the sequence has a `depth/` folder (size checked against the colour frame);
//! - `intrinsics` and `imu_extrinsics` from `camera.toml` (`imu_extrinsics` only when `imu.csv` exists);
//! - `imu`: the samples of the interval `[τ(k-1), τ(k)]` in IMU time, `τ = t + time_offset_s`,
//!   *including the bracketing samples*: the last sample at or before `τ(k-1)` and the first at or
//!   after `τ(k)` (when the stream has them). Consecutive frames therefore share their boundary
//!   sample(s). Frame 1 gets every sample from the start of `imu.csv` up to its bracket at `τ(1)`.
//!
//! Bad input is an error naming the file and line, or the frame: non-finite IMU values, IMU timestamps
//! that do not increase strictly (duplicates included), frame times that do not increase, a frame
//! number out of order in `times.txt`, depth whose size differs from the colour frame, missing files.
//!
//! # Writing
//! [`RgbdWriter::create`] writes `seqinfo.ini` and `camera.toml` and opens the streamed files; then call,
//! in any interleaving, [`RgbdWriter::write_frame`] (times.txt + images, frames in order 1, 2, ...),
//! [`RgbdWriter::write_imu`] (strictly increasing times), and the optional ground-truth writers
//! [`RgbdWriter::write_detection`], [`RgbdWriter::write_gt_box`], [`RgbdWriter::write_point`],
//! [`RgbdWriter::write_warp`], [`RgbdWriter::write_rotation`], [`RgbdWriter::write_instances`]; finish
//! with [`RgbdWriter::finish`], which flushes everything. A file is only created when something is
//! written to it (`imu.csv` and `times.txt` always exist). Numbers are written with Rust's shortest
//! round-trip formatting, so reading back gives the same `f64` values.
//!
//! ```no_run
//! use std::path::Path;
//! use rotrack_core::{ImuSample, DepthImage};
//! use rotrack_io::rgbd::{CameraFile, RgbdWriter};
//! # fn main() -> rotrack_core::Result<()> {
//! let camera = CameraFile::default(); // 640x480, f = 615, 200 Hz IMU
//! let mut w = RgbdWriter::create(Path::new("out/SIM-01"), "SIM-01", 30.0, &camera)?;
//! w.write_imu(&ImuSample { t: 0.0, gyro: [0.0; 3], accel: [0.0, -9.81, 0.0] })?;
//! let depth = DepthImage { width: 640, height: 480, data: vec![1000; 640 * 480], scale_m: 0.001 };
//! w.write_frame(1, 0.0, None, Some(&depth))?;
//! w.finish()?;
//! # Ok(()) }
//! ```

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use rotrack_core::{
    Affine2, ColorImage, DepthImage, Detection, Error, Frame, ImuExtrinsics, ImuSample, Intrinsics,
    Result,
};

use crate::images::{load_depth, save_color, save_depth};
use crate::mot::SeqInfo;
use crate::source::{FrameSource, MotSequence};

/// The camera file name inside a sequence folder; its presence marks an RGB-D + IMU sequence.
pub const CAMERA_FILE: &str = "camera.toml";
/// The frame timestamps file.
pub const TIMES_FILE: &str = "times.txt";
/// The IMU samples file.
pub const IMU_FILE: &str = "imu.csv";
/// The depth folder.
pub const DEPTH_DIR: &str = "depth";
/// The header line of `imu.csv`.
pub const IMU_HEADER: &str = "t,gx,gy,gz,ax,ay,az";
/// The header line of `gt/points.csv`.
pub const POINTS_HEADER: &str = "frame,id,x,y,z,u,v,visibility";
/// The header line of `gt/rotation.csv`.
pub const ROTATION_HEADER: &str = "frame,r00,r01,r02,r10,r11,r12,r20,r21,r22";

/// `[color]` of `camera.toml`: pinhole intrinsics and size of the colour camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorCamera {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl Default for ColorCamera {
    fn default() -> Self {
        ColorCamera {
            fx: 615.0,
            fy: 615.0,
            cx: 320.0,
            cy: 240.0,
            width: 640,
            height: 480,
        }
    }
}

/// `[depth]` of `camera.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthCamera {
    /// Metres per raw unit (default 0.001: millimetres).
    pub scale_m: f64,
    /// Closer readings are invalid and written as 0 (default 0.2 m).
    pub min_m: f64,
    /// Farther readings are invalid and written as 0 (default 10 m).
    pub max_m: f64,
}

impl Default for DepthCamera {
    fn default() -> Self {
        DepthCamera {
            scale_m: 0.001,
            min_m: 0.2,
            max_m: 10.0,
        }
    }
}

/// `[imu]` of `camera.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuMount {
    /// Rotation taking IMU-frame vectors to the colour camera frame, `v_cam = R v_imu`, row-major
    /// (default identity).
    pub rotation: [[f64; 3]; 3],
    /// The IMU time of an event that the camera stamps `t` is `t + time_offset_s` (default 0).
    pub time_offset_s: f64,
    /// Nominal sample rate in Hz (default 200), informative.
    pub rate_hz: f64,
}

impl Default for ImuMount {
    fn default() -> Self {
        ImuMount {
            rotation: ImuExtrinsics::default().imu_to_camera,
            time_offset_s: 0.0,
            rate_hz: 200.0,
        }
    }
}

/// The contents of `camera.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// Colour intrinsics and size.
    pub color: ColorCamera,
    /// Depth scale and valid range.
    #[serde(default)]
    pub depth: DepthCamera,
    /// IMU mounting and clock.
    #[serde(default)]
    pub imu: ImuMount,
}

impl CameraFile {
    /// Reads and checks a `camera.toml`; errors name the file (and line for syntax errors).
    pub fn read(path: &Path) -> Result<CameraFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses and checks the text of a `camera.toml`; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<CameraFile> {
        let cam: CameraFile = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].lines().count().max(1))
                .unwrap_or(0);
            Error::parse(path, line, e.message().trim().to_string())
        })?;
        cam.check().map_err(|m| Error::parse(path, 0, m))?;
        Ok(cam)
    }

    /// Checks values that serde cannot: positive focal lengths and sizes, finite numbers, a rotation.
    pub fn check(&self) -> std::result::Result<(), String> {
        let c = &self.color;
        if ![c.fx, c.fy, c.cx, c.cy].iter().all(|v| v.is_finite()) || c.fx <= 0.0 || c.fy <= 0.0 {
            return Err("[color] fx, fy must be positive and fx, fy, cx, cy finite".into());
        }
        if c.width == 0 || c.height == 0 {
            return Err("[color] width and height must be positive".into());
        }
        let d = &self.depth;
        if !(d.scale_m.is_finite() && d.scale_m > 0.0) {
            return Err("[depth] scale_m must be positive".into());
        }
        if !(d.min_m.is_finite() && d.max_m.is_finite() && d.min_m >= 0.0 && d.max_m > d.min_m) {
            return Err("[depth] needs 0 <= min_m < max_m".into());
        }
        let r = &self.imu.rotation;
        if !r.iter().flatten().all(|v| v.is_finite()) {
            return Err("[imu] rotation has a non-finite entry".into());
        }
        // R Rᵀ = I within a loose tolerance: hand-typed rotations carry few decimals.
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-3 {
                    return Err(format!(
                        "[imu] rotation is not a rotation matrix (row {i} · row {j} = {dot})"
                    ));
                }
            }
        }
        if det3(r) < 0.0 {
            return Err("[imu] rotation has determinant -1 (a reflection)".into());
        }
        if !self.imu.time_offset_s.is_finite() {
            return Err("[imu] time_offset_s must be finite".into());
        }
        if !(self.imu.rate_hz.is_finite() && self.imu.rate_hz > 0.0) {
            return Err("[imu] rate_hz must be positive".into());
        }
        Ok(())
    }

    /// Writes the file as TOML.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = toml::to_string(self)
            .map_err(|e| Error::parse(path, 0, format!("cannot serialize: {e}")))?;
        std::fs::write(path, text).map_err(|e| Error::io(path, e))
    }

    /// The colour intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            fx: self.color.fx,
            fy: self.color.fy,
            cx: self.color.cx,
            cy: self.color.cy,
        }
    }

    /// The IMU rotation and clock offset.
    pub fn imu_extrinsics(&self) -> ImuExtrinsics {
        ImuExtrinsics {
            imu_to_camera: self.imu.rotation,
            time_offset_s: self.imu.time_offset_s,
        }
    }
}

fn det3(r: &[[f64; 3]; 3]) -> f64 {
    r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
}

/// Whether `dir` holds an RGB-D + IMU sequence (it has a `camera.toml`).
pub fn is_rgbd_sequence(dir: &Path) -> bool {
    dir.join(CAMERA_FILE).is_file()
}

/// `<dir>/depth/<frame:06>.png`.
pub fn depth_path(dir: &Path, frame: u32) -> PathBuf {
    dir.join(DEPTH_DIR).join(format!("{frame:06}.png"))
}

/// `<dir>/gt/instances/<frame:06>.png`.
pub fn instances_path(dir: &Path, frame: u32) -> PathBuf {
    dir.join("gt")
        .join("instances")
        .join(format!("{frame:06}.png"))
}

// ---------------------------------------------------------------------------------------------------
// Line readers

/// Streams numeric CSV rows of a file, one line at a time, with 1-based line numbers.
struct CsvLines {
    path: PathBuf,
    lines: std::io::Lines<BufReader<File>>,
    line: usize,
}

impl CsvLines {
    fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        Ok(CsvLines {
            path: path.to_path_buf(),
            lines: BufReader::new(file).lines(),
            line: 0,
        })
    }

    /// The next non-empty line, trimmed, with its number.
    fn next_line(&mut self) -> Result<Option<(usize, String)>> {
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
    fn numbers<const N: usize>(
        &self,
        line: usize,
        text: &str,
        names: &[&str; N],
    ) -> Result<[f64; N]> {
        let cols: Vec<&str> = text.split(',').map(str::trim).collect();
        if cols.len() != N {
            return Err(Error::parse(
                &self.path,
                line,
                format!(
                    "expected {N} comma-separated fields ({}), found {}",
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

/// Streams `imu.csv`, checking the header, finiteness and strictly increasing times.
struct ImuReader {
    csv: CsvLines,
    last_t: Option<f64>,
    done: bool,
}

impl ImuReader {
    fn open(path: &Path) -> Result<Self> {
        let mut csv = CsvLines::open(path)?;
        match csv.next_line()? {
            Some((_, h)) if h.replace(' ', "") == IMU_HEADER => {}
            Some((line, h)) => {
                return Err(Error::parse(
                    path,
                    line,
                    format!("expected the header `{IMU_HEADER}`, found `{h}`"),
                ))
            }
            None => {
                return Err(Error::parse(
                    path,
                    0,
                    format!("empty file; expected the header `{IMU_HEADER}`"),
                ))
            }
        }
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

/// The IMU stream cut into per-frame windows with bracketing samples.
struct ImuWindows {
    reader: ImuReader,
    /// Read-ahead: samples not yet fully consumed, increasing in time.
    buf: VecDeque<ImuSample>,
    prev_tau: Option<f64>,
}

impl ImuWindows {
    /// The samples of `[prev τ, tau]` with their brackets; advances the stream.
    fn window(&mut self, tau: f64) -> Result<Vec<ImuSample>> {
        // Read until one sample lies at or after `tau` (the upper bracket) or the file ends.
        while self.buf.back().is_none_or(|s| s.t < tau) {
            match self.reader.next_sample()? {
                Some(s) => self.buf.push_back(s),
                None => break,
            }
        }
        let start = match self.prev_tau {
            // The last sample at or before the previous frame's time; the first sample when none is.
            Some(p) => self.buf.iter().rposition(|s| s.t <= p).unwrap_or(0),
            None => 0,
        };
        let end = self
            .buf
            .iter()
            .position(|s| s.t >= tau)
            .map_or(self.buf.len(), |i| i + 1);
        let out: Vec<ImuSample> = self.buf.range(start..end.max(start)).copied().collect();
        // Keep the last sample at or before `tau`: the next frame's lower bracket.
        if let Some(keep) = self.buf.iter().rposition(|s| s.t <= tau) {
            self.buf.drain(..keep);
        }
        self.prev_tau = Some(tau);
        Ok(out)
    }
}

/// Streams `times.txt` (`frame,t`), checking frame order and increasing times.
struct TimesReader {
    csv: CsvLines,
    last_t: Option<f64>,
}

impl TimesReader {
    fn next_time(&mut self, frame: u32) -> Result<f64> {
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

// ---------------------------------------------------------------------------------------------------
// Reader

/// A streaming reader of an RGB-D + IMU sequence folder; see the [module docs](self).
pub struct RgbdSequence {
    inner: MotSequence,
    camera: CameraFile,
    times: Option<TimesReader>,
    imu: Option<ImuWindows>,
    has_depth: bool,
    failed: bool,
}

impl std::fmt::Debug for RgbdSequence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RgbdSequence")
            .field("dir", &self.inner.dir())
            .field("camera", &self.camera)
            .field("has_times", &self.times.is_some())
            .field("has_imu", &self.imu.is_some())
            .field("has_depth", &self.has_depth)
            .finish()
    }
}

impl RgbdSequence {
    /// Opens a sequence folder: reads `seqinfo.ini` and `camera.toml` (checking that their image sizes
    /// agree) and opens `times.txt` and `imu.csv` when present.
    pub fn open(dir: &Path) -> Result<Self> {
        let inner = MotSequence::open(dir)?;
        let cam_path = dir.join(CAMERA_FILE);
        let camera = CameraFile::read(&cam_path)?;
        let info = inner.info();
        if (camera.color.width, camera.color.height) != (info.im_width, info.im_height) {
            return Err(Error::parse(
                &cam_path,
                0,
                format!(
                    "[color] size {}x{} differs from seqinfo.ini imWidth x imHeight {}x{}",
                    camera.color.width, camera.color.height, info.im_width, info.im_height
                ),
            ));
        }
        let times_path = dir.join(TIMES_FILE);
        let times = if times_path.is_file() {
            Some(TimesReader {
                csv: CsvLines::open(&times_path)?,
                last_t: None,
            })
        } else {
            None
        };
        let imu_path = dir.join(IMU_FILE);
        let imu = if imu_path.is_file() {
            Some(ImuWindows {
                reader: ImuReader::open(&imu_path)?,
                buf: VecDeque::new(),
                prev_tau: None,
            })
        } else {
            None
        };
        let has_depth = dir.join(DEPTH_DIR).is_dir();
        Ok(RgbdSequence {
            inner,
            camera,
            times,
            imu,
            has_depth,
            failed: false,
        })
    }

    /// The parsed `camera.toml`.
    pub fn camera(&self) -> &CameraFile {
        &self.camera
    }

    fn read_frame(&mut self, want_color: bool) -> Option<Result<Frame>> {
        let mut frame = match self.inner.next_frame(want_color)? {
            Ok(f) => f,
            Err(e) => return Some(Err(e)),
        };
        Some(self.fill(&mut frame).map(|()| frame))
    }

    fn fill(&mut self, frame: &mut Frame) -> Result<()> {
        let index = frame.index;
        if let Some(times) = &mut self.times {
            frame.timestamp = times.next_time(index)?;
        }
        frame.intrinsics = Some(self.camera.intrinsics());
        if self.has_depth {
            let path = depth_path(self.inner.dir(), index);
            if !path.is_file() {
                return Err(Error::frame(
                    index,
                    format!("missing depth image {}", path.display()),
                ));
            }
            let depth = load_depth(&path, self.camera.depth.scale_m)?;
            if (depth.width, depth.height) != (frame.width, frame.height) {
                return Err(Error::frame(
                    index,
                    format!(
                        "depth {} is {}x{} but the colour frame is {}x{}",
                        path.display(),
                        depth.width,
                        depth.height,
                        frame.width,
                        frame.height
                    ),
                ));
            }
            frame.depth = Some(Arc::new(depth));
        }
        if let Some(imu) = &mut self.imu {
            let ext = self.camera.imu_extrinsics();
            frame.imu = Arc::from(imu.window(frame.timestamp + ext.time_offset_s)?);
            frame.imu_extrinsics = Some(ext);
        }
        Ok(())
    }
}

impl FrameSource for RgbdSequence {
    fn info(&self) -> &SeqInfo {
        self.inner.info()
    }

    fn dir(&self) -> &Path {
        self.inner.dir()
    }

    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>> {
        // After an error the streams are in an unknown place: stop rather than yield shifted frames.
        if self.failed {
            return None;
        }
        let r = self.read_frame(load_color);
        if matches!(r, Some(Err(_))) {
            self.failed = true;
        }
        r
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
    let mut r = TimesReader {
        csv: CsvLines::open(path)?,
        last_t: None,
    };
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

/// One row of `gt/points.csv`: a ground-truth 3D target point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtPoint {
    /// 1-based frame.
    pub frame: u32,
    /// Ground-truth id.
    pub id: u64,
    /// Camera-frame position (x right, y down, z forward), metres.
    pub xyz: [f64; 3],
    /// Its projection in pixels.
    pub uv: (f64, f64),
    /// Visible fraction of the target, 0..1.
    pub visibility: f64,
}

/// Reads `gt/points.csv`.
pub fn read_points(path: &Path) -> Result<Vec<GtPoint>> {
    let mut csv = CsvLines::open(path)?;
    expect_header(&mut csv, POINTS_HEADER)?;
    let mut out = Vec::new();
    while let Some((line, text)) = csv.next_line()? {
        let v = csv.numbers(
            line,
            &text,
            &["frame", "id", "x", "y", "z", "u", "v", "visibility"],
        )?;
        out.push(GtPoint {
            frame: whole(&csv.path, line, v[0], "frame")? as u32,
            id: whole(&csv.path, line, v[1], "id")?,
            xyz: [v[2], v[3], v[4]],
            uv: (v[5], v[6]),
            visibility: v[7],
        });
    }
    Ok(out)
}

/// Reads `gt/rotation.csv` into `(frame, R)` rows (`v_k = R v_{k-1}`, row-major).
pub fn read_rotations(path: &Path) -> Result<Vec<(u32, [[f64; 3]; 3])>> {
    let mut csv = CsvLines::open(path)?;
    expect_header(&mut csv, ROTATION_HEADER)?;
    let mut out = Vec::new();
    while let Some((line, text)) = csv.next_line()? {
        let v = csv.numbers(
            line,
            &text,
            &[
                "frame", "r00", "r01", "r02", "r10", "r11", "r12", "r20", "r21", "r22",
            ],
        )?;
        let frame = whole(&csv.path, line, v[0], "frame")? as u32;
        out.push((
            frame,
            [[v[1], v[2], v[3]], [v[4], v[5], v[6]], [v[7], v[8], v[9]]],
        ));
    }
    Ok(out)
}

/// Reads a GMC-file (`index<TAB>h00<TAB>h01<TAB>h02<TAB>h10<TAB>h11<TAB>h12`, e.g. `gt/warps.txt`).
/// Row `i` is the warp into frame `i + 1`.
pub fn read_warps(path: &Path) -> Result<Vec<Affine2>> {
    let mut csv = CsvLines::open(path)?;
    let mut out = Vec::new();
    while let Some((line, text)) = csv.next_line()? {
        let joined = text.split_whitespace().collect::<Vec<_>>().join(",");
        let v = csv.numbers(
            line,
            &joined,
            &["index", "h00", "h01", "h02", "h10", "h11", "h12"],
        )?;
        if v[0] != out.len() as f64 {
            return Err(Error::parse(
                path,
                line,
                format!("expected index {}, found `{}`", out.len(), v[0]),
            ));
        }
        out.push(Affine2::new([v[1], v[2], v[3], v[4], v[5], v[6]]));
    }
    Ok(out)
}

fn expect_header(csv: &mut CsvLines, header: &str) -> Result<()> {
    match csv.next_line()? {
        Some((_, h)) if h.replace(' ', "") == header => Ok(()),
        Some((line, h)) => Err(Error::parse(
            &csv.path,
            line,
            format!("expected the header `{header}`, found `{h}`"),
        )),
        None => Err(Error::parse(
            &csv.path,
            0,
            format!("empty file; expected the header `{header}`"),
        )),
    }
}

fn whole(path: &Path, line: usize, v: f64, what: &str) -> Result<u64> {
    if v.fract() != 0.0 || v < 0.0 {
        return Err(Error::parse(
            path,
            line,
            format!("`{what}` must be a whole number >= 0, found {v}"),
        ));
    }
    Ok(v as u64)
}

// ---------------------------------------------------------------------------------------------------
// Writer

/// A text file created on first use.
struct LazyFile {
    path: PathBuf,
    header: Option<&'static str>,
    w: Option<BufWriter<File>>,
}

impl LazyFile {
    fn new(path: PathBuf, header: Option<&'static str>) -> Self {
        LazyFile {
            path,
            header,
            w: None,
        }
    }

    /// Creates the file (and its header) unless already open.
    fn open(&mut self) -> Result<&mut BufWriter<File>> {
        let w = match self.w.take() {
            Some(w) => w,
            None => {
                if let Some(parent) = self.path.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
                }
                let f = File::create(&self.path).map_err(|e| Error::io(&self.path, e))?;
                let mut w = BufWriter::new(f);
                if let Some(h) = self.header {
                    writeln!(w, "{h}").map_err(|e| Error::io(&self.path, e))?;
                }
                w
            }
        };
        Ok(self.w.insert(w))
    }

    fn line(&mut self, text: std::fmt::Arguments<'_>) -> Result<()> {
        let path = self.path.clone();
        let w = self.open()?;
        w.write_fmt(text)
            .and_then(|()| w.write_all(b"\n"))
            .map_err(|e| Error::io(path, e))
    }

    fn flush(&mut self) -> Result<()> {
        match &mut self.w {
            Some(w) => w.flush().map_err(|e| Error::io(&self.path, e)),
            None => Ok(()),
        }
    }
}

/// Writes an RGB-D + IMU sequence folder; see the [module docs](self) for the call order.
///
/// The writer refuses what the reader would reject (non-finite values, times that do not increase,
/// frames out of order, images of the wrong size), so a finished folder always reads back.
pub struct RgbdWriter {
    dir: PathBuf,
    camera: CameraFile,
    im_ext: String,
    times: LazyFile,
    imu: LazyFile,
    det: LazyFile,
    gt: LazyFile,
    points: LazyFile,
    warps: LazyFile,
    rotation: LazyFile,
    next_frame: u32,
    last_frame_t: Option<f64>,
    last_imu_t: Option<f64>,
    seq_length: u32,
    name: String,
    frame_rate: f64,
}

impl std::fmt::Debug for RgbdWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RgbdWriter")
            .field("dir", &self.dir)
            .field("next_frame", &self.next_frame)
            .finish()
    }
}

impl RgbdWriter {
    /// Creates (or reuses) `dir`, writes `camera.toml` and a provisional `seqinfo.ini` (rewritten by
    /// [`Self::finish`] with the final `seqLength`), and creates `times.txt` and `imu.csv`. Colour frames
    /// are PNG (`imExt=.png`).
    pub fn create(dir: &Path, name: &str, frame_rate: f64, camera: &CameraFile) -> Result<Self> {
        if !(frame_rate.is_finite() && frame_rate > 0.0) {
            return Err(Error::parse(
                dir.join("seqinfo.ini"),
                0,
                format!("frameRate must be positive, got {frame_rate}"),
            ));
        }
        camera
            .check()
            .map_err(|m| Error::parse(dir.join(CAMERA_FILE), 0, m))?;
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        camera.write(&dir.join(CAMERA_FILE))?;
        let mut w = RgbdWriter {
            dir: dir.to_path_buf(),
            camera: *camera,
            im_ext: ".png".into(),
            times: LazyFile::new(dir.join(TIMES_FILE), None),
            imu: LazyFile::new(dir.join(IMU_FILE), Some(IMU_HEADER)),
            det: LazyFile::new(dir.join("det").join("det.txt"), None),
            gt: LazyFile::new(dir.join("gt").join("gt.txt"), None),
            points: LazyFile::new(dir.join("gt").join("points.csv"), Some(POINTS_HEADER)),
            warps: LazyFile::new(dir.join("gt").join("warps.txt"), None),
            rotation: LazyFile::new(dir.join("gt").join("rotation.csv"), Some(ROTATION_HEADER)),
            next_frame: 1,
            last_frame_t: None,
            last_imu_t: None,
            seq_length: 0,
            name: name.to_string(),
            frame_rate,
        };
        w.write_seqinfo()?;
        // Both streams exist even when empty, so the reader sees an RGB-D + IMU sequence.
        w.times.open()?;
        w.imu.open()?;
        Ok(w)
    }

    /// The sequence folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The camera file written.
    pub fn camera(&self) -> &CameraFile {
        &self.camera
    }

    fn write_seqinfo(&self) -> Result<()> {
        let path = self.dir.join("seqinfo.ini");
        let text = format!(
            "[Sequence]\nname={}\nimDir=img1\nframeRate={}\nseqLength={}\nimWidth={}\nimHeight={}\nimExt={}\n",
            self.name, self.frame_rate, self.seq_length, self.camera.color.width, self.camera.color.height, self.im_ext
        );
        std::fs::write(&path, text).map_err(|e| Error::io(&path, e))
    }

    /// Writes frame `frame` (must be the next one: 1, 2, ...): its camera time `t` (seconds, strictly
    /// increasing) to `times.txt`, and the colour image (`img1/<frame:06>.png`) and depth image
    /// (`depth/<frame:06>.png`) when given. Images must have the camera file's size; depth is written
    /// with its raw values (use [`DepthCamera::scale_m`] units).
    pub fn write_frame(
        &mut self,
        frame: u32,
        t: f64,
        color: Option<&ColorImage>,
        depth: Option<&DepthImage>,
    ) -> Result<()> {
        let times_path = self.dir.join(TIMES_FILE);
        if frame != self.next_frame {
            return Err(Error::frame(
                frame,
                format!(
                    "frames must be written in order; expected frame {}",
                    self.next_frame
                ),
            ));
        }
        if !t.is_finite() || self.last_frame_t.is_some_and(|p| t <= p) {
            return Err(Error::parse(
                &times_path,
                frame as usize,
                format!("frame {frame} time {t} does not increase"),
            ));
        }
        let (w, h) = (self.camera.color.width, self.camera.color.height);
        if let Some(c) = color {
            if (c.width, c.height) != (w, h) || c.data.len() != (w * h * 3) as usize {
                return Err(Error::frame(
                    frame,
                    format!(
                        "colour image is {}x{}, camera is {w}x{h}",
                        c.width, c.height
                    ),
                ));
            }
            let dir = self.dir.join("img1");
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            save_color(&dir.join(format!("{frame:06}{}", self.im_ext)), c)?;
        }
        if let Some(d) = depth {
            if (d.width, d.height) != (w, h) || d.data.len() != (w * h) as usize {
                return Err(Error::frame(
                    frame,
                    format!("depth image is {}x{}, camera is {w}x{h}", d.width, d.height),
                ));
            }
            let dir = self.dir.join(DEPTH_DIR);
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            save_depth(&depth_path(&self.dir, frame), d)?;
        }
        self.times.line(format_args!("{frame},{t}"))?;
        self.last_frame_t = Some(t);
        self.next_frame += 1;
        self.seq_length = frame;
        Ok(())
    }

    /// Appends one IMU sample (IMU clock, strictly increasing; gyro rad/s, accel m/s², IMU axes).
    pub fn write_imu(&mut self, s: &ImuSample) -> Result<()> {
        let path = self.dir.join(IMU_FILE);
        if !(s.t.is_finite() && s.gyro.iter().chain(&s.accel).all(|v| v.is_finite())) {
            return Err(Error::parse(
                &path,
                0,
                format!("IMU sample at t = {} has a non-finite value", s.t),
            ));
        }
        if let Some(p) = self.last_imu_t.filter(|&p| s.t <= p) {
            return Err(Error::parse(
                &path,
                0,
                format!("IMU time {} does not increase (previous {p})", s.t),
            ));
        }
        let [gx, gy, gz] = s.gyro;
        let [ax, ay, az] = s.accel;
        self.imu
            .line(format_args!("{},{gx},{gy},{gz},{ax},{ay},{az}", s.t))?;
        self.last_imu_t = Some(s.t);
        Ok(())
    }

    /// Appends a detection to `det/det.txt` (`frame,-1,left,top,width,height,score,-1,-1,-1`).
    pub fn write_detection(&mut self, frame: u32, d: &Detection) -> Result<()> {
        let [l, t, w, h] = d.bbox.tlwh();
        self.det.line(format_args!(
            "{frame},-1,{l},{t},{w},{h},{},-1,-1,-1",
            d.score
        ))
    }

    /// Appends a ground-truth box to `gt/gt.txt` (`frame,id,left,top,width,height,1,1,visibility`).
    pub fn write_gt_box(
        &mut self,
        frame: u32,
        id: u64,
        bbox: &rotrack_core::BBox,
        visibility: f64,
    ) -> Result<()> {
        let [l, t, w, h] = bbox.tlwh();
        self.gt.line(format_args!(
            "{frame},{id},{l},{t},{w},{h},1,1,{visibility}"
        ))
    }

    /// Appends a ground-truth 3D point to `gt/points.csv`.
    pub fn write_point(&mut self, p: &GtPoint) -> Result<()> {
        let [x, y, z] = p.xyz;
        let (u, v) = p.uv;
        self.points.line(format_args!(
            "{},{},{x},{y},{z},{u},{v},{}",
            p.frame, p.id, p.visibility
        ))
    }

    /// Appends the true warp into `frame` to `gt/warps.txt` (GMC-file row `frame - 1`; write frame 1
    /// as the identity and frames in order).
    pub fn write_warp(&mut self, frame: u32, a: &Affine2) -> Result<()> {
        let m = &a.m;
        self.warps.line(format_args!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}",
            frame.saturating_sub(1),
            m[0][0],
            m[0][1],
            m[0][2],
            m[1][0],
            m[1][1],
            m[1][2]
        ))
    }

    /// Appends the true camera rotation from frame `frame - 1` to `frame` to `gt/rotation.csv`
    /// (`v_k = R v_{k-1}`, row-major; frame 1 is the identity).
    pub fn write_rotation(&mut self, frame: u32, r: &[[f64; 3]; 3]) -> Result<()> {
        self.rotation.line(format_args!(
            "{frame},{},{},{},{},{},{},{},{},{}",
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]
        ))
    }

    /// Writes `gt/instances/<frame:06>.png`: per-pixel gt ids (0 = background), camera-sized, row-major.
    pub fn write_instances(&mut self, frame: u32, ids: &[u16]) -> Result<()> {
        let (w, h) = (self.camera.color.width, self.camera.color.height);
        if ids.len() != (w * h) as usize {
            return Err(Error::frame(
                frame,
                format!("instance image has {} pixels, camera is {w}x{h}", ids.len()),
            ));
        }
        let path = instances_path(&self.dir, frame);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        save_depth(
            &path,
            &DepthImage {
                width: w,
                height: h,
                data: ids.to_vec(),
                scale_m: 1.0,
            },
        )
    }

    /// Flushes every file and rewrites `seqinfo.ini` with `seqLength` = the frames written.
    pub fn finish(mut self) -> Result<()> {
        for f in [
            &mut self.times,
            &mut self.imu,
            &mut self.det,
            &mut self.gt,
            &mut self.points,
            &mut self.warps,
            &mut self.rotation,
        ] {
            f.flush()?;
        }
        self.write_seqinfo()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::BBox;

    /// A fresh, empty folder under the system temp dir (no tempfile dependency needed).
    fn scratch(name: &str) -> PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = std::env::temp_dir().join(format!(
            "rotrack-io-rgbd-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn small_camera() -> CameraFile {
        CameraFile {
            color: ColorCamera {
                fx: 50.0,
                fy: 52.0,
                cx: 4.0,
                cy: 3.0,
                width: 8,
                height: 6,
            },
            depth: DepthCamera::default(),
            imu: ImuMount {
                time_offset_s: 0.004,
                ..Default::default()
            },
        }
    }

    fn sample(t: f64) -> ImuSample {
        ImuSample {
            t,
            gyro: [t, -t, 0.5 * t],
            accel: [0.0, -9.81, 0.1],
        }
    }

    /// Writes 4 frames at 10 fps and a 40 Hz IMU from -0.05 s to 0.35 s.
    fn write_seq(dir: &Path) -> Vec<ImuSample> {
        let cam = small_camera();
        let mut w = RgbdWriter::create(dir, "T", 10.0, &cam).unwrap();
        let samples: Vec<_> = (0..17).map(|i| sample(-0.05 + 0.025 * i as f64)).collect();
        for s in &samples {
            w.write_imu(s).unwrap();
        }
        for f in 1..=4u32 {
            let color = ColorImage::new(
                8,
                6,
                (0..144).map(|i| (i as u8).wrapping_mul(f as u8)).collect(),
            )
            .unwrap();
            let depth = DepthImage {
                width: 8,
                height: 6,
                data: (0..48).map(|i| i * 10 + f as u16).collect(),
                scale_m: 0.001,
            };
            w.write_frame(f, 0.1 * (f - 1) as f64, Some(&color), Some(&depth))
                .unwrap();
            w.write_detection(f, &Detection::new(BBox::new(1.0, 1.0, 3.0, 4.0), 0.9))
                .unwrap();
            w.write_gt_box(f, 7, &BBox::new(1.0, 1.0, 3.0, 4.0), 0.5)
                .unwrap();
            w.write_point(&GtPoint {
                frame: f,
                id: 7,
                xyz: [0.1, -0.2, 1.5],
                uv: (2.0, 2.5),
                visibility: 0.5,
            })
            .unwrap();
            w.write_warp(f, &Affine2::translation(f as f64, 0.0))
                .unwrap();
            w.write_rotation(f, &ImuExtrinsics::default().imu_to_camera)
                .unwrap();
            w.write_instances(f, &[7u16; 48]).unwrap();
        }
        w.finish().unwrap();
        samples
    }

    #[test]
    fn writes_and_streams_back_a_sequence() {
        let dir = scratch("roundtrip");
        let samples = write_seq(&dir);
        assert!(is_rgbd_sequence(&dir));
        let mut seq = RgbdSequence::open(&dir).unwrap();
        assert_eq!(seq.info().seq_length, 4);
        assert_eq!(seq.camera(), &small_camera());
        let mut prev_tau = None;
        let mut n = 0;
        while let Some(f) = seq.next_frame(true) {
            let f = f.unwrap();
            n += 1;
            assert_eq!(f.index, n);
            assert_eq!(f.timestamp, 0.1 * (n - 1) as f64);
            let c = f.color.as_ref().unwrap();
            assert_eq!(c.data[5], (5u8).wrapping_mul(n as u8));
            let d = f.depth.as_ref().unwrap();
            assert_eq!(d.data[3], 30 + n as u16);
            assert_eq!(f.intrinsics.unwrap().fy, 52.0);
            let tau = f.timestamp + 0.004;
            assert_eq!(f.imu_extrinsics.unwrap().time_offset_s, 0.004);
            // Brackets: first sample at or before the previous τ, last at or after this τ.
            let imu = &f.imu;
            assert!(!imu.is_empty());
            assert!(imu.last().unwrap().t >= tau, "frame {n}: {imu:?}");
            assert!(imu.len() < 2 || imu[imu.len() - 2].t < tau);
            match prev_tau {
                Some(p) => {
                    assert!(imu[0].t <= p && imu[1].t > p, "frame {n}: {imu:?}");
                }
                None => assert_eq!(imu[0], samples[0]),
            }
            // Values survive the text round trip exactly.
            for s in imu.iter() {
                assert!(samples.contains(s));
            }
            prev_tau = Some(tau);
        }
        assert_eq!(n, 4);
        assert_eq!(read_points(&dir.join("gt/points.csv")).unwrap().len(), 4);
        let warps = read_warps(&dir.join("gt/warps.txt")).unwrap();
        assert_eq!(warps[2], Affine2::translation(3.0, 0.0));
        assert_eq!(
            read_rotations(&dir.join("gt/rotation.csv")).unwrap().len(),
            4
        );
        assert_eq!(read_imu(&dir.join(IMU_FILE)).unwrap(), samples);
        assert_eq!(
            read_times(&dir.join(TIMES_FILE)).unwrap()[3],
            (4, 0.30000000000000004)
        );
        let det = crate::mot::read_detections(&dir.join("det/det.txt"), Some(4)).unwrap();
        assert_eq!(det[3][0].score, 0.9);
        let _ = std::fs::remove_dir_all(&dir);
    }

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

    fn expect_frame_error(dir: &Path, want_color: bool, needles: &[&str]) {
        let mut seq = RgbdSequence::open(dir).unwrap();
        let mut err = None;
        while let Some(f) = seq.next_frame(want_color) {
            if let Err(e) = f {
                err = Some(e.to_string());
            }
        }
        let e = err.unwrap_or_else(|| panic!("no error; wanted {needles:?}"));
        for n in needles {
            assert!(e.contains(n), "`{e}` lacks `{n}`");
        }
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

    #[test]
    fn rejects_bad_times_depth_and_camera() {
        let dir = scratch("badtimes");
        write_seq(&dir);
        std::fs::write(dir.join(TIMES_FILE), "1,0.0\n2,0.1\n3,0.1\n4,0.3\n").unwrap();
        expect_frame_error(&dir, false, &["times.txt:3", "does not increase"]);
        std::fs::write(dir.join(TIMES_FILE), "1,0.0\n3,0.1\n").unwrap();
        expect_frame_error(&dir, false, &["times.txt:2", "expected frame 2"]);
        std::fs::write(dir.join(TIMES_FILE), "1,0.0\n2,0.1\n").unwrap();
        expect_frame_error(&dir, false, &["times.txt", "before frame 3"]);
        let _ = std::fs::remove_dir_all(&dir);

        let dir = scratch("baddepth");
        write_seq(&dir);
        save_depth(
            &depth_path(&dir, 2),
            &DepthImage {
                width: 4,
                height: 6,
                data: vec![0; 24],
                scale_m: 0.001,
            },
        )
        .unwrap();
        expect_frame_error(&dir, true, &["frame 2", "depth", "4x6", "8x6"]);
        std::fs::remove_file(depth_path(&dir, 2)).unwrap();
        expect_frame_error(&dir, false, &["frame 2", "missing depth"]);
        let _ = std::fs::remove_dir_all(&dir);

        let p = Path::new("cam/camera.toml");
        let e = CameraFile::parse("[color]\nfx = 1.0\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("camera.toml") && e.contains("fy"), "{e}");
        let good = toml::to_string(&small_camera()).unwrap();
        let e = CameraFile::parse(&format!("{good}\n[extra]\nx = 1\n"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("extra"), "{e}");
        let bad_rot = good.replace("rotation = [[1.0, 0.0, 0.0]", "rotation = [[2.0, 0.0, 0.0]");
        assert_ne!(bad_rot, good, "the rotation line should be rewritten");
        let e = CameraFile::parse(&bad_rot, p).unwrap_err().to_string();
        assert!(e.contains("rotation"), "{e}");
        // The documented example in docs/FORMAT.md parses.
        let doc = "[color]\nfx = 615.0\nfy = 615.0\ncx = 320.0\ncy = 240.0\nwidth = 640\nheight = 480\n\n[depth]\nscale_m = 0.001\nmin_m = 0.2\nmax_m = 10.0\n\n[imu]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\ntime_offset_s = 0.0\nrate_hz = 200.0\n";
        assert_eq!(CameraFile::parse(doc, p).unwrap(), CameraFile::default());
    }

    #[test]
    fn writer_refuses_what_the_reader_rejects() {
        let dir = scratch("writer");
        let mut w = RgbdWriter::create(&dir, "W", 30.0, &small_camera()).unwrap();
        w.write_imu(&sample(0.0)).unwrap();
        assert!(w.write_imu(&sample(0.0)).is_err());
        assert!(w
            .write_imu(&ImuSample {
                t: 1.0,
                gyro: [f64::NAN, 0.0, 0.0],
                accel: [0.0; 3]
            })
            .is_err());
        assert!(w.write_frame(2, 0.0, None, None).is_err());
        w.write_frame(1, 0.0, None, None).unwrap();
        assert!(w.write_frame(2, 0.0, None, None).is_err());
        let bad = DepthImage {
            width: 3,
            height: 3,
            data: vec![0; 9],
            scale_m: 0.001,
        };
        assert!(w.write_frame(2, 0.1, None, Some(&bad)).is_err());
        w.finish().unwrap();
        assert_eq!(SeqInfo::read(&dir).unwrap().seq_length, 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
