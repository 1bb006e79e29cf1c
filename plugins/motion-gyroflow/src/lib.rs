//! # rotrack-motion-gyroflow
//!
//! Gyro-aided camera motion compensation, motion kind `gyroflow`: the gyroscope predicts the
//! frame-to-frame warp (either model of the `imu` kind: the paper's affine or the exact rotation
//! homography, [`rotrack_core::gyro`]), and a cheap image check measures what a gyro cannot see:
//! camera translation, a gyro scale error, a time offset.
//!
//! Per frame:
//! 1. the gyro is integrated over `[τ(k-1), τ(k)]`, `τ = t + time_offset_s (+ the online
//!    correction)`, rates `ω_cam = diag(s) R (ω_imu - b)` with the gyro scale `s`;
//! 2. a few background corners of the previous frame (one per cell of a grid of about
//!    `max_corners` cells, outside the detection boxes and a 2% border, picked by their
//!    structure tensor on a few candidates per cell: [`rotrack_imgproc::sparse`]) are tracked into
//!    this frame by Lucas-Kanade **seeded at their gyro-predicted positions**, over `max_level + 1`
//!    levels of a 2x2-box pyramid, on the image downscaled by `downscale`;
//! 3. the residual motion, predicted to tracked positions, is fitted robustly (IRLS, Tukey,
//!    [`fit::fit_residual`]): `residual = "translation-scale"` (default), `"similarity"` or
//!    `"affine"`; the warp is `residual ∘ gyro`.
//!
//! When fewer than `min_inliers` corners (or a fraction below `min_inlier_ratio` of the tracked
//! ones) agree, or the correction moves a corner of the image by more than `max_correction_px`
//! (crowd, blur, no texture, dark), the frame **falls back to the gyro warp** (never to the
//! identity), with a `tracing::warn!` and a count in [`GyroflowMotion::fallbacks`]
//! ([`GyroflowMotion::report`] gives the per-frame details, [`MotionCompensator::summary`] the
//! totals that `rotrack run` prints). A sequence with no IMU at all (no samples and no extrinsics)
//! runs image-only: the prediction is then the identity. A frame whose gyro cannot be integrated
//! (a gap) is predicted by the identity, counted in [`GyroflowMotion::gyro_failures`], which is
//! also what `failures()` (the role's count of frames left at the identity) returns.
//!
//! **Significance gate.** Even when the corners agree, the correction is applied only when it is
//! statistically called for: the gyro-only prediction's median residual over the fit's inliers
//! must exceed `gate_px` (well above the Lucas-Kanade noise and the parallax of a walking robot:
//! the simulated `walk` and `crowd` scenes reach medians of 1.5-1.6 px on single frames),
//! and the correction must cut it by at least the fraction `gate_gain`. Otherwise the frame keeps
//! the gyro warp; such frames are counted by [`GyroflowMotion::gated_frames`], not as failures.
//! When the gyro is right, the only image motion left is translation parallax, which the
//! rotation-only truth excludes: chasing it would add error.
//!
//! Optional online estimation (`[online] enabled = true`, [`online`]): the IMU-camera time offset
//! (a 1 ms grid search over `±max_offset_s`, as `rotrack calibrate` does offline:
//! [`rotrack_core::gyro_fit`]) and the per-axis gyro scale (least squares at that offset), over a
//! sliding window of frames from the image-measured rotations (gated frames included); the estimates are used for the next frames and reported ([`GyroflowMotion::report`]).
//! With online offset estimation on, the compensator asks the frame source for IMU samples up to
//! `max_offset_s + 10 ms` past each frame ([`MotionCompensator::imu_lookahead_s`]), so that a
//! later-shifted interval is integrated from real samples; where they have not arrived (a live
//! stream), the newest rate is held for that part.
//!
//! Config keys (defaults; numeric ranges, [`GYROFLOW_RANGES`] and the `[online]` table's, are checked
//! by `rotrack check` and when built, the error naming the key, the value and the range):
//!
//! | key | default | range | meaning |
//! |---|---|---|---|
//! | `model` | `"paper"` | `paper`, `rotation` | the gyro warp model, as for `imu` |
//! | `roll_origin`, `[axes]` | as `imu` | | the paper model's roll centre and axis mapping |
//! | `imu_to_camera`, `time_offset_s`, `gyro_bias`, `intrinsics` | unset | | override the frame's, as for `imu` |
//! | `gyro_scale` | unset | each in [0.1, 10] | gyro scale per camera axis; unset = the frame's (camera.toml `[imu] gyro_scale`, written by `rotrack calibrate --write`; 1 when absent) |
//! | `max_gap_s` | frame interval | > 0 | longest tolerated time without a sample |
//! | `downscale` | 2 | 1 to 16 | integer box downscale before tracking |
//! | `max_corners` | 160 | 4 to 2000 | grid cells (at most one corner each) |
//! | `corner_candidates` | 3 | 1 to 8 | candidates per cell side |
//! | `corner_min_eigen` | 4.0 | [0, 1e6] | smallest corner strength (mean min eigenvalue, intensity²/px²) |
//! | `mask_detections` | true | | keep corners out of the detection boxes |
//! | `win_size` | 9 | odd, 3 to 51 | Lucas-Kanade window side |
//! | `max_level` | 1 | 0 to 4 | pyramid levels above the base |
//! | `max_iters` | 8 | 1 to 100 | Lucas-Kanade steps per level |
//! | `epsilon` | 0.03 | [0, 10] | Lucas-Kanade step length to stop at, pixels |
//! | `residual` | `"translation-scale"` | `translation-scale`, `similarity`, `affine` | the residual model |
//! | `inlier_px` | 2.0 | (0, 100] | inlier distance, full-resolution pixels |
//! | `min_inliers` | 12 | 3 to 10000 | fewer agreeing corners fall back to the gyro |
//! | `min_inlier_ratio` | 0.4 | [0, 1] | a smaller inlier fraction falls back to the gyro |
//! | `max_correction_px` | 40 | (0, 10000] | a larger correction (at the image corners) falls back |
//! | `gate_px` | 2.0 | [0, 100] | the gyro-only median residual (px) the correction needs |
//! | `gate_gain` | 0.5 | [0, 1] | the fraction of it the correction must remove |
//! | `[online] enabled` | false | | estimate time offset and gyro scale online |
//! | `[online] window_frames` | 90 | 20 to 1000 | frames in the estimation window |
//! | `[online] max_offset_s` | 0.1 | (0, 1] | largest offset correction |
//! | `[online] min_rotation_deg` | 3.0 | [0, 360] | an axis turned less over the window keeps its scale |
//! | `[online] every_frames` | 10 | 1 to 1000 | frames between two offset searches |
//! | `[online] estimate_offset`, `estimate_scale` | true | | which to estimate |

mod config;
pub mod fit;
mod online;

use std::collections::VecDeque;

use rotrack_core::gyro::{gyro_warp, integrate_gyro};
use rotrack_core::gyro_fit::ImageRotation;
use rotrack_core::registry::BuildContext;
use rotrack_core::rotation::mat_mul;
use rotrack_core::{
    Affine2, Error, ImuSample, Intrinsics, MotionCompensator, MotionInput, Result, Warp,
};
use rotrack_imgproc::sparse::{
    grid_corners, half_pyramid, track_seeded, GridCornerParams, SeededLkParams,
};
use rotrack_imgproc::{frame_gray, FeatureMask, GrayImage};

pub use config::{GyroflowConfig, OnlineConfig, GYROFLOW_RANGES};
pub use fit::ResidualModel;

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

const NAME: &str = "motion gyroflow";

/// What happened on one frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameReport {
    /// The frame index.
    pub frame: u32,
    /// Whether the gyro predicted this frame.
    pub gyro: bool,
    /// Background corners of the previous frame.
    pub corners: usize,
    /// Corners tracked into this frame.
    pub tracked: usize,
    /// Corners that agree with the fitted residual.
    pub inliers: usize,
    /// Why the frame fell back to the gyro warp; `None` when the image check was applied.
    pub fallback: Option<String>,
    /// Whether the significance gate kept the gyro warp (the fit was fine, but not needed).
    pub gated: bool,
    /// Median distance, over the fit's inliers, between the gyro-predicted and the tracked
    /// positions (full-resolution pixels; 0 when nothing was fitted).
    pub gyro_residual_px: f64,
    /// The same median after the fitted correction.
    pub fit_residual_px: f64,
    /// The residual warp applied on top of the gyro prediction (identity on a fallback).
    pub residual: Affine2,
    /// The time offset in use (configured + online correction), seconds.
    pub time_offset_s: f64,
    /// The gyro scale in use per camera axis.
    pub gyro_scale: [f64; 3],
}

/// A frame's gyro prediction: `Ok(None)` without an IMU, `Ok(Some((warp, τ(k-1), τ(k))))`, or
/// why the gyro could not be integrated.
type GyroOutcome = std::result::Result<Option<(Warp, f64, f64)>, String>;

struct Previous {
    pyramid: Vec<GrayImage>,
    corners: Vec<[f32; 2]>,
}

/// Gyro-aided camera motion compensation; see the crate docs.
pub struct GyroflowMotion {
    cfg: GyroflowConfig,
    corner_params: Option<GridCornerParams>,
    lk: SeededLkParams,
    history: VecDeque<ImuSample>,
    /// The previous frame's time, IMU clock with the configured offset (no online correction).
    prev_tau: Option<f64>,
    /// The previous frame's downscaled size.
    size: Option<(usize, usize)>,
    previous: Option<Previous>,
    online: Option<online::OnlineEstimator>,
    /// The configured gyro scale, else the frame's.
    base_scale: [f64; 3],
    report: FrameReport,
    fallbacks: u64,
    gated: u64,
    /// Frames whose image correction was applied.
    corrected: u64,
    gyro_failures: u64,
    warned_no_imu: bool,
}

impl std::fmt::Debug for GyroflowMotion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GyroflowMotion")
            .field("config", &self.cfg)
            .field("report", &self.report)
            .field("fallbacks", &self.fallbacks)
            .finish()
    }
}

/// Full-resolution pixel of a downscaled one (pixel centres at integers).
#[inline]
fn up(q: [f32; 2], f: f64) -> [f64; 2] {
    let c = 0.5 / f - 0.5;
    [f * (q[0] as f64 - c), f * (q[1] as f64 - c)]
}

#[inline]
fn down(p: (f64, f64), f: f64) -> [f32; 2] {
    let c = 0.5 / f - 0.5;
    [(p.0 / f + c) as f32, (p.1 / f + c) as f32]
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `residual ∘ gyro`.
fn compose(residual: &Affine2, gyro: &Warp) -> Warp {
    match gyro {
        Warp::Affine(a) => Warp::Affine(residual.compose(a)),
        Warp::Homography(h) => {
            let r = &residual.m;
            let r3 = [r[0], r[1], [0.0, 0.0, 1.0]];
            Warp::Homography(mat_mul(&r3, h))
        }
    }
}

/// The rotation (camera axes, radians) that a warp implies at the principal point.
fn image_angles(w: &Warp, k: &Intrinsics) -> [f64; 3] {
    let (u, v) = w.apply(k.cx, k.cy);
    let a = w.local_affine(k.cx, k.cy);
    let roll = a.m[1][0].atan2(a.m[0][0]);
    [
        ((v - k.cy) / k.fy).atan(),
        -((u - k.cx) / k.fx).atan(),
        -roll,
    ]
}

impl GyroflowMotion {
    /// A compensator for `cfg`; an invalid config is an [`Error::Config`] naming the key.
    pub fn new(cfg: GyroflowConfig) -> Result<Self> {
        check(&cfg)?;
        let lk = SeededLkParams {
            win_size: cfg.win_size,
            max_level: cfg.max_level,
            max_iters: cfg.max_iters,
            epsilon: cfg.epsilon as f32,
            min_eigen: cfg.corner_min_eigen as f32 * 0.25,
        };
        let online = cfg.online.enabled.then(|| online::OnlineEstimator {
            window: cfg.online.window_frames,
            every: cfg.online.every_frames,
            max_offset_s: cfg.online.max_offset_s,
            min_rotation_rad: cfg.online.min_rotation_deg.to_radians(),
            estimate_offset: cfg.online.estimate_offset,
            estimate_scale: cfg.online.estimate_scale,
            delta: 0.0,
            scale: None,
            obs: VecDeque::new(),
            pushed: 0,
            updates: 0,
        });
        Ok(GyroflowMotion {
            base_scale: cfg.gyro.gyro_scale.unwrap_or([1.0; 3]),
            cfg,
            corner_params: None,
            lk,
            history: VecDeque::new(),
            prev_tau: None,
            size: None,
            previous: None,
            online,
            report: FrameReport::default(),
            fallbacks: 0,
            gated: 0,
            corrected: 0,
            gyro_failures: 0,
            warned_no_imu: false,
        })
    }

    /// What happened on the last frame (corners, inliers, fallback, the offset and scale in use).
    pub fn report(&self) -> &FrameReport {
        &self.report
    }

    /// Frames that fell back to the gyro warp because the image check failed (too few corners
    /// agree, too large a correction).
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Frames where the significance gate kept the gyro warp (not counted as fallbacks).
    pub fn gated_frames(&self) -> u64 {
        self.gated
    }

    /// Frames whose gyro could not be integrated (predicted by the identity instead).
    pub fn gyro_failures(&self) -> u64 {
        self.gyro_failures
    }

    /// The time offset in use: configured (or the frame's) plus the online correction. `None`
    /// before the first frame with an IMU.
    pub fn time_offset_s(&self) -> Option<f64> {
        self.prev_tau.map(|_| self.report.time_offset_s)
    }

    /// The gyro scale in use per camera axis.
    pub fn gyro_scale(&self) -> [f64; 3] {
        self.online
            .as_ref()
            .and_then(|o| o.scale)
            .unwrap_or(self.base_scale)
    }

    fn delta(&self) -> f64 {
        self.online.as_ref().map_or(0.0, |o| o.delta)
    }

    /// Adds new samples (repeats and non-finite ones skipped) and drops those no longer needed.
    fn merge(&mut self, samples: &[ImuSample], tau: f64) {
        for s in samples {
            if !(s.t.is_finite() && s.gyro.iter().all(|v| v.is_finite())) {
                continue;
            }
            if self.history.back().is_none_or(|l| s.t > l.t) {
                self.history.push_back(*s);
            }
        }
        let mut keep_from = tau - 0.2 - self.delta().abs();
        if let Some(t) = self.online.as_ref().and_then(|o| o.oldest_needed()) {
            keep_from = keep_from.min(t);
        }
        let n = self
            .history
            .partition_point(|s| s.t < keep_from)
            .saturating_sub(1);
        self.history.drain(..n);
    }

    /// The gyro warp of this frame: `Ok(None)` when the sequence has no IMU, `Err` for a frame
    /// whose gyro cannot be integrated (the reason).
    fn gyro_prediction(&mut self, input: &MotionInput<'_>) -> Result<GyroOutcome> {
        let frame = input.frame;
        let ext = frame.imu_extrinsics;
        let Some(r) = self.cfg.gyro.imu_to_camera.or(ext.map(|e| e.imu_to_camera)) else {
            if !frame.imu.is_empty() {
                return Err(Error::frame(
                    frame.index,
                    format!("{NAME}: the frame has IMU samples but no IMU extrinsics, and `imu_to_camera` is not configured"),
                ));
            }
            if !self.warned_no_imu {
                self.warned_no_imu = true;
                tracing::warn!(
                    frame = frame.index,
                    "{NAME}: the sequence has no IMU; running image-only (identity prediction)"
                );
            }
            return Ok(Ok(None));
        };
        let k = self
            .cfg
            .gyro
            .intrinsics
            .or(frame.intrinsics)
            .ok_or_else(|| {
                Error::frame(
                    frame.index,
                    format!("{NAME}: the frame has no intrinsics and none are configured"),
                )
            })?;
        let offset = self
            .cfg
            .gyro
            .time_offset_s
            .or(ext.map(|e| e.time_offset_s))
            .unwrap_or(0.0);
        self.base_scale = self
            .cfg
            .gyro
            .gyro_scale
            .or(ext.map(|e| e.gyro_scale))
            .unwrap_or([1.0; 3]);
        if let Some(o) = self.online.as_mut() {
            // The online estimate starts from the calibrated (or configured) scale.
            o.scale.get_or_insert(self.base_scale);
        }
        let tau = frame.timestamp + offset;
        if !tau.is_finite() {
            return Err(Error::frame(
                frame.index,
                format!("{NAME}: timestamp {} is not finite", frame.timestamp),
            ));
        }
        self.merge(&frame.imu, tau);
        self.report.time_offset_s = offset + self.delta();
        let Some(prev) = self.prev_tau.replace(tau) else {
            return Ok(Ok(Some((Warp::IDENTITY, tau, tau))));
        };
        if tau <= prev {
            return Ok(Err(format!(
                "frame time (IMU clock {tau} s) does not increase over the previous {prev} s"
            )));
        }
        let scale = self.gyro_scale();
        let scaled = [0, 1, 2].map(|i| r[i].map(|v| v * scale[i]));
        let bias = self.cfg.gyro.gyro_bias.unwrap_or([0.0; 3]);
        let d = self.delta();
        let max_gap = self.cfg.gyro.max_gap_s.unwrap_or(tau - prev) + d.abs();
        let samples = self.history.make_contiguous();
        match integrate_gyro(samples, prev + d, tau + d, &scaled, &bias, max_gap) {
            Ok(rot) => Ok(Ok(Some((
                gyro_warp(
                    &rot,
                    &k,
                    self.cfg.gyro.model,
                    &self.cfg.gyro.axes,
                    self.cfg.gyro.roll_origin,
                ),
                prev,
                tau,
            )))),
            Err(e) => Ok(Err(e.to_string())),
        }
    }

    /// The residual warp that the tracked corners show on top of `pred` (the one to apply, and
    /// the one the online estimator measures the rotation from: a similarity fit when the applied
    /// model cannot see roll), or why there is none.
    fn refine(
        &self,
        prev: &Previous,
        cur: &[GrayImage],
        pred: &Warp,
        full: (f64, f64),
        report: &mut FrameReport,
    ) -> std::result::Result<(Affine2, Affine2), String> {
        report.gyro_residual_px = 0.0;
        report.fit_residual_px = 0.0;
        let f = self.cfg.downscale as f64;
        report.corners = prev.corners.len();
        if prev.corners.len() < self.cfg.min_inliers {
            return Err(format!(
                "only {} background corners (need {})",
                prev.corners.len(),
                self.cfg.min_inliers
            ));
        }
        let seeds: Vec<[f32; 2]> = prev
            .corners
            .iter()
            .map(|&q| {
                let p = up(q, f);
                down(pred.apply(p[0], p[1]), f)
            })
            .collect();
        let tracked = track_seeded(&prev.pyramid, cur, &prev.corners, &seeds, &self.lk);
        let (mut pr, mut ob) = (Vec::new(), Vec::new());
        for (s, t) in seeds.iter().zip(&tracked) {
            if let Some(t) = t {
                pr.push(up(*s, f));
                ob.push(up(*t, f));
            }
        }
        report.tracked = pr.len();
        if pr.len() < self.cfg.min_inliers {
            return Err(format!(
                "only {} of {} corners tracked",
                pr.len(),
                prev.corners.len()
            ));
        }
        let (w, h) = full;
        let fit = fit::fit_residual(
            &pr,
            &ob,
            self.cfg.residual,
            [w / 2.0, h / 2.0],
            w.max(h) / 2.0,
            self.cfg.inlier_px,
        )
        .ok_or_else(|| format!("no residual fit from {} tracked corners", pr.len()))?;
        report.inliers = fit.inliers;
        let (mut r0, mut r1) = (Vec::new(), Vec::new());
        for (p, o) in pr.iter().zip(&ob) {
            let (u, v) = fit.warp.apply(p[0], p[1]);
            let e1 = (o[0] - u).hypot(o[1] - v);
            if e1 < self.cfg.inlier_px {
                r0.push((o[0] - p[0]).hypot(o[1] - p[1]));
                r1.push(e1);
            }
        }
        if !r0.is_empty() {
            report.gyro_residual_px = median(&mut r0);
            report.fit_residual_px = median(&mut r1);
        }
        if fit.inliers < self.cfg.min_inliers
            || (fit.inliers as f64) < self.cfg.min_inlier_ratio * pr.len() as f64
        {
            return Err(format!(
                "only {} of {} tracked corners agree",
                fit.inliers,
                pr.len()
            ));
        }
        let worst = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
            .iter()
            .map(|&(x, y)| {
                let (u, v) = fit.warp.apply(x, y);
                (u - x).hypot(v - y)
            })
            .fold(0.0, f64::max);
        if worst > self.cfg.max_correction_px {
            return Err(format!(
                "the correction moves an image corner by {worst:.1} px (limit {})",
                self.cfg.max_correction_px
            ));
        }
        // The online scale estimate needs the roll too, which a translation-scale fit cannot see.
        let measure = match (&self.online, self.cfg.residual) {
            (Some(o), ResidualModel::TranslationScale) if o.estimate_scale => fit::fit_residual(
                &pr,
                &ob,
                ResidualModel::Similarity,
                [w / 2.0, h / 2.0],
                w.max(h) / 2.0,
                self.cfg.inlier_px,
            )
            .map_or(fit.warp, |s| s.warp),
            _ => fit.warp,
        };
        Ok((fit.warp, measure))
    }
}

impl MotionCompensator for GyroflowMotion {
    fn estimate(&mut self, input: &MotionInput<'_>) -> Result<Warp> {
        let frame = input.frame;
        let ds = self.cfg.downscale as usize;
        let gray = frame_gray(input, ds, NAME)?;
        let size = (gray.width, gray.height);
        if let Some(prev) = self.size.filter(|s| *s != size) {
            return Err(Error::frame(
                frame.index,
                format!("{NAME}: frame size {size:?} differs from the previous {prev:?}"),
            ));
        }
        self.size = Some(size);
        let pyramid = half_pyramid(gray, self.cfg.max_level);
        let mut report = FrameReport {
            frame: frame.index,
            residual: Affine2::IDENTITY,
            ..Default::default()
        };
        let gyro = self.gyro_prediction(input)?;
        report.time_offset_s = self.report.time_offset_s;
        report.gyro_scale = self.gyro_scale();
        let (pred, interval) = match gyro {
            Ok(Some((w, t0, t1))) => {
                report.gyro = true;
                (w, Some((t0, t1)))
            }
            Ok(None) => (Warp::IDENTITY, None),
            Err(why) => {
                self.gyro_failures += 1;
                tracing::warn!(
                    frame = frame.index,
                    "{NAME}: {why}; predicting the identity"
                );
                (Warp::IDENTITY, None)
            }
        };
        let full = (
            (size.0 * ds).max(frame.width as usize) as f64,
            (size.1 * ds).max(frame.height as usize) as f64,
        );
        let full = if frame.width > 0 && frame.height > 0 {
            (frame.width as f64, frame.height as f64)
        } else {
            full
        };
        let mut measured = None;
        let warp = match self.previous.take() {
            None => Warp::IDENTITY,
            Some(prev) => {
                let r = self.refine(&prev, &pyramid, &pred, full, &mut report);
                match r {
                    Ok((res, measure)) => {
                        measured = Some(compose(&measure, &pred));
                        // The significance gate: a correction the corners do not clearly call
                        // for (parallax, LK noise) is not applied; the gyro is kept.
                        let g = report.gyro_residual_px;
                        let significant = !report.gyro
                            || (g > self.cfg.gate_px
                                && report.fit_residual_px <= (1.0 - self.cfg.gate_gain) * g);
                        if significant {
                            report.residual = res;
                            self.corrected += 1;
                            compose(&res, &pred)
                        } else {
                            report.gated = true;
                            self.gated += 1;
                            pred
                        }
                    }
                    Err(why) => {
                        self.fallbacks += 1;
                        tracing::warn!(
                            frame = frame.index,
                            "{NAME}: {why}; using the gyro warp alone"
                        );
                        report.fallback = Some(why);
                        pred
                    }
                }
            }
        };
        // Corners for the next frame, outside this frame's boxes and a 2% border.
        let params = *self.corner_params.get_or_insert_with(|| {
            let n = self.cfg.max_corners as f64;
            let aspect = size.0 as f64 / size.1.max(1) as f64;
            let cols = (n * aspect).sqrt().round().max(1.0) as usize;
            let rows = (self.cfg.max_corners / cols).max(1);
            GridCornerParams {
                cells: (cols, rows),
                candidates: self.cfg.corner_candidates,
                half: 2,
                min_eigen: self.cfg.corner_min_eigen as f32,
            }
        });
        let dets = if self.cfg.mask_detections {
            input.detections
        } else {
            &[]
        };
        let mask = FeatureMask::for_frame(size.0, size.1, 0.02, dets, ds as f64);
        let corners = grid_corners(&pyramid[0], Some(&mask), &params);
        self.previous = Some(Previous { pyramid, corners });
        // Online estimation from the frames whose corners gave a fit (gated or not).
        if let (Some((t0, t1)), Some(m), Some(k)) = (
            interval.filter(|(a, b)| b > a),
            measured,
            self.cfg.gyro.intrinsics.or(frame.intrinsics),
        ) {
            let r = self
                .cfg
                .gyro
                .imu_to_camera
                .or(frame.imu_extrinsics.map(|e| e.imu_to_camera));
            if let (Some(est), Some(r)) = (self.online.as_mut(), r) {
                est.push(ImageRotation {
                    t0,
                    t1,
                    angles: image_angles(&m, &k),
                });
                if est.update(self.history.make_contiguous(), &r) {
                    tracing::debug!(
                        frame = frame.index,
                        offset_s = est.delta,
                        scale = ?est.scale,
                        "{NAME}: online estimate"
                    );
                }
                report.gyro_scale = est.scale.unwrap_or(self.base_scale);
            }
        }
        if report.fallback.is_some() || self.report.frame == 0 {
            tracing::debug!(frame = frame.index, ?report, "{NAME}");
        }
        self.report = report;
        Ok(warp)
    }

    fn needs_color(&self) -> bool {
        true
    }

    /// Frames predicted by the identity: those whose gyro could not be integrated (fallbacks to
    /// the gyro warp are [`GyroflowMotion::fallbacks`]).
    fn failures(&self) -> u64 {
        self.gyro_failures
    }

    /// `gyroflow: N frames: C corrected, G kept the gyro (gate), F fell back to the gyro[, X
    /// without a gyro]; [online: time offset .. ms (configured .. ms), gyro scale [..]]`.
    fn summary(&self) -> Option<String> {
        // Every frame after the first is corrected, gated or a fallback.
        let frames = self.corrected + self.gated + self.fallbacks;
        let mut s = format!(
            "gyroflow: {frames} frames: {} corrected by the image check, {} kept the gyro warp (gate), {} fell back to the gyro",
            self.corrected, self.gated, self.fallbacks
        );
        if self.gyro_failures > 0 {
            s += &format!(", {} without a usable gyro", self.gyro_failures);
        }
        if let Some(o) = self.online.as_ref().filter(|o| o.updates > 0) {
            let t = self.report.time_offset_s;
            let scale = self.gyro_scale();
            s += &format!(
                "; online estimate: time offset {:+.1} ms (configured {:+.1} ms), gyro scale [{:.3}, {:.3}, {:.3}]",
                t * 1e3,
                (t - o.delta) * 1e3,
                scale[0],
                scale[1],
                scale[2]
            );
        }
        Some(s)
    }

    /// With online offset estimation, the largest correction it may apply (plus a margin of
    /// 10 ms), so that a later-shifted interval still has its samples; 0 otherwise.
    fn imu_lookahead_s(&self) -> f64 {
        let o = &self.cfg.online;
        if o.enabled && o.estimate_offset {
            o.max_offset_s + 0.01
        } else {
            0.0
        }
    }
}

fn check(cfg: &GyroflowConfig) -> Result<()> {
    cfg.validate().map_err(|message| Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message,
    })
}

fn build(cfg: GyroflowConfig, _ctx: &BuildContext) -> Result<Box<dyn MotionCompensator>> {
    Ok(Box::new(GyroflowMotion::new(cfg)?))
}

rotrack_core::register_component! {
    role: dyn MotionCompensator,
    kind: "gyroflow",
    summary: "gyro-aided CMC: the gyro's warp checked and corrected by a few background corners tracked from their gyro-predicted positions; falls back to the gyro",
    config: GyroflowConfig,
    ranges: GYROFLOW_RANGES,
    validate: check,
    build: build,
}

#[cfg(test)]
mod tests;
