//! RMC cost per frame: 200 Hz gyro, 30 fps camera, per-frame IMU windows as the RGB-D reader gives
//! them (with the shared bracketing samples); the `*_savgol` cases add the pipeline's smoothing stage
//! (causal Savitzky-Golay 7, 2) as `[motion.smoother]` builds it.
//!
//! Run: `cargo bench -p rotrack-motion-imu --bench bench_rmc`

use std::sync::Arc;

use divan::counter::ItemsCount;
use divan::Bencher;
use rotrack_core::{Frame, ImuExtrinsics, ImuSample, Intrinsics, MotionCompensator, MotionInput};
use rotrack_motion_imu::{GyroModelConfig, ImuMotion, ImuMotionConfig, WarpModel};
use rotrack_pipeline::motion::WarpSmoother;
use rotrack_smooth_savgol::{SavgolConfig, SavitzkyGolay};

const FRAMES: u32 = 300;
const FPS: f64 = 30.0;
const IMU_HZ: f64 = 200.0;

fn main() {
    divan::main();
}

/// `FRAMES` frames of a wobbling camera, each with the samples of its interval plus brackets.
fn frames() -> Vec<Frame> {
    let n = ((FRAMES as f64 / FPS + 0.1) * IMU_HZ) as usize;
    let samples: Vec<ImuSample> = (0..n)
        .map(|i| {
            let t = i as f64 / IMU_HZ - 0.05;
            ImuSample {
                t,
                gyro: [0.3 * (2.0 * t).sin(), 0.8 * (1.3 * t).cos(), 0.1],
                accel: [0.0, -9.81, 0.0],
            }
        })
        .collect();
    let k = Intrinsics {
        fx: 615.0,
        fy: 615.0,
        cx: 320.0,
        cy: 240.0,
    };
    (1..=FRAMES)
        .map(|index| {
            let t = (index - 1) as f64 / FPS + 0.004;
            let lo = samples
                .partition_point(|s| s.t <= t - 1.0 / FPS)
                .saturating_sub(1);
            let hi = (samples.partition_point(|s| s.t < t) + 1).min(samples.len());
            Frame {
                index,
                timestamp: t,
                width: 640,
                height: 480,
                intrinsics: Some(k),
                imu_extrinsics: Some(ImuExtrinsics::default()),
                imu: Arc::from(&samples[lo..hi]),
                ..Default::default()
            }
        })
        .collect()
}

/// The pipeline's smoothing stage around a causal Savitzky-Golay (7, 2), as `[motion.smoother]`
/// builds it.
fn smoother() -> WarpSmoother {
    let s = SavitzkyGolay::new(SavgolConfig::default()).expect("valid savgol config");
    WarpSmoother::new(Box::new(s))
}

fn run(bencher: Bencher, model: WarpModel, smooth: bool) {
    let frames = frames();
    bencher
        .counter(ItemsCount::new(frames.len()))
        .with_inputs(|| {
            let config = ImuMotionConfig {
                gyro: GyroModelConfig {
                    model,
                    ..Default::default()
                },
                ..Default::default()
            };
            (ImuMotion::new(config), smooth.then(smoother))
        })
        .bench_local_values(|(mut rmc, mut smoother)| {
            for (i, f) in frames.iter().enumerate() {
                let w = rmc.estimate(&MotionInput {
                    frame: f,
                    detections: &[],
                });
                let w = w.expect("estimates");
                match smoother.as_mut() {
                    Some(s) => divan::black_box(s.push(&w, f, i > 0)),
                    None => divan::black_box(vec![w]),
                };
            }
            assert_eq!(rmc.failures(), 0);
        });
}

/// The paper's configuration: paper affine + causal Savitzky-Golay (7, 2).
#[divan::bench]
fn paper_savgol(bencher: Bencher) {
    run(bencher, WarpModel::Paper, true);
}

/// Paper affine without smoothing.
#[divan::bench]
fn paper_raw(bencher: Bencher) {
    run(bencher, WarpModel::Paper, false);
}

/// Exact rotation homography + smoothing of the rotation vector.
#[divan::bench]
fn rotation_savgol(bencher: Bencher) {
    run(bencher, WarpModel::Rotation, true);
}
