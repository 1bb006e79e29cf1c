//! A user's own footage: a simulated sequence's colour frames encoded to MP4 by an independent
//! encoder (FFmpeg's libx264 through PyAV), tracked by `rotrack run` with a shipped recording
//! config, score within 1 HOTA point of the same frames read as a plain PNG folder; `inspect` and
//! `draw` take the video; `draw --mp4` writes one. Needs `ROTRACK_PYAV_PYTHON`
//! (scripts/video-venv.sh; SKIP without it, a failure under `ROTRACK_REQUIRE_PYTHON=1`) and
//! YOLOX-Nano in the model cache (SKIP without, a failure under `ROTRACK_REQUIRE_SHARED=1`).

mod common;

use std::path::Path;
use std::process::Command;

use common::rotrack_in;

fn encode(py: &Path, frames: &Path, out: &Path) {
    let o = Command::new(py)
        .arg(rotrack_testkit::pyav_codec_script())
        .arg("encode")
        .arg(frames)
        .arg(out)
        .args(["30", "18"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// HOTA of the COMBINED row of `rotrack eval`.
fn hota(dir: &Path, gt: &Path, results: &Path) -> f64 {
    let (ok, out, err) = rotrack_in(
        &[
            "eval",
            "--gt",
            gt.to_str().unwrap(),
            "--results",
            results.to_str().unwrap(),
        ],
        dir,
    );
    assert!(ok, "{err}");
    let row = out
        .lines()
        .find(|l| l.starts_with("COMBINED"))
        .unwrap_or_else(|| panic!("{out}"));
    row.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn a_video_tracks_as_well_as_its_png_frames() {
    let Some(py) = rotrack_testkit::pyav_python() else {
        return;
    };
    let cache = std::env::var("ROTRACK_MODEL_CACHE").unwrap_or_default();
    if cache.is_empty() || !Path::new(&cache).join("yolox_nano.onnx").is_file() {
        rotrack_testkit::skip_or_fail(&format!(
            "the video test runs YOLOX-Nano: no yolox_nano.onnx in ROTRACK_MODEL_CACHE ({cache})"
        ));
        return;
    }
    let dir = rotrack_testkit::unique_scratch("cli-video");
    let seq = dir.join("walk");
    let (ok, _, err) = rotrack_in(
        &[
            "sim",
            "--scenario",
            "walk",
            "--seed",
            "1",
            "--frames",
            "150",
            "--out",
            seq.to_str().unwrap(),
            "--quiet",
        ],
        &dir,
    );
    assert!(ok, "{err}");
    // The video is named apart from the sequence folder, so that it has no companion det.txt.
    let mp4 = dir.join("clip.mp4");
    encode(&py, &seq.join("img1"), &mp4);

    let (ok, out, err) = rotrack_in(&["inspect", mp4.to_str().unwrap()], &dir);
    assert!(ok, "{err}");
    assert!(out.contains("150 frames, 640x480, 30.00 frames/s"), "{out}");
    assert!(out.contains("configs/recording/yolox-sof.toml"), "{out}");

    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/recording/yolox-sof.toml"
    );
    let on_video = dir.join("video.txt");
    let on_pngs = dir.join("pngs.txt");
    for (input, out) in [(&mp4, &on_video), (&seq.join("img1"), &on_pngs)] {
        let (ok, _, err) = rotrack_in(
            &[
                "run",
                "--config",
                config,
                "--sequence",
                input.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--frame-rate",
                "30",
                "--quiet",
            ],
            &dir,
        );
        assert!(ok, "{input:?}: {err}");
    }
    let (v, p) = (hota(&dir, &seq, &on_video), hota(&dir, &seq, &on_pngs));
    eprintln!("walk, 150 frames, yolox-sof: HOTA {v:.3} on the libx264 MP4 (crf 18), {p:.3} on the PNG frames");
    assert!(p > 20.0, "the PNG run itself should track ({p})");
    assert!((v - p).abs() <= 1.0, "video {v} against PNG frames {p}");

    // draw reads the video's frames and writes an MP4 of the drawing.
    let drawn = dir.join("drawn");
    let drawn_mp4 = dir.join("drawn.mp4");
    let (ok, out, err) = rotrack_in(
        &[
            "draw",
            "--sequence",
            mp4.to_str().unwrap(),
            "--results",
            on_video.to_str().unwrap(),
            "--out",
            drawn.to_str().unwrap(),
            "--mp4",
            drawn_mp4.to_str().unwrap(),
            "--quiet",
        ],
        &dir,
    );
    assert!(ok, "{err}\n{out}");
    let (ok, out, err) = rotrack_in(&["inspect", drawn_mp4.to_str().unwrap()], &dir);
    assert!(ok, "{err}");
    assert!(out.contains("150 frames, 640x480, 30.00 frames/s"), "{out}");
}

#[test]
fn an_image_folder_needs_no_seqinfo_and_names_a_bad_rate() {
    let dir = rotrack_testkit::unique_scratch("cli-images");
    let imgs = dir.join("shots");
    std::fs::create_dir_all(&imgs).unwrap();
    for k in 1..=3 {
        image::RgbImage::from_pixel(64, 48, image::Rgb([k * 40, 0, 0]))
            .save(imgs.join(format!("IMG_{k}.jpg")))
            .unwrap();
    }
    let (ok, out, err) = rotrack_in(
        &["inspect", imgs.to_str().unwrap(), "--frame-rate", "12.5"],
        &dir,
    );
    assert!(ok, "{err}");
    assert!(out.contains("3 frames, 64x48, 12.50 frames/s"), "{out}");
    let (ok, _, err) = rotrack_in(
        &["inspect", imgs.to_str().unwrap(), "--frame-rate", "0"],
        &dir,
    );
    assert!(!ok);
    assert!(err.contains("--frame-rate") && err.contains("0"), "{err}");
}
