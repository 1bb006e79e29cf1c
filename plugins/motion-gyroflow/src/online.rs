//! Online estimation of the IMU-camera time offset and the per-axis gyro scale from the frames'
//! image-measured rotations, over a sliding window of frames.
//!
//! Each frame `k` whose corners gave a residual fit contributes its interval `[t(k-1), t(k)]`
//! (IMU clock with the configured offset) and the rotation its *measured* warp (the gyro
//! prediction composed with the fitted residual, whether or not the significance gate applied it)
//! implies, `b_k` (camera axes: `θx = atan(Δv / fy)`, `θy = -atan(Δu / fx)`, `θz = -roll`,
//! `(Δu, Δv)` the shift of the principal point). Every `every_frames` frames, the offset
//! correction `δ` is searched on a 1 ms grid over `±max_offset_s` with a parabolic refinement,
//! and each axis fitted by least squares `b = s·a(δ) + c·Δt` there
//! ([`rotrack_core::gyro_fit::fit_offset_scale`], the search of `rotrack calibrate`); each scale is
//! taken where its axis turned enough over the window.

use std::collections::VecDeque;

use rotrack_core::gyro_fit::{fit_offset_scale, GyroIntegral, ImageRotation};
use rotrack_core::rotation::Mat3;
use rotrack_core::ImuSample;

/// The estimator's state.
#[derive(Debug, Clone)]
pub(crate) struct OnlineEstimator {
    pub window: usize,
    pub every: usize,
    pub max_offset_s: f64,
    pub min_rotation_rad: f64,
    pub estimate_offset: bool,
    pub estimate_scale: bool,
    /// The offset correction on top of the configured offset, seconds.
    pub delta: f64,
    /// The gyro scale per camera axis.
    pub scale: [f64; 3],
    pub obs: VecDeque<ImageRotation>,
    pub pushed: usize,
    pub updates: u64,
}

impl OnlineEstimator {
    /// Adds a frame's observation (dropping the oldest beyond the window).
    pub fn push(&mut self, o: ImageRotation) {
        self.obs.push_back(o);
        self.pushed += 1;
        while self.obs.len() > self.window {
            self.obs.pop_front();
        }
    }

    /// The oldest IMU time the estimator still needs.
    pub fn oldest_needed(&self) -> Option<f64> {
        self.obs.front().map(|o| o.t0 - self.max_offset_s - 0.05)
    }

    /// Searches the offset and fits the scales over the window, every `every` observations, with
    /// the gyro `samples` (increasing in time) and the unscaled IMU-to-camera rotation `r`.
    /// Returns whether it updated.
    pub fn update(&mut self, samples: &[ImuSample], r: &Mat3) -> bool {
        let min_frames = (self.window / 3).max(20);
        if samples.len() < 2
            || self.obs.len() < min_frames
            || !self.pushed.is_multiple_of(self.every)
        {
            return false;
        }
        let gi = GyroIntegral::new(samples, r);
        let image = self.obs.make_contiguous();
        let max = if self.estimate_offset {
            self.max_offset_s
        } else {
            0.0
        };
        let Some(fit) = fit_offset_scale(image, &gi, max, 0.001, min_frames) else {
            return false;
        };
        if self.estimate_offset {
            self.delta = fit.offset_s;
        }
        if self.estimate_scale {
            for i in 0..3 {
                let turned = image
                    .iter()
                    .filter(|o| gi.covers(o.t0 + fit.offset_s, o.t1 + fit.offset_s))
                    .map(|o| gi.between(o.t0 + fit.offset_s, o.t1 + fit.offset_s)[i].powi(2))
                    .sum::<f64>()
                    .sqrt();
                if turned >= self.min_rotation_rad && fit.scale[i].is_finite() {
                    self.scale[i] = fit.scale[i].clamp(0.5, 2.0);
                }
            }
        }
        self.updates += 1;
        true
    }
}
