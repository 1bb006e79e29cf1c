//! A mutation fuzzer of the recording readers that runs in a test binary, for machines without
//! `cargo fuzz`: small MCAP (uncompressed and LZ4 chunks) and bag seeds written by this crate's
//! writers, mutated (bit flips, bytes, length fields set to 0, small values, the file size + 1 and
//! the type's maximum, cuts, inserted and removed ranges, spliced records) and read as
//! `fuzz/fuzz_targets/recording.rs` reads them, plus every message. Any panic, even one the reader
//! catches, is a crash: its input is saved under `target/fuzz-crashes/`.
//!
//! ```sh
//! ROTRACK_FUZZ_SECS=600 cargo test -p rotrack-ros --lib fuzz_loop -- --ignored --nocapture
//! ```

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use crate::bag::BagWriter;
use crate::container::Serialization;
use crate::files::open_container;
use crate::index::index_recording;
use crate::inspect::topic_stats;
use crate::mcap_file::{ChunkCompression, McapWriter};
use crate::msgs::{CameraInfo, Header, Image, Imu, RosMessage};
use crate::topics::SourceOptions;
use rotrack_testkit::Lcg as Rng;

const T0: u64 = 1_700_000_000_000_000_000;

/// Adds topics and writes messages, for either writer.
trait Sink {
    fn topic<'a, M: RosMessage<'a>>(&mut self, name: &str) -> u32;
    fn put(&mut self, topic: u32, t_ns: u64, data: &[u8]);
    fn ser(&self) -> Serialization;
}

impl Sink for McapWriter {
    fn topic<'a, M: RosMessage<'a>>(&mut self, name: &str) -> u32 {
        u32::from(
            self.add_topic(name, M::ROS2_TYPE, M::ROS2_DEFINITION)
                .unwrap(),
        )
    }
    fn put(&mut self, topic: u32, t_ns: u64, data: &[u8]) {
        self.write(topic as u16, t_ns, data).unwrap()
    }
    fn ser(&self) -> Serialization {
        Serialization::Cdr
    }
}

impl Sink for BagWriter {
    fn topic<'a, M: RosMessage<'a>>(&mut self, name: &str) -> u32 {
        self.add_topic(name, M::ROS1_TYPE, M::ROS1_MD5, M::ROS1_DEFINITION)
            .unwrap()
    }
    fn put(&mut self, topic: u32, t_ns: u64, data: &[u8]) {
        self.write(topic, t_ns, data).unwrap()
    }
    fn ser(&self) -> Serialization {
        Serialization::Ros1
    }
}

/// Four 4x3 colour frames with aligned depth and camera infos, and IMU samples at 200 Hz.
fn write_seed<S: Sink>(w: &mut S) {
    let ser = w.ser();
    let color = w.topic::<Image<'_>>("/camera/color/image_raw");
    let info = w.topic::<CameraInfo>("/camera/color/camera_info");
    let depth = w.topic::<Image<'_>>("/camera/aligned_depth_to_color/image_raw");
    let imu = w.topic::<Imu>("/camera/imu");
    let header = |t: u64, frame: &str| Header {
        seq: 0,
        stamp_ns: t as i64,
        frame_id: frame.into(),
    };
    let rgb = [90u8; 36];
    let d16 = [0x10u8; 24];
    for i in 0..30u64 {
        let t = T0 + i * 5_000_000;
        let m = Imu {
            header: header(t, "camera_color_optical_frame"),
            angular_velocity: [0.01, 0.0, -0.02],
            linear_acceleration: [0.0, -9.81, 0.0],
            ..Imu::default()
        };
        w.put(imu, t, &m.encode(ser));
        if i % 7 == 3 {
            let image = |encoding: &str, step: u32, data| Image {
                header: header(t, "camera_color_optical_frame"),
                height: 3,
                width: 4,
                encoding: encoding.into(),
                is_bigendian: false,
                step,
                data,
            };
            w.put(color, t, &image("rgb8", 12, &rgb[..]).encode(ser));
            w.put(depth, t, &image("16UC1", 8, &d16[..]).encode(ser));
            let ci = CameraInfo {
                header: header(t, "camera_color_optical_frame"),
                width: 4,
                height: 3,
                distortion_model: "plumb_bob".into(),
                d: vec![0.0; 5],
                k: [3.0, 0.0, 2.0, 0.0, 3.0, 1.5, 0.0, 0.0, 1.0],
                ..Default::default()
            };
            w.put(info, t, &ci.encode(ser));
        }
    }
}

/// The seeds: `(extension, bytes)`.
fn seeds(dir: &Path) -> Vec<(&'static str, Vec<u8>)> {
    let mut out = Vec::new();
    for c in [ChunkCompression::None, ChunkCompression::Lz4] {
        let p = dir.join(format!("seed-{c:?}.mcap"));
        let mut w = McapWriter::create(&p, c).unwrap();
        write_seed(&mut w);
        w.finish().unwrap();
        out.push(("mcap", std::fs::read(&p).unwrap()));
    }
    let p = dir.join("seed.bag");
    let mut w = BagWriter::create(&p).unwrap();
    w.set_chunk_threshold(400);
    write_seed(&mut w);
    w.finish().unwrap();
    out.push(("bag", std::fs::read(&p).unwrap()));
    out
}

/// What `rotrack inspect` and `rotrack run` do with a recording, plus reading every message.
fn read_recording(path: &Path) {
    if let Ok(c) = open_container(path) {
        let _ = topic_stats(c.as_ref());
        let _ = index_recording(c.as_ref(), &SourceOptions::default());
        let _ = c.for_each(&|_| true, &mut |m| Ok(m.data.len() < usize::MAX));
    }
}

static PANICS: AtomicUsize = AtomicUsize::new(0);

#[test]
#[ignore = "runs for ROTRACK_FUZZ_SECS (default 600) seconds"]
fn fuzz_recordings() {
    let secs: u64 = std::env::var("ROTRACK_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let dir = std::env::temp_dir().join(format!("rotrack-fuzz-loop-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let crashes = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-crashes");
    let seeds = seeds(&dir);
    for (k, (ext, bytes)) in seeds.iter().enumerate() {
        // Intact, every seed is a recording a tracker can run on.
        let path = dir.join(format!("seed{k}.{ext}"));
        std::fs::write(&path, bytes).unwrap();
        let c = open_container(&path).unwrap();
        let index = index_recording(c.as_ref(), &SourceOptions::default()).unwrap();
        assert_eq!(index.frames.len(), 4, "seed {k}");
    }
    // Every panic counts, also one the reader catches and turns into an error.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        PANICS.fetch_add(1, Ordering::SeqCst);
        hook(info)
    }));
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ secs);
    let deadline = Instant::now() + Duration::from_secs(secs);
    let (mut execs, mut crashed) = ([0u64; 3], Vec::new());
    while Instant::now() < deadline {
        for _ in 0..64 {
            let s = rng.below(seeds.len());
            let (ext, seed) = &seeds[s];
            let mut v = seed.clone();
            let other = &seeds[rng.below(seeds.len())].1;
            for _ in 0..1 + rng.below(4) {
                rotrack_testkit::mutate_bytes(&mut v, other, &mut rng);
            }
            let path = dir.join(format!("input.{ext}"));
            std::fs::write(&path, &v).unwrap();
            let before = PANICS.load(Ordering::SeqCst);
            let unwound = catch_unwind(AssertUnwindSafe(|| read_recording(&path))).is_err();
            execs[s] += 1;
            if unwound || PANICS.load(Ordering::SeqCst) != before {
                std::fs::create_dir_all(&crashes).unwrap();
                let name = crashes.join(format!("crash-{}.{ext}", crashed.len()));
                std::fs::write(&name, &v).unwrap();
                crashed.push(name);
            }
        }
    }
    let _ = std::panic::take_hook();
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!(
        "fuzz_recordings: {} executions in {secs} s (MCAP uncompressed {}, MCAP lz4 {}, bag {}), {} crashes",
        execs.iter().sum::<u64>(),
        execs[0],
        execs[1],
        execs[2],
        crashed.len()
    );
    assert!(crashed.is_empty(), "crashes saved: {crashed:?}");
}
