//! # rotrack-tune
//!
//! Tuning a tracker to a robot: search a config's keys for the best HOTA (or IDF1, MOTA, their
//! mean) on the user's own sequences, as `rotrack tune` and the Python package's Ray driver do.
//!
//! - [`space`]: the search space file (each tuned key with `uniform`, `log-uniform`, `int` or
//!   `choice`), checked against the base config and the component registry's stated ranges.
//! - [`sampler`]: random search and TPE (the `tpe` crate), seeded per trial.
//! - [`trial`]: one trial, a pure function of its [`TrialSpec`] (the merged config text and the
//!   sequence folders): run on each sequence, evaluated with `rotrack-eval` exactly as
//!   `rotrack run` + `rotrack eval` would, optionally stopped early by successive halving over
//!   sequences (ASHA's rule, applied per batch so that it stays deterministic).
//! - [`study`]: batches of trials, one atomic record per trial (`out/trials/<id>.json`), `resume`
//!   reusing only finished records of the same study, and [`tune`] running it all locally.
//! - [`report`]: `trials.csv`, `best.toml` (`base = ...` and the tuned keys only), `report.md`
//!   with the base config beside the best trials, and (feature `plots`) its convergence and
//!   per-key slice plots.

mod error;
#[cfg(feature = "plots")]
mod plots;
pub mod report;
pub mod sampler;
pub mod space;
pub mod study;
pub mod trial;

pub use error::{Result, TuneError};
pub use sampler::SamplerKind;
pub use space::{Dist, Param, Space};
pub use study::{tune, Study, TrialRecord, TunePlan, TuneSummary};
pub use trial::{run_trial, Objective, Score, TrialResult, TrialSpec, TrialStatus};

#[cfg(test)]
mod tests;
