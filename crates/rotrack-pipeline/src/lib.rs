//! # rotrack-pipeline
//!
//! Turns a tracker config (TOML) into a running pipeline, and is the one place where the stage order
//! lives. Per frame, in one function ([`Pipeline::step`], in [`step`]):
//!
//! 1. **detect**: `[detector]` → detections;
//! 2. **motion**: `[motion]` → the warp from the previous frame (camera motion from images, or robot
//!    motion from the IMU);
//! 3. **smooth**: `[motion.smoother]` (optional, any motion kind) → the smoothed warp
//!    ([`smoothing::Smoothing`]: the [`smoothing::WarpSmoother`] and the look-ahead queue by which
//!    a centred smoother's delay is compensated over a recorded sequence; refused online);
//! 4. **predict**: the Kalman prediction of the tracks ([`rotrack_track::Tracker::predict`]);
//! 5. **warp**: the warp applied to the predicted tracks;
//! 6. **associate**: `[associator]` → matches;
//! 7. **update**: the tracker updates the lifecycle and reports tracks;
//!
//! then, with `[locate]` and/or `[occlusion]` (optional; one call each on [`points::PointStages`]):
//!
//! 8. **depth probe**: `[locate]` reads the depth at each track's tracking point;
//! 9. **occlusion decision**: `[occlusion]` judges each probe (the trigger);
//! 10. **segmentation request**: `[locate]` sets the points that need no mask and asks for masks
//!     for the others;
//! 11. **segment**: `[segmenter]` runs once over the frame's requests, in the step or on its worker
//!     (one interface, [`segment_stage::SegmentStage`]; [`segment_worker`] runs it asynchronously);
//! 12. **resolve**: `[locate]` takes each requested track's point from its mask.
//!
//! Config tables: `[detector]` and `[associator]` (required), `[motion]` (optional; absent = static
//! camera), `[tracker]` ([`rotrack_track::TrackerConfig`], optional), `[locate]`, `[occlusion]` and
//! `[segmenter]` (optional; absent = no 3D points), plus `name` and `description` strings. Component
//! tables are `{ kind = "...", ... }` and are built from the registry, so any plugin linked through
//! the `rotrack` facade can be named (`[locate]` without a `kind` is the paper's `anchor` locator).
//! String fields may use `{sequence}`, `{sequence_dir}` and `{config_dir}`.

//!
//! Modules: [`step`] (the [`Pipeline`] and its step), [`smoothing`] (stage 3), [`points`] (stages
//! 8-12), [`segment_stage`] and [`segment_worker`] (stage 11), [`live`] (the streaming API),
//! `run` (the batch runner), `components` (a config's component tables), `stats` (timings), `config`
//! (the TOML). This file only declares and re-exports.

pub mod check;
mod components;
mod config;
pub mod embedded;
pub mod live;
pub mod points;
mod run;
pub mod segment_stage;
pub mod segment_worker;
pub mod smoothing;
mod stats;
pub mod step;

#[cfg(test)]
mod locate_tail_tests;
#[cfg(test)]
mod locate_tests;

/// The smoothing stage under its former name.
pub use crate::smoothing as motion;

pub use check::{BuiltFor, CheckError, CheckReport, CheckedTable};
pub use components::ComponentTable;
pub use config::{read_config_table, read_config_with_provenance, PipelineConfig, Provenance};
pub use live::{CameraSetup, ImuStream, LiveFrame, LiveOutput, LiveTracker};
pub use points::{PointStages, PointsFrame};
pub use run::{
    batch_config, run_sequence, run_sequence_streaming, run_source, run_source_streaming,
    sequence_name, RunOptions, RunOutput,
};
pub use segment_stage::{SegmentStage, SegmentStats, Segmented};
pub use segment_worker::Schedule;
pub use stats::{FrameStats, StageTimings};
pub use step::Pipeline;
