//! `rotrack tune` end to end on simulator sequences: the same seed gives the same `trials.csv`
//! byte for byte, and `best.toml` through `rotrack run` + `rotrack eval` scores exactly the HOTA
//! that `trials.csv` recorded for the best trial.

#![cfg(feature = "ablation")]

use std::path::{Path, PathBuf};
use std::process::Command;

fn rotrack(args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rotrack {args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
}

fn sim(dir: &Path, seed: u32) -> PathBuf {
    let seq = dir.join("seqs").join(format!("shaky-{seed}"));
    rotrack(&[
        os("sim"),
        os("--scenario"),
        os("shaky"),
        os("--seed"),
        os(&seed.to_string()),
        os("--frames"),
        os("40"),
        os("--out"),
        seq.as_os_str(),
    ]);
    seq
}

fn tune(base: &Path, space: &Path, seqs: &[PathBuf], out: &Path, jobs: &str) -> String {
    let mut args = vec![
        os("tune"),
        os("--config"),
        base.as_os_str(),
        os("--space"),
        space.as_os_str(),
        os("--trials"),
        os("8"),
        os("--seed"),
        os("4"),
        os("--jobs"),
        os(jobs),
        os("--out"),
        out.as_os_str(),
        os("--sequences"),
    ];
    args.extend(seqs.iter().map(|s| s.as_os_str()));
    rotrack(&args)
}

#[test]
fn tune_is_reproducible_and_best_toml_scores_what_trials_csv_recorded() {
    let dir = rotrack_testkit::scratch("cli-tune");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let base = root.join("configs/botsort.toml");
    let space = root.join("configs/tune/botsort-space.toml");
    let seqs = vec![sim(&dir, 1), sim(&dir, 2)];
    let printed = tune(&base, &space, &seqs, &dir.join("a"), "1");
    assert!(printed.contains("best: trial"), "{printed}");
    tune(&base, &space, &seqs, &dir.join("b"), "2");
    let csv = std::fs::read_to_string(dir.join("a/trials.csv")).unwrap();
    assert_eq!(
        csv,
        std::fs::read_to_string(dir.join("b/trials.csv")).unwrap(),
        "the same seed with --jobs 1 and 2"
    );

    // The best complete trial of trials.csv.
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let best = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[col("status")] == "complete")
        .max_by(|a, b| {
            let (x, y): (f64, f64) = (
                a[col("HOTA")].parse().unwrap(),
                b[col("HOTA")].parse().unwrap(),
            );
            x.total_cmp(&y).then(b[0].cmp(a[0]))
        })
        .unwrap();
    let recorded: f64 = best[col("HOTA")].parse().unwrap();
    let best_toml = std::fs::read_to_string(dir.join("a/best.toml")).unwrap();
    assert!(
        best_toml.contains(&format!("trial {} of 8", best[0])),
        "{best_toml}"
    );

    // rotrack run with best.toml on each sequence, rotrack eval over the folder.
    let results = dir.join("results");
    for s in &seqs {
        let name = s.file_name().unwrap().to_string_lossy().into_owned();
        let out = results.join(format!("{name}.txt"));
        rotrack(&[
            os("run"),
            os("--config"),
            dir.join("a/best.toml").as_os_str(),
            os("--sequence"),
            s.as_os_str(),
            os("--out"),
            out.as_os_str(),
            os("--quiet"),
        ]);
    }
    let json = rotrack(&[
        os("eval"),
        os("--gt"),
        dir.join("seqs").as_os_str(),
        os("--results"),
        results.as_os_str(),
        os("--format"),
        os("json"),
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let hota = v["combined"]["scores"]["HOTA"].as_f64().unwrap();
    assert_eq!(hota, recorded, "best.toml through run + eval vs trials.csv");

    // Tuning again from that best.toml into the same folder would overwrite the base config: refused
    // before anything is written.
    let best = dir.join("a/best.toml");
    let again = dir.join("a");
    let mut args = vec![
        os("tune"),
        os("--config"),
        best.as_os_str(),
        os("--space"),
        space.as_os_str(),
        os("--trials"),
        os("2"),
        os("--out"),
        again.as_os_str(),
        os("--sequences"),
    ];
    args.extend(seqs.iter().map(|s| s.as_os_str()));
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(&args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("best.toml"), "{err}");
    assert_eq!(std::fs::read_to_string(&best).unwrap(), best_toml);
    assert_eq!(
        std::fs::read_to_string(dir.join("a/trials.csv")).unwrap(),
        csv
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
