//! `rotrack calibrate --write` on a simulated RGB-D + IMU folder: the offset and the gyro scale it
//! prints land in `camera.toml` (`[imu] time_offset_s`, `[imu] gyro_scale`), and the folder still
//! runs with the imu and gyroflow kinds (the latter printing its summary line).

use std::path::Path;
use std::process::Command;

fn rotrack(args: &[&str], cwd: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "rotrack {args:?} failed:\n{o}\n{e}");
    o
}

/// The numbers of the printed line starting with `key`.
fn numbers(out: &str, key: &str) -> Vec<f64> {
    let line = out
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no `{key}` line in:\n{out}"));
    let value = line.split('#').next().unwrap().split('=').nth(1).unwrap();
    value
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect()
}

#[test]
fn calibrate_write_puts_the_offset_and_gyro_scale_into_camera_toml() {
    let dir = std::env::temp_dir().join(format!("rotrack-cli-calib-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    rotrack(
        &[
            "sim",
            "--scenario",
            "shaky",
            "--frames",
            "90",
            "--out",
            "S",
            "--quiet",
        ],
        &dir,
    );
    // --write alone: the offset, not the scale (whose bias from translation the interval does
    // not show).
    let out = rotrack(&["calibrate", "--sequence", "S", "--write"], &dir);
    let offset = numbers(&out, "time_offset_s")[0];
    assert!(out.contains("95% interval ["), "{out}");
    assert!(out.contains("gyro_scale not written"), "{out}");
    let read = |dir: &Path| -> (f64, Vec<f64>) {
        let text = std::fs::read_to_string(dir.join("S/camera.toml")).unwrap();
        let doc: toml::Table = text.parse().unwrap();
        let imu = doc["imu"].as_table().unwrap();
        let scale = imu
            .get("gyro_scale")
            .and_then(|v| v.as_array())
            .map(|a| a.iter().map(|v| v.as_float().unwrap()).collect())
            .unwrap_or_else(|| vec![1.0; 3]);
        (imu["time_offset_s"].as_float().unwrap(), scale)
    };
    let (written_offset, written) = read(&dir);
    assert!(
        (written_offset - offset).abs() < 1e-4,
        "{written_offset} vs {offset}"
    );
    assert_eq!(written, vec![1.0; 3]);

    // --write-scale: each axis as printed, or 1 where its interval contains 1.
    let out = rotrack(
        &["calibrate", "--sequence", "S", "--write", "--write-scale"],
        &dir,
    );
    let scale = numbers(&out, "gyro_scale    =");
    assert_eq!(scale.len(), 3, "{out}");
    assert!(out.contains("wrote "), "{out}");
    let (_, written) = read(&dir);
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("gyro_scale {axis}:")))
            .unwrap_or_else(|| panic!("no line for axis {axis}:\n{out}"));
        let want = if line.ends_with("writing 1") {
            1.0
        } else {
            scale[i]
        };
        assert!(
            (written[i] - want).abs() < 1e-9,
            "axis {axis}: written {written:?}, printed {scale:?}\n{out}"
        );
    }
    // The simulated gyro has no scale error; 90 frames of a translating robot against the sof
    // reference fit it to about 0.1 (parallax leaks into the slope).
    for s in &written {
        assert!((s - 1.0).abs() < 0.2, "scale {written:?}");
    }
    // The written file is read back and the imu and gyroflow kinds run on it; gyroflow closes
    // the run with its summary line.
    let run = |config: &str, out: &str| {
        let config = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../configs")
            .join(config);
        let printed = rotrack(
            &[
                "run",
                "--config",
                config.to_str().unwrap(),
                "--sequence",
                "S",
                "--out",
                out,
            ],
            &dir,
        );
        assert!(dir.join(out).is_file());
        printed
    };
    run("rotrack.toml", "s.txt");
    let out = run("rotrack-gyroflow.toml", "g.txt");
    assert!(
        out.contains("motion: gyroflow: 89 frames:")
            && out.contains("corrected by the image check"),
        "{out}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
