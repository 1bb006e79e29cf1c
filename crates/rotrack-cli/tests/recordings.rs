//! The recording commands end to end: `sim --format mcap`, `inspect`, `run` on the MCAP (identical
//! to the folder run), `convert` to a ROS 1 bag and back to a folder, and `calibrate` on the MCAP.

use std::path::Path;

mod common;
use common::rotrack_in as rotrack;

#[test]
fn sim_inspect_run_convert_and_calibrate_a_recording() {
    let dir = std::env::temp_dir().join(format!("rotrack-cli-rec-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rotrack.toml");
    let config = config.to_str().unwrap();
    let ok = |args: &[&str]| {
        let (ok, out, err) = rotrack(args, &dir);
        assert!(ok, "rotrack {args:?} failed:\n{out}\n{err}");
        out
    };
    let out = ok(&[
        "sim",
        "--scenario",
        "walk",
        "--frames",
        "30",
        "--out",
        "W",
        "--quiet",
        "--format",
        "mcap",
    ]);
    assert!(out.contains("W.mcap (30 frames"), "{out}");

    let out = ok(&["inspect", "W.mcap"]);
    for needle in [
        "/camera/color/image_raw",
        "640x480 rgb8",
        "/camera/imu",
        "30 frames",
        "ready for RMC and 3D target points",
    ] {
        assert!(out.contains(needle), "inspect lacks `{needle}`:\n{out}");
    }

    ok(&[
        "run",
        "--config",
        config,
        "--sequence",
        "W",
        "--out",
        "folder.txt",
    ]);
    ok(&[
        "run",
        "--config",
        config,
        "--sequence",
        "W.mcap",
        "--out",
        "mcap.txt",
    ]);
    let read = |n: &str| std::fs::read_to_string(dir.join(n)).unwrap();
    assert_eq!(read("folder.txt"), read("mcap.txt"));
    assert_eq!(read("folder.points.csv"), read("mcap.points.csv"));

    // MCAP -> ROS 1 bag (inspected), MCAP -> folder (with det/ and gt/ from the companion folder),
    // and the folder runs the same again.
    ok(&["convert", "W.mcap", "W2.bag", "--quiet"]);
    let out = ok(&["inspect", "W2.bag"]);
    assert!(
        out.contains("ROS 1 bag") && out.contains("sensor_msgs/Image"),
        "{out}"
    );
    let out = ok(&["convert", "W.mcap", "W3", "--quiet"]);
    assert!(out.contains("with det and gt"), "{out}");
    ok(&[
        "run",
        "--config",
        config,
        "--sequence",
        "W3",
        "--out",
        "w3.txt",
    ]);
    assert_eq!(read("folder.points.csv"), read("w3.points.csv"));

    let out = ok(&["calibrate", "--sequence", "W.mcap"]);
    assert!(out.contains("time_offset_s"), "{out}");

    // A topic that is not there: the error names the flag's topic and lists the recording's.
    let (ok2, _, err) = rotrack(
        &[
            "run",
            "--config",
            config,
            "--sequence",
            "W.mcap",
            "--out",
            "x.txt",
            "--color-topic",
            "/cam/rgb",
        ],
        &dir,
    );
    assert!(
        !ok2 && err.contains("/cam/rgb") && err.contains("/camera/color/image_raw"),
        "{err}"
    );
    // Converting onto an existing folder is refused and leaves it alone.
    let (ok3, _, err) = rotrack(&["convert", "W.mcap", "W3", "--quiet"], &dir);
    assert!(!ok3 && err.contains("exists"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
