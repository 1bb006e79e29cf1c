use super::*;
use crate::test_support::{assert_has, err_of, mutate, scratch, Rng};

/// 90° about z: x → y.
const RZ: [[f64; 3]; 3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
/// 90° about x: y → z.
const RX: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];

fn t_bs_text(r: [[f64; 3]; 3], t: [f64; 3]) -> String {
    let mut v = Vec::new();
    for (row, ti) in r.iter().zip(t) {
        v.extend_from_slice(row);
        v.push(ti);
    }
    v.extend_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    let s: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!(
        "T_BS:\n  cols: 4\n  rows: 4\n  data: [{}, {}, {}, {},\n         {}, {}, {}, {},\n         {}, {}, {}, {},\n         {}, {}, {}, {}]\n",
        s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11], s[12], s[13],
        s[14], s[15]
    )
}

fn cam_yaml(r: [[f64; 3]; 3]) -> String {
    format!(
        "%YAML:1.0\n# General sensor definitions.\nsensor_type: camera\ncomment: VI-Sensor cam0 (MT9M034)\n\n# Sensor extrinsics wrt. the body-frame.\n{}\n# Camera specific definitions.\nrate_hz: 20\nresolution: [4, 3]\ncamera_model: pinhole\nintrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\ndistortion_model: radial-tangential\ndistortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
        t_bs_text(r, [0.1, -0.2, 0.3])
    )
}

const T0: u64 = 1_403_636_579_763_555_584;
const DT: u64 = 50_000_000;

fn write_gray(path: &Path, w: u32, h: u32, v: u8) {
    image::GrayImage::from_pixel(w, h, image::Luma([v]))
        .save(path)
        .unwrap();
}

/// `<root>/<name>/mav0` with 3 frames at 20 Hz and a 40 Hz IMU from 30 ms before the first frame.
fn write_euroc(root: &Path, name: &str) -> PathBuf {
    let seq = root.join(name);
    let mav0 = seq.join("mav0");
    std::fs::create_dir_all(mav0.join("cam0/data")).unwrap();
    std::fs::create_dir_all(mav0.join("imu0")).unwrap();
    let mut csv = String::from("#timestamp [ns],filename\n");
    for k in 0..3u64 {
        let ns = T0 + k * DT;
        csv.push_str(&format!("{ns},{ns}.png\r\n"));
        write_gray(
            &mav0.join(format!("cam0/data/{ns}.png")),
            4,
            3,
            10 * (k as u8 + 1),
        );
    }
    std::fs::write(mav0.join("cam0/data.csv"), csv).unwrap();
    std::fs::write(mav0.join("cam0/sensor.yaml"), cam_yaml(RZ)).unwrap();
    let mut imu = String::from(
        "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n",
    );
    for i in 0..10u64 {
        let ns = T0 - 30_000_000 + i * 25_000_000;
        imu.push_str(&format!("{ns},0.{i},-0.1,0.2,9.8,0.0,-0.3\n"));
    }
    std::fs::write(mav0.join("imu0/data.csv"), imu).unwrap();
    std::fs::write(
        mav0.join("imu0/sensor.yaml"),
        format!(
            "#Default imu sensor yaml file\nsensor_type: imu\ncomment: VI-Sensor IMU (ADIS16448)\n{}rate_hz: 200\n",
            t_bs_text(RX, [0.0; 3])
        ),
    )
    .unwrap();
    seq
}

fn imu_ns(f: &Frame) -> Vec<i64> {
    f.imu
        .iter()
        .map(|s| ((s.t - ns_to_seconds(T0)) * 1e3).round() as i64)
        .collect()
}

#[test]
fn reads_a_synthetic_euroc_folder() {
    let root = scratch("read");
    let seq_dir = write_euroc(&root, "MH_01_easy");
    assert!(is_euroc_folder(&seq_dir));
    assert!(is_euroc_folder(&seq_dir.join("mav0")));
    assert!(!is_euroc_folder(&root));
    let mut seq = EurocSequence::open(&seq_dir).unwrap();
    assert_eq!(seq.info().name, "MH_01_easy");
    assert_eq!(seq.info().seq_length, 3);
    assert!((seq.info().frame_rate - 20.0).abs() < 1e-9);
    assert_eq!(seq.image_size(), (4, 3));
    assert_eq!(seq.intrinsics().fx, 458.654);
    assert_eq!(seq.intrinsics().cy, 248.375);
    assert!(
        matches!(seq.distortion(), Distortion::PlumbBob { k1, k3, .. } if k1 == -0.28340811 && k3 == 0.0)
    );
    assert!(seq.has_gyro());
    let mut n = 0;
    let mut windows = Vec::new();
    while let Some(f) = seq.next_frame(true) {
        let f = f.unwrap();
        n += 1;
        assert_eq!(f.index, n);
        let want_t = ns_to_seconds(T0 + (n as u64 - 1) * DT);
        assert_eq!(f.timestamp, want_t);
        assert!((f.timestamp - 1_403_636_579.763_555_6 - 0.05 * (n - 1) as f64).abs() < 1e-6);
        let c = f.color.as_ref().unwrap();
        assert_eq!((c.width, c.height), (4, 3));
        // The stored (distorted) image, and the frame: that image undistorted.
        let raw = load_color(&seq.image_path(n).unwrap()).unwrap();
        let g = 10 * n as u8;
        assert_eq!(raw.pixel(2, 1), [g, g, g]);
        let u =
            rotrack_camera::undistort::Undistorter::new(seq.intrinsics(), seq.distortion(), 4, 3);
        assert!(!u.is_identity());
        assert_eq!(**c, u.color(&raw));
        assert!(f.depth.is_none());
        assert_eq!(f.intrinsics, Some(seq.intrinsics()));
        let ext = f.imu_extrinsics.unwrap();
        assert_eq!(ext.time_offset_s, 0.0);
        windows.push(imu_ns(&f));
    }
    assert_eq!(n, 3);
    // IMU at -30, -5, 20, 45, 70, 95, ... ms; frames at 0, 50, 100 ms.
    assert_eq!(windows[0], vec![-30, -5, 20]);
    assert_eq!(windows[1], vec![-5, 20, 45, 70]);
    assert_eq!(windows[2], vec![45, 70, 95, 120]);
    assert!(seq.next_frame(false).is_none());

    // The mav0 folder itself opens too, named after the folder above it.
    let mut m = EurocSequence::open(&seq_dir.join("mav0")).unwrap();
    assert_eq!(m.info().name, "MH_01_easy");
    assert_eq!(m.info().im_dir, "cam0/data");
    let f = m.next_frame(false).unwrap().unwrap();
    assert!(f.color.is_none());
    assert_eq!((f.width, f.height), (4, 3));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn composes_the_imu_to_camera_rotation() {
    let cam = parse_camera_yaml(&cam_yaml(RZ), Path::new("cam0/sensor.yaml")).unwrap();
    let imu = parse_t_bs_yaml(
        &t_bs_text(RX, [1.0, 2.0, 3.0]),
        Path::new("imu0/sensor.yaml"),
    )
    .unwrap();
    let r = imu_to_camera(&cam.t_bs, &imu);
    let apply = |v: [f64; 3]| -> [f64; 3] {
        [0, 1, 2].map(|i| (0..3).map(|k| r[i][k] * v[k]).sum::<f64>())
    };
    // IMU x → body x (Rx keeps x) → camera: Rzᵀ maps x to -y.
    assert_eq!(apply([1.0, 0.0, 0.0]), [0.0, -1.0, 0.0]);
    // IMU y → body z → camera z.
    assert_eq!(apply([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]);
    // IMU z → body -y → camera: Rzᵀ maps -y to -x.
    assert_eq!(apply([0.0, 0.0, 1.0]), [-1.0, 0.0, 0.0]);
    // Identical mounts give the identity.
    assert_eq!(
        imu_to_camera(&cam.t_bs, &cam.t_bs),
        ImuExtrinsics::default().imu_to_camera
    );
    // The frames of an opened sequence carry it.
    let root = scratch("rot");
    let dir = write_euroc(&root, "V1");
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert_eq!(seq.imu_extrinsics().unwrap().imu_to_camera, r);
    let f = seq.next_frame(false).unwrap().unwrap();
    assert_eq!(f.imu_extrinsics.unwrap().imu_to_camera, r);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn rejects_bad_sensor_yaml() {
    let p = Path::new("mav0/cam0/sensor.yaml");
    let good = cam_yaml(RZ);
    let no_k = good.replace(
        "intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\n",
        "",
    );
    assert_ne!(no_k, good);
    assert_has(
        &err_of(parse_camera_yaml(&no_k, p)),
        &["sensor.yaml", "intrinsics"],
    );
    let three = good.replace(
        "intrinsics: [458.654, 457.296, 367.215, 248.375]",
        "intrinsics: [458.654, 457.296, 367.215]",
    );
    assert_has(
        &err_of(parse_camera_yaml(&three, p)),
        &["sensor.yaml:19", "4 numbers"],
    );
    let fifteen = good.replace("         0.0, 0.0, 0.0, 1.0]", "         0.0, 0.0, 1.0]");
    assert_ne!(fifteen, good);
    assert_has(
        &err_of(parse_camera_yaml(&fifteen, p)),
        &["sensor.yaml:10", "15 numbers", "16"],
    );
    let scaled = cam_yaml([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    assert_has(
        &err_of(parse_camera_yaml(&scaled, p)),
        &["sensor.yaml:10", "T_BS", "orthonormal"],
    );
    let mirror = cam_yaml([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    assert_has(
        &err_of(parse_camera_yaml(&mirror, p)),
        &["T_BS", "reflection"],
    );
    let no_t = good.replace("T_BS:", "T_XX:");
    assert_has(
        &err_of(parse_camera_yaml(&no_t, p)),
        &["sensor.yaml", "T_BS"],
    );
    let word = good.replace("0.1,", "zero.one,");
    assert_has(
        &err_of(parse_camera_yaml(&word, p)),
        &["sensor.yaml:10", "zero.one"],
    );
    let open = good.replace("1.0]\n", "1.0\n");
    assert_has(
        &err_of(parse_camera_yaml(&open, p)),
        &["sensor.yaml:10", "not closed"],
    );
    let omni = good.replace("camera_model: pinhole", "camera_model: omni");
    assert_has(
        &err_of(parse_camera_yaml(&omni, p)),
        &["sensor.yaml:18", "omni"],
    );
    let model = good.replace("radial-tangential", "fov");
    assert_has(
        &err_of(parse_camera_yaml(&model, p)),
        &["sensor.yaml:20", "fov"],
    );
    let twice = format!("{good}rate_hz: 30\n");
    assert_has(
        &err_of(parse_camera_yaml(&twice, p)),
        &["sensor.yaml:22", "twice"],
    );
    // Without distortion keys the camera is pinhole; equidistant is taken.
    let plain = good
        .replace("distortion_model: radial-tangential\n", "")
        .replace(
            "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
            "",
        );
    assert_eq!(
        parse_camera_yaml(&plain, p).unwrap().distortion,
        Distortion::None
    );
    let eq = good.replace("radial-tangential", "equidistant");
    assert!(matches!(
        parse_camera_yaml(&eq, p).unwrap().distortion,
        Distortion::Equidistant { .. }
    ));
}

#[test]
fn rejects_bad_data_csv() {
    let p = Path::new("mav0/cam0/data.csv");
    let rows = parse_cam_csv("#timestamp [ns],filename\n10,a.png\n\n20,b.png\n", p).unwrap();
    assert_eq!(
        rows[1],
        CamRow {
            ns: 20,
            file: "b.png".into(),
            line: 4
        }
    );
    for (text, needles) in [
        (
            "#h\n10,a.png\n20\n",
            &["data.csv:3", "2 comma-separated"][..],
        ),
        ("#h\n10,a.png,x\n", &["data.csv:2", "found 3"][..]),
        (
            "#h\n1e9,a.png\n",
            &["data.csv:2", "`1e9`", "nanoseconds"][..],
        ),
        ("#h\n-5,a.png\n", &["data.csv:2", "nanoseconds"][..]),
        (
            "#h\n10,a.png\n10,b.png\n",
            &["data.csv:3", "does not increase"][..],
        ),
        (
            "#h\n10,a.png\n9,b.png\n",
            &["data.csv:3", "does not increase"][..],
        ),
        ("#h\n10,\n", &["data.csv:2", "empty"][..]),
        ("#h\n10,../a.png\n", &["data.csv:2", "relative"][..]),
        ("#h\n", &["data.csv", "no image rows"][..]),
        (
            "#h\n99999999999999999999999,a.png\n",
            &["data.csv:2", "too large"][..],
        ),
    ] {
        assert_has(&err_of(parse_cam_csv(text, p)), needles);
    }
}

#[test]
fn rejects_bad_folders_naming_file_line_or_frame() {
    let root = scratch("bad");
    let dir = write_euroc(&root, "S");
    let mav0 = dir.join("mav0");
    let first = mav0.join(format!("cam0/data/{T0}.png"));
    let second = mav0.join(format!("cam0/data/{}.png", T0 + DT));
    // A missing image.
    std::fs::remove_file(&second).unwrap();
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert!(seq.next_frame(false).unwrap().is_ok());
    assert_has(
        &err_of(seq.next_frame(false).unwrap()),
        &["frame 2", "missing image", "line 3"],
    );
    assert!(seq.next_frame(false).is_none(), "stops after an error");
    // An image of another size.
    write_gray(&second, 5, 3, 0);
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert!(seq.next_frame(true).unwrap().is_ok());
    assert_has(
        &err_of(seq.next_frame(true).unwrap()),
        &["frame 2", "5x3", "4x3"],
    );
    // Without `resolution` the size is the first image's.
    let yaml = std::fs::read_to_string(mav0.join("cam0/sensor.yaml")).unwrap();
    std::fs::write(
        mav0.join("cam0/sensor.yaml"),
        yaml.replace("resolution: [4, 3]\n", ""),
    )
    .unwrap();
    write_gray(&first, 5, 3, 0);
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert_eq!(seq.image_size(), (5, 3));
    assert!(seq.next_frame(true).unwrap().is_ok());
    assert!(seq.next_frame(true).unwrap().is_ok());
    assert_has(
        &err_of(seq.next_frame(true).unwrap()),
        &["frame 3", "4x3", "5x3"],
    );
    // Non-increasing IMU times name the IMU file and line.
    let imu = std::fs::read_to_string(mav0.join("imu0/data.csv")).unwrap();
    let mut lines: Vec<&str> = imu.lines().collect();
    lines.swap(1, 2);
    std::fs::write(mav0.join("imu0/data.csv"), lines.join("\n")).unwrap();
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert_has(
        &err_of(seq.next_frame(false).unwrap()),
        &["imu0/data.csv:3", "decreasing"],
    );
    std::fs::write(mav0.join("imu0/data.csv"), "#h\n1,0,0,0,0,0\n").unwrap();
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert_has(
        &err_of(seq.next_frame(false).unwrap()),
        &["imu0/data.csv:2", "found 6"],
    );
    std::fs::write(mav0.join("imu0/data.csv"), "#h\n1,0,0,nan,0,0,0\n").unwrap();
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert_has(
        &err_of(seq.next_frame(false).unwrap()),
        &["imu0/data.csv:2", "w_RS_S_z"],
    );
    // The IMU needs its sensor.yaml; a bad one names it.
    std::fs::write(mav0.join("imu0/sensor.yaml"), "T_BS:\n  data: [1, 0, 0]\n").unwrap();
    assert_has(
        &err_of(EurocSequence::open(&dir)),
        &["imu0/sensor.yaml:2", "3 numbers"],
    );
    std::fs::remove_file(mav0.join("imu0/sensor.yaml")).unwrap();
    assert_has(&err_of(EurocSequence::open(&dir)), &["imu0/sensor.yaml"]);
    // Without imu0/data.csv the frames have no IMU.
    std::fs::remove_file(mav0.join("imu0/data.csv")).unwrap();
    let mut seq = EurocSequence::open(&dir).unwrap();
    assert!(!seq.has_gyro());
    let f = seq.next_frame(false).unwrap().unwrap();
    assert!(f.imu.is_empty() && f.imu_extrinsics.is_none());
    // A data.csv error names the file and line.
    std::fs::write(mav0.join("cam0/data.csv"), "#h\n12x,a.png\n").unwrap();
    assert_has(
        &err_of(EurocSequence::open(&dir)),
        &["cam0/data.csv:2", "12x"],
    );
    assert_has(
        &err_of(EurocSequence::open(&root)),
        &["not an EuRoC folder"],
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn fuzzed_euroc_texts_parse_or_fail_without_panic() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let csv: String = std::iter::once("#timestamp [ns],filename\n".to_string())
        .chain((0..8u64).map(|k| format!("{0},{0}.png\n", T0 + k * DT)))
        .collect();
    let yaml = cam_yaml(RZ);
    let imu = "1403636579758555392,-0.099134701513277898,0.14730578886832138,0.02722713633111154,8.1476917083333333,-0.37592158333333331,-2.4026292499999999\n";
    let p = Path::new("fuzz");
    let (mut ok, mut err) = (0, 0);
    for _ in 0..800 {
        match parse_cam_csv(&mutate(&mut rng, &csv), p) {
            Ok(rows) => {
                ok += 1;
                assert!(rows.windows(2).all(|w| w[0].ns < w[1].ns));
            }
            Err(_) => err += 1,
        }
    }
    for _ in 0..800 {
        match parse_camera_yaml(&mutate(&mut rng, &yaml), p) {
            Ok(c) => {
                ok += 1;
                assert!(c.intrinsics.fx > 0.0);
            }
            Err(_) => err += 1,
        }
    }
    for _ in 0..400 {
        let m = mutate(&mut rng, imu);
        for (i, l) in m.lines().enumerate() {
            match parse_imu_row(l, p, i + 1) {
                Ok(_) => ok += 1,
                Err(_) => err += 1,
            }
        }
    }
    assert!(ok > 100 && err > 100, "ok {ok}, err {err}");
}

/// A real EuRoC sequence, when one is given by `ROTRACK_EUROC_DIR` or lies in
/// `../shared/testdata/euroc/` (the shared test data has none today).
#[test]
fn reads_a_real_euroc_sequence_when_present() {
    let dir = std::env::var_os("ROTRACK_EUROC_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/testdata/euroc")
        });
    let found = std::fs::read_dir(&dir).ok().and_then(|rd| {
        let mut seqs: Vec<PathBuf> = rd
            .flatten()
            .map(|e| e.path())
            .filter(|p| is_euroc_folder(p))
            .collect();
        seqs.sort();
        if is_euroc_folder(&dir) {
            Some(dir.clone())
        } else {
            seqs.into_iter().next()
        }
    });
    let Some(seq_dir) = found else {
        rotrack_core::skip!(
            "no EuRoC sequence at {} (set ROTRACK_EUROC_DIR)",
            dir.display()
        );
        return;
    };
    let mut seq = EurocSequence::open(&seq_dir).unwrap();
    assert_eq!(seq.image_size(), (752, 480));
    let mut prev = f64::NEG_INFINITY;
    for _ in 0..5 {
        let Some(f) = seq.next_frame(true) else { break };
        let f = f.unwrap();
        assert!(f.timestamp > prev);
        prev = f.timestamp;
        assert!(f.color.is_some() && f.depth.is_none());
        if f.index > 1 {
            // 200 Hz IMU, 20 Hz camera: about 10 samples plus brackets.
            assert!((9..=13).contains(&f.imu.len()), "{}", f.imu.len());
        }
    }
}
