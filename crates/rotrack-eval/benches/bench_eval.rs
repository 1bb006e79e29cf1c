//! Evaluation of a synthetic MOT17-sized sequence: 1,000 frames, 40 gt and 40 tracked boxes per
//! frame (36 noisy copies of gt boxes with occasional id changes, 4 false positives).
//!
//! Run: `cargo bench -p rotrack-eval --bench bench_eval`.

use std::sync::LazyLock;

use rotrack_testkit::Lcg;

use rotrack_eval::clear::eval_clear;
use rotrack_eval::hota::eval_hota;
use rotrack_eval::identity::eval_identity;
use rotrack_eval::input::parse_rows;
use rotrack_eval::{
    evaluate_sequence, prepare, Benchmark, BenchmarkChoice, BoxRow, FileKind, PreparedSequence,
    SequenceInput,
};

fn main() {
    // Show that the workload is not degenerate (matches, misses, switches all occur).
    let s = evaluate_sequence(&INPUT, BenchmarkChoice::Fixed(Benchmark::Mot15))
        .expect("evaluates")
        .scores;
    eprintln!(
        "synthetic sequence: {} gt / {} tracker boxes; HOTA {:.1} MOTA {:.1} IDF1 {:.1} IDSW {}",
        s.gt_dets, s.tracker_dets, s.hota, s.mota, s.idf1, s.idsw
    );
    divan::main();
}

const FRAMES: u32 = 1000;
const OBJECTS: u64 = 40;

fn synthetic() -> SequenceInput {
    let mut rng = Lcg(42);
    let mut gt = Vec::new();
    let mut res = Vec::new();
    for f in 1..=FRAMES {
        for slot in 0..OBJECTS {
            // Each slot hosts a new object every 250 frames (staggered), walking across a 1920x1080 image.
            let epoch = (u64::from(f) + slot * 37) / 250;
            let id = slot * 100 + epoch;
            let t = f as f64;
            let x = (slot as f64 * 47.0 + t * (0.5 + 0.05 * slot as f64)) % 1800.0;
            let y = 100.0 + (slot % 8) as f64 * 110.0 + 20.0 * (t / 40.0 + slot as f64).sin();
            let (w, h) = (
                40.0 + (slot % 5) as f64 * 6.0,
                100.0 + (slot % 7) as f64 * 10.0,
            );
            gt.push(BoxRow::new(f, id, [x, y, w, h]));
            if slot < 36 {
                // Tracker ids change every 150 frames for a quarter of the objects.
                let tid = if slot % 4 == 0 {
                    id * 10 + u64::from(f) / 150
                } else {
                    id * 10
                };
                let j = |r: &mut Lcg| 6.0 * (r.unit() - 0.5);
                res.push(BoxRow::new(
                    f,
                    tid,
                    [
                        x + j(&mut rng),
                        y + j(&mut rng),
                        w + j(&mut rng),
                        h + j(&mut rng),
                    ],
                ));
            }
        }
        for k in 0..4u64 {
            res.push(BoxRow::new(
                f,
                900_000 + k,
                [1900.0 * rng.unit(), 1000.0 * rng.unit(), 40.0, 100.0],
            ));
        }
    }
    SequenceInput::new("SYNTH-MOT17", FRAMES, gt, res).expect("valid synthetic rows")
}

static INPUT: LazyLock<SequenceInput> = LazyLock::new(synthetic);
static PREPARED: LazyLock<PreparedSequence> =
    LazyLock::new(|| prepare(&INPUT, Benchmark::Mot15).expect("prepares"));
static RESULTS_TEXT: LazyLock<String> = LazyLock::new(|| {
    INPUT
        .results
        .iter()
        .map(|r| {
            format!(
                "{},{},{:.4},{:.4},{:.4},{:.4},1,-1,-1,-1\n",
                r.frame, r.id, r.tlwh[0], r.tlwh[1], r.tlwh[2], r.tlwh[3]
            )
        })
        .collect()
});

/// Everything: preprocessing, CLEAR, Identity and HOTA.
#[divan::bench]
fn evaluate_all() -> f64 {
    evaluate_sequence(
        divan::black_box(&INPUT),
        BenchmarkChoice::Fixed(Benchmark::Mot15),
    )
    .expect("evaluates")
    .scores
    .hota
}

/// Preprocessing only (IoU matrices, relabelling).
#[divan::bench]
fn prepare_only() -> usize {
    prepare(divan::black_box(&INPUT), Benchmark::Mot15)
        .expect("prepares")
        .num_tracker_dets
}

/// CLEAR MOT on the prepared sequence.
#[divan::bench]
fn clear_only() -> u64 {
    eval_clear(divan::black_box(&PREPARED)).idsw
}

/// Identity on the prepared sequence.
#[divan::bench]
fn identity_only() -> u64 {
    eval_identity(divan::black_box(&PREPARED)).idtp
}

/// HOTA on the prepared sequence.
#[divan::bench]
fn hota_only() -> f64 {
    eval_hota(divan::black_box(&PREPARED)).hota()
}

/// Parsing and checking the 40,000 results rows from text.
#[divan::bench]
fn parse_results() -> usize {
    let path = std::path::Path::new("SYNTH-MOT17.txt");
    parse_rows(
        divan::black_box(&RESULTS_TEXT),
        path,
        FileKind::Results,
        Some(FRAMES),
    )
    .expect("parses")
    .len()
}
