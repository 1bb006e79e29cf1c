//! `rotrack models fetch mobilesam/encoder_int8` makes the int8 MobileSAM encoder from the f32 one
//! (no download), and `configs/rotrack-full-int8.toml` builds with it; before it is made, the build
//! error says how to make it. Needs `../shared` (the f32 encoder, as the model cache; skipped with
//! a printed reason when absent). The build runs the encoder on ONNX Runtime when ORT_DYLIB_PATH
//! is set, else on tract (slow in debug builds, so it is only checked with ORT).

use std::path::Path;
use std::process::Command;

fn rotrack(args: &[&str], cwd: &Path, models: &Path, user: &Path) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .current_dir(cwd)
        .env("ROTRACK_MODEL_CACHE", models)
        .env("ROTRACK_MODEL_DIR", user)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_int8_encoder_is_made_here_and_the_int8_config_builds_with_it() {
    let Some(shared) = rotrack_testkit::shared_files_or_skip(
        "rotrack models fetch mobilesam/encoder_int8",
        &["models/mobilesam/encoder.onnx", "models/yolox_nano.onnx"],
    ) else {
        return;
    };
    let models = shared.join("models");
    let dir = rotrack_testkit::unique_scratch("models-int8");
    let user = dir.join("user-models");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rotrack-full-int8.toml");
    let config = config.to_str().unwrap();
    let run = |args: &[&str]| rotrack(args, &dir, &models, &user);
    let (ok, _, err) = run(&[
        "sim",
        "--scenario",
        "walk",
        "--frames",
        "3",
        "--out",
        "S",
        "--quiet",
    ]);
    assert!(ok, "{err}");
    let with_ort = rotrack_testkit::ort_library().is_some();

    if with_ort {
        let (ok, _, err) = run(&["check", config, "--sequence", "S"]);
        assert!(!ok, "built without the int8 encoder");
        assert!(
            err.contains("mobilesam/encoder_int8.onnx")
                && err.contains("rotrack models fetch mobilesam/encoder_int8.onnx"),
            "{err}"
        );
    }
    let (ok, out, err) = run(&["models", "fetch", "mobilesam/encoder_int8"]);
    assert!(ok, "{out}\n{err}");
    assert!(
        out.contains("made here from mobilesam/encoder.onnx (int8-matmul)"),
        "{out}"
    );
    assert!(user.join("mobilesam/encoder_int8.onnx").is_file());
    let (ok, out, _) = run(&["models", "list"]);
    assert!(ok);
    assert!(
        out.contains(&format!(
            "found {}",
            user.join("mobilesam/encoder_int8.onnx").display()
        )),
        "{out}"
    );
    // A second fetch verifies the file instead of making it again.
    let (ok, out, _) = run(&["models", "fetch", "mobilesam/encoder_int8"]);
    assert!(ok && out.contains("verified"), "{out}");
    if with_ort {
        let (ok, out, err) = run(&["check", config, "--sequence", "S"]);
        assert!(ok, "{out}\n{err}");
        assert!(out.contains("OK (built for S)"), "{out}");
    } else {
        rotrack_core::skip!("ORT_DYLIB_PATH unset: the int8 config's build not checked");
    }
    // A corrupted file is refused by its sha256, naming it.
    std::fs::write(user.join("mobilesam/encoder_int8.onnx"), b"not a model").unwrap();
    let (ok, _, err) = run(&["models", "fetch", "mobilesam/encoder_int8"]);
    assert!(!ok);
    assert!(
        err.contains("encoder_int8.onnx") && err.contains("sha256"),
        "{err}"
    );
}
