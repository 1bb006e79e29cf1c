//! # rotrack-track
//!
//! The tracking core, pure and without I/O:
//! - [`kalman`]: the constant-velocity Kalman filters of BoT-SORT (state `[cx, cy, w, h, vx, vy, vw, vh]`)
//!   and ByteTrack (state `[cx, cy, a, h, ...]`, noise scaled by the height), with the warp update of
//!   BoT-SORT's camera motion compensation;
//! - [`assignment`]: a dense rectangular assignment solver ([`assignment::solve_dense`]) and the
//!   thresholded assignment that gives the same pairs as `lap.lapjv(cost, extend_cost=True,
//!   cost_limit=t)` ([`assignment::match_with_limit`]);
//! - [`cost`]: IoU cost matrices and score fusion;
//! - [`tracker`]: the ByteTrack/BoT-SORT track lifecycle (tentative, tracked, lost, removed) driven by
//!   any [`rotrack_core::Associator`].
//!
//! It follows ByteTrack (commit d1bf019) and BoT-SORT (commit 2519854). Their quirks are kept behind
//! named options of [`tracker::TrackerConfig`] so that the reference outputs can be reproduced exactly.

pub mod assignment;
pub mod cost;
pub mod kalman;
pub mod tracker;

pub use kalman::{KalmanFilter, KalmanModel};
pub use tracker::{OutputPolicy, RemovalPolicy, Tracker, TrackerConfig, TRACKER_RANGES};
