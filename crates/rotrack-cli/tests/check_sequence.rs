//! `rotrack check --sequence` opens the sequence as `rotrack run` does: the simulator's RGB-D folder,
//! its MCAP and ROS 1 bag recordings (no `seqinfo.ini` beside them) all build, with the config's
//! `[source]` options and the topic flags; a topic the recording lacks is refused.

use std::path::Path;

mod common;
use common::rotrack_in as rotrack;

#[test]
fn check_builds_for_every_source_run_accepts() {
    let dir = std::env::temp_dir().join(format!("rotrack-cli-check-seq-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let ok = |args: &[&str]| {
        let (ok, out, err) = rotrack(args, &dir);
        assert!(ok, "rotrack {args:?} failed:\n{out}\n{err}");
        out
    };
    for format in ["mcap", "bag"] {
        ok(&[
            "sim",
            "--scenario",
            "walk",
            "--frames",
            "5",
            "--out",
            &format!("S-{format}"),
            "--quiet",
            "--format",
            format,
        ]);
    }
    assert!(!dir.join("S-mcap.mcap").with_extension("ini").exists());
    for config in ["rotrack.toml", "botsort.toml", "rotrack-gyroflow.toml"] {
        let config = configs.join(config);
        let config = config.to_str().unwrap();
        for seq in ["S-mcap", "S-mcap.mcap", "S-bag.bag"] {
            let out = ok(&["check", config, "--sequence", seq]);
            assert_eq!(
                out,
                format!("{config}: OK (built for {seq})\n"),
                "{config} on {seq}"
            );
        }
    }
    // A topic the recording lacks: refused as `run` refuses it.
    let config = configs.join("rotrack.toml");
    let config = config.to_str().unwrap();
    let (ok_check, _, err) = rotrack(
        &[
            "check",
            config,
            "--sequence",
            "S-mcap.mcap",
            "--color-topic",
            "/no/such/topic",
        ],
        &dir,
    );
    assert!(!ok_check, "a missing topic passed");
    assert!(err.contains("/no/such/topic"), "{err}");
    // Without `--sequence`, the same config still checks.
    assert_eq!(ok(&["check", config]), format!("{config}: OK\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A recording without `det/det.txt` beside it: `inspect` says so and names the configs that fit,
/// a config reading det.txt fails naming them, and each of them builds for it (and, where the model
/// is in the cache, tracks it).
#[test]
fn a_recording_without_detections_is_pointed_at_the_detector_configs() {
    let dir = rotrack_testkit::unique_scratch("no-det-recording");
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let (ok, _, err) = rotrack(
        &[
            "sim",
            "--scenario",
            "walk",
            "--frames",
            "5",
            "--out",
            "S",
            "--quiet",
            "--format",
            "mcap",
        ],
        &dir,
    );
    assert!(ok, "{err}");
    // The recording alone, as a robot would have it: no companion folder.
    let lone = dir.join("lone");
    std::fs::create_dir_all(&lone).unwrap();
    std::fs::rename(dir.join("S.mcap"), lone.join("R.mcap")).unwrap();
    let (ok, out, err) = rotrack(&["inspect", "R.mcap"], &lone);
    assert!(ok, "{err}");
    assert!(
        out.contains("detections   none") && out.contains("configs/recording/yolox-imu.toml"),
        "{out}"
    );
    let sof = configs.join("botsort-sof.toml");
    let (ok, _, err) = rotrack(
        &[
            "run",
            "--config",
            sof.to_str().unwrap(),
            "--sequence",
            "R.mcap",
            "--out",
            "r.txt",
        ],
        &lone,
    );
    assert!(!ok);
    assert!(
        err.contains("det/det.txt: no detections file")
            && err.contains("configs/recording/yolox-sof.toml"),
        "{err}"
    );
    let mut n = 0;
    for entry in std::fs::read_dir(configs.join("recording")).unwrap() {
        let config = entry.unwrap().path();
        let (ok, out, err) = rotrack(
            &["check", config.to_str().unwrap(), "--sequence", "R.mcap"],
            &lone,
        );
        // A build needs the model: where the cache lacks it, the error names the model.
        if ok {
            assert!(out.contains("OK (built for R.mcap)"), "{out}");
        } else {
            assert!(
                err.contains("yolox_nano") || err.contains("mobilesam"),
                "{config:?}: {err}"
            );
            rotrack_testkit::skip_or_fail(&format!("building {config:?} needs its model: {err}"));
        }
        n += 1;
    }
    assert_eq!(n, 4, "yolox-sof, yolox-imu, yolox-gyroflow, full");
}

/// A variant drops inherited keys with `unset`; `check --print` shows the merged config with the
/// file of each value; an `unset` of a key the base does not set, or without a base, is an error.
#[test]
fn unset_drops_inherited_keys_and_print_shows_where_values_come_from() {
    let dir = rotrack_testkit::unique_scratch("unset");
    let full = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rotrack-full.toml");
    let full = full.to_str().unwrap();
    let write = |name: &str, text: &str| std::fs::write(dir.join(name), text).unwrap();
    write(
        "noun.toml",
        &format!("base = \"{full}\"\n[segmenter]\nrun = \"sync\"\n"),
    );
    write(
        "sync.toml",
        &format!("base = \"{full}\"\nunset = [\"segmenter.queue\"]\n[segmenter]\nrun = \"sync\"\n"),
    );
    write(
        "typo.toml",
        &format!("base = \"{full}\"\nunset = [\"segmenter.qeue\"]\n"),
    );
    write("alone.toml", "unset = [\"segmenter.queue\"]\n[detector]\nkind = \"external\"\n[associator]\nkind = \"byte\"\n");
    let (ok, _, err) = rotrack(&["check", "noun.toml"], &dir);
    assert!(!ok);
    assert!(
        err.contains("unset = [\"segmenter.queue\"]"),
        "the error says how to drop it: {err}"
    );
    let (ok, out, err) = rotrack(&["check", "sync.toml", "--print"], &dir);
    assert!(ok, "{err}");
    assert!(out.contains("run = \"sync\"    # sync.toml"), "{out}");
    assert!(
        out.contains(&format!("kind = \"mobilesam\"    # {full}")),
        "{out}"
    );
    assert!(
        out.contains("kind = \"imu\"    # ") && out.contains("configs/rotrack.toml"),
        "{out}"
    );
    assert!(!out.contains("queue"), "{out}");
    assert!(out.trim_end().ends_with("sync.toml: OK"), "{out}");
    let (ok, _, err) = rotrack(&["check", "typo.toml"], &dir);
    assert!(!ok);
    assert!(
        err.contains("`segmenter.qeue` is not set by the base chain"),
        "{err}"
    );
    let (ok, _, err) = rotrack(&["check", "alone.toml"], &dir);
    assert!(!ok);
    assert!(err.contains("this file has no `base`"), "{err}");
}
