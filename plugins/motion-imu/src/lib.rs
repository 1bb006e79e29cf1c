//! # rotrack-motion-imu
//!
//! Robot motion compensation (RMC), the first contribution of the ROTrack paper: the image motion
//! that the camera's own rotation causes between two frames, computed from the gyroscope instead of
//! from the images. Registered as motion kind `imu`.
//!
//! Per frame `k` with camera time `t(k)`:
//! 1. IMU time `τ(k) = t(k) + time_offset_s`; the gyro is integrated over exactly `[τ(k-1), τ(k)]`,
//!    linearly interpolated between samples and at both boundaries (exact for a piecewise-linear rate);
//! 2. each rate is bias-corrected in the IMU frame and rotated into the camera frame,
//!    `ω_cam = R_imu→cam (ω_imu − b)`;
//! 3. the warp is built by one of two models:
//!    - `model = "paper"`: equations (1)-(3) of the paper, `[cos φ, −sin φ, tx; sin φ, cos φ, ty]` with
//!      `tx = ±fx·tan θ`, `ty = ±fy·tan θ` and the roll `φ = ±θ`, the axes and signs from `[axes]`
//!      (RealSense defaults: `tx = −fx·tan θy`, `ty = +fy·tan θx`, `φ = −θz`). The roll turns about the
//!      principal point, or about the top-left pixel as in the paper and BoT-SORT (`roll_origin`).
//!      The pipeline's `[motion.smoother]` stage smooths `(φ, tx, ty)` as in the paper when the
//!      roll turns about the principal point (its affine chart is anchored there, so it is exactly
//!      these three); with `roll_origin = "top-left"` the chart's shift also carries the roll's
//!      displacement of the principal point, so the smoothed quantities are not the paper's own.
//!    - `model = "rotation"`: the exact pure-rotation homography `K·Rᵀ·K⁻¹` ([`Warp::Homography`]),
//!      `R` the camera's rotation over the interval composed from the per-segment rotations; the
//!      tracker applies it per track through its local affine. The pipeline's smoother, if any,
//!      smooths the rotation vector of `R`.
//!
//! Where it cannot estimate (no samples for a frame, a gap longer than `max_gap_s`, duplicate or
//! out-of-order or non-finite samples, a frame time that does not increase) it logs a
//! `tracing::warn!`, counts the frame in [`MotionCompensator::failures`] and returns the identity
//! (`on_failure = "identity"`, the default), or returns an error naming the frame
//! (`on_failure = "error"`). Missing intrinsics or IMU extrinsics (neither on the frame nor
//! configured) are always an error. The first frame's warp is the identity. The pipeline does not
//! feed the first frame or frames that fall back to its smoother, so the window holds measured
//! motion only (the identity warps of a still start, `bias_still_s`, are fed: no motion measured).
//!
//! The compensator keeps the samples it has seen since the previous frame, so frames may carry
//! overlapping sample windows (repeats are recognised); it needs no more than the reader's
//! `[τ(k-1), τ(k)]` window with its brackets.
//!
//! Config keys (defaults):
//! - `model = "paper"` (`"paper"` | `"rotation"`); `roll_origin = "principal-point"` (| `"top-left"`);
//! - `[axes]` `tx = "-y"`, `ty = "+x"`, `roll = "-z"`: the signed camera axis whose angle drives each
//!   paper-model parameter (camera frame x right, y down, z forward);
//! - `imu_to_camera` (3x3, row-major) and `time_offset_s`: override the frame's `imu_extrinsics`
//!   (from `camera.toml`); unset by default. A larger offset than the reader's cannot be served
//!   causally: put the right offset in `camera.toml`;
//! - `gyro_bias = [bx, by, bz]` (rad/s, IMU frame): unset; `bias_still_s = 0.0`: when > 0 and no
//!   `gyro_bias` is given, the bias is the mean rate of the samples up to `τ(1) + bias_still_s`,
//!   assuming the robot stands still that long (warps are the identity until then);
//! - `gyro_scale = [sx, sy, sz]`: the gyro scale per camera axis, each in [0.1, 10] (what `rotrack
//!   calibrate` prints): rates are `diag(s) R (ω − b)`; unset = the frame's (camera.toml's
//!   `[imu] gyro_scale`, which `rotrack calibrate --write` writes; `[1, 1, 1]` when absent);
//! - `intrinsics = { fx, fy, cx, cy }`: overrides the frame's; unset;
//! - `max_gap_s`: the longest tolerated time without a sample; unset = the frame interval;
//! - `on_failure = "identity"` (| `"error"`);
//! - `[motion.smoother]` is the pipeline's smoothing stage (any motion kind), not a key of this one.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use rotrack_core::registry::BuildContext;
use rotrack_core::{
    Error, Frame, ImuSample, Intrinsics, MotionCompensator, MotionInput, Result, Warp,
};

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

/// A 3x3 matrix, row-major.
pub use rotrack_core::rotation::Mat3;

// ---------------------------------------------------------------------------------------------------
// Config

/// What to do when a frame cannot be estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnFailure {
    /// Return the identity, `tracing::warn!` and count it in `failures()`.
    #[default]
    Identity,
    /// Return an error naming the frame.
    Error,
}

/// Config of the `imu` motion compensator; see the crate docs for each key.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuMotionConfig {
    /// The gyro-model keys shared with `gyroflow` (`model`, `roll_origin`, `[axes]`,
    /// `imu_to_camera`, `time_offset_s`, `gyro_bias`, `gyro_scale`, `intrinsics`, `max_gap_s`),
    /// top-level in TOML.
    #[serde(flatten)]
    pub gyro: GyroModelConfig,
    /// Seconds of still start to estimate the bias from (0 = off).
    pub bias_still_s: f64,
    /// `identity` (counted fallback) or `error`.
    pub on_failure: OnFailure,
}

// ---------------------------------------------------------------------------------------------------
// Rotation helpers

pub use rotrack_core::rotation::{
    exp_so3, log_so3, mat_mul, mat_vec, rotation_homography, transpose,
};

pub use rotrack_core::gyro::{
    gyro_warp, integrate_gyro, paper_affine, AxisMap, GyroModelConfig, IntegrationError,
    IntervalRotation, RollOrigin, SignedAxis, WarpModel,
};

// ---------------------------------------------------------------------------------------------------
// Gyro integration

// ---------------------------------------------------------------------------------------------------
// The compensator

/// RMC from the gyroscope; see the crate docs.
pub struct ImuMotion {
    config: ImuMotionConfig,
    /// Raw samples not yet needed, increasing in time; the first is at or before `prev_tau`.
    history: VecDeque<ImuSample>,
    prev_tau: Option<f64>,
    bias: Option<[f64; 3]>,
    bias_sum: [f64; 3],
    bias_count: usize,
    bias_end: Option<f64>,
    failures: u64,
}

impl std::fmt::Debug for ImuMotion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ImuMotion")
            .field("config", &self.config)
            .field("prev_tau", &self.prev_tau)
            .field("bias", &self.bias)
            .field("failures", &self.failures)
            .finish()
    }
}

/// What went wrong on one frame, before the fallback policy is applied.
#[derive(Debug, thiserror::Error)]
enum FrameFailure {
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    #[error("IMU sample at {0} s has a non-finite value")]
    NonFinite(f64),
    #[error("duplicate IMU timestamp {0} s with different values")]
    Duplicate(f64),
    #[error("IMU sample at {t} s is out of order (after {after} s)")]
    OutOfOrder { t: f64, after: f64 },
    #[error("frame time (IMU clock {tau} s) does not increase over the previous frame's {prev} s")]
    TimeNotIncreasing { tau: f64, prev: f64 },
}

impl ImuMotion {
    /// A compensator with the given config.
    pub fn new(config: ImuMotionConfig) -> Self {
        let bias = config.gyro.gyro_bias.or(if config.bias_still_s > 0.0 {
            None
        } else {
            Some([0.0; 3])
        });
        ImuMotion {
            config,
            history: VecDeque::new(),
            prev_tau: None,
            bias,
            bias_sum: [0.0; 3],
            bias_count: 0,
            bias_end: None,
            failures: 0,
        }
    }

    /// The gyro bias in use (IMU frame, rad/s); `None` while it is still being estimated.
    pub fn bias(&self) -> Option<[f64; 3]> {
        self.bias
    }

    /// Adds the frame's samples to the history, skipping the boundary samples already held.
    fn merge(&mut self, samples: &[ImuSample]) -> std::result::Result<(), FrameFailure> {
        let mut result = Ok(());
        let mut prev_in_slice: Option<f64> = None;
        for s in samples {
            if !(s.t.is_finite() && s.gyro.iter().all(|v| v.is_finite())) {
                result = Err(FrameFailure::NonFinite(s.t));
                continue;
            }
            if let Some(p) = prev_in_slice {
                if s.t <= p {
                    result = Err(if s.t == p {
                        FrameFailure::Duplicate(s.t)
                    } else {
                        FrameFailure::OutOfOrder { t: s.t, after: p }
                    });
                    continue;
                }
            }
            prev_in_slice = Some(s.t);
            match self.history.back() {
                Some(last) if s.t <= last.t => {
                    // A repeat of a held sample (frames share their brackets) is fine; a different
                    // sample at a held time is a duplicate; one older than all held ones was used.
                    let i = self.history.partition_point(|h| h.t < s.t);
                    match self.history.get(i) {
                        Some(h) if h.t == s.t => {
                            if h.gyro != s.gyro {
                                result = Err(FrameFailure::Duplicate(s.t));
                            }
                        }
                        _ if i == 0 => {}
                        _ => {
                            result = Err(FrameFailure::OutOfOrder {
                                t: s.t,
                                after: last.t,
                            })
                        }
                    }
                }
                _ => {
                    if self.bias.is_none() && self.bias_end.is_none_or(|end| s.t <= end) {
                        for k in 0..3 {
                            self.bias_sum[k] += s.gyro[k];
                        }
                        self.bias_count += 1;
                    }
                    self.history.push_back(*s);
                }
            }
        }
        result
    }

    /// Drops samples no later frame needs: keeps the last one at or before `tau`.
    fn prune(&mut self, tau: f64) {
        let keep = self
            .history
            .partition_point(|s| s.t <= tau)
            .saturating_sub(1);
        self.history.drain(..keep);
    }

    fn fail(&mut self, frame: u32, why: FrameFailure) -> Result<Warp> {
        match self.config.on_failure {
            OnFailure::Error => Err(Error::frame(frame, format!("motion imu: {why}"))),
            OnFailure::Identity => {
                self.failures += 1;
                tracing::warn!(frame, "motion imu: {why}; using the identity warp");
                Ok(Warp::IDENTITY)
            }
        }
    }

    fn intrinsics(&self, frame: &Frame) -> Result<Intrinsics> {
        self.config
            .gyro
            .intrinsics
            .or(frame.intrinsics)
            .ok_or_else(|| {
                Error::frame(
                    frame.index,
                    "motion imu: the frame has no intrinsics and none are configured",
                )
            })
    }

    fn warp(&mut self, rot: &IntervalRotation, k: &Intrinsics) -> Warp {
        let c = &self.config.gyro;
        gyro_warp(rot, k, c.model, &c.axes, c.roll_origin)
    }
}

impl MotionCompensator for ImuMotion {
    fn estimate(&mut self, input: &MotionInput<'_>) -> Result<Warp> {
        let frame = input.frame;
        let ext = frame.imu_extrinsics;
        let imu_to_camera = self.config.gyro.imu_to_camera.or(ext.map(|e| e.imu_to_camera)).ok_or_else(|| {
            if frame.imu.is_empty() {
                Error::frame(
                    frame.index,
                    "motion imu: the sequence has no gyroscope (no IMU samples, no IMU extrinsics): \
                     a MOTChallenge folder, a TUM RGB-D folder, a folder without camera.toml and imu.csv, \
                     or a recording without an IMU topic; use an image-based motion kind (ecc, orb, sof) \
                     or record the IMU",
                )
            } else {
                Error::frame(frame.index, "motion imu: the frame has no IMU extrinsics and `imu_to_camera` is not configured")
            }
        })?;
        let offset = self
            .config
            .gyro
            .time_offset_s
            .or(ext.map(|e| e.time_offset_s))
            .unwrap_or(0.0);
        let k = self.intrinsics(frame)?;
        let tau = frame.timestamp + offset;
        if !tau.is_finite() {
            return Err(Error::frame(
                frame.index,
                format!("motion imu: timestamp {} is not finite", frame.timestamp),
            ));
        }
        let Some(prev) = self.prev_tau else {
            // First frame: nothing to compensate yet.
            if self.bias.is_none() {
                self.bias_end = Some(tau + self.config.bias_still_s);
            }
            let merged = self.merge(&frame.imu);
            self.prev_tau = Some(tau);
            self.prune(tau);
            return match merged {
                Ok(()) => Ok(Warp::IDENTITY),
                Err(why) => self.fail(frame.index, why),
            };
        };
        if tau <= prev {
            return self.fail(frame.index, FrameFailure::TimeNotIncreasing { tau, prev });
        }
        let merged = self.merge(&frame.imu);
        self.prev_tau = Some(tau);
        if let Err(why) = merged {
            self.prune(tau);
            return self.fail(frame.index, why);
        }
        let bias = match (self.bias, self.bias_end) {
            (Some(b), _) => b,
            (None, Some(end)) if tau <= end => {
                // Still start: the robot is assumed not to move while the bias is measured.
                self.prune(tau);
                return Ok(Warp::IDENTITY);
            }
            (None, _) => {
                let b = if self.bias_count > 0 {
                    self.bias_sum.map(|s| s / self.bias_count as f64)
                } else {
                    tracing::warn!(
                        frame = frame.index,
                        "motion imu: no IMU samples in the still start; bias 0"
                    );
                    [0.0; 3]
                };
                self.bias = Some(b);
                b
            }
        };
        let max_gap = self.config.gyro.max_gap_s.unwrap_or(tau - prev);
        // The configured scale overrides the frame's (camera.toml's `[imu] gyro_scale`).
        let imu_to_camera = match self.config.gyro.gyro_scale.or(ext.map(|e| e.gyro_scale)) {
            Some(s) => [0, 1, 2].map(|i| imu_to_camera[i].map(|v| v * s[i])),
            None => imu_to_camera,
        };
        let integrated = integrate_gyro(
            self.history.make_contiguous(),
            prev,
            tau,
            &imu_to_camera,
            &bias,
            max_gap,
        );
        self.prune(tau);
        match integrated {
            Ok(rot) => Ok(self.warp(&rot, &k)),
            Err(e) => self.fail(frame.index, e.into()),
        }
    }

    fn needs_color(&self) -> bool {
        false
    }

    fn failures(&self) -> u64 {
        self.failures
    }
}

fn check_config(c: &ImuMotionConfig) -> std::result::Result<(), String> {
    c.gyro.validate()?;
    if !(c.bias_still_s.is_finite() && c.bias_still_s >= 0.0) {
        return Err("`bias_still_s` must be >= 0".into());
    }
    if c.gyro
        .max_gap_s
        .is_some_and(|g| !(g.is_finite() && g > 0.0))
    {
        return Err("`max_gap_s` must be positive".into());
    }
    Ok(())
}

fn build(config: ImuMotionConfig, _ctx: &BuildContext) -> Result<Box<dyn MotionCompensator>> {
    check_config(&config).map_err(|message| Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message,
    })?;
    Ok(Box::new(ImuMotion::new(config)))
}

/// The stated range of every numeric option of [`ImuMotionConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const IMU_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::real(
        "time_offset_s",
        rotrack_core::options::Interval::closed(-10.0, 10.0),
    ),
    rotrack_core::options::Rule::reals(
        "gyro_bias",
        rotrack_core::options::Interval::closed(-100.0, 100.0),
    ),
    rotrack_core::options::Rule::real(
        "bias_still_s",
        rotrack_core::options::Interval::closed(0.0, 3600.0),
    ),
    rotrack_core::options::Rule::real(
        "max_gap_s",
        rotrack_core::options::Interval::open_closed(0.0, 3600.0),
    ),
    rotrack_core::options::Rule::reals("gyro_scale", rotrack_core::gyro::GYRO_SCALE_RANGE),
];

rotrack_core::register_component! {
    role: dyn MotionCompensator,
    kind: "imu",
    summary: "robot motion compensation from the gyro: paper affine or exact rotation homography",
    config: ImuMotionConfig,
    ranges: IMU_RANGES,
    build: build,
}

#[cfg(test)]
mod tests;
