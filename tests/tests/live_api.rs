//! The streaming API (`LiveTracker`): frame by frame it gives exactly the tracks and 3D points of
//! `rotrack run` on the same sequence (IMU samples pushed out of band, in bursts ahead of the
//! frames); detections passed by the caller (`external`) give exactly what `motfile` gives with the
//! same boxes; bad input gets an error naming the frame; a segmenter that panics on the worker
//! does not take the tracker down.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack::core::{Detection, Frame, ImuSample, TrackOutput};
use rotrack::io::rgbd::{read_imu, IMU_FILE};
use rotrack::io::{open_sequence, read_detections};
use rotrack::pipeline::{
    run_sequence, sequence_name, CameraSetup, LiveFrame, LiveTracker, PipelineConfig, PointStages,
    RunOptions, Schedule,
};
use rotrack_sim::{embedded, Scenario};

const FRAMES: u32 = 150;

fn occlusion_sequence(dir: &Path) -> anyhow::Result<PathBuf> {
    rotrack_tests::sim_sequence(dir, embedded::OCCLUSION, "sim-occlusion", 2, FRAMES)
}

fn config(name: &str) -> anyhow::Result<PipelineConfig> {
    Ok(PipelineConfig::from_file(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../configs")
            .join(name),
    )?)
}

/// Replays `seq` through a live tracker: all of the sequence's IMU samples up to three frames
/// ahead (all of them near the end) are pushed before each frame (a burst from a driver), then
/// the frame, with `detections` when given.
fn replay(
    cfg: &PipelineConfig,
    seq: &Path,
    detections: Option<&[Vec<Detection>]>,
) -> anyhow::Result<(Vec<TrackOutput>, LiveTracker)> {
    let mut source = open_sequence(seq)?;
    let info = source.info().clone();
    let ctx = cfg.context(
        seq,
        &sequence_name(seq),
        Some(info.seq_length),
        Some(info.frame_rate),
    );
    let mut frames: Vec<Frame> = Vec::new();
    while let Some(f) = source.next_frame(false) {
        frames.push(f?);
    }
    let camera = CameraSetup::of_frame(&frames[0]);
    let offset = camera.imu_extrinsics.map_or(0.0, |e| e.time_offset_s);
    let imu: Vec<ImuSample> = read_imu(&seq.join(IMU_FILE))?;
    let mut tracker = LiveTracker::with_context(cfg, &ctx, camera, info.frame_rate)?;
    let (mut tracks, mut next) = (Vec::new(), 0);
    for (i, f) in frames.iter().enumerate() {
        let ahead = frames
            .get(i + 3)
            .map_or(f64::INFINITY, |g| g.timestamp + offset);
        while next < imu.len() && imu[next].t <= ahead {
            tracker.push_imu(imu[next])?;
            next += 1;
        }
        let input = LiveFrame {
            timestamp: f.timestamp,
            color: f.color.clone(),
            depth: f.depth.clone(),
        };
        let dets = detections.map(|d| d[f.index as usize - 1].clone());
        let out = tracker.push_frame(input, dets)?;
        assert_eq!(out.frame, f.index);
        tracks.extend(out.tracks);
    }
    Ok((tracks, tracker))
}

#[test]
fn live_tracker_gives_the_tracks_and_points_of_run() -> anyhow::Result<()> {
    rotrack::link();
    let dir = tempfile::tempdir()?;
    let seq = occlusion_sequence(dir.path())?;
    // IMU motion with a causal Savitzky-Golay, occlusion trigger and the depth segmenter (sync).
    let cfg = config("rotrack.toml")?;
    let run = run_sequence(&cfg, &seq, &RunOptions::default())?;
    let (live, tracker) = replay(&cfg, &seq, None)?;
    assert!(
        run.tracks.len() > 100,
        "only {} track rows",
        run.tracks.len()
    );
    assert!(
        run.tracks.iter().filter(|t| t.point.is_some()).count() == run.tracks.len(),
        "every track has a point"
    );
    assert_eq!(live.len(), run.tracks.len());
    for (a, b) in live.iter().zip(&run.tracks) {
        assert_eq!(a, b, "live and run differ");
    }
    assert_eq!(tracker.locate_stats(), run.locate);
    assert!(
        run.locate.is_some_and(|l| l.triggers > 0),
        "nothing triggered"
    );
    Ok(())
}

#[test]
fn external_detections_track_like_motfile() -> anyhow::Result<()> {
    rotrack::link();
    let dir = tempfile::tempdir()?;
    let seq = occlusion_sequence(dir.path())?;
    let cfg = config("rotrack.toml")?;
    let run = run_sequence(&cfg, &seq, &RunOptions::default())?;
    let mut external = cfg.clone();
    external.detector = toml::from_str("kind = \"external\"")?;
    let dets = read_detections(&seq.join("det/det.txt"), Some(FRAMES))?;
    let (live, _) = replay(&external, &seq, Some(&dets))?;
    assert_eq!(live, run.tracks);
    // Without detections, the external detector says where they should have come from.
    let e = replay(&external, &seq, None).unwrap_err().to_string();
    assert!(e.contains("frame 1") && e.contains("external"), "{e}");
    Ok(())
}

#[test]
fn bad_live_input_is_an_error_naming_the_frame() -> anyhow::Result<()> {
    rotrack::link();
    let cfg = config("botsort.toml")?;
    let mut external = cfg.clone();
    external.detector = toml::from_str("kind = \"external\"")?;
    let camera = CameraSetup {
        width: 64,
        height: 48,
        intrinsics: None,
        imu_extrinsics: None,
    };
    let mut t = LiveTracker::new(&external, camera, 30.0)?;
    let frame = |ts: f64| LiveFrame {
        timestamp: ts,
        ..Default::default()
    };
    let det = |x: f64| {
        vec![Detection::new(
            rotrack::core::BBox::from_tlwh(x, 5.0, 10.0, 20.0),
            0.9,
        )]
    };
    t.push_frame(frame(0.0), Some(det(5.0)))?;
    let e = t
        .push_frame(frame(0.0), Some(det(6.0)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("frame 2") && e.contains("does not come after"),
        "{e}"
    );
    let e = t
        .push_frame(frame(f64::NAN), Some(det(6.0)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 2") && e.contains("not finite"), "{e}");
    let small = rotrack::core::DepthImage {
        width: 32,
        height: 24,
        data: vec![0; 32 * 24],
        scale_m: 0.001,
    };
    let mut f = frame(0.1);
    f.depth = Some(Arc::new(small));
    let e = t.push_frame(f, Some(det(6.0))).unwrap_err().to_string();
    assert!(
        e.contains("frame 2") && e.contains("32x24") && e.contains("64x48"),
        "{e}"
    );
    let nan_box = vec![Detection::new(
        rotrack::core::BBox::from_tlwh(f64::NAN, 5.0, 9.0, 20.0),
        0.9,
    )];
    let e = t
        .push_frame(frame(0.1), Some(nan_box))
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 2") && e.contains("invalid"), "{e}");
    let s = ImuSample {
        t: 0.0,
        gyro: [0.0; 3],
        accel: [0.0; 3],
    };
    let e = t.push_imu(s).unwrap_err().to_string();
    assert!(e.contains("imu_extrinsics"), "{e}");
    // After the errors, the tracker goes on.
    let out = t.push_frame(frame(0.1), Some(det(6.0)))?;
    assert_eq!(out.frame, 2);
    // A live tracker refuses a smoother that needs to look ahead.
    let mut centred = config("rotrack.toml")?;
    centred.detector = toml::from_str("kind = \"external\"")?;
    if let Some(m) = centred.motion.as_mut() {
        m.insert(
            "smoother".into(),
            toml::from_str::<toml::Value>("kind = \"savgol\"\nmode = \"centred\"")?,
        );
    }
    let e = LiveTracker::new(&centred, camera, 30.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("looked ahead"), "{e}");
    Ok(())
}

#[test]
fn a_segmenter_that_panics_on_the_worker_leaves_the_tracker_running() -> anyhow::Result<()> {
    use rotrack::locate::{LocateConfig, TargetLocator};
    use rotrack_occlusion_depth::{DepthJumpConfig, DepthJumpTrigger};
    let scenario = Scenario::parse(embedded::OCCLUSION, Path::new("occlusion"))?;
    let sim = rotrack_sim::Simulator::new(scenario, 1);
    let cam = sim.camera_file();
    let mut stages = PointStages::with_schedule(
        Box::new(TargetLocator::new(LocateConfig::default())?),
        Some(Box::new(DepthJumpTrigger::new(DepthJumpConfig::default())?)),
        Some(Box::new(rotrack_testkit::segmenters::PanicSegmenter)),
        Schedule::Async {
            queue: 2,
            lag_frames: Some(1),
        },
    )?;
    for index in 1..=150 {
        let f = sim.frame(index);
        let mut tracks = f.gt_tracks();
        stages.locate(&f.to_frame(&cam, false), &mut tracks)?;
        assert!(tracks.iter().all(|t| t.point.is_some()), "frame {index}");
    }
    let seg = stages.segment_stats().expect("async stats");
    let totals = stages.totals();
    eprintln!("{seg:?}\n{totals:?}");
    assert!(seg.requested > 0, "nothing was requested");
    assert!(seg.failed > 0 && seg.failed <= seg.requested, "{seg:?}");
    assert_eq!(seg.completed, 0);
    // Counted by the locator for the tracks still there when the failure came back.
    assert!(totals.segment_errors > 0 && totals.segment_errors as u64 <= seg.failed);
    Ok(())
}
