//! The example detector, built from `ball.toml` through the registry, finds and tracks a ball.

use std::path::Path;
use std::sync::Arc;

use rotrack::pipeline::{Pipeline, PipelineConfig};
use rotrack_core::registry::BuildContext;
use rotrack_core::{ColorImage, Detector, Frame};

/// A grey 160x120 frame with an orange disk of radius 10 at `(cx, cy)` and a green square.
fn frame(index: u32, cx: f64, cy: f64) -> Frame {
    let (w, h) = (160u32, 120u32);
    let mut img = ColorImage::zeros(w, h);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize * 3;
            let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
            let px = if dx * dx + dy * dy <= 100.0 {
                [255, 140, 0]
            } else if (120..140).contains(&x) && (10..30).contains(&y) {
                [0, 200, 0]
            } else {
                [120, 120, 120]
            };
            img.data[i..i + 3].copy_from_slice(&px);
        }
    }
    Frame {
        index,
        width: w,
        height: h,
        color: Some(Arc::new(img)),
        timestamp: index as f64 / 30.0,
        ..Default::default()
    }
}

fn config() -> PipelineConfig {
    PipelineConfig::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("ball.toml")).unwrap()
}

#[test]
fn detector_from_the_config_finds_the_ball() {
    rotrack_example_ball_detector::link();
    let cfg = config();
    let mut det = BuildContext::new(cfg.source.clone())
        .build::<dyn Detector>(&cfg.detector, "detector")
        .unwrap();
    let dets = det.detect(&frame(1, 50.0, 60.0)).unwrap();
    assert_eq!(dets.len(), 1, "{dets:?}");
    let b = dets[0].bbox;
    for (got, want) in [b.x1, b.y1, b.x2, b.y2]
        .into_iter()
        .zip([40.0, 50.0, 60.0, 70.0])
    {
        assert!((got - want).abs() <= 1.0, "{b:?}");
    }
    assert!(dets[0].score > 0.9, "a disk is round: {}", dets[0].score);
    // No colour image: an error naming the frame.
    assert!(det
        .detect(&Frame {
            index: 4,
            ..Default::default()
        })
        .unwrap_err()
        .to_string()
        .contains("frame 4"));
}

#[test]
fn misspelt_key_is_an_error_naming_it() {
    rotrack_example_ball_detector::link();
    let t: toml::Table = "kind = \"color-blob\"\nhue_mni = 3.0".parse().unwrap();
    let e = BuildContext::new("ball.toml")
        .build::<dyn Detector>(&t, "detector")
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("hue_mni") && e.contains("ball.toml"), "{e}");
}

#[test]
fn pipeline_tracks_a_moving_ball_with_one_id() {
    rotrack_example_ball_detector::link();
    rotrack::link();
    let cfg = config();
    let ctx = cfg.context(Path::new("."), "synthetic", Some(20), Some(30.0));
    let mut pipeline = Pipeline::build(&cfg, &ctx, 30.0).unwrap();
    let mut ids = std::collections::BTreeSet::new();
    let mut rows = 0;
    for k in 1..=20u32 {
        for t in pipeline
            .step(&frame(k, 30.0 + 4.0 * k as f64, 60.0))
            .unwrap()
        {
            ids.insert(t.id);
            rows += 1;
        }
    }
    assert!(rows >= 15, "the ball is reported on most frames: {rows}");
    assert_eq!(ids.len(), 1, "one track id: {ids:?}");
}
