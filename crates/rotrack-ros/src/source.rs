//! [`RecordingSource`]: frames assembled from a recording's image, depth, IMU, camera-info and
//! transform topics.
//!
//! Opening reads the recording once (the *index* pass): every header stamp of the image topics
//! (images themselves are not decoded), every IMU sample, the camera infos and `/tf_static`. It
//! checks what a tracker run depends on — stamps that increase on each topic, camera infos that
//! match the images, IMU and camera time spans that overlap, transforms that are rotations — so a
//! bad recording fails before the first frame, naming the file, topic and message index. Frames
//! are then decoded by a thread of their own while the tracker runs (the *frame* pass), in the
//! order of the colour stamps, each paired with the depth image of nearest stamp.
//!
//! Times: frame and IMU times are seconds from the first colour frame's stamp, computed from
//! integer nanoseconds (`(stamp - first) / 1e9`), so they do not lose precision to the epoch and
//! a recording written from a folder sequence reads back the same times.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;

use rotrack_core::{Error, Frame, ImuSample, Result};
use rotrack_source::imu_stream::ImuStream;
use rotrack_source::{FrameSource, SeqInfo};

use crate::container::Container;
use crate::decode::{decode_frames, Decoded};
use crate::index::{index_recording, median_interval, ns_to_s, RecordingIndex};
use crate::topics::SourceOptions;

/// The most decoded frames the decoding thread runs ahead of the tracker.
const AHEAD: usize = 4;

/// A recording read as a sequence of frames: an index pass when opened, then frames decoded on a
/// thread of their own (see the module docs).
pub struct RecordingSource {
    container: Arc<dyn Container>,
    index: Arc<RecordingIndex>,
    info: SeqInfo,
    dir: PathBuf,
    rx: Option<Receiver<Result<Decoded>>>,
    next: usize,
    imu_fed: usize,
    imu: ImuStream,
    failed: bool,
}

impl std::fmt::Debug for RecordingSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingSource")
            .field("path", &self.index.path)
            .field("frames", &self.index.frames.len())
            .finish()
    }
}

impl RecordingSource {
    /// Opens a recording container with the given topic options (reads the index).
    pub fn new(container: Arc<dyn Container>, o: &SourceOptions) -> Result<Self> {
        let index = index_recording(container.as_ref(), o)?;
        let path = index.path.clone();
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "recording".into());
        let frame_rate = median_interval(
            &index
                .frames
                .iter()
                .map(|f| (0, f.stamp_ns))
                .collect::<Vec<_>>(),
        )
        .filter(|&d| d > 0)
        .map_or(30.0, |d| 1e9 / d as f64);
        let info = SeqInfo {
            name: name.clone(),
            im_dir: String::new(),
            frame_rate,
            seq_length: index.frames.len() as u32,
            im_width: index.color_size.0,
            im_height: index.color_size.1,
            im_ext: String::new(),
        };
        // The companion folder `<stem>/` beside the file holds det/ and gt/ when there are any.
        let dir = path.with_file_name(&name);
        Ok(RecordingSource {
            container,
            index: Arc::new(index),
            info,
            dir,
            rx: None,
            next: 0,
            imu_fed: 0,
            imu: ImuStream::new(),
            failed: false,
        })
    }

    /// What the index pass found.
    pub fn index(&self) -> &RecordingIndex {
        &self.index
    }

    fn start(&mut self, want_color: bool) {
        let (tx, rx) = sync_channel(AHEAD);
        let container = self.container.clone();
        let index = self.index.clone();
        std::thread::Builder::new()
            .name("rotrack-recording".into())
            .spawn(move || {
                let r = decode_frames(container.as_ref(), &index, want_color, &mut |d| {
                    tx.send(Ok(d)).is_ok()
                });
                if let Err(e) = r {
                    let _ = tx.send(Err(e));
                }
            })
            .map(|_| ())
            .unwrap_or_else(|e| tracing::error!("cannot start the recording decoder: {e}"));
        self.rx = Some(rx);
    }

    fn assemble(&mut self, d: Decoded) -> Result<Frame> {
        let plan = self.index.frames[d.frame];
        let index = d.frame as u32 + 1;
        let timestamp = ns_to_s(plan.stamp_ns - self.index.t0_ns);
        let mut imu: Arc<[ImuSample]> = Arc::from(Vec::new());
        if let Some(ext) = self.index.imu_extrinsics {
            let tau = timestamp + ext.time_offset_s;
            while self.imu.wants_more(tau) && self.imu_fed < self.index.imu.len() {
                self.imu.push(self.index.imu[self.imu_fed])?;
                self.imu_fed += 1;
            }
            imu = Arc::from(self.imu.window(tau));
        }
        Ok(Frame {
            index,
            timestamp,
            width: self.index.color_size.0,
            height: self.index.color_size.1,
            color: d.color.map(Arc::new),
            depth: d.depth,
            intrinsics: self.index.intrinsics,
            imu_extrinsics: self.index.imu_extrinsics,
            imu,
        })
    }
}

impl FrameSource for RecordingSource {
    fn time_origin_ns(&self) -> Option<i64> {
        Some(self.index.t0_ns)
    }

    fn info(&self) -> &SeqInfo {
        &self.info
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn all_imu(&mut self) -> Result<Option<Vec<ImuSample>>> {
        Ok((!self.index.imu.is_empty()).then(|| self.index.imu.clone()))
    }

    fn set_imu_lookahead(&mut self, seconds: f64) {
        self.imu.set_lookahead(seconds);
    }

    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>> {
        if self.failed || self.next >= self.index.frames.len() {
            return None;
        }
        let needs_thread = load_color || self.index.selection.depth.is_some();
        let d = if needs_thread {
            if self.rx.is_none() {
                self.start(load_color);
            }
            match self.rx.as_ref().map(|rx| rx.recv()) {
                Some(Ok(Ok(d))) => d,
                Some(Ok(Err(e))) => {
                    self.failed = true;
                    return Some(Err(e));
                }
                _ => {
                    self.failed = true;
                    return Some(Err(Error::recording(
                        &self.index.path,
                        "",
                        None,
                        format!("the decoder stopped before frame {}", self.next + 1),
                    )));
                }
            }
        } else {
            Decoded {
                frame: self.next,
                color: None,
                depth: None,
            }
        };
        self.next += 1;
        let r = self.assemble(d);
        if r.is_err() {
            self.failed = true;
        }
        Some(r)
    }
}

#[cfg(test)]
mod tests;
