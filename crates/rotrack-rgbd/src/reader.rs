//! [`RgbdSequence`]: the streaming frame source that assembles each frame from `times.txt`, `imu.csv`,
//! the depth PNG and the colour image (found by `[images]` of `camera.toml`, undistorted when
//! `[color]` states a distortion).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Error, Frame, Result};

use crate::camera::{CameraFile, NamePattern};
use crate::layout::ImagePaths;
use crate::names::{CAMERA_FILE, DEPTH_DIR, IMU_FILE, TIMES_FILE};
use crate::streams::{read_imu_with, ImuWindows, TimesReader};
use rotrack_camera::undistort::Undistorter;
use rotrack_mot::images::{load_color, load_depth};
use rotrack_source::SeqInfo;
use {rotrack_mot::MotSequence, rotrack_source::FrameSource};

/// A streaming reader of an RGB-D + IMU sequence folder; see the [module docs](crate::rgbd).
///
/// When `camera.toml` states a lens distortion (`[color] distortion_model`), every colour and depth
/// image is undistorted on reading ([`Undistorter`], built once when the sequence opens): frames are
/// pinhole images with the stated intrinsics, which is what [`Frame::intrinsics`] says.
pub struct RgbdSequence {
    inner: MotSequence,
    camera: CameraFile,
    color_paths: ImagePaths,
    depth_paths: Option<ImagePaths>,
    undistorter: Option<Undistorter>,
    times: Option<TimesReader>,
    imu: Option<ImuWindows>,
    failed: bool,
}

impl std::fmt::Debug for RgbdSequence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RgbdSequence")
            .field("dir", &self.inner.dir())
            .field("camera", &self.camera)
            .field("has_times", &self.times.is_some())
            .field("has_imu", &self.imu.is_some())
            .field("has_depth", &self.depth_paths.is_some())
            .field("undistorts", &self.undistorter.is_some())
            .finish()
    }
}

/// The image files that `list` or `pattern` name, or `default`.
fn resolve(
    dir: &Path,
    list: Option<&str>,
    pattern: Option<&str>,
    start: u32,
    frames: u32,
    cam_path: &Path,
) -> Result<Option<ImagePaths>> {
    if let Some(list) = list {
        return ImagePaths::read_list(dir, list, frames).map(Some);
    }
    if let Some(p) = pattern {
        let pattern = NamePattern::parse(p).map_err(|m| Error::parse(cam_path, 0, m))?;
        return Ok(Some(ImagePaths::Pattern {
            dir: dir.to_path_buf(),
            pattern,
            start,
        }));
    }
    Ok(None)
}

impl RgbdSequence {
    /// Opens a sequence folder: reads `seqinfo.ini` and `camera.toml` (checking that their image sizes
    /// agree), reads the `[images]` list files, builds the undistortion map when `[color]` states a
    /// distortion, and opens `times.txt` and `imu.csv` when present.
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
        let im = &camera.images;
        let (start, frames) = (im.start.unwrap_or(1), info.seq_length);
        let color_paths = resolve(
            dir,
            im.list.as_deref(),
            im.pattern.as_deref(),
            start,
            frames,
            &cam_path,
        )?
        .unwrap_or_else(|| ImagePaths::Default {
            dir: dir.to_path_buf(),
            sub: info.im_dir.clone(),
            ext: info.im_ext.clone(),
        });
        let depth_paths = match resolve(
            dir,
            im.depth_list.as_deref(),
            im.depth_pattern.as_deref(),
            start,
            frames,
            &cam_path,
        )? {
            Some(p) => Some(p),
            None => dir.join(DEPTH_DIR).is_dir().then(|| ImagePaths::Default {
                dir: dir.to_path_buf(),
                sub: DEPTH_DIR.into(),
                ext: ".png".into(),
            }),
        };
        let undistorter = (!camera.color.distortion.is_none()).then(|| {
            Undistorter::new(
                camera.intrinsics(),
                camera.color.distortion,
                camera.color.width,
                camera.color.height,
            )
        });
        let times_path = dir.join(TIMES_FILE);
        let times = if times_path.is_file() {
            Some(TimesReader::open(&times_path, camera.times.time_unit)?)
        } else {
            None
        };
        let imu_path = dir.join(IMU_FILE);
        let imu = if imu_path.is_file() {
            Some(ImuWindows::open(&imu_path, camera.imu.time_unit)?)
        } else {
            None
        };
        // IMU samples need real frame times: (index - 1) / frameRate would put each frame's gyro
        // window in the wrong place whenever the camera's rate varies.
        if imu.is_some() && times.is_none() {
            return Err(Error::io(
                &times_path,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "the sequence has imu.csv but no times.txt: the frame times the IMU windows need are missing (write `frame,t` lines, docs/FORMAT.md)",
                ),
            ));
        }
        Ok(RgbdSequence {
            inner,
            camera,
            color_paths,
            depth_paths,
            undistorter,
            times,
            imu,
            failed: false,
        })
    }

    /// The parsed `camera.toml`.
    pub fn camera(&self) -> &CameraFile {
        &self.camera
    }

    /// The colour image file of `frame` (1-based): the default `<imDir>/<frame:06><imExt>`, or as
    /// `[images]` of `camera.toml` names it; `None` beyond the end of a list.
    pub fn image_path(&self, frame: u32) -> Option<PathBuf> {
        self.color_paths.path(frame)
    }

    /// The depth image file of `frame`, `None` when the sequence has no depth.
    pub fn depth_path(&self, frame: u32) -> Option<PathBuf> {
        self.depth_paths.as_ref()?.path(frame)
    }

    /// Whether frames are undistorted on reading (`camera.toml` states a lens distortion).
    pub fn undistorts(&self) -> bool {
        self.undistorter.is_some()
    }

    /// Whether `imu.csv` has accelerometer columns: `Some(false)` for a gyro-only file (whose
    /// samples carry zero acceleration), `None` without `imu.csv`.
    pub fn imu_has_accel(&self) -> Option<bool> {
        self.imu.as_ref().map(ImuWindows::has_accel)
    }

    fn read_frame(&mut self, want_color: bool) -> Option<Result<Frame>> {
        // The colour image is loaded here (not by `inner`), from wherever `[images]` puts it.
        let mut frame = match self.inner.next_frame(false) {
            Some(Ok(f)) => f,
            Some(Err(e)) => return Some(Err(e)),
            None => {
                // The end: the IMU rows after the last frame's window, and the times.txt rows
                // after the last frame, are checked too, so that a malformed or out-of-order row
                // anywhere in imu.csv or times.txt is an error.
                if let Some(times) = &mut self.times {
                    if let Err(e) = times.check_rest() {
                        return Some(Err(e));
                    }
                }
                if let Some(imu) = &mut self.imu {
                    if let Err(e) = imu.check_rest() {
                        return Some(Err(e));
                    }
                }
                return None;
            }
        };
        Some(self.fill(&mut frame, want_color).map(|()| frame))
    }

    fn fill(&mut self, frame: &mut Frame, want_color: bool) -> Result<()> {
        let index = frame.index;
        if let Some(times) = &mut self.times {
            frame.timestamp = times.next_time(index)?;
        }
        frame.intrinsics = Some(self.camera.intrinsics());
        if want_color {
            let path = self
                .color_paths
                .path(index)
                .ok_or_else(|| Error::frame(index, "the [images] list has no entry for it"))?;
            let img = load_color(&path)?;
            if (img.width, img.height) != (frame.width, frame.height) {
                return Err(Error::frame(
                    index,
                    format!(
                        "image {} is {}x{} but seqinfo.ini says {}x{}",
                        path.display(),
                        img.width,
                        img.height,
                        frame.width,
                        frame.height
                    ),
                ));
            }
            let img = match &self.undistorter {
                Some(u) => u.color(&img),
                None => img,
            };
            frame.color = Some(Arc::new(img));
        }
        if let Some(paths) = &self.depth_paths {
            let path = paths
                .path(index)
                .ok_or_else(|| Error::frame(index, "the depth list has no entry for it"))?;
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
            let depth = match &self.undistorter {
                Some(u) => u.depth(&depth),
                None => depth,
            };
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

    fn set_imu_lookahead(&mut self, seconds: f64) {
        if let Some(imu) = &mut self.imu {
            imu.set_lookahead(seconds);
        }
    }

    fn all_imu(&mut self) -> Result<Option<Vec<rotrack_core::ImuSample>>> {
        let path = self.inner.dir().join(IMU_FILE);
        if self.imu.is_none() {
            return Ok(None);
        }
        read_imu_with(&path, self.camera.imu.time_unit).map(Some)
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

#[cfg(test)]
mod tests {
    use rotrack_core::DepthImage;

    use crate::fixtures::{expect_frame_error, scratch, write_seq};
    use crate::{depth_path, TIMES_FILE};
    use rotrack_mot::images::save_depth;

    #[test]
    fn imu_without_frame_times_is_refused() {
        let dir = scratch("notimes");
        write_seq(&dir);
        std::fs::remove_file(dir.join(TIMES_FILE)).unwrap();
        let e = super::RgbdSequence::open(&dir).unwrap_err().to_string();
        assert!(e.contains("times.txt") && e.contains("imu.csv"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn rejects_bad_times_and_depth() {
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
    }

    /// Rows after the last frame's IMU window go through the same checks as the others.
    #[test]
    fn imu_rows_after_the_last_frame_are_checked() {
        let dir = scratch("imutail");
        write_seq(&dir);
        let path = dir.join(crate::IMU_FILE);
        let good = std::fs::read_to_string(&path).unwrap();
        let lines = good.lines().count();
        for (tail, needle) in [
            ("9.0,nan,0,0,0,0,0\n", "not finite"),
            ("0.1,0,0,0,0,0,0\n", "decreasing"),
            ("9.0,1,2\n", "imu.csv"),
        ] {
            std::fs::write(&path, format!("{good}2.0,0,0,0,0,0,0\n{tail}")).unwrap();
            let line = format!("imu.csv:{}", lines + 2);
            expect_frame_error(&dir, false, &[line.as_str(), needle]);
        }
        // A good tail is read to the end without an error.
        std::fs::write(&path, format!("{good}2.0,0,0,0,0,0,0\n")).unwrap();
        let mut seq = super::RgbdSequence::open(&dir).unwrap();
        let mut n = 0;
        while let Some(f) = rotrack_source::FrameSource::next_frame(&mut seq, false) {
            f.unwrap();
            n += 1;
        }
        assert_eq!(n, 4);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Rows of times.txt after the last frame (beyond seqLength) go through the same checks.
    #[test]
    fn times_rows_after_the_last_frame_are_checked() {
        let dir = scratch("timestail");
        write_seq(&dir);
        let path = dir.join(TIMES_FILE);
        let good = std::fs::read_to_string(&path).unwrap();
        let n = good.lines().count();
        let last: f64 = good
            .lines()
            .last()
            .and_then(|l| l.split(',').nth(1))
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        for (tail, needle) in [
            // A duplicate of the last frame, out of order, a non-number, an empty time.
            (format!("{n},{}\n", last + 1.0), "expected frame 5"),
            (format!("5,{}\n", last - 0.5), "does not increase"),
            ("5,abc\n".to_string(), "not a number"),
            ("4294967296,\n".to_string(), "times.txt"),
            ("5\n".to_string(), "times.txt"),
        ] {
            std::fs::write(&path, format!("{good}{tail}")).unwrap();
            let line = format!("times.txt:{}", n + 1);
            expect_frame_error(&dir, false, &[line.as_str(), needle]);
        }
        // A good tail (more times than frames) is read without an error.
        std::fs::write(&path, format!("{good}5,{}\n", last + 1.0)).unwrap();
        let mut seq = super::RgbdSequence::open(&dir).unwrap();
        let mut frames = 0;
        while let Some(f) = rotrack_source::FrameSource::next_frame(&mut seq, false) {
            f.unwrap();
            frames += 1;
        }
        assert_eq!(frames, 4);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[cfg(test)]
mod distortion_tests {
    use crate::fixtures::{scratch, small_camera};
    use crate::{depth_path, RgbdSequence, RgbdWriter};
    use rotrack_camera::distortion::Distortion;
    use rotrack_camera::undistort::Undistorter;
    use rotrack_core::{ColorImage, DepthImage};
    use rotrack_mot::images::{load_color, load_depth};
    use rotrack_source::FrameSource;

    #[test]
    fn frames_are_undistorted_when_the_camera_states_a_distortion() {
        let dir = scratch("distorted");
        let mut cam = small_camera();
        cam.color.distortion = Distortion::PlumbBob {
            k1: 0.4,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        };
        cam.color.fx = 5.0;
        cam.color.fy = 5.0;
        let mut w = RgbdWriter::create(&dir, "D", 10.0, &cam).unwrap();
        let color = ColorImage::new(8, 6, (0..144).map(|i| (i * 7) as u8).collect()).unwrap();
        let depth = DepthImage {
            width: 8,
            height: 6,
            data: (0..48).map(|i| 500 + i * 3).collect(),
            scale_m: 0.001,
        };
        w.write_frame(1, 0.0, Some(&color), Some(&depth)).unwrap();
        w.finish().unwrap();
        let mut seq = RgbdSequence::open(&dir).unwrap();
        assert!(seq.undistorts());
        assert_eq!(seq.camera(), &cam);
        let f = seq.next_frame(true).unwrap().unwrap();
        let u = Undistorter::new(cam.intrinsics(), cam.color.distortion, 8, 6);
        let raw = load_color(&seq.image_path(1).unwrap()).unwrap();
        assert_eq!(raw, color);
        let want = u.color(&raw);
        assert_ne!(want, raw);
        assert_eq!(f.color.as_deref(), Some(&want));
        let raw_depth = load_depth(&depth_path(&dir, 1), 0.001).unwrap();
        assert_eq!(f.depth.as_deref(), Some(&u.depth(&raw_depth)));
        assert_eq!(f.intrinsics, Some(cam.intrinsics()));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
