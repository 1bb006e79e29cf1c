//! The occlusion bar on the simulator's `occlusion` scenario: seeds 1, 2 and 3, 300 frames each,
//! the true boxes as tracks, the paper's depth-jump trigger (noise-scaled) and the model-free
//! `depth` segmenter, against the same locator without occlusion handling.
//!
//! Records counted: a person at least 5% visible whose true target point (on the torso) is hidden
//! by something else, after the track has been seen with its point visible in this appearance (an
//! occlusion that starts while the target is tracked). The bar: the median 3D error of those
//! records under 0.15 m with the handling, the segmenter on under 10% of the frames. Without the
//! handling the point sits on the occluder (median over 1 m).
//!
//! The same evaluation with MobileSAM on ONNX Runtime (about 90 encoder runs, a minute or two) needs
//! the models under `../shared` (or `ROTRACK_SHARED`) and `ORT_DYLIB_PATH`, and prints `SKIP:`
//! without them. It measured 9.6% of frames on the development machine; since another CPU's
//! floating point can move a few segmentation decisions, its test allows up to 11% and keeps the
//! 0.15 m median. `examples/occlusion_eval.rs` gives the full tables (BENCHMARKS.md).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rotrack::core::{OcclusionDetector, PointSource, Segmenter};
use rotrack::infer::BackendLoader;
use rotrack::locate::{LocateConfig, TargetLocator};
use rotrack::pipeline::PointStages;
use rotrack_occlusion_depth::{DepthJumpConfig, DepthJumpTrigger};
use rotrack_segment_depth::DepthLayerSegmenter;
use rotrack_sim::{embedded, Scenario, Simulator};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn trigger() -> Box<dyn OcclusionDetector> {
    Box::new(
        DepthJumpTrigger::new(DepthJumpConfig {
            noise_scaled: true,
            ..Default::default()
        })
        .unwrap(),
    )
}

/// What one evaluation measured.
struct Outcome {
    /// Median 3D error of the counted records without and with the handling, metres.
    median_plain_m: f64,
    median_handled_m: f64,
    records: usize,
    no_depth: usize,
    frames: usize,
    frames_segmented: usize,
}

/// Seeds 1-3, 300 frames each, with the segmenter `make_segmenter` builds (colour frames when it
/// reads colour).
fn evaluate(
    make_segmenter: &dyn Fn() -> anyhow::Result<Box<dyn Segmenter>>,
) -> anyhow::Result<Outcome> {
    let scenario = Scenario::parse(embedded::OCCLUSION, std::path::Path::new("occlusion.toml"))?;
    // The simulator's target point is on the torso, at 0.4 of the box height from the top.
    let cfg = LocateConfig {
        anchor: [0.5, 0.4],
        ..Default::default()
    };
    let (mut err_plain, mut err_handled) = (Vec::new(), Vec::new());
    let (mut frames, mut frames_segmented, mut no_depth) = (0usize, 0usize, 0usize);
    for seed in [1, 2, 3] {
        let sim = Simulator::new(scenario.clone(), seed);
        let cam = sim.camera_file();
        let seg = make_segmenter()?;
        let color = seg.needs_color();
        let mut plain = PointStages::new(Box::new(TargetLocator::new(cfg.clone())?), None, None)?;
        let mut handled = PointStages::new(
            Box::new(TargetLocator::new(cfg.clone())?),
            Some(trigger()),
            Some(seg),
        )?;
        // Per person: the last frame seen, and whether its point was visible since it appeared.
        let mut seen_clear: HashMap<u64, (u32, bool)> = HashMap::new();
        for index in 1..=scenario.frames {
            let f = sim.frame(index);
            let frame = f.to_frame(&cam, color);
            let tracks = f.gt_tracks();
            let (mut a, mut b) = (tracks.clone(), tracks);
            plain.locate(&frame, &mut a)?;
            frames_segmented += (handled.locate(&frame, &mut b)?.segmented > 0) as usize;
            frames += 1;
            for ((g, pa), pb) in f.gt.iter().zip(&a).zip(&b) {
                if g.visibility < 0.05 {
                    continue;
                }
                let hidden = f.point_hidden(g, &cam);
                let entry = seen_clear.entry(g.id).or_insert((index, false));
                if entry.0 + 1 < index {
                    *entry = (index, false);
                }
                let seen_before = entry.1;
                *entry = (index, entry.1 || !hidden);
                let (Some(pa), Some(pb)) = (pa.point, pb.point) else {
                    anyhow::bail!("seed {seed} frame {index}: no point for track {}", g.id)
                };
                if !(hidden && seen_before) {
                    continue;
                }
                if pb.source == PointSource::NoDepth {
                    no_depth += 1;
                    continue;
                }
                let dist = |p: [f64; 3]| {
                    (0..3)
                        .map(|i| (p[i] - g.point[i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                };
                if pa.source != PointSource::NoDepth {
                    err_plain.push(dist(pa.xyz));
                }
                err_handled.push(dist(pb.xyz));
            }
        }
    }
    Ok(Outcome {
        records: err_handled.len(),
        median_plain_m: median(&mut err_plain),
        median_handled_m: median(&mut err_handled),
        no_depth,
        frames,
        frames_segmented,
    })
}

/// Checks an outcome: `max_fraction` is the largest fraction of frames segmented allowed.
fn check(o: &Outcome, name: &str, max_fraction: f64) {
    let fraction = o.frames_segmented as f64 / o.frames as f64;
    eprintln!(
        "{name}: occluded records: {} ({} without depth); median 3D error without handling {:.3} m, with {:.3} m; segmenter on {}/{} frames ({:.1}%)",
        o.records, o.no_depth, o.median_plain_m, o.median_handled_m, o.frames_segmented, o.frames,
        100.0 * fraction
    );
    assert!(o.records >= 300, "only {} occluded records", o.records);
    assert!(
        o.median_plain_m > 1.0,
        "without handling the point should sit on the occluder: {:.3} m",
        o.median_plain_m
    );
    assert!(
        o.median_handled_m < 0.15,
        "{name}: with handling: median {:.3} m",
        o.median_handled_m
    );
    assert!(
        fraction < max_fraction,
        "{name}: the segmenter ran on {:.1}% of frames",
        100.0 * fraction
    );
    assert!(
        o.no_depth * 20 < o.records,
        "{name}: {} of {} occluded records had no depth",
        o.no_depth,
        o.records
    );
}

#[test]
fn occlusion_handling_keeps_the_point_on_occluded_targets() -> anyhow::Result<()> {
    let o = evaluate(&|| Ok(Box::new(DepthLayerSegmenter::default())))?;
    check(&o, "depth segmenter", 0.10);
    Ok(())
}

/// `../shared/models/mobilesam` when it and ONNX Runtime are there; prints `SKIP:` otherwise.
fn mobilesam_dir() -> Option<PathBuf> {
    let shared = std::env::var_os("ROTRACK_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    let dir = shared.join("models/mobilesam");
    if !(dir.join("encoder.onnx").is_file() && dir.join("decoder.onnx").is_file()) {
        rotrack::core::skip!(
            "MobileSAM models not found under {} (set ROTRACK_SHARED)",
            dir.display()
        );
        return None;
    }
    if std::env::var_os("ORT_DYLIB_PATH").is_none() {
        rotrack::core::skip!("ORT_DYLIB_PATH is not set (see scripts/install-ort.sh)");
        return None;
    }
    Some(dir)
}

#[test]
fn occlusion_handling_with_mobilesam_on_ort() -> anyhow::Result<()> {
    let Some(dir) = mobilesam_dir() else {
        return Ok(());
    };
    let make = || -> anyhow::Result<Box<dyn Segmenter>> {
        let loader = rotrack_infer_ort::OrtLoader::new(rotrack_infer_ort::OrtConfig {
            threads: 2,
            library: None,
        });
        Ok(Box::new(rotrack_segment_mobilesam::MobileSam::new(
            loader.load(&dir.join("encoder.onnx"))?,
            loader.load(&dir.join("decoder.onnx"))?,
            0.0,
        )?))
    };
    let o = evaluate(&make)?;
    check(&o, "MobileSAM", 0.11);
    Ok(())
}
