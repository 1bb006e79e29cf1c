//! `rotrack ros2` from outside, with RustDDS on both sides (no Python needed; the interop tests
//! against Cyclone DDS are `scripts/test-dds.sh`): a recording played into the node is tracked frame
//! by frame; Ctrl-C stops the node with status 130; bad flags and a bad `ROS_DOMAIN_ID` are errors
//! naming them. Each test uses its own DDS domain on this machine.
#![cfg(feature = "ros2")]

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::rotrack_in;
use rotrack_testkit::unique_scratch;

/// A domain for this test run and test (0..=232; ROS 2's default 0 avoided).
fn domain(slot: u32) -> String {
    (100 + (std::process::id() * 7 + slot) % 120).to_string()
}

fn node(args: &[&str], domain: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .arg("ros2")
        .args(args)
        .env("ROS_DOMAIN_ID", domain)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Lines of the child's stderr, as they come.
fn stderr_lines(child: &mut std::process::Child) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

fn wait_for(rx: &mpsc::Receiver<String>, needle: &str, log: &mut String) {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
            log.push_str(&l);
            log.push('\n');
            if l.contains(needle) {
                return;
            }
        }
    }
    panic!("`{needle}` never appeared:\n{log}");
}

#[test]
fn a_played_recording_is_tracked_frame_by_frame() {
    let dir = unique_scratch("ros2-play");
    let seq = dir.join("occ");
    let seq_s = seq.to_str().unwrap();
    let (ok, _, err) = rotrack_in(
        &[
            "sim",
            "--scenario",
            "occlusion",
            "--seed",
            "1",
            "--frames",
            "30",
            "--out",
            seq_s,
            "--format",
            "mcap",
            "--quiet",
        ],
        &dir,
    );
    assert!(ok, "{err}");
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/rotrack-external.toml"
    );
    let stats = dir.join("stats.json");
    let d = domain(1);
    let mut n = node(
        &[
            "--config",
            config,
            "--no-drop",
            "--detections-topic",
            "/detections",
            "--max-frames",
            "30",
            "--idle-exit",
            "20",
            "--stats",
            stats.to_str().unwrap(),
        ],
        &d,
    );
    let rx = stderr_lines(&mut n);
    let mut log = String::new();
    wait_for(&rx, "subscribed to", &mut log);
    let rec = dir.join("occ.mcap");
    let det = seq.join("det/det.txt");
    let play = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["ros2", "play"])
        .arg(&rec)
        .arg("--detections")
        .arg(&det)
        .args(["--rate", "1", "--wait-subscribers", "10"])
        .env("ROS_DOMAIN_ID", &d)
        .output()
        .unwrap();
    let play_err = String::from_utf8_lossy(&play.stderr);
    assert!(play.status.success(), "{play_err}");
    assert!(play_err.contains("(30 frames)"), "{play_err}");
    let status = n.wait().unwrap();
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) {
        log.push_str(&l);
        log.push('\n');
    }
    assert!(status.success(), "{log}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["processed"], 30, "{s}\nnode:\n{log}\nplay:\n{play_err}");
    assert_eq!(s["dropped"], 0, "{s}");
    assert_eq!(s["without_depth"], 0, "{s}");
    assert_eq!(s["detections_missing"], 0, "{s}");
    assert_eq!(s["malformed"], serde_json::json!({}), "{s}");
    assert!(s["imu_in"].as_u64().unwrap() > 200, "{s}");
    assert!(log.contains("IMU on, 3D points on"), "{log}");
}

#[test]
fn ctrl_c_stops_the_node_with_130() {
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/rotrack-external.toml"
    );
    let mut n = node(&["--config", config], &domain(2));
    let rx = stderr_lines(&mut n);
    let mut log = String::new();
    wait_for(&rx, "subscribed to", &mut log);
    let killed = Command::new("kill")
        .args(["-INT", &n.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = n.wait().unwrap();
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(100)) {
        log.push_str(&l);
        log.push('\n');
    }
    assert_eq!(status.code(), Some(130), "{log}");
    assert!(
        log.contains("interrupted: the node stopped after 0 frames"),
        "{log}"
    );
}

#[test]
fn bad_flags_and_domains_are_errors_naming_them() {
    let dir = unique_scratch("ros2-bad");
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/rotrack-external.toml"
    );
    let run = |args: &[&str], domain: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
            .arg("ros2")
            .args(args)
            .env("ROS_DOMAIN_ID", domain)
            .current_dir(&dir)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let d = domain(3);
    let cases: &[(&[&str], &str, &str)] = &[
        (&[], &d, "needs --config"),
        (
            &["--config", config, "--namespace", "robot"],
            &d,
            "namespace `robot` must be absolute",
        ),
        (
            &["--config", config, "--node-name", "9x"],
            &d,
            "`9x` is not a valid ROS 2 name",
        ),
        (
            &["--config", config, "--color-topic", "/a b"],
            &d,
            "`/a b` is not a valid ROS 2 name",
        ),
        (
            &["--config", config, "-r", "/a=/b"],
            &d,
            "remap `/a=/b` is not of the form `from:=to`",
        ),
        (
            &["--config", config],
            "999",
            "ROS_DOMAIN_ID = `999` is not a domain id",
        ),
        (
            &["--config", config, "--frame-rate", "0"],
            &d,
            "--frame-rate must be in (0, 1000]",
        ),
        (&["--config", "missing.toml"], &d, "missing.toml"),
        (&["play", "missing.mcap"], &d, "missing.mcap"),
        (
            &["play", "x.mcap", "--rate=-1"],
            &d,
            "--rate must be 0 or positive",
        ),
        (&["--config", config, "--stats", config], &d, "(an input)"),
    ];
    for (args, dom, want) in cases {
        let (ok, err) = run(args, dom);
        assert!(!ok, "{args:?} succeeded");
        assert!(err.contains(want), "{args:?}: expected `{want}` in:\n{err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
