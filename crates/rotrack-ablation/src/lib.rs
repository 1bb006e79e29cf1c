//! # rotrack-ablation
//!
//! What users came for: compare tracker variants on the same sequences and see why one wins.
//!
//! - [`run_ablation`] runs every config on every sequence (rayon across jobs, a progress bar),
//!   writes each job's MOTChallenge results as soon as it finishes, with a [`manifest`] beside them
//!   (an interrupted run keeps them; `resume` reuses those whose manifest matches the current config
//!   and sequence and whose results file is complete, and runs the others again), evaluates with `rotrack-eval`, and [`report::write_report`] writes a report
//!   folder: `report.md`, `metrics.csv` (every metric per config and sequence and COMBINED;
//!   deterministic), `timing.csv` (ms per frame of each stage and FPS per config), `frames.csv`
//!   (per-frame stage timings, Kalman prediction error, warp error), `points.csv` (3D target
//!   points) and PNG plots ([`figures`]): each motion source's warp error against the true warps
//!   ([`warp_error`]), the 3D target point with and without RMC and per track id ([`points3d`],
//!   the paper's Figs. 7 and 8), and, for two variants that differ only in `[locate]
//!   background_point`, their masks side by side on the frames where they differ most
//!   ([`background_point`], the paper's Figs. 9-10; each job's masks are kept in
//!   `results/<config>/<sequence>.masks.csv`), with their numbers in `report.md`.
//! - [`point_plot`] draws the 3D point's error distribution by source, hidden and visible
//!   (`rotrack eval --point-plot`).
//! - [`calibrate`] estimates the IMU-camera time offset, gyro scale and axis signs by aligning the
//!   rotation the gyro predicts with the rotation image-based camera motion compensation measures,
//!   over a whole sequence (the offset search and least-squares fit of `rotrack_core::gyro_fit`).
//!
//! [`lock::OutLock`] is the advisory lock on a report folder that `rotrack ablate` holds while it
//! writes there, so that a second run on the same folder is refused.
//!
//! The report writer and its plots ([`report`], [`figures`], [`plots`]) are behind the `plots` feature
//! (on by default); the runner is not.
//!
//! A config that fails to parse or build, or whose `name` is not a plain file name, is reported as
//! failed (with its error) and the others go on. Every file is written atomically
//! ([`rotrack_io::write_atomic`]), so none is left half-written under its final name.

#[cfg(feature = "plots")]
pub mod background_point;
pub mod calibrate;
mod error;
#[cfg(feature = "plots")]
pub mod figures;
pub mod lock;
mod machine;
pub mod manifest;
#[cfg(feature = "plots")]
pub mod plots;
#[cfg(feature = "plots")]
pub mod point_plot;
pub mod points3d;
#[cfg(feature = "plots")]
pub mod report;
pub mod runner;
pub mod warp_error;

pub use error::{AblationError, Result};
pub use machine::machine_name;
pub use runner::{
    run_ablation, run_ablation_with, run_one_job, AblationPlan, AblationResult, EmbeddedConfigs,
    JobResult, JobStatus,
};
