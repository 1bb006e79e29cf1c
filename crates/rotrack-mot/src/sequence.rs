//! The plain MOTChallenge sequence folder (`seqinfo.ini`, optionally `img1/`) as a frame source.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Frame, Result};
use rotrack_source::{FrameSource, SeqInfo};

use crate::images::load_color;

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
        Some(Ok(Frame::image_only(
            index,
            (index - 1) as f64 / self.frame_rate,
            (self.info.im_width, self.info.im_height),
            color,
            self.imu_empty.clone(),
        )))
    }
}
