//! Property tests: perfect tracker, an id swap, empty results and empty ground truth, and random
//! inputs that must not panic and must keep the counting identities.

use rotrack_eval::{
    evaluate_sequence, read_rows, BenchmarkChoice, BoxRow, FileKind, Scores, SequenceEval,
    SequenceInput,
};
use rotrack_testkit::Lcg;

fn eval(gt: Vec<BoxRow>, results: Vec<BoxRow>, frames: u32) -> Scores {
    let input = SequenceInput::new("synthetic", frames, gt, results).expect("valid rows");
    evaluate_sequence(&input, BenchmarkChoice::Auto)
        .expect("evaluates")
        .scores
}

fn percents(s: &Scores) -> [(&'static str, f64); 16] {
    [
        ("HOTA", s.hota),
        ("DetA", s.det_a),
        ("AssA", s.ass_a),
        ("DetRe", s.det_re),
        ("DetPr", s.det_pr),
        ("AssRe", s.ass_re),
        ("AssPr", s.ass_pr),
        ("LocA", s.loc_a),
        ("MOTA", s.mota),
        ("MOTP", s.motp),
        ("MODA", s.moda),
        ("Recall", s.recall),
        ("Precision", s.precision),
        ("IDF1", s.idf1),
        ("IDR", s.idr),
        ("IDP", s.idp),
    ]
}

/// Five objects walking across the image, each present on one contiguous span of frames.
fn walkers(frames: u32) -> Vec<BoxRow> {
    let mut rows = Vec::new();
    for id in 1..=5u64 {
        let (start, end) = (id as u32 * 3, frames - (id as u32 % 3) * 4);
        for f in start..=end {
            let x = 40.0 * id as f64 + 2.5 * f as f64;
            rows.push(BoxRow::new(
                f,
                id,
                [x, 30.0 + 7.0 * id as f64, 30.0 + id as f64, 80.0],
            ));
        }
    }
    rows
}

#[test]
fn perfect_tracker_scores_100() {
    let gt = walkers(60);
    let ids = 5;
    let s = eval(gt.clone(), gt, 60);
    for (name, v) in percents(&s) {
        assert!((v - 100.0).abs() < 1e-9, "{name} = {v}");
    }
    assert_eq!((s.fp, s.fn_, s.idsw, s.frag), (0, 0, 0, 0));
    assert_eq!((s.mt, s.pt, s.ml), (ids, 0, 0));
}

#[test]
fn perfect_tracker_on_tud_ground_truth_scores_100() {
    const GT: &str = "testdata/mot15/TUD-Stadtmitte/gt/gt.txt";
    let Some(shared) = rotrack_testkit::shared_files_or_skip("perfect tracker on TUD", &[GT])
    else {
        return;
    };
    let gt_file = shared.join(GT);
    let gt = read_rows(&gt_file, FileKind::GroundTruth, Some(179)).unwrap();
    // Results carry no class column (this gt's column 8 holds world coordinates).
    let results: Vec<BoxRow> = gt
        .iter()
        .map(|r| BoxRow::new(r.frame, r.id, r.tlwh))
        .collect();
    let s = eval(gt, results, 179);
    for (name, v) in percents(&s) {
        assert!((v - 100.0).abs() < 1e-9, "{name} = {v}");
    }
    assert_eq!((s.fp, s.fn_, s.idsw), (0, 0, 0));
}

/// Two objects far apart; the tracker swaps their ids from frame 11 of 20 on.
#[test]
fn id_swap_halfway_gives_exact_idsw_and_idf1() {
    let n = 20u32;
    let mut gt = Vec::new();
    let mut res = Vec::new();
    for f in 1..=n {
        let a = [10.0 + f as f64, 10.0, 40.0, 90.0];
        let b = [300.0 - f as f64, 10.0, 40.0, 90.0];
        gt.push(BoxRow::new(f, 1, a));
        gt.push(BoxRow::new(f, 2, b));
        let swapped = f > n / 2;
        res.push(BoxRow::new(f, if swapped { 8 } else { 7 }, a));
        res.push(BoxRow::new(f, if swapped { 7 } else { 8 }, b));
    }
    let s = eval(gt, res, n);
    assert_eq!(s.idsw, 2);
    assert_eq!((s.idtp, s.idfn, s.idfp), (20, 20, 20));
    assert!((s.idf1 - 50.0).abs() < 1e-9, "IDF1 {}", s.idf1);
    assert!(
        (s.mota - 100.0 * 38.0 / 40.0).abs() < 1e-9,
        "MOTA {}",
        s.mota
    );
    assert_eq!((s.fp, s.fn_, s.frag), (0, 0, 0));
    // Each id pair is matched on half of the frames: AssA = 10 / (20 + 20 - 10) = 1/3.
    assert!((s.ass_a - 100.0 / 3.0).abs() < 1e-9, "AssA {}", s.ass_a);
    assert!((s.det_a - 100.0).abs() < 1e-9);
    assert!(
        (s.hota - 100.0 * (1.0f64 / 3.0).sqrt()).abs() < 1e-9,
        "HOTA {}",
        s.hota
    );
}

fn assert_finite(s: &Scores) {
    for (name, v) in percents(s) {
        assert!(v.is_finite(), "{name} is {v}");
    }
}

#[test]
fn empty_results_score_zero_not_nan() {
    let gt = walkers(30);
    let n_gt = gt.len() as u64;
    let s = eval(gt, Vec::new(), 30);
    assert_finite(&s);
    for (name, v) in percents(&s) {
        // TrackEval sets LocA to 1 when nothing matched (a mean over no matches).
        let want = if name == "LocA" { 100.0 } else { 0.0 };
        assert_eq!(v, want, "{name}");
    }
    assert_eq!((s.fn_, s.fp, s.idfn, s.ml, s.mt), (n_gt, 0, n_gt, 5, 0));
}

#[test]
fn empty_ground_truth_is_handled_as_trackeval() {
    let res = walkers(30);
    let n = res.len() as u64;
    let s = eval(Vec::new(), res.clone(), 30);
    assert_finite(&s);
    // TrackEval returns before computing the CLEAR ratios: MOTA stays 0, not -FP.
    assert_eq!(
        (s.mota, s.moda, s.hota, s.idf1, s.det_a),
        (0.0, 0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!((s.fp, s.idfp, s.fn_, s.ml), (n, n, 0, 0));
    // Both empty: zeros, no panic.
    let z = eval(Vec::new(), Vec::new(), 30);
    assert_finite(&z);
    assert_eq!((z.mota, z.hota, z.fp, z.fn_), (0.0, 0.0, 0, 0));
    // COMBINED recomputes MOTA from the sums, so an empty-gt sequence pulls it down.
    let with_gt = SequenceInput::new("a", 30, walkers(30), walkers(30)).unwrap();
    let without = SequenceInput::new("b", 30, Vec::new(), res).unwrap();
    let a = evaluate_sequence(&with_gt, BenchmarkChoice::Auto).unwrap();
    let b = evaluate_sequence(&without, BenchmarkChoice::Auto).unwrap();
    let c = SequenceEval::combined([&a, &b]).scores;
    let gt_dets = a.scores.gt_dets as f64;
    assert!(
        (c.mota - 100.0 * (gt_dets - n as f64) / gt_dets).abs() < 1e-9,
        "{}",
        c.mota
    );
    assert_eq!(c.fp, n);
}

#[test]
fn combined_of_one_sequence_equals_it() {
    let gt = walkers(40);
    let mut res = walkers(40);
    res.retain(|r| r.frame % 7 != 0);
    for r in &mut res {
        r.tlwh[0] += 4.0;
    }
    let e = evaluate_sequence(
        &SequenceInput::new("s", 40, gt, res).unwrap(),
        BenchmarkChoice::Auto,
    )
    .unwrap();
    let c = SequenceEval::combined([&e]);
    for ((name, a), (_, b)) in percents(&e.scores).iter().zip(percents(&c.scores)) {
        assert!((a - b).abs() < 1e-9, "{name}: {a} vs {b}");
    }
}

fn random_rows(rng: &mut Lcg, frames: u32, ids: u64, p: f64) -> Vec<BoxRow> {
    let mut rows = Vec::new();
    for f in 1..=frames {
        for id in 0..ids {
            if rng.unit() < p {
                // Boxes cluster so that they overlap often; some have zero size.
                let w = if rng.unit() < 0.05 {
                    0.0
                } else {
                    5.0 + 40.0 * rng.unit()
                };
                rows.push(BoxRow::new(
                    f,
                    id,
                    [
                        100.0 * rng.unit(),
                        60.0 * rng.unit(),
                        w,
                        10.0 + 50.0 * rng.unit(),
                    ],
                ));
            }
        }
    }
    rows
}

#[test]
fn random_inputs_keep_the_counting_identities() {
    let mut rng = Lcg(7);
    let mut all = Vec::new();
    for case in 0..40 {
        let frames = 1 + (case % 13) as u32 * 3;
        let (p_gt, p_res) = (0.3 + 0.6 * rng.unit(), 0.3 + 0.6 * rng.unit());
        let gt = random_rows(&mut rng, frames, 1 + case % 9, p_gt);
        let res = random_rows(&mut rng, frames, 1 + (case * 7) % 11, p_res);
        let (g, t) = (gt.len() as u64, res.len() as u64);
        let e = evaluate_sequence(
            &SequenceInput::new(format!("r{case}"), frames, gt, res).unwrap(),
            BenchmarkChoice::Auto,
        )
        .unwrap();
        let s = &e.scores;
        assert_finite(s);
        assert_eq!((s.tp + s.fn_, s.tp + s.fp), (g, t), "case {case}");
        assert_eq!((s.idtp + s.idfn, s.idtp + s.idfp), (g, t), "case {case}");
        assert_eq!(s.mt + s.pt + s.ml, s.gt_ids, "case {case}");
        for (name, v) in percents(s) {
            let lo = if name == "MOTA" || name == "MODA" {
                f64::NEG_INFINITY
            } else {
                0.0
            };
            assert!(v >= lo && v <= 100.0 + 1e-9, "case {case}: {name} = {v}");
        }
        for a in 0..19 {
            assert_eq!(e.counts.hota.tp[a] + e.counts.hota.fn_[a], g as f64);
            assert_eq!(e.counts.hota.tp[a] + e.counts.hota.fp[a], t as f64);
        }
        all.push(e);
    }
    let c = SequenceEval::combined(&all);
    assert_finite(&c.scores);
}
