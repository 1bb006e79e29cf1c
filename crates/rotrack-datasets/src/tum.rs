//! TUM RGB-D benchmark folders: a Kinect / Xtion colour camera with registered depth, no gyroscope.
//!
//! # The format
//! A sequence folder (as unpacked from the benchmark's `.tgz`) holds:
//! - `rgb.txt` and `depth.txt`: `#` comment lines, then one row per image, `timestamp filename`
//!   (seconds since the Unix epoch; the file name relative to the folder, e.g. `rgb/<t>.png`);
//! - `rgb/`: 8-bit colour PNGs (640x480); `depth/`: 16-bit single-channel PNGs registered to the colour
//!   image, 5000 units per metre (read with `scale_m` = [`DEPTH_SCALE_M`] = 0.0002), 0 = no depth;
//! - optionally `accelerometer.txt` (`timestamp ax ay az`); it is **not** read: the sequences have no
//!   gyroscope, and a [`Frame`]'s IMU samples need one.
//!
//! The colour and depth streams are not synchronised. Like the benchmark's `associate.py`, each colour
//! image is paired with the depth image nearest in time when the two are less than
//! [`MAX_TIME_DIFFERENCE_S`] (0.02 s) apart, greedily, closest pairs first, each image used at most once
//! ([`associate`]). Colour images without a depth partner are skipped (their number is logged once with
//! `tracing::warn!` and given by [`TumSequence::skipped`]); the frames are the paired colour images in
//! `rgb.txt` order, numbered from 1.
//!
//! # Calibration
//! The benchmark ships no calibration file. When the folder has a `camera.toml`
//! ([`crate::rgbd::CameraFile`]), its `[color]` intrinsics are used (its size must be the
//! images' size; its `[depth]` and `[imu]` tables are ignored). Otherwise the folder name must contain
//! `freiburg1`, `freiburg2` or `freiburg3`, and the benchmark's published calibration of that sensor is
//! used ([`freiburg_calibration`]), including the lens distortion of fr1 and fr2 (the images are stored
//! distorted; this reader undistorts colour and depth on reading, so frames are pinhole images with
//! [`TumSequence::intrinsics`]).
//!
//! # What a frame carries
//! `timestamp` (the colour image's), `depth` always, `color` when asked, `intrinsics`; **no IMU**:
//! `imu` is empty and `imu_extrinsics` is `None` ([`TumSequence::has_gyro`] is `false`), so IMU-based
//! motion compensation cannot run on these sequences.
//!
//! Bad input is an error naming the file and line or the frame: rows without two fields, timestamps that
//! are not numbers or do not increase strictly, missing image files, depth whose size differs from the
//! colour image, no calibration.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Error, Frame, ImuSample, Intrinsics, Result};

use crate::text::{check_next_row, check_relative_file, read_text};
use rotrack_camera::distortion::Distortion;
use rotrack_mot::images::{load_color, load_depth};
use rotrack_rgbd::{CameraFile, CAMERA_FILE};
use rotrack_source::FrameSource;
use rotrack_source::{strip_bom, SeqInfo};

/// Metres per raw depth unit of the TUM depth PNGs (5000 units per metre).
pub const DEPTH_SCALE_M: f64 = 0.0002;

/// Colour and depth images further apart in time than this are not paired (seconds).
pub const MAX_TIME_DIFFERENCE_S: f64 = 0.02;

/// The frame rate used when a sequence has a single frame.
pub const DEFAULT_FRAME_RATE: f64 = 30.0;

/// Whether `path` is a TUM RGB-D folder: it has `rgb.txt` and `depth.txt`.
pub fn is_tum_folder(path: &Path) -> bool {
    path.join("rgb.txt").is_file() && path.join("depth.txt").is_file()
}

/// One row of `rgb.txt` or `depth.txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct TumEntry {
    /// Time in seconds.
    pub t: f64,
    /// The image file, relative to the sequence folder.
    pub file: String,
    /// The 1-based line of the row.
    pub line: usize,
}

/// Parses the text of `rgb.txt` or `depth.txt`; `path` names it in errors.
///
/// Empty lines and lines starting with `#` are skipped; every other line must be `timestamp filename`
/// (whitespace separated) with a finite, strictly increasing timestamp and a relative file name.
pub fn parse_tum_list(text: &str, path: &Path) -> Result<Vec<TumEntry>> {
    let text = strip_bom(text);
    let mut out: Vec<TumEntry> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let t = raw.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = t.split_whitespace().collect();
        if cols.len() != 2 {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "expected 2 whitespace-separated fields (timestamp filename), found {}",
                    cols.len()
                ),
            ));
        }
        let time = match cols[0].parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => {
                return Err(Error::parse(
                    path,
                    line,
                    format!("timestamp `{}` is not a finite number of seconds", cols[0]),
                ))
            }
        };
        check_relative_file(cols[1]).map_err(|m| Error::parse(path, line, m))?;
        check_next_row(
            path,
            line,
            time,
            out.last().map(|p| (p.line, p.t)),
            out.len(),
            "rows",
        )?;
        out.push(TumEntry {
            t: time,
            file: cols[1].to_string(),
            line,
        });
    }
    Ok(out)
}

/// Pairs the times `a` with the times `b` (both increasing): every pair less than `max_dt` apart is a
/// candidate; candidates are taken closest first (ties by index) when neither side is taken yet. The
/// pairs `(index in a, index in b)` are returned in increasing order of `a`.
pub fn associate(a: &[f64], b: &[f64], max_dt: f64) -> Vec<(usize, usize)> {
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &ta) in a.iter().enumerate() {
        let start = b.partition_point(|&tb| tb <= ta - max_dt);
        for (j, &tb) in b.iter().enumerate().skip(start) {
            if tb >= ta + max_dt {
                break;
            }
            let d = (ta - tb).abs();
            if d < max_dt {
                candidates.push((d, i, j));
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut used_a = vec![false; a.len()];
    let mut used_b = vec![false; b.len()];
    let mut pairs = Vec::new();
    for (_, i, j) in candidates {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            pairs.push((i, j));
        }
    }
    pairs.sort_unstable();
    pairs
}

/// The benchmark's published calibration of the sensor named in a folder name (`freiburg1`,
/// `freiburg2` or `freiburg3`): intrinsics and lens distortion (`k1 k2 p1 p2 k3`; none for fr3, whose
/// images the benchmark provides undistorted). `None` for other names.
pub fn freiburg_calibration(folder_name: &str) -> Option<(Intrinsics, Distortion)> {
    let k = |fx, fy, cx, cy| Intrinsics { fx, fy, cx, cy };
    let plumb = |k1, k2, p1, p2, k3| Distortion::PlumbBob { k1, k2, p1, p2, k3 };
    let name = folder_name.to_ascii_lowercase();
    if name.contains("freiburg1") {
        Some((
            k(517.3, 516.5, 318.6, 255.3),
            plumb(0.2624, -0.9531, -0.0054, 0.0026, 1.1633),
        ))
    } else if name.contains("freiburg2") {
        Some((
            k(520.9, 521.0, 325.1, 249.7),
            plumb(0.2312, -0.7849, -0.0033, -0.0001, 0.9172),
        ))
    } else if name.contains("freiburg3") {
        Some((k(535.4, 539.2, 320.1, 247.6), Distortion::None))
    } else {
        None
    }
}

/// One frame: a colour image and its depth partner.
#[derive(Debug, Clone)]
struct Pair {
    rgb: TumEntry,
    depth: TumEntry,
}

/// A streaming reader of a TUM RGB-D folder; see the [module docs](self).
#[derive(Debug)]
pub struct TumSequence {
    /// Remaps the distorted colour and depth images to the pinhole camera of `intrinsics()`.
    undistort: Option<rotrack_camera::undistort::Undistorter>,
    dir: PathBuf,
    info: SeqInfo,
    pairs: Vec<Pair>,
    skipped: usize,
    intrinsics: Intrinsics,
    distortion: Distortion,
    size: (u32, u32),
    next: usize,
    imu_empty: Arc<[ImuSample]>,
}

impl TumSequence {
    /// Opens a folder: reads `rgb.txt` and `depth.txt`, pairs them, reads the first colour image's size
    /// (its header only) and the calibration (`camera.toml`, else the `freiburgN` of the folder name).
    pub fn open(dir: &Path) -> Result<Self> {
        let rgb_path = dir.join("rgb.txt");
        let depth_path = dir.join("depth.txt");
        let rgb = parse_tum_list(&read_text(&rgb_path)?, &rgb_path)?;
        let depth = parse_tum_list(&read_text(&depth_path)?, &depth_path)?;
        let ta: Vec<f64> = rgb.iter().map(|e| e.t).collect();
        let tb: Vec<f64> = depth.iter().map(|e| e.t).collect();
        let matched = associate(&ta, &tb, MAX_TIME_DIFFERENCE_S);
        if matched.is_empty() {
            return Err(Error::parse(
                &rgb_path,
                0,
                format!(
                    "none of the {} colour images has a depth image in depth.txt within {MAX_TIME_DIFFERENCE_S} s",
                    rgb.len()
                ),
            ));
        }
        let skipped = rgb.len() - matched.len();
        if skipped > 0 {
            tracing::warn!(
                skipped,
                total = rgb.len(),
                "{}: {skipped} of {} colour images have no depth image within {MAX_TIME_DIFFERENCE_S} s and are skipped",
                dir.display(),
                rgb.len()
            );
        }
        let pairs: Vec<Pair> = matched
            .iter()
            .map(|&(i, j)| Pair {
                rgb: rgb[i].clone(),
                depth: depth[j].clone(),
            })
            .collect();
        let first = dir.join(&pairs[0].rgb.file);
        let size = image::image_dimensions(&first).map_err(|e| {
            Error::frame(
                1,
                format!("cannot read colour image {}: {e}", first.display()),
            )
        })?;
        let cam_path = dir.join(CAMERA_FILE);
        let (intrinsics, distortion) = if cam_path.is_file() {
            let cam = CameraFile::read(&cam_path)?;
            if (cam.color.width, cam.color.height) != size {
                return Err(Error::parse(
                    &cam_path,
                    0,
                    format!(
                        "[color] size {}x{} differs from the colour images' {}x{}",
                        cam.color.width, cam.color.height, size.0, size.1
                    ),
                ));
            }
            (cam.intrinsics(), Distortion::None)
        } else {
            let name = folder_name(dir);
            freiburg_calibration(&name).ok_or_else(|| {
                Error::parse(
                    &cam_path,
                    0,
                    format!(
                        "no calibration: TUM folders carry none, and the folder name `{name}` names no \
                         freiburg1/2/3 sensor; add {} with a [color] table (fx, fy, cx, cy, width, height)",
                        cam_path.display()
                    ),
                )
            })?
        };
        let frame_rate = median_rate(&pairs).unwrap_or(DEFAULT_FRAME_RATE);
        let info = SeqInfo {
            name: folder_name(dir),
            im_dir: "rgb".to_string(),
            frame_rate,
            seq_length: pairs.len() as u32,
            im_width: size.0,
            im_height: size.1,
            im_ext: ".png".to_string(),
        };
        let undistort = (!distortion.is_none()).then(|| {
            rotrack_camera::undistort::Undistorter::new(intrinsics, distortion, size.0, size.1)
        });
        Ok(TumSequence {
            undistort,
            dir: dir.to_path_buf(),
            info,
            pairs,
            skipped,
            intrinsics,
            distortion,
            size,
            next: 0,
            imu_empty: Arc::from(Vec::new()),
        })
    }

    /// The colour intrinsics (of the images as stored).
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    /// The lens distortion of the stored images (none with a `camera.toml`); frames come out
    /// undistorted.
    pub fn distortion(&self) -> Distortion {
        self.distortion
    }

    /// The image size `(width, height)`.
    pub fn image_size(&self) -> (u32, u32) {
        self.size
    }

    /// Always `false`: the TUM RGB-D sequences have no gyroscope, so frames carry no IMU samples and
    /// no IMU extrinsics (`accelerometer.txt`, when present, is not read).
    pub fn has_gyro(&self) -> bool {
        false
    }

    /// How many colour images were skipped for want of a depth image within
    /// [`MAX_TIME_DIFFERENCE_S`].
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// The colour and depth image files of a 1-based frame, `None` out of range.
    pub fn image_paths(&self, frame: u32) -> Option<(PathBuf, PathBuf)> {
        let p = self.pairs.get((frame as usize).checked_sub(1)?)?;
        Some((self.dir.join(&p.rgb.file), self.dir.join(&p.depth.file)))
    }

    /// The colour and depth timestamps of a 1-based frame, `None` out of range.
    pub fn times(&self, frame: u32) -> Option<(f64, f64)> {
        let p = self.pairs.get((frame as usize).checked_sub(1)?)?;
        Some((p.rgb.t, p.depth.t))
    }

    fn read_frame(&mut self, want_color: bool) -> Result<Frame> {
        let pair = &self.pairs[self.next];
        self.next += 1;
        let index = self.next as u32;
        let color_path = self.dir.join(&pair.rgb.file);
        let depth_path = self.dir.join(&pair.depth.file);
        for (p, what, line) in [
            (&color_path, "colour", pair.rgb.line),
            (&depth_path, "depth", pair.depth.line),
        ] {
            if !p.is_file() {
                let list = if what == "depth" {
                    "depth.txt"
                } else {
                    "rgb.txt"
                };
                return Err(Error::frame(
                    index,
                    format!("missing {what} image {} ({list} line {line})", p.display()),
                ));
            }
        }
        let (w, h) = self.size;
        let depth = load_depth(&depth_path, DEPTH_SCALE_M)?;
        if (depth.width, depth.height) != (w, h) {
            return Err(Error::frame(
                index,
                format!(
                    "depth {} is {}x{} but the colour frame is {w}x{h}",
                    depth_path.display(),
                    depth.width,
                    depth.height
                ),
            ));
        }
        let color = if want_color {
            let img = load_color(&color_path)?;
            if (img.width, img.height) != (w, h) {
                return Err(Error::frame(
                    index,
                    format!(
                        "colour image {} is {}x{} but the sequence is {w}x{h}",
                        color_path.display(),
                        img.width,
                        img.height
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
        Ok(Frame {
            index,
            timestamp: pair.rgb.t,
            width: w,
            height: h,
            color,
            depth: Some(Arc::new(match &self.undistort {
                Some(u) => u.depth(&depth),
                None => depth,
            })),
            intrinsics: Some(self.intrinsics),
            imu_extrinsics: None,
            imu: self.imu_empty.clone(),
        })
    }
}

impl FrameSource for TumSequence {
    fn info(&self) -> &SeqInfo {
        &self.info
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>> {
        if self.next >= self.pairs.len() {
            return None;
        }
        let r = self.read_frame(load_color);
        if r.is_err() {
            // Stop after an error, as the other readers do.
            self.next = self.pairs.len();
        }
        Some(r)
    }
}

fn folder_name(dir: &Path) -> String {
    let abs = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    abs.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "tum".into())
}

/// 1 / the median interval between frames; `None` for a single frame.
fn median_rate(pairs: &[Pair]) -> Option<f64> {
    let mut d: Vec<f64> = pairs.windows(2).map(|w| w[1].rgb.t - w[0].rgb.t).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    let mid = d.len() / 2;
    let median = if d.len() % 2 == 1 {
        d[mid]
    } else {
        (d[mid - 1] + d[mid]) / 2.0
    };
    Some(1.0 / median)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{assert_has, err_of, mutate, scratch, Rng};

    fn write_rgb(path: &Path, w: u32, h: u32, v: u8) {
        image::RgbImage::from_pixel(w, h, image::Rgb([v, v / 2, 3]))
            .save(path)
            .unwrap();
    }

    fn write_depth(path: &Path, w: u32, h: u32, v: u16) {
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(w, h, image::Luma([v]))
            .save(path)
            .unwrap();
    }

    const RGB_T: [f64; 5] = [100.0, 100.033, 100.066, 100.1, 100.2];
    // Pairs closer than 0.02 s: 100.0-100.01, 100.033-100.04, 100.066-100.07, 100.2-100.21; 100.1 has
    // none (100.07 and 100.125 are 0.03 and 0.025 away) and is skipped.
    const DEPTH_T: [f64; 5] = [100.01, 100.04, 100.07, 100.125, 100.21];

    /// A folder named `name` with 5 colour and 5 depth images of 4x3 pixels.
    fn write_tum(root: &Path, name: &str) -> PathBuf {
        let dir = root.join(name);
        std::fs::create_dir_all(dir.join("rgb")).unwrap();
        std::fs::create_dir_all(dir.join("depth")).unwrap();
        let mut rgb = String::from("# color images\n# file: 'x.bag'\n# timestamp filename\n");
        for (k, t) in RGB_T.iter().enumerate() {
            rgb.push_str(&format!("{t:.6} rgb/{t:.6}.png\n"));
            write_rgb(
                &dir.join(format!("rgb/{t:.6}.png")),
                4,
                3,
                10 * (k as u8 + 1),
            );
        }
        let mut depth = String::from("# depth maps\n# file: 'x.bag'\n# timestamp filename\n");
        for (k, t) in DEPTH_T.iter().enumerate() {
            depth.push_str(&format!("{t:.6} depth/{t:.6}.png\n"));
            write_depth(
                &dir.join(format!("depth/{t:.6}.png")),
                4,
                3,
                5000 * (k as u16 + 1),
            );
        }
        std::fs::write(dir.join("rgb.txt"), rgb).unwrap();
        std::fs::write(dir.join("depth.txt"), depth).unwrap();
        std::fs::write(
            dir.join("accelerometer.txt"),
            "# accelerometer data\n100.0 0.1 -9.8 0.2\n",
        )
        .unwrap();
        dir
    }

    #[test]
    fn associates_greedily_closest_first_and_uniquely() {
        assert_eq!(
            associate(&RGB_T, &DEPTH_T, MAX_TIME_DIFFERENCE_S),
            vec![(0, 0), (1, 1), (2, 2), (4, 4)]
        );
        // Two colour images want one depth image: the closer wins, the other takes its next best.
        assert_eq!(
            associate(&[1.0, 1.011], &[1.01, 1.015], 0.02),
            vec![(0, 1), (1, 0)]
        );
        assert_eq!(associate(&[1.0, 1.012], &[1.01], 0.02), vec![(1, 0)]);
        // Exactly max_dt apart is too far (strict, as associate.py).
        assert_eq!(associate(&[1.0], &[1.5], 0.5), vec![]);
        assert_eq!(associate(&[], &[1.0], 0.02), vec![]);
    }

    #[test]
    fn reads_a_synthetic_tum_folder() {
        let root = scratch("tum");
        let dir = write_tum(&root, "rgbd_dataset_freiburg1_xyz");
        assert!(is_tum_folder(&dir));
        assert!(!is_tum_folder(&root));
        let mut seq = TumSequence::open(&dir).unwrap();
        assert_eq!(seq.info().name, "rgbd_dataset_freiburg1_xyz");
        assert_eq!(seq.info().seq_length, 4);
        assert_eq!(seq.skipped(), 1);
        assert_eq!(seq.image_size(), (4, 3));
        assert!(
            (seq.info().frame_rate - 1.0 / 0.033).abs() < 1e-6,
            "{}",
            seq.info().frame_rate
        );
        assert_eq!(
            seq.intrinsics(),
            Intrinsics {
                fx: 517.3,
                fy: 516.5,
                cx: 318.6,
                cy: 255.3
            }
        );
        assert_eq!(
            seq.distortion(),
            Distortion::PlumbBob {
                k1: 0.2624,
                k2: -0.9531,
                p1: -0.0054,
                p2: 0.0026,
                k3: 1.1633
            }
        );
        assert!(!seq.has_gyro());
        assert_eq!(seq.times(4), Some((100.2, 100.21)));
        let want = [(0, 0), (1, 1), (2, 2), (4, 4)];
        let mut n = 0;
        while let Some(f) = seq.next_frame(n % 2 == 0) {
            let f = f.unwrap();
            let (i, j) = want[n];
            n += 1;
            assert_eq!(f.index, n as u32);
            assert_eq!(f.timestamp, RGB_T[i]);
            // fr1 is distorted: the frames are the stored images undistorted.
            let (cp, dp) = seq.image_paths(n as u32).unwrap();
            let (raw_c, raw_d) = (
                load_color(&cp).unwrap(),
                load_depth(&dp, DEPTH_SCALE_M).unwrap(),
            );
            assert_eq!(raw_d.data[5], 5000 * (j as u16 + 1));
            assert_eq!(
                raw_c.pixel(3, 2),
                [10 * (i as u8 + 1), 5 * (i as u8 + 1), 3]
            );
            let (w, h) = seq.image_size();
            let u = rotrack_camera::undistort::Undistorter::new(
                seq.intrinsics(),
                seq.distortion(),
                w,
                h,
            );
            let d = f.depth.as_ref().unwrap();
            assert_eq!(d.scale_m, DEPTH_SCALE_M);
            assert_eq!(**d, u.depth(&raw_d));
            match &f.color {
                Some(c) => assert_eq!(**c, u.color(&raw_c)),
                None => assert_eq!(n % 2, 0),
            }
            assert_eq!(f.intrinsics, Some(seq.intrinsics()));
            assert!(f.imu.is_empty());
            assert!(f.imu_extrinsics.is_none());
        }
        assert_eq!(n, 4);

        // fr2 and fr3 names; camera.toml wins over the name.
        let fr3 = write_tum(&root, "rgbd_dataset_freiburg3_walking");
        let s = TumSequence::open(&fr3).unwrap();
        assert_eq!(s.intrinsics().fy, 539.2);
        assert_eq!(s.distortion(), Distortion::None);
        assert_eq!(freiburg_calibration("Freiburg2_desk").unwrap().0.cx, 325.1);
        std::fs::write(
            fr3.join("camera.toml"),
            "[color]\nfx = 50.0\nfy = 51.0\ncx = 2.0\ncy = 1.5\nwidth = 4\nheight = 3\n",
        )
        .unwrap();
        let s = TumSequence::open(&fr3).unwrap();
        assert_eq!(
            s.intrinsics(),
            Intrinsics {
                fx: 50.0,
                fy: 51.0,
                cx: 2.0,
                cy: 1.5
            }
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn rejects_bad_lists_naming_file_and_line() {
        let p = Path::new("seq/rgb.txt");
        let ok = parse_tum_list("# c\n\n1.5 rgb/a.png\n 2.0\trgb/b.png \n", p).unwrap();
        assert_eq!(
            ok[1],
            TumEntry {
                t: 2.0,
                file: "rgb/b.png".into(),
                line: 4
            }
        );
        for (text, needles) in [
            (
                "# c\n1.0\n",
                &["rgb.txt:2", "2 whitespace-separated", "found 1"][..],
            ),
            ("1.0 a.png extra\n", &["rgb.txt:1", "found 3"][..]),
            ("1.0 a.png\nabc b.png\n", &["rgb.txt:2", "`abc`"][..]),
            ("1.0 a.png\ninf b.png\n", &["rgb.txt:2", "finite"][..]),
            (
                "1.0 a.png\n1.0 b.png\n",
                &["rgb.txt:2", "does not increase", "line 1"][..],
            ),
            (
                "2.0 a.png\n1.0 b.png\n",
                &["rgb.txt:2", "does not increase"][..],
            ),
            ("1.0 /etc/passwd\n", &["rgb.txt:1", "relative"][..]),
        ] {
            assert_has(&err_of(parse_tum_list(text, p)), needles);
        }
    }

    #[test]
    fn rejects_bad_folders_naming_the_file_or_frame() {
        let root = scratch("tumbad");
        let dir = write_tum(&root, "rgbd_dataset_freiburg2_desk");
        // Depth of another size.
        write_depth(&dir.join(format!("depth/{:.6}.png", DEPTH_T[1])), 5, 3, 0);
        let mut seq = TumSequence::open(&dir).unwrap();
        assert!(seq.next_frame(false).unwrap().is_ok());
        assert_has(
            &err_of(seq.next_frame(false).unwrap()),
            &["frame 2", "depth", "5x3", "4x3"],
        );
        assert!(seq.next_frame(false).is_none(), "stops after an error");
        // A missing depth image, a missing colour image.
        std::fs::remove_file(dir.join(format!("depth/{:.6}.png", DEPTH_T[1]))).unwrap();
        let mut seq = TumSequence::open(&dir).unwrap();
        seq.next_frame(false).unwrap().unwrap();
        assert_has(
            &err_of(seq.next_frame(false).unwrap()),
            &["frame 2", "missing depth image", "depth.txt line 5"],
        );
        std::fs::remove_file(dir.join(format!("rgb/{:.6}.png", RGB_T[2]))).unwrap();
        write_depth(&dir.join(format!("depth/{:.6}.png", DEPTH_T[1])), 4, 3, 0);
        let mut seq = TumSequence::open(&dir).unwrap();
        seq.next_frame(false).unwrap().unwrap();
        seq.next_frame(false).unwrap().unwrap();
        assert_has(
            &err_of(seq.next_frame(false).unwrap()),
            &["frame 3", "missing colour image", "rgb.txt line 6"],
        );
        // A colour image of another size.
        write_rgb(&dir.join(format!("rgb/{:.6}.png", RGB_T[2])), 4, 3, 0);
        write_rgb(&dir.join(format!("rgb/{:.6}.png", RGB_T[4])), 4, 4, 0);
        let mut seq = TumSequence::open(&dir).unwrap();
        for _ in 0..3 {
            seq.next_frame(true).unwrap().unwrap();
        }
        assert_has(
            &err_of(seq.next_frame(true).unwrap()),
            &["frame 4", "4x4", "4x3"],
        );
        // Bad list rows name the file and line.
        std::fs::write(
            dir.join("depth.txt"),
            "# d\n100.0 depth/a.png\n99.0 depth/b.png\n",
        )
        .unwrap();
        assert_has(
            &err_of(TumSequence::open(&dir)),
            &["depth.txt:3", "does not increase"],
        );
        std::fs::write(dir.join("depth.txt"), "# d\n500.0 depth/a.png\n").unwrap();
        assert_has(
            &err_of(TumSequence::open(&dir)),
            &["rgb.txt", "none of the 5"],
        );
        // No calibration: the error says which file to add.
        let plain = write_tum(&root, "my_recording");
        assert_has(
            &err_of(TumSequence::open(&plain)),
            &["my_recording/camera.toml", "[color]", "freiburg"],
        );
        std::fs::write(
            plain.join("camera.toml"),
            "[color]\nfx = 50.0\nfy = 51.0\ncx = 2.0\ncy = 1.5\nwidth = 640\nheight = 480\n",
        )
        .unwrap();
        assert_has(
            &err_of(TumSequence::open(&plain)),
            &["camera.toml", "640x480", "4x3"],
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn fuzzed_lists_parse_or_fail_without_panic() {
        let mut rng = Rng(0x0123_4567_89ab_cdef);
        let text: String = std::iter::once("# color images\n# timestamp filename\n".to_string())
            .chain((0..10).map(|k| {
                let t = 1305031102.175304 + 0.033 * k as f64;
                format!("{t:.6} rgb/{t:.6}.png\n")
            }))
            .collect();
        let depth: Vec<f64> = (0..10).map(|k| 1305031102.18 + 0.033 * k as f64).collect();
        let p = Path::new("fuzz/rgb.txt");
        let (mut ok, mut err) = (0, 0);
        for _ in 0..2000 {
            match parse_tum_list(&mutate(&mut rng, &text), p) {
                Ok(rows) => {
                    ok += 1;
                    let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
                    assert!(t.windows(2).all(|w| w[0] < w[1]));
                    let pairs = associate(&t, &depth, MAX_TIME_DIFFERENCE_S);
                    let mut seen = std::collections::HashSet::new();
                    for (i, j) in pairs {
                        assert!((t[i] - depth[j]).abs() < MAX_TIME_DIFFERENCE_S);
                        assert!(seen.insert(j));
                    }
                }
                Err(_) => err += 1,
            }
        }
        assert!(ok > 100 && err > 100, "ok {ok}, err {err}");
    }

    /// A real TUM RGB-D sequence, when one is given by `ROTRACK_TUM_DIR` or lies in
    /// `../shared/testdata/tum/` (the shared test data has none today).
    #[test]
    fn reads_a_real_tum_sequence_when_present() {
        let dir = std::env::var_os("ROTRACK_TUM_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/testdata/tum")
            });
        let found = if is_tum_folder(&dir) {
            Some(dir.clone())
        } else {
            std::fs::read_dir(&dir).ok().and_then(|rd| {
                let mut seqs: Vec<PathBuf> = rd
                    .flatten()
                    .map(|e| e.path())
                    .filter(|p| is_tum_folder(p))
                    .collect();
                seqs.sort();
                seqs.into_iter().next()
            })
        };
        let Some(seq_dir) = found else {
            rotrack_core::skip!(
                "no TUM RGB-D sequence at {} (set ROTRACK_TUM_DIR)",
                dir.display()
            );
            return;
        };
        let mut seq = TumSequence::open(&seq_dir).unwrap();
        assert_eq!(seq.image_size(), (640, 480));
        for _ in 0..3 {
            let Some(f) = seq.next_frame(true) else { break };
            let f = f.unwrap();
            assert!(f.depth.is_some() && f.color.is_some() && f.imu.is_empty());
        }
    }
}
