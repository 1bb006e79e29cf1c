//! The role traits: one trait per pipeline role, each implemented by plugin crates.
//!
//! The tracker (in `rotrack-track`) owns the Kalman filter and the track lifecycle; the roles here
//! only produce detections, warps, matches, occlusion verdicts and masks.

use crate::error::Result;
use crate::geometry::BBox;
use crate::image::Mask;
use crate::types::{Detection, Frame};
use crate::warp::Warp;

/// Produces detections for a frame.
pub trait Detector: Send {
    /// Detects objects on `frame`. An empty vector is a valid answer.
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>>;

    /// Whether the detector reads `frame.color` (the pipeline loads images only when someone needs them).
    fn needs_color(&self) -> bool;
}

/// What a motion compensator sees on each frame.
#[derive(Debug, Clone, Copy)]
pub struct MotionInput<'a> {
    /// The current frame (image, timestamps, intrinsics, IMU samples since the previous frame).
    pub frame: &'a Frame,
    /// The detections of this frame, for masking moving objects out of image-based estimates.
    pub detections: &'a [Detection],
}

/// Estimates the image motion caused by the camera between the previous frame and this one.
pub trait MotionCompensator: Send {
    /// The warp taking pixels of the previous frame to the current frame (identity on the first
    /// frame or when unknown; a fallback to identity after a failure is counted in [`Self::failures`]).
    fn estimate(&mut self, input: &MotionInput<'_>) -> Result<Warp>;

    /// Whether the compensator reads `frame.color`.
    fn needs_color(&self) -> bool;

    /// How many frames fell back to the identity because estimation failed.
    fn failures(&self) -> u64;
}

/// Smooths a stream of vector samples (e.g. the per-frame `(θz, tx, ty)` of RMC).
pub trait Smoother: Send {
    /// Pushes one sample and returns the smoothed value, one entry per channel.
    fn smooth(&mut self, sample: &[f64]) -> Vec<f64>;

    /// Forgets the history.
    fn reset(&mut self);

    /// How many samples the output lags the input (0 for causal filters).
    fn delay(&self) -> usize;
}

/// State of a track in the lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrackState {
    /// Matched recently (confirmed or tentative).
    Tracked,
    /// Not matched on the last frames, kept for re-identification by motion.
    Lost,
    /// Dropped.
    Removed,
}

/// What an associator knows about a track: its predicted (and motion-compensated) box and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackView {
    /// The track id.
    pub id: u64,
    /// The predicted box on the current frame.
    pub bbox: BBox,
    /// Lifecycle state.
    pub state: TrackState,
    /// Whether the track has been confirmed (ByteTrack's `is_activated`).
    pub confirmed: bool,
}

/// Which association stage produced a match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssociationStage {
    /// Confirmed and lost tracks against high-score detections.
    First,
    /// Remaining tracked tracks against low-score detections.
    Second,
    /// Unconfirmed tracks against the remaining high-score detections.
    Unconfirmed,
}

/// One track-detection pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Match {
    /// Index into the track views.
    pub track: usize,
    /// Index into the detections.
    pub detection: usize,
    /// The stage that matched them.
    pub stage: AssociationStage,
}

/// The outcome of association on one frame.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Assignment {
    /// Matches in stage order (first, second, unconfirmed), each stage in track order.
    pub matches: Vec<Match>,
    /// Indices of tracks that no stage matched, in track order.
    pub unmatched_tracks: Vec<usize>,
    /// Indices of detections that may start new tracks, in detection order.
    pub unmatched_detections: Vec<usize>,
}

/// Associates predicted tracks with detections.
pub trait Associator: Send {
    /// Matches `tracks` (tracked tracks first, then lost ones, in lifecycle order) with `detections`.
    fn associate(&mut self, tracks: &[TrackView], detections: &[Detection]) -> Assignment;
}

/// The depth readings an occlusion detector judges for one track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthProbe {
    /// The track.
    pub track_id: u64,
    /// Depth of the tracking point on the previous frame, metres (`None` when unknown).
    pub previous_m: Option<f64>,
    /// Depth at the tracking point on this frame, metres (`None` when the camera has no depth there).
    pub current_m: Option<f64>,
}

/// The occlusion detector's judgement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OcclusionVerdict {
    /// The depth is consistent; no occlusion.
    Clear,
    /// The depth changed by more than the threshold (signed change in metres).
    DepthJump(f64),
    /// The point has no depth.
    NoDepth,
}

impl OcclusionVerdict {
    /// Whether this verdict should trigger segmentation.
    pub fn is_triggered(&self) -> bool {
        !matches!(self, OcclusionVerdict::Clear)
    }
}

/// Decides from depth readings whether a tracking point is occluded.
pub trait OcclusionDetector: Send {
    /// Judges one probe.
    fn check(&mut self, probe: &DepthProbe) -> OcclusionVerdict;
}

/// A segmentation prompt: a box and/or points, in pixels of the frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Prompt {
    /// The box prompt.
    pub bbox: Option<BBox>,
    /// Points on the target.
    pub foreground: Vec<(f64, f64)>,
    /// Points on the background (e.g. the occluder).
    pub background: Vec<(f64, f64)>,
}

/// A promptable segmenter: one mask per prompt, in image coordinates.
pub trait Segmenter: Send {
    /// Segments `frame` once per prompt. Implementations cache per-frame work (an image embedding)
    /// so that several prompts on one frame cost one encoder run.
    fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> Result<Vec<Mask>>;

    /// Whether the segmenter reads `frame.color`.
    fn needs_color(&self) -> bool;
}
