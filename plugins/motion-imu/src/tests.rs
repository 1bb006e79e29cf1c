//! Unit tests: true pixel motion of known rotations, signs, clock offset, bias, bad input.

use std::sync::Arc;

use super::*;
use rotrack_core::rotation::IDENTITY3;
use rotrack_core::{Frame, ImuExtrinsics};

const K: Intrinsics = Intrinsics {
    fx: 615.0,
    fy: 610.0,
    cx: 320.0,
    cy: 240.0,
};
const FPS: f64 = 30.0;
const IMU_HZ: f64 = 200.0;

/// An IMU mounted with its axes permuted relative to the camera (v_cam = C v_imu), to catch a
/// missing or transposed extrinsic rotation.
const C: Mat3 = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
const BIAS: [f64; 3] = [0.01, -0.02, 0.005];

/// exp of a skew matrix by its Taylor series: an independent truth for Rodrigues' formula.
fn expm(theta: [f64; 3]) -> Mat3 {
    let [x, y, z] = theta;
    let k = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]];
    let mut sum = IDENTITY3;
    let mut term = IDENTITY3;
    for n in 1..40 {
        term = mat_mul(&term, &k);
        term.iter_mut().flatten().for_each(|v| *v /= n as f64);
        for i in 0..3 {
            for j in 0..3 {
                sum[i][j] += term[i][j];
            }
        }
    }
    sum
}

/// Where pixel (u, v) of frame k-1 appears in frame k when the camera turns by `r` (body frame).
fn true_pixel(r: &Mat3, u: f64, v: f64) -> (f64, f64) {
    let ray = [(u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0];
    let q = mat_vec(&transpose(r), &ray);
    (K.fx * q[0] / q[2] + K.cx, K.fy * q[1] / q[2] + K.cy)
}

fn grid() -> impl Iterator<Item = (f64, f64)> {
    (0..=64).flat_map(|i| (0..=48).map(move |j| (i as f64 * 10.0, j as f64 * 10.0)))
}

/// Samples at `IMU_HZ` over `[t0, t1]` (IMU clock) of a camera-frame rate `w(t)`, as the IMU
/// reports it: `Cᵀ w + bias`.
fn imu_samples(t0: f64, t1: f64, w: impl Fn(f64) -> [f64; 3], bias: [f64; 3]) -> Vec<ImuSample> {
    let n = ((t1 - t0) * IMU_HZ).ceil() as usize;
    (0..=n)
        .map(|i| {
            let t = t0 + i as f64 / IMU_HZ;
            let wi = mat_vec(&transpose(&C), &w(t));
            ImuSample {
                t,
                gyro: [wi[0] + bias[0], wi[1] + bias[1], wi[2] + bias[2]],
                accel: [0.0, -9.81, 0.0],
            }
        })
        .collect()
}

fn frame(index: u32, t: f64, imu: Vec<ImuSample>, offset: f64) -> Frame {
    Frame {
        index,
        timestamp: t,
        width: 640,
        height: 480,
        intrinsics: Some(K),
        imu_extrinsics: Some(ImuExtrinsics {
            imu_to_camera: C,
            time_offset_s: offset,
            gyro_scale: [1.0; 3],
        }),
        imu: Arc::from(imu),
        ..Default::default()
    }
}

fn config(model: WarpModel) -> ImuMotionConfig {
    ImuMotionConfig {
        gyro: GyroModelConfig {
            model,
            gyro_bias: Some(BIAS),
            ..Default::default()
        },
        ..Default::default()
    }
}

fn estimate(m: &mut ImuMotion, f: &Frame) -> Warp {
    m.estimate(&MotionInput {
        frame: f,
        detections: &[],
    })
    .unwrap()
}

/// The warp of one frame interval during which the camera turns at constant rate `w` (camera frame).
fn one_interval(model: WarpModel, w: [f64; 3]) -> Warp {
    let mut m = ImuMotion::new(config(model));
    let t1 = 1.0 / FPS;
    let samples = imu_samples(-0.02, t1 + 0.02, |_| w, BIAS);
    assert!(estimate(&mut m, &frame(1, 0.0, samples.clone(), 0.0)).is_identity());
    estimate(&mut m, &frame(2, t1, samples, 0.0))
}

/// Every rotation the acceptance test asks for: each axis alone, then combined, 0.1° to 3° per frame,
/// both signs.
fn rotations() -> Vec<[f64; 3]> {
    let dirs: [[f64; 3]; 7] = [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 1.0],
        [1.0, -1.0, 1.0],
        [0.3, 1.0, -0.5],
    ];
    let mut out = Vec::new();
    for d in dirs {
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        for deg in [0.1f64, 0.5, 1.0, 2.0, 3.0] {
            for sign in [1.0, -1.0] {
                let a = sign * deg.to_radians();
                out.push([a * d[0] / n, a * d[1] / n, a * d[2] / n]);
            }
        }
    }
    out
}

#[test]
fn rotation_model_matches_true_pixel_motion_within_0_05_px() {
    let mut worst: f64 = 0.0;
    for theta in rotations() {
        let w = theta.map(|a| a * FPS);
        let warp = one_interval(WarpModel::Rotation, w);
        assert!(matches!(warp, Warp::Homography(_)));
        let r = expm(theta);
        for (u, v) in grid() {
            let (tu, tv) = true_pixel(&r, u, v);
            let (eu, ev) = warp.apply(u, v);
            let e = ((tu - eu).powi(2) + (tv - ev).powi(2)).sqrt();
            worst = worst.max(e);
            assert!(e < 0.05, "θ = {theta:?} at ({u}, {v}): {e} px");
            // What the tracker uses: the local affine at the track centre agrees there.
            let (au, av) = warp.local_affine(u, v).apply(u, v);
            assert!((au - eu).abs() < 1e-9 && (av - ev).abs() < 1e-9);
        }
    }
    // Constant rate composes exactly; anything above rounding would mean a wrong formula.
    assert!(worst < 1e-6, "worst {worst}");
}

/// The paper model's error bound, in pixels, at normalized image point `(x, y)` for the rotation
/// vector `θ`.
///
/// To first order in θ the true motion of normalized coordinates is
/// `Δx = −θy(1 + x²) + θx·x·y + θz·y`, `Δy = θx(1 + y²) − θy·x·y − θz·x`, and the paper model keeps
/// only the terms without `x, y` (shift) and the roll. The difference is
/// `(x, y) · (θx·y − θy·x)`, of length `r·|θx·y − θy·x|` with `r = |(x, y)|`. Second-order terms
/// (tan vs. angle, roll × pitch/yaw, perspective) are bounded by `f·|θ|²·(1 + r²)²`. With
/// `fx ≠ fy` the roll is not rigid in pixels, which the paper's rotation matrix is: that adds
/// `|θz|·|fx/fy − 1|·d` at pixel distance `d` from the principal point (first order too). So we assert
/// `err ≤ 1.05·f·r·|θx·y − θy·x| + 1.05·|θz|·a·d + f·|θ|²·(1 + r²)²` with `a = max(|fx/fy − 1|, |fy/fx − 1|)`
/// (5 % for the neglected higher-order part of the first-order terms).
fn paper_bound(theta: &[f64; 3], u: f64, v: f64) -> f64 {
    let f = K.fx.max(K.fy);
    let (x, y) = ((u - K.cx) / K.fx, (v - K.cy) / K.fy);
    let r2 = x * x + y * y;
    let t2 = theta.iter().map(|a| a * a).sum::<f64>();
    let aniso = (K.fx / K.fy - 1.0).abs().max((K.fy / K.fx - 1.0).abs());
    let d = ((u - K.cx).powi(2) + (v - K.cy).powi(2)).sqrt();
    1.05 * f * r2.sqrt() * (theta[0] * y - theta[1] * x).abs()
        + 1.05 * theta[2].abs() * aniso * d
        + f * t2 * (1.0 + r2).powi(2)
}

#[test]
fn paper_model_is_within_its_first_order_error() {
    let mut max_ratio: f64 = 0.0;
    let mut worst_3deg_yaw: f64 = 0.0;
    for theta in rotations() {
        let w = theta.map(|a| a * FPS);
        let warp = one_interval(WarpModel::Paper, w);
        assert!(matches!(warp, Warp::Affine(_)));
        let r = expm(theta);
        for (u, v) in grid() {
            let (tu, tv) = true_pixel(&r, u, v);
            let (eu, ev) = warp.apply(u, v);
            let e = ((tu - eu).powi(2) + (tv - ev).powi(2)).sqrt();
            let b = paper_bound(&theta, u, v);
            assert!(e <= b, "θ = {theta:?} at ({u}, {v}): {e} px > bound {b}");
            max_ratio = max_ratio.max(e / b);
            if theta[0] == 0.0 && theta[2] == 0.0 && theta[1].abs() > 0.05 {
                worst_3deg_yaw = worst_3deg_yaw.max(e);
            }
        }
        // At the principal point a single-axis pitch or yaw is exact (the shift is f·tan θ).
        if theta.iter().filter(|a| **a != 0.0).count() == 1 && theta[2] == 0.0 {
            let (eu, ev) = warp.apply(K.cx, K.cy);
            let (tu, tv) = true_pixel(&r, K.cx, K.cy);
            assert!(
                (eu - tu).abs() < 1e-9 && (ev - tv).abs() < 1e-9,
                "{theta:?}"
            );
        }
    }
    eprintln!(
        "paper model: max error/bound {max_ratio:.3}, worst 3° yaw error {worst_3deg_yaw:.2} px"
    );
    // The bound is not vacuous: the model uses a good part of it, and its error at 3° is real.
    assert!(max_ratio > 0.5, "bound too loose: max ratio {max_ratio}");
    assert!(
        worst_3deg_yaw > 5.0,
        "3° yaw error only {worst_3deg_yaw} px"
    );
}

#[test]
fn signs_follow_the_camera_convention_for_every_axis() {
    let a = 1f64.to_radians() * FPS;
    for model in [WarpModel::Paper, WarpModel::Rotation] {
        // +θy (turn right about the downward y axis): the scene moves left.
        let w = one_interval(model, [0.0, a, 0.0]);
        let (u, v) = w.apply(K.cx, K.cy);
        assert!(
            u < K.cx - 10.0 && (v - K.cy).abs() < 1e-6,
            "{model:?}: ({u}, {v})"
        );
        // +θx (about the right-pointing x axis, which tilts the optical axis up since y points
        // down): the scene moves down.
        let w = one_interval(model, [a, 0.0, 0.0]);
        let (u, v) = w.apply(K.cx, K.cy);
        assert!(
            v > K.cy + 10.0 && (u - K.cx).abs() < 1e-6,
            "{model:?}: ({u}, {v})"
        );
        // +θz (roll clockwise as seen from behind): a point right of centre moves up, the centre stays.
        let w = one_interval(model, [0.0, 0.0, a]);
        let (u, v) = w.apply(K.cx + 200.0, K.cy);
        assert!(v < K.cy - 2.0, "{model:?}: ({u}, {v})");
        let (u, v) = w.apply(K.cx, K.cy);
        assert!(
            (u - K.cx).abs() < 1e-9 && (v - K.cy).abs() < 1e-9,
            "{model:?}: ({u}, {v})"
        );
    }
}

#[test]
fn top_left_roll_origin_is_the_papers_affine() {
    let theta = 2f64.to_radians();
    let mut cfg = config(WarpModel::Paper);
    cfg.gyro.roll_origin = RollOrigin::TopLeft;
    let mut m = ImuMotion::new(cfg);
    let samples = imu_samples(-0.02, 0.06, |_| [0.0, 0.0, theta * FPS], BIAS);
    estimate(&mut m, &frame(1, 0.0, samples.clone(), 0.0));
    let Warp::Affine(a) = estimate(&mut m, &frame(2, 1.0 / FPS, samples, 0.0)) else {
        panic!("affine")
    };
    // [cos φ, −sin φ, tx; sin φ, cos φ, ty] with φ = −θz and no shift for a pure roll.
    let (s, c) = (-theta).sin_cos();
    let want = [[c, -s, 0.0], [s, c, 0.0]];
    for (got, want) in a.m.iter().flatten().zip(want.iter().flatten()) {
        assert!((got - want).abs() < 1e-9, "{:?}", a.m);
    }
}

/// A camera whose rate varies within and across frames (a few Hz wobble on all axes).
fn wobble(t: f64) -> [f64; 3] {
    let tau = std::f64::consts::TAU;
    [
        0.9 * (tau * 1.3 * t).sin(),
        1.5 * (tau * 0.9 * t + 0.4).sin(),
        0.6 * (tau * 2.1 * t).cos(),
    ]
}

/// The true rotation over `[t0, t1]` of the rate `w`: 20,000 tiny steps of the independent `expm`.
fn true_rotation(w: impl Fn(f64) -> [f64; 3], t0: f64, t1: f64) -> Mat3 {
    let n = 20_000;
    let dt = (t1 - t0) / n as f64;
    let mut r = IDENTITY3;
    for i in 0..n {
        let t = t0 + (i as f64 + 0.5) * dt;
        r = mat_mul(&r, &expm(w(t).map(|x| x * dt)));
    }
    r
}

fn max_error(warp: &Warp, r: &Mat3) -> f64 {
    grid()
        .map(|(u, v)| {
            let (tu, tv) = true_pixel(r, u, v);
            let (eu, ev) = warp.apply(u, v);
            ((tu - eu).powi(2) + (tv - ev).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Runs `frames` frames of the wobble with camera times `k / FPS + 0.0123` (not on the IMU grid),
/// IMU clock = camera clock + `true_offset`, the compensator told `configured_offset`; returns the
/// worst error per frame.
fn wobble_errors(true_offset: f64, configured_offset: Option<f64>, frames: u32) -> Vec<f64> {
    let mut cfg = config(WarpModel::Rotation);
    cfg.gyro.time_offset_s = configured_offset;
    let mut m = ImuMotion::new(cfg);
    // The rate as a function of IMU time.
    let w_imu = |t: f64| wobble(t - true_offset);
    let all = imu_samples(-0.1, frames as f64 / FPS + 0.2, w_imu, BIAS);
    let mut errs = Vec::new();
    for k in 1..=frames {
        let t = (k - 1) as f64 / FPS + 0.0123;
        // Give each frame a generous window around its interval, as a reader with any offset would.
        let lo = t - 1.0 / FPS - 0.06;
        let hi = t + 0.06;
        let slice: Vec<_> = all
            .iter()
            .copied()
            .filter(|s| s.t >= lo && s.t <= hi)
            .collect();
        let warp = estimate(&mut m, &frame(k, t, slice, 0.0));
        if k > 1 {
            let r = true_rotation(wobble, t - 1.0 / FPS, t);
            errs.push(max_error(&warp, &r));
        }
    }
    assert_eq!(m.failures(), 0);
    errs
}

#[test]
fn time_varying_rate_is_integrated_within_0_05_px() {
    let errs = wobble_errors(0.0, None, 12);
    let worst = errs.iter().cloned().fold(0.0, f64::max);
    assert!(worst < 0.05, "{errs:?}");
}

#[test]
fn configured_30ms_offset_removes_the_error_it_causes() {
    let ignored = wobble_errors(0.03, Some(0.0), 12);
    let corrected = wobble_errors(0.03, Some(0.03), 12);
    let worst_ignored = ignored.iter().cloned().fold(0.0, f64::max);
    let worst_corrected = corrected.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst_ignored > 2.0,
        "ignoring 30 ms should hurt: {ignored:?}"
    );
    assert!(worst_corrected < 0.05, "{corrected:?}");
}

#[test]
fn bias_is_estimated_from_a_still_start() {
    let mut cfg = ImuMotionConfig {
        gyro: GyroModelConfig {
            model: WarpModel::Rotation,
            ..Default::default()
        },
        bias_still_s: 0.5,
        ..Default::default()
    };
    cfg.gyro.gyro_bias = None;
    let mut m = ImuMotion::new(cfg);
    let start = 0.6; // camera time when the robot starts turning
    let w = |t: f64| {
        if t < start {
            [0.0; 3]
        } else {
            [0.3, -0.5, 0.2]
        }
    };
    let all = imu_samples(-0.05, 1.5, w, BIAS);
    let mut worst: f64 = 0.0;
    for k in 1..=40u32 {
        let t = (k - 1) as f64 / FPS;
        let slice: Vec<_> = all
            .iter()
            .copied()
            .filter(|s| s.t >= t - 0.05 && s.t <= t + 0.01)
            .collect();
        let warp = estimate(&mut m, &frame(k, t, slice, 0.0));
        if t - 1.0 / FPS >= start {
            worst = worst.max(max_error(&warp, &true_rotation(w, t - 1.0 / FPS, t)));
        }
    }
    let b = m.bias().unwrap();
    for i in 0..3 {
        assert!((b[i] - BIAS[i]).abs() < 1e-12, "{b:?}");
    }
    assert!(worst < 0.05, "{worst}");
}

fn bad_run(cfg: ImuMotionConfig, edit: impl Fn(&mut Vec<ImuSample>)) -> (ImuMotion, Result<Warp>) {
    let mut m = ImuMotion::new(cfg);
    let samples = imu_samples(-0.02, 0.1, |_| [0.2, 0.1, 0.0], BIAS);
    estimate(&mut m, &frame(1, 0.0, samples[..5].to_vec(), 0.0));
    let mut second: Vec<_> = samples[4..].to_vec();
    edit(&mut second);
    let r = m.estimate(&MotionInput {
        frame: &frame(2, 1.0 / FPS, second, 0.0),
        detections: &[],
    });
    (m, r)
}

#[test]
fn bad_input_falls_back_to_counted_identity_or_errors() {
    type Edit = Box<dyn Fn(&mut Vec<ImuSample>)>;
    let cases: [(&str, Edit); 5] = [
        ("gap", Box::new(|s| s.retain(|x| x.t < 0.0 || x.t > 0.045))),
        ("no samples", Box::new(|s| s.clear())),
        (
            "duplicate",
            Box::new(|s| {
                let mut d = s[2];
                d.gyro[0] += 1.0;
                s.insert(3, d);
            }),
        ),
        ("out of order", Box::new(|s| s.swap(2, 3))),
        ("non-finite", Box::new(|s| s[2].gyro[1] = f64::NAN)),
    ];
    for (name, edit) in &cases {
        let (m, r) = bad_run(config(WarpModel::Paper), edit);
        let w = r.unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(w.is_identity(), "{name}");
        assert_eq!(m.failures(), 1, "{name}");
        let mut cfg = config(WarpModel::Paper);
        cfg.on_failure = OnFailure::Error;
        let (m, r) = bad_run(cfg, edit);
        let e = r
            .err()
            .unwrap_or_else(|| panic!("{name}: no error"))
            .to_string();
        assert!(
            e.contains("frame 2") && e.contains("motion imu"),
            "{name}: {e}"
        );
        assert_eq!(m.failures(), 0);
    }
    // The repeated boundary samples that consecutive frames share are not duplicates.
    let (m, r) = bad_run(config(WarpModel::Paper), |s| {
        s.insert(0, ImuSample { t: -0.01, ..s[0] })
    });
    assert!(!r.unwrap().is_identity());
    assert_eq!(m.failures(), 0);

    // A frame time that does not increase.
    let mut m = ImuMotion::new(config(WarpModel::Paper));
    let s = imu_samples(-0.02, 0.1, |_| [0.2, 0.0, 0.0], BIAS);
    estimate(&mut m, &frame(1, 0.05, s.clone(), 0.0));
    assert!(estimate(&mut m, &frame(2, 0.05, s, 0.0)).is_identity());
    assert_eq!(m.failures(), 1);

    // Missing intrinsics or extrinsics are errors naming the frame.
    let mut m = ImuMotion::new(config(WarpModel::Paper));
    let mut f = frame(3, 0.0, Vec::new(), 0.0);
    f.intrinsics = None;
    let e = m
        .estimate(&MotionInput {
            frame: &f,
            detections: &[],
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 3") && e.contains("intrinsics"), "{e}");
    f.intrinsics = Some(K);
    f.imu_extrinsics = None;
    let e = m
        .estimate(&MotionInput {
            frame: &f,
            detections: &[],
        })
        .unwrap_err()
        .to_string();
    // No samples and no extrinsics: a sequence without a gyroscope, said so.
    assert!(f.imu.is_empty());
    assert!(e.contains("frame 3") && e.contains("no gyroscope"), "{e}");
    // Samples but no extrinsics: the rotation is what is missing.
    f.imu = std::sync::Arc::from(vec![rotrack_core::ImuSample {
        t: f.timestamp,
        gyro: [0.0; 3],
        accel: [0.0; 3],
    }]);
    let e = m
        .estimate(&MotionInput {
            frame: &f,
            detections: &[],
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 3") && e.contains("imu_to_camera"), "{e}");
}

#[test]
fn config_defaults_round_trip_and_errors_name_fields() {
    let ctx = BuildContext::new("rmc.toml");
    let d = rotrack_core::registry::defaults_of::<ImuMotionConfig>();
    let text = toml::to_string(&d).unwrap();
    assert!(
        text.contains("tx = \"-y\"")
            && text.contains("roll = \"-z\"")
            && text.contains("model = \"paper\""),
        "{text}"
    );
    let mut t: toml::Table = text.parse().unwrap();
    t.insert("kind".into(), "imu".into());
    assert!(ctx.build::<dyn MotionCompensator>(&t, "motion").is_ok());

    for (body, needle) in [
        ("model = \"affine\"", "affine"),
        ("[axes]\ntx = \"w\"", "signed axis"),
        ("[axes]\ntx = \"+x\"", "different axes"),
        (
            "imu_to_camera = [[2.0,0.0,0.0],[0.0,1.0,0.0],[0.0,0.0,1.0]]",
            "imu_to_camera",
        ),
        (
            "imu_to_camera = [[1.0,0.0,0.0],[0.0,1.0,0.0],[0.0,0.0,-1.0]]",
            "`imu_to_camera` is not a rotation matrix: the determinant is -1",
        ),
        ("bias_stil_s = 1.0", "bias_stil_s"),
        ("gyro_scale = [1.0, 0.0, 1.0]", "gyro_scale"),
    ] {
        let t: toml::Table = format!("kind = \"imu\"\n{body}").parse().unwrap();
        let e = ctx
            .build::<dyn MotionCompensator>(&t, "motion")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(needle) && e.contains("rmc.toml"), "{body}: {e}");
    }
}

#[test]
fn so3_helpers_are_inverse_and_exact() {
    for theta in rotations() {
        let r = exp_so3(&theta);
        let t = expm(theta);
        for i in 0..3 {
            for j in 0..3 {
                assert!((r[i][j] - t[i][j]).abs() < 1e-14);
            }
        }
        let back = log_so3(&r);
        for i in 0..3 {
            assert!((back[i] - theta[i]).abs() < 1e-12);
        }
    }
}

#[test]
fn gyro_scale_scales_each_camera_axis_rate() {
    // A gyro that reads 0.8 of the true rate, corrected by `gyro_scale = 1.25`, gives the warp of
    // the true rate; the same scale on another axis changes nothing here. camera.toml's
    // `[imu] gyro_scale` reaches the kind through the frame's extrinsics; the config's key, when
    // set, wins.
    let (w, read) = ([0.0, 0.3, 0.0], [0.0, 0.24, 0.0]);
    let want = one_interval(WarpModel::Rotation, w);
    let t1 = 1.0 / FPS;
    let samples = imu_samples(-0.02, t1 + 0.02, |_| read, BIAS);
    let with_scale = |k: u32, t: f64, s: [f64; 3]| {
        let mut f = frame(k, t, samples.clone(), 0.0);
        if let Some(e) = f.imu_extrinsics.as_mut() {
            e.gyro_scale = s;
        }
        f
    };
    for (cfg_scale, frame_scale, right) in [
        (Some([1.0, 1.25, 1.0]), [1.0; 3], true),
        (Some([1.25, 1.0, 1.25]), [1.0; 3], false),
        (None, [1.0, 1.25, 1.0], true),
        (None, [1.0; 3], false),
        (Some([1.0; 3]), [1.0, 1.25, 1.0], false),
    ] {
        let mut cfg = config(WarpModel::Rotation);
        cfg.gyro.gyro_scale = cfg_scale;
        let mut m = ImuMotion::new(cfg);
        estimate(&mut m, &with_scale(1, 0.0, frame_scale));
        let got = estimate(&mut m, &with_scale(2, t1, frame_scale));
        let (a, b) = (got.apply(320.0, 240.0), want.apply(320.0, 240.0));
        let d = (a.0 - b.0).hypot(a.1 - b.1);
        assert_eq!(
            d < 1e-6,
            right,
            "config {cfg_scale:?}, frame {frame_scale:?}: {d} px from the true-rate warp"
        );
    }
}
