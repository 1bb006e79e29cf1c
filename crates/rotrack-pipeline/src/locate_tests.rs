//! The `anchor` locator's scenarios, driven through the real point stages ([`PointStages`]: the
//! stage calls of [`crate::step::Pipeline::step`]'s stages 8-12) with the occlusion detector and
//! segmenter each test chooses.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use rotrack_core::{
    BBox, DepthImage, Frame, Intrinsics, LocateStats, OcclusionDetector, PointSource, Result,
    Segmenter, TargetPoint, TrackOutput,
};
use rotrack_locate::{LocateConfig, TargetLocator};
use rotrack_occlusion_depth::{DepthJumpConfig, DepthJumpTrigger};

use crate::points::PointStages;
use rotrack_testkit::segmenters::{BoxSegmenter, EmptySegmenter};

/// The point stages of a test, reporting each frame's stats.
struct Stages(PointStages);

impl Stages {
    fn new(
        config: LocateConfig,
        occlusion: Option<Box<dyn OcclusionDetector>>,
        segmenter: Option<Box<dyn Segmenter>>,
    ) -> Result<Self> {
        let loc = Box::new(TargetLocator::new(config)?);
        Ok(Stages(PointStages::new(loc, occlusion, segmenter)?))
    }

    /// One frame; returns that frame's stats.
    fn locate(&mut self, frame: &Frame, tracks: &mut [TrackOutput]) -> Result<LocateStats> {
        let before = self.0.totals();
        self.0.locate(frame, tracks)?;
        let after = self.0.totals();
        Ok(LocateStats {
            frames: after.frames - before.frames,
            points: after.points - before.points,
            triggers: after.triggers - before.triggers,
            segmenter_calls: after.segmenter_calls - before.segmenter_calls,
            prompts: after.prompts - before.prompts,
            new_mask: after.new_mask - before.new_mask,
            returned_to_centre: after.returned_to_centre - before.returned_to_centre,
            segment_failures: after.segment_failures - before.segment_failures,
            held: after.held - before.held,
            predicted: after.predicted - before.predicted,
            size_resets: after.size_resets - before.size_resets,
            reacquired: after.reacquired - before.reacquired,
            hidden: after.hidden - before.hidden,
            no_depth: after.no_depth - before.no_depth,
            segment_errors: after.segment_errors - before.segment_errors,
        })
    }

    fn totals(&self) -> LocateStats {
        self.0.totals()
    }
}

const W: u32 = 160;
const H: u32 = 120;
const K: Intrinsics = Intrinsics {
    fx: 200.0,
    fy: 200.0,
    cx: 80.0,
    cy: 60.0,
};

/// A scene: wall at 5 m, the target's box at `target_m`, and optional rectangles in front.
fn scene(target: &BBox, target_m: f64, occluders: &[(BBox, f64)], holes: &[BBox]) -> DepthImage {
    let mut data = vec![5000u16; (W * H) as usize];
    let mut paint = |b: &BBox, raw: u16| {
        for y in b.y1 as u32..(b.y2 as u32).min(H) {
            for x in b.x1 as u32..(b.x2 as u32).min(W) {
                data[(y * W + x) as usize] = raw;
            }
        }
    };
    paint(target, (target_m * 1000.0) as u16);
    for (b, z) in occluders {
        paint(b, (z * 1000.0) as u16);
    }
    for b in holes {
        paint(b, 0);
    }
    DepthImage {
        width: W,
        height: H,
        data,
        scale_m: 0.001,
    }
}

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

fn track(frame: u32, bbox: BBox) -> TrackOutput {
    TrackOutput {
        frame,
        id: 7,
        bbox,
        score: 0.9,
        class_id: 0,
        det_index: None,
        point: None,
    }
}

fn locator(with_segmenter: bool) -> (Stages, Arc<AtomicUsize>) {
    let calls = Arc::new(AtomicUsize::new(0));
    let seg: Option<Box<dyn Segmenter>> = with_segmenter.then(|| {
        Box::new(BoxSegmenter {
            calls: calls.clone(),
            prompts: Arc::new(AtomicUsize::new(0)),
        }) as _
    });
    let occ = Box::new(DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap());
    (
        Stages::new(LocateConfig::default(), Some(occ), seg).unwrap(),
        calls,
    )
}

const TARGET: BBox = BBox {
    x1: 60.0,
    y1: 30.0,
    x2: 100.0,
    y2: 100.0,
};

/// Locates the one track `TARGET` on frame `f` of `depth`: its point and the frame's stats.
fn at(loc: &mut Stages, f: u32, depth: DepthImage) -> (TargetPoint, LocateStats) {
    let mut t = [track(f, TARGET)];
    let st = loc.locate(&frame(f, depth), &mut t).unwrap();
    (t[0].point.unwrap(), st)
}

#[test]
fn smooth_motion_never_triggers_and_stays_at_the_centre() {
    let (mut loc, calls) = locator(true);
    for f in 1..=20u32 {
        // Walks towards the camera by 3 cm per frame and sideways by one pixel.
        let b = BBox {
            x1: TARGET.x1 + f as f64,
            x2: TARGET.x2 + f as f64,
            ..TARGET
        };
        let z = 3.0 - 0.03 * f as f64;
        let mut tracks = [track(f, b)];
        let st = loc
            .locate(&frame(f, scene(&b, z, &[], &[])), &mut tracks)
            .unwrap();
        assert_eq!(st.triggers, 0, "frame {f}");
        let p = tracks[0].point.unwrap();
        assert_eq!(p.source, PointSource::Center);
        assert!(
            (p.depth_m - z).abs() < 0.002,
            "frame {f}: {} vs {z}",
            p.depth_m
        );
        let (cx, cy) = b.center();
        assert_eq!(p.pixel, (cx, cy));
        let expect = K.deproject(cx, cy, p.depth_m);
        assert!(p.xyz.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-12));
    }
    assert_eq!(calls.load(Ordering::SeqCst), 0);
}

#[test]
fn jump_triggers_segmentation_keeps_the_offset_and_returns_to_the_centre() {
    let (mut loc, calls) = locator(true);
    // An occluder at 1.5 m covering the middle band of the target (at 3 m) from frame 3 to 6.
    let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
    let mut sources = Vec::new();
    for f in 1..=9u32 {
        let occ: Vec<_> = if (3..=6).contains(&f) {
            vec![(occluder, 1.5)]
        } else {
            vec![]
        };
        let mut tracks = [track(f, TARGET)];
        let st = loc
            .locate(&frame(f, scene(&TARGET, 3.0, &occ, &[])), &mut tracks)
            .unwrap();
        let p = tracks[0].point.unwrap();
        sources.push(p.source);
        if f == 3 {
            assert_eq!(st.triggers, 1);
            assert_eq!(st.segmenter_calls, 1);
        } else {
            assert_eq!(st.segmenter_calls, 0, "frame {f} should not segment");
        }
        // Whatever the state, the point is on the target, not on the occluder.
        assert!(
            (p.depth_m - 3.0).abs() < 0.01,
            "frame {f}: depth {} from {:?}",
            p.depth_m,
            p.source
        );
        if !occ.is_empty() {
            assert!(
                p.pixel.1 < 50.0 || p.pixel.1 >= 80.0,
                "frame {f}: point {:?} on the occluder",
                p.pixel
            );
        }
    }
    use PointSource::*;
    assert_eq!(
        sources,
        [Center, Center, NewMask, KeptOffset, KeptOffset, KeptOffset, Center, Center, Center]
    );
    assert_eq!(calls.load(Ordering::SeqCst), 1);
    assert_eq!(loc.totals().returned_to_centre, 1);
}

#[test]
fn zero_depth_triggers_and_finds_a_pixel_with_depth() {
    let (mut loc, calls) = locator(true);
    let hole = BBox::new(70.0, 55.0, 90.0, 75.0);
    let mut t1 = [track(1, TARGET)];
    loc.locate(&frame(1, scene(&TARGET, 2.0, &[], &[])), &mut t1)
        .unwrap();
    let mut t2 = [track(2, TARGET)];
    let st = loc
        .locate(&frame(2, scene(&TARGET, 2.0, &[], &[hole])), &mut t2)
        .unwrap();
    assert_eq!((st.triggers, st.segmenter_calls), (1, 1));
    let p = t2[0].point.unwrap();
    assert_eq!(p.source, PointSource::NewMask);
    assert!((p.depth_m - 2.0).abs() < 0.01);
    assert!(!(hole.x1..hole.x2).contains(&p.pixel.0) || !(hole.y1..hole.y2).contains(&p.pixel.1));
    assert_eq!(calls.load(Ordering::SeqCst), 1);
}

#[test]
fn without_a_segmenter_the_occluder_depth_is_reported() {
    let (mut loc, _) = locator(false);
    let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
    let mut t1 = [track(1, TARGET)];
    loc.locate(&frame(1, scene(&TARGET, 3.0, &[], &[])), &mut t1)
        .unwrap();
    let mut t2 = [track(2, TARGET)];
    let st = loc
        .locate(
            &frame(2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[])),
            &mut t2,
        )
        .unwrap();
    assert_eq!((st.triggers, st.segmenter_calls), (1, 0));
    let p = t2[0].point.unwrap();
    assert_eq!(p.source, PointSource::Center);
    assert!((p.depth_m - 1.5).abs() < 0.01);
}

#[test]
fn all_prompts_of_a_frame_go_in_one_call() {
    let calls = Arc::new(AtomicUsize::new(0));
    let prompts = Arc::new(AtomicUsize::new(0));
    let seg = Box::new(BoxSegmenter {
        calls: calls.clone(),
        prompts: prompts.clone(),
    });
    let occ = Box::new(DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap());
    let mut loc = Stages::new(LocateConfig::default(), Some(occ), Some(seg)).unwrap();
    let a = BBox::new(10.0, 20.0, 50.0, 100.0);
    let b = BBox::new(100.0, 20.0, 140.0, 100.0);
    let two = |f: u32| {
        [
            TrackOutput {
                id: 1,
                ..track(f, a)
            },
            TrackOutput {
                id: 2,
                ..track(f, b)
            },
        ]
    };
    let mut depth = scene(&a, 2.0, &[], &[]);
    let depth_b = scene(&b, 2.5, &[], &[]);
    for (i, v) in depth.data.iter_mut().enumerate() {
        *v = (*v).min(depth_b.data[i]);
    }
    let mut t = two(1);
    loc.locate(&frame(1, depth.clone()), &mut t).unwrap();
    // Zero depth across both centres, wider than the hole window.
    for y in 50..71 {
        for x in 0..W {
            depth.data[(y * W + x) as usize] = 0;
        }
    }
    let mut t = two(2);
    let st = loc.locate(&frame(2, depth), &mut t).unwrap();
    assert_eq!((st.triggers, st.segmenter_calls, st.prompts), (2, 1, 2));
    assert_eq!(calls.load(Ordering::SeqCst), 1);
    assert_eq!(prompts.load(Ordering::SeqCst), 2);
    assert!((t[0].point.unwrap().depth_m - 2.0).abs() < 0.01);
    assert!((t[1].point.unwrap().depth_m - 2.5).abs() < 0.01);
}

#[test]
fn kept_offset_scales_with_the_box() {
    let (mut loc, _) = locator(true);
    let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
    at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
    let (p, _) = at(&mut loc, 2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[]));
    let (cx, cy) = TARGET.center();
    let rel = (
        (p.pixel.0 - cx) / TARGET.width(),
        (p.pixel.1 - cy) / TARGET.height(),
    );
    // The box grows about the same centre (by 30% and 20%: more in one frame would be a jump to
    // another detection, after which the point starts over): the offset grows with it in pixels.
    let big = BBox::from_cxcywh(cx, cy, TARGET.width() * 1.3, TARGET.height() * 1.2);
    let big = BBox {
        y1: big.y1.max(0.0),
        y2: big.y2.min(119.0),
        ..big
    };
    let mut t = [track(3, big)];
    let occluder_big = BBox::new(0.0, 50.0, 160.0, 80.0);
    loc.locate(
        &frame(3, scene(&big, 3.0, &[(occluder_big, 1.5)], &[])),
        &mut t,
    )
    .unwrap();
    let q = t[0].point.unwrap();
    assert_eq!(q.source, PointSource::KeptOffset);
    let (bx, by) = big.center();
    assert!((q.pixel.0 - (bx + rel.0 * big.width())).abs() < 1e-9);
    assert!((q.pixel.1 - (by + rel.1 * big.height())).abs() < 1e-9);
}

#[test]
fn a_fully_hidden_target_is_held_and_not_segmented() {
    let (mut loc, calls) = locator(true);
    // The occluder covers the whole box: no part of it reads the target's depth.
    let wall = BBox::new(50.0, 20.0, 110.0, 110.0);
    at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
    for f in 2..=16u32 {
        let mut t = [track(f, TARGET)];
        let st = loc
            .locate(&frame(f, scene(&TARGET, 3.0, &[(wall, 1.0)], &[])), &mut t)
            .unwrap();
        assert_eq!((st.triggers, st.hidden, st.held), (1, 1, 1), "frame {f}");
        // The target's last depth is held along the anchor's ray, not the wall's.
        let p = t[0].point.unwrap();
        assert_eq!(p.source, PointSource::Held);
        assert!((p.depth_m - 3.0).abs() < 0.01, "frame {f}: {}", p.depth_m);
        let (cx, cy) = TARGET.center();
        assert_eq!(p.xyz, K.deproject(cx, cy, p.depth_m));
    }
    assert_eq!(calls.load(Ordering::SeqCst), 0);
    // The wall leaves: the reading agrees with the held depth again.
    let mut t = [track(17, TARGET)];
    let st = loc
        .locate(&frame(17, scene(&TARGET, 3.0, &[], &[])), &mut t)
        .unwrap();
    assert_eq!((st.triggers, st.segmenter_calls), (0, 0));
    assert_eq!(t[0].point.unwrap().source, PointSource::Center);
    assert!((t[0].point.unwrap().depth_m - 3.0).abs() < 0.01);
}

#[test]
fn failed_segmentations_hold_the_target_and_back_off() {
    let calls = Arc::new(AtomicUsize::new(0));
    let occ = Box::new(DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap());
    let cfg = LocateConfig {
        max_failures: 10,
        max_hold: 100,
        ..Default::default()
    };
    let mut loc = Stages::new(
        cfg,
        Some(occ),
        Some(Box::new(EmptySegmenter(calls.clone()))),
    )
    .unwrap();
    // The occluder hides the middle band; the top of the target stays visible, so the
    // segmenter is worth running, but its masks never show the target.
    let band = BBox::new(40.0, 45.0, 120.0, 100.0);
    at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
    let mut segmented_on = Vec::new();
    for f in 2..=60u32 {
        let mut t = [track(f, TARGET)];
        let st = loc
            .locate(&frame(f, scene(&TARGET, 3.0, &[(band, 1.0)], &[])), &mut t)
            .unwrap();
        if st.segmenter_calls > 0 {
            segmented_on.push(f);
        }
        let p = t[0].point.unwrap();
        assert_eq!(p.source, PointSource::Held, "frame {f}");
        assert!((p.depth_m - 3.0).abs() < 0.01, "frame {f}: {}", p.depth_m);
    }
    // First try, then retries after 15, 30 and 60 frames.
    assert_eq!(segmented_on, [2, 17, 47]);
    assert_eq!(calls.load(Ordering::SeqCst), 3);
    assert_eq!(loc.totals().segment_failures, 3);
}

#[test]
fn a_track_first_seen_behind_an_occluder_takes_the_target_depth_once_it_is_steady() {
    let (mut loc, calls) = locator(true);
    let pole = BBox::new(75.0, 0.0, 85.0, 120.0);
    let mut sources = Vec::new();
    for f in 1..=8u32 {
        // Frames 1-2: a pole at 1.2 m in front of the box centre; then it is gone.
        let occ: Vec<_> = if f <= 2 { vec![(pole, 1.2)] } else { vec![] };
        let (p, _) = at(&mut loc, f, scene(&TARGET, 3.0, &occ, &[]));
        sources.push((p.source, (p.depth_m * 10.0).round() / 10.0));
    }
    use PointSource::*;
    // Frames 3-4: the reading behind the first depth waits (held at the pole's depth, which
    // is all the track has seen); on the third steady frame it becomes the target's.
    assert_eq!(
        sources,
        [
            (Center, 1.2),
            (Center, 1.2),
            (Held, 1.2),
            (Held, 1.2),
            (Center, 3.0),
            (Center, 3.0),
            (Center, 3.0),
            (Center, 3.0)
        ]
    );
    assert_eq!(calls.load(Ordering::SeqCst), 0);
}

#[test]
fn a_lost_kept_point_is_found_again_inside_the_remembered_mask() {
    let (mut loc, calls) = locator(true);
    at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
    // A panel slides from the right over the target, 4 px per frame, covering its centre
    // from frame 2 on.
    let mut kept = Vec::new();
    for f in 2..=6u32 {
        let x1 = 78.0 - 4.0 * (f - 2) as f64;
        let panel = BBox::new(x1, 0.0, 160.0, 120.0);
        let mut t = [track(f, TARGET)];
        let st = loc
            .locate(&frame(f, scene(&TARGET, 3.0, &[(panel, 1.0)], &[])), &mut t)
            .unwrap();
        let p = t[0].point.unwrap();
        assert!(
            p.pixel.0 < x1,
            "frame {f}: {:?} under the panel at {x1}",
            p.pixel
        );
        assert!((p.depth_m - 3.0).abs() < 0.01, "frame {f}: {}", p.depth_m);
        kept.push((p.source, st.segmenter_calls, st.reacquired));
    }
    assert_eq!(kept[0], (PointSource::NewMask, 1, 0));
    // Later frames: either the kept point is still clear, or it moved within the mask.
    assert!(kept[1..]
        .iter()
        .all(|&(s, c, _)| s == PointSource::KeptOffset && c == 0));
    assert!(loc.totals().reacquired >= 1, "{:?}", loc.totals());
    assert_eq!(calls.load(Ordering::SeqCst), 1);
}

#[test]
fn a_small_hole_at_the_point_is_read_around() {
    let (mut loc, calls) = locator(true);
    let (cx, cy) = TARGET.center();
    // 5x5 zeros at the centre: the 5x5 window is empty, the wider window reads the target.
    let hole = BBox::new(cx - 2.0, cy - 2.0, cx + 3.0, cy + 3.0);
    at(&mut loc, 1, scene(&TARGET, 2.5, &[], &[]));
    let mut t = [track(2, TARGET)];
    let st = loc
        .locate(&frame(2, scene(&TARGET, 2.5, &[], &[hole])), &mut t)
        .unwrap();
    assert_eq!((st.triggers, st.segmenter_calls), (0, 0));
    let p = t[0].point.unwrap();
    assert_eq!(p.source, PointSource::Center);
    assert!((p.depth_m - 2.5).abs() < 0.01);
    assert_eq!(calls.load(Ordering::SeqCst), 0);
}

#[test]
fn a_target_held_too_long_takes_the_reading() {
    let (mut loc, calls) = locator(true);
    at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
    // From frame 2 the whole box reads 1.5 m (the target itself came closer while the locator
    // took it for an occluder; further than the drift allowance): held for `max_hold` = 30
    // frames, then the reading is taken.
    let mut sources = Vec::new();
    for f in 2..=34u32 {
        let (p, _) = at(&mut loc, f, scene(&TARGET, 1.5, &[], &[]));
        sources.push((f, p.source, (p.depth_m * 10.0).round() / 10.0));
    }
    assert!(
        sources[..30]
            .iter()
            .all(|&(_, s, z)| s == PointSource::Held && z == 3.0),
        "{:?}",
        &sources[..30]
    );
    assert!(
        sources[30..]
            .iter()
            .all(|&(_, s, z)| s == PointSource::Center && z == 1.5),
        "{:?}",
        &sources[28..]
    );
    assert_eq!(calls.load(Ordering::SeqCst), 0);
}

#[test]
fn new_mask_points_are_deprojected_along_the_anchor_ray() {
    let (mut loc, _) = locator(true);
    let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
    at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
    let (p, _) = at(&mut loc, 2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[]));
    assert_eq!(p.source, PointSource::NewMask);
    let (cx, cy) = TARGET.center();
    let expect = K.deproject(cx, cy, p.depth_m);
    assert!(
        p.xyz.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-12),
        "{:?} vs {expect:?}",
        p.xyz
    );
    assert_ne!(p.pixel, (cx, cy));
}

#[test]
fn missing_depth_or_intrinsics_is_a_frame_error() {
    let (mut loc, _) = locator(true);
    let mut t = [track(4, TARGET)];
    let f = Frame {
        index: 4,
        width: W,
        height: H,
        intrinsics: Some(K),
        ..Default::default()
    };
    let msg = loc.locate(&f, &mut t).unwrap_err().to_string();
    assert!(msg.contains("frame 4") && msg.contains("depth"), "{msg}");
    let f = Frame {
        intrinsics: None,
        ..frame(5, scene(&TARGET, 2.0, &[], &[]))
    };
    let msg = loc.locate(&f, &mut t).unwrap_err().to_string();
    assert!(
        msg.contains("frame 5") && msg.contains("intrinsics"),
        "{msg}"
    );
}
