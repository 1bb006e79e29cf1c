use std::sync::Arc;

use super::*;
use rotrack_core::gyro::{AxisMap, GyroModelConfig, IntervalRotation, RollOrigin, WarpModel};
use rotrack_core::rotation::{exp_so3, IDENTITY3};
use rotrack_core::{BBox, ColorImage, Detection, Frame, ImuExtrinsics};

const W: u32 = 320;
const H: u32 = 240;
const K: Intrinsics = Intrinsics {
    fx: 300.0,
    fy: 300.0,
    cx: 160.0,
    cy: 120.0,
};

fn texture(x: f64, y: f64) -> f64 {
    128.0
        + 50.0 * (0.31 * x).sin() * (0.23 * y).cos()
        + 30.0 * (0.11 * x + 0.07 * y).sin()
        + 20.0 * (0.53 * x - 0.41 * y).cos()
}

/// The texture moved by `shift` (content at `p` moves to `p + shift`), or a flat grey.
fn image(shift: (f64, f64), flat: bool) -> Arc<ColorImage> {
    let mut data = Vec::with_capacity((W * H * 3) as usize);
    for y in 0..H {
        for x in 0..W {
            let v = if flat {
                100.0
            } else {
                texture(x as f64 - shift.0, y as f64 - shift.1)
            };
            data.extend_from_slice(&[v.clamp(0.0, 255.0) as u8; 3]);
        }
    }
    Arc::new(ColorImage::new(W, H, data).unwrap())
}

/// Frame `k` of a camera turning about +y at `rate` rad/s (gyro at 200 Hz), showing `img`.
fn frame(k: u32, img: Arc<ColorImage>, rate: f64, with_imu: bool) -> Frame {
    let t = k as f64 / 30.0;
    let imu = if with_imu {
        let t0 = (k.max(1) - 1) as f64 / 30.0;
        (0..=8)
            .map(|i| ImuSample {
                t: t0 + i as f64 * (t - t0).max(1.0 / 30.0) / 8.0
                    - if k == 0 { 1.0 / 30.0 } else { 0.0 },
                gyro: [0.0, rate, 0.0],
                accel: [0.0, 0.0, 9.81],
            })
            .collect()
    } else {
        Vec::new()
    };
    Frame {
        index: k + 1,
        timestamp: t,
        width: W,
        height: H,
        color: Some(img),
        intrinsics: with_imu.then_some(K),
        imu_extrinsics: with_imu.then_some(ImuExtrinsics {
            imu_to_camera: IDENTITY3,
            time_offset_s: 0.0,
            gyro_scale: [1.0; 3],
        }),
        imu: imu.into(),
        ..Default::default()
    }
}

fn run(comp: &mut GyroflowMotion, frames: &[Frame], dets: &[Detection]) -> Vec<Warp> {
    frames
        .iter()
        .map(|f| {
            comp.estimate(&MotionInput {
                frame: f,
                detections: dets,
            })
            .unwrap()
        })
        .collect()
}

/// The gyro warp of one frame interval at `rate` about +y (paper model, as configured by default).
fn gyro_only(rate: f64) -> Warp {
    let angles = [0.0, rate / 30.0, 0.0];
    let rot = IntervalRotation {
        angles,
        rotation: exp_so3(&angles),
    };
    gyro_warp(
        &rot,
        &K,
        WarpModel::Paper,
        &AxisMap::default(),
        RollOrigin::PrincipalPoint,
    )
}

fn err(w: &Warp, truth: &Affine2) -> f64 {
    w.local_affine(160.0, 120.0)
        .mean_corner_distance(truth, W as f64, H as f64)
}

#[test]
fn no_texture_falls_back_to_the_gyro_warp_and_counts_the_frame() {
    let rate = 0.3; // rad/s: 3 px per frame at fx 300
    let mut comp = GyroflowMotion::new(GyroflowConfig::default()).unwrap();
    let frames: Vec<Frame> = (0..3)
        .map(|k| frame(k, image((0.0, 0.0), true), rate, true))
        .collect();
    let warps = run(&mut comp, &frames, &[]);
    assert_eq!(warps[0], Warp::IDENTITY);
    let want = gyro_only(rate);
    for w in &warps[1..] {
        let Warp::Affine(w) = w else { panic!() };
        let Warp::Affine(g) = want else { panic!() };
        assert!(
            w.mean_corner_distance(&g, 320.0, 240.0) < 1e-9,
            "{w:?} vs {g:?}"
        );
        assert!(w.m[0][2].abs() > 2.0, "not the identity: {w:?}");
    }
    assert_eq!(comp.fallbacks(), 2);
    let r = comp.report();
    assert!(r.gyro && r.corners == 0, "{r:?}");
    assert!(
        r.fallback.as_deref().is_some_and(|f| f.contains("corners")),
        "{r:?}"
    );
}

#[test]
fn background_covered_by_boxes_falls_back_to_the_gyro_warp() {
    let rate = -0.2;
    let mut comp = GyroflowMotion::new(GyroflowConfig::default()).unwrap();
    // The content moves by the true (-2 px) shift, but every pixel is inside a detection box.
    let frames: Vec<Frame> = (0..3)
        .map(|k| frame(k, image((-2.0 * k as f64 - 1.0, 0.0), false), rate, true))
        .collect();
    let all = [Detection::new(BBox::new(0.0, 0.0, W as f64, H as f64), 0.9)];
    let warps = run(&mut comp, &frames, &all);
    let Warp::Affine(g) = gyro_only(rate) else {
        panic!()
    };
    for w in &warps[1..] {
        assert!(err(w, &g) < 1e-9);
    }
    assert_eq!(comp.fallbacks(), 2);
    // Without the boxes the same frames pass the image check.
    let mut comp = GyroflowMotion::new(GyroflowConfig::default()).unwrap();
    run(&mut comp, &frames, &[]);
    assert_eq!(comp.fallbacks(), 0, "{:?}", comp.report());
}

#[test]
fn the_image_check_corrects_a_wrong_gyro_and_recovers_translation() {
    // The gyro says 3 px per frame to the left (turning right); the image moved 5 px left and
    // 1.5 px down (a gyro scale error plus camera translation).
    let rate = 0.3;
    for model in [WarpModel::Paper, WarpModel::Rotation] {
        for residual in [
            ResidualModel::TranslationScale,
            ResidualModel::Similarity,
            ResidualModel::Affine,
        ] {
            let cfg = GyroflowConfig {
                gyro: GyroModelConfig {
                    model,
                    ..Default::default()
                },
                residual,
                ..Default::default()
            };
            let mut comp = GyroflowMotion::new(cfg).unwrap();
            let frames: Vec<Frame> = (0..3)
                .map(|k| {
                    frame(
                        k,
                        image((-5.0 * k as f64, 1.5 * k as f64), false),
                        rate,
                        true,
                    )
                })
                .collect();
            let warps = run(&mut comp, &frames, &[]);
            let truth = Affine2::translation(-5.0, 1.5);
            // The rotation model's homography keeps the perspective of the gyro's 0.6 deg yaw, which
            // no residual of these models (nor the true pure shift) has.
            let bound = if model == WarpModel::Paper { 0.1 } else { 0.35 };
            for w in &warps[1..] {
                let e = err(w, &truth);
                assert!(e < bound, "{model:?} {residual:?}: error {e} px, {w:?}");
            }
            assert!(err(&gyro_only(rate), &truth) > 1.9);
            assert_eq!(comp.fallbacks(), 0);
            let r = comp.report();
            assert!(r.inliers >= 12 && r.fallback.is_none(), "{r:?}");
        }
    }
}

#[test]
fn without_an_imu_it_runs_image_only() {
    let mut comp = GyroflowMotion::new(GyroflowConfig::default()).unwrap();
    let frames: Vec<Frame> = (0..3)
        .map(|k| frame(k, image((2.0 * k as f64, -(k as f64)), false), 0.0, false))
        .collect();
    let warps = run(&mut comp, &frames, &[]);
    for w in &warps[1..] {
        assert!(err(w, &Affine2::translation(2.0, -1.0)) < 0.1, "{w:?}");
    }
    assert!(!comp.report().gyro);
    // IMU samples without extrinsics are an error, not a guess.
    let mut f = frame(1, image((0.0, 0.0), false), 0.1, true);
    f.imu_extrinsics = None;
    let e = comp
        .estimate(&MotionInput {
            frame: &f,
            detections: &[],
        })
        .unwrap_err();
    assert!(e.to_string().contains("extrinsics"), "{e}");
}

#[test]
fn bad_config_values_are_refused_naming_the_key() {
    for (fields, key) in [
        ("win_size = 4", "win_size"),
        ("downscale = 0", "downscale"),
        ("max_corners = 1", "max_corners"),
        ("inlier_px = nan", "inlier_px"),
        ("min_inlier_ratio = 1.5", "min_inlier_ratio"),
        ("gyro_scale = [1.0, 0.0, 1.0]", "gyro_scale"),
        ("max_level = 9", "max_level"),
        ("[online]\nwindow_frames = 5", "online.window_frames"),
        ("[online]\nmax_offset_s = -1.0", "online.max_offset_s"),
        (
            "imu_to_camera = [[1.0,0.0,0.0],[0.0,1.1,0.0],[0.0,0.0,1.0]]",
            "`imu_to_camera` is not a rotation matrix: rows 1 and 1",
        ),
        // A reflection (determinant -1) is orthonormal but not a rotation.
        (
            "imu_to_camera = [[0.0,1.0,0.0],[1.0,0.0,0.0],[0.0,0.0,1.0]]",
            "`imu_to_camera` is not a rotation matrix: the determinant is -1",
        ),
    ] {
        let t = rotrack_core::registry::parse_toml(&format!("kind = \"gyroflow\"\n{fields}"), "t")
            .unwrap();
        let e = match BuildContext::new("cfg.toml").build::<dyn MotionCompensator>(&t, "motion") {
            Ok(_) => panic!("`{fields}` accepted"),
            Err(e) => e.to_string(),
        };
        for part in ["motion", "gyroflow", "cfg.toml", key] {
            assert!(e.contains(part), "`{fields}`: {e} lacks {part}");
        }
    }
    let t = rotrack_core::registry::parse_toml("kind = \"gyroflow\"\nbogus = 1", "t").unwrap();
    let e = BuildContext::new("cfg.toml")
        .build::<dyn MotionCompensator>(&t, "motion")
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("bogus"), "{e}");
    let d = rotrack_core::registry::defaults_of::<GyroflowConfig>();
    let back: GyroflowConfig = rotrack_core::registry::parse_config(&d).unwrap();
    assert_eq!(back, GyroflowConfig::default());
}

#[test]
fn the_gate_keeps_a_right_gyro_and_ignores_small_parallax() {
    // The gyro's 3 px per frame to the left is right; the corners show 0.5 px more (parallax the
    // rotation-only truth excludes): below `gate_px`, so the gyro warp is kept, not "corrected".
    let rate = 0.3;
    let mut comp = GyroflowMotion::new(GyroflowConfig::default()).unwrap();
    let frames: Vec<Frame> = (0..3)
        .map(|k| {
            frame(
                k,
                image((-3.5 * k as f64, 0.3 * k as f64), false),
                rate,
                true,
            )
        })
        .collect();
    let warps = run(&mut comp, &frames, &[]);
    let Warp::Affine(g) = gyro_only(rate) else {
        panic!("the paper model is an affine")
    };
    for w in &warps[1..] {
        assert!(err(w, &g) < 1e-9, "not the gyro warp: {w:?}");
    }
    let r = comp.report();
    assert!(r.gated && r.fallback.is_none(), "{r:?}");
    assert!(
        r.gyro_residual_px > 0.3 && r.gyro_residual_px < 1.5,
        "{r:?}"
    );
    assert_eq!((comp.gated_frames(), comp.fallbacks()), (2, 0));
    // With the gate open (`gate_px = 0`), the same corners are followed.
    let cfg = GyroflowConfig {
        gate_px: 0.0,
        ..Default::default()
    };
    let mut comp = GyroflowMotion::new(cfg).unwrap();
    let warps = run(&mut comp, &frames, &[]);
    assert!(err(&warps[2], &Affine2::translation(-3.5, 0.3)) < 0.1);
    assert_eq!(comp.gated_frames(), 0);
}

#[test]
fn the_frames_gyro_scale_is_used_unless_configured_and_seeds_the_online_estimate() {
    let scaled = |k: u32| {
        let mut f = frame(k, image((-3.0 * k as f64, 0.0), false), 0.3, true);
        if let Some(e) = f.imu_extrinsics.as_mut() {
            e.gyro_scale = [0.9, 1.1, 1.0];
        }
        f
    };
    let frames: Vec<Frame> = (0..2).map(scaled).collect();
    let mut online = GyroflowConfig::default();
    online.online.enabled = true;
    for (cfg, want) in [
        (GyroflowConfig::default(), [0.9, 1.1, 1.0]),
        (
            GyroflowConfig {
                gyro: GyroModelConfig {
                    gyro_scale: Some([1.0; 3]),
                    ..Default::default()
                },
                ..Default::default()
            },
            [1.0; 3],
        ),
        (online, [0.9, 1.1, 1.0]),
    ] {
        let mut comp = GyroflowMotion::new(cfg).unwrap();
        run(&mut comp, &frames, &[]);
        assert_eq!(comp.gyro_scale(), want);
        assert_eq!(comp.report().gyro_scale, want);
    }
}
