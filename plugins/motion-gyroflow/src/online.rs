//! Online estimation of the IMU-camera time offset and the per-axis gyro scale from the frames'
//! image-measured rotations, over a sliding window of frames.
//!
//! Each accepted frame `k` contributes its camera interval `[t(k-1), t(k)]` and the rotation its
//! final warp implies, `b_k` (camera axes: `θx = atan(Δv / fy)`, `θy = -atan(Δu / fx)`,
//! `θz = -roll`, `(Δu, Δv)` the shift of the principal point). The gyro, rotated into the camera
//! frame, integrated over the interval moved by the current offset estimate `δ`, gives `a_k(δ)`;
//! to first order `a_k(δ + Δ) = a_k(δ) + Δ (ω(τ_k) - ω(τ_{k-1}))`. Per update one Gauss-Newton step
//! of the least-squares problem `b_ik = s_i (a_ik + Δ dω_ik) + c_i` over the window (axes `i`,
//! scales `s_i`, offsets `c_i` absorbing a gyro bias, one common `Δ`) is taken; `δ` moves by `Δ`
//! (at most 10 ms per update, within `±max_offset_s`), each scale is taken where its axis turned
//! enough over the window. Frames whose shifted interval is not yet covered by gyro samples wait.

use std::collections::VecDeque;

use rotrack_core::gyro::integrate_gyro;
use rotrack_core::rotation::{mat_vec, Mat3};
use rotrack_core::ImuSample;

use crate::fit::solve_normal;

/// One frame's image measurement.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Observation {
    /// The interval's ends, IMU clock with the configured offset (camera time + offset).
    pub t0: f64,
    pub t1: f64,
    /// The image-measured rotation, camera axes, radians.
    pub b: [f64; 3],
}

/// The estimator's state.
#[derive(Debug, Clone)]
pub(crate) struct OnlineEstimator {
    pub window: usize,
    pub max_offset_s: f64,
    pub min_rotation_rad: f64,
    pub estimate_offset: bool,
    pub estimate_scale: bool,
    /// The offset correction on top of the configured offset, seconds.
    pub delta: f64,
    /// The gyro scale per camera axis.
    pub scale: [f64; 3],
    pub obs: VecDeque<Observation>,
    pub updates: u64,
}

/// The camera-frame rate at `t`, linear between samples; `None` outside the samples.
fn rate_at(samples: &[ImuSample], t: f64, r: &Mat3, bias: &[f64; 3]) -> Option<[f64; 3]> {
    let i = samples.partition_point(|s| s.t <= t);
    if i == 0 || i >= samples.len() {
        return None;
    }
    let (a, b) = (&samples[i - 1], &samples[i]);
    let f = (t - a.t) / (b.t - a.t);
    let w = [0, 1, 2].map(|k| a.gyro[k] + f * (b.gyro[k] - a.gyro[k]) - bias[k]);
    Some(mat_vec(r, &w))
}

impl OnlineEstimator {
    /// Adds a frame's observation (dropping the oldest beyond the window).
    pub fn push(&mut self, o: Observation) {
        self.obs.push_back(o);
        while self.obs.len() > self.window {
            self.obs.pop_front();
        }
    }

    /// The oldest IMU time the estimator still needs.
    pub fn oldest_needed(&self) -> Option<f64> {
        self.obs.front().map(|o| o.t0 - self.max_offset_s - 0.05)
    }

    /// One Gauss-Newton step over the window, with the gyro `samples` (increasing in time),
    /// the IMU-to-camera rotation `r` (unscaled) and the bias. Returns whether it updated.
    pub fn update(&mut self, samples: &[ImuSample], r: &Mat3, bias: &[f64; 3]) -> bool {
        if samples.len() < 2 || self.obs.len() < self.window.min(20) {
            return false;
        }
        let (first, last) = (samples[0].t, samples[samples.len() - 1].t);
        let mut rows: Vec<([f64; 3], [f64; 3], [f64; 3])> = Vec::with_capacity(self.obs.len());
        for o in &self.obs {
            let (t0, t1) = (o.t0 + self.delta, o.t1 + self.delta);
            if t0 <= first || t1 >= last {
                continue;
            }
            let Ok(rot) = integrate_gyro(samples, t0, t1, r, bias, f64::INFINITY) else {
                continue;
            };
            let (Some(w0), Some(w1)) =
                (rate_at(samples, t0, r, bias), rate_at(samples, t1, r, bias))
            else {
                continue;
            };
            let dw = [0, 1, 2].map(|i| w1[i] - w0[i]);
            rows.push((rot.angles, dw, o.b));
        }
        if rows.len() < 15 {
            return false;
        }
        // Unknowns: s_x, s_y, s_z, c_x, c_y, c_z, Δ.
        let excited: [bool; 3] = [0, 1, 2].map(|i| {
            rows.iter().map(|(a, _, _)| a[i] * a[i]).sum::<f64>().sqrt() >= self.min_rotation_rad
        });
        let mut ata = [[0.0; 7]; 7];
        let mut atb = [0.0; 7];
        for (a, dw, b) in &rows {
            for i in 0..3 {
                let mut j = [0.0; 7];
                j[i] = a[i];
                j[3 + i] = 1.0;
                j[6] = if self.estimate_offset {
                    self.scale[i] * dw[i]
                } else {
                    0.0
                };
                // A fixed scale enters the right-hand side.
                let mut rhs = b[i];
                if !(self.estimate_scale && excited[i]) {
                    j[i] = 0.0;
                    rhs -= self.scale[i] * a[i];
                }
                for p in 0..7 {
                    for q in 0..7 {
                        ata[p][q] += j[p] * j[q];
                    }
                    atb[p] += j[p] * rhs;
                }
            }
        }
        // Pin the unknowns that are not estimated (zero rows) to keep the system regular.
        for (p, row) in ata.iter_mut().enumerate() {
            if row[p] == 0.0 {
                row[p] = 1.0;
            }
        }
        let Some(x) = solve_normal(&ata, &atb, 7) else {
            return false;
        };
        if self.estimate_scale {
            for i in 0..3 {
                if excited[i] && x[i].is_finite() {
                    self.scale[i] = x[i].clamp(0.5, 2.0);
                }
            }
        }
        if self.estimate_offset && x[6].is_finite() {
            let step = x[6].clamp(-0.01, 0.01);
            self.delta = (self.delta + step).clamp(-self.max_offset_s, self.max_offset_s);
        }
        self.updates += 1;
        true
    }
}
