//! # rotrack-core
//!
//! The vocabulary every other ROTrack crate speaks: boxes, detections, frames (optional colour, depth,
//! intrinsics, timestamps and IMU samples), warps, masks and track outputs; one trait per role
//! ([`Detector`], [`MotionCompensator`], [`Smoother`], [`Associator`], [`OcclusionDetector`],
//! [`Segmenter`], [`PointLocator`]); the depth-noise model ([`DepthNoise`]); the [`Error`] enum; and the component [`registry`] through which plugins register a
//! factory per `(role, kind)` with [`register_component!`] and pipelines build them from TOML tables.
//!
//! No heavy dependencies live here, and the only I/O is [`fs`]: the bounded reads of input files
//! every reader shares, and the check that a command's output would not overwrite one of its inputs
//! (by file identity), so a plugin crate only needs this crate to take part.
//! The one built-in component is the `none` smoother (and the `none` motion compensator), so that a
//! pipeline without smoothing or motion compensation needs no plugin at all.

pub mod depth;
pub mod error;
pub mod fs;
pub mod geometry;
pub mod gyro;
pub mod gyro_fit;
pub mod image;
pub mod options;
pub mod registry;
pub mod roles;
pub mod rotation;
pub mod types;
pub mod warp;

mod builtin;

pub use builtin::{ExternalDetections, NoMotion, PassThrough};

pub use depth::DepthNoise;
pub use error::{Error, Result};
pub use geometry::{BBox, IouConvention};
pub use image::{ColorImage, DepthImage, Mask, TrackMask};
pub use roles::{
    Assignment, AssociationStage, Associator, DepthProbe, Detector, LateMask, Match,
    MotionCompensator, MotionInput, OcclusionDetector, OcclusionVerdict, PointContext,
    PointLocator, Prompt, SegmentOutcome, SegmentRequest, Segmenter, Smoother, TrackState,
    TrackView,
};
pub use types::{
    check_time_offset, Detection, Frame, ImuExtrinsics, ImuSample, Intrinsics, LocateStats,
    PointSource, TargetPoint, TrackOutput, MAX_TIME_OFFSET_S,
};
pub use warp::{Affine2, Warp};

#[doc(hidden)]
pub use inventory;

/// Prints `SKIP: <reason>` for a test or benchmark that cannot run here (missing shared data, model
/// or runtime library). It writes to the process's stderr directly, past the test harness's output
/// capture, so the skip is visible in a normal `cargo test` run instead of passing silently.
#[macro_export]
macro_rules! skip {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stderr(), "SKIP: {}", ::std::format!($($arg)*));
    }};
}
