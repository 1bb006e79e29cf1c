//! Frame sources: what a pipeline pulls frames from.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Frame, Result};

use crate::images::load_color;
use crate::mot::SeqInfo;

/// A sequence that yields frames in order.
pub trait FrameSource: Send {
    /// The sequence's `seqinfo.ini`.
    fn info(&self) -> &SeqInfo;

    /// The sequence folder.
    fn dir(&self) -> &Path;

    /// The next frame (1-based indices, in order), `None` after the last. `load_color` asks for the
    /// colour image; sources without images return an error naming the missing file when asked.
    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>>;

    /// Every IMU sample of the sequence at once (IMU clock), for tools that need the whole stream
    /// (calibration); `None` when the source has no IMU or cannot give it up front.
    fn all_imu(&mut self) -> Result<Option<Vec<rotrack_core::ImuSample>>> {
        Ok(None)
    }

    /// Makes each frame's IMU window reach `seconds` past the frame's time
    /// ([`crate::ImuStream::set_lookahead`]); a source without an IMU ignores it. Called before
    /// the first frame, with what the motion compensator asks for
    /// ([`rotrack_core::MotionCompensator::imu_lookahead_s`]).
    fn set_imu_lookahead(&mut self, seconds: f64) {
        let _ = seconds;
    }
}

/// A plain MOTChallenge sequence folder: `seqinfo.ini` and optionally `img1/`.
#[derive(Debug)]
pub struct MotSequence {
    dir: PathBuf,
    info: SeqInfo,
    next: u32,
    frame_rate: f64,
    imu_empty: Arc<[rotrack_core::ImuSample]>,
}

impl MotSequence {
    /// Opens a sequence folder (reads `seqinfo.ini`).
    pub fn open(dir: &Path) -> Result<Self> {
        let info = SeqInfo::read(dir)?;
        Ok(MotSequence {
            dir: dir.to_path_buf(),
            frame_rate: info.frame_rate,
            info,
            next: 1,
            imu_empty: Arc::from(Vec::new()),
        })
    }

    /// The image file of a frame: `<dir>/<imDir>/<frame:06><imExt>`.
    pub fn image_path(&self, frame: u32) -> PathBuf {
        self.dir
            .join(&self.info.im_dir)
            .join(format!("{frame:06}{}", self.info.im_ext))
    }
}

impl FrameSource for MotSequence {
    fn info(&self) -> &SeqInfo {
        &self.info
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn next_frame(&mut self, want_color: bool) -> Option<Result<Frame>> {
        if self.next > self.info.seq_length {
            return None;
        }
        let index = self.next;
        self.next += 1;
        let color = if want_color {
            match load_color(&self.image_path(index)) {
                Ok(img) => {
                    if img.width != self.info.im_width || img.height != self.info.im_height {
                        return Some(Err(rotrack_core::Error::frame(
                            index,
                            format!(
                                "image is {}x{} but seqinfo.ini says {}x{}",
                                img.width, img.height, self.info.im_width, self.info.im_height
                            ),
                        )));
                    }
                    Some(Arc::new(img))
                }
                Err(e) => return Some(Err(e)),
            }
        } else {
            None
        };
        Some(Ok(Frame {
            index,
            timestamp: (index - 1) as f64 / self.frame_rate,
            width: self.info.im_width,
            height: self.info.im_height,
            color,
            depth: None,
            intrinsics: None,
            imu_extrinsics: None,
            imu: self.imu_empty.clone(),
        }))
    }
}

/// Opens a sequence folder or recording with the reader that fits it (default topic options).
pub fn open_sequence(path: &Path) -> Result<Box<dyn FrameSource>> {
    open_sequence_with(path, &crate::recording::SourceOptions::default())
}

/// Opens a sequence with the reader that fits the path:
/// - a `.mcap` or `.bag` file, or a ROS 2 bag folder: [`crate::recording::RecordingSource`] with
///   the topic options `o` (the `[source]` table of a config);
/// - a folder with a `camera.toml`: an RGB-D + IMU sequence ([`crate::rgbd::RgbdSequence`]);
/// - a EuRoC/ASL folder ([`crate::euroc::EurocSequence`]) or a TUM RGB-D folder
///   ([`crate::tum::TumSequence`]);
/// - any other folder: a plain MOTChallenge sequence ([`MotSequence`]).
pub fn open_sequence_with(
    path: &Path,
    o: &crate::recording::SourceOptions,
) -> Result<Box<dyn FrameSource>> {
    if let Some(file) = crate::recording::recording_file(path) {
        return Ok(Box::new(crate::recording::open_recording(&file, o)?));
    }
    if path.is_file() {
        return Err(rotrack_core::Error::parse(
            path,
            0,
            "not a sequence: expected a folder (MOTChallenge, RGB-D + IMU, EuRoC, TUM) or a .mcap / .bag recording",
        ));
    }
    if crate::rgbd::is_rgbd_sequence(path) {
        return Ok(Box::new(crate::rgbd::RgbdSequence::open(path)?));
    }
    if crate::euroc::is_euroc_folder(path) {
        return Ok(Box::new(crate::euroc::EurocSequence::open(path)?));
    }
    if crate::tum::is_tum_folder(path) {
        return Ok(Box::new(crate::tum::TumSequence::open(path)?));
    }
    if !path.join("seqinfo.ini").is_file() && path.is_dir() {
        return Err(rotrack_core::Error::parse(
            path.join("seqinfo.ini"),
            0,
            "not a sequence folder: no seqinfo.ini (MOTChallenge), camera.toml (RGB-D + IMU), \
             mav0/cam0/data.csv (EuRoC) or rgb.txt + depth.txt (TUM RGB-D)",
        ));
    }
    Ok(Box::new(MotSequence::open(path)?))
}
