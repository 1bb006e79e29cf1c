//! The streaming API: a tracker fed by a robot program, frame by frame, with no file paths.
//!
//! Build a [`LiveTracker`] from a config and a [`CameraSetup`]; push IMU samples with
//! [`LiveTracker::push_imu`] as the driver delivers them; push each frame with
//! [`LiveTracker::push_frame`] (colour, optional aligned depth, timestamp, and optionally the
//! frame's detections) and read the tracks with their 3D points from the [`LiveOutput`]. The
//! example `examples/live-loop` (`cargo run --release -p rotrack-live-loop -- --help`) replays a
//! recorded sequence at its real pace through this API.
//!
//! IMU samples are pushed as they arrive, at any rate and out of band of the frames
//! ([`ImuStream`]); each frame takes the samples since the previous one (in the IMU's clock: the
//! frame's time plus the camera setup's clock offset). Detections come from the config's detector,
//! or from the caller with each frame (detector kind `external`, or to bypass any detector). A
//! smoother that delays its output is refused (a live frame cannot be looked ahead of), and the
//! segmenter should run on its worker (`[segmenter] run = "async"`) so that no frame waits for it.

use std::sync::Arc;
use std::time::{Duration, Instant};

use rotrack_core::registry::BuildContext;
use rotrack_core::{
    ColorImage, DepthImage, Detection, Error, Frame, ImuExtrinsics, ImuSample, Intrinsics,
    LocateStats, Result, TrackOutput,
};
pub use rotrack_io::ImuStream;

use crate::config::PipelineConfig;
use crate::segment_stage::SegmentStats;
use crate::stats::{FrameStats, StageTimings};
use crate::step::Pipeline;

/// The camera of a live tracker: image size, colour intrinsics (needed for 3D points and IMU
/// motion) and how the IMU sits relative to the camera (needed to push IMU samples).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSetup {
    /// Image width in pixels (colour and aligned depth).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Colour intrinsics.
    pub intrinsics: Option<Intrinsics>,
    /// IMU-to-camera rotation and clock offset.
    pub imu_extrinsics: Option<ImuExtrinsics>,
}

impl CameraSetup {
    /// The setup a frame of a recorded sequence describes (for replays).
    pub fn of_frame(frame: &Frame) -> Self {
        CameraSetup {
            width: frame.width,
            height: frame.height,
            intrinsics: frame.intrinsics,
            imu_extrinsics: frame.imu_extrinsics,
        }
    }
}

/// One camera frame as a driver delivers it.
#[derive(Debug, Clone, Default)]
pub struct LiveFrame {
    /// Capture time in seconds (camera clock), increasing.
    pub timestamp: f64,
    /// The colour image (needed when the detector, motion or segmenter reads colour).
    pub color: Option<Arc<ColorImage>>,
    /// The depth image aligned to colour (needed for 3D points).
    pub depth: Option<Arc<DepthImage>>,
}

/// What the tracker returns for a frame.
#[derive(Debug, Clone)]
pub struct LiveOutput {
    /// The frame's index (1 for the first frame pushed).
    pub frame: u32,
    /// Its capture time.
    pub timestamp: f64,
    /// The tracks on this frame, with their 3D points when the config locates them.
    pub tracks: Vec<TrackOutput>,
    /// Wall time from `push_frame` to its return.
    pub latency: Duration,
    /// What the stages did on it.
    pub stats: FrameStats,
}

/// A tracker fed frame by frame.
pub struct LiveTracker {
    pipeline: Pipeline,
    camera: CameraSetup,
    imu: ImuStream,
    index: u32,
    last_t: Option<f64>,
    needs_color: bool,
    imu_lookahead_s: f64,
}

impl std::fmt::Debug for LiveTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTracker")
            .field("camera", &self.camera)
            .field("frames", &self.index)
            .finish()
    }
}

impl LiveTracker {
    /// Builds the config's components for live use at `frame_rate` fps. String fields may use
    /// `{config_dir}`; a config that names `{sequence_dir}` (a file of a recorded sequence) is
    /// refused by the component that reads it.
    pub fn new(cfg: &PipelineConfig, camera: CameraSetup, frame_rate: f64) -> Result<Self> {
        let mut ctx = BuildContext::new(cfg.source.clone())
            .with_var("config_dir", cfg.config_dir.display().to_string());
        ctx.frame_rate = Some(frame_rate);
        Self::with_context(cfg, &ctx, camera, frame_rate)
    }

    /// A config's text (TOML, with `base` resolved against the working directory) for live use.
    pub fn from_toml(
        text: &str,
        source: &str,
        camera: CameraSetup,
        frame_rate: f64,
    ) -> Result<Self> {
        Self::new(&PipelineConfig::from_str(text, source)?, camera, frame_rate)
    }

    /// Like [`new`](Self::new) in a build context of the caller's (for replays: the variables of a
    /// sequence folder).
    pub fn with_context(
        cfg: &PipelineConfig,
        ctx: &BuildContext,
        camera: CameraSetup,
        frame_rate: f64,
    ) -> Result<Self> {
        if !(frame_rate.is_finite() && frame_rate > 0.0) {
            return Err(Error::component(
                "live",
                format!("frame rate must be positive, got {frame_rate}"),
            ));
        }
        if camera.width == 0 || camera.height == 0 {
            return Err(Error::component(
                "live",
                format!("camera size {}x{} is empty", camera.width, camera.height),
            ));
        }
        let pipeline = Pipeline::build(cfg, ctx, frame_rate)?;
        // A live frame takes the samples that have arrived: with a look-ahead, those up to
        // that far past its time when they are already there.
        let mut imu = ImuStream::new();
        let imu_lookahead_s = pipeline.imu_lookahead_s();
        imu.set_lookahead(imu_lookahead_s);
        Ok(LiveTracker {
            imu_lookahead_s,
            needs_color: pipeline.needs_color(),
            pipeline,
            camera,
            imu,
            index: 0,
            last_t: None,
        })
    }

    /// How far past a frame's time (IMU clock) its IMU window reaches: a frame's samples are all
    /// there once one at or after `time + clock offset + this` has arrived.
    pub fn imu_lookahead_s(&self) -> f64 {
        self.imu_lookahead_s
    }

    /// Whether the config locates targets in 3D (then frames should carry aligned depth).
    pub fn locates(&self) -> bool {
        self.pipeline.locates()
    }

    /// Whether frames must carry a colour image.
    pub fn needs_color(&self) -> bool {
        self.needs_color
    }

    /// The camera setup frames are checked against.
    pub fn camera(&self) -> CameraSetup {
        self.camera
    }

    /// Replaces the camera setup before the first frame (e.g. once the first image shows the
    /// size); refused after a frame was pushed, or for an empty size.
    pub fn set_camera(&mut self, camera: CameraSetup) -> Result<()> {
        if self.index > 0 {
            return Err(Error::component(
                "live",
                "the camera setup cannot change after the first frame",
            ));
        }
        if camera.width == 0 || camera.height == 0 {
            return Err(Error::component(
                "live",
                format!("camera size {}x{} is empty", camera.width, camera.height),
            ));
        }
        self.camera = camera;
        Ok(())
    }

    /// Adds one IMU sample (IMU clock), checked: finite, later than the previous one.
    pub fn push_imu(&mut self, sample: ImuSample) -> Result<()> {
        if self.camera.imu_extrinsics.is_none() {
            return Err(Error::component(
                "live",
                "IMU samples need the camera setup's `imu_extrinsics` (rotation and clock offset)",
            ));
        }
        self.imu.push(sample)
    }

    /// Tracks one frame: with `detections` from the caller, or from the config's detector when
    /// `None`. Errors name the frame (a time that does not increase, an image of another size, a
    /// colour image missing where a stage reads colour).
    pub fn push_frame(
        &mut self,
        input: LiveFrame,
        detections: Option<Vec<Detection>>,
    ) -> Result<LiveOutput> {
        let start = Instant::now();
        let index = self.index + 1;
        let t = input.timestamp;
        if !t.is_finite() {
            return Err(Error::frame(index, format!("timestamp {t} is not finite")));
        }
        if let Some(prev) = self.last_t.filter(|&p| t <= p) {
            return Err(Error::frame(
                index,
                format!("timestamp {t} does not come after the previous frame's ({prev})"),
            ));
        }
        let (w, h) = (self.camera.width, self.camera.height);
        if let Some(c) = &input.color {
            if (c.width, c.height) != (w, h) {
                return Err(Error::frame(
                    index,
                    format!(
                        "colour image is {}x{} but the camera is {w}x{h}",
                        c.width, c.height
                    ),
                ));
            }
        } else if self.needs_color {
            return Err(Error::frame(
                index,
                "the config reads colour images (detector, motion or segmenter) but the frame has none",
            ));
        }
        if let Some(d) = &input.depth {
            if (d.width, d.height) != (w, h) {
                return Err(Error::frame(
                    index,
                    format!(
                        "depth image is {}x{} but the camera is {w}x{h}",
                        d.width, d.height
                    ),
                ));
            }
        }
        let imu = match self.camera.imu_extrinsics {
            Some(ext) => self.imu.window(t + ext.time_offset_s),
            None => Vec::new(),
        };
        let frame = Frame {
            index,
            timestamp: t,
            width: w,
            height: h,
            color: input.color,
            depth: input.depth,
            intrinsics: self.camera.intrinsics,
            imu_extrinsics: self.camera.imu_extrinsics,
            imu: Arc::from(imu),
        };
        let tracks = match detections {
            Some(d) => self.pipeline.step_with_detections(&frame, d)?,
            None => self.pipeline.step(&frame)?,
        };
        self.index = index;
        self.last_t = Some(t);
        Ok(LiveOutput {
            frame: index,
            timestamp: t,
            tracks,
            latency: start.elapsed(),
            stats: self.pipeline.last_stats(),
        })
    }

    /// Stage timings so far.
    pub fn timings(&self) -> StageTimings {
        self.pipeline.timings()
    }

    /// Totals of the 3D target point stages, when they are on.
    pub fn locate_stats(&self) -> Option<LocateStats> {
        self.pipeline.locate_stats()
    }

    /// Counts of the asynchronous segmentation, when the segmenter runs on its worker.
    pub fn segment_stats(&self) -> Option<SegmentStats> {
        self.pipeline.segment_stats()
    }

    /// Frames on which motion compensation fell back to the identity.
    pub fn motion_failures(&self) -> u64 {
        self.pipeline.motion_failures()
    }

    /// IMU samples dropped because no frame took them in time.
    pub fn imu_dropped(&self) -> u64 {
        self.imu.dropped()
    }
}
