//! A run keeps the source's times: `<out>.times.csv` has each frame's time and, for a recording,
//! its header stamp since the epoch; the Foxglove file (`--viz`) is stamped on the recording's
//! clock (so it overlays the recording) and carries the camera calibration.

mod common;

use common::{motfile_config, rotrack_in};

#[test]
fn a_recording_run_keeps_its_stamps() {
    let dir = rotrack_testkit::unique_scratch("cli-stamps");
    let seq = dir.join("walk");
    let (ok, _, err) = rotrack_in(
        &[
            "sim",
            "--scenario",
            "walk",
            "--seed",
            "2",
            "--frames",
            "20",
            "--out",
            seq.to_str().unwrap(),
            "--format",
            "mcap",
            "--quiet",
        ],
        &dir,
    );
    assert!(ok, "{err}");
    let config = motfile_config(&dir);
    let rec = dir.join("walk.mcap");
    let out = dir.join("rec.txt");
    let viz = dir.join("rec.viz.mcap");
    let (ok, _, err) = rotrack_in(
        &[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--sequence",
            rec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--viz",
            viz.to_str().unwrap(),
            "--quiet",
        ],
        &dir,
    );
    assert!(ok, "{err}");
    let times = std::fs::read_to_string(dir.join("rec.times.csv")).unwrap();
    let rows: Vec<Vec<&str>> = times
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(times.lines().next(), Some("frame,time_s,stamp_ns"));
    assert_eq!(rows.len(), 20);
    let stamp = |r: &Vec<&str>| r[2].parse::<i64>().unwrap();
    let first = stamp(&rows[0]);
    // The simulator stamps its recordings from 1.7e9 s since the epoch.
    assert!(first > 1_600_000_000_000_000_000, "{times}");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], (k + 1).to_string());
        let t: f64 = r[1].parse().unwrap();
        assert_eq!(stamp(r) - first, (t * 1e9).round() as i64, "{times}");
        assert!((t - k as f64 / 30.0).abs() < 2e-3, "frame {}: {t}", k + 1);
    }
    let (ok, shown, err) = rotrack_in(&["inspect", viz.to_str().unwrap()], &dir);
    assert!(ok, "{err}");
    assert!(shown.contains("since the epoch"), "{shown}");
    assert!(
        shown.contains(&format!("{}.", first / 1_000_000_000)),
        "the viz file starts at the recording's first stamp {first}:\n{shown}"
    );
    assert!(shown.contains("/camera/color/camera_info"), "{shown}");
    assert!(shown.contains("foxglove.CameraCalibration"), "{shown}");

    // A folder has no absolute times: the column is empty.
    let out = dir.join("folder.txt");
    let (ok, _, err) = rotrack_in(
        &[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--sequence",
            seq.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        &dir,
    );
    assert!(ok, "{err}");
    let times = std::fs::read_to_string(dir.join("folder.times.csv")).unwrap();
    assert!(times.lines().nth(1).unwrap().ends_with(','), "{times}");
}
