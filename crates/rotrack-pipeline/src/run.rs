//! The batch runner: a config over a recorded sequence, frame by frame through [`Pipeline::step`].

use std::path::Path;

use rotrack_core::{Error, LocateStats, Result, TrackMask, TrackOutput, Warp};
use rotrack_io::{open_sequence_with, FrameSource};

use crate::config::PipelineConfig;
use crate::segment_stage::SegmentStats;
use crate::stats::{FrameStats, StageTimings};
use crate::step::Pipeline;

/// Options of [`run_sequence`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Overrides the sequence's frame rate (the reference outputs use 30 for every sequence).
    pub frame_rate: Option<f64>,
    /// Keep the warp and the [`FrameStats`] of every frame in the output.
    pub keep_warps: bool,
    /// Keep `[segmenter] run = "async"` without `lag_frames` as it is live: each mask applied when
    /// it comes back, which depends on the machine. By default (false) a recorded sequence is a
    /// batch job: such a segmenter runs in the step, so every request is served and the run is
    /// reproducible (with `lag_frames` the configured lag is kept either way).
    pub live_segmentation: bool,
}

/// The config a batch run uses: `[segmenter] run = "async"` without `lag_frames` becomes
/// `run = "sync"` (see [`RunOptions::live_segmentation`]); anything else unchanged.
pub fn batch_config(cfg: &PipelineConfig) -> PipelineConfig {
    let mut cfg = cfg.clone();
    if let Some(t) = cfg.segmenter.as_mut() {
        let is_async = t.get("run").and_then(|v| v.as_str()) == Some("async");
        if is_async && !t.contains_key("lag_frames") {
            t.insert("run".into(), toml::Value::String("sync".into()));
            t.remove("queue");
            tracing::info!(
                "[segmenter] run = \"async\" without lag_frames over a recorded sequence: segmenting in the step (every request served, reproducible); `rotrack run --live-segmentation` keeps the worker"
            );
        }
    }
    cfg
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The sequence folder name.
    pub sequence: String,
    /// The config's name.
    pub config: String,
    /// Frames processed.
    pub frames: u32,
    /// Every reported track on every frame, in frame order.
    pub tracks: Vec<TrackOutput>,
    /// Stage timings.
    pub timings: StageTimings,
    /// Frames on which motion compensation fell back to the identity.
    pub motion_failures: u64,
    /// The motion compensator's account of the run, when it gives one.
    pub motion_summary: Option<String>,
    /// The warp of every frame, when asked for.
    pub warps: Vec<Warp>,
    /// The motion compensator's own warp of each frame, before the smoothing stage (with
    /// `keep_warps`; equal to `warps` without a smoother).
    pub raw_warps: Vec<Warp>,
    /// Per-frame statistics, when asked for (with `keep_warps`).
    pub frame_stats: Vec<FrameStats>,
    /// Totals of the 3D target point stage, when it is on.
    pub locate: Option<LocateStats>,
    /// Counts of the asynchronous segmentation, when the segmenter runs on its worker.
    pub segments: Option<SegmentStats>,
    /// Every segmentation mask of the run, cropped to its pixels (in the order they came back).
    pub masks: Vec<TrackMask>,
    /// Each processed frame's time in seconds (the source's `Frame::timestamp`), in frame order.
    pub times: Vec<f64>,
    /// The absolute time of time 0 on the source's clock, nanoseconds, when the source rebases
    /// its times ([`rotrack_io::FrameSource::time_origin_ns`]: a recording's header stamps).
    pub time_origin_ns: Option<i64>,
}

/// The name of a sequence: its folder's name, or a recording file's name without the extension.
pub fn sequence_name(dir: &Path) -> String {
    let dir = rotrack_io::recording::companion_dir(dir);
    dir.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string())
}

/// Runs a config over a whole sequence folder.
pub fn run_sequence(
    cfg: &PipelineConfig,
    sequence_dir: &Path,
    opts: &RunOptions,
) -> Result<RunOutput> {
    let mut source = open_sequence_with(sequence_dir, &cfg.input)?;
    run_source(cfg, source.as_mut(), opts)
}

/// Runs a config over an opened frame source.
pub fn run_source(
    cfg: &PipelineConfig,
    source: &mut dyn FrameSource,
    opts: &RunOptions,
) -> Result<RunOutput> {
    let mut tracks = Vec::new();
    let mut out = run_source_streaming(cfg, source, opts, None, &mut |rows| {
        tracks.extend_from_slice(rows);
        Ok(())
    })?;
    out.tracks = tracks;
    Ok(out)
}

/// [`run_sequence`] in flat memory: each frame's reported tracks go to `sink` as the frame finishes
/// (the output's `tracks` stay empty), and the run ends early, after the frame in progress and the
/// pipeline's flush, once `stop` is set (an interrupted `rotrack run`).
pub fn run_sequence_streaming(
    cfg: &PipelineConfig,
    sequence_dir: &Path,
    opts: &RunOptions,
    stop: Option<&std::sync::atomic::AtomicBool>,
    sink: &mut dyn FnMut(&[TrackOutput]) -> Result<()>,
) -> Result<RunOutput> {
    let mut source = open_sequence_with(sequence_dir, &cfg.input)?;
    run_source_streaming(cfg, source.as_mut(), opts, stop, sink)
}

/// [`run_source`] in flat memory; see [`run_sequence_streaming`].
pub fn run_source_streaming(
    cfg: &PipelineConfig,
    source: &mut dyn FrameSource,
    opts: &RunOptions,
    stop: Option<&std::sync::atomic::AtomicBool>,
    sink: &mut dyn FnMut(&[TrackOutput]) -> Result<()>,
) -> Result<RunOutput> {
    let info = source.info().clone();
    let dir = source.dir().to_path_buf();
    let name = sequence_name(&dir);
    let frame_rate = opts.frame_rate.unwrap_or(info.frame_rate);
    if !(frame_rate.is_finite() && frame_rate > 0.0) {
        return Err(Error::component(
            "pipeline",
            format!("frame rate must be positive, got {frame_rate}"),
        ));
    }
    let batch;
    let cfg = if opts.live_segmentation {
        cfg
    } else {
        batch = batch_config(cfg);
        &batch
    };
    let ctx = cfg.context(&dir, &name, Some(info.seq_length), Some(frame_rate));
    let mut pipeline = Pipeline::build_offline(cfg, &ctx, frame_rate)?;
    if pipeline
        .segment_stats()
        .is_some_and(|_| !pipeline.segment_lag_fixed())
    {
        tracing::warn!(
            "[segmenter] run = \"async\" over a recorded sequence: each mask is applied when it \
             comes back, which depends on this machine's speed; set `lag_frames` for a \
             reproducible run"
        );
    }
    let want_color = pipeline.needs_color();
    source.set_imu_lookahead(pipeline.imu_lookahead_s());
    let mut warps = Vec::new();
    let mut raw_warps = Vec::new();
    let mut frame_stats = Vec::new();
    let mut masks = Vec::new();
    let mut frames = 0;
    let mut times = Vec::new();
    let mut keep = |p: &Pipeline| {
        masks.extend_from_slice(p.masks());
        if opts.keep_warps {
            for (w, s) in p.tracked_frames() {
                warps.push(*w);
                frame_stats.push(*s);
            }
            raw_warps.extend_from_slice(p.tracked_raw_warps());
        }
    };
    let stopped = || stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed));
    while !stopped() {
        let Some(frame) = source.next_frame(want_color) else {
            break;
        };
        let frame = frame?;
        times.push(frame.timestamp);
        sink(&pipeline.step(&frame)?)?;
        keep(&pipeline);
        frames += 1;
    }
    sink(&pipeline.finish()?)?;
    keep(&pipeline);
    let failures = pipeline.motion_failures();
    if failures > 0 {
        tracing::warn!(sequence = %name, failures, "motion compensation fell back to the identity on some frames");
    }
    Ok(RunOutput {
        sequence: name,
        config: cfg.name.clone(),
        frames,
        tracks: Vec::new(),
        timings: pipeline.timings(),
        motion_failures: failures,
        motion_summary: pipeline.motion_summary(),
        warps,
        raw_warps,
        frame_stats,
        locate: pipeline.locate_stats(),
        segments: pipeline.segment_stats(),
        masks,
        times,
        time_origin_ns: source.time_origin_ns(),
    })
}
