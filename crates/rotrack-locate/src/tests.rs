//! Unit tests of the `anchor` locator's pieces: mask geometry and the occlusion policy's rules.
//! (Its scenarios run through the real point stages, in `rotrack-pipeline`'s `locate_tests`.)

use crate::mask::chamfer_distance;

#[test]
fn chamfer_distance_grows_inwards() {
    // A 5x5 block of true cells: 3 at the border (one step from outside), 6, then 9 at the
    // centre.
    let ok = vec![true; 25];
    let d = chamfer_distance(&ok, 5, 5);
    assert_eq!(d[0], 3);
    assert_eq!(d[6], 6);
    assert_eq!(d[12], 9);
    let mut ok = vec![true; 25];
    ok[12] = false;
    let d = chamfer_distance(&ok, 5, 5);
    assert_eq!((d[12], d[7], d[6]), (0, 3, 4));
}

#[test]
fn layer_depth_is_the_bodys_not_the_limbs() {
    use crate::config::LocateConfig;
    use crate::mask::{layer_depth, KeptMask};
    use rotrack_core::{BBox, DepthImage, DepthNoise};
    // A 20x40 box: the body at 3.0 m, an arm (its left quarter) at 3.15 m, and a wall at 6 m
    // beyond the box.
    let (w, h) = (40u32, 60u32);
    let mut data = vec![6000u16; (w * h) as usize];
    for y in 10..50 {
        for x in 10..30 {
            data[(y * w + x) as usize] = if x < 15 { 3150 } else { 3000 };
        }
    }
    let depth = DepthImage {
        width: w,
        height: h,
        data,
        scale_m: 0.001,
    };
    let b = BBox::new(10.0, 10.0, 29.0, 49.0);
    let cfg = LocateConfig::default();
    let kept = KeptMask::whole_box(&b, 1, 2).unwrap();
    let noise = DepthNoise::default();
    // Read on the arm (3.15 m): the layer's median is the body's 3.0 m.
    let (z, n) = layer_depth(&kept, &depth, &b, 3.15, 5, &cfg, &noise).unwrap();
    assert_eq!(z, 3.0);
    assert!(n > 100, "{n}");
    // Nothing of the mask at 5 m: no layer.
    assert!(layer_depth(&kept, &depth, &b, 5.0, 5, &cfg, &noise).is_none());
}

mod rules {
    use rotrack_core::{
        BBox, DepthImage, DepthNoise, Intrinsics, LocateStats, PointSource, TargetPoint,
    };

    use crate::config::LocateConfig;
    use crate::locator::Reading;
    use crate::policy::{hold_limit, interval, Case, Outcome};
    use crate::state::PointState;

    const K: Intrinsics = Intrinsics {
        fx: 200.0,
        fy: 200.0,
        cx: 80.0,
        cy: 60.0,
    };

    fn reading(depth_m: Option<f64>) -> Reading {
        Reading {
            centre: (80.0, 60.0),
            centre_m: depth_m,
            pixel: (80.0, 60.0),
            depth_m,
            samples: 25,
            centre_samples: 25,
            source: PointSource::Center,
            size: None,
            skip: false,
            covered: None,
        }
    }

    /// Runs `rule` on a track whose target is at 2 m, read at `depth_m` on `frame`.
    fn run<R>(
        state: &mut PointState,
        stats: &mut LocateStats,
        frame: u32,
        depth_m: Option<f64>,
        rule: impl FnOnce(&mut Case<'_>) -> R,
    ) -> R {
        let cfg = LocateConfig::default();
        let depth = DepthImage {
            width: 160,
            height: 120,
            data: vec![2000; 160 * 120],
            scale_m: 0.001,
        };
        let noise = DepthNoise::default();
        // The target's trusted depth, which `target_m` below is.
        state.reference_m.get_or_insert(2.0);
        let mut case = Case {
            cfg: &cfg,
            stats,
            state,
            depth: &depth,
            noise,
            k: &K,
            frame,
            track_id: 1,
            bbox: BBox {
                x1: 60.0,
                y1: 30.0,
                x2: 100.0,
                y2: 90.0,
            },
            reading: reading(depth_m),
            target_m: 2.0,
            tol_m: cfg.tolerance_m(2.0, &noise),
        };
        rule(&mut case)
    }

    fn point(o: Outcome) -> TargetPoint {
        match o {
            Outcome::Point(p) => p,
            Outcome::Segment(_) => panic!("expected a point, got a segmentation request"),
        }
    }

    #[test]
    fn interval_segments_once_then_waits_min_interval() {
        let (mut state, mut stats) = (PointState::new(1), LocateStats::default());
        let first = run(&mut state, &mut stats, 10, Some(1.0), interval);
        let Outcome::Segment(w) = first else {
            panic!("a fresh track should be segmented");
        };
        assert_eq!((w.background, w.depth_m), (vec![(80.0, 60.0)], Some(1.0)));
        assert_eq!(state.segmented_at, Some(10));
        // Within `min_interval` (5) the target is held at its depth instead.
        let p = point(run(&mut state, &mut stats, 14, Some(1.0), interval));
        assert_eq!(
            (p.source, p.depth_m, stats.held),
            (PointSource::Held, 2.0, 1)
        );
        assert!(matches!(
            run(&mut state, &mut stats, 15, Some(1.0), interval),
            Outcome::Segment(_)
        ));
    }

    #[test]
    fn interval_backs_off_until_the_retry_or_a_reading_behind_the_failed_one() {
        let (mut state, mut stats) = (PointState::new(1), LocateStats::default());
        (state.retry_at, state.failed_reading_m) = (100, Some(1.0));
        // The same occluder, a nearer one, or a hole: no retry before frame 100.
        for d in [Some(1.0), Some(0.5), None] {
            let p = point(run(&mut state, &mut stats, 20, d, interval));
            assert_eq!(p.source, PointSource::Held, "{d:?}");
        }
        // A reading behind the failed one: the occluder moved off the point.
        assert!(matches!(
            run(&mut state, &mut stats, 20, Some(1.5), interval),
            Outcome::Segment(_)
        ));
        // Frame 100: the retry is due, whatever the reading.
        assert!(matches!(
            run(&mut state, &mut stats, 100, Some(1.0), interval),
            Outcome::Segment(_)
        ));
    }

    #[test]
    fn hold_limit_takes_the_reading_after_max_hold_frames() {
        let (mut state, mut stats) = (PointState::new(1), LocateStats::default());
        let max_hold = LocateConfig::default().max_hold;
        assert!(run(&mut state, &mut stats, 1 + max_hold, Some(3.0), hold_limit).is_none());
        assert!(run(&mut state, &mut stats, 2 + max_hold, None, hold_limit).is_none());
        let p = point(run(&mut state, &mut stats, 2 + max_hold, Some(3.0), hold_limit).unwrap());
        assert_eq!((p.source, p.depth_m), (PointSource::Center, 3.0));
        assert_eq!(
            (state.reference_m, state.reference_frame),
            (Some(3.0), 2 + max_hold)
        );
    }
}
