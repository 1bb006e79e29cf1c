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
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Error, Frame, ImuExtrinsics, ImuSample, Intrinsics, Result};

use rotrack_camera::distortion::Distortion;

use crate::text::{check_next_row, check_relative_file, parse_ns, read_description, read_text};
use crate::yaml::Yaml;
use rotrack_mot::images::load_color;
use rotrack_source::imu_stream::ImuStream;
use rotrack_source::FrameSource;
use rotrack_source::{strip_bom, SeqInfo, MAX_IMAGE_SIDE};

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
    undistort: Option<rotrack_camera::undistort::Undistorter>,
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
        let camera = parse_camera_yaml(&read_description(&yaml_path)?, &yaml_path)?;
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
            let imu_t_bs = parse_t_bs_yaml(&read_description(&imu_yaml)?, &imu_yaml)?;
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
            rotrack_camera::undistort::Undistorter::new(
                camera.intrinsics,
                camera.distortion,
                size.0,
                size.1,
            )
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
    lines: std::io::Lines<BufReader<rotrack_core::fs::Limited<File>>>,
    line: usize,
    last_ns: Option<u64>,
    stream: ImuStream,
    done: bool,
}

impl EurocImu {
    fn open(path: &Path) -> Result<Self> {
        let file = rotrack_core::fs::open_limited(path, rotrack_core::fs::MAX_TABLE_BYTES)?;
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
    rotrack_core::rotation::check_rotation(&r, rotrack_core::rotation::ROTATION_TOLERANCE)
        .map_err(|e| format!("rotation part: {e}"))?;
    let bottom = [0.0, 0.0, 0.0, 1.0];
    if t[3].iter().zip(bottom).any(|(a, b)| (a - b).abs() > 1e-6) {
        return Err(format!("bottom row is {:?}, expected [0, 0, 0, 1]", t[3]));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
