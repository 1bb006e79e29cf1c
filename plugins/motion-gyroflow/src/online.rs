//! Online estimation of the IMU-camera time offset and the per-axis gyro scale from the frames'
//! image-measured rotations, over a sliding window of frames.
//!
//! Each frame `k` whose corners gave a residual fit contributes its interval `[t(k-1), t(k)]`
//! (IMU clock with the configured offset) and the rotation its *measured* warp (the gyro
//! prediction composed with the fitted residual, whether or not the significance gate applied it;
//! the residual is fitted as a similarity for this when the applied model is translation-scale,
//! which cannot see roll)
//! implies, `b_k` (camera axes: `θx = atan(Δv / fy)`, `θy = -atan(Δu / fx)`, `θz = -roll`,
//! `(Δu, Δv)` the shift of the principal point). Every `every_frames` frames, the offset
//! correction `δ` is searched on a 1 ms grid over `±max_offset_s` (on the first and every tenth
//! search; within ±10 ms of the current estimate in between) with a parabolic refinement,
//! and each axis fitted by least squares `b = s·a(δ) + c·Δt` there
//! ([`rotrack_core::gyro_fit::fit_offset_scale`], the search of `rotrack calibrate`); each scale is
//! taken where its axis turned enough over the window. The first search waits for 20 frames with a
//! fit (a fifth of the window when that is more). An offset correction of more than 5 ms restarts
//! the window without fitting the scales: the frames before it were tracked from predictions that
//! far off, and their measured rotations lean towards those predictions.

use std::collections::VecDeque;

use rotrack_core::gyro_fit::{fit_offset_scale_in, GyroIntegral, ImageRotation};
use rotrack_core::rotation::Mat3;
use rotrack_core::ImuSample;

/// Half-width of the local offset search between two full ones, seconds.
const LOCAL_S: f64 = 0.01;
/// An offset correction larger than this (seconds) restarts the observation window.
const JUMP_S: f64 = 0.005;
/// Every this many updates, the offset is searched over the whole range again.
const FULL_EVERY: u64 = 10;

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
    /// The gyro scale per camera axis; `None` until the first frame with an IMU gives the
    /// calibrated (or configured) one to start from.
    pub scale: Option<[f64; 3]>,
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
        // The first search as soon as 20 frames (a fifth of a longer window) have a fit: with a
        // wrong offset many frames fall back and give none, and 30 delayed the recovery on the
        // simulated `shaky` by 20 frames (BENCHMARKS.md) without making it more accurate.
        let min_frames = (self.window / 5).max(20);
        if samples.len() < 2
            || self.obs.len() < min_frames
            || !self.pushed.is_multiple_of(self.every)
        {
            return false;
        }
        let gi = GyroIntegral::new(samples, r);
        let image = self.obs.make_contiguous();
        // The whole range on the first search and every tenth; in between, the estimate is
        // followed within ±LOCAL_S (a drifting clock), a tenth of the cost.
        let (lo, hi) = if !self.estimate_offset {
            (0.0, 0.0)
        } else if self.updates.is_multiple_of(FULL_EVERY) {
            (-self.max_offset_s, self.max_offset_s)
        } else {
            (
                (self.delta - LOCAL_S).max(-self.max_offset_s),
                (self.delta + LOCAL_S).min(self.max_offset_s),
            )
        };
        let Some(fit) = fit_offset_scale_in(image, &gi, lo, hi, 0.001, min_frames) else {
            return false;
        };
        let jumped = (fit.offset_s - self.delta).abs() > JUMP_S;
        if self.estimate_offset {
            self.delta = fit.offset_s;
        }
        if jumped {
            // The frames so far were tracked from predictions that far off: their measured
            // rotations lean towards those predictions. Start the scale's window afresh.
            self.obs.clear();
            self.updates += 1;
            return true;
        }
        if let (true, Some(scale)) = (self.estimate_scale, self.scale.as_mut()) {
            // How far each axis turned over the window (root of the summed squares), one gyro
            // integral per frame for all three axes.
            let mut turned = [0.0f64; 3];
            for o in image
                .iter()
                .filter(|o| gi.covers(o.t0 + fit.offset_s, o.t1 + fit.offset_s))
            {
                let a = gi.between(o.t0 + fit.offset_s, o.t1 + fit.offset_s);
                for (t, v) in turned.iter_mut().zip(a) {
                    *t += v.powi(2);
                }
            }
            for ((s, t), f) in scale.iter_mut().zip(turned).zip(fit.scale) {
                if t.sqrt() >= self.min_rotation_rad && f.is_finite() {
                    *s = f.clamp(0.5, 2.0);
                }
            }
        }
        self.updates += 1;
        true
    }
}
