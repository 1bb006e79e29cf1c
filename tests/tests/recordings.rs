//! Recordings in: a simulated sequence written as a folder, as a ROS 2 MCAP and as a ROS 1 bag gives
//! identical tracker results, 3D points and calibration; bad recordings are clear errors naming the
//! file, topic and message, never a panic.

use std::path::{Path, PathBuf};

use rotrack::io::open_sequence_with;
use rotrack::io::recording::msgs::{CameraInfo, Header, Image, Imu, RosMessage};
use rotrack::io::recording::{
    open_recording, write_recording, ChunkCompression, McapWriter, RecordingFormat, Serialization,
    SourceOptions, WriteOptions,
};
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_ablation::calibrate::{calibrate_sequence, CalibrationOptions};
use rotrack_testkit::scratch;
use rotrack_tests::{config, sim_sequence};

fn write_as(seq: &Path, format: RecordingFormat, ext: &str) -> PathBuf {
    let out = seq.with_extension(ext);
    let mut src = open_sequence_with(seq, &SourceOptions::default()).unwrap();
    let s = write_recording(
        src.as_mut(),
        &out,
        &WriteOptions {
            format,
            jpeg_quality: None,
            compression: ChunkCompression::Zstd,
        },
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(s.frames, 40);
    out
}

fn results_text(cfg: &PipelineConfig, seq: &Path, dir: &Path, tag: &str) -> (String, String) {
    let out = run_sequence(cfg, seq, &RunOptions::default()).unwrap();
    assert_eq!(out.frames, 40, "{tag}");
    assert_eq!(
        out.sequence, "SIM-01",
        "{tag}: the companion folder names the sequence"
    );
    let res = dir.join(format!("{tag}.txt"));
    let pts = dir.join(format!("{tag}.points.csv"));
    rotrack::io::write_results(&res, &out.tracks).unwrap();
    rotrack::locate::write_points_csv(&pts, &out.tracks).unwrap();
    (
        std::fs::read_to_string(res).unwrap(),
        std::fs::read_to_string(pts).unwrap(),
    )
}

#[test]
fn folder_mcap_and_bag_give_identical_results_points_and_calibration() {
    let dir = scratch("recordings-roundtrip");
    let seq = sim_sequence(&dir, rotrack_sim::embedded::OCCLUSION, "SIM-01", 7, 40).unwrap();
    let mcap = write_as(&seq, RecordingFormat::Mcap, "mcap");
    let bag = write_as(&seq, RecordingFormat::Bag, "bag");
    // The full RMC + 3D point config: IMU, depth, intrinsics and detections all take part.
    let cfg = PipelineConfig::from_file(&config("rotrack.toml")).unwrap();
    let folder = results_text(&cfg, &seq, &dir, "folder");
    assert!(folder.0.lines().count() > 40, "the run tracks something");
    assert!(folder.1.lines().count() > 40, "the run locates points");
    for (path, tag) in [(&mcap, "mcap"), (&bag, "bag")] {
        let got = results_text(&cfg, path, &dir, tag);
        assert!(got.0 == folder.0, "{tag}: results differ from the folder's");
        assert!(
            got.1 == folder.1,
            "{tag}: 3D points differ from the folder's"
        );
    }
    let opts = CalibrationOptions::default();
    let want = calibrate_sequence(&seq, &opts).unwrap();
    for path in [&mcap, &bag] {
        assert_eq!(
            calibrate_sequence(path, &opts).unwrap(),
            want,
            "{}",
            path.display()
        );
    }
    // The recording reports what it holds.
    let r = open_recording(&mcap, &SourceOptions::default()).unwrap();
    let ix = r.index();
    assert_eq!(ix.frames.len(), 40);
    assert!(
        ix.depth_alignment.is_none(),
        "aligned depth needs no alignment"
    );
    assert!(ix.imu_extrinsics.is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A tiny ROS 2 MCAP written message by message, to make bad recordings.
struct Tiny {
    w: McapWriter,
    color: u16,
    info: u16,
    imu: u16,
}

const T0: i64 = 1_000_000_000_000;

fn header(t_ns: i64) -> Header {
    Header {
        seq: 0,
        stamp_ns: T0 + t_ns,
        frame_id: "cam".into(),
    }
}

impl Tiny {
    fn new(path: &Path) -> Self {
        let mut w = McapWriter::create(path, ChunkCompression::None).unwrap();
        let color = w
            .add_topic(
                "/camera/color/image_raw",
                Image::ROS2_TYPE,
                Image::ROS2_DEFINITION,
            )
            .unwrap();
        let info = w
            .add_topic(
                "/camera/color/camera_info",
                CameraInfo::ROS2_TYPE,
                CameraInfo::ROS2_DEFINITION,
            )
            .unwrap();
        let imu = w
            .add_topic("/camera/imu", Imu::ROS2_TYPE, Imu::ROS2_DEFINITION)
            .unwrap();
        Tiny {
            w,
            color,
            info,
            imu,
        }
    }

    fn image(&mut self, t_ns: i64, w: u32, h: u32) {
        let data = vec![100u8; (w * h * 3) as usize];
        let m = Image {
            header: header(t_ns),
            height: h,
            width: w,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: w * 3,
            data: &data,
        };
        self.w
            .write(
                self.color,
                (T0 + t_ns) as u64,
                &m.encode(Serialization::Cdr),
            )
            .unwrap();
    }

    fn info(&mut self, t_ns: i64, w: u32, h: u32) {
        let m = CameraInfo {
            header: header(t_ns),
            width: w,
            height: h,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [50.0, 0.0, 4.0, 0.0, 50.0, 3.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        self.w
            .write(self.info, (T0 + t_ns) as u64, &m.encode(Serialization::Cdr))
            .unwrap();
    }

    fn imu(&mut self, stamp_ns: i64) {
        let m = Imu {
            header: Header {
                seq: 0,
                stamp_ns,
                frame_id: "cam".into(),
            },
            orientation_covariance: [-1.0, 0., 0., 0., 0., 0., 0., 0., 0.],
            ..Default::default()
        };
        self.w
            .write(
                self.imu,
                stamp_ns.max(0) as u64,
                &m.encode(Serialization::Cdr),
            )
            .unwrap();
    }
}

fn open_err(path: &Path, o: &SourceOptions) -> String {
    match open_recording(path, o) {
        Ok(_) => panic!("{} should be refused", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_recordings_are_errors_naming_file_topic_and_message() {
    let dir = scratch("recordings-bad");
    let good = dir.join("good.mcap");
    let mut t = Tiny::new(&good);
    for k in 0..5 {
        t.image(k * 33_000_000, 8, 6);
        t.info(k * 33_000_000, 8, 6);
    }
    t.w.finish().unwrap();
    open_recording(&good, &SourceOptions::default()).unwrap();

    // A topic named in [source] that the recording lacks: the error lists what it has.
    let e = open_err(
        &good,
        &SourceOptions {
            color: Some("/nope".into()),
            ..Default::default()
        },
    );
    assert!(
        e.contains("good.mcap") && e.contains("/nope") && e.contains("/camera/color/image_raw"),
        "{e}"
    );

    // Non-monotonic stamps: topic and message index.
    let p = dir.join("backwards.mcap");
    let mut t = Tiny::new(&p);
    t.image(0, 8, 6);
    t.image(66_000_000, 8, 6);
    t.image(33_000_000, 8, 6);
    t.w.finish().unwrap();
    let e = open_err(&p, &SourceOptions::default());
    assert!(
        e.contains("backwards.mcap") && e.contains("/camera/color/image_raw message 2"),
        "{e}"
    );

    // A camera_info whose size differs from the images.
    let p = dir.join("info.mcap");
    let mut t = Tiny::new(&p);
    t.image(0, 8, 6);
    t.info(0, 16, 12);
    t.w.finish().unwrap();
    let e = open_err(&p, &SourceOptions::default());
    assert!(
        e.contains("camera_info") && e.contains("16x12") && e.contains("8x6"),
        "{e}"
    );

    // An unknown image encoding.
    let p = dir.join("enc.mcap");
    let mut w = McapWriter::create(&p, ChunkCompression::None).unwrap();
    let c = w
        .add_topic(
            "/camera/color/image_raw",
            Image::ROS2_TYPE,
            Image::ROS2_DEFINITION,
        )
        .unwrap();
    let data = vec![0u8; 8 * 6 * 2];
    let m = Image {
        header: header(0),
        width: 8,
        height: 6,
        encoding: "yuv422".into(),
        step: 16,
        data: &data,
        ..Default::default()
    };
    w.write(c, T0 as u64, &m.encode(Serialization::Cdr))
        .unwrap();
    w.finish().unwrap();
    let e = open_err(&p, &SourceOptions::default());
    assert!(e.contains("yuv422") && e.contains("message 0"), "{e}");

    // IMU stamps in another clock (or unit): both spans in the error.
    let p = dir.join("clock.mcap");
    let mut t = Tiny::new(&p);
    for k in 0..5 {
        t.image(k * 33_000_000, 8, 6);
        t.info(k * 33_000_000, 8, 6);
    }
    for k in 0..20 {
        t.imu(k * 5_000_000); // near the epoch: seconds since boot, not since 1970
    }
    t.w.finish().unwrap();
    let e = open_err(&p, &SourceOptions::default());
    assert!(
        e.contains("do not overlap") && e.contains("camera") && e.contains("IMU"),
        "{e}"
    );

    // An empty recording.
    let p = dir.join("empty.mcap");
    let t = Tiny::new(&p);
    t.w.finish().unwrap();
    let e = open_err(&p, &SourceOptions::default());
    assert!(
        e.contains("empty.mcap") && e.contains("no colour images") && e.contains("0 messages"),
        "{e}"
    );

    // Truncated and corrupted files: errors naming the file, never a panic.
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.join("cut.mcap");
    for n in [
        0,
        7,
        8,
        40,
        bytes.len() / 3,
        bytes.len() / 2,
        bytes.len() - 30,
        bytes.len() - 1,
    ] {
        std::fs::write(&cut, &bytes[..n]).unwrap();
        let e = open_err(&cut, &SourceOptions::default());
        assert!(e.contains("cut.mcap"), "cut at {n}: {e}");
    }
    // The test kit's generator for byte mutations.
    let mut rng = rotrack_testkit::Lcg(0x9E37_79B9_7F4A_7C15);
    let mut next = move || rng.next_u64();
    let mutated = dir.join("mutated.mcap");
    let mut refused = 0;
    for _ in 0..300 {
        let mut b = bytes.clone();
        for _ in 0..(1 + next() % 4) {
            let i = (next() % b.len() as u64) as usize;
            b[i] ^= 1 << (next() % 8);
        }
        std::fs::write(&mutated, &b).unwrap();
        // Any outcome but a panic is fine; a refusal names the file.
        match open_recording(&mutated, &SourceOptions::default()) {
            Ok(mut r) => {
                use rotrack::io::FrameSource;
                while let Some(f) = r.next_frame(true) {
                    if let Err(e) = f {
                        assert!(e.to_string().contains("mutated.mcap"), "{e}");
                        refused += 1;
                        break;
                    }
                }
            }
            Err(e) => {
                assert!(e.to_string().contains("mutated.mcap"), "{e}");
                refused += 1;
            }
        }
    }
    assert!(refused > 0, "some of 300 mutated files must be refused");
    let _ = std::fs::remove_dir_all(&dir);
}
