//! On the simulator's `occlusion` scenario (seed 1, first 100 frames, true boxes as tracks): the 3D
//! point error on frames where the true target point is hidden but at least 30% of the person is
//! visible (and the track was seen unoccluded before), with and without occlusion handling.
//! The full three-seed, 300-frame figures come from `examples/occlusion_eval.rs` (BENCHMARKS.md).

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

#[test]
fn occlusion_handling_keeps_the_point_on_partly_hidden_targets() -> anyhow::Result<()> {
    let mut scenario =
        Scenario::parse(embedded::OCCLUSION, std::path::Path::new("occlusion.toml"))?;
    scenario.frames = 100;
    let sim = Simulator::new(scenario, 1);
    let cam = sim.camera_file();
    // The simulator's target point is on the torso, at 0.4 of the box height from the top.
    let cfg = LocateConfig {
        anchor: [0.5, 0.4],
        ..Default::default()
    };
    let occ = || -> Box<dyn OcclusionDetector> {
        Box::new(
            DepthJumpTrigger::new(DepthJumpConfig {
                noise_scaled: true,
                ..Default::default()
            })
            .unwrap(),
        )
    };
    let seg: Box<dyn Segmenter> = Box::new(DepthLayerSegmenter::default());
    let mut plain = TargetLocator::new(cfg.clone(), None, None)?;
    let mut handled = TargetLocator::new(cfg, Some(occ()), Some(seg))?;
    let (mut err_plain, mut err_handled) = (Vec::new(), Vec::new());
    let mut seen_clear: HashMap<u64, (u32, bool)> = HashMap::new();
    let mut frames_segmented = 0;
    for index in 1..=100 {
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
        for ((g, pa), pb) in f.gt.iter().zip(&a).zip(&b) {
            let (u, v) = (
                g.uv.0.round().clamp(0.0, (w - 1) as f64) as usize,
                g.uv.1.round().clamp(0.0, (h - 1) as f64) as usize,
            );
            let hidden = f.image.instance[v * w as usize + u] as u64 != g.id;
            let entry = seen_clear.entry(g.id).or_insert((index, false));
            if entry.0 + 1 < index {
                *entry = (index, false);
            }
            let onset_seen = entry.1;
            *entry = (index, entry.1 || !hidden);
            let (Some(pa), Some(pb)) = (pa.point, pb.point) else {
                anyhow::bail!("frame {index}: no point")
            };
            if !(hidden && onset_seen && g.visibility >= 0.3)
                || pa.source == PointSource::NoDepth
                || pb.source == PointSource::NoDepth
            {
                continue;
            }
            let dist = |p: [f64; 3]| {
                (0..3)
                    .map(|i| (p[i] - g.point[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            err_plain.push(dist(pa.xyz));
            err_handled.push(dist(pb.xyz));
        }
    }
    assert!(
        err_plain.len() >= 10,
        "only {} partly occluded records",
        err_plain.len()
    );
    let (mp, mh) = (median(&mut err_plain), median(&mut err_handled));
    eprintln!(
        "partly occluded records: {}; median 3D error without handling {mp:.3} m, with {mh:.3} m; segmenter on {frames_segmented}/100 frames",
        err_plain.len()
    );
    assert!(
        mp > 1.0,
        "without handling the point should sit on the occluder: {mp:.3} m"
    );
    assert!(mh < 0.15, "with handling: {mh:.3} m");
    Ok(())
}
