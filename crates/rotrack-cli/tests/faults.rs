//! Faults (issue 32): no command overwrites one of its inputs (a clash is refused naming both
//! paths and roles, nothing written), SIGTERM stops `rotrack run` as Ctrl-C does (exit 143), and two
//! `rotrack ablate` runs on one `--out` do not run at once.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{long_sequence, motfile_config};

const BIN: &str = env!("CARGO_BIN_EXE_rotrack");

fn scratch(name: &str) -> PathBuf {
    rotrack_testkit::scratch(&format!("faults-{name}"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rotrack(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// A 4-frame simulated RGB-D + IMU sequence (with `<seq>.mcap` when `mcap`).
fn sim(dir: &Path, mcap: bool) -> PathBuf {
    let seq = dir.join("seq");
    let mut args = vec![
        "sim",
        "--scenario",
        "walk",
        "--frames",
        "4",
        "--quiet",
        "--out",
        p(&seq),
    ];
    if mcap {
        args.extend(["--format", "mcap"]);
    }
    let o = rotrack(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    seq
}

/// Asserts the command failed with a clash naming the output's role and the input's role and path.
fn refused(o: &Output, output_role: &str, input_role: &str, input: &Path) {
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "not refused: {e}");
    assert!(
        e.contains(output_role)
            && e.contains(&format!("would overwrite {input_role} "))
            && e.contains(&input.display().to_string())
            && e.contains("(an input)"),
        "{e}"
    );
}

fn botsort() -> PathBuf {
    repo().join("configs/botsort.toml")
}

#[test]
fn run_refuses_out_over_the_detections_through_dotdot_and_symlinks() {
    let dir = scratch("run-det");
    let seq = sim(&dir, false);
    let det = seq.join("det/det.txt");
    let before = std::fs::read(&det).unwrap();
    let cfg = botsort();
    for out in [det.clone(), seq.join("gt/../det/det.txt")] {
        let o = rotrack(&[
            "run",
            "--config",
            p(&cfg),
            "--sequence",
            p(&seq),
            "--out",
            p(&out),
        ]);
        refused(&o, "--out results", "the detections", &det);
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(seq.join("det"), dir.join("link")).unwrap();
        let out = dir.join("link/det.txt");
        let o = rotrack(&[
            "run",
            "--config",
            p(&cfg),
            "--sequence",
            p(&seq),
            "--out",
            p(&out),
        ]);
        refused(&o, "--out results", "the detections", &det);
    }
    assert_eq!(std::fs::read(&det).unwrap(), before);
    let left: Vec<_> = std::fs::read_dir(seq.join("det")).unwrap().collect();
    assert_eq!(left.len(), 1, "a temporary was left");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_refuses_out_over_its_config_and_base() {
    let dir = scratch("run-cfg");
    let seq = sim(&dir, false);
    let base = dir.join("base.toml");
    std::fs::copy(botsort(), &base).unwrap();
    let cfg = dir.join("cfg.toml");
    std::fs::write(&cfg, "base = \"base.toml\"\nname = \"v\"\n").unwrap();
    let o = rotrack(&[
        "run",
        "--config",
        p(&cfg),
        "--sequence",
        p(&seq),
        "--out",
        p(&cfg),
    ]);
    refused(&o, "--out results", "the config", &cfg);
    let o = rotrack(&[
        "run",
        "--config",
        p(&cfg),
        "--sequence",
        p(&seq),
        "--out",
        p(&base),
    ]);
    refused(&o, "--out results", "the base config", &base);
    assert!(std::fs::read_to_string(&cfg).unwrap().starts_with("base ="));
    // Two outputs on one file are refused too.
    let r = dir.join("r.txt");
    let o = rotrack(&[
        "run",
        "--config",
        p(&cfg),
        "--sequence",
        p(&seq),
        "--out",
        p(&r),
        "--masks",
        p(&r),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("same file"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_refuses_points_over_the_imu_file_and_the_next_run_works() {
    let dir = scratch("run-imu");
    let seq = sim(&dir, false);
    let cfg = repo().join("configs/rotrack.toml");
    let imu = seq.join("imu.csv");
    let out = dir.join("r.txt");
    let points = seq.join("det/../imu.csv");
    let o = rotrack(&[
        "run",
        "--config",
        p(&cfg),
        "--sequence",
        p(&seq),
        "--out",
        p(&out),
        "--points",
        p(&points),
    ]);
    refused(&o, "--points", "the IMU file", &imu);
    assert!(!out.exists());
    let o = rotrack(&[
        "run",
        "--config",
        p(&cfg),
        "--sequence",
        p(&seq),
        "--out",
        p(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn convert_refuses_to_replace_its_input() {
    let dir = scratch("convert");
    let seq = sim(&dir, true);
    let rec = dir.join("seq.mcap");
    let mtime = std::fs::metadata(&rec).unwrap().modified().unwrap();
    let o = rotrack(&["convert", "--quiet", p(&rec), p(&rec)]);
    refused(&o, "the converted recording", "the recording", &rec);
    assert_eq!(std::fs::metadata(&rec).unwrap().modified().unwrap(), mtime);
    // A folder into itself.
    let o = rotrack(&["convert", "--quiet", p(&seq), p(&dir.join("seq/."))]);
    refused(&o, "the converted folder", "the sequence", &seq);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn draw_refuses_frames_or_animation_over_its_inputs() {
    let dir = scratch("draw");
    let seq = sim(&dir, false);
    let results = dir.join("r.txt");
    let o = rotrack(&[
        "run",
        "--config",
        p(&botsort()),
        "--sequence",
        p(&seq),
        "--out",
        p(&results),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = std::fs::read(&results).unwrap();
    let frames = dir.join("frames");
    let o = rotrack(&[
        "draw",
        "--sequence",
        p(&seq),
        "--results",
        p(&results),
        "--out",
        p(&frames),
        "--gif",
        p(&results),
    ]);
    refused(&o, "the animation", "the results", &results);
    assert_eq!(std::fs::read(&results).unwrap(), before);
    assert!(!frames.exists(), "the frames folder was written");
    // Frames drawn into the image folder would replace the images.
    let img = std::fs::read_dir(seq.join("img1"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    if img.extension().is_some_and(|e| e == "png") {
        let o = rotrack(&[
            "draw",
            "--sequence",
            p(&seq),
            "--results",
            p(&results),
            "--no-gif",
            "--out",
            p(&seq.join("img1")),
        ]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && e.contains("--out frame") && e.contains("(an input)"),
            "{e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sim_refuses_a_scenario_inside_its_out() {
    let dir = scratch("sim");
    let out = dir.join("seq");
    std::fs::create_dir_all(&out).unwrap();
    let scenario = out.join("sim.toml");
    std::fs::copy(repo().join("configs/sim/walk.toml"), &scenario).unwrap();
    let before = std::fs::read(&scenario).unwrap();
    let o = rotrack(&[
        "sim",
        "--scenario",
        p(&scenario),
        "--frames",
        "2",
        "--quiet",
        "--out",
        p(&out),
    ]);
    refused(&o, "--out file sim.toml", "the scenario", &scenario);
    assert_eq!(std::fs::read(&scenario).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn ablate_refuses_a_report_file_that_is_an_input() {
    let dir = scratch("ablate-clash");
    let seq = sim(&dir, false);
    let cfg = motfile_config(&dir);
    let out = dir.join("report");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink(&cfg, out.join("metrics.csv")).unwrap();
    let o = rotrack(&[
        "ablate",
        "--configs",
        p(&cfg),
        "--sequences",
        p(&seq),
        "--out",
        p(&out),
    ]);
    refused(&o, "--out report file", "the config", &cfg);
    assert!(!out.join("report.md").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

fn wait_for(what: &str, child: &mut std::process::Child, done: impl Fn() -> bool) {
    let started = Instant::now();
    while !done() {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "{what} never happened"
        );
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the process ended before {what}: {status:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(unix)]
#[test]
fn sigterm_leaves_complete_results_no_temporary_and_exit_143() {
    let dir = scratch("sigterm");
    let frames = 500_000;
    let seq = dir.join("L");
    long_sequence(&seq, frames);
    let cfg = motfile_config(&dir);
    let res = dir.join("res");
    let out = res.join("L.txt");
    let mut child = Command::new(BIN)
        .args([
            "run",
            "--config",
            p(&cfg),
            "--sequence",
            p(&seq),
            "--out",
            p(&out),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("the first results", &mut child, || {
        std::fs::read_dir(&res)
            .map(|d| d.map(|e| e.unwrap().metadata().unwrap().len()).sum::<u64>() > 0)
            .unwrap_or(false)
    });
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(143), "{stderr}");
    assert!(stderr.contains("stopped after frame"), "{stderr}");
    let names: Vec<String> = std::fs::read_dir(&res)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut names = names;
    names.sort();
    assert_eq!(
        names,
        vec!["L.times.csv".to_string(), "L.txt".to_string()],
        "a temporary was left"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.ends_with('\n'));
    let mut last = 0;
    let mut per_frame = std::collections::BTreeMap::<u32, usize>::new();
    for line in text.lines() {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(cols.len(), 10, "torn line `{line}`");
        let f: u32 = cols[0].parse().unwrap();
        assert!(f >= last);
        last = f;
        *per_frame.entry(f).or_default() += 1;
    }
    assert!(last > 0 && last < frames, "last frame {last}");
    // Whole frames: the last frame has as many rows as the one before it (two boxes each).
    if let Some((&f, &n)) = per_frame.iter().next_back() {
        if let Some(&m) = per_frame.get(&(f - 1)) {
            assert_eq!(n, m, "frame {f} is cut short");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn a_second_ablate_on_one_out_is_refused_and_a_stale_lock_is_taken_over() {
    let dir = scratch("ablate-lock");
    let long = dir.join("L");
    long_sequence(&long, 400_000);
    let cfg = motfile_config(&dir);
    let out = dir.join("report");
    let lock = out.join(".rotrack-ablate.lock");
    let mut first = Command::new(BIN)
        .args([
            "ablate",
            "--configs",
            p(&cfg),
            "--sequences",
            p(&long),
            "--out",
            p(&out),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = first.id().to_string();
    wait_for("the lock", &mut first, || {
        std::fs::read_to_string(&lock).is_ok_and(|s| s.trim() == pid)
    });
    let o = rotrack(&[
        "ablate",
        "--configs",
        p(&cfg),
        "--sequences",
        p(&long),
        "--out",
        p(&out),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains(&format!("pid {pid}")),
        "{e}"
    );
    // Killed (SIGKILL): the lock file stays behind, stale.
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(lock.is_file());
    let tiny = dir.join("tiny");
    std::fs::create_dir_all(tiny.join("det")).unwrap();
    std::fs::write(
        tiny.join("seqinfo.ini"),
        "[Sequence]\nname=tiny\nimDir=img1\nframeRate=30\nseqLength=3\nimWidth=640\nimHeight=480\nimExt=.jpg\n",
    )
    .unwrap();
    std::fs::write(
        tiny.join("det/det.txt"),
        "1,-1,10,10,40,90,0.9\n2,-1,12,10,40,90,0.9\n",
    )
    .unwrap();
    let o = rotrack(&[
        "ablate",
        "--configs",
        p(&cfg),
        "--sequences",
        p(&tiny),
        "--out",
        p(&out),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("stale lock") && e.contains(&format!("pid {pid}")),
        "{e}"
    );
    assert!(!lock.exists(), "the lock was not released");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_of_out_says_missing_folders_are_created() {
    for cmd in ["run", "ablate", "draw", "sim", "convert"] {
        let o = rotrack(&[cmd, "--help"]);
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains("created"), "{cmd} --help: {text}");
    }
}

#[test]
fn a_missing_sequence_is_named_once_as_missing() {
    let dir = rotrack_testkit::unique_scratch("missing-seq");
    let gone = dir.join("no-such-sequence");
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/botsort.toml");
    let out = dir.join("out.txt");
    let (ok, _, err) = common::rotrack_in(
        &[
            "run",
            "--config",
            config,
            "--sequence",
            gone.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &dir,
    );
    assert!(!ok);
    assert!(
        err.contains("no-such-sequence: no such file or folder"),
        "{err}"
    );
    assert!(
        !err.contains("seqinfo.ini"),
        "a missing folder is not a missing seqinfo.ini: {err}"
    );
    // Each cause once: a file error's text is not repeated as its own cause.
    let (ok, _, err) = common::rotrack_in(&["check", "/no/such/config.toml"], &dir);
    assert!(!ok);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(!err.contains("Stack backtrace"), "{err}");
}

#[test]
fn draw_takes_the_side_files_refuses_frames_outside_and_can_be_quiet() {
    let dir = scratch("draw-side");
    let seq = sim(&dir, false);
    let results = dir.join("r.txt");
    let o = rotrack(&[
        "run",
        "--config",
        p(&repo().join("configs/rotrack.toml")),
        "--sequence",
        p(&seq),
        "--out",
        p(&results),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("r.points.csv").is_file());
    let frames = dir.join("frames");
    let draw = |extra: &[&str]| {
        let mut args = vec![
            "draw",
            "--sequence",
            p(&seq),
            "--results",
            p(&results),
            "--out",
            p(&frames),
            "--no-gif",
        ];
        args.extend_from_slice(extra);
        rotrack(&args)
    };
    let o = draw(&["--frames", "2"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("3D points: ") && out.contains("r.points.csv (found beside the results)"),
        "{out}"
    );
    assert!(out.contains("1 frames drawn"), "{out}");
    // A frame the 4-frame sequence does not have: an error naming it, nothing drawn.
    let o = draw(&["--frames", "2,400"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("--frames 400: not in") && err.contains("(frames 1 to 4)"),
        "{err}"
    );
    let o = draw(&["--frames", "3", "--quiet"]);
    assert!(o.status.success());
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(frames.join("000003.png").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}
