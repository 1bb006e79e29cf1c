//! The role traits: one trait per pipeline role, each implemented by plugin crates.
//!
//! The tracker (in `rotrack-track`) owns the Kalman filter and the track lifecycle; the roles here
//! only produce detections, warps, matches, occlusion verdicts and masks.

use crate::depth::DepthNoise;
use crate::error::Result;
use crate::geometry::BBox;
use crate::image::{DepthImage, Mask};
use crate::types::{Detection, Frame, Intrinsics, LocateStats, TrackOutput};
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

    /// How far past each frame's time (IMU clock) the compensator wants the frame's IMU samples
    /// to reach, seconds: a compensator that may move its integration interval later (an online
    /// time-offset estimate) asks for it, and the frame sources cut their windows that much later.
    /// 0 (the default) keeps the windows at the frame times.
    fn imu_lookahead_s(&self) -> f64 {
        0.0
    }

    /// A line on what the compensator did over the run (printed at the end of `rotrack run`), for
    /// kinds with more to say than [`Self::failures`]; `None` (the default) for the others.
    fn summary(&self) -> Option<String> {
        None
    }
}

/// Smooths a stream of vector samples (e.g. the per-frame `(θz, tx, ty)` of RMC).
pub trait Smoother: Send {
    /// Pushes one sample and returns the smoothed value, one entry per channel.
    fn smooth(&mut self, sample: &[f64]) -> Vec<f64>;

    /// Forgets the history.
    fn reset(&mut self);

    /// How many samples the output lags the input (0 for causal filters).
    fn delay(&self) -> usize;

    /// At the end of a stream, the smoothed values still owed for the last `delay()` samples (or
    /// fewer when fewer were pushed), oldest first; empty for a causal filter.
    fn flush(&mut self) -> Vec<Vec<f64>>;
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
    /// The target's depth, metres: what the point's depth was while it was last trusted (the
    /// target-point stage keeps it as an exponential average of the trusted readings, so it is not
    /// simply the previous frame's reading); `None` for a new track or one that never had depth.
    pub target_m: Option<f64>,
    /// Depth at the tracking point on this frame, metres (`None` when the camera has no depth there).
    pub current_m: Option<f64>,
    /// How many depth readings `current_m` is the median of (1 for a single pixel; 0 when there
    /// is none): the noise of the reading falls with it (see [`DepthNoise::median_sigma`]).
    pub samples: usize,
    /// The locator does not locate this track (`[locate] targets` names others): the pipeline
    /// does not ask the occlusion detector, and the track gets no point.
    pub skip: bool,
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

/// Decides from depth readings whether a tracking point is occluded: the trigger of segmentation.
///
/// It also states the camera's depth-noise model, which every later stage that compares depths
/// (the target-point stage's agreement tolerances) takes from it, so that σ(z) is configured once.
pub trait OcclusionDetector: Send {
    /// Judges one probe.
    fn check(&mut self, probe: &DepthProbe) -> OcclusionVerdict;

    /// The depth-noise model this detector judges with.
    fn noise(&self) -> DepthNoise;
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

/// What the target-point stages see on one frame: the frame with its depth image and intrinsics
/// (checked to be there and of the frame's size) and the depth-noise model of the occlusion
/// detector.
#[derive(Debug, Clone, Copy)]
pub struct PointContext<'a> {
    /// The frame.
    pub frame: &'a Frame,
    /// Its aligned depth image.
    pub depth: &'a DepthImage,
    /// Its colour intrinsics.
    pub intrinsics: Intrinsics,
    /// The depth-noise model (the occlusion detector's, or the D435 default without one).
    pub noise: DepthNoise,
}

impl<'a> PointContext<'a> {
    /// The context of `frame`: an error naming the frame when it has no depth image, no
    /// intrinsics, or a depth image of another size.
    pub fn of(frame: &'a Frame, noise: DepthNoise) -> Result<Self> {
        let depth = frame.depth.as_deref().ok_or_else(|| {
            crate::error::Error::frame(
                frame.index,
                "locating 3D target points needs a depth image; the frame has none",
            )
        })?;
        let intrinsics = frame.intrinsics.ok_or_else(|| {
            crate::error::Error::frame(
                frame.index,
                "locating 3D target points needs camera intrinsics; the frame has none",
            )
        })?;
        if depth.width != frame.width || depth.height != frame.height {
            return Err(crate::error::Error::frame(
                frame.index,
                format!(
                    "depth image is {}x{} but the frame is {}x{}",
                    depth.width, depth.height, frame.width, frame.height
                ),
            ));
        }
        Ok(PointContext {
            frame,
            depth,
            intrinsics,
            noise,
        })
    }
}

/// One track to segment on this frame: its index in the frame's tracks and its prompt.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentRequest {
    /// Index into the frame's tracks.
    pub track: usize,
    /// The prompt (the track's box, and points on the occluder).
    pub prompt: Prompt,
    /// The tracking point's depth reading that triggered the request, metres.
    pub reading_m: Option<f64>,
}

/// The occlusion-resistant 3D target point of each track (the `[locate]` table): a state machine
/// per track, driven by the pipeline through three stages per frame, with the occlusion decision and
/// the segmentation between them:
///
/// 1. [`probe`](Self::probe): reads the depth at each track's tracking point (one probe per track,
///    in track order);
/// 2. (the [`OcclusionDetector`] judges each probe);
/// 3. [`request`](Self::request): sets the point of every track whose verdict needs no mask (clear,
///    held, found again in a remembered mask, ...) and returns a [`SegmentRequest`] for each track
///    to segment (only when `can_segment`);
/// 4. (the [`Segmenter`] runs once over all requests of the frame, one mask per request);
/// 5. [`resolve`](Self::resolve): sets the points of the requested tracks from their masks.
pub trait PointLocator: Send {
    /// Stage 1: the depth at each track's tracking point, one probe per track.
    fn probe(&mut self, ctx: &PointContext<'_>, tracks: &[TrackOutput]) -> Result<Vec<DepthProbe>>;

    /// Stage 3: given one verdict per track, fills the points that need no mask and returns the
    /// tracks to segment (none when `can_segment` is false).
    fn request(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        verdicts: &[OcclusionVerdict],
        can_segment: bool,
    ) -> Result<Vec<SegmentRequest>>;

    /// Stage 5: the points of the requested tracks from their masks (one mask per request, of the
    /// frame's size).
    fn resolve(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        requests: &[SegmentRequest],
        masks: &[Mask],
    ) -> Result<()>;

    /// Asynchronous segmentation, on the frame of the requests: the requested tracks' masks will
    /// come on a later frame, so their points are set now without one (the target held at its
    /// depth), and no new request is made for them until [`resolve_late`](Self::resolve_late)
    /// delivers theirs.
    fn defer(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        requests: &[SegmentRequest],
    ) -> Result<()> {
        let _ = (tracks, requests);
        Err(crate::error::Error::frame(
            ctx.frame.index,
            "this locator does not support asynchronous segmentation (use `run = \"sync\"`)",
        ))
    }

    /// Asynchronous segmentation, on a later frame: masks computed on the frames of their
    /// requests, applied to the tracks of this frame (carried forward with the box motion). A mask
    /// whose track is no longer among `tracks` is dropped.
    fn resolve_late(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        late: &[LateMask],
    ) -> Result<()> {
        let _ = (tracks, late);
        Err(crate::error::Error::frame(
            ctx.frame.index,
            "this locator does not support asynchronous segmentation (use `run = \"sync\"`)",
        ))
    }

    /// Stats summed over every frame so far.
    fn totals(&self) -> LocateStats;
}

/// How an asynchronous segmentation request ended.
#[derive(Debug, Clone, PartialEq)]
pub enum SegmentOutcome {
    /// The mask, of the request frame's size.
    Mask(Mask),
    /// The segmenter failed (an error, or a panic on its worker): the message.
    Failed(String),
    /// Never segmented: superseded by a newer request for the same track, or dropped from a full
    /// queue.
    Dropped,
}

/// A mask computed on an earlier frame (asynchronous segmentation), with what the locator needs to
/// carry it forward: the track's box and the depth image of the request's frame.
#[derive(Debug, Clone)]
pub struct LateMask {
    /// The track.
    pub track_id: u64,
    /// The frame the request was made on.
    pub frame: u32,
    /// The track's box on that frame.
    pub bbox: BBox,
    /// That frame's depth image.
    pub depth: std::sync::Arc<DepthImage>,
    /// The tracking point's reading that triggered the request, metres.
    pub reading_m: Option<f64>,
    /// The background points of the request's prompt (kept with the mask for pictures).
    pub background: Vec<(f64, f64)>,
    /// The mask, or why there is none.
    pub outcome: SegmentOutcome,
}
