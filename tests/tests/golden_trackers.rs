//! Golden tests: the BoT-SORT and ByteTrack configs reproduce the original Python trackers' outputs
//! on the shared MOT15 sequences (and BoT-SORT with replayed true warps on SYNTH-640): the same rows,
//! the same frame and id on every row, boxes and scores within 1e-3 (the reference has 4 decimals).

use std::collections::BTreeMap;
use std::path::Path;

use rotrack::io::mot::format_result;
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_testkit::shared_or_skip;
use rotrack_tests::{config, read_result_rows, ResultRow};

const MOT15: [&str; 4] = ["TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1", "KITTI-17"];
const TOL: f64 = 1e-3;

fn run_rows(cfg: &str, seq: &Path) -> Vec<ResultRow> {
    rotrack::link();
    let cfg = PipelineConfig::from_file(&config(cfg)).expect("config parses");
    let out = run_sequence(
        &cfg,
        seq,
        &RunOptions {
            frame_rate: Some(30.0),
            keep_warps: false,
            ..Default::default()
        },
    )
    .expect("run");
    // Compare what the results writer produces, rounded like the reference.
    out.tracks
        .iter()
        .map(|t| {
            let line = format_result(t);
            let v: Vec<f64> = line
                .split(',')
                .take(7)
                .map(|x| x.parse().unwrap())
                .collect();
            ((v[0] as u32, v[1] as i64), [v[2], v[3], v[4], v[5], v[6]])
        })
        .collect()
}

fn assert_same(ours: Vec<ResultRow>, reference: Vec<ResultRow>, what: &str) {
    let a: BTreeMap<_, _> = ours.iter().cloned().collect();
    let b: BTreeMap<_, _> = reference.iter().cloned().collect();
    assert_eq!(
        a.len(),
        ours.len(),
        "{what}: duplicate (frame, id) rows in our output"
    );
    let missing: Vec<_> = b.keys().filter(|k| !a.contains_key(k)).take(5).collect();
    let extra: Vec<_> = a.keys().filter(|k| !b.contains_key(k)).take(5).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "{what}: missing rows {missing:?}, extra rows {extra:?}"
    );
    assert_eq!(a.len(), b.len(), "{what}: row count");
    let mut worst = 0.0f64;
    for (k, ra) in &a {
        let rb = &b[k];
        for (x, y) in ra.iter().zip(rb) {
            let d = (x - y).abs();
            worst = worst.max(d);
            assert!(
                d <= TOL,
                "{what}: row {k:?} differs: ours {ra:?} reference {rb:?}"
            );
        }
    }
    eprintln!(
        "{what}: {} rows identical in frame/id, max abs difference {worst:.2e}",
        a.len()
    );
}

fn golden(cfg: &str, reference_dir: &str) {
    let Some(shared) = shared_or_skip(&format!("golden {cfg}")) else {
        return;
    };
    let td = shared.join("testdata");
    for seq in MOT15 {
        let ours = run_rows(cfg, &td.join("mot15").join(seq));
        let reference = read_result_rows(
            &td.join("reference")
                .join(reference_dir)
                .join(format!("{seq}.txt")),
        )
        .unwrap();
        assert_same(ours, reference, &format!("{cfg} on {seq}"));
    }
}

#[test]
fn botsort_reproduces_reference_on_mot15() {
    golden("botsort.toml", "botsort");
}

#[test]
fn bytetrack_reproduces_reference_on_mot15() {
    golden("bytetrack.toml", "bytetrack");
}

/// The originals' output filter on their unfiltered rows, written from their `tools/track.py`
/// (`tlwh[2] * tlwh[3] > min_box_area and not tlwh[2] / tlwh[3] > aspect_ratio_thresh`),
/// independently of `TrackerConfig::reports`.
fn filtered(rows: Vec<ResultRow>, min_box_area: f64, max_ratio: f64) -> Vec<ResultRow> {
    rows.into_iter()
        .filter(|(_, v)| {
            let wide = v[2] / v[3] > max_ratio;
            v[2] * v[3] > min_box_area && !wide
        })
        .collect()
}

/// `configs/mot17/<name>.toml` (the output filter on) reproduces the reference rows that pass the
/// original's filter on every MOT15 sequence: with the original's thresholds (which drop no row of
/// these upright pedestrians), and with stricter ones that drop many, so that the test can tell
/// the filter from none.
fn golden_filtered(name: &str, min_box_area: f64) {
    let Some(shared) = shared_or_skip(&format!("golden filtered {name}")) else {
        return;
    };
    let td = shared.join("testdata");
    let dir = std::env::temp_dir().join(format!(
        "rotrack-golden-filter-{}-{name}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let strict = dir.join("strict.toml");
    let base = config(&format!("mot17/{name}.toml"));
    std::fs::write(
        &strict,
        format!(
            "base = {:?}\n[tracker]\nmin_box_area = 5000.0\nmax_aspect_ratio = 0.42\n",
            base.display().to_string()
        ),
    )
    .unwrap();
    for (cfg, area, ratio) in [
        (base.display().to_string(), min_box_area, 1.6),
        (strict.display().to_string(), 5000.0, 0.42),
    ] {
        let mut dropped = 0;
        for seq in MOT15 {
            let ours = run_rows(&cfg, &td.join("mot15").join(seq));
            let all = read_result_rows(&td.join("reference").join(name).join(format!("{seq}.txt")))
                .unwrap();
            let n = all.len();
            let reference = filtered(all, area, ratio);
            dropped += n - reference.len();
            assert_same(ours, reference, &format!("{cfg} on {seq}"));
        }
        eprintln!("{cfg}: the filter dropped {dropped} reference rows");
        if area > min_box_area {
            assert!(
                dropped > 1000,
                "the strict filter dropped only {dropped} rows"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn botsort_output_filter_reproduces_the_filtered_reference() {
    golden_filtered("botsort", 10.0);
}

#[test]
fn bytetrack_output_filter_reproduces_the_filtered_reference() {
    golden_filtered("bytetrack", 100.0);
}

#[test]
fn botsort_with_replayed_true_warps_reproduces_reference_on_synth() {
    let Some(shared) = shared_or_skip("golden botsort-replay") else {
        return;
    };
    let td = shared.join("testdata");
    let seq = td.join("synth/SYNTH-640");
    let ours = run_rows("botsort-replay.toml", &seq);
    let reference = read_result_rows(&td.join("reference/botsort/SYNTH-640-gmcfile.txt")).unwrap();
    assert_same(ours, reference, "botsort-replay on SYNTH-640");
    let ours = run_rows("botsort.toml", &seq);
    let reference = read_result_rows(&td.join("reference/botsort/SYNTH-640.txt")).unwrap();
    assert_same(ours, reference, "botsort on SYNTH-640");
}
