//! The gyro-aided motion compensator's online calibration (issue 19), on a simulated `shaky`
//! sequence whose `camera.toml` states a wrong IMU-camera time offset (-40 ms: the truth is 0) and
//! a wrong gyro scale (0.8: the truth is 1):
//! - the online estimates come back to the truth within 5 ms and 0.03 per axis;
//! - through the pipeline (which asks the frame source for the IMU samples past each frame that a
//!   later-shifted interval needs), the warp error over the second half of the sequence, after the
//!   estimate has settled, is within 10% of the run with the right `camera.toml`.

use std::path::{Path, PathBuf};

use rotrack::core::{Affine2, MotionCompensator, MotionInput, Warp};
use rotrack::io::rgbd::{read_warps, CameraFile};
use rotrack_ablation::{run_ablation, AblationPlan, JobStatus};
use rotrack_motion_gyroflow::{GyroflowConfig, GyroflowMotion};
use rotrack_sim::{generate, Options, Scenario};
use rotrack_tests::{config, workspace_root};

const FRAMES: u32 = 150;

fn tmp() -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotrack-gyroflow-online-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The pipeline's warps for `rotrack-gyroflow-online` on `seq`, and their mean error over the
/// second half of the frames.
fn pipeline_late_error(seq: &Path, out: &Path, truth: &[Affine2]) -> f64 {
    let plan = AblationPlan {
        configs: vec![config("ablation/rotrack-gyroflow-online.toml")],
        sequences: vec![seq.to_path_buf()],
        out: out.to_path_buf(),
        ..Default::default()
    };
    let result = run_ablation(&plan).expect("ablation runs");
    assert_eq!(result.jobs[0].status, JobStatus::Done);
    let warps = &result.jobs[0].warps;
    assert_eq!(warps.len(), truth.len());
    let late: Vec<f64> = warps
        .iter()
        .zip(truth)
        .skip(warps.len() / 2)
        .map(|(w, t)| w.mean_corner_distance(&Warp::Affine(*t), 640.0, 480.0))
        .collect();
    late.iter().sum::<f64>() / late.len() as f64
}

#[test]
fn online_estimation_recovers_a_wrong_offset_and_gyro_scale() {
    rotrack::link();
    let dir = tmp();
    let mut sc = Scenario::load(&workspace_root().join("configs/sim/shaky.toml")).unwrap();
    sc.imu.time_offset_s = 0.0;
    let seq = dir.join("shaky-2");
    generate(
        &sc,
        2,
        &seq,
        &Options {
            frames: Some(FRAMES),
            progress: false,
        },
    )
    .expect("simulate");
    let truth = read_warps(&seq.join("gt/warps.txt")).unwrap();
    let right = pipeline_late_error(&seq, &dir.join("right"), &truth);

    let path = seq.join("camera.toml");
    let mut cam = CameraFile::read(&path).unwrap();
    cam.imu.time_offset_s = -0.040;
    cam.imu.gyro_scale = [0.8; 3];
    cam.write(&path).unwrap();
    let wrong = pipeline_late_error(&seq, &dir.join("wrong"), &truth);
    eprintln!("second-half warp error: right camera.toml {right:.3} px, wrong {wrong:.3} px");
    assert!(
        wrong <= 1.10 * right,
        "after recovery {wrong:.3} px vs {right:.3} px with the right calibration"
    );

    // The estimates themselves, from the compensator fed as the pipeline feeds it.
    let mut cfg = GyroflowConfig {
        gyro: rotrack::core::gyro::GyroModelConfig {
            model: rotrack::core::gyro::WarpModel::Rotation,
            ..Default::default()
        },
        ..Default::default()
    };
    cfg.online.enabled = true;
    let mut comp = GyroflowMotion::new(cfg).unwrap();
    let mut src = rotrack::io::open_sequence(&seq).unwrap();
    src.set_imu_lookahead(comp.imu_lookahead_s());
    let dets = rotrack::io::mot::read_detections(&seq.join("det/det.txt"), Some(FRAMES)).unwrap();
    let mut k = 0;
    while let Some(f) = src.next_frame(true) {
        let f = f.unwrap();
        comp.estimate(&MotionInput {
            frame: &f,
            detections: &dets[k],
        })
        .unwrap();
        k += 1;
    }
    let (offset, scale) = (comp.report().time_offset_s, comp.gyro_scale());
    eprintln!(
        "final estimates: offset {:.2} ms, scale {scale:?}; {} frames fell back to the gyro",
        offset * 1e3,
        comp.fallbacks()
    );
    assert!(offset.abs() < 0.005, "offset {offset} s, truth 0");
    let summary = comp.summary().unwrap();
    assert!(
        summary.contains("online estimate") && summary.contains("(configured -40.0 ms)"),
        "{summary}"
    );
    for (i, s) in scale.iter().enumerate() {
        assert!((s - 1.0).abs() < 0.03, "gyro scale axis {i}: {s}, truth 1");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
