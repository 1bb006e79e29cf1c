//! # rotrack
//!
//! The facade of ROTrack-rs: the public API in one place. It re-exports the core crates and links
//! every enabled plugin crate, so that their `inventory` registrations are kept by the linker.
//! Depend on this crate and call [`link`] once (e.g. at the start of `main` or of a test) before
//! building pipelines.

pub use rotrack_core as core;
pub use rotrack_eval as eval;
pub use rotrack_infer as infer;
pub use rotrack_io as io;
pub use rotrack_locate as locate;
pub use rotrack_pipeline as pipeline;
pub use rotrack_track as track;

/// The streaming API for a robot's loop: build a tracker from a config, push IMU samples as they
/// arrive and each frame (with or without its detections), get tracks and 3D points back
/// (`examples/live-loop`).
pub use rotrack_pipeline::{CameraSetup, ImuStream, LiveFrame, LiveOutput, LiveTracker};

/// What makes the catalogue's derived models (the int8 MobileSAM encoder, see
/// [`infer::models::fetch_with`]): the `tract` backend, which reads and writes ONNX; `None` in a
/// build without it.
#[cfg(feature = "tract")]
pub const MODEL_DERIVER: Option<rotrack_infer::models::Deriver> =
    Some(rotrack_infer_tract::quantize::derive);
/// What makes the catalogue's derived models: nothing in a build without the `tract` backend.
#[cfg(not(feature = "tract"))]
pub const MODEL_DERIVER: Option<rotrack_infer::models::Deriver> = None;

// Plugins: referenced so the linker keeps their registrations.
use rotrack_assoc_byte as _;
use rotrack_detect_motfile as _;
use rotrack_detect_yolox as _;
#[cfg(feature = "native")]
use rotrack_infer_native as _;
#[cfg(feature = "ort")]
use rotrack_infer_ort as _;
#[cfg(feature = "tract")]
use rotrack_infer_tract as _;
use rotrack_motion_ecc as _;
use rotrack_motion_gyroflow as _;
use rotrack_motion_imu as _;
use rotrack_motion_orb as _;
use rotrack_motion_replay as _;
use rotrack_motion_sof as _;
use rotrack_occlusion_depth as _;
use rotrack_segment_depth as _;
use rotrack_segment_mobilesam as _;
use rotrack_smooth_savgol as _;

/// Forces the plugin crates (and so their registrations) into the final binary.
///
/// Without a reference to a plugin crate's code the linker may drop the crate and its registration
/// silently disappears; this function references each enabled plugin's `link` function.
pub fn link() {
    rotrack_assoc_byte::link();
    rotrack_detect_motfile::link();
    rotrack_motion_replay::link();
    rotrack_motion_imu::link();
    rotrack_smooth_savgol::link();
    rotrack_motion_ecc::link();
    rotrack_motion_orb::link();
    rotrack_motion_sof::link();
    rotrack_motion_gyroflow::link();
    rotrack_locate::link();
    rotrack_occlusion_depth::link();
    rotrack_segment_depth::link();
    rotrack_segment_mobilesam::link();
    #[cfg(feature = "tract")]
    rotrack_infer_tract::link();
    #[cfg(feature = "native")]
    rotrack_infer_native::link();
    rotrack_detect_yolox::link();
    #[cfg(feature = "ort")]
    rotrack_infer_ort::link();
}
