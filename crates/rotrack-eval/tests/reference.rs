//! Golden tests: the TrackEval and py-motmetrics tables of `../shared/testdata/README.md`.
//!
//! Tolerance: 0.001 in the units of the tables (percent for TrackEval, fractions times 100 for
//! py-motmetrics, i.e. 1e-5 as a fraction); counts exactly.

use std::path::{Path, PathBuf};

use rotrack_eval::{
    evaluate_folder, evaluate_sequence, BenchmarkChoice, Scores, SequenceEval, SequenceInput,
};

fn testdata() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip("MOT15 reference scores", &["testdata/mot15"])
        .map(|d| d.join("testdata"))
}

const TOL: f64 = 0.001;

fn close(what: &str, seq: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= TOL,
        "{seq} {what}: got {got:.6}, want {want}"
    );
}

fn eval(data: &Path, results: impl Fn(&str) -> PathBuf) -> Vec<SequenceEval> {
    let mut out = Vec::new();
    for seq in ["TUD-Campus", "TUD-Stadtmitte"] {
        let input = SequenceInput::read(&data.join("mot15").join(seq), &results(seq))
            .expect("readable input");
        out.push(evaluate_sequence(&input, BenchmarkChoice::Auto).expect("evaluates"));
    }
    let combined = SequenceEval::combined(&out);
    out.push(combined);
    out
}

/// `[HOTA, DetA, AssA, MOTA, MOTP, IDF1]` and `[IDSW, FP, FN, Frag]` rows of the tracker table.
type TrackerRow = (&'static str, [f64; 6], [u64; 4]);

fn check_tracker_table(evals: &[SequenceEval], table: &[TrackerRow; 3]) {
    for (e, (seq, v, n)) in evals.iter().zip(table) {
        assert_eq!(e.name, if *seq == "COMBINED" { "COMBINED" } else { seq });
        let s = &e.scores;
        for (what, got, want) in [
            ("HOTA", s.hota, v[0]),
            ("DetA", s.det_a, v[1]),
            ("AssA", s.ass_a, v[2]),
            ("MOTA", s.mota, v[3]),
            ("MOTP", s.motp, v[4]),
            ("IDF1", s.idf1, v[5]),
        ] {
            close(what, seq, got, want);
        }
        assert_eq!([s.idsw, s.fp, s.fn_, s.frag], *n, "{seq} IDSW/FP/FN/Frag");
    }
}

#[test]
fn botsort_reference_matches_trackeval() {
    let Some(data) = testdata() else { return };
    let evals = eval(&data, |seq| {
        data.join("reference/botsort").join(format!("{seq}.txt"))
    });
    check_tracker_table(
        &evals,
        &[
            (
                "TUD-Campus",
                [51.816, 52.348, 51.550, 62.674, 74.439, 70.624],
                [11, 31, 92, 17],
            ),
            (
                "TUD-Stadtmitte",
                [55.035, 55.851, 54.287, 72.491, 74.562, 79.598],
                [14, 40, 264, 19],
            ),
            (
                "COMBINED",
                [54.287, 54.985, 53.684, 70.165, 74.534, 77.450],
                [25, 71, 356, 36],
            ),
        ],
    );
}

#[test]
fn bytetrack_reference_matches_trackeval() {
    let Some(data) = testdata() else { return };
    let evals = eval(&data, |seq| {
        data.join("reference/bytetrack").join(format!("{seq}.txt"))
    });
    check_tracker_table(
        &evals,
        &[
            (
                "TUD-Campus",
                [51.388, 50.617, 52.459, 61.281, 73.688, 71.318],
                [4, 31, 104, 16],
            ),
            (
                "TUD-Stadtmitte",
                [53.734, 55.091, 52.479, 69.896, 75.124, 75.772],
                [10, 49, 289, 20],
            ),
            (
                "COMBINED",
                [53.179, 53.979, 52.492, 67.855, 74.798, 74.715],
                [14, 80, 393, 36],
            ),
        ],
    );
}

fn motmetrics_evals(data: &Path) -> Vec<SequenceEval> {
    eval(data, |seq| {
        data.join("reference/motmetrics").join(seq).join("test.txt")
    })
}

#[test]
fn motmetrics_test_txt_matches_trackeval() {
    let Some(data) = testdata() else { return };
    let evals = motmetrics_evals(&data);
    // HOTA DetA AssA DetRe DetPr AssRe AssPr LocA MOTA MOTP IDF1 IDR IDP | IDSW Frag MT PT ML
    #[rustfmt::skip]
    let table: [(&str, [f64; 13], [u64; 5]); 3] = [
        ("TUD-Campus", [39.140, 41.805, 36.912, 44.158, 71.408, 38.322, 75.405, 77.005, 52.646, 72.280, 55.766, 45.125, 72.973], [7, 7, 1, 6, 1]),
        ("TUD-Stadtmitte", [39.785, 39.227, 40.884, 41.313, 63.762, 44.922, 63.120, 73.752, 56.401, 65.410, 64.462, 53.114, 81.976], [7, 6, 5, 4, 1]),
        ("COMBINED", [39.996, 39.768, 41.245, 41.987, 65.510, 45.066, 69.221, 73.248, 55.512, 66.982, 62.430, 51.221, 79.918], [14, 13, 6, 10, 2]),
    ];
    for (e, (seq, v, n)) in evals.iter().zip(&table) {
        let s: &Scores = &e.scores;
        let got = [
            s.hota, s.det_a, s.ass_a, s.det_re, s.det_pr, s.ass_re, s.ass_pr, s.loc_a, s.mota,
            s.motp, s.idf1, s.idr, s.idp,
        ];
        let names = [
            "HOTA", "DetA", "AssA", "DetRe", "DetPr", "AssRe", "AssPr", "LocA", "MOTA", "MOTP",
            "IDF1", "IDR", "IDP",
        ];
        for k in 0..13 {
            close(names[k], seq, got[k], v[k]);
        }
        assert_eq!(
            [s.idsw, s.frag, s.mt, s.pt, s.ml],
            *n,
            "{seq} IDSW/Frag/MT/PT/ML"
        );
    }
}

/// py-motmetrics 1.4.0 agrees with TrackEval on these inputs once its MOTP (mean `1 - IoU`, a
/// fraction) is converted; its fractions are compared here times 100.
#[test]
fn motmetrics_test_txt_matches_py_motmetrics() {
    let Some(data) = testdata() else { return };
    let evals = motmetrics_evals(&data);
    // IDF1 IDP IDR Recall Precision MOTA MOTP(distance) | FP FN IDSW Frag MT PT ML
    #[rustfmt::skip]
    let table: [(&str, [f64; 7], [u64; 7]); 3] = [
        ("TUD-Campus", [0.557659, 0.729730, 0.451253, 0.582173, 0.941441, 0.526462, 0.277201], [13, 150, 7, 7, 1, 6, 1]),
        ("TUD-Stadtmitte", [0.644619, 0.819760, 0.531142, 0.608997, 0.939920, 0.564014, 0.345904], [45, 452, 7, 6, 5, 4, 1]),
        ("COMBINED", [0.624296, 0.799176, 0.512211, 0.602640, 0.940268, 0.555116, 0.330177], [58, 602, 14, 13, 6, 10, 2]),
    ];
    for (e, (seq, v, n)) in evals.iter().zip(&table) {
        let s = &e.scores;
        let got = [
            s.idf1,
            s.idp,
            s.idr,
            s.recall,
            s.precision,
            s.mota,
            100.0 - s.motp,
        ];
        let names = [
            "IDF1",
            "IDP",
            "IDR",
            "Recall",
            "Precision",
            "MOTA",
            "MOTP distance",
        ];
        for k in 0..7 {
            close(names[k], seq, got[k], 100.0 * v[k]);
        }
        assert_eq!(
            [s.fp, s.fn_, s.idsw, s.frag, s.mt, s.pt, s.ml],
            *n,
            "{seq} FP/FN/IDSW/Frag/MT/PT/ML"
        );
    }
}

#[test]
fn folder_evaluation_skips_sequences_without_gt_or_results() {
    let Some(data) = testdata() else { return };
    let report = evaluate_folder(
        &data.join("mot15"),
        &data.join("reference/botsort"),
        BenchmarkChoice::Auto,
    )
    .unwrap();
    let names: Vec<&str> = report.sequences.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["TUD-Campus", "TUD-Stadtmitte"]);
    close("HOTA", "COMBINED", report.combined.scores.hota, 54.287);
    let skipped: Vec<&str> = report.skipped.iter().map(|s| s.name.as_str()).collect();
    // KITTI-17 and PETS09-S2L1 have no gt; the SYNTH-640 results have no sequence folder in mot15.
    for name in ["KITTI-17", "PETS09-S2L1", "SYNTH-640", "SYNTH-640-gmcfile"] {
        assert!(skipped.contains(&name), "{name} not in {skipped:?}");
    }
}
