//! Tracker update cost: one frame at 10 / 100 / 500 detections (synthetic moving boxes), and whole
//! MOT15 sequences from the shared public detections (I/O excluded).
//!
//! `cargo bench -p rotrack-assoc-byte --bench bench_tracker`

use std::path::PathBuf;

use divan::Bencher;
use rotrack_assoc_byte::{ByteAssociator, ByteConfig};
use rotrack_core::{Associator, BBox, Detection, IouConvention};
use rotrack_track::{OutputPolicy, RemovalPolicy, Tracker, TrackerConfig};

fn main() {
    divan::main();
}

fn botsort() -> (TrackerConfig, ByteConfig) {
    let t = TrackerConfig {
        output: OutputPolicy::Tracked,
        iou: IouConvention::PlusOne,
        removal: RemovalPolicy::Reference,
        ..TrackerConfig::default()
    };
    let a = ByteConfig {
        iou: IouConvention::PlusOne,
        ..ByteConfig::default()
    };
    (t, a)
}

/// `n` boxes on a 1920x1080 canvas, each walking with its own velocity; deterministic.
fn synthetic_frames(n: usize, frames: usize) -> Vec<Vec<Detection>> {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let objs: Vec<[f64; 6]> = (0..n)
        .map(|_| {
            let w = 20.0 + rnd() * 60.0;
            [
                rnd() * 1800.0,
                rnd() * 900.0,
                w,
                w * (2.0 + rnd()),
                rnd() * 4.0 - 2.0,
                rnd() * 2.0 - 1.0,
            ]
        })
        .collect();
    (0..frames)
        .map(|f| {
            objs.iter()
                .map(|o| {
                    let t = f as f64;
                    let x = o[0] + o[4] * t + rnd() * 2.0 - 1.0;
                    let y = o[1] + o[5] * t + rnd() * 2.0 - 1.0;
                    Detection::new(BBox::from_tlwh(x, y, o[2], o[3]), 0.3 + 0.7 * rnd())
                })
                .collect()
        })
        .collect()
}

fn step(
    tracker: &mut Tracker,
    assoc: &mut ByteAssociator,
    frame: u32,
    dets: &[Detection],
) -> usize {
    tracker.predict();
    let views = tracker.views();
    let a = assoc.associate(&views, dets);
    tracker.update(frame, dets, &a).len()
}

/// One tracker update (predict, associate, lifecycle) after 20 warm-up frames.
#[divan::bench(args = [10, 100, 500])]
fn update_one_frame(bencher: Bencher, n: usize) {
    let frames = synthetic_frames(n, 21);
    let (tc, ac) = botsort();
    bencher
        .with_inputs(|| {
            let mut tracker = Tracker::new(tc.clone(), 30.0);
            let mut assoc = ByteAssociator::new(ac.clone());
            for (i, f) in frames[..20].iter().enumerate() {
                step(&mut tracker, &mut assoc, i as u32 + 1, f);
            }
            (tracker, assoc)
        })
        .bench_local_values(|(mut tracker, mut assoc)| {
            step(&mut tracker, &mut assoc, 21, &frames[20])
        });
}

fn shared_mot15() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip("mot15_sequence", &["testdata/mot15"])
        .map(|d| d.join("testdata/mot15"))
}

/// A whole MOT15 sequence through the tracker (detections preloaded).
#[divan::bench(args = ["TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1", "KITTI-17"])]
fn mot15_sequence(bencher: Bencher, seq: &str) {
    let Some(dir) = shared_mot15() else {
        return;
    };
    let frames =
        rotrack_mot::read_detections(&dir.join(seq).join("det/det.txt"), None).expect("det.txt");
    let (tc, ac) = botsort();
    bencher
        .counter(divan::counter::ItemsCount::new(frames.len()))
        .bench(|| {
            let mut tracker = Tracker::new(tc.clone(), 30.0);
            let mut assoc = ByteAssociator::new(ac.clone());
            let mut rows = 0;
            for (i, f) in frames.iter().enumerate() {
                rows += step(&mut tracker, &mut assoc, i as u32 + 1, f);
            }
            rows
        });
}
