//! `rotrack eval` on one sequence and one results file gives the row a folder evaluation gives for
//! that sequence; `--points` scores the 3D points against the simulator's truth as the library
//! does; mismatched arguments are errors saying what each must be.

mod common;

use common::rotrack_in;
use rotrack_testkit::unique_scratch;

#[test]
fn one_sequence_one_file_equals_the_folder_row_and_points_are_scored() {
    let dir = unique_scratch("eval-one");
    let ok = |args: &[&str]| {
        let (ok, out, err) = rotrack_in(args, &dir);
        assert!(ok, "rotrack {args:?}:\n{out}\n{err}");
        out
    };
    ok(&[
        "sim",
        "--scenario",
        "occlusion",
        "--seed",
        "2",
        "--frames",
        "60",
        "--out",
        "seqs/occ",
        "--quiet",
    ]);
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/rotrack.toml");
    ok(&[
        "run",
        "--config",
        config,
        "--sequence",
        "seqs/occ",
        "--out",
        "res/occ.txt",
    ]);
    let folder = ok(&[
        "eval",
        "--gt",
        "seqs",
        "--results",
        "res",
        "--format",
        "csv",
    ]);
    let one = ok(&[
        "eval",
        "--gt",
        "seqs/occ",
        "--results",
        "res/occ.txt",
        "--format",
        "csv",
    ]);
    let row = |t: &str, name: &str| {
        t.lines()
            .find(|l| l.starts_with(&format!("{name},")))
            .map(|l| l.split_once(',').unwrap().1.to_string())
            .unwrap_or_else(|| panic!("no {name} row in\n{t}"))
    };
    assert_eq!(row(&one, "occ"), row(&folder, "occ"));
    assert_eq!(row(&one, "COMBINED"), row(&folder, "occ"));

    let out = ok(&[
        "eval",
        "--gt",
        "seqs/occ",
        "--results",
        "res/occ.txt",
        "--points",
        "res/occ.points.csv",
        "--format",
        "json",
    ]);
    // `eval --format json` prints the point metrics as its last line.
    let last_json = |out: &str| -> serde_json::Value {
        serde_json::from_str(out.lines().last().unwrap()).unwrap_or_else(|e| panic!("{e}: {out}"))
    };
    let points = last_json(&out);
    // The library's own figures for the same files.
    let tracks = rotrack_viz::read_run(
        &dir.join("res/occ.txt"),
        Some(&dir.join("res/occ.points.csv")),
    )
    .unwrap();
    let gt = rotrack_eval::read_gt_targets(&dir.join("seqs/occ")).unwrap();
    let m = rotrack_eval::point_metrics(&rotrack_eval::pair_points(&tracks, &gt)).unwrap();
    assert!(m.all.count > 20, "{m:?}");
    assert_eq!(points["all"]["count"], m.all.count);
    assert_eq!(points["occluded"]["count"], m.occluded.count);
    assert!((points["all"]["median_m"].as_f64().unwrap() - m.all.median_m).abs() < 1e-12);
    assert!((points["all"]["p90_m"].as_f64().unwrap() - m.all.p90_m).abs() < 1e-12);
    // A folder of sequences with --points the folder of their points files: the same records
    // (here of the one sequence), pooled.
    let folder_points = [
        "eval",
        "--gt",
        "seqs",
        "--results",
        "res",
        "--points",
        "res",
    ];
    let pooled = ok(&[&folder_points[..], &["--format", "json"]].concat());
    let pooled = last_json(&pooled);
    assert_eq!(pooled["all"], points["all"]);
    assert_eq!(pooled["by_source"], points["by_source"]);
    // The stated sigma is scored: the share of depth errors within 2 sigma, as the library's.
    let cover = points["all"]["within_2sigma"].as_f64().unwrap();
    assert!(
        (cover - m.all.within_2sigma.unwrap()).abs() < 1e-12 && cover > 0.5,
        "{cover}"
    );

    // --point-records: one row per scored record (and the missing ones), with the same errors;
    // --point-plot: a PNG.
    let outputs = [
        "--point-records",
        "records.csv",
        "--point-plot",
        "points.png",
    ];
    ok(&[&folder_points[..], &outputs].concat());
    let text = std::fs::read_to_string(dir.join("records.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("sequence,frame,id,truth_id,source,hidden,x,y,z,true_x,true_y,true_z,error_m,sigma_m")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), m.all.count + m.all.missing);
    assert!(rows.iter().all(|r| r.len() == 14 && r[0] == "occ"));
    let mut errors: Vec<f64> = rows
        .iter()
        .filter_map(|r| r[12].parse::<f64>().ok().filter(|e| e.is_finite()))
        .collect();
    errors.sort_by(f64::total_cmp);
    let median = if errors.len() % 2 == 1 {
        errors[errors.len() / 2]
    } else {
        0.5 * (errors[errors.len() / 2 - 1] + errors[errors.len() / 2])
    };
    // The file rounds to 0.1 mm.
    assert!(
        (median - m.all.median_m).abs() < 2e-4,
        "{median} {}",
        m.all.median_m
    );
    let png = std::fs::read(dir.join("points.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 10_000,
        "{}",
        png.len()
    );

    for (args, want) in [
        (
            &["eval", "--gt", "seqs/occ", "--results", "res"][..],
            "--results must be its results file",
        ),
        (
            &["eval", "--gt", "seqs", "--results", "res/occ.txt"][..],
            "--gt must be its sequence",
        ),
        (
            &[
                "eval",
                "--gt",
                "seqs",
                "--results",
                "res",
                "--points",
                "res/occ.points.csv",
            ][..],
            "--points is the folder of their <sequence>.points.csv files",
        ),
    ] {
        let (ok, _, err) = rotrack_in(args, &dir);
        assert!(!ok, "{args:?}");
        assert!(err.contains(want), "{args:?}: {err}");
    }

    // An output that is one of eval's inputs is refused, and the input is left as it was.
    let before: Vec<Vec<u8>> = ["res/occ.txt", "res/occ.points.csv", "seqs/occ/gt/gt.txt"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect();
    for (flag, file, role) in [
        ("--point-records", "res/occ.txt", "the results"),
        ("--point-records", "res/occ.points.csv", "the points"),
        ("--point-plot", "seqs/occ/gt/gt.txt", "the ground truth"),
    ] {
        let args = [&folder_points[..], &[flag, file]].concat();
        let (ok, _, err) = rotrack_in(&args, &dir);
        assert!(!ok, "{args:?}");
        assert!(
            err.contains(&format!("would overwrite {role}")),
            "{args:?}: {err}"
        );
    }
    for (f, b) in ["res/occ.txt", "res/occ.points.csv", "seqs/occ/gt/gt.txt"]
        .iter()
        .zip(&before)
    {
        assert_eq!(&std::fs::read(dir.join(f)).unwrap(), b, "{f}");
    }
}
