//! EuRoC MAV / ASL dataset folders: a monocular camera and an IMU on a drone, no depth.
//!
//! # The format
//! A sequence is a folder `<root>/mav0/` (the reader takes `<root>` or the `mav0` folder itself) with
//! one sub-folder per sensor. This reader uses two of them:
//! - `cam0/data.csv`: a `#timestamp [ns],filename` header (any line starting with `#` is a comment),
//!   then one row per image: the capture time in integer nanoseconds and the file name inside
//!   `cam0/data/`. The images are 8-bit grayscale PNGs (752x480 in EuRoC); they are read as RGB with
//!   the grey value in all three channels.
//! - `cam0/sensor.yaml`: `T_BS` (the 4x4 pose of the sensor in the body frame, row-major, under
//!   `T_BS:` as `data: [...]`), `resolution: [w, h]`, `camera_model` (only `pinhole`),
//!   `intrinsics: [fu, fv, cu, cv]`, `distortion_model` (`radial-tangential`, `equidistant`, ...),
//!   `distortion_coefficients` and `rate_hz`. Other keys are ignored.
//! - `imu0/data.csv` (optional): rows `timestamp [ns], w_x, w_y, w_z [rad/s], a_x, a_y, a_z [m/s^2]`
//!   in the IMU's own axes, and `imu0/sensor.yaml` with its `T_BS` (needed when `imu0/data.csv` is
//!   there).
//!
//! The YAML files are read with a small parser of the subset these files use (block mappings, flow
//! lists of numbers that may span lines, `#` comments); errors name the file and line.
//!
//! # What a frame carries
//! - `timestamp`: the `data.csv` time in seconds (`ns / 1e9`, absolute, the same clock as the IMU);
//! - `color` when asked (grey to RGB), size checked against the sequence size;
//! - `depth`: never (EuRoC has none);
//! - `intrinsics`: the pinhole `intrinsics` of `cam0/sensor.yaml`, for the stored (distorted) images; the
//!   reader undistorts the images on reading; [`EurocSequence::distortion`] reports the lens model;
//! - `imu_extrinsics` and `imu` when the sequence has `imu0/data.csv`: the rotation
//!   `v_cam = R_BS(cam)ᵀ · R_BS(imu) · v_imu` (both `T_BS` map sensor to body), clock offset 0, and the
//!   samples of each frame interval cut by [`ImuStream`] with the bracket rule of the
//!   [folder reader](crate::rgbd). The IMU file is streamed, not loaded.
//!
//! Bad input is an error naming the file and line or the frame: missing columns, timestamps that are
//! not whole nanoseconds or do not increase strictly, missing image files, images of another size, a
//! `sensor.yaml` without `intrinsics`, a `T_BS` that is not 16 numbers or whose rotation part is not a
//! rotation (orthonormal within 1e-3, determinant +1).

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Error, Frame, ImuExtrinsics, ImuSample, Intrinsics, Result};

use crate::camera_model::Distortion;
use crate::images::load_color;
use crate::imu_stream::ImuStream;
use crate::mot::{SeqInfo, MAX_IMAGE_SIDE, MAX_SEQ_LENGTH};
use crate::source::FrameSource;

/// The frame rate used when a sequence has a single image and `sensor.yaml` has no `rate_hz`.
pub const DEFAULT_FRAME_RATE: f64 = 20.0;

/// Whether `path` is an EuRoC / ASL folder: it has `mav0/cam0/data.csv`, or `cam0/data.csv` directly
/// (the `mav0` folder itself).
pub fn is_euroc_folder(path: &Path) -> bool {
    path.join("mav0/cam0/data.csv").is_file() || path.join("cam0/data.csv").is_file()
}

/// One row of `cam0/data.csv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CamRow {
    /// Capture time in nanoseconds.
    pub ns: u64,
    /// The image file name inside `cam0/data/`.
    pub file: String,
    /// The 1-based line of the row in `data.csv`.
    pub line: usize,
}

/// What this reader takes from a camera's `sensor.yaml`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSensor {
    /// `T_BS`: the sensor's pose in the body frame (maps sensor coordinates to body), row-major.
    pub t_bs: [[f64; 4]; 4],
    /// `resolution: [w, h]`, when given.
    pub resolution: Option<(u32, u32)>,
    /// `intrinsics: [fu, fv, cu, cv]`.
    pub intrinsics: Intrinsics,
    /// `distortion_model` with `distortion_coefficients` ([`Distortion::None`] when neither is given).
    pub distortion: Distortion,
    /// `rate_hz`, when given.
    pub rate_hz: Option<f64>,
}

/// Seconds from nanoseconds, as exactly as an `f64` allows (whole seconds and the rest separately).
pub fn ns_to_seconds(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9
}

/// Parses the text of `cam0/data.csv`; `path` names it in errors.
///
/// Empty lines and lines starting with `#` are skipped; every other line must be
/// `timestamp_ns,filename` with a whole, strictly increasing timestamp and a plain relative file name.
/// A file without rows is an error.
pub fn parse_cam_csv(text: &str, path: &Path) -> Result<Vec<CamRow>> {
    let mut rows: Vec<CamRow> = Vec::new();
    for (i, raw) in strip_bom(text).lines().enumerate() {
        let line = i + 1;
        let t = raw.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = t.split(',').map(str::trim).collect();
        if cols.len() != 2 {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "expected 2 comma-separated fields (timestamp [ns],filename), found {}",
                    cols.len()
                ),
            ));
        }
        let ns = parse_ns(cols[0]).map_err(|m| Error::parse(path, line, m))?;
        let file = cols[1];
        check_relative_file(file).map_err(|m| Error::parse(path, line, m))?;
        check_next_row(
            path,
            line,
            ns,
            rows.last().map(|p| (p.line, p.ns)),
            rows.len(),
            "frames",
        )?;
        rows.push(CamRow {
            ns,
            file: file.to_string(),
            line,
        });
    }
    if rows.is_empty() {
        return Err(Error::parse(path, 0, "no image rows"));
    }
    Ok(rows)
}

/// Parses one line of `imu0/data.csv`: `None` for an empty or `#` comment line, else the timestamp in
/// nanoseconds and the sample (time in seconds, gyro then accelerometer, finite values).
pub fn parse_imu_row(text: &str, path: &Path, line: usize) -> Result<Option<(u64, ImuSample)>> {
    let t = text.trim().trim_start_matches('\u{feff}');
    if t.is_empty() || t.starts_with('#') {
        return Ok(None);
    }
    const NAMES: [&str; 7] = [
        "timestamp [ns]",
        "w_RS_S_x",
        "w_RS_S_y",
        "w_RS_S_z",
        "a_RS_S_x",
        "a_RS_S_y",
        "a_RS_S_z",
    ];
    let cols: Vec<&str> = t.split(',').map(str::trim).collect();
    if cols.len() != NAMES.len() {
        return Err(Error::parse(
            path,
            line,
            format!(
                "expected 7 comma-separated fields (timestamp [ns], 3 gyro, 3 accel), found {}",
                cols.len()
            ),
        ));
    }
    let ns = parse_ns(cols[0]).map_err(|m| Error::parse(path, line, m))?;
    let mut v = [0.0; 6];
    for (k, c) in cols[1..].iter().enumerate() {
        v[k] = match c.parse::<f64>() {
            Ok(x) if x.is_finite() => x,
            _ => {
                return Err(Error::parse(
                    path,
                    line,
                    format!("field `{}` is not a finite number: `{c}`", NAMES[k + 1]),
                ))
            }
        };
    }
    Ok(Some((
        ns,
        ImuSample {
            t: ns_to_seconds(ns),
            gyro: [v[0], v[1], v[2]],
            accel: [v[3], v[4], v[5]],
        },
    )))
}

/// Parses a camera's `sensor.yaml`; `path` names it in errors.
///
/// Needs `T_BS` (16 numbers, a rigid transform) and `intrinsics` (4 numbers, positive focal lengths);
/// `camera_model` must be `pinhole` when given; `resolution`, `distortion_model`,
/// `distortion_coefficients` and `rate_hz` are optional.
pub fn parse_camera_yaml(text: &str, path: &Path) -> Result<CameraSensor> {
    let yaml = Yaml::parse(text, path)?;
    let t_bs = t_bs_of(&yaml)?;
    if let Some((model, line)) = yaml.get("camera_model") {
        if !model.eq_ignore_ascii_case("pinhole") {
            return Err(Error::parse(
                path,
                line,
                format!("camera_model `{model}` is not supported; only `pinhole` is"),
            ));
        }
    }
    let Some((k, line)) = yaml.numbers("intrinsics")? else {
        return Err(Error::parse(
            path,
            0,
            "no `intrinsics: [fu, fv, cu, cv]`; the camera needs its pinhole intrinsics",
        ));
    };
    if k.len() != 4 {
        return Err(Error::parse(
            path,
            line,
            format!(
                "`intrinsics` needs 4 numbers [fu, fv, cu, cv], found {}",
                k.len()
            ),
        ));
    }
    if k[0] <= 0.0 || k[1] <= 0.0 {
        return Err(Error::parse(
            path,
            line,
            "`intrinsics` focal lengths fu, fv must be positive",
        ));
    }
    let intrinsics = Intrinsics {
        fx: k[0],
        fy: k[1],
        cx: k[2],
        cy: k[3],
    };
    let resolution = match yaml.numbers("resolution")? {
        None => None,
        Some((r, line)) => {
            let side = |v: f64| v.fract() == 0.0 && (1.0..=MAX_IMAGE_SIDE as f64).contains(&v);
            if r.len() != 2 || !side(r[0]) || !side(r[1]) {
                return Err(Error::parse(
                    path,
                    line,
                    format!("`resolution` must be [width, height], whole numbers from 1 to {MAX_IMAGE_SIDE}"),
                ));
            }
            Some((r[0] as u32, r[1] as u32))
        }
    };
    let coeffs = yaml.numbers("distortion_coefficients")?;
    let model = yaml.get("distortion_model");
    let distortion = match (model, &coeffs) {
        (None, None) => Distortion::None,
        _ => {
            let name = model.map_or("", |(m, _)| m);
            let c = coeffs.as_ref().map_or(&[][..], |(c, _)| c.as_slice());
            let line = model
                .map(|(_, l)| l)
                .or(coeffs.as_ref().map(|(_, l)| *l))
                .unwrap_or(0);
            Distortion::from_named(name, c).map_err(|m| Error::parse(path, line, m))?
        }
    };
    let rate_hz = match yaml.number("rate_hz")? {
        None => None,
        Some((r, _)) if r > 0.0 => Some(r),
        Some((r, line)) => {
            return Err(Error::parse(
                path,
                line,
                format!("`rate_hz` must be positive, found {r}"),
            ))
        }
    };
    Ok(CameraSensor {
        t_bs,
        resolution,
        intrinsics,
        distortion,
        rate_hz,
    })
}

/// Parses the `T_BS` of any `sensor.yaml` (the IMU's); `path` names it in errors.
pub fn parse_t_bs_yaml(text: &str, path: &Path) -> Result<[[f64; 4]; 4]> {
    t_bs_of(&Yaml::parse(text, path)?)
}

/// The rotation taking IMU-frame vectors to the camera frame, `R_BS(cam)ᵀ · R_BS(imu)`, from the two
/// `T_BS` (each mapping its sensor's coordinates to the body frame).
pub fn imu_to_camera(cam_t_bs: &[[f64; 4]; 4], imu_t_bs: &[[f64; 4]; 4]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| cam_t_bs[k][i] * imu_t_bs[k][j]).sum();
        }
    }
    r
}

/// A streaming reader of an EuRoC / ASL folder; see the [module docs](self).
pub struct EurocSequence {
    /// Remaps distorted images to the pinhole camera of `intrinsics()` (none without distortion).
    undistort: Option<crate::undistort::Undistorter>,
    dir: PathBuf,
    mav0: PathBuf,
    info: SeqInfo,
    rows: Vec<CamRow>,
    camera: CameraSensor,
    size: (u32, u32),
    imu: Option<(ImuExtrinsics, EurocImu)>,
    next: usize,
    failed: bool,
    imu_empty: Arc<[ImuSample]>,
}

impl std::fmt::Debug for EurocSequence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EurocSequence")
            .field("dir", &self.dir)
            .field("frames", &self.rows.len())
            .field("camera", &self.camera)
            .field("size", &self.size)
            .field("has_imu", &self.imu.is_some())
            .finish()
    }
}

impl EurocSequence {
    /// Opens `<root>` (with `mav0/` inside) or the `mav0` folder itself: reads `cam0/sensor.yaml` and
    /// `cam0/data.csv`, the image size (from `resolution`, else the first image's header) and, when
    /// `imu0/data.csv` exists, `imu0/sensor.yaml`; the IMU file is opened but not read yet.
    pub fn open(path: &Path) -> Result<Self> {
        let mav0 = if path.join("mav0/cam0/data.csv").is_file() {
            path.join("mav0")
        } else if path.join("cam0/data.csv").is_file() {
            path.to_path_buf()
        } else {
            return Err(Error::io(
                path.join("mav0/cam0/data.csv"),
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "not an EuRoC folder: neither mav0/cam0/data.csv nor cam0/data.csv exists",
                ),
            ));
        };
        let yaml_path = mav0.join("cam0/sensor.yaml");
        let camera = parse_camera_yaml(&read_text(&yaml_path)?, &yaml_path)?;
        let csv_path = mav0.join("cam0/data.csv");
        let rows = parse_cam_csv(&read_text(&csv_path)?, &csv_path)?;
        let size = match camera.resolution {
            Some(s) => s,
            None => {
                let first = mav0.join("cam0/data").join(&rows[0].file);
                let (w, h) = image::image_dimensions(&first).map_err(|e| {
                    Error::frame(1, format!("cannot read image {}: {e}", first.display()))
                })?;
                (w, h)
            }
        };
        let imu_csv = mav0.join("imu0/data.csv");
        let imu = if imu_csv.is_file() {
            let imu_yaml = mav0.join("imu0/sensor.yaml");
            let imu_t_bs = parse_t_bs_yaml(&read_text(&imu_yaml)?, &imu_yaml)?;
            let ext = ImuExtrinsics {
                imu_to_camera: imu_to_camera(&camera.t_bs, &imu_t_bs),
                time_offset_s: 0.0,
                gyro_scale: [1.0; 3],
            };
            Some((ext, EurocImu::open(&imu_csv)?))
        } else {
            None
        };
        let frame_rate = median_rate(&rows)
            .or(camera.rate_hz)
            .unwrap_or(DEFAULT_FRAME_RATE);
        let im_dir = if mav0 == path {
            "cam0/data"
        } else {
            "mav0/cam0/data"
        };
        let info = SeqInfo {
            name: sequence_name(path, &mav0),
            im_dir: im_dir.to_string(),
            frame_rate,
            seq_length: rows.len() as u32,
            im_width: size.0,
            im_height: size.1,
            im_ext: ".png".to_string(),
        };
        let undistort = (!camera.distortion.is_none()).then(|| {
            crate::undistort::Undistorter::new(camera.intrinsics, camera.distortion, size.0, size.1)
        });
        Ok(EurocSequence {
            undistort,
            dir: path.to_path_buf(),
            mav0,
            info,
            rows,
            camera,
            size,
            imu,
            next: 0,
            failed: false,
            imu_empty: Arc::from(Vec::new()),
        })
    }

    /// The pinhole intrinsics of `cam0/sensor.yaml` (of the distorted images as stored).
    pub fn intrinsics(&self) -> Intrinsics {
        self.camera.intrinsics
    }

    /// The lens distortion of `cam0/sensor.yaml`; frames come out undistorted.
    pub fn distortion(&self) -> Distortion {
        self.camera.distortion
    }

    /// The image size `(width, height)`.
    pub fn image_size(&self) -> (u32, u32) {
        self.size
    }

    /// What was read from `cam0/sensor.yaml`.
    pub fn camera(&self) -> &CameraSensor {
        &self.camera
    }

    /// The IMU rotation and clock offset, when the sequence has `imu0/data.csv`.
    pub fn imu_extrinsics(&self) -> Option<ImuExtrinsics> {
        self.imu.as_ref().map(|(e, _)| *e)
    }

    /// Whether frames carry gyroscope samples (the sequence has `imu0/data.csv`).
    pub fn has_gyro(&self) -> bool {
        self.imu.is_some()
    }

    /// The image file of a 1-based frame, `None` out of range.
    pub fn image_path(&self, frame: u32) -> Option<PathBuf> {
        let row = self.rows.get((frame as usize).checked_sub(1)?)?;
        Some(self.mav0.join("cam0/data").join(&row.file))
    }

    fn read_frame(&mut self, want_color: bool) -> Result<Frame> {
        let row = &self.rows[self.next];
        self.next += 1;
        let index = self.next as u32;
        let image = self.mav0.join("cam0/data").join(&row.file);
        if !image.is_file() {
            return Err(Error::frame(
                index,
                format!(
                    "missing image {} (data.csv line {})",
                    image.display(),
                    row.line
                ),
            ));
        }
        let timestamp = ns_to_seconds(row.ns);
        let color = if want_color {
            let img = load_color(&image)?;
            if (img.width, img.height) != self.size {
                return Err(Error::frame(
                    index,
                    format!(
                        "image {} is {}x{} but the sequence is {}x{}",
                        image.display(),
                        img.width,
                        img.height,
                        self.size.0,
                        self.size.1
                    ),
                ));
            }
            Some(Arc::new(match &self.undistort {
                Some(u) => u.color(&img),
                None => img,
            }))
        } else {
            None
        };
        let (imu_extrinsics, imu) = match &mut self.imu {
            Some((ext, reader)) => (
                Some(*ext),
                Arc::from(reader.window(timestamp + ext.time_offset_s)?),
            ),
            None => (None, self.imu_empty.clone()),
        };
        Ok(Frame {
            index,
            timestamp,
            width: self.size.0,
            height: self.size.1,
            color,
            depth: None,
            intrinsics: Some(self.camera.intrinsics),
            imu_extrinsics,
            imu,
        })
    }
}

impl FrameSource for EurocSequence {
    fn info(&self) -> &SeqInfo {
        &self.info
    }

    fn set_imu_lookahead(&mut self, seconds: f64) {
        if let Some((_, imu)) = &mut self.imu {
            imu.stream.set_lookahead(seconds);
        }
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn all_imu(&mut self) -> Result<Option<Vec<ImuSample>>> {
        let Some((_, imu)) = &self.imu else {
            return Ok(None);
        };
        // A second reader of the same file: the frames' stream is left where it is.
        let mut r = EurocImu::open(&imu.path)?;
        let mut out = Vec::new();
        while let Some(s) = r.next_sample()? {
            out.push(s);
        }
        Ok(Some(out))
    }

    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>> {
        // After an error the IMU stream is in an unknown place: stop rather than yield shifted windows.
        if self.failed || self.next >= self.rows.len() {
            return None;
        }
        let r = self.read_frame(load_color);
        if r.is_err() {
            self.failed = true;
        }
        Some(r)
    }
}

/// `imu0/data.csv` streamed into an [`ImuStream`] as far as each frame's window needs.
struct EurocImu {
    path: PathBuf,
    lines: std::io::Lines<BufReader<File>>,
    line: usize,
    last_ns: Option<u64>,
    stream: ImuStream,
    done: bool,
}

impl EurocImu {
    fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        Ok(EurocImu {
            path: path.to_path_buf(),
            lines: BufReader::new(file).lines(),
            line: 0,
            last_ns: None,
            stream: ImuStream::new(),
            done: false,
        })
    }

    /// The next sample of the file, checked (strictly increasing nanoseconds).
    fn next_sample(&mut self) -> Result<Option<ImuSample>> {
        while !self.done {
            let Some(l) = self.lines.next() else {
                self.done = true;
                break;
            };
            self.line += 1;
            let l = l.map_err(|e| Error::io(&self.path, e))?;
            let Some((ns, s)) = parse_imu_row(&l, &self.path, self.line)? else {
                continue;
            };
            if let Some(prev) = self.last_ns.filter(|&p| ns <= p) {
                let what = if ns == prev {
                    "duplicate"
                } else {
                    "decreasing"
                };
                return Err(Error::parse(
                    &self.path,
                    self.line,
                    format!("{what} IMU timestamp {ns} (previous sample at {prev}); times must increase strictly"),
                ));
            }
            self.last_ns = Some(ns);
            return Ok(Some(s));
        }
        Ok(None)
    }

    fn window(&mut self, tau: f64) -> Result<Vec<ImuSample>> {
        while self.stream.wants_more(tau) {
            match self.next_sample()? {
                Some(s) => self
                    .stream
                    .push(s)
                    .map_err(|e| Error::parse(&self.path, self.line, e.to_string()))?,
                None => break,
            }
        }
        Ok(self.stream.window(tau))
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

fn parse_ns(s: &str) -> std::result::Result<u64, String> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!(
            "timestamp `{s}` is not a whole number of nanoseconds"
        ));
    }
    s.parse::<u64>()
        .map_err(|_| format!("timestamp `{s}` is too large"))
}

/// A file name that stays inside its folder: relative, no `..`, not empty.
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

/// 1 / the median interval between rows; `None` for fewer than two rows.
fn median_rate(rows: &[CamRow]) -> Option<f64> {
    let mut d: Vec<u64> = rows.windows(2).map(|w| w[1].ns - w[0].ns).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_unstable();
    let mid = d.len() / 2;
    let median = if d.len() % 2 == 1 {
        d[mid] as f64
    } else {
        (d[mid - 1] as f64 + d[mid] as f64) / 2.0
    };
    Some(1e9 / median)
}

/// The folder name above `mav0` (the given folder when it is not `mav0` itself), else `mav0`.
fn sequence_name(path: &Path, mav0: &Path) -> String {
    let named = |p: &Path| -> Option<String> {
        let abs = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        abs.file_name().map(|n| n.to_string_lossy().into_owned())
    };
    if mav0 != path {
        return named(path).unwrap_or_else(|| "mav0".into());
    }
    let abs = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    match abs.file_name().map(|n| n.to_string_lossy().into_owned()) {
        Some(n) if n == "mav0" => abs
            .parent()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or(n),
        Some(n) => n,
        None => "mav0".into(),
    }
}

fn t_bs_of(yaml: &Yaml) -> Result<[[f64; 4]; 4]> {
    let path = &yaml.path;
    let Some((v, line)) = yaml.numbers("T_BS.data")? else {
        return Err(Error::parse(
            path,
            0,
            "no `T_BS:` with `data: [16 numbers]` (the sensor's pose in the body frame)",
        ));
    };
    if v.len() != 16 {
        return Err(Error::parse(
            path,
            line,
            format!(
                "`T_BS` data has {} numbers, expected 16 (4x4 row-major)",
                v.len()
            ),
        ));
    }
    for key in ["T_BS.rows", "T_BS.cols"] {
        if let Some((n, l)) = yaml.number(key)? {
            if n != 4.0 {
                return Err(Error::parse(path, l, format!("`{key}` is {n}, expected 4")));
            }
        }
    }
    let mut t = [[0.0; 4]; 4];
    for (i, row) in t.iter_mut().enumerate() {
        row.copy_from_slice(&v[4 * i..4 * i + 4]);
    }
    check_rigid(&t).map_err(|m| Error::parse(path, line, format!("`T_BS` {m}")))?;
    Ok(t)
}

/// Checks that the upper-left 3x3 block is a rotation (orthonormal within 1e-3, determinant +1) and
/// that the bottom row is `0 0 0 1`.
fn check_rigid(t: &[[f64; 4]; 4]) -> std::result::Result<(), String> {
    let r = [0, 1, 2].map(|i| [t[i][0], t[i][1], t[i][2]]);
    if let Some((i, j, dot)) = crate::rgbd::camera::non_orthonormal_rows(&r) {
        return Err(format!(
            "rotation part is not orthonormal (row {i} · row {j} = {dot})"
        ));
    }
    if rotrack_core::rotation::det3(&r) < 0.0 {
        return Err("rotation part has determinant -1 (a reflection)".into());
    }
    let bottom = [0.0, 0.0, 0.0, 1.0];
    if t[3].iter().zip(bottom).any(|(a, b)| (a - b).abs() > 1e-6) {
        return Err(format!("bottom row is {:?}, expected [0, 0, 0, 1]", t[3]));
    }
    Ok(())
}

/// The YAML subset of the ASL `sensor.yaml` files: nested block mappings (`key: value`, `key:` opening
/// a nested mapping), flow lists `[...]` that may span lines, plain multi-line scalars, `#` comments.
/// Keys are stored with their parents, dot-joined (`T_BS.data`).
struct Yaml {
    path: PathBuf,
    /// (dotted key, value text, 1-based line of the key)
    entries: Vec<(String, String, usize)>,
}

impl Yaml {
    fn parse(text: &str, path: &Path) -> Result<Yaml> {
        let err = |line: usize, m: String| Error::parse(path, line, m);
        let mut entries: Vec<(String, String, usize)> = Vec::new();
        // Open parent mappings: (indent of the key, key).
        let mut parents: Vec<(usize, String)> = Vec::new();
        // An open flow list: (entry index, bracket depth, line it started on).
        let mut open_list: Option<(usize, i64, usize)> = None;
        // The last scalar entry and its key's indent, for plain multi-line scalars.
        let mut last_scalar: Option<(usize, usize)> = None;
        for (i, raw) in strip_bom(text).lines().enumerate() {
            let line = i + 1;
            let content = strip_comment(raw);
            if let Some((idx, depth, _)) = open_list.as_mut() {
                *depth += bracket_balance(content);
                entries[*idx].1.push(' ');
                entries[*idx].1.push_str(content.trim());
                if *depth <= 0 {
                    open_list = None;
                }
                continue;
            }
            let trimmed = content.trim();
            if trimmed.is_empty() {
                continue;
            }
            if content.starts_with('%') || trimmed == "---" || trimmed == "..." {
                continue;
            }
            let indent = content.len() - content.trim_start_matches([' ', '\t']).len();
            if content[..indent].contains('\t') {
                return Err(err(line, "tabs are not allowed in YAML indentation".into()));
            }
            let Some((key, value)) = split_key(trimmed) else {
                // A continuation of a plain scalar, when indented below its key.
                if let Some((idx, key_indent)) = last_scalar {
                    if indent > key_indent && !trimmed.starts_with(['[', '-', '{']) {
                        entries[idx].1.push(' ');
                        entries[idx].1.push_str(trimmed);
                        continue;
                    }
                }
                return Err(err(
                    line,
                    format!("expected `key: value`, found `{trimmed}`"),
                ));
            };
            while parents.last().is_some_and(|(pi, _)| *pi >= indent) {
                parents.pop();
            }
            let full: String = parents
                .iter()
                .map(|(_, k)| k.as_str())
                .chain(std::iter::once(key.as_str()))
                .collect::<Vec<_>>()
                .join(".");
            if let Some((_, _, first)) = entries.iter().find(|(k, _, _)| *k == full) {
                return Err(err(
                    line,
                    format!("`{full}` is given twice (first on line {first})"),
                ));
            }
            last_scalar = None;
            if value.is_empty() {
                parents.push((indent, key));
                entries.push((full, String::new(), line));
                continue;
            }
            let idx = entries.len();
            entries.push((full, value.to_string(), line));
            if value.starts_with('[') {
                let d = bracket_balance(value);
                if d > 0 {
                    open_list = Some((idx, d, line));
                }
            } else {
                last_scalar = Some((idx, indent));
            }
        }
        if let Some((idx, _, start)) = open_list {
            return Err(err(
                start,
                format!("the list of `{}` is not closed with `]`", entries[idx].0),
            ));
        }
        Ok(Yaml {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// The value of a dotted key (quotes removed) and its line.
    fn get(&self, key: &str) -> Option<(&str, usize)> {
        self.entries
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, l)| (unquote(v.trim()), *l))
    }

    /// A flow list of finite numbers `[a, b, ...]`; `None` when the key is absent.
    fn numbers(&self, key: &str) -> Result<Option<(Vec<f64>, usize)>> {
        let Some((v, line)) = self.get(key) else {
            return Ok(None);
        };
        let err = |m: String| Error::parse(&self.path, line, m);
        let inner = v
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(|| err(format!("`{key}` must be a list `[...]`, found `{v}`")))?;
        let mut parts: Vec<&str> = inner.split(',').map(str::trim).collect();
        // A trailing comma (or an empty list) leaves one empty part at the end.
        if parts.last() == Some(&"") {
            parts.pop();
        }
        let mut out = Vec::with_capacity(parts.len());
        for p in parts {
            match p.parse::<f64>() {
                Ok(x) if x.is_finite() => out.push(x),
                _ => return Err(err(format!("`{key}` has `{p}`, not a finite number"))),
            }
        }
        Ok(Some((out, line)))
    }

    /// A single finite number; `None` when the key is absent.
    fn number(&self, key: &str) -> Result<Option<(f64, usize)>> {
        let Some((v, line)) = self.get(key) else {
            return Ok(None);
        };
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Some((x, line))),
            _ => Err(Error::parse(
                &self.path,
                line,
                format!("`{key}` is `{v}`, not a finite number"),
            )),
        }
    }
}

/// The line without a `#` comment (a `#` at the start or after whitespace, outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut prev_space = true;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' && prev_space => return &line[..i],
            None => {}
        }
        prev_space = c.is_whitespace();
    }
    line
}

fn bracket_balance(s: &str) -> i64 {
    s.chars().fold(0, |d, c| match c {
        '[' => d + 1,
        ']' => d - 1,
        _ => d,
    })
}

/// `key: value` or `key:`; the key unquoted. `None` when the line is not a mapping entry.
fn split_key(line: &str) -> Option<(String, &str)> {
    let bytes = line.as_bytes();
    let mut quote: Option<u8> = None;
    for (i, &b) in bytes.iter().enumerate() {
        match quote {
            Some(q) if b == q => quote = None,
            Some(_) => {}
            None if (b == b'"' || b == b'\'') && i == 0 => quote = Some(b),
            None if b == b':' && bytes.get(i + 1).is_none_or(|n| *n == b' ' || *n == b'\t') => {
                let key = unquote(line[..i].trim());
                if key.is_empty() || key.starts_with(['[', '{', '-']) {
                    return None;
                }
                return Some((key.to_string(), line[i + 1..].trim()));
            }
            None => {}
        }
    }
    None
}

fn unquote(s: &str) -> &str {
    for q in ['"', '\''] {
        if let Some(inner) = s.strip_prefix(q).and_then(|r| r.strip_suffix(q)) {
            return inner;
        }
    }
    s
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A fresh, empty folder under the system temp dir.
    pub(crate) fn scratch(name: &str) -> PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = std::env::temp_dir().join(format!(
            "rotrack-io-euroc-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// 90° about z: x → y.
    const RZ: [[f64; 3]; 3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    /// 90° about x: y → z.
    const RX: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];

    fn t_bs_text(r: [[f64; 3]; 3], t: [f64; 3]) -> String {
        let mut v = Vec::new();
        for (row, ti) in r.iter().zip(t) {
            v.extend_from_slice(row);
            v.push(ti);
        }
        v.extend_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        let s: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!(
            "T_BS:\n  cols: 4\n  rows: 4\n  data: [{}, {}, {}, {},\n         {}, {}, {}, {},\n         {}, {}, {}, {},\n         {}, {}, {}, {}]\n",
            s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11], s[12], s[13],
            s[14], s[15]
        )
    }

    fn cam_yaml(r: [[f64; 3]; 3]) -> String {
        format!(
            "%YAML:1.0\n# General sensor definitions.\nsensor_type: camera\ncomment: VI-Sensor cam0 (MT9M034)\n\n# Sensor extrinsics wrt. the body-frame.\n{}\n# Camera specific definitions.\nrate_hz: 20\nresolution: [4, 3]\ncamera_model: pinhole\nintrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\ndistortion_model: radial-tangential\ndistortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
            t_bs_text(r, [0.1, -0.2, 0.3])
        )
    }

    const T0: u64 = 1_403_636_579_763_555_584;
    const DT: u64 = 50_000_000;

    fn write_gray(path: &Path, w: u32, h: u32, v: u8) {
        image::GrayImage::from_pixel(w, h, image::Luma([v]))
            .save(path)
            .unwrap();
    }

    /// `<root>/<name>/mav0` with 3 frames at 20 Hz and a 40 Hz IMU from 30 ms before the first frame.
    fn write_euroc(root: &Path, name: &str) -> PathBuf {
        let seq = root.join(name);
        let mav0 = seq.join("mav0");
        std::fs::create_dir_all(mav0.join("cam0/data")).unwrap();
        std::fs::create_dir_all(mav0.join("imu0")).unwrap();
        let mut csv = String::from("#timestamp [ns],filename\n");
        for k in 0..3u64 {
            let ns = T0 + k * DT;
            csv.push_str(&format!("{ns},{ns}.png\r\n"));
            write_gray(
                &mav0.join(format!("cam0/data/{ns}.png")),
                4,
                3,
                10 * (k as u8 + 1),
            );
        }
        std::fs::write(mav0.join("cam0/data.csv"), csv).unwrap();
        std::fs::write(mav0.join("cam0/sensor.yaml"), cam_yaml(RZ)).unwrap();
        let mut imu = String::from(
            "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n",
        );
        for i in 0..10u64 {
            let ns = T0 - 30_000_000 + i * 25_000_000;
            imu.push_str(&format!("{ns},0.{i},-0.1,0.2,9.8,0.0,-0.3\n"));
        }
        std::fs::write(mav0.join("imu0/data.csv"), imu).unwrap();
        std::fs::write(
            mav0.join("imu0/sensor.yaml"),
            format!(
                "#Default imu sensor yaml file\nsensor_type: imu\ncomment: VI-Sensor IMU (ADIS16448)\n{}rate_hz: 200\n",
                t_bs_text(RX, [0.0; 3])
            ),
        )
        .unwrap();
        seq
    }

    fn imu_ns(f: &Frame) -> Vec<i64> {
        f.imu
            .iter()
            .map(|s| ((s.t - ns_to_seconds(T0)) * 1e3).round() as i64)
            .collect()
    }

    #[test]
    fn reads_a_synthetic_euroc_folder() {
        let root = scratch("read");
        let seq_dir = write_euroc(&root, "MH_01_easy");
        assert!(is_euroc_folder(&seq_dir));
        assert!(is_euroc_folder(&seq_dir.join("mav0")));
        assert!(!is_euroc_folder(&root));
        let mut seq = EurocSequence::open(&seq_dir).unwrap();
        assert_eq!(seq.info().name, "MH_01_easy");
        assert_eq!(seq.info().seq_length, 3);
        assert!((seq.info().frame_rate - 20.0).abs() < 1e-9);
        assert_eq!(seq.image_size(), (4, 3));
        assert_eq!(seq.intrinsics().fx, 458.654);
        assert_eq!(seq.intrinsics().cy, 248.375);
        assert!(
            matches!(seq.distortion(), Distortion::PlumbBob { k1, k3, .. } if k1 == -0.28340811 && k3 == 0.0)
        );
        assert!(seq.has_gyro());
        let mut n = 0;
        let mut windows = Vec::new();
        while let Some(f) = seq.next_frame(true) {
            let f = f.unwrap();
            n += 1;
            assert_eq!(f.index, n);
            let want_t = ns_to_seconds(T0 + (n as u64 - 1) * DT);
            assert_eq!(f.timestamp, want_t);
            assert!((f.timestamp - 1_403_636_579.763_555_6 - 0.05 * (n - 1) as f64).abs() < 1e-6);
            let c = f.color.as_ref().unwrap();
            assert_eq!((c.width, c.height), (4, 3));
            // The stored (distorted) image, and the frame: that image undistorted.
            let raw = load_color(&seq.image_path(n).unwrap()).unwrap();
            let g = 10 * n as u8;
            assert_eq!(raw.pixel(2, 1), [g, g, g]);
            let u = crate::undistort::Undistorter::new(seq.intrinsics(), seq.distortion(), 4, 3);
            assert!(!u.is_identity());
            assert_eq!(**c, u.color(&raw));
            assert!(f.depth.is_none());
            assert_eq!(f.intrinsics, Some(seq.intrinsics()));
            let ext = f.imu_extrinsics.unwrap();
            assert_eq!(ext.time_offset_s, 0.0);
            windows.push(imu_ns(&f));
        }
        assert_eq!(n, 3);
        // IMU at -30, -5, 20, 45, 70, 95, ... ms; frames at 0, 50, 100 ms.
        assert_eq!(windows[0], vec![-30, -5, 20]);
        assert_eq!(windows[1], vec![-5, 20, 45, 70]);
        assert_eq!(windows[2], vec![45, 70, 95, 120]);
        assert!(seq.next_frame(false).is_none());

        // The mav0 folder itself opens too, named after the folder above it.
        let mut m = EurocSequence::open(&seq_dir.join("mav0")).unwrap();
        assert_eq!(m.info().name, "MH_01_easy");
        assert_eq!(m.info().im_dir, "cam0/data");
        let f = m.next_frame(false).unwrap().unwrap();
        assert!(f.color.is_none());
        assert_eq!((f.width, f.height), (4, 3));
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn composes_the_imu_to_camera_rotation() {
        let cam = parse_camera_yaml(&cam_yaml(RZ), Path::new("cam0/sensor.yaml")).unwrap();
        let imu = parse_t_bs_yaml(
            &t_bs_text(RX, [1.0, 2.0, 3.0]),
            Path::new("imu0/sensor.yaml"),
        )
        .unwrap();
        let r = imu_to_camera(&cam.t_bs, &imu);
        let apply = |v: [f64; 3]| -> [f64; 3] {
            [0, 1, 2].map(|i| (0..3).map(|k| r[i][k] * v[k]).sum::<f64>())
        };
        // IMU x → body x (Rx keeps x) → camera: Rzᵀ maps x to -y.
        assert_eq!(apply([1.0, 0.0, 0.0]), [0.0, -1.0, 0.0]);
        // IMU y → body z → camera z.
        assert_eq!(apply([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
        // IMU z → body -y → camera: Rzᵀ maps -y to -x.
        assert_eq!(apply([0.0, 0.0, 1.0]), [-1.0, 0.0, 0.0]);
        // Identical mounts give the identity.
        assert_eq!(
            imu_to_camera(&cam.t_bs, &cam.t_bs),
            ImuExtrinsics::default().imu_to_camera
        );
        // The frames of an opened sequence carry it.
        let root = scratch("rot");
        let dir = write_euroc(&root, "V1");
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert_eq!(seq.imu_extrinsics().unwrap().imu_to_camera, r);
        let f = seq.next_frame(false).unwrap().unwrap();
        assert_eq!(f.imu_extrinsics.unwrap().imu_to_camera, r);
        let _ = std::fs::remove_dir_all(&root);
    }

    pub(crate) fn err_of<T: std::fmt::Debug>(r: Result<T>) -> String {
        r.unwrap_err().to_string()
    }

    pub(crate) fn assert_has(e: &str, needles: &[&str]) {
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
    }

    #[test]
    fn rejects_bad_sensor_yaml() {
        let p = Path::new("mav0/cam0/sensor.yaml");
        let good = cam_yaml(RZ);
        let no_k = good.replace(
            "intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\n",
            "",
        );
        assert_ne!(no_k, good);
        assert_has(
            &err_of(parse_camera_yaml(&no_k, p)),
            &["sensor.yaml", "intrinsics"],
        );
        let three = good.replace(
            "intrinsics: [458.654, 457.296, 367.215, 248.375]",
            "intrinsics: [458.654, 457.296, 367.215]",
        );
        assert_has(
            &err_of(parse_camera_yaml(&three, p)),
            &["sensor.yaml:19", "4 numbers"],
        );
        let fifteen = good.replace("         0.0, 0.0, 0.0, 1.0]", "         0.0, 0.0, 1.0]");
        assert_ne!(fifteen, good);
        assert_has(
            &err_of(parse_camera_yaml(&fifteen, p)),
            &["sensor.yaml:10", "15 numbers", "16"],
        );
        let scaled = cam_yaml([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_has(
            &err_of(parse_camera_yaml(&scaled, p)),
            &["sensor.yaml:10", "T_BS", "orthonormal"],
        );
        let mirror = cam_yaml([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_has(
            &err_of(parse_camera_yaml(&mirror, p)),
            &["T_BS", "reflection"],
        );
        let no_t = good.replace("T_BS:", "T_XX:");
        assert_has(
            &err_of(parse_camera_yaml(&no_t, p)),
            &["sensor.yaml", "T_BS"],
        );
        let word = good.replace("0.1,", "zero.one,");
        assert_has(
            &err_of(parse_camera_yaml(&word, p)),
            &["sensor.yaml:10", "zero.one"],
        );
        let open = good.replace("1.0]\n", "1.0\n");
        assert_has(
            &err_of(parse_camera_yaml(&open, p)),
            &["sensor.yaml:10", "not closed"],
        );
        let omni = good.replace("camera_model: pinhole", "camera_model: omni");
        assert_has(
            &err_of(parse_camera_yaml(&omni, p)),
            &["sensor.yaml:18", "omni"],
        );
        let model = good.replace("radial-tangential", "fov");
        assert_has(
            &err_of(parse_camera_yaml(&model, p)),
            &["sensor.yaml:20", "fov"],
        );
        let twice = format!("{good}rate_hz: 30\n");
        assert_has(
            &err_of(parse_camera_yaml(&twice, p)),
            &["sensor.yaml:22", "twice"],
        );
        // Without distortion keys the camera is pinhole; equidistant is taken.
        let plain = good
            .replace("distortion_model: radial-tangential\n", "")
            .replace(
                "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
                "",
            );
        assert_eq!(
            parse_camera_yaml(&plain, p).unwrap().distortion,
            Distortion::None
        );
        let eq = good.replace("radial-tangential", "equidistant");
        assert!(matches!(
            parse_camera_yaml(&eq, p).unwrap().distortion,
            Distortion::Equidistant { .. }
        ));
    }

    #[test]
    fn rejects_bad_data_csv() {
        let p = Path::new("mav0/cam0/data.csv");
        let rows = parse_cam_csv("#timestamp [ns],filename\n10,a.png\n\n20,b.png\n", p).unwrap();
        assert_eq!(
            rows[1],
            CamRow {
                ns: 20,
                file: "b.png".into(),
                line: 4
            }
        );
        for (text, needles) in [
            (
                "#h\n10,a.png\n20\n",
                &["data.csv:3", "2 comma-separated"][..],
            ),
            ("#h\n10,a.png,x\n", &["data.csv:2", "found 3"][..]),
            (
                "#h\n1e9,a.png\n",
                &["data.csv:2", "`1e9`", "nanoseconds"][..],
            ),
            ("#h\n-5,a.png\n", &["data.csv:2", "nanoseconds"][..]),
            (
                "#h\n10,a.png\n10,b.png\n",
                &["data.csv:3", "does not increase"][..],
            ),
            (
                "#h\n10,a.png\n9,b.png\n",
                &["data.csv:3", "does not increase"][..],
            ),
            ("#h\n10,\n", &["data.csv:2", "empty"][..]),
            ("#h\n10,../a.png\n", &["data.csv:2", "relative"][..]),
            ("#h\n", &["data.csv", "no image rows"][..]),
            (
                "#h\n99999999999999999999999,a.png\n",
                &["data.csv:2", "too large"][..],
            ),
        ] {
            assert_has(&err_of(parse_cam_csv(text, p)), needles);
        }
    }

    #[test]
    fn rejects_bad_folders_naming_file_line_or_frame() {
        let root = scratch("bad");
        let dir = write_euroc(&root, "S");
        let mav0 = dir.join("mav0");
        let first = mav0.join(format!("cam0/data/{T0}.png"));
        let second = mav0.join(format!("cam0/data/{}.png", T0 + DT));
        // A missing image.
        std::fs::remove_file(&second).unwrap();
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert!(seq.next_frame(false).unwrap().is_ok());
        assert_has(
            &err_of(seq.next_frame(false).unwrap()),
            &["frame 2", "missing image", "line 3"],
        );
        assert!(seq.next_frame(false).is_none(), "stops after an error");
        // An image of another size.
        write_gray(&second, 5, 3, 0);
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert!(seq.next_frame(true).unwrap().is_ok());
        assert_has(
            &err_of(seq.next_frame(true).unwrap()),
            &["frame 2", "5x3", "4x3"],
        );
        // Without `resolution` the size is the first image's.
        let yaml = std::fs::read_to_string(mav0.join("cam0/sensor.yaml")).unwrap();
        std::fs::write(
            mav0.join("cam0/sensor.yaml"),
            yaml.replace("resolution: [4, 3]\n", ""),
        )
        .unwrap();
        write_gray(&first, 5, 3, 0);
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert_eq!(seq.image_size(), (5, 3));
        assert!(seq.next_frame(true).unwrap().is_ok());
        assert!(seq.next_frame(true).unwrap().is_ok());
        assert_has(
            &err_of(seq.next_frame(true).unwrap()),
            &["frame 3", "4x3", "5x3"],
        );
        // Non-increasing IMU times name the IMU file and line.
        let imu = std::fs::read_to_string(mav0.join("imu0/data.csv")).unwrap();
        let mut lines: Vec<&str> = imu.lines().collect();
        lines.swap(1, 2);
        std::fs::write(mav0.join("imu0/data.csv"), lines.join("\n")).unwrap();
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert_has(
            &err_of(seq.next_frame(false).unwrap()),
            &["imu0/data.csv:3", "decreasing"],
        );
        std::fs::write(mav0.join("imu0/data.csv"), "#h\n1,0,0,0,0,0\n").unwrap();
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert_has(
            &err_of(seq.next_frame(false).unwrap()),
            &["imu0/data.csv:2", "found 6"],
        );
        std::fs::write(mav0.join("imu0/data.csv"), "#h\n1,0,0,nan,0,0,0\n").unwrap();
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert_has(
            &err_of(seq.next_frame(false).unwrap()),
            &["imu0/data.csv:2", "w_RS_S_z"],
        );
        // The IMU needs its sensor.yaml; a bad one names it.
        std::fs::write(mav0.join("imu0/sensor.yaml"), "T_BS:\n  data: [1, 0, 0]\n").unwrap();
        assert_has(
            &err_of(EurocSequence::open(&dir)),
            &["imu0/sensor.yaml:2", "3 numbers"],
        );
        std::fs::remove_file(mav0.join("imu0/sensor.yaml")).unwrap();
        assert_has(&err_of(EurocSequence::open(&dir)), &["imu0/sensor.yaml"]);
        // Without imu0/data.csv the frames have no IMU.
        std::fs::remove_file(mav0.join("imu0/data.csv")).unwrap();
        let mut seq = EurocSequence::open(&dir).unwrap();
        assert!(!seq.has_gyro());
        let f = seq.next_frame(false).unwrap().unwrap();
        assert!(f.imu.is_empty() && f.imu_extrinsics.is_none());
        // A data.csv error names the file and line.
        std::fs::write(mav0.join("cam0/data.csv"), "#h\n12x,a.png\n").unwrap();
        assert_has(
            &err_of(EurocSequence::open(&dir)),
            &["cam0/data.csv:2", "12x"],
        );
        assert_has(
            &err_of(EurocSequence::open(&root)),
            &["not an EuRoC folder"],
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    pub(crate) use crate::test_rng::Rng;

    /// One random mutation: byte edits, a truncation, a deleted or duplicated line, or several.
    pub(crate) fn mutate(rng: &mut Rng, text: &str) -> String {
        const BYTES: &[u8] = b"0123456789,.-:[]# \n\t\re+xa\"'\xff";
        let mut b = text.as_bytes().to_vec();
        for _ in 0..1 + rng.below(3) {
            match rng.below(6) {
                0 if !b.is_empty() => {
                    let i = rng.below(b.len());
                    b[i] = BYTES[rng.below(BYTES.len())];
                }
                1 => {
                    let i = rng.below(b.len() + 1);
                    b.insert(i, BYTES[rng.below(BYTES.len())]);
                }
                2 if !b.is_empty() => {
                    let i = rng.below(b.len());
                    b.remove(i);
                }
                3 => {
                    let i = rng.below(b.len() + 1);
                    b.truncate(i);
                }
                _ => {
                    let s = String::from_utf8_lossy(&b).into_owned();
                    let mut lines: Vec<&str> = s.split('\n').collect();
                    let i = rng.below(lines.len());
                    if rng.below(2) == 0 {
                        lines.remove(i);
                    } else {
                        let l = lines[i];
                        lines.insert(i, l);
                    }
                    b = lines.join("\n").into_bytes();
                }
            }
        }
        String::from_utf8_lossy(&b).into_owned()
    }

    #[test]
    fn fuzzed_euroc_texts_parse_or_fail_without_panic() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let csv: String = std::iter::once("#timestamp [ns],filename\n".to_string())
            .chain((0..8u64).map(|k| format!("{0},{0}.png\n", T0 + k * DT)))
            .collect();
        let yaml = cam_yaml(RZ);
        let imu = "1403636579758555392,-0.099134701513277898,0.14730578886832138,0.02722713633111154,8.1476917083333333,-0.37592158333333331,-2.4026292499999999\n";
        let p = Path::new("fuzz");
        let (mut ok, mut err) = (0, 0);
        for _ in 0..800 {
            match parse_cam_csv(&mutate(&mut rng, &csv), p) {
                Ok(rows) => {
                    ok += 1;
                    assert!(rows.windows(2).all(|w| w[0].ns < w[1].ns));
                }
                Err(_) => err += 1,
            }
        }
        for _ in 0..800 {
            match parse_camera_yaml(&mutate(&mut rng, &yaml), p) {
                Ok(c) => {
                    ok += 1;
                    assert!(c.intrinsics.fx > 0.0);
                }
                Err(_) => err += 1,
            }
        }
        for _ in 0..400 {
            let m = mutate(&mut rng, imu);
            for (i, l) in m.lines().enumerate() {
                match parse_imu_row(l, p, i + 1) {
                    Ok(_) => ok += 1,
                    Err(_) => err += 1,
                }
            }
        }
        assert!(ok > 100 && err > 100, "ok {ok}, err {err}");
    }

    /// A real EuRoC sequence, when one is given by `ROTRACK_EUROC_DIR` or lies in
    /// `../shared/testdata/euroc/` (the shared test data has none today).
    #[test]
    fn reads_a_real_euroc_sequence_when_present() {
        let dir = std::env::var_os("ROTRACK_EUROC_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/testdata/euroc")
            });
        let found = std::fs::read_dir(&dir).ok().and_then(|rd| {
            let mut seqs: Vec<PathBuf> = rd
                .flatten()
                .map(|e| e.path())
                .filter(|p| is_euroc_folder(p))
                .collect();
            seqs.sort();
            if is_euroc_folder(&dir) {
                Some(dir.clone())
            } else {
                seqs.into_iter().next()
            }
        });
        let Some(seq_dir) = found else {
            rotrack_core::skip!(
                "no EuRoC sequence at {} (set ROTRACK_EUROC_DIR)",
                dir.display()
            );
            return;
        };
        let mut seq = EurocSequence::open(&seq_dir).unwrap();
        assert_eq!(seq.image_size(), (752, 480));
        let mut prev = f64::NEG_INFINITY;
        for _ in 0..5 {
            let Some(f) = seq.next_frame(true) else { break };
            let f = f.unwrap();
            assert!(f.timestamp > prev);
            prev = f.timestamp;
            assert!(f.color.is_some() && f.depth.is_none());
            if f.index > 1 {
                // 200 Hz IMU, 20 Hz camera: about 10 samples plus brackets.
                assert!((9..=13).contains(&f.imu.len()), "{}", f.imu.len());
            }
        }
    }
}
