//! IMU-camera time offset and per-axis gyro scale from image-measured rotations: the search that
//! `rotrack calibrate` runs offline over a whole sequence and `motion-gyroflow` runs online over a
//! sliding window of frames.
//!
//! Each frame `k` gives its camera interval `[t0, t1]` and the rotation its image motion implies,
//! `b_k` (camera axes). The gyro, rotated into the camera frame, integrated over
//! `[t0 + δ, t1 + δ]`, predicts `a_k(δ)`. For each candidate offset `δ` (a grid, then a parabolic
//! refinement through the grid minimum's neighbours) every axis is fitted by least squares
//! `b = s·a + c·Δt` (scale `s`, whose sign is the axis sign, and a term `c` absorbing a constant
//! gyro bias); the offset with the smallest total residual wins.

use crate::types::ImuSample;

/// One frame's image-measured rotation and its camera time interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageRotation {
    /// Time of the previous frame (the clock the offset is searched against).
    pub t0: f64,
    /// Time of this frame.
    pub t1: f64,
    /// `(θx, θy, θz)` in radians, from the image.
    pub angles: [f64; 3],
}

/// The running integral of a piecewise-linear gyro signal (camera frame), for fast interval
/// integrals.
#[derive(Debug, Clone)]
pub struct GyroIntegral {
    t: Vec<f64>,
    w: Vec<[f64; 3]>,
    cum: Vec<[f64; 3]>,
}

impl GyroIntegral {
    /// The integral of `samples` (increasing in time) rotated into the camera frame by `r`.
    pub fn new(samples: &[ImuSample], r: &[[f64; 3]; 3]) -> Self {
        let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
        let w: Vec<[f64; 3]> = samples
            .iter()
            .map(|s| {
                let g = s.gyro;
                [0, 1, 2].map(|i| r[i][0] * g[0] + r[i][1] * g[1] + r[i][2] * g[2])
            })
            .collect();
        let mut cum = vec![[0.0; 3]; t.len()];
        for i in 1..t.len() {
            let dt = t[i] - t[i - 1];
            for k in 0..3 {
                cum[i][k] = cum[i - 1][k] + 0.5 * (w[i][k] + w[i - 1][k]) * dt;
            }
        }
        GyroIntegral { t, w, cum }
    }

    /// Whether the samples cover `[a, b]`.
    pub fn covers(&self, a: f64, b: f64) -> bool {
        self.t.len() >= 2 && a >= self.t[0] && b <= self.t[self.t.len() - 1]
    }

    fn at(&self, x: f64) -> [f64; 3] {
        let i = match self.t.partition_point(|&t| t <= x) {
            0 => 0,
            n => (n - 1).min(self.t.len() - 2),
        };
        let dt = self.t[i + 1] - self.t[i];
        let s = x - self.t[i];
        [0, 1, 2].map(|k| {
            let slope = if dt > 0.0 {
                (self.w[i + 1][k] - self.w[i][k]) / dt
            } else {
                0.0
            };
            self.cum[i][k] + self.w[i][k] * s + 0.5 * slope * s * s
        })
    }

    /// `∫ω dt` over `[a, b]` per camera axis (needs at least 2 samples).
    pub fn between(&self, a: f64, b: f64) -> [f64; 3] {
        let (fa, fb) = (self.at(a), self.at(b));
        [fb[0] - fa[0], fb[1] - fa[1], fb[2] - fa[2]]
    }
}

/// Least-squares fit of `b = s·a + c·dt` on one axis; `(s, c, residual sum of squares)`.
pub fn fit_axis(a: &[f64], dt: &[f64], b: &[f64]) -> (f64, f64, f64) {
    let (mut saa, mut sad, mut sdd, mut sab, mut sdb) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..a.len() {
        saa += a[i] * a[i];
        sad += a[i] * dt[i];
        sdd += dt[i] * dt[i];
        sab += a[i] * b[i];
        sdb += dt[i] * b[i];
    }
    let det = saa * sdd - sad * sad;
    let (s, c) = if det.abs() > 1e-12 * (saa * sdd).max(1e-300) {
        ((sab * sdd - sad * sdb) / det, (saa * sdb - sad * sab) / det)
    } else if saa > 0.0 {
        (sab / saa, 0.0)
    } else {
        (0.0, 0.0)
    };
    let rss = (0..a.len())
        .map(|i| (b[i] - s * a[i] - c * dt[i]).powi(2))
        .sum();
    (s, c, rss)
}

/// The result of [`fit_offset_scale`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetScaleFit {
    /// The offset to add to the observations' times, seconds.
    pub offset_s: f64,
    /// The fitted slope per camera axis (its sign is the axis sign).
    pub scale: [f64; 3],
    /// Mean residual sum of squares per frame at the offset, rad².
    pub cost: f64,
    /// Frames used at the offset.
    pub frames: usize,
}

/// The mean residual, slopes and frames used at offset `delta`; `None` with fewer than
/// `min_frames` frames covered by the gyro.
pub fn eval_offset(
    image: &[ImageRotation],
    gi: &GyroIntegral,
    delta: f64,
    min_frames: usize,
) -> Option<(f64, [f64; 3], usize)> {
    let rows: Vec<&ImageRotation> = image
        .iter()
        .filter(|r| gi.covers(r.t0 + delta, r.t1 + delta))
        .collect();
    if rows.len() < min_frames.max(2) {
        return None;
    }
    let dt: Vec<f64> = rows.iter().map(|r| r.t1 - r.t0).collect();
    let pred: Vec<[f64; 3]> = rows
        .iter()
        .map(|r| gi.between(r.t0 + delta, r.t1 + delta))
        .collect();
    let mut total = 0.0;
    let mut scale = [0.0; 3];
    for k in 0..3 {
        let a: Vec<f64> = pred.iter().map(|p| p[k]).collect();
        let b: Vec<f64> = rows.iter().map(|r| r.angles[k]).collect();
        let (s, _, rss) = fit_axis(&a, &dt, &b);
        scale[k] = s;
        total += rss;
    }
    Some((total / rows.len() as f64, scale, rows.len()))
}

/// Searches offsets in `[-max_offset_s, max_offset_s]` on a grid of `step_s`, refines the minimum
/// by a parabola and fits the scales there. `None` when no offset leaves `min_frames` frames
/// covered by the gyro.
pub fn fit_offset_scale(
    image: &[ImageRotation],
    gi: &GyroIntegral,
    max_offset_s: f64,
    step_s: f64,
    min_frames: usize,
) -> Option<OffsetScaleFit> {
    fit_offset_scale_in(image, gi, -max_offset_s, max_offset_s, step_s, min_frames)
}

/// [`fit_offset_scale`] over the grid points `i·step_s` in `[lo_s, hi_s]` (a search about a
/// current estimate: an online tracker's local refinement); the parabolic refinement may step
/// one grid point outside.
pub fn fit_offset_scale_in(
    image: &[ImageRotation],
    gi: &GyroIntegral,
    lo_s: f64,
    hi_s: f64,
    step_s: f64,
    min_frames: usize,
) -> Option<OffsetScaleFit> {
    if !(step_s > 0.0 && lo_s.is_finite() && hi_s.is_finite() && lo_s <= hi_s) {
        return None;
    }
    let first = (lo_s / step_s - 1e-9).ceil() as i64;
    let last = (hi_s / step_s + 1e-9).floor() as i64;
    let mut best: Option<(f64, f64)> = None;
    for i in first..=last {
        let d = i as f64 * step_s;
        if let Some((c, _, _)) = eval_offset(image, gi, d, min_frames) {
            if best.is_none_or(|(_, bc)| c < bc) {
                best = Some((d, c));
            }
        }
    }
    let (d0, c0) = best?;
    let mut delta = d0;
    if let (Some(cm), Some(cp)) = (
        eval_offset(image, gi, d0 - step_s, min_frames).map(|e| e.0),
        eval_offset(image, gi, d0 + step_s, min_frames).map(|e| e.0),
    ) {
        let denom = cm - 2.0 * c0 + cp;
        if denom > 0.0 {
            delta = d0 + 0.5 * step_s * (cm - cp) / denom;
        }
    }
    let (cost, scale, frames) = eval_offset(image, gi, delta, min_frames)
        .or_else(|| eval_offset(image, gi, d0, min_frames))?;
    Some(OffsetScaleFit {
        offset_s: delta,
        scale,
        cost,
        frames,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_offset_and_scale() {
        // A two-tone rotation about every axis, sampled at 400 Hz; frames at 30 Hz.
        let rate = |t: f64| {
            [
                0.8 * (7.0 * t).sin() + 0.3 * (31.0 * t).cos(),
                0.6 * (5.0 * t).cos() + 0.2 * (43.0 * t).sin(),
                0.4 * (3.0 * t).sin() + 0.2 * (57.0 * t).cos(),
            ]
        };
        let samples: Vec<ImuSample> = (0..1600)
            .map(|i| {
                let t = i as f64 / 400.0;
                ImuSample {
                    t,
                    gyro: rate(t),
                    accel: [0.0; 3],
                }
            })
            .collect();
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let gi = GyroIntegral::new(&samples, &id);
        let (true_off, s) = (0.023, [0.9, 1.1, 1.0]);
        let image: Vec<ImageRotation> = (1..100)
            .map(|k| {
                let (t0, t1) = ((k - 1) as f64 / 30.0 + 0.2, k as f64 / 30.0 + 0.2);
                let a = gi.between(t0 + true_off, t1 + true_off);
                ImageRotation {
                    t0,
                    t1,
                    angles: [0, 1, 2].map(|i| s[i] * a[i]),
                }
            })
            .collect();
        let fit = fit_offset_scale(&image, &gi, 0.1, 0.001, 10).unwrap();
        assert!((fit.offset_s - true_off).abs() < 5e-4, "{fit:?}");
        for (got, want) in fit.scale.iter().zip(s) {
            assert!((got - want).abs() < 1e-2, "{fit:?}");
        }
    }
}
