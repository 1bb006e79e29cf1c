//! Cost of locating 3D target points per frame, with and without occlusion handling, on 60 frames
//! of the simulator's `occlusion` scenario (seed 1, true boxes as tracks, 640x480).
//!
//! `cargo bench -p rotrack-tests --bench bench_locate`. Each iteration runs a fresh locator over the
//! 60 frames (the state machine needs the sequence), so divide the time by 60 for ms/frame.

use std::sync::OnceLock;

use rotrack::core::{Frame, OcclusionDetector, Segmenter, TrackOutput};
use rotrack::locate::{LocateConfig, TargetLocator};
use rotrack::pipeline::PointStages;
use rotrack_occlusion_depth::{DepthJumpConfig, DepthJumpTrigger};
use rotrack_segment_depth::DepthLayerSegmenter;
use rotrack_sim::{embedded, Scenario, Simulator};

const FRAMES: u32 = 60;

fn main() {
    divan::main();
}

/// The frames and their true tracks, rendered once.
fn sequence() -> &'static [(Frame, Vec<TrackOutput>)] {
    static SEQ: OnceLock<Vec<(Frame, Vec<TrackOutput>)>> = OnceLock::new();
    SEQ.get_or_init(|| {
        let scenario = Scenario::parse(embedded::OCCLUSION, std::path::Path::new("occlusion.toml"))
            .expect("scenario");
        let sim = Simulator::new(scenario, 1);
        let cam = sim.camera_file();
        (1..=FRAMES)
            .map(|index| {
                let f = sim.frame(index);
                (f.to_frame(&cam, false), f.gt_tracks())
            })
            .collect()
    })
}

fn run(mut loc: PointStages) -> usize {
    let mut n = 0;
    for (frame, tracks) in sequence() {
        let mut t = tracks.clone();
        n += (loc.locate(frame, &mut t).expect("locate").segmented > 0) as usize;
    }
    n
}

fn stages(
    occlusion: Option<Box<dyn OcclusionDetector>>,
    segmenter: Option<Box<dyn Segmenter>>,
) -> PointStages {
    let loc = TargetLocator::new(LocateConfig::default()).expect("locator");
    PointStages::new(Box::new(loc), occlusion, segmenter).expect("stages")
}

fn occlusion() -> Option<Box<dyn OcclusionDetector>> {
    let cfg = DepthJumpConfig {
        noise_scaled: true,
        ..Default::default()
    };
    Some(Box::new(DepthJumpTrigger::new(cfg).expect("config")))
}

#[divan::bench(sample_count = 20)]
fn centre_only_60_frames(bencher: divan::Bencher) {
    sequence();
    bencher.bench_local(|| run(stages(None, None)));
}

#[divan::bench(sample_count = 20)]
fn depth_jump_and_depth_segmenter_60_frames(bencher: divan::Bencher) {
    sequence();
    bencher.bench_local(|| {
        let seg: Option<Box<dyn Segmenter>> = Some(Box::new(DepthLayerSegmenter::default()));
        run(stages(occlusion(), seg))
    });
}
