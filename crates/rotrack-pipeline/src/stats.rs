//! What the stages did: wall time per stage over a run, and per frame.

use std::time::Duration;

/// Accumulated wall time per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    /// Frames processed.
    pub frames: u64,
    /// Detector.
    pub detect: Duration,
    /// Motion compensation (estimation only).
    pub motion: Duration,
    /// Tracker: prediction, warp, association and lifecycle update.
    pub track: Duration,
    /// 3D target points: depth sampling, occlusion checks and segmentation.
    pub locate: Duration,
}

impl StageTimings {
    /// Milliseconds per frame of a stage total.
    pub fn ms_per_frame(&self, d: Duration) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            d.as_secs_f64() * 1e3 / self.frames as f64
        }
    }
}

/// What happened on one frame, for per-frame reports and plots (and the ablation's resume
/// manifests, hence serialisable).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameStats {
    /// 1-based frame index.
    pub frame: u32,
    /// Detector time, ms.
    pub detect_ms: f64,
    /// Motion compensation time, ms.
    pub motion_ms: f64,
    /// Tracker time (prediction, warp, association, lifecycle), ms.
    pub track_ms: f64,
    /// 3D target points (depth, occlusion checks, segmentation), ms.
    pub locate_ms: f64,
    /// Whether the segmenter was asked on this frame (it ran in the step, or the requests went to
    /// its worker).
    pub segmented: bool,
    /// Masks of earlier frames applied on this frame (asynchronous segmentation).
    pub masks_applied: usize,
    /// Number of detections.
    pub detections: usize,
    /// Mean distance in pixels between the predicted (and motion-compensated) centre of each track
    /// matched in the first association stage and its detection's centre; `None` without such matches.
    pub prediction_error_px: Option<f64>,
}
