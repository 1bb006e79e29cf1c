//! Determinism and ground-truth consistency of the simulator.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rotrack_mot::images::load_depth;
use rotrack_rgbd as rgbd;
use rotrack_sim::math;
use rotrack_sim::{embedded, generate, Options, Scenario, Simulator};

fn scenario(name: &str) -> Scenario {
    let text = embedded::get(name).expect("embedded scenario");
    Scenario::parse(text, Path::new(name)).expect("scenario parses")
}

/// FNV-1a 64 of a file's bytes.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x1000_0000_01b3)
    })
}

fn hashes(dir: &Path) -> BTreeMap<PathBuf, u64> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    fnv(&std::fs::read(&p).unwrap()),
                );
            }
        }
    }
    out
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() -> anyhow::Result<()> {
    let s = scenario("shaky");
    let opts = Options {
        frames: Some(6),
        progress: false,
    };
    let a = tempfile::tempdir()?;
    let b = tempfile::tempdir()?;
    let c = tempfile::tempdir()?;
    generate(&s, 11, a.path(), &opts)?;
    generate(&s, 11, b.path(), &opts)?;
    generate(&s, 12, c.path(), &opts)?;
    let (ha, hb, hc) = (hashes(a.path()), hashes(b.path()), hashes(c.path()));
    // 6 frames x 3 PNGs plus 10 text files.
    assert!(
        ha.len() >= 6 * 3 + 10,
        "{} files: {:?}",
        ha.len(),
        ha.keys().collect::<Vec<_>>()
    );
    assert_eq!(ha, hb, "same seed must give the same bytes");
    let differing = ha.iter().filter(|(k, v)| hc.get(*k) != Some(v)).count();
    assert!(
        differing > ha.len() / 2,
        "another seed changed only {differing} of {} files",
        ha.len()
    );
    // The folder reads back with the project's reader.
    let seq = rgbd::RgbdSequence::open(a.path())?;
    assert_eq!(seq.camera().color.width, 640);
    Ok(())
}

#[test]
fn points_project_inside_their_boxes_and_depth_agrees() -> anyhow::Result<()> {
    let s = scenario("occlusion");
    let dir = tempfile::tempdir()?;
    let opts = Options {
        frames: Some(45),
        progress: false,
    };
    generate(&s, 3, dir.path(), &opts)?;
    let cam = rgbd::CameraFile::read(&dir.path().join("camera.toml"))?;
    let k = cam.intrinsics();
    let points = rgbd::read_points(&dir.path().join("gt/points.csv"))?;
    let rows = rotrack_mot::rows::read_rows(&dir.path().join("gt/gt.txt"))?;
    assert!(points.len() > 45, "too few gt points: {}", points.len());
    assert_eq!(points.len(), rows.len());
    let mut checked = 0;
    let mut agree = 0;
    let mut per_frame: BTreeMap<u32, (Vec<u16>, Vec<u16>)> = BTreeMap::new();
    for (p, r) in points.iter().zip(&rows) {
        assert_eq!((p.frame, p.id as i64), (r.frame, r.id));
        let (u, v) = k.project(p.xyz).expect("point in front of the camera");
        assert!(
            (u - p.uv.0).abs() < 1e-6 && (v - p.uv.1).abs() < 1e-6,
            "uv column disagrees"
        );
        let b = r.bbox;
        assert!(
            u > b.x1 && u < b.x2 && v > b.y1 && v < b.y2,
            "frame {} id {}: ({u}, {v}) outside {b:?}",
            p.frame,
            p.id
        );
        let (ui, vi) = (u.floor() as i64, v.floor() as i64);
        if ui < 0 || vi < 0 || ui >= 640 || vi >= 480 {
            continue;
        }
        let (depth, ids) = per_frame.entry(p.frame).or_insert_with(|| {
            let d = load_depth(&rgbd::depth_path(dir.path(), p.frame), 0.001)
                .unwrap()
                .data;
            let i = load_depth(&rgbd::instances_path(dir.path(), p.frame), 1.0)
                .unwrap()
                .data;
            (d, i)
        });
        let i = vi as usize * 640 + ui as usize;
        if ids[i] as u64 != p.id || depth[i] == 0 {
            continue;
        }
        checked += 1;
        let z = p.xyz[2];
        let sigma = s.depth.sigma_k * z * z;
        let measured = depth[i] as f64 * 0.001;
        // 4σ of the noise model, 1 mm of quantisation and 1 cm for the pixel centre lying up to
        // half a pixel off the point on a curved torso (or the person's own arm in front).
        if (measured - z).abs() < 4.0 * sigma + 0.011 {
            agree += 1;
        }
        // Even an arm in front is within half a metre of the torso (plus 5σ of noise at range).
        assert!(
            (measured - z).abs() < 0.5 + 5.0 * sigma,
            "frame {} id {}: depth {measured} vs point z {z}",
            p.frame,
            p.id
        );
    }
    assert!(checked > 30, "only {checked} visible points checked");
    assert!(
        agree as f64 >= 0.9 * checked as f64,
        "{agree} of {checked} depths within the noise model"
    );
    Ok(())
}

#[test]
fn true_warp_matches_the_rotation_homography() -> anyhow::Result<()> {
    let s = scenario("shaky");
    let dir = tempfile::tempdir()?;
    generate(
        &s,
        5,
        dir.path(),
        &Options {
            frames: Some(20),
            progress: false,
        },
    )?;
    let cam = rgbd::CameraFile::read(&dir.path().join("camera.toml"))?;
    let c = cam.color;
    let warps = rgbd::read_warps(&dir.path().join("gt/warps.txt"))?;
    let rots = rgbd::read_rotations(&dir.path().join("gt/rotation.csv"))?;
    assert_eq!(warps.len(), 20);
    assert_eq!(rots.len(), 20);
    assert!(warps[0] == rotrack_core::Affine2::IDENTITY);
    let mut moved = 0.0f64;
    let (mut worst_all, mut worst_centre, mut sum, mut count) = (0.0f64, 0.0f64, 0.0, 0);
    for (w, (frame, r)) in warps.iter().zip(&rots).skip(1) {
        let h = rotrack_sim::truth::rotation_homography(c.fx, c.fy, c.cx, c.cy, r);
        // warps.txt is the least-squares affine fit of K R K^-1 from rotation.csv.
        let refit = rotrack_sim::truth::fit_affine(&h, c.width as f64, c.height as f64);
        assert!(
            refit.corner_distance(w, c.width as f64, c.height as f64) < 1e-6,
            "frame {frame}: warp is not the fit of the rotation"
        );
        let hw = rotrack_core::Warp::Homography(h);
        for j in 0..=8 {
            for i in 0..=8 {
                let (x, y) = (
                    c.width as f64 * i as f64 / 8.0,
                    c.height as f64 * j as f64 / 8.0,
                );
                let (a, b) = w.apply(x, y);
                let (p, q) = hw.apply(x, y);
                let e = (a - p).hypot(b - q);
                worst_all = worst_all.max(e);
                if (2..=6).contains(&i) && (2..=6).contains(&j) {
                    worst_centre = worst_centre.max(e);
                }
                sum += e;
                count += 1;
            }
        }
        let (cx, cy) = w.apply(c.cx, c.cy);
        moved = moved.max((cx - c.cx).hypot(cy - c.cy));
    }
    let mean = sum / count as f64;
    eprintln!("affine vs K R K^-1: mean {mean:.3} px, worst {worst_all:.3} px, worst in the central half {worst_centre:.3} px; largest centre shift {moved:.1} px");
    // An affine map cannot hold the perspective part of K R K^-1; on `shaky` (seed 5: mean 1.05,
    // central-half worst 1.21, corner worst 5.8 px, for shifts up to 19 px) it is close where people are.
    assert!(mean < 1.5, "mean residual {mean} px");
    assert!(worst_centre < 2.0, "central residual {worst_centre} px");
    // The shaky scenario really moves the image.
    assert!(moved > 5.0, "largest centre shift {moved} px");
    // And the rotation file is the exact rotation of the trajectory.
    let sim = Simulator::new(s.clone(), 5);
    let want = sim
        .trajectory()
        .relative_rotation(sim.frame_time(9), sim.frame_time(10));
    assert!(math::angle_between(&want, &rots[9].1) < 1e-9);
    Ok(())
}

/// Integrates the gyro between consecutive frame times (IMU clock = camera clock + offset) and
/// compares with `gt/rotation.csv`.
#[test]
fn imu_integrates_back_to_the_true_rotation() -> anyhow::Result<()> {
    let mut s = scenario("walk");
    s.imu.time_offset_s = 0.02;
    let dir = tempfile::tempdir()?;
    let n = 60;
    generate(
        &s,
        9,
        dir.path(),
        &Options {
            frames: Some(n),
            progress: false,
        },
    )?;
    let cam = rgbd::CameraFile::read(&dir.path().join("camera.toml"))?;
    assert_eq!(cam.imu.time_offset_s, 0.02);
    let imu = rgbd::read_imu(&dir.path().join("imu.csv"))?;
    let times = rgbd::read_times(&dir.path().join("times.txt"))?;
    let rots = rgbd::read_rotations(&dir.path().join("gt/rotation.csv"))?;
    let rate = imu.len() as f64 / (imu.last().unwrap().t - imu[0].t);
    assert!((rate - 200.0).abs() < 1.0, "IMU rate {rate}");
    let deg = std::f64::consts::PI / 180.0;
    let mut sum_err = 0.0;
    let mut worst = 0.0f64;
    let mut sum_true = 0.0;
    for k in 1..n as usize {
        let (t0, t1) = (times[k - 1].1 + 0.02, times[k].1 + 0.02);
        // The gyro linearly interpolated between samples, integrated piecewise on [t0, t1].
        let mut phi = math::IDENTITY;
        for w in imu.windows(2) {
            let (a, b) = (w[0].t.max(t0), w[1].t.min(t1));
            if b > a {
                let m = 0.5 * (a + b);
                let f = (m - w[0].t) / (w[1].t - w[0].t);
                let g = [0, 1, 2].map(|k| w[0].gyro[k] + f * (w[1].gyro[k] - w[0].gyro[k]));
                phi = math::mul(&phi, &math::exp_so3(&math::scale(g, b - a)));
            }
        }
        let truth = rots[k].1;
        let err = math::angle_between(&math::transpose(&phi), &truth);
        sum_err += err;
        worst = worst.max(err);
        sum_true += math::norm(math::log_so3(&truth));
    }
    let mean_err = sum_err / (n - 1) as f64;
    let dt = 1.0 / s.fps;
    // Noise budget per frame interval, as a rate times dt: the bias (up to 0.2°/s on each axis:
    // √3 · 0.2), 3σ of the white noise (0.1°/s per sample) averaged over ~6.7 samples, half the
    // 0.1°/s quantisation step, and 0.1°/s for linear interpolation between 5 ms samples of the
    // vibration.
    let budget = (3f64.sqrt() * 0.2 + 3.0 * 0.1 / 6.7f64.sqrt() + 0.05 + 0.1) * deg * dt;
    assert!(
        worst < budget,
        "worst per-frame error {:.5}° > budget {:.5}°",
        worst / deg,
        budget / deg
    );
    // The error is far below the motion itself.
    assert!(
        mean_err < 0.2 * sum_true / (n - 1) as f64,
        "mean error {mean_err} vs mean rotation {}",
        sum_true / (n - 1) as f64
    );
    Ok(())
}

#[test]
fn shipped_scenarios_parse_and_match_the_embedded_copies() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/sim");
    for (name, text) in embedded::ALL {
        let path = root.join(format!("{name}.toml"));
        let on_disk = std::fs::read_to_string(&path)?;
        assert_eq!(on_disk, text, "{name}");
        let s = Scenario::load(&path)?;
        assert!(
            s.people.count >= 3 && s.people.count <= 8,
            "{name}: {} people",
            s.people.count
        );
    }
    let shaky = scenario("shaky");
    let peak_yaw = 2.0 * std::f64::consts::PI * shaky.robot.yaw_amp_deg / shaky.robot.yaw_period_s;
    assert!(peak_yaw <= 30.0, "peak yaw rate {peak_yaw} deg/s");
    Ok(())
}
