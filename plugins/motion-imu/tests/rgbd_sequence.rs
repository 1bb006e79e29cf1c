//! RMC on an RGB-D + IMU sequence written by `rotrack-io`'s writer and streamed back by its reader:
//! the reader's per-frame IMU windows (with a 30 ms clock offset in `camera.toml`) feed the
//! compensator, whose warps are checked against the true rotations written to `gt/rotation.csv`.
//! Also builds the `[motion]` table of `configs/rotrack.toml` (with its Savitzky-Golay smoother).

use std::path::{Path, PathBuf};

use anyhow::{ensure, Context, Result};
use rotrack_core::registry::BuildContext;
use rotrack_core::{Detection, ImuSample, MotionCompensator, MotionInput, Smoother, Warp};
use rotrack_motion_imu::{exp_so3, mat_mul, rotation_homography, transpose, Mat3};
use rotrack_pipeline::motion::WarpSmoother;
use rotrack_pipeline::PipelineConfig;
use rotrack_rgbd::{read_rotations, CameraFile, ImuMount, RgbdSequence, RgbdWriter};
use rotrack_source::FrameSource;
use rotrack_testkit::scratch;

const FPS: f64 = 30.0;
const OFFSET: f64 = 0.03;
const IMU_TO_CAMERA: Mat3 = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];

fn wobble(t: f64) -> [f64; 3] {
    let tau = std::f64::consts::TAU;
    [
        0.7 * (tau * 1.1 * t).sin(),
        1.2 * (tau * 0.7 * t + 0.3).sin(),
        0.5 * (tau * 1.9 * t).cos(),
    ]
}

/// The camera's rotation over `[t0, t1]` (camera clock) by fine integration.
fn true_rotation(t0: f64, t1: f64) -> Mat3 {
    let n = 5_000;
    let dt = (t1 - t0) / n as f64;
    let mut r = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for i in 0..n {
        let w = wobble(t0 + (i as f64 + 0.5) * dt);
        r = mat_mul(&r, &exp_so3(&w.map(|x| x * dt)));
    }
    r
}

/// Writes 20 frames with a 200 Hz IMU whose clock runs 30 ms ahead of the camera's.
fn write_sequence(dir: &Path) -> Result<CameraFile> {
    let camera = CameraFile {
        imu: ImuMount {
            rotation: IMU_TO_CAMERA,
            time_offset_s: OFFSET,
            rate_hz: 200.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut w = RgbdWriter::create(dir, "RMC-TEST", FPS, &camera)?;
    let c_t = transpose(&IMU_TO_CAMERA);
    for i in 0..=160 {
        let t_imu = -0.05 + i as f64 / 200.0;
        let wc = wobble(t_imu - OFFSET);
        let wi = [
            c_t[0][0] * wc[0] + c_t[0][1] * wc[1] + c_t[0][2] * wc[2],
            c_t[1][0] * wc[0] + c_t[1][1] * wc[1] + c_t[1][2] * wc[2],
            c_t[2][0] * wc[0] + c_t[2][1] * wc[1] + c_t[2][2] * wc[2],
        ];
        w.write_imu(&ImuSample {
            t: t_imu,
            gyro: wi,
            accel: [0.0, -9.81, 0.0],
        })?;
    }
    for k in 1..=20u32 {
        let t = (k - 1) as f64 / FPS + 0.011;
        w.write_frame(k, t, None, None)?;
        let r = if k == 1 {
            true_rotation(t, t)
        } else {
            true_rotation(t - 1.0 / FPS, t)
        };
        // gt/rotation.csv holds R with v_k = R v_{k-1}: the transpose of the camera's turn.
        w.write_rotation(k, &transpose(&r))?;
    }
    w.finish()?;
    Ok(camera)
}

fn max_error(warp: &Warp, truth: &Warp) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..=32 {
        for j in 0..=24 {
            let (u, v) = (i as f64 * 20.0, j as f64 * 20.0);
            let (a, b) = warp.apply(u, v);
            let (c, d) = truth.apply(u, v);
            worst = worst.max(((a - c).powi(2) + (b - d).powi(2)).sqrt());
        }
    }
    worst
}

#[test]
fn rotation_model_on_a_written_sequence_matches_gt_rotation() -> Result<()> {
    rotrack_motion_imu::link();
    let dir = scratch("motion-imu-rotation");
    let camera = write_sequence(&dir)?;
    let truth = read_rotations(&dir.join("gt/rotation.csv"))?;
    let ctx = BuildContext::new("<test>");
    let table: toml::Table = "kind = \"imu\"\nmodel = \"rotation\"".parse()?;
    let mut rmc = ctx.build::<dyn MotionCompensator>(&table, "motion")?;
    let mut seq = RgbdSequence::open(&dir)?;
    let mut worst: f64 = 0.0;
    let mut n = 0;
    while let Some(frame) = seq.next_frame(false) {
        let frame = frame?;
        let warp = rmc.estimate(&MotionInput {
            frame: &frame,
            detections: &[] as &[Detection],
        })?;
        let (_, r) = truth[frame.index as usize - 1];
        let want = Warp::Homography(rotation_homography(&camera.intrinsics(), &r));
        worst = worst.max(max_error(&warp, &want));
        n += 1;
    }
    ensure!(n == 20, "read {n} frames");
    ensure!(rmc.failures() == 0, "{} failures", rmc.failures());
    eprintln!("rotation model vs gt/rotation.csv: worst {worst:.5} px over {n} frames");
    ensure!(worst < 0.05, "worst error {worst} px");
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn paper_config_with_savgol_smoother_builds_and_runs() -> Result<()> {
    rotrack_motion_imu::link();
    rotrack_smooth_savgol::link();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rotrack.toml");
    // The motion and smoothing stages as the pipeline builds them from the config.
    let components = PipelineConfig::from_file(&path)?.components()?;
    let table = |role: &str| {
        components
            .iter()
            .find(|c| c.role == role)
            .map(|c| c.table.clone())
            .with_context(|| format!("configs/rotrack.toml has no {role} table"))
    };
    let ctx = BuildContext::new(path.display().to_string());
    let mut rmc = ctx.build::<dyn MotionCompensator>(&table("motion")?, "motion")?;
    let smoother = ctx.build::<dyn Smoother>(&table("smoother")?, "motion.smoother")?;
    let mut smoother = WarpSmoother::new(smoother);

    let dir = scratch("motion-imu-paper");
    write_sequence(&dir)?;
    let mut seq = RgbdSequence::open(&dir)?;
    let mut moved = 0;
    while let Some(frame) = seq.next_frame(false) {
        let frame = frame?;
        let raw = rmc.estimate(&MotionInput {
            frame: &frame,
            detections: &[],
        })?;
        let smoothed = smoother.push(&raw, &frame, frame.index > 1);
        ensure!(
            smoothed.len() == 1,
            "a causal smoother returns each frame's warp at once"
        );
        let warp = smoothed[0];
        ensure!(
            matches!(warp, Warp::Affine(_)),
            "paper model gives an affine"
        );
        if !warp.is_identity() {
            moved += 1;
        }
    }
    ensure!(
        rmc.failures() == 0 && moved == 19,
        "failures {} moved {moved}",
        rmc.failures()
    );
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// On a simulator sequence (60 frames of `shaky` generated here, or the folder in
/// `ROTRACK_SIM_SEQUENCE`): the `rotation` model against `gt/rotation.csv`, which checks that
/// simulator, reader and RMC share their axis and sign conventions. The remaining error comes from
/// the simulated gyro noise, bias and quantisation (measured: mean 0.20 px, worst 0.68 px).
#[test]
fn simulated_sequence_matches_its_ground_truth() -> Result<()> {
    let generated = std::env::temp_dir().join(format!("rotrack-imu-sim-{}", std::process::id()));
    let dir = match std::env::var_os("ROTRACK_SIM_SEQUENCE").map(PathBuf::from) {
        Some(d) => d,
        None => {
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
            let scenario = rotrack_sim::Scenario::load(&root.join("configs/sim/shaky.toml"))?;
            let opts = rotrack_sim::Options {
                frames: Some(60),
                progress: false,
            };
            rotrack_sim::generate(&scenario, 1, &generated, &opts)?;
            generated.clone()
        }
    };
    rotrack_motion_imu::link();
    let camera = CameraFile::read(&dir.join("camera.toml"))?;
    let truth = read_rotations(&dir.join("gt/rotation.csv"))?;
    let table: toml::Table = "kind = \"imu\"\nmodel = \"rotation\"".parse()?;
    let mut rmc = BuildContext::new("<test>").build::<dyn MotionCompensator>(&table, "motion")?;
    let mut seq = RgbdSequence::open(&dir)?;
    let (mut worst, mut sum, mut n): (f64, f64, usize) = (0.0, 0.0, 0);
    while let Some(frame) = seq.next_frame(false) {
        let frame = frame?;
        let warp = rmc.estimate(&MotionInput {
            frame: &frame,
            detections: &[],
        })?;
        let (_, r) = truth[frame.index as usize - 1];
        let e = max_error(
            &warp,
            &Warp::Homography(rotation_homography(&camera.intrinsics(), &r)),
        );
        worst = worst.max(e);
        sum += e;
        n += 1;
    }
    eprintln!(
        "{}: rotation model vs gt/rotation.csv over {n} frames: mean {:.4} px, worst {worst:.4} px, {} failures",
        dir.display(),
        sum / n.max(1) as f64,
        rmc.failures()
    );
    ensure!(rmc.failures() == 0, "{} failures", rmc.failures());
    ensure!(n >= 60, "only {n} frames");
    let mean = sum / n as f64;
    ensure!(
        mean < 0.5 && worst < 1.5,
        "mean {mean:.3} px, worst {worst:.3} px"
    );
    let _ = std::fs::remove_dir_all(&generated);
    Ok(())
}
