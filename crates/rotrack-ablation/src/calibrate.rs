//! IMU-camera calibration from a recorded sequence: time offset, gyro scale and axis signs.
//!
//! Image-based camera motion compensation (any registered image CMC kind, `sof` by default) measures
//! the image motion of every frame; for a camera rotating by small angles `(θx, θy, θz)` (camera axes:
//! x right, y down, z forward) the principal point moves by `Δu ≈ -fx·θy`, `Δv ≈ +fy·θx` and the image
//! rolls by `-θz`. So each frame gives image angles `b_k = (atan(Δv/fy), -atan(Δu/fx), -roll)`.
//! The gyro, rotated into the camera frame, integrated over `[t_{k-1} + δ, t_k + δ]`, predicts
//! `a_k(δ)`. For each candidate clock offset `δ` (a grid, then a parabolic refinement) every axis is
//! fitted by least squares `b = s·a + c·Δt` (scale `s`, whose sign is the axis sign, and a bias term
//! `c` absorbing a constant gyro bias), solved in closed form (`rotrack_core::gyro_fit`, the search `motion-gyroflow` also runs online); the offset with the smallest total
//! residual wins.
//!
//! Robot translation also moves the image; it is treated as noise, so sequences with mostly
//! rotational motion (a shaking or turning robot) calibrate best.

use std::path::Path;

use rotrack_core::gyro_fit::{fit_offset_scale, GyroIntegral};
use rotrack_core::registry::BuildContext;
use rotrack_core::{ImuSample, MotionCompensator, MotionInput, Warp};
use rotrack_io::{open_sequence_with, FrameSource};

use crate::error::{AblationError, Result};

/// Options of [`calibrate_sequence`].
#[derive(Debug, Clone)]
pub struct CalibrationOptions {
    /// The image-based motion compensator kind (`sof`, `orb`, `ecc`).
    pub method: String,
    /// Offsets searched: `[-max_offset_s, +max_offset_s]`.
    pub max_offset_s: f64,
    /// Grid step of the search.
    pub step_s: f64,
    /// Which topics of a recording to read (folders ignore it).
    pub topics: rotrack_io::recording::SourceOptions,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            method: "sof".into(),
            max_offset_s: 0.1,
            step_s: 0.001,
            topics: Default::default(),
        }
    }
}

/// The estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// IMU time minus camera time for the same event, seconds (`time_offset_s` of camera.toml).
    pub time_offset_s: f64,
    /// Gyro scale per camera axis (magnitude of the fitted slope; 1 for a correct gyro).
    pub gyro_scale: [f64; 3],
    /// Sign per camera axis (-1 where the configured IMU-to-camera rotation has the axis flipped).
    pub axis_signs: [i8; 3],
    /// RMS residual of the fit in degrees per frame.
    pub residual_deg: f64,
    /// Frame pairs used.
    pub frames: usize,
    /// 95 % interval of `time_offset_s` (block bootstrap over frames, see [`BOOTSTRAP_RUNS`]).
    pub offset_ci: (f64, f64),
    /// 95 % interval of each `gyro_scale` component.
    pub scale_ci: [(f64, f64); 3],
}

impl Calibration {
    /// Whether the 95 % interval of axis `i`'s gyro scale contains 1 (the scale is not
    /// distinguishable from a correct gyro's).
    pub fn scale_is_one(&self, i: usize) -> bool {
        let (lo, hi) = self.scale_ci[i];
        lo <= 1.0 && 1.0 <= hi
    }
}

/// Bootstrap resamples behind the intervals: the frames are resampled in blocks of
/// [`BOOTSTRAP_BLOCK`] consecutive frames (image motion is correlated from frame to frame) and the
/// fit is repeated about the estimate; the intervals are the 2.5 and 97.5 percentiles.
pub const BOOTSTRAP_RUNS: usize = 200;
/// Frames per bootstrap block.
pub const BOOTSTRAP_BLOCK: usize = 10;

pub use rotrack_core::gyro_fit::ImageRotation;

/// The image angles a warp implies (see the module docs).
pub fn image_angles(w: &Warp, fx: f64, fy: f64, cx: f64, cy: f64) -> [f64; 3] {
    let a = w.local_affine(cx, cy);
    let (u, v) = w.apply(cx, cy);
    let roll = a.m[1][0].atan2(a.m[0][0]);
    [((v - cy) / fy).atan(), -((u - cx) / fx).atan(), -roll]
}

/// Fits offset, scale and signs to image rotations and gyro samples (IMU clock) with the given
/// IMU-to-camera rotation.
pub fn fit(
    image: &[ImageRotation],
    imu: &[ImuSample],
    imu_to_camera: &[[f64; 3]; 3],
    opts: &CalibrationOptions,
) -> Result<Calibration> {
    if imu.len() < 2 {
        return Err(AblationError::Calibration(
            "fewer than 2 IMU samples".into(),
        ));
    }
    let gi = GyroIntegral::new(imu, imu_to_camera);
    // At least 10 frames covered by the gyro at every candidate offset.
    let f = fit_offset_scale(image, &gi, opts.max_offset_s, opts.step_s, 10).ok_or_else(|| {
        AblationError::Calibration("no offset leaves 10 frames covered by IMU samples".into())
    })?;
    let (offset_ci, scale_ci) = bootstrap(image, &gi, f.offset_s, opts);
    Ok(Calibration {
        time_offset_s: f.offset_s,
        gyro_scale: f.scale.map(f64::abs),
        axis_signs: f.scale.map(|s| if s < 0.0 { -1 } else { 1 }),
        residual_deg: f.cost.sqrt().to_degrees(),
        frames: f.frames,
        offset_ci,
        scale_ci,
    })
}

/// The 95 % intervals of the offset and of each scale magnitude by a moving-block bootstrap of
/// the frames (a fixed seed: the same sequence gives the same intervals). Each resample is
/// fitted on the grid within 20 ms of the estimate (the global search found the basin).
fn bootstrap(
    image: &[ImageRotation],
    gi: &GyroIntegral,
    offset_s: f64,
    opts: &CalibrationOptions,
) -> ((f64, f64), [(f64, f64); 3]) {
    let n = image.len();
    let mut offsets = Vec::with_capacity(BOOTSTRAP_RUNS);
    let mut scales: [Vec<f64>; 3] = Default::default();
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = |below: usize| {
        // splitmix64
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) % below as u64) as usize
    };
    let block = BOOTSTRAP_BLOCK.min(n.max(1));
    let starts = n.saturating_sub(block) + 1;
    let mut sample = Vec::with_capacity(n + block);
    for _ in 0..BOOTSTRAP_RUNS {
        sample.clear();
        while sample.len() < n {
            let s = next(starts);
            sample.extend_from_slice(&image[s..s + block]);
        }
        sample.truncate(n);
        let lo = offset_s - 0.02;
        let hi = offset_s + 0.02;
        let step = opts.step_s.max(1e-4);
        if let Some(f) = rotrack_core::gyro_fit::fit_offset_scale_in(&sample, gi, lo, hi, step, 10)
        {
            offsets.push(f.offset_s);
            for (v, s) in scales.iter_mut().zip(f.scale) {
                v.push(s.abs());
            }
        }
    }
    let ci = |v: &mut Vec<f64>| -> (f64, f64) {
        if v.is_empty() {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        (at(0.025), at(0.975))
    };
    let offset_ci = ci(&mut offsets);
    let [mut a, mut b, mut c] = scales;
    (offset_ci, [ci(&mut a), ci(&mut b), ci(&mut c)])
}

/// Calibrates a sequence with an IMU (an RGB-D + IMU folder, docs/FORMAT.md, or a recording)
/// with image-based CMC of kind `opts.method`.
pub fn calibrate_sequence(path: &Path, opts: &CalibrationOptions) -> Result<Calibration> {
    calibrate_sequence_with_progress(path, opts, &mut |_, _| {})
}

/// [`calibrate_sequence`], calling `progress(frames done, frames in the sequence)` after each
/// frame's image motion (for a progress bar).
pub fn calibrate_sequence_with_progress(
    path: &Path,
    opts: &CalibrationOptions,
    progress: &mut dyn FnMut(u32, u32),
) -> Result<Calibration> {
    let mut source: Box<dyn FrameSource> = open_sequence_with(path, &opts.topics)?;
    calibrate_source_with_progress(source.as_mut(), opts, progress)
}

/// Calibrates an opened frame source: its intrinsics and IMU rotation come from the frames, the
/// IMU stream from [`FrameSource::all_imu`].
pub fn calibrate_source(
    source: &mut dyn FrameSource,
    opts: &CalibrationOptions,
) -> Result<Calibration> {
    calibrate_source_with_progress(source, opts, &mut |_, _| {})
}

/// [`calibrate_source`] with a progress callback (see [`calibrate_sequence_with_progress`]).
pub fn calibrate_source_with_progress(
    source: &mut dyn FrameSource,
    opts: &CalibrationOptions,
    progress: &mut dyn FnMut(u32, u32),
) -> Result<Calibration> {
    let total = source.info().seq_length;
    let name = source.dir().display().to_string();
    let no_imu = || {
        rotrack_core::Error::component(
            "calibrate",
            format!("{name} has no IMU samples: calibration needs a gyroscope"),
        )
    };
    let imu = source.all_imu()?.ok_or_else(no_imu)?;
    let ctx = BuildContext::new(format!("calibrate --method {}", opts.method));
    let mut table = toml::Table::new();
    table.insert("kind".into(), toml::Value::String(opts.method.clone()));
    let mut cmc: Box<dyn MotionCompensator> =
        ctx.build::<dyn MotionCompensator>(&table, "motion")?;
    let mut rows = Vec::new();
    let mut prev_t: Option<f64> = None;
    let mut camera: Option<(rotrack_core::Intrinsics, rotrack_core::ImuExtrinsics)> = None;
    while let Some(frame) = source.next_frame(cmc.needs_color()) {
        let frame = frame?;
        let (k, _) = match camera {
            Some(c) => c,
            None => {
                let k = frame.intrinsics.ok_or_else(|| {
                    rotrack_core::Error::frame(
                        frame.index,
                        "calibration needs the colour intrinsics",
                    )
                })?;
                let e = frame.imu_extrinsics.ok_or_else(no_imu)?;
                *camera.insert((k, e))
            }
        };
        let warp = cmc.estimate(&MotionInput {
            frame: &frame,
            detections: &[],
        })?;
        if let Some(t0) = prev_t {
            rows.push(ImageRotation {
                t0,
                t1: frame.timestamp,
                angles: image_angles(&warp, k.fx, k.fy, k.cx, k.cy),
            });
        }
        prev_t = Some(frame.timestamp);
        progress(frame.index, total);
    }
    if cmc.failures() > 0 {
        tracing::warn!(
            failures = cmc.failures(),
            "image CMC failed on some frames; they count as no motion"
        );
    }
    let (_, ext) = camera.ok_or_else(|| {
        rotrack_core::Error::component("calibrate", format!("{name} has no frames"))
    })?;
    fit(&rows, &imu, &ext.imu_to_camera, opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic gyro signal and the image angles it causes with a known offset, scale and sign.
    #[test]
    fn recovers_offset_scale_and_sign() {
        let rate = 200.0;
        let omega = |t: f64| {
            [
                0.3 * (2.0 * t).sin(),
                0.2 * (3.1 * t + 1.0).sin(),
                0.1 * (1.3 * t).cos(),
            ]
        };
        let imu: Vec<ImuSample> = (0..(12.0 * rate) as usize)
            .map(|i| {
                let t = i as f64 / rate;
                let w = omega(t);
                // The IMU's y axis is flipped relative to the configured rotation, and z reads 5% low.
                ImuSample {
                    t,
                    gyro: [w[0], -w[1], 0.95 * w[2]],
                    accel: [0.0; 3],
                }
            })
            .collect();
        let true_offset = 0.04;
        let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        // Image angles: the true rotation over each frame interval (camera clock = IMU clock - offset).
        let gi_true = GyroIntegral::new(
            &imu.iter()
                .map(|s| ImuSample {
                    gyro: omega(s.t),
                    ..*s
                })
                .collect::<Vec<_>>(),
            &eye,
        );
        let rows: Vec<ImageRotation> = (1..300)
            .map(|k| {
                let (t0, t1) = (0.5 + (k - 1) as f64 / 30.0, 0.5 + k as f64 / 30.0);
                ImageRotation {
                    t0,
                    t1,
                    angles: gi_true.between(t0 + true_offset, t1 + true_offset),
                }
            })
            .collect();
        let c = fit(&rows, &imu, &eye, &CalibrationOptions::default()).unwrap();
        assert!((c.time_offset_s - true_offset).abs() < 0.002, "{c:?}");
        assert_eq!(c.axis_signs, [1, -1, 1], "{c:?}");
        assert!(
            (c.gyro_scale[0] - 1.0).abs() < 0.02 && (c.gyro_scale[2] - 1.0 / 0.95).abs() < 0.02,
            "{c:?}"
        );
        // Noisy image angles: the intervals hold the true values; x and y contain 1, z (5% low,
        // so a scale of 1/0.95) does not.
        let mut noise: u64 = 7;
        let noisy: Vec<ImageRotation> = rows
            .iter()
            .map(|r| {
                let mut a = r.angles;
                for v in &mut a {
                    noise = noise
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    *v += ((noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-3;
                }
                ImageRotation { angles: a, ..*r }
            })
            .collect();
        let c = fit(&noisy, &imu, &eye, &CalibrationOptions::default()).unwrap();
        let (lo, hi) = c.offset_ci;
        assert!(
            lo <= true_offset + 1e-3 && true_offset - 1e-3 <= hi,
            "{c:?}"
        );
        assert!(c.scale_is_one(0) && c.scale_is_one(1), "{c:?}");
        assert!(!c.scale_is_one(2), "{c:?}");
        let (lo, hi) = c.scale_ci[2];
        assert!(
            lo <= 1.0 / 0.95 && 1.0 / 0.95 <= hi && hi - lo < 0.2,
            "{c:?}"
        );
    }

    #[test]
    fn image_angles_follow_the_camera_convention() {
        // Pan right by θy: the image moves left, Δu = -fx tan θy.
        let (fx, fy, cx, cy) = (615.0, 615.0, 320.0, 240.0);
        let th: f64 = 0.01;
        let w = Warp::Affine(rotrack_core::Affine2::translation(
            -fx * th.tan(),
            fy * (2.0 * th).tan(),
        ));
        let a = image_angles(&w, fx, fy, cx, cy);
        assert!((a[1] - th).abs() < 1e-9 && (a[0] - 2.0 * th).abs() < 1e-9 && a[2].abs() < 1e-12);
    }
}
