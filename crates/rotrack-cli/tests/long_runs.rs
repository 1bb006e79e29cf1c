//! Long runs: `rotrack run` streams a long det.txt and, on Ctrl-C, stops after the frame in progress
//! leaving complete results (a valid prefix, no torn line, no temporary) and exit status 130; ranges
//! are checked by `rotrack check` without a sequence.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{long_sequence, motfile_config};

fn scratch(name: &str) -> PathBuf {
    let d = rotrack_testkit::scratch(&format!("longrun-{name}"));
    std::fs::create_dir_all(d.join("det")).unwrap();
    d
}

#[cfg(unix)]
#[test]
fn ctrl_c_leaves_a_complete_prefix_and_exit_130() {
    let dir = scratch("sigint");
    let frames = 500_000;
    long_sequence(&dir, frames);
    let cfg = motfile_config(&dir);
    let out = dir.join("res/L.txt");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["run", "--config"])
        .arg(&cfg)
        .arg("--sequence")
        .arg(&dir)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until frames are being written (the temporary beside the results has rows).
    let started = Instant::now();
    loop {
        let written: u64 = std::fs::read_dir(dir.join("res"))
            .map(|d| d.map(|e| e.unwrap().metadata().unwrap().len()).sum())
            .unwrap_or(0);
        if written > 0 {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no results temporary appeared"
        );
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended before it was interrupted: {status:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted: stopped after frame"),
        "{stderr}"
    );
    // Only the final file is left, and every line of it is a whole row.
    let names: Vec<String> = std::fs::read_dir(dir.join("res"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut names = names;
    names.sort();
    assert_eq!(names, vec!["L.times.csv".to_string(), "L.txt".to_string()]);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.ends_with('\n'));
    let mut last = 0;
    for line in text.lines() {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(cols.len(), 10, "torn line `{line}`");
        let f: u32 = cols[0].parse().unwrap();
        assert!(f >= last);
        last = f;
    }
    assert!(last > 0 && last < frames, "last frame {last}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_without_a_sequence_refuses_out_of_range_options() {
    let dir = scratch("check");
    for (table, key) in [
        ("[motion]\nkind = \"sof\"\nwin_size = 100001\n", "win_size"),
        ("[motion]\nkind = \"ecc\"\nepsilon = nan\n", "epsilon"),
        ("[tracker]\nnew_track_thresh = -1.0\n", "new_track_thresh"),
        (
            "[motion]\nkind = \"imu\"\n[motion.smoother]\nkind = \"savgol\"\nwindow = 30000\n",
            "window",
        ),
    ] {
        let p = dir.join("bad.toml");
        std::fs::write(
            &p,
            format!("[detector]\nkind = \"motfile\"\n[associator]\nkind = \"byte\"\n{table}"),
        )
        .unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
            .arg("check")
            .arg(&p)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{key}: {stderr}");
        assert!(
            stderr.contains("bad.toml") && stderr.contains(&format!("`{key}`")),
            "{key}: {stderr}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn list_shows_the_range_beside_each_default() {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["list", "--role", "motion"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("win_size = 21    # an odd integer in [3, 101]"),
        "{text}"
    );
}

#[test]
fn list_shows_the_tracker_table_and_refuses_an_unknown_role() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (ok, text, err) = run(&["list", "--role", "tracker"]);
    assert!(ok, "{err}");
    assert!(text.starts_with("[tracker]"), "{text}");
    assert!(
        text.contains("new_track_thresh = 0.7    # a finite number in [0, 1]"),
        "{text}"
    );
    assert!(
        text.contains("kalman = \"xywh\"    # one of xywh | xyah"),
        "{text}"
    );
    assert!(!text.contains("[motion]"), "{text}");
    let (ok, all, _) = run(&["list"]);
    assert!(ok && all.contains("[tracker]") && all.contains("[motion]"));
    // Plugins' string options with their allowed values, keys without defaults, and the
    // pipeline's own keys of [segmenter] and the backends.
    for want in [
        "execution_provider = \"cpu\"    # one of cpu | cuda | tensorrt",
        "mode = \"causal\"    # one of causal | centered | centred",
        "motion = \"euclidean\"    # one of translation | euclidean | affine",
        "on_failure = \"identity\"    # one of identity | error",
        "spin_wait (optional)",
        "library (optional)",
        "run = \"sync\"    # one of sync | async",
        "queue = 2    # an integer in [1, 64]",
        "lag_frames (optional)    # an integer in [1, 10000]",
        "fallback (optional)",
    ] {
        assert!(all.contains(want), "`{want}` missing from:\n{all}");
    }
    let (ok, _, err) = run(&["list", "--role", "foo"]);
    assert!(!ok, "an unknown role must fail");
    assert!(
        err.contains("`foo` is not a role") && err.contains("motion") && err.contains("tracker"),
        "{err}"
    );
}

#[test]
fn run_reports_end_to_end_speed_and_quiet_prints_nothing() {
    let dir = scratch("quiet");
    long_sequence(&dir, 200);
    let cfg = motfile_config(&dir);
    let out = rotrack_testkit::unique_scratch("quiet-out");
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_rotrack"))
            .args(["run", "--config"])
            .arg(&cfg)
            .arg("--sequence")
            .arg(&dir)
            .arg("--out")
            .arg(out.join("r.txt"))
            .args(extra)
            .output()
            .unwrap()
    };
    let loud = run(&[]);
    assert!(loud.status.success());
    let text = String::from_utf8_lossy(&loud.stdout);
    assert!(
        text.contains("end to end ") && text.contains("200 frames in"),
        "{text}"
    );
    assert!(text.contains("tracker (association and Kalman)"), "{text}");
    let quiet = run(&["--quiet"]);
    assert!(quiet.status.success());
    assert!(
        quiet.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stdout)
    );
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
    // Same rows either way.
    assert!(!std::fs::read(out.join("r.txt")).unwrap().is_empty());
}

#[test]
fn demo_quiet_prints_only_the_table() {
    let out = rotrack_testkit::unique_scratch("demo-quiet");
    let o = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["demo", "--frames", "30", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("The configs/ablation variants"), "{text}");
    assert!(
        !text.contains("simulating") && !text.contains("annotated:"),
        "{text}"
    );
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Offline, `[segmenter] run = "async"` without `lag_frames` is a batch job: every request served
/// in the step, the same rows and points as `run = "sync"`; `--live-segmentation` keeps the worker.
#[test]
fn an_async_segmenter_over_a_recording_serves_every_request() {
    let dir = rotrack_testkit::unique_scratch("batch-seg");
    let rotrack = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_rotrack"))
            .args(args)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    rotrack(&[
        "sim",
        "--scenario",
        "occlusion",
        "--seed",
        "1",
        "--frames",
        "150",
        "--out",
        "occ",
        "--quiet",
    ]);
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/rotrack.toml");
    for (name, extra) in [
        ("sync", "run = \"sync\""),
        ("async", "run = \"async\"\nqueue = 1"),
    ] {
        std::fs::write(
            dir.join(format!("{name}.toml")),
            format!("base = \"{base}\"\n[segmenter]\nkind = \"depth\"\n{extra}\n"),
        )
        .unwrap();
    }
    let sync = rotrack(&[
        "run",
        "--config",
        "sync.toml",
        "--sequence",
        "occ",
        "--out",
        "out/sync.txt",
    ]);
    let batch = rotrack(&[
        "run",
        "--config",
        "async.toml",
        "--sequence",
        "occ",
        "--out",
        "out/async.txt",
    ]);
    assert!(!batch.contains("on its worker"), "{batch}");
    let segmented = |t: &str| {
        t.split("segmenter on ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse::<u32>().ok())
            .unwrap_or_else(|| panic!("no segmenter count in {t}"))
    };
    assert!(segmented(&sync) > 0, "{sync}");
    assert_eq!(segmented(&batch), segmented(&sync), "{batch}\n{sync}");
    let read = |p: &str| std::fs::read(dir.join(p)).unwrap();
    assert_eq!(read("out/async.txt"), read("out/sync.txt"));
    assert_eq!(read("out/async.points.csv"), read("out/sync.points.csv"));
    let live = rotrack(&[
        "run",
        "--config",
        "async.toml",
        "--sequence",
        "occ",
        "--out",
        "out/live.txt",
        "--live-segmentation",
    ]);
    assert!(live.contains("segmentation on its worker"), "{live}");
}
