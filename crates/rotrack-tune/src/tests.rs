//! Studies on small hand-made MOT sequences (people crossing, noisy detections with dropouts), so
//! that each trial takes milliseconds and the scores differ between trials.

use std::path::{Path, PathBuf};

use rotrack_pipeline::PipelineConfig;

use crate::study::{tune, Study, TunePlan};
use crate::trial::{evaluate_config, Objective, TrialStatus};
use crate::{SamplerKind, Space, TuneError};

fn tmp(name: &str) -> PathBuf {
    rotrack::link();
    let d = std::env::temp_dir().join(format!("rotrack-tune-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A deterministic generator in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A 60-frame sequence: four people walking (two of them crossing), detections with position
/// noise, varied scores, dropouts while occluded and a few low-score false positives.
fn sequence(root: &Path, name: &str, seed: u64) -> PathBuf {
    let dir = root.join(name);
    std::fs::create_dir_all(dir.join("gt")).unwrap();
    std::fs::create_dir_all(dir.join("det")).unwrap();
    let frames = 60;
    std::fs::write(
        dir.join("seqinfo.ini"),
        format!("[Sequence]\nname={name}\nimDir=img1\nframeRate=30\nseqLength={frames}\nimWidth=640\nimHeight=480\nimExt=.jpg\n"),
    )
    .unwrap();
    let mut rng = Lcg(seed);
    let people = [
        (60.0, 200.0, 4.5, 0.0),
        (360.0, 210.0, -4.0, 0.2),
        (300.0, 120.0, 0.5, 1.5),
        (150.0, 300.0, 1.5, -0.8),
    ];
    let (mut gt, mut det) = (String::new(), String::new());
    for f in 1..=frames {
        for (id, &(x0, y0, vx, vy)) in people.iter().enumerate() {
            let t = f as f64;
            let (x, y) = (x0 + vx * t, y0 + vy * t);
            gt.push_str(&format!("{f},{},{x:.1},{y:.1},50.0,120.0,1,1,1\n", id + 1));
            // People 1 and 2 cross near frame 300 / 8.5 ≈ 35: the farther one is often missed.
            let crossing = id == 1 && (30..=40).contains(&f);
            if crossing && rng.next() < 0.7 || rng.next() < 0.08 {
                continue;
            }
            let score = 0.25 + 0.7 * rng.next();
            let (nx, ny) = (rng.next() * 8.0 - 4.0, rng.next() * 8.0 - 4.0);
            det.push_str(&format!(
                "{f},-1,{:.1},{:.1},{:.1},{:.1},{score:.3},-1,-1,-1\n",
                x + nx,
                y + ny,
                50.0 + nx,
                120.0 + ny
            ));
        }
        if rng.next() < 0.2 {
            let (x, y) = (rng.next() * 500.0, rng.next() * 300.0);
            det.push_str(&format!(
                "{f},-1,{x:.1},{y:.1},40.0,90.0,{:.3},-1,-1,-1\n",
                0.15 + 0.5 * rng.next()
            ));
        }
    }
    std::fs::write(dir.join("gt").join("gt.txt"), gt).unwrap();
    std::fs::write(dir.join("det").join("det.txt"), det).unwrap();
    dir
}

const BASE: &str = "name = \"byte\"\n\
[detector]\nkind = \"motfile\"\npath = \"{sequence_dir}/det/det.txt\"\n\
[associator]\nkind = \"byte\"\n\
[tracker]\ntrack_buffer = 30\n";

const SPACE: &str = "[associator]\n\
high_thresh = { uniform = [0.3, 0.8] }\n\
match_thresh = { uniform = [0.5, 0.95] }\n\
[tracker]\n\
track_buffer = { int = [2, 60] }\n";

struct Setup {
    dir: PathBuf,
    base: PathBuf,
    space: PathBuf,
    seqs: Vec<PathBuf>,
}

fn setup(name: &str, sequences: usize) -> Setup {
    let dir = tmp(name);
    let base = dir.join("base.toml");
    std::fs::write(&base, BASE).unwrap();
    let space = dir.join("space.toml");
    std::fs::write(&space, SPACE).unwrap();
    let seqs = (0..sequences)
        .map(|i| sequence(&dir.join("seqs"), &format!("s{i}"), 11 + i as u64))
        .collect();
    Setup {
        dir,
        base,
        space,
        seqs,
    }
}

fn plan(s: &Setup, out: &str, trials: usize, seed: u64) -> TunePlan {
    let mut p = TunePlan::new(
        s.base.clone(),
        s.space.clone(),
        s.seqs.clone(),
        s.dir.join(out),
    );
    p.trials = trials;
    p.seed = seed;
    p.jobs = 1;
    p
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_seeded_study_is_reproducible_and_its_best_toml_scores_what_it_recorded() {
    let s = setup("seeded", 2);
    let one = tune(plan(&s, "a", 12, 5)).unwrap();
    let mut p = plan(&s, "b", 12, 5);
    p.jobs = 2;
    let two = tune(p).unwrap();
    let csv = read(&s.dir.join("a/trials.csv"));
    assert_eq!(
        csv,
        read(&s.dir.join("b/trials.csv")),
        "the same seed, other --jobs"
    );
    assert_eq!(
        read(&s.dir.join("a/best.toml")),
        read(&s.dir.join("b/best.toml"))
    );
    assert_eq!(csv.lines().count(), 13, "{csv}");
    assert_eq!(one.complete, 12);
    // The trials differ: a search, not one config twelve times.
    let hotas: std::collections::BTreeSet<String> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(7).unwrap().to_string())
        .collect();
    assert!(hotas.len() >= 4, "{csv}");
    // Another seed, other trials.
    tune(plan(&s, "c", 12, 6)).unwrap();
    assert_ne!(csv, read(&s.dir.join("c/trials.csv")));

    // best.toml (base + the tuned keys) scores exactly the recorded objective.
    let (id, best, params) = two.best.clone().unwrap();
    let cfg = PipelineConfig::from_file(&s.dir.join("b/best.toml")).unwrap();
    let evals: Vec<_> = s
        .seqs
        .iter()
        .map(|q| evaluate_config(&cfg, q).unwrap())
        .collect();
    let combined = rotrack_eval::SequenceEval::combined(&evals);
    assert_eq!(combined.scores.hota, best, "trial {id} {params:?}");
    let row = csv
        .lines()
        .find(|l| l.starts_with(&format!("{id},")))
        .unwrap();
    assert_eq!(row.split(',').nth(7).unwrap(), best.to_string(), "{row}");
    // Trial 0 is the base config's own values (the test base leaves them at their defaults),
    // so the best is never below the base.
    let first = csv.lines().nth(1).unwrap();
    assert!(first.starts_with("0,0,complete,0.6,0.8,30,"), "{first}");
    assert_eq!(
        first.split(',').nth(6).unwrap(),
        two.base_objective.unwrap().to_string()
    );
    assert!(best >= two.base_objective.unwrap());
    let md = read(&s.dir.join("b/report.md"));
    assert!(
        md.contains("| base |") && md.contains("## What each key explains"),
        "{md}"
    );
    #[cfg(feature = "plots")]
    for png in ["convergence.png", "slices.png"] {
        assert!(
            std::fs::metadata(s.dir.join("b").join(png)).unwrap().len() > 5000,
            "{png}"
        );
    }
    let _ = std::fs::remove_dir_all(&s.dir);
}

#[test]
fn tpe_and_random_propose_different_trials_after_the_random_start() {
    let s = setup("samplers", 1);
    let mut p = plan(&s, "tpe", 12, 3);
    p.startup = Some(4);
    tune(p).unwrap();
    let mut p = plan(&s, "random", 12, 3);
    p.startup = Some(4);
    p.sampler = SamplerKind::Random;
    tune(p).unwrap();
    let tpe = read(&s.dir.join("tpe/trials.csv"));
    let random = read(&s.dir.join("random/trials.csv"));
    let (t, r): (Vec<&str>, Vec<&str>) = (tpe.lines().collect(), random.lines().collect());
    assert_eq!(t[..5], r[..5], "the random start is shared");
    assert_ne!(t[5..], r[5..]);
    let _ = std::fs::remove_dir_all(&s.dir);
}

#[test]
fn resume_reuses_only_finished_records_of_the_same_study() {
    let s = setup("resume", 2);
    tune(plan(&s, "out", 8, 2)).unwrap();
    let out = s.dir.join("out");
    let csv = read(&out.join("trials.csv"));
    // One record gone, one cut in half: both run again, the rest are reused.
    std::fs::remove_file(out.join("trials/00003.json")).unwrap();
    let t = read(&out.join("trials/00005.json"));
    std::fs::write(out.join("trials/00005.json"), &t[..t.len() / 2]).unwrap();
    let mut p = plan(&s, "out", 8, 2);
    p.resume = true;
    let again = tune(p).unwrap();
    assert_eq!(again.resumed, 6);
    assert_eq!(read(&out.join("trials.csv")), csv);
    // Another space: nothing of the old study is reused.
    std::fs::write(&s.space, SPACE.replace("[2, 60]", "[3, 60]")).unwrap();
    let mut p = plan(&s, "out", 8, 2);
    p.resume = true;
    assert_eq!(tune(p).unwrap().resumed, 0);
    // Without --resume the old records are removed first.
    std::fs::write(&s.space, SPACE).unwrap();
    let fresh = tune(plan(&s, "out", 8, 2)).unwrap();
    assert_eq!(fresh.resumed, 0);
    assert_eq!(read(&out.join("trials.csv")), csv);
    let _ = std::fs::remove_dir_all(&s.dir);
}

#[test]
fn successive_halving_stops_weak_trials_on_the_first_sequences() {
    let s = setup("halving", 4);
    let mut p = plan(&s, "out", 16, 1);
    p.halving = Some(2);
    let sum = tune(p).unwrap();
    assert!(sum.pruned > 0, "{sum:?}");
    assert_eq!(sum.complete + sum.pruned, 16);
    let study_csv = read(&s.dir.join("out/trials.csv"));
    for line in study_csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let runs: usize = f[10].parse().unwrap();
        match f[2] {
            "complete" => assert_eq!(runs, 4, "{line}"),
            "pruned" => assert!(runs < 4, "{line}"),
            other => panic!("{other}: {line}"),
        }
    }
    // The first batch has no earlier trials to compare with: none of it is pruned.
    for line in study_csv.lines().skip(1).take(4) {
        assert!(line.contains(",complete,"), "{line}");
    }
    assert_eq!(crate::study::rungs(4, Some(2)), vec![1, 2, 4]);
    assert_eq!(crate::study::rungs(10, Some(3)), vec![1, 2, 4, 10]);
    assert_eq!(crate::study::rungs(5, None), vec![5]);
    let _ = std::fs::remove_dir_all(&s.dir);
}

#[test]
fn a_failing_trial_is_recorded_and_the_study_goes_on() {
    let s = setup("failing", 2);
    // The second sequence's detections break at a late line: every trial fails there.
    let det = s.seqs[1].join("det/det.txt");
    let mut text = read(&det);
    text.push_str("59,-1,10,10,oops,20,0.9,-1,-1,-1\n");
    std::fs::write(&det, text).unwrap();
    let sum = tune(plan(&s, "out", 4, 1)).unwrap();
    assert_eq!(sum.failed, 4);
    assert!(sum.best.is_none() && sum.best_toml.is_none());
    let csv = read(&s.dir.join("out/trials.csv"));
    assert!(csv.contains(",failed,") && csv.contains("det.txt"), "{csv}");
    let md = read(&s.dir.join("out/report.md"));
    assert!(md.contains("## Failed trials"), "{md}");
    let _ = std::fs::remove_dir_all(&s.dir);
}

#[test]
fn bad_spaces_and_sequences_are_errors_naming_them() {
    let s = setup("bad", 1);
    let base = rotrack_pipeline::read_config_table(&s.base).unwrap();
    let check = |text: &str| -> String {
        match Space::parse(text, "space.toml").and_then(|mut sp| sp.check_against(&base)) {
            Ok(()) => panic!("accepted: {text}"),
            Err(e) => e.to_string(),
        }
    };
    let cases = [
        ("", "", "empty"),
        ("[associator]\nmatch_thresh = 0.8\n", "associator.match_thresh", "expected a distribution"),
        ("[associator]\nmatch = { uniform = [0.1, 0.2] }\n", "associator.match", "not a key of [associator]"),
        ("[assoc]\nmatch_thresh = { uniform = [0.1, 0.2] }\n", "assoc.match_thresh", "not a component table"),
        ("[associator]\nmatch_thresh = { uniform = [0.5, 1.5] }\n", "associator.match_thresh", "stated range"),
        ("[associator]\nmatch_thresh = { uniform = [0.9, 0.5] }\n", "associator.match_thresh", "lo < hi"),
        ("[associator]\nmatch_thresh = { choice = [\"high\"] }\n", "associator.match_thresh", "choice \"high\""),
        ("[associator]\nfuse_score = { choice = [1, 0] }\n", "associator.fuse_score", "boolean"),
        ("[associator]\nfuse_score = { uniform = [0.0, 1.0] }\n", "associator.fuse_score", "use `choice`"),
        ("[tracker]\ntrack_buffer = { uniform = [10.0, 20.0] }\n", "tracker.track_buffer", "use `int`"),
        ("[tracker]\ntrack_buffer = { int = [-5, 20] }\n", "tracker.track_buffer", "stated range"),
        ("[tracker]\nkalman = { choice = [\"xywh\", \"abcd\"] }\n", "tracker.kalman", "abcd"),
        ("[tracker]\ntrack_buffer = { int = [1, 5], choice = [1] }\n", "tracker.track_buffer", "one distribution"),
        ("[detector]\nmin_score = { log-uniform = [0.0, 0.5] }\n", "detector.min_score", "0 < lo"),
        ("[associator]\nmatch_thresh = { choice = [] }\n", "associator.match_thresh", "at least one"),
        ("\"associator.match_thresh\" = { uniform = [0.6, 0.7] }\n[associator]\nmatch_thresh = { uniform = [0.6, 0.7] }\n", "", "twice"),
    ];
    for (text, key, what) in cases {
        let e = check(text);
        assert!(
            e.contains("space.toml") && e.contains(key) && e.contains(what),
            "{text:?} -> {e}"
        );
    }
    // A dotted key written whole is the same key; an integer range on a real key is fine.
    let mut ok = Space::parse(
        "\"associator.match_thresh\" = { uniform = [0.6, 0.9] }\n[tracker]\nnew_track_thresh = { choice = [0.5, 0.7] }\n",
        "space.toml",
    )
    .unwrap();
    ok.check_against(&base).unwrap();
    assert_eq!(ok.params[0].key, "associator.match_thresh");

    // A sequence without ground truth, and no trials.
    std::fs::remove_file(s.seqs[0].join("gt/gt.txt")).unwrap();
    let e = Study::open(plan(&s, "out", 4, 1)).unwrap_err().to_string();
    assert!(e.contains("s0") && e.contains("no ground truth"), "{e}");
    let mut p = plan(&s, "out", 0, 1);
    p.trials = 0;
    assert!(matches!(Study::open(p), Err(TuneError::Study(_))));
    let _ = std::fs::remove_dir_all(&s.dir);
}

#[test]
fn the_space_parser_survives_mutated_input() {
    // Thousands of byte-level mutations of a valid space: an error or a space, never a panic.
    let s = setup("fuzz", 1);
    let base = rotrack_pipeline::read_config_table(&s.base).unwrap();
    let seed_text = format!(
        "{SPACE}[detector]\nmin_score = {{ log-uniform = [0.01, 0.5] }}\n\"tracker.new_track_thresh\" = {{ choice = [0.5, 0.7, 0.9] }}\n"
    );
    let alphabet = b"[]{}=,.\"'0123456789-+eE_ abcdefghijklmnopqrstuvwxyz\n#";
    let mut rng = Lcg(99);
    let mut parsed = 0;
    for _ in 0..4000 {
        let mut b = seed_text.clone().into_bytes();
        for _ in 0..1 + (rng.next() * 4.0) as usize {
            let i = (rng.next() * b.len() as f64) as usize % b.len().max(1);
            let c = alphabet[(rng.next() * alphabet.len() as f64) as usize % alphabet.len()];
            match (rng.next() * 3.0) as u32 {
                0 => b[i] = c,
                1 => b.insert(i, c),
                _ => {
                    b.remove(i);
                }
            }
            if b.is_empty() {
                break;
            }
        }
        let text = String::from_utf8_lossy(&b);
        if let Ok(mut sp) = Space::parse(&text, "fuzz.toml") {
            parsed += 1;
            if parsed % 8 == 0 {
                let _ = sp.check_against(&base);
            }
        }
    }
    assert!(parsed > 100, "{parsed} mutated spaces parsed");
    let _ = std::fs::remove_dir_all(&s.dir);
}

#[test]
fn trial_specs_round_trip_through_json() {
    // The Ray driver sends specs and results as JSON: they must come back equal.
    let s = setup("json", 1);
    let mut study = Study::open(plan(&s, "out", 4, 1)).unwrap();
    let specs = study.next_batch().unwrap();
    assert_eq!(specs.len(), 4);
    // Asking again before telling is refused.
    assert!(study.next_batch().is_err());
    for spec in &specs {
        let text = serde_json::to_string(spec).unwrap();
        let back: crate::TrialSpec = serde_json::from_str(&text).unwrap();
        assert_eq!(&back, spec);
        let r = crate::run_trial(&back);
        assert_eq!(r.status, TrialStatus::Complete, "{:?}", r.error);
        let rt: crate::TrialResult =
            serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(rt, r);
        study.tell(rt).unwrap();
    }
    assert!(study.next_batch().unwrap().is_empty());
    assert!(
        study.tell(crate::run_trial(&specs[0])).is_err(),
        "told twice"
    );
    assert_eq!(Objective::Weighted.name(), "weighted");
    let _ = std::fs::remove_dir_all(&s.dir);
}
