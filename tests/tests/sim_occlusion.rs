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
use std::path::PathBuf;

use rotrack::core::{OcclusionDetector, PointSource, Segmenter};
use rotrack::infer::BackendLoader;
use rotrack::locate::{Interim, LocateConfig, TargetLocator};
use rotrack::pipeline::{PointStages, Schedule};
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

/// A segmenter, how it is scheduled, and the point while a mask is computed.
type Variant<'a> = (
    &'a dyn Fn() -> anyhow::Result<Box<dyn Segmenter>>,
    Schedule,
    Interim,
);

/// Seeds 1-3, 300 frames each, once per variant (each frame rendered once for all of them; colour
/// frames when a segmenter reads colour).
fn evaluate_all(variants: &[Variant<'_>]) -> anyhow::Result<Vec<Outcome>> {
    let scenario = Scenario::parse(embedded::OCCLUSION, std::path::Path::new("occlusion.toml"))?;
    // The simulator's target point is on the torso, at 0.4 of the box height from the top.
    let cfg = LocateConfig {
        anchor: [0.5, 0.4],
        ..Default::default()
    };
    let n = variants.len();
    let mut err_plain = Vec::new();
    let mut err_handled = vec![Vec::new(); n];
    let (mut frames, mut frames_segmented, mut no_depth) =
        (0usize, vec![0usize; n], vec![0usize; n]);
    for seed in [1, 2, 3] {
        let sim = Simulator::new(scenario.clone(), seed);
        let cam = sim.camera_file();
        let mut plain = PointStages::new(Box::new(TargetLocator::new(cfg.clone())?), None, None)?;
        let mut handled = Vec::new();
        let mut color = false;
        for (make, schedule, interim) in variants {
            let seg = make()?;
            color |= seg.needs_color();
            let cfg = LocateConfig {
                interim: *interim,
                ..cfg.clone()
            };
            handled.push(PointStages::with_schedule(
                Box::new(TargetLocator::new(cfg)?),
                Some(trigger()),
                Some(seg),
                *schedule,
            )?);
        }
        // Per person: the last frame seen, and whether its point was visible since it appeared.
        let mut seen_clear: HashMap<u64, (u32, bool)> = HashMap::new();
        for index in 1..=scenario.frames {
            let f = sim.frame(index);
            let frame = f.to_frame(&cam, color);
            let tracks = f.gt_tracks();
            let mut a = tracks.clone();
            plain.locate(&frame, &mut a)?;
            let mut located = Vec::new();
            for (v, stages) in handled.iter_mut().enumerate() {
                let mut b = tracks.clone();
                frames_segmented[v] += (stages.locate(&frame, &mut b)?.segmented > 0) as usize;
                located.push(b);
            }
            frames += 1;
            for (i, g) in f.gt.iter().enumerate() {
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
                if !(hidden && seen_before) {
                    continue;
                }
                let dist = |p: [f64; 3]| {
                    (0..3)
                        .map(|i| (p[i] - g.point[i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                };
                let Some(pa) = a[i].point else {
                    anyhow::bail!("seed {seed} frame {index}: no point for track {}", g.id)
                };
                if pa.source != PointSource::NoDepth {
                    err_plain.push(dist(pa.xyz));
                }
                for v in 0..n {
                    let Some(pb) = located[v][i].point else {
                        anyhow::bail!("seed {seed} frame {index}: no point for track {}", g.id)
                    };
                    if pb.source == PointSource::NoDepth {
                        no_depth[v] += 1;
                        continue;
                    }
                    err_handled[v].push(dist(pb.xyz));
                }
            }
        }
    }
    let median_plain_m = median(&mut err_plain);
    Ok((0..n)
        .map(|v| Outcome {
            records: err_handled[v].len(),
            median_plain_m,
            median_handled_m: median(&mut err_handled[v]),
            no_depth: no_depth[v],
            frames,
            frames_segmented: frames_segmented[v],
        })
        .collect())
}

/// [`evaluate_all`] with one segmenter, run in the step.
fn evaluate(
    make_segmenter: &dyn Fn() -> anyhow::Result<Box<dyn Segmenter>>,
) -> anyhow::Result<Outcome> {
    Ok(evaluate_all(&[(make_segmenter, Schedule::Sync, Interim::Hold)])?.remove(0))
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

/// Asynchronous segmentation with the results applied a fixed number of frames after each request
/// (so that the runs are reproducible): 10 and 25 frames bracket MobileSAM's encoder on ONNX
/// Runtime at 30 fps on two cores (0.3-0.9 s), 100 frames the 3-4 s it takes on one thread beside
/// YOLOX at camera rate (`configs/rotrack-full.toml`, BENCHMARKS.md). Holding the target while its mask is computed
/// (`interim = "hold"`) keeps the median 3D error on occluded frames within 0.05 m of the
/// synchronous run at 10 frames; the box's depth layer in the meantime (`interim = "depth"`, as
/// `configs/rotrack-full.toml` runs) keeps it there at 25 and 100. Two runs give the same results.
#[test]
fn asynchronous_segmentation_keeps_the_3d_accuracy_and_is_reproducible() -> anyhow::Result<()> {
    let make =
        || -> anyhow::Result<Box<dyn Segmenter>> { Ok(Box::new(DepthLayerSegmenter::default())) };
    let lagged = |lag| Schedule::Async {
        queue: 2,
        lag_frames: Some(lag),
    };
    let variants: [(Variant<'_>, &str); 6] = [
        ((&make, Schedule::Sync, Interim::Hold), "sync"),
        ((&make, lagged(10), Interim::Hold), "lag 10, hold"),
        ((&make, lagged(10), Interim::Hold), "lag 10, hold (again)"),
        ((&make, lagged(10), Interim::Depth), "lag 10, depth layer"),
        ((&make, lagged(25), Interim::Depth), "lag 25, depth layer"),
        ((&make, lagged(100), Interim::Depth), "lag 100, depth layer"),
    ];
    let o = evaluate_all(&variants.iter().map(|v| v.0).collect::<Vec<_>>())?;
    let sync = &o[0];
    check(sync, "depth segmenter, sync", 0.10);
    for (a, (_, name)) in o.iter().zip(&variants).skip(1) {
        eprintln!(
            "async, {name}: median 3D error on occluded frames {:.3} m (sync {:.3} m), \
             {} records, {} without depth, segmenter asked on {} frames (sync {})",
            a.median_handled_m,
            sync.median_handled_m,
            a.records,
            a.no_depth,
            a.frames_segmented,
            sync.frames_segmented
        );
    }
    for v in [1, 3, 4, 5] {
        assert!(
            (o[v].median_handled_m - sync.median_handled_m).abs() <= 0.05,
            "{}: median {:.3} m against {:.3} m in sync",
            variants[v].1,
            o[v].median_handled_m,
            sync.median_handled_m
        );
    }
    let key = |o: &Outcome| {
        (
            o.median_handled_m,
            o.records,
            o.no_depth,
            o.frames_segmented,
        )
    };
    assert_eq!(key(&o[1]), key(&o[2]), "two runs with the same lag differ");
    Ok(())
}

/// `../shared/models/mobilesam` when it and ONNX Runtime are there; prints `SKIP:` otherwise.
fn mobilesam_dir() -> Option<PathBuf> {
    let shared = rotrack_testkit::shared_files_or_skip(
        "MobileSAM occlusion",
        &[
            "models/mobilesam/encoder.onnx",
            "models/mobilesam/decoder.onnx",
        ],
    )?;
    let dir = shared.join("models/mobilesam");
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
            spin_wait: None,
            threads: 2,
            library: None,
            ..Default::default()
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
