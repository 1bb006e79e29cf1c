//! The occlusion bar on the simulator's `occlusion` scenario: seeds 1, 2 and 3, 300 frames each,
//! the true boxes as tracks, the paper's depth-jump trigger (noise-scaled) and the model-free
//! `depth` segmenter, against the same locator without occlusion handling.
//!
//! Records counted: a person at least 5% visible whose true target point (on the torso) is hidden
//! by something else, after the track has been seen with its point visible in this appearance (an
//! occlusion that starts while the target is tracked). The bar: the median 3D error of those
//! records under 0.15 m with the handling, the segmenter on under 10% of the frames. Without the
//! handling the point sits on the occluder (median over 1 m). The MobileSAM figures come from
//! `examples/occlusion_eval.rs` (BENCHMARKS.md), since the encoder takes about a second a call.

use std::collections::HashMap;
use std::sync::Arc;

use rotrack_core::{DepthImage, Frame, OcclusionDetector, PointSource, Segmenter, TrackOutput};
use rotrack_locate::{LocateConfig, TargetLocator};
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

#[test]
fn occlusion_handling_keeps_the_point_on_occluded_targets() -> anyhow::Result<()> {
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
        let seg: Box<dyn Segmenter> = Box::new(DepthLayerSegmenter::default());
        let mut plain = TargetLocator::new(cfg.clone(), None, None)?;
        let mut handled = TargetLocator::new(cfg.clone(), Some(trigger()), Some(seg))?;
        // Per person: the last frame seen, and whether its point was visible since it appeared.
        let mut seen_clear: HashMap<u64, (u32, bool)> = HashMap::new();
        for index in 1..=scenario.frames {
            let f = sim.frame(index);
            let (w, h) = (cam.color.width, cam.color.height);
            let depth = DepthImage {
                width: w,
                height: h,
                data: f.image.depth.clone(),
                scale_m: cam.depth.scale_m,
            };
            let frame = Frame {
                index,
                width: w,
                height: h,
                depth: Some(Arc::new(depth)),
                intrinsics: Some(cam.intrinsics()),
                ..Default::default()
            };
            let tracks: Vec<TrackOutput> =
                f.gt.iter()
                    .map(|g| TrackOutput {
                        frame: index,
                        id: g.id,
                        bbox: g.bbox,
                        score: 1.0,
                        point: None,
                    })
                    .collect();
            let (mut a, mut b) = (tracks.clone(), tracks);
            plain.locate(&frame, &mut a)?;
            frames_segmented += handled.locate(&frame, &mut b)?.segmenter_calls;
            frames += 1;
            for ((g, pa), pb) in f.gt.iter().zip(&a).zip(&b) {
                if g.visibility < 0.05 {
                    continue;
                }
                let (u, v) = (
                    g.uv.0.round().clamp(0.0, (w - 1) as f64) as usize,
                    g.uv.1.round().clamp(0.0, (h - 1) as f64) as usize,
                );
                let hidden = f.image.instance[v * w as usize + u] as u64 != g.id;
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
    assert!(
        err_handled.len() >= 300,
        "only {} occluded records",
        err_handled.len()
    );
    let n = err_handled.len();
    let (mp, mh) = (median(&mut err_plain), median(&mut err_handled));
    let fraction = frames_segmented as f64 / frames as f64;
    eprintln!(
        "occluded records: {n} ({no_depth} without depth); median 3D error without handling {mp:.3} m, with {mh:.3} m; segmenter on {frames_segmented}/{frames} frames ({:.1}%)",
        100.0 * fraction
    );
    assert!(
        mp > 1.0,
        "without handling the point should sit on the occluder: {mp:.3} m"
    );
    assert!(mh < 0.15, "with handling: median {mh:.3} m");
    assert!(
        fraction < 0.10,
        "the segmenter ran on {:.1}% of frames",
        100.0 * fraction
    );
    assert!(
        no_depth * 20 < n,
        "{no_depth} of {n} occluded records had no depth"
    );
    Ok(())
}
