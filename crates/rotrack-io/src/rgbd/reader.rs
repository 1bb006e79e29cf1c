//! [`RgbdSequence`]: the streaming frame source that assembles each frame from `times.txt`, `imu.csv`,
//! the depth PNG and the colour image.

use std::path::Path;
use std::sync::Arc;

use rotrack_core::{Error, Frame, Result};

use super::camera::CameraFile;
use super::streams::{ImuWindows, TimesReader};
use super::{depth_path, CAMERA_FILE, DEPTH_DIR, IMU_FILE, TIMES_FILE};
use crate::images::load_depth;
use crate::mot::SeqInfo;
use crate::source::{FrameSource, MotSequence};

/// A streaming reader of an RGB-D + IMU sequence folder; see the [module docs](crate::rgbd).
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
            Some(TimesReader::open(&times_path)?)
        } else {
            None
        };
        let imu_path = dir.join(IMU_FILE);
        let imu = if imu_path.is_file() {
            Some(ImuWindows::open(&imu_path)?)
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

    fn all_imu(&mut self) -> Result<Option<Vec<rotrack_core::ImuSample>>> {
        let path = self.inner.dir().join(IMU_FILE);
        if self.imu.is_none() {
            return Ok(None);
        }
        super::read_imu(&path).map(Some)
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

    use crate::images::save_depth;
    use crate::rgbd::fixtures::{expect_frame_error, scratch, write_seq};
    use crate::rgbd::{depth_path, TIMES_FILE};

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
}
