//! Frames, detections, IMU samples, intrinsics and track outputs.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::geometry::BBox;
use crate::image::{ColorImage, DepthImage};

/// One detected object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// The box in pixels of the current frame.
    pub bbox: BBox,
    /// Confidence in 0..1.
    pub score: f64,
    /// Class index of the detector's label set (COCO for YOLOX; 0 for files without classes).
    pub class_id: u32,
}

impl Detection {
    /// A detection of class 0.
    pub fn new(bbox: BBox, score: f64) -> Self {
        Detection {
            bbox,
            score,
            class_id: 0,
        }
    }
}

/// Pinhole intrinsics of the colour camera (the depth image is aligned to it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length in pixels along x.
    pub fx: f64,
    /// Focal length in pixels along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

impl Intrinsics {
    /// Back-projects pixel `(u, v)` at depth `z` metres to camera-frame XYZ (x right, y down, z forward).
    #[inline]
    pub fn deproject(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        [(u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z]
    }

    /// Projects a camera-frame point to pixels; `None` behind the camera.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        (p[2] > 0.0).then(|| {
            (
                self.fx * p[0] / p[2] + self.cx,
                self.fy * p[1] / p[2] + self.cy,
            )
        })
    }
}

/// One IMU sample in the IMU's own frame and clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// Time in seconds (IMU clock).
    pub t: f64,
    /// Angular rate in rad/s.
    pub gyro: [f64; 3],
    /// Specific force in m/s².
    pub accel: [f64; 3],
}

/// How the IMU relates to the colour camera: rotation, clock offset and gyro scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuExtrinsics {
    /// Rotation taking vectors in the IMU frame to the camera frame (`v_cam = R v_imu`), row-major.
    pub imu_to_camera: [[f64; 3]; 3],
    /// Clock offset in seconds: the IMU time of an event stamped `t` by the camera is `t + offset`.
    pub time_offset_s: f64,
    /// Gyro scale per camera axis (`ω_cam = diag(s) R ω_imu`; `rotrack calibrate`), default 1.
    #[serde(default = "unit_scale")]
    pub gyro_scale: [f64; 3],
}

/// The largest camera-to-IMU clock offset a config or `camera.toml` may state (`time_offset_s`),
/// seconds: real offsets are milliseconds (a RealSense's is about 5 ms), and an offset of seconds
/// or more moves every frame's IMU window out of the recording (each frame then warns and takes the
/// identity warp, so the motion compensation is silently off).
pub const MAX_TIME_OFFSET_S: f64 = 10.0;

/// Checks a clock offset `value` given under `key` (e.g. `[imu] time_offset_s`): finite and within
/// ±[`MAX_TIME_OFFSET_S`]; the error names the key and the range.
pub fn check_time_offset(key: &str, value: f64) -> std::result::Result<(), String> {
    if value.is_finite() && value.abs() <= MAX_TIME_OFFSET_S {
        Ok(())
    } else {
        Err(format!(
            "{key} = {value} is out of range: must be within [-{MAX_TIME_OFFSET_S}, \
             {MAX_TIME_OFFSET_S}] seconds"
        ))
    }
}

/// `[1, 1, 1]`: a gyro without scale error.
pub const fn unit_scale() -> [f64; 3] {
    [1.0; 3]
}

impl Default for ImuExtrinsics {
    fn default() -> Self {
        ImuExtrinsics {
            imu_to_camera: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            time_offset_s: 0.0,
            gyro_scale: unit_scale(),
        }
    }
}

/// One frame of a sequence and everything known about it.
///
/// Only `index` and the size are always there; images, depth, intrinsics and IMU samples are present
/// when the sequence has them and a component asked for them.
#[derive(Debug, Clone, Default)]
pub struct Frame {
    /// 1-based frame index.
    pub index: u32,
    /// Capture time in seconds (camera clock); `(index - 1) / frame_rate` when the sequence has no times.
    pub timestamp: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The colour image, when loaded.
    pub color: Option<Arc<ColorImage>>,
    /// The aligned depth image, when the sequence has one.
    pub depth: Option<Arc<DepthImage>>,
    /// Colour intrinsics, when known.
    pub intrinsics: Option<Intrinsics>,
    /// How the IMU sits relative to the colour camera, when the sequence has an IMU.
    pub imu_extrinsics: Option<ImuExtrinsics>,
    /// IMU samples covering the interval from the previous frame to this one (IMU clock), with one
    /// sample at or before the previous frame's time and one at or after this frame's when available.
    pub imu: Arc<[ImuSample]>,
}

impl Frame {
    /// A frame of a source with images only: no depth, intrinsics or IMU placement, and `imu` as
    /// its (empty) IMU window. Folders of images, videos and plain MOTChallenge folders.
    pub fn image_only(
        index: u32,
        timestamp: f64,
        (width, height): (u32, u32),
        color: Option<Arc<ColorImage>>,
        imu: Arc<[ImuSample]>,
    ) -> Frame {
        Frame {
            index,
            timestamp,
            width,
            height,
            color,
            depth: None,
            intrinsics: None,
            imu_extrinsics: None,
            imu,
        }
    }
}

/// Where a track's 3D tracking point came from on a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PointSource {
    /// The box centre.
    Center,
    /// A pixel at the offset from the box centre kept from an earlier segmentation.
    KeptOffset,
    /// A pixel chosen on this frame from a new segmentation mask.
    NewMask,
    /// The target is hidden (its point is behind an occluder and no visible part was found, or a
    /// reading behind the target's depth awaits confirmation): the target's last depth, held along
    /// the anchor's ray of the current box.
    Held,
    /// No valid depth could be found.
    NoDepth,
    /// A pixel of the box at the target's depth, chosen without a mask while the target's mask is
    /// being computed (asynchronous segmentation with `[locate] interim = "depth"`).
    DepthLayer,
    /// The target is hidden and its point is carried by a motion model: the last 3D point moved
    /// with the box's image motion and the camera's rotation, its depth at constant velocity, an
    /// uncertainty growing with the hidden time (`[locate] hidden = "predict"`).
    Predicted,
}

impl PointSource {
    /// Every source, in the order reports list them.
    pub const ALL: [PointSource; 7] = [
        PointSource::Center,
        PointSource::KeptOffset,
        PointSource::NewMask,
        PointSource::Held,
        PointSource::Predicted,
        PointSource::DepthLayer,
        PointSource::NoDepth,
    ];

    /// The name files and reports use (`center`, `kept-offset`, `new-mask`, `depth-layer`, `held`,
    /// `predicted`, `no-depth`), the serde name.
    pub fn name(self) -> &'static str {
        match self {
            PointSource::Center => "center",
            PointSource::KeptOffset => "kept-offset",
            PointSource::NewMask => "new-mask",
            PointSource::DepthLayer => "depth-layer",
            PointSource::Held => "held",
            PointSource::Predicted => "predicted",
            PointSource::NoDepth => "no-depth",
        }
    }

    /// The words pictures and legends use (`centre`, `kept offset`, `new mask`, ...).
    pub fn label(self) -> &'static str {
        match self {
            PointSource::Center => "centre",
            PointSource::KeptOffset => "kept offset",
            PointSource::NewMask => "new mask",
            PointSource::DepthLayer => "depth layer",
            PointSource::Held => "held",
            PointSource::Predicted => "predicted",
            PointSource::NoDepth => "no depth",
        }
    }

    /// The source a [`name`](Self::name) names.
    pub fn from_name(name: &str) -> Option<PointSource> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// A track's 3D point on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetPoint {
    /// The tracking pixel `(u, v)`.
    pub pixel: (f64, f64),
    /// Depth in metres (0 when none).
    pub depth_m: f64,
    /// Camera-frame XYZ in metres (x right, y down, z forward).
    pub xyz: [f64; 3],
    /// Which state produced it.
    pub source: PointSource,
    /// The point's depth uncertainty, 1σ in metres (0 when not known, e.g. a points file written
    /// before it was kept): for a reading, the depth noise at its depth (the occlusion detector's
    /// σ(z)); for a `held` or `predicted` point, that σ of the last trusted depth plus a drift
    /// that grows with the frames since it was trusted (`[locate] max_drift_m` reached at
    /// `max_hold` frames); 0 for `no-depth`.
    #[serde(default)]
    pub sigma_m: f64,
}

/// One track reported on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackOutput {
    /// 1-based frame index.
    pub frame: u32,
    /// Track id (1-based, unique within a run).
    pub id: u64,
    /// The Kalman state box.
    pub bbox: BBox,
    /// Score of the last matched detection.
    pub score: f64,
    /// Class of the last matched detection.
    #[serde(default)]
    pub class_id: u32,
    /// Index, in this frame's detection list, of the detection the track was matched to (or
    /// started from) on this frame; `None` when it was not matched on this frame.
    #[serde(default)]
    pub det_index: Option<u32>,
    /// The 3D tracking point, when the pipeline locates targets.
    pub point: Option<TargetPoint>,
}

/// What the target-point stages did on one frame (or, summed, on a run).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LocateStats {
    /// Frames located.
    pub frames: usize,
    /// Track points located.
    pub points: usize,
    /// Occlusion triggers.
    pub triggers: usize,
    /// Calls to the segmenter (at most one per frame).
    pub segmenter_calls: usize,
    /// Prompts segmented.
    pub prompts: usize,
    /// Points taken from a new mask.
    pub new_mask: usize,
    /// Points that returned from a kept offset to the centre.
    pub returned_to_centre: usize,
    /// Masks with no pixel consistent with the target (it was held, or after `max_failures` the
    /// centre reading was taken).
    pub segment_failures: usize,
    /// Points held at the hidden target's last depth.
    pub held: usize,
    /// Points of hidden targets carried by the depth-velocity prediction (`[locate] predict`).
    pub predicted: usize,
    /// Trusted depths dropped because the track's box ruled them out (the size prior) or jumped
    /// to another detection between frames.
    pub size_resets: usize,
    /// Points found again inside a remembered mask, without segmenting.
    pub reacquired: usize,
    /// Triggers not segmented because too little of the box read the target's depth.
    pub hidden: usize,
    /// Points without any depth.
    pub no_depth: usize,
    /// Segmentations that failed on the segmenter's side (an error, or a panic on the
    /// asynchronous worker); the target was held as for a mask that disagrees.
    pub segment_errors: usize,
}

impl LocateStats {
    /// Adds another frame's stats.
    pub fn add(&mut self, other: &LocateStats) {
        self.frames += other.frames;
        self.points += other.points;
        self.triggers += other.triggers;
        self.segmenter_calls += other.segmenter_calls;
        self.prompts += other.prompts;
        self.new_mask += other.new_mask;
        self.returned_to_centre += other.returned_to_centre;
        self.segment_failures += other.segment_failures;
        self.held += other.held;
        self.predicted += other.predicted;
        self.size_resets += other.size_resets;
        self.reacquired += other.reacquired;
        self.hidden += other.hidden;
        self.no_depth += other.no_depth;
        self.segment_errors += other.segment_errors;
    }
}
