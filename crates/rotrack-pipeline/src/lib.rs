//! # rotrack-pipeline
//!
//! Turns a tracker config (TOML) into a running pipeline, and is the one place where the stage order
//! lives. Per frame ([`Pipeline::step`]):
//!
//! 1. **detect**: `[detector]` → detections;
//! 2. **motion**: `[motion]` → the warp from the previous frame (camera motion from images, or robot
//!    motion from the IMU);
//! 3. **smooth**: `[motion.smoother]` (optional, any motion kind) → the smoothed warp
//!    ([`motion::WarpSmoother`]; a centred smoother's delay is compensated by looking ahead over a
//!    recorded sequence, and refused online);
//! 4. **predict**: the Kalman prediction of the tracks ([`rotrack_track::Tracker::predict`]);
//! 5. **warp**: the warp applied to the predicted tracks;
//! 6. **associate**: `[associator]` → matches;
//! 7. **update**: the tracker updates the lifecycle and reports tracks;
//!
//! then, with `[locate]` and/or `[occlusion]` (optional; [`points::PointStages`]):
//!
//! 8. **depth probe**: `[locate]` reads the depth at each track's tracking point;
//! 9. **occlusion decision**: `[occlusion]` judges each probe (the trigger);
//! 10. **segmentation request**: `[locate]` sets the points that need no mask and asks for masks
//!     for the others;
//! 11. **segment**: `[segmenter]` runs once over the frame's requests;
//! 12. **resolve**: `[locate]` takes each requested track's point from its mask.
//!
//! Config tables: `[detector]` and `[associator]` (required), `[motion]` (optional; absent = static
//! camera), `[tracker]` ([`rotrack_track::TrackerConfig`], optional), `[locate]`, `[occlusion]` and
//! `[segmenter]` (optional; absent = no 3D points), plus `name` and `description` strings. Component
//! tables are `{ kind = "...", ... }` and are built from the registry, so any plugin linked through
//! the `rotrack` facade can be named (`[locate]` without a `kind` is the paper's `anchor` locator).
//! String fields may use `{sequence}`, `{sequence_dir}` and `{config_dir}`.

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

pub mod check;
mod config;
pub mod embedded;
pub mod live;
pub mod motion;
pub mod points;
pub mod segment_worker;

pub use check::{BuiltFor, CheckError, CheckReport, CheckedTable};
pub use config::{read_config_table, PipelineConfig};
pub use live::{CameraSetup, ImuStream, LiveFrame, LiveOutput, LiveTracker};
pub use points::{PointStages, PointsFrame};
pub use segment_worker::{Schedule, SegmentStats};

use motion::WarpSmoother;
use rotrack_core::registry::BuildContext;
use rotrack_core::{
    Associator, Detection, Detector, Error, Frame, LocateStats, MotionCompensator, MotionInput,
    Result, Smoother, TrackMask, TrackOutput, Warp,
};
use rotrack_io::{open_sequence_with, FrameSource};
use rotrack_track::Tracker;

/// One component table of a config: its role, where it sits in the file, and the table with its
/// `kind`.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentTable {
    /// The role (`detector`, `motion`, `smoother`, ...), as registered.
    pub role: &'static str,
    /// The TOML path (`motion.smoother`), for errors.
    pub at: &'static str,
    /// The table, `kind` included.
    pub table: toml::Table,
}

impl PipelineConfig {
    /// Whether the config locates 3D target points (a `[locate]` or `[occlusion]` table).
    pub fn locates(&self) -> bool {
        self.locate.is_some() || self.occlusion.is_some()
    }

    /// Every component table of the config, in stage order, as the pipeline builds them:
    /// `[motion.smoother]` split from `[motion]` (the smoothing stage wraps any motion kind), and
    /// `[locate]` with its default kind.
    pub fn components(&self) -> Result<Vec<ComponentTable>> {
        let entry = |role, at, table: &toml::Table| ComponentTable {
            role,
            at,
            table: table.clone(),
        };
        let mut out = vec![entry("detector", "detector", &self.detector)];
        if let Some(m) = &self.motion {
            let mut m = m.clone();
            let smoother = m.remove("smoother");
            out.push(entry("motion", "motion", &m));
            match smoother {
                Some(toml::Value::Table(t)) => out.push(entry("smoother", "motion.smoother", &t)),
                Some(other) => {
                    return Err(Error::Config {
                        role: "motion.smoother".into(),
                        kind: String::new(),
                        source_name: self.source.clone(),
                        message: format!("must be a table, found {}", other.type_str()),
                    })
                }
                None => {}
            }
        }
        out.push(entry("associator", "associator", &self.associator));
        if self.locates() {
            let t = points::locate_table(self.locate.as_ref());
            out.push(entry("locate", "locate", &t));
        }
        if let Some(t) = &self.occlusion {
            out.push(entry("occlusion", "occlusion", t));
        }
        if let Some(t) = &self.segmenter {
            // `run`, `queue` and `lag_frames` are the pipeline's (when the segmenter runs).
            let (t, _) = points::split_schedule(t, &self.source)?;
            out.push(entry("segmenter", "segmenter", &t));
        }
        Ok(out)
    }
}

/// Accumulated wall time per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    /// Frames processed.
    pub frames: u64,
    /// Detector.
    pub detect: Duration,
    /// Motion compensation (estimation only).
    pub motion: Duration,
    /// Tracker: prediction, warp, association and lifecycle update.
    pub track: Duration,
    /// 3D target points: depth sampling, occlusion checks and segmentation.
    pub locate: Duration,
}

impl StageTimings {
    /// Milliseconds per frame of a stage total.
    pub fn ms_per_frame(&self, d: Duration) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            d.as_secs_f64() * 1e3 / self.frames as f64
        }
    }
}

/// What happened on one frame, for per-frame reports and plots (and the ablation's resume
/// manifests, hence serialisable).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameStats {
    /// 1-based frame index.
    pub frame: u32,
    /// Detector time, ms.
    pub detect_ms: f64,
    /// Motion compensation time, ms.
    pub motion_ms: f64,
    /// Tracker time (prediction, warp, association, lifecycle), ms.
    pub track_ms: f64,
    /// 3D target points (depth, occlusion checks, segmentation), ms.
    pub locate_ms: f64,
    /// Whether the segmenter was asked on this frame (it ran in the step, or the requests went to
    /// its worker).
    pub segmented: bool,
    /// Masks of earlier frames applied on this frame (asynchronous segmentation).
    pub masks_applied: usize,
    /// Number of detections.
    pub detections: usize,
    /// Mean distance in pixels between the predicted (and motion-compensated) centre of each track
    /// matched in the first association stage and its detection's centre; `None` without such matches.
    pub prediction_error_px: Option<f64>,
}

/// A built pipeline for one sequence.
pub struct Pipeline {
    detector: Box<dyn Detector>,
    motion: Box<dyn MotionCompensator>,
    smoother: Option<WarpSmoother>,
    associator: Box<dyn Associator>,
    tracker: Tracker,
    points: Option<PointStages>,
    timings: StageTimings,
    /// Frames detected and motion-estimated, waiting for their smoothed warp (a centred smoother).
    pending: VecDeque<Observed>,
    /// Whether a smoother may delay (a recorded sequence, where the pipeline can look ahead).
    lookahead: bool,
    motion_frames: u64,
    /// The frames tracked by the last [`Pipeline::step`] or [`Pipeline::finish`].
    tracked: Vec<(Warp, FrameStats)>,
    /// The masks that came back during the last [`Pipeline::step`] or [`Pipeline::finish`].
    masks: Vec<TrackMask>,
    last: (Warp, FrameStats),
}

/// A frame after stages 1-2, waiting for its (smoothed) warp.
struct Observed {
    frame: Frame,
    detections: Vec<Detection>,
    detect: Duration,
    motion: Duration,
}

impl Pipeline {
    /// Builds every component of `cfg` in `ctx` for live use at `frame_rate` fps: each
    /// [`step`](Self::step) returns the tracks of the frame it was given. A smoother that delays
    /// its output (a centred Savitzky-Golay) is refused, since live frames cannot be looked ahead of.
    pub fn build(cfg: &PipelineConfig, ctx: &BuildContext, frame_rate: f64) -> Result<Self> {
        Self::build_with(cfg, ctx, frame_rate, false)
    }

    /// Builds the pipeline for a recorded sequence: like [`build`](Self::build), but a delaying
    /// smoother is compensated by looking ahead (a step may return an earlier frame's tracks, and
    /// [`finish`](Self::finish) returns the last frames').
    pub fn build_offline(
        cfg: &PipelineConfig,
        ctx: &BuildContext,
        frame_rate: f64,
    ) -> Result<Self> {
        Self::build_with(cfg, ctx, frame_rate, true)
    }

    fn build_with(
        cfg: &PipelineConfig,
        ctx: &BuildContext,
        frame_rate: f64,
        lookahead: bool,
    ) -> Result<Self> {
        // The `anchor` locator is registered by rotrack-locate; keep it linked.
        rotrack_locate::link();
        let (mut detector, mut motion, mut smoother, mut associator) = (None, None, None, None);
        let mut smoother_kind = String::new();
        for c in cfg.components()? {
            if c.role == "smoother" {
                smoother_kind = c
                    .table
                    .get("kind")
                    .and_then(|k| k.as_str())
                    .unwrap_or("")
                    .into();
            }
            match c.role {
                "detector" => detector = Some(ctx.build::<dyn Detector>(&c.table, c.at)?),
                "motion" => motion = Some(ctx.build::<dyn MotionCompensator>(&c.table, c.at)?),
                "smoother" => smoother = Some(ctx.build::<dyn Smoother>(&c.table, c.at)?),
                "associator" => associator = Some(ctx.build::<dyn Associator>(&c.table, c.at)?),
                _ => {}
            }
        }
        let points = PointStages::build(
            ctx,
            cfg.locate.as_ref(),
            cfg.occlusion.as_ref(),
            cfg.segmenter.as_ref(),
        )?;
        let smoother = smoother.map(WarpSmoother::new);
        if let Some(s) = smoother.as_ref().filter(|s| s.delay() > 0 && !lookahead) {
            return Err(Error::Config {
                role: "motion.smoother".into(),
                kind: smoother_kind,
                source_name: ctx.source.clone(),
                message: format!(
                    "this smoother delays its output by {} frames (a centred filter); live \
                     frames cannot be looked ahead of: use a causal smoother (savgol `mode = \
                     \"causal\"`), or run over a recorded sequence",
                    s.delay()
                ),
            });
        }
        let missing = |role: &str| Error::component("pipeline", format!("no [{role}] was built"));
        Ok(Pipeline {
            detector: detector.ok_or_else(|| missing("detector"))?,
            motion: motion.unwrap_or_else(|| Box::new(rotrack_core::NoMotion)),
            smoother,
            associator: associator.ok_or_else(|| missing("associator"))?,
            tracker: Tracker::new(cfg.tracker.clone(), frame_rate),
            points,
            timings: StageTimings::default(),
            pending: VecDeque::new(),
            lookahead,
            motion_frames: 0,
            tracked: Vec::new(),
            masks: Vec::new(),
            last: (Warp::IDENTITY, FrameStats::default()),
        })
    }

    /// Whether any stage reads colour images.
    pub fn needs_color(&self) -> bool {
        self.detector.needs_color()
            || self.motion.needs_color()
            || self.points.as_ref().is_some_and(PointStages::needs_color)
    }

    /// How far past each frame's time its IMU samples should reach
    /// ([`MotionCompensator::imu_lookahead_s`]); the runners pass it to the frame source.
    pub fn imu_lookahead_s(&self) -> f64 {
        self.motion.imu_lookahead_s()
    }

    /// How many frames the pipeline looks ahead (the smoother's delay; 0 live).
    pub fn lookahead(&self) -> usize {
        match &self.smoother {
            Some(s) if self.lookahead => s.delay(),
            _ => 0,
        }
    }

    /// Processes one frame and returns the reported tracks: this frame's, or, while a delaying
    /// smoother is compensated (offline), those of the frames that became complete (the frame
    /// `lookahead()` back; none for the first frames).
    pub fn step(&mut self, frame: &Frame) -> Result<Vec<TrackOutput>> {
        self.step_inner(frame, None)
    }

    /// Like [`step`](Self::step), with this frame's detections from the caller instead of the
    /// config's detector (detector kind `external`, or any other to bypass it).
    pub fn step_with_detections(
        &mut self,
        frame: &Frame,
        detections: Vec<Detection>,
    ) -> Result<Vec<TrackOutput>> {
        self.step_inner(frame, Some(detections))
    }

    fn step_inner(
        &mut self,
        frame: &Frame,
        given: Option<Vec<Detection>>,
    ) -> Result<Vec<TrackOutput>> {
        self.tracked.clear();
        self.masks.clear();
        // 1. detect
        let t0 = Instant::now();
        let detections = match given {
            Some(d) => d,
            None => self.detector.detect(frame)?,
        };
        check_detections(frame, &detections)?;
        // 2. motion
        let t1 = Instant::now();
        let failures = self.motion.failures();
        let warp = self.motion.estimate(&MotionInput {
            frame,
            detections: &detections,
        })?;
        check_warp(frame, &warp)?;
        // 3. smooth (the first frame and fallbacks measured nothing and are passed through)
        let measured = self.motion_frames > 0 && self.motion.failures() == failures;
        self.motion_frames += 1;
        let warps = match self.smoother.as_mut() {
            Some(s) => s.push(&warp, frame, measured),
            None => vec![warp],
        };
        self.pending.push_back(Observed {
            frame: frame.clone(),
            detections,
            detect: t1 - t0,
            motion: t1.elapsed(),
        });
        let mut out = Vec::new();
        for w in warps {
            out.extend(self.track_next(w)?);
        }
        Ok(out)
    }

    /// At the end of a sequence: the tracks of the frames still waiting for a delayed smoothed
    /// warp (none without a delaying smoother).
    pub fn finish(&mut self) -> Result<Vec<TrackOutput>> {
        self.tracked.clear();
        self.masks.clear();
        let warps = self
            .smoother
            .as_mut()
            .map(WarpSmoother::flush)
            .unwrap_or_default();
        let mut out = Vec::new();
        for w in warps {
            out.extend(self.track_next(w)?);
        }
        Ok(out)
    }

    /// Stages 4-12 for the oldest waiting frame, with its final warp.
    fn track_next(&mut self, warp: Warp) -> Result<Vec<TrackOutput>> {
        let Some(Observed {
            frame,
            detections: dets,
            detect,
            motion,
        }) = self.pending.pop_front()
        else {
            return Err(Error::component(
                "pipeline",
                "internal: a smoothed warp came back for no waiting frame",
            ));
        };
        let t0 = Instant::now();
        // 4. predict
        self.tracker.predict();
        // 5. warp
        self.tracker.apply_warp(&warp);
        // 6. associate
        let views = self.tracker.views();
        let assignment = self.associator.associate(&views, &dets);
        let prediction_error_px = mean_first_stage_error(&views, &dets, &assignment);
        // 7. update
        let mut out = self.tracker.update(frame.index, &dets, &assignment);
        let t1 = Instant::now();
        // 8-12. depth probe, occlusion decision, segmentation request, segment, resolve
        let located = match self.points.as_mut() {
            Some(p) => {
                let located = p.locate(&frame, &mut out)?;
                self.masks.extend_from_slice(p.masks());
                located
            }
            None => points::PointsFrame::default(),
        };
        let t2 = Instant::now();
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let stats = FrameStats {
            frame: frame.index,
            detect_ms: ms(detect),
            motion_ms: ms(motion),
            track_ms: ms(t1 - t0),
            locate_ms: ms(t2 - t1),
            segmented: located.segmented > 0,
            masks_applied: located.applied,
            detections: dets.len(),
            prediction_error_px,
        };
        self.timings.frames += 1;
        self.timings.detect += detect;
        self.timings.motion += motion;
        self.timings.track += t1 - t0;
        self.timings.locate += t2 - t1;
        self.last = (warp, stats);
        self.tracked.push(self.last);
        Ok(out)
    }

    /// The warp used on the last tracked frame.
    pub fn last_warp(&self) -> Warp {
        self.last.0
    }

    /// What happened on the last tracked frame.
    pub fn last_stats(&self) -> FrameStats {
        self.last.1
    }

    /// The segmentation masks that came back during the last [`step`](Self::step) or
    /// [`finish`](Self::finish), cropped to their pixels, each naming its frame and track (with
    /// asynchronous segmentation, the frame of the request).
    pub fn masks(&self) -> &[TrackMask] {
        &self.masks
    }

    /// The warp and stats of each frame tracked by the last [`step`](Self::step) or
    /// [`finish`](Self::finish), in frame order.
    pub fn tracked_frames(&self) -> &[(Warp, FrameStats)] {
        &self.tracked
    }

    /// Stage timings so far.
    pub fn timings(&self) -> StageTimings {
        self.timings
    }

    /// Frames on which motion compensation fell back to the identity.
    pub fn motion_failures(&self) -> u64 {
        self.motion.failures()
    }

    /// The motion compensator's account of the run ([`MotionCompensator::summary`]).
    pub fn motion_summary(&self) -> Option<String> {
        self.motion.summary()
    }

    /// Totals of the 3D target point stages, when they are on.
    pub fn locate_stats(&self) -> Option<LocateStats> {
        self.points.as_ref().map(PointStages::totals)
    }

    /// Counts of the asynchronous segmentation, when the segmenter runs on its worker.
    pub fn segment_stats(&self) -> Option<SegmentStats> {
        self.points.as_ref().and_then(PointStages::segment_stats)
    }

    /// Whether asynchronous masks are applied a fixed number of frames after their request
    /// (`lag_frames`; reproducible).
    pub fn segment_lag_fixed(&self) -> bool {
        self.points.as_ref().is_some_and(PointStages::lag_fixed)
    }
}

fn mean_first_stage_error(
    views: &[rotrack_core::TrackView],
    dets: &[Detection],
    a: &rotrack_core::Assignment,
) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for m in a
        .matches
        .iter()
        .filter(|m| m.stage == rotrack_core::AssociationStage::First)
    {
        let (px, py) = views[m.track].bbox.center();
        let (dx, dy) = dets[m.detection].bbox.center();
        sum += ((px - dx).powi(2) + (py - dy).powi(2)).sqrt();
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

fn check_detections(frame: &Frame, dets: &[Detection]) -> Result<()> {
    for (i, d) in dets.iter().enumerate() {
        if !d.bbox.is_valid() || !d.score.is_finite() {
            return Err(Error::frame(
                frame.index,
                format!("detection {i} is invalid: {:?} score {}", d.bbox, d.score),
            ));
        }
    }
    Ok(())
}

fn check_warp(frame: &Frame, w: &Warp) -> Result<()> {
    let finite = match w {
        Warp::Affine(a) => a.is_finite(),
        Warp::Homography(h) => h.iter().flatten().all(|v| v.is_finite()),
    };
    if finite {
        Ok(())
    } else {
        Err(Error::frame(
            frame.index,
            format!("motion compensation returned a non-finite warp {w:?}"),
        ))
    }
}

/// Options of [`run_sequence`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Overrides the sequence's frame rate (the reference outputs use 30 for every sequence).
    pub frame_rate: Option<f64>,
    /// Keep the warp and the [`FrameStats`] of every frame in the output.
    pub keep_warps: bool,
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
    /// Per-frame statistics, when asked for (with `keep_warps`).
    pub frame_stats: Vec<FrameStats>,
    /// Totals of the 3D target point stage, when it is on.
    pub locate: Option<LocateStats>,
    /// Counts of the asynchronous segmentation, when the segmenter runs on its worker.
    pub segments: Option<SegmentStats>,
    /// Every segmentation mask of the run, cropped to its pixels (in the order they came back).
    pub masks: Vec<TrackMask>,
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
    let mut frame_stats = Vec::new();
    let mut masks = Vec::new();
    let mut frames = 0;
    let mut keep = |p: &Pipeline| {
        masks.extend_from_slice(p.masks());
        if opts.keep_warps {
            for (w, s) in p.tracked_frames() {
                warps.push(*w);
                frame_stats.push(*s);
            }
        }
    };
    let stopped = || stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed));
    while !stopped() {
        let Some(frame) = source.next_frame(want_color) else {
            break;
        };
        let frame = frame?;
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
        frame_stats,
        locate: pipeline.locate_stats(),
        segments: pipeline.segment_stats(),
        masks,
    })
}
