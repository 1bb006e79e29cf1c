//! The tails of the 3D point (issue: the point never lands on the wrong surface), driven through
//! the real point stages with synthetic depth frames: a person walking behind a panel and out
//! again, a thin pole over the anchor at range, a hidden target carried by its depth velocity, the
//! size prior's decisions, a nearer person close in depth over a tracked target's anchor, a box
//! that jumps to another detection, and a target met again nearer than it left.

use std::sync::atomic::AtomicUsize;
use std::sync::Arc;

use rotrack_core::{
    BBox, DepthImage, Frame, Intrinsics, LocateStats, OcclusionVerdict, PointSource, TargetPoint,
    TrackOutput,
};
use rotrack_locate::{LocateConfig, TargetLocator};
use rotrack_occlusion_depth::{DepthJumpConfig, DepthJumpTrigger};
use rotrack_testkit::segmenters::BoxSegmenter;

use crate::points::PointStages;

const W: u32 = 320;
const H: u32 = 240;
const K: Intrinsics = Intrinsics {
    fx: 200.0,
    fy: 200.0,
    cx: 160.0,
    cy: 120.0,
};

/// The physical height that makes a 100-px box stand at 3 m with `fy = 200`.
const HEIGHT_M: f64 = 1.5;

/// A depth frame: a wall at `wall_m`, then each `(box, depth)` painted over it in order.
fn layers(wall_m: f64, boxes: &[(BBox, f64)]) -> DepthImage {
    let mut data = vec![(wall_m * 1000.0) as u16; (W * H) as usize];
    for (b, z) in boxes {
        for y in b.y1.max(0.0) as u32..(b.y2.max(0.0) as u32).min(H) {
            for x in b.x1.max(0.0) as u32..(b.x2.max(0.0) as u32).min(W) {
                data[(y * W + x) as usize] = (z * 1000.0) as u16;
            }
        }
    }
    DepthImage {
        width: W,
        height: H,
        data,
        scale_m: 0.001,
    }
}

/// A person's box whose height is that of `HEIGHT_M` at `z_m`, centred at column `u`.
fn person(u: f64, z_m: f64) -> BBox {
    let h = K.fy * HEIGHT_M / z_m;
    BBox::new(u - 0.2 * h, 120.0 - 0.5 * h, u + 0.2 * h, 120.0 + 0.5 * h)
}

/// Our defaults as configs/rotrack.toml states them, for a target `HEIGHT_M` tall.
fn ours() -> (LocateConfig, DepthJumpConfig) {
    (
        LocateConfig {
            target_height_m: HEIGHT_M,
            size_tolerance: 0.25,
            predict: true,
            ..Default::default()
        },
        DepthJumpConfig {
            noise_scaled: true,
            window_noise: true,
            ..Default::default()
        },
    )
}

fn stages(cfg: LocateConfig, occ: DepthJumpConfig) -> PointStages {
    stages_counting(cfg, occ).0
}

/// Frame `index` of the scene: `depth` and the intrinsics `K`.
fn frame(index: u32, depth: DepthImage) -> Frame {
    Frame {
        index,
        width: W,
        height: H,
        depth: Some(Arc::new(depth)),
        intrinsics: Some(K),
        ..Default::default()
    }
}

/// Track `id` with box `bbox` on frame `f`, before its point is located.
fn track(f: u32, id: u64, bbox: BBox) -> TrackOutput {
    TrackOutput {
        frame: f,
        id,
        bbox,
        score: 0.9,
        class_id: 0,
        det_index: None,
        point: None,
    }
}

/// Locates one track (id 7) with box `bbox` on frame `f` of `depth`.
fn locate(s: &mut PointStages, f: u32, bbox: BBox, depth: DepthImage) -> TargetPoint {
    let mut t = [track(f, 7, bbox)];
    s.locate(&frame(f, depth), &mut t).unwrap();
    t[0].point.unwrap()
}

#[test]
fn a_person_walking_behind_a_panel_is_met_again_within_a_few_frames() {
    // A person at 3 m walks right at 3 px per frame and 2 cm per frame towards the camera, behind
    // a panel at 1.2 m spanning columns 150-260 (wider than the person: wholly hidden for about
    // 20 frames, while they come 0.4 m nearer).
    let (cfg, occ) = ours();
    let mut s = stages(cfg, occ);
    let panel = BBox::new(150.0, 0.0, 260.0, 240.0);
    let mut reappeared = None;
    let mut log = Vec::new();
    for f in 1..=75u32 {
        let z = 3.0 - 0.02 * f as f64;
        let b = person(80.0 + 3.0 * f as f64, z);
        let p = locate(&mut s, f, b, layers(6.0, &[(b, z), (panel, 1.2)]));
        let (cx, _) = b.center();
        let centre_visible = !(150.0..260.0).contains(&cx);
        log.push((
            f,
            p.source,
            (p.depth_m * 100.0).round() / 100.0,
            centre_visible,
        ));
        // Never on the panel nor on the wall.
        assert!(
            (p.depth_m - z).abs() < 0.35,
            "frame {f}: point at {:.2} m, person at {z:.2} m: {log:?}",
            p.depth_m
        );
        if f > 10 && centre_visible && cx > 260.0 && reappeared.is_none() {
            reappeared = Some(f);
        }
        if let Some(r) = reappeared {
            if f >= r + 3 {
                assert!(
                    (p.depth_m - z).abs() < 0.05,
                    "frame {f}, {} after the centre came out: {:.2} m vs {z:.2} m: {log:?}",
                    f - r,
                    p.depth_m
                );
            }
        }
    }
    assert!(reappeared.is_some(), "{log:?}");
    // It was hidden on the way (its point came from somewhere other than the centre).
    assert!(log.iter().any(|l| l.1 != PointSource::Center), "{log:?}");
}

#[test]
fn a_thin_pole_over_the_anchor_triggers_at_range() {
    // A person at 7 m, a pole 4 px wide (about 0.1 m at 6.4 m) over the anchor 0.6 m in front
    // from frame 4. One pixel's noise (σ = 0.2 m at 7 m) puts the threshold at 0.83 m: no
    // trigger; the 5x5 window median's (a quarter of it) puts it at 0.31 m: a trigger.
    let b = person(160.0, 7.0);
    let pole = BBox::new(158.0, 0.0, 162.0, 240.0);
    for window_noise in [false, true] {
        let (cfg, mut occ) = ours();
        occ.window_noise = window_noise;
        let mut det = DepthJumpTrigger::new(occ).unwrap();
        let mut s = stages(cfg, occ);
        let mut triggered = false;
        for f in 1..=6u32 {
            let mut scene = vec![(b, 7.0)];
            if f >= 4 {
                scene.push((pole, 6.4));
            }
            let p = locate(&mut s, f, b, layers(9.0, &scene));
            let depth = layers(9.0, &scene);
            let (cx, cy) = b.center();
            let (cur, n) = depth.window_median_counted(cx, cy, 2, 3).unwrap();
            let probe = rotrack_core::DepthProbe {
                track_id: 7,
                target_m: Some(7.0),
                current_m: Some(cur as f64 * 0.001),
                samples: n,
                skip: false,
            };
            use rotrack_core::OcclusionDetector;
            triggered |= det.check(&probe) != OcclusionVerdict::Clear;
            if f >= 4 && window_noise {
                // The point is not reported on the pole.
                assert!((p.depth_m - 7.0).abs() < 0.2, "frame {f}: {p:?}");
            }
        }
        assert_eq!(triggered, window_noise, "window_noise = {window_noise}");
    }
}

#[test]
fn a_hidden_targets_point_moves_with_its_predicted_depth() {
    // Approaching at 3 cm per frame for 20 frames, then a wall at 1 m hides the whole box for 10
    // frames. Predicted: the depth goes on falling; held: it stays at the last one.
    for predict in [true, false] {
        let (mut cfg, occ) = ours();
        cfg.predict = predict;
        cfg.target_height_m = 0.0;
        let mut s = stages(cfg, occ);
        let b = person(160.0, 3.0);
        let (mut hidden, mut sigmas) = (Vec::new(), Vec::new());
        for f in 1..=30u32 {
            let z = 3.6 - 0.03 * f as f64;
            let cover = BBox::new(0.0, 0.0, 320.0, 240.0);
            let scene = if f > 20 {
                vec![(b, z), (cover, 1.0)]
            } else {
                vec![(b, z)]
            };
            let p = locate(&mut s, f, b, layers(8.0, &scene));
            if f > 21 {
                hidden.push((p.source, p.depth_m, z));
                sigmas.push(p.sigma_m);
            } else if f < 20 {
                // A reading: the noise model's σ at its depth.
                let want = rotrack_core::DepthNoise::D435.sigma(p.depth_m);
                assert!((p.sigma_m - want).abs() < 1e-9, "frame {f}: {p:?}");
            }
        }
        // While hidden, the uncertainty grows every frame, well above a reading's.
        assert!(sigmas.windows(2).all(|w| w[1] > w[0]), "{sigmas:?}");
        assert!(sigmas[sigmas.len() - 1] > 0.2, "{sigmas:?}");
        let want = if predict {
            PointSource::Predicted
        } else {
            PointSource::Held
        };
        assert!(hidden.iter().all(|h| h.0 == want), "{hidden:?}");
        let (first, last) = (hidden[0].1, hidden[hidden.len() - 1].1);
        if predict {
            // Eight frames on, about 24 cm nearer, within 8 cm of the truth.
            assert!(first - last > 0.15, "{hidden:?}");
            assert!(
                hidden.iter().all(|h| (h.1 - h.2).abs() < 0.08),
                "{hidden:?}"
            );
        } else {
            assert_eq!(first, last, "{hidden:?}");
        }
    }
}

#[test]
fn a_track_first_seen_behind_an_occluder_starts_on_its_layer() {
    // A person at 3 m (a 100-px box) first seen with a panel at 2 m over the middle of the box:
    // the box rules 2 m out (a person that near would be 150 px tall), so the point starts on the
    // box's pixels at a depth it allows. Without the prior the panel's depth is taken.
    let b = person(160.0, 3.0);
    let panel = BBox::new(140.0, 100.0, 180.0, 150.0);
    for prior in [true, false] {
        let (mut cfg, occ) = ours();
        if !prior {
            cfg.target_height_m = 0.0;
        }
        let mut s = stages(cfg, occ);
        let p = locate(&mut s, 1, b, layers(6.0, &[(b, 3.0), (panel, 2.0)]));
        if prior {
            assert_eq!(p.source, PointSource::DepthLayer, "{p:?}");
            assert!((p.depth_m - 3.0).abs() < 0.01, "{p:?}");
        } else {
            assert_eq!((p.source, p.depth_m), (PointSource::Center, 2.0));
        }
    }
}

#[test]
fn a_depth_that_the_box_rules_out_is_dropped() {
    // A track on a person at 6 m whose box becomes a nearer person's (3 m) in front of them, as
    // when the tracker hands the track over: the box allows about 3 m, so the 6 m depth is
    // dropped and the centre's reading taken.
    let (cfg, occ) = ours();
    let mut s = stages(cfg, occ);
    let far = person(160.0, 6.0);
    let mut stats = LocateStats::default();
    // Frames 1-3: the far person, visible.
    for f in 1..=3 {
        locate(&mut s, f, far, layers(8.0, &[(far, 6.0)]));
    }
    // Frame 4-9: the track's box becomes a near person's (3 m) in front of the far one.
    let near = person(160.0, 3.0);
    let mut last = None;
    for f in 4..=9 {
        let p = locate(&mut s, f, near, layers(8.0, &[(far, 6.0), (near, 3.0)]));
        last = Some(p);
    }
    stats.add(&s.totals());
    let p = last.unwrap();
    assert!((p.depth_m - 3.0).abs() < 0.05, "{p:?}");
    assert!(stats.size_resets >= 1, "{stats:?}");
}

#[test]
fn a_new_track_whose_anchor_is_on_another_tracks_nearer_person_starts_behind_it() {
    // A person at 4 m (a 75-px box) half behind a nearer one at 3.4 m (88 px) whose box holds the
    // far one's anchor. 3.4 m is within the far box's size range, but the other track says the
    // anchor is on someone else: the far track starts on its own visible part, at 4 m.
    let near = person(150.0, 3.4);
    let far = person(165.0, 4.0);
    let depth = || layers(8.0, &[(far, 4.0), (near, 3.4)]);
    let (cfg, occ) = ours();
    let mut s = stages(cfg.clone(), occ);
    let mut both = [track(1, 1, near), track(1, 2, far)];
    s.locate(&frame(1, depth()), &mut both).unwrap();
    let (pn, pf) = (both[0].point.unwrap(), both[1].point.unwrap());
    assert_eq!((pn.source, pn.depth_m), (PointSource::Center, 3.4));
    assert_eq!(pf.source, PointSource::DepthLayer, "{pf:?}");
    assert!((pf.depth_m - 4.0).abs() < 0.01, "{pf:?}");
    // Alone, the box's surroundings say it as well: the anchor's 3.4 m surface continues past the
    // box's left edge (the near person is wider than the part of them inside the far box), which
    // the far box's own person does not, so the far track still starts on its 4 m layer.
    let mut s = stages(cfg, occ);
    let mut alone = [track(1, 2, far)];
    s.locate(&frame(1, depth()), &mut alone).unwrap();
    let p = alone[0].point.unwrap();
    assert_eq!(p.source, PointSource::DepthLayer, "{p:?}");
    assert!((p.depth_m - 4.0).abs() < 0.01, "{p:?}");
}

#[test]
fn a_new_track_on_a_pole_close_to_the_camera_reads_no_depth() {
    // A person at 6 m (a 50 x 20 px box) first seen with a pole at 1 m over its middle rows and
    // the wall at 10 m around it: no pixel of the box is at a depth the box allows. A 20-px box
    // of something 0.15 m wide is at least 1.5 m away, so the pole's 1 m is ruled out and the
    // point has no depth; without the width bound the pole's depth is taken as the target's.
    let b = person(160.0, 6.0);
    let pole = BBox::new(b.x1 - 2.0, 110.0, b.x2 + 2.0, 130.0);
    for min_width in [0.15, 0.0] {
        let (mut cfg, occ) = ours();
        cfg.target_min_width_m = min_width;
        let mut s = stages(cfg, occ);
        let p = locate(&mut s, 1, b, layers(10.0, &[(pole, 1.0)]));
        if min_width > 0.0 {
            assert_eq!(p.source, PointSource::NoDepth, "{p:?}");
            // The person steps out from behind it: a first depth that is the person's.
            let p = locate(&mut s, 2, b, layers(10.0, &[(b, 6.0)]));
            assert_eq!((p.source, p.depth_m), (PointSource::Center, 6.0));
        } else {
            assert_eq!((p.source, p.depth_m), (PointSource::Center, 1.0));
        }
    }
}

/// A panel over the middle third of box `b`'s height, a pixel wider than the box on each side.
fn middle_third(b: &BBox) -> BBox {
    let (cy, half) = (0.5 * (b.y1 + b.y2), 0.17 * b.height());
    BBox::new(b.x1 - 1.0, cy - half, b.x2 + 1.0, cy + half)
}

#[test]
fn a_new_track_behind_an_occluder_the_prior_allows_starts_on_its_own_larger_layer() {
    // A person at 4 m (a 75-px box) first seen with a panel at 3.3 m over the middle third of the
    // box: 3.3 m is within the box's size range (3.2-5 m), but the person's own layer is twice as
    // large and fits the box better, so the point starts there. A panel covering most of the box
    // leaves the reading standing.
    let b = person(160.0, 4.0);
    let third = middle_third(&b);
    let most = BBox::new(
        b.x1 - 1.0,
        b.y1 + 0.1 * b.height(),
        b.x2 + 1.0,
        b.y2 - 0.1 * b.height(),
    );
    let (cfg, occ) = ours();
    let mut s = stages(cfg.clone(), occ);
    let p = locate(&mut s, 1, b, layers(9.0, &[(b, 4.0), (third, 3.3)]));
    assert_eq!(p.source, PointSource::DepthLayer, "{p:?}");
    assert!((p.depth_m - 4.0).abs() < 0.01, "{p:?}");
    let mut s = stages(cfg, occ);
    let p = locate(&mut s, 1, b, layers(9.0, &[(b, 4.0), (most, 3.3)]));
    assert_eq!(p.source, PointSource::Center, "{p:?}");
    assert!((p.depth_m - 3.3).abs() < 1e-9, "{p:?}");
}

#[test]
fn a_point_read_off_the_anchor_stands_for_the_anchors_surface() {
    // `body_relief_m`: the new track of the test above starts on its own layer at 4 m, reported
    // 5 cm nearer (the chest in front of the body's other surfaces); when the panel goes, the
    // anchor's 4 m agrees with it and is taken as it is.
    let b = person(160.0, 4.0);
    let third = middle_third(&b);
    let (mut cfg, occ) = ours();
    cfg.body_relief_m = 0.05;
    let mut s = stages(cfg, occ);
    let p = locate(&mut s, 1, b, layers(9.0, &[(b, 4.0), (third, 3.3)]));
    assert_eq!(p.source, PointSource::DepthLayer, "{p:?}");
    assert!((p.depth_m - 3.95).abs() < 0.01, "{p:?}");
    let p = locate(&mut s, 2, b, layers(9.0, &[(b, 4.0)]));
    assert_eq!(p.source, PointSource::Center, "{p:?}");
    assert!((p.depth_m - 4.0).abs() < 1e-9, "{p:?}");
}

/// The paper's literal `[locate]` reading (configs/rotrack-paper.toml): one pixel's depth, a
/// segmentation on every trigger, the mask trusted, the previous frame's depth compared.
fn literal() -> (LocateConfig, DepthJumpConfig) {
    (
        LocateConfig {
            window_radius: 0,
            hole_radius: 0,
            min_valid: 1,
            min_interval: 0,
            retry_after: 0,
            trust_mask: true,
            reference_smoothing: 1.0,
            segment_behind: true,
            min_visible: 0.0,
            reuse_mask_for: 0,
            background_point: false,
            ..Default::default()
        },
        DepthJumpConfig::default(),
    )
}

/// Segmenter calls so far of stages built by [`stages_counting`].
fn stages_counting(cfg: LocateConfig, occ: DepthJumpConfig) -> (PointStages, Arc<AtomicUsize>) {
    let calls = Arc::new(AtomicUsize::new(0));
    let seg = Box::new(BoxSegmenter {
        calls: calls.clone(),
        prompts: Arc::new(AtomicUsize::new(0)),
    });
    let s = PointStages::new(
        Box::new(TargetLocator::new(cfg).unwrap()),
        Some(Box::new(DepthJumpTrigger::new(occ).unwrap())),
        Some(seg),
    )
    .unwrap();
    (s, calls)
}

#[test]
fn literal_one_pixel_depth_triggers_on_a_one_pixel_occluder() {
    // A wire one pixel wide over the anchor pixel from frame 3: the paper reads the tracking
    // point's own depth, so it triggers; our 5x5 median does not see it.
    let b = person(160.0, 3.0);
    let (cx, cy) = b.center();
    let wire = BBox::new(cx.round(), 0.0, cx.round() + 1.0, 240.0);
    for (name, (cfg, occ), want) in [("literal", literal(), 1), ("ours", ours(), 0)] {
        let (mut s, _) = stages_counting(cfg, occ);
        for f in 1..=4u32 {
            let mut scene = vec![(b, 3.0)];
            if f >= 3 {
                scene.push((wire, 2.0));
            }
            locate(&mut s, f, b, layers(6.0, &scene));
        }
        let triggers = s.totals().triggers;
        assert_eq!(
            (triggers > 0) as usize,
            want,
            "{name}: {triggers} triggers, (u, v) = ({cx}, {cy})"
        );
    }
}

#[test]
fn literal_a_trigger_two_frames_after_a_segmentation_segments_again() {
    // A band over the middle of the box from frame 3 (a trigger: segmented, the point moves to
    // the visible part); on frame 5 a wall at 1 m in front of everything (a second trigger). The
    // paper segments on every trigger: twice. Ours waits `min_interval` (5) frames, and does not
    // segment a box of which nothing reads the target's depth.
    let b = person(160.0, 3.0);
    let band = BBox::new(0.0, 100.0, 320.0, 140.0);
    let wall = BBox::new(0.0, 0.0, 320.0, 240.0);
    for (name, (cfg, occ), want) in [("literal", literal(), 2), ("ours", ours(), 1)] {
        let (mut s, calls) = stages_counting(cfg, occ);
        for f in 1..=5u32 {
            let mut scene = vec![(b, 3.0)];
            match f {
                3 | 4 => scene.push((band, 2.0)),
                5 => scene.push((wall, 1.0)),
                _ => {}
            }
            locate(&mut s, f, b, layers(6.0, &scene));
        }
        assert_eq!(
            calls.load(std::sync::atomic::Ordering::SeqCst),
            want,
            "{name}"
        );
    }
}

#[test]
fn literal_trusts_the_mask_whatever_the_previous_depth() {
    // Seen at 3 m; on frame 3 a panel covers the centre and the person is at 3.8 m behind it (they
    // walked while the camera looked away). The mask's pixels read 3.8 m: the paper takes one of
    // them; ours finds none agreeing with 3 m and holds the target.
    let b = person(160.0, 3.0);
    let panel = BBox::new(140.0, 105.0, 180.0, 135.0);
    for (name, (mut cfg, occ), trusted) in [("literal", literal(), true), ("ours", ours(), false)] {
        cfg.target_height_m = 0.0;
        let (mut s, _) = stages_counting(cfg, occ);
        locate(&mut s, 1, b, layers(8.0, &[(b, 3.0)]));
        locate(&mut s, 2, b, layers(8.0, &[(b, 3.0)]));
        let p = locate(&mut s, 3, b, layers(8.0, &[(b, 3.8), (panel, 1.5)]));
        if trusted {
            assert_eq!(p.source, PointSource::NewMask, "{name}: {p:?}");
            assert!((p.depth_m - 3.8).abs() < 0.01, "{name}: {p:?}");
        } else {
            assert_ne!(p.source, PointSource::NewMask, "{name}: {p:?}");
            assert!((p.depth_m - 3.0).abs() < 0.05, "{name}: {p:?}");
        }
    }
}

#[test]
fn one_target_mode_locates_only_the_chosen_track() {
    let a = person(100.0, 3.0);
    let b = person(220.0, 4.0);
    let points = |targets: rotrack_locate::Targets, boxes: &[(BBox, BBox)]| {
        let (mut cfg, occ) = ours();
        cfg.targets = targets;
        let mut s = stages(cfg, occ);
        let mut out = Vec::new();
        for (f, (ba, bb)) in boxes.iter().enumerate() {
            let f = f as u32 + 1;
            let mut t = [track(f, 1, *ba), track(f, 2, *bb)];
            let depth = layers(8.0, &[(*ba, 3.0), (*bb, 4.0)]);
            s.locate(&frame(f, depth), &mut t).unwrap();
            out.push((t[0].point.is_some(), t[1].point.is_some()));
        }
        (out, s.totals().points)
    };
    use rotrack_locate::Targets;
    // The largest box (track 1, nearer) is chosen and kept even when track 2's box grows larger.
    let grown = person(220.0, 2.0);
    let (largest, n) = points(Targets::Largest, &[(a, b), (a, grown)]);
    assert_eq!(largest, [(true, false), (true, false)]);
    assert_eq!(n, 2, "only the chosen track is located");
    let (ids, _) = points(Targets::Ids(vec![2]), &[(a, b)]);
    assert_eq!(ids, [(false, true)]);
    let (all, _) = points(Targets::All, &[(a, b)]);
    assert_eq!(all, [(true, true)]);
    // A config names the choice; a wrong one is an error naming the key.
    let cfg: LocateConfig = toml::from_str("targets = \"largest\"").unwrap();
    assert_eq!(cfg.targets, Targets::Largest);
    let cfg: LocateConfig = toml::from_str("targets = [3, 7]").unwrap();
    assert_eq!(cfg.targets, Targets::Ids(vec![3, 7]));
    let e = toml::from_str::<LocateConfig>("targets = \"biggest\"")
        .unwrap_err()
        .to_string();
    assert!(e.contains("targets") && e.contains("biggest"), "{e}");
}

#[test]
fn a_tracked_target_whose_anchor_a_nearer_person_close_in_depth_covers_keeps_its_own_depth() {
    // Two people of the same height 12 cm apart in depth (4.0 m and 3.88 m: under the trigger's
    // threshold of about 0.16 m there, and under 1.1 in box height), first apart, then the near
    // one passes in front of the far one's anchor. Only the order of their depths says whose
    // surface the far track's anchor reads.
    let (cfg, occ) = ours();
    let far = person(165.0, 4.0);
    let scene = |near: BBox| layers(8.0, &[(far, 4.0), (near, 3.88)]);
    let run = |with_near: bool| {
        let mut s = stages(cfg.clone(), occ);
        let mut out = Vec::new();
        for f in 1..=6u32 {
            let near = person(if f <= 3 { 60.0 } else { 158.0 }, 3.88);
            let mut t = vec![track(f, 2, far)];
            if with_near {
                t.insert(0, track(f, 1, near));
            }
            s.locate(&frame(f, scene(near)), &mut t).unwrap();
            out.push(t.iter().map(|t| t.point.unwrap()).collect::<Vec<_>>());
        }
        out
    };
    let both = run(true);
    for (f, pts) in both.iter().enumerate().skip(3) {
        let (pn, pf) = (pts[0], pts[1]);
        assert_eq!(
            (pn.source, pn.depth_m),
            (PointSource::Center, 3.88),
            "frame {}",
            f + 1
        );
        // The far person's uncovered strip (right of the near box) gives its depth.
        assert_eq!(
            pf.source,
            PointSource::DepthLayer,
            "frame {}: {pf:?}",
            f + 1
        );
        assert!((pf.depth_m - 4.0).abs() < 0.01, "frame {}: {pf:?}", f + 1);
    }
    // Without the near track nothing says the anchor is on someone else: the reading agrees with
    // the target's depth within the tolerance and is taken.
    let alone = run(false);
    let p = alone[5][0];
    assert_eq!(p.source, PointSource::Center, "{p:?}");
    assert!(p.depth_m < 3.95, "{p:?}");
}

#[test]
fn a_box_that_jumps_to_another_detection_forgets_the_kept_point() {
    // A person at 3 m behind a low occluder over the anchor: the point moves onto the visible
    // part and keeps its offset. Then the tracker gives the track another detection: a nearer
    // person (2.4 m) beside it whose torso reads no depth (a dropout), with part of the first
    // person still inside the new box. The kept offset would read the first person's 3 m.
    let (cfg, occ) = ours();
    let mut s = stages(cfg, occ);
    let first = person(150.0, 3.0);
    let occluder = BBox::new(100.0, 95.0, 200.0, 125.0);
    let scene = |extra: &[(BBox, f64)]| {
        let mut l = vec![(first, 3.0)];
        l.extend_from_slice(extra);
        layers(8.0, &l)
    };
    locate(&mut s, 1, first, scene(&[]));
    let p = locate(&mut s, 2, first, scene(&[(occluder, 1.5)]));
    assert_eq!(p.source, PointSource::NewMask, "{p:?}");
    let p = locate(&mut s, 3, first, scene(&[(occluder, 1.5)]));
    assert_eq!(p.source, PointSource::KeptOffset, "{p:?}");
    let second = person(185.0, 2.4);
    assert!(second.iou(&first, rotrack_core::IouConvention::Continuous) < 0.5);
    let torso = BBox::new(second.x1, second.y1 + 20.0, second.x2, second.y1 + 80.0);
    let p = locate(
        &mut s,
        4,
        second,
        scene(&[(occluder, 1.5), (second, 2.4), (torso, 0.0)]),
    );
    assert_ne!(p.source, PointSource::KeptOffset, "{p:?}");
    assert!((p.depth_m - 3.0).abs() > 0.3, "{p:?}");
}

#[test]
fn a_target_met_again_nearer_than_it_left_is_trusted_once_steady() {
    // A person at 4 m is lost for five frames (no track) and comes back 0.2 m nearer, walking on
    // towards the camera at 2 cm per frame: the jump triggers (its threshold at 4 m is about
    // 0.16 m) but lies within the agreement tolerance (0.27 m). Nothing of the box is at the old
    // depth, so a mask there would fail; the reading is trusted after `confirm_behind` frames.
    let (cfg, occ) = ours();
    let confirm = cfg.confirm_behind;
    let mut s = stages(cfg, occ);
    for f in 1..=3u32 {
        let b = person(160.0, 4.0);
        let p = locate(&mut s, f, b, layers(8.0, &[(b, 4.0)]));
        assert_eq!((p.source, p.depth_m), (PointSource::Center, 4.0));
    }
    let mut log = Vec::new();
    for f in 9..=20u32 {
        let z = 3.8 - 0.02 * (f - 9) as f64;
        let b = person(160.0, z);
        let p = locate(&mut s, f, b, layers(8.0, &[(b, z)]));
        log.push((f, p.source, p.depth_m));
        if f >= 9 + confirm {
            assert!(
                (p.depth_m - z).abs() < 0.03,
                "frame {f}: {:.3} m, the person at {z:.2} m: {log:?}",
                p.depth_m
            );
        }
    }
    // It was not taken at once: held (predicted) while the reading was not yet steady.
    assert_eq!(log[0].1, PointSource::Predicted, "{log:?}");
}

/// `depth` with the camera's noise added: per pixel, σ = 0.004 z² (the D435's model, which the
/// occlusion detector's default states), from a fixed pseudo-random sequence.
fn noisy(mut depth: DepthImage) -> DepthImage {
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for raw in depth.data.iter_mut().filter(|r| **r != 0) {
        let z = *raw as f64 * depth.scale_m;
        // The sum of four uniforms, scaled to unit variance: close enough to a Gaussian here.
        let n = ((0..4).map(|_| uniform()).sum::<f64>() - 2.0) * 3f64.sqrt();
        *raw = ((z + 0.004 * z * z * n) / depth.scale_m).round().max(1.0) as u16;
    }
    depth
}

#[test]
fn at_range_a_new_tracks_anchor_stands_against_a_layer_that_overlaps_its_own() {
    // A box of the height the prior puts at 8.4 m; its middle third reads 7.7 m (the anchor's
    // person), the rest 8.9 m, and beyond the box a wall at 12 m, all with the camera's noise
    // (σ 0.24-0.32 m per pixel there). The agreement tolerance is 0.6-0.8 m at that range, so a
    // "layer" around 8.3 m holds both surfaces: larger and better fitting than the anchor's, but
    // not another surface. The anchor's reading stands.
    let (cfg, occ) = ours();
    let mut s = stages(cfg, occ);
    let b = person(160.0, 8.4);
    let strip = BBox::new(b.x1 + b.width() / 3.0, b.y1, b.x2 - b.width() / 3.0, b.y2);
    let p = locate(&mut s, 1, b, noisy(layers(12.0, &[(b, 8.9), (strip, 7.7)])));
    assert_eq!(p.source, PointSource::Center, "{p:?}");
    assert!((p.depth_m - 7.7).abs() < 0.15, "{p:?}");
}
