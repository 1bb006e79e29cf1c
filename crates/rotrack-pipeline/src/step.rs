//! One frame through the pipeline: [`Pipeline::step`] runs the twelve stages in order, in one
//! function ([`Pipeline::advance`]); the live tracker and the batch runner share it.

use std::time::{Duration, Instant};

use rotrack_core::registry::BuildContext;
use rotrack_core::{
    Associator, Detection, Detector, Error, Frame, LocateStats, MotionCompensator, MotionInput,
    Result, Smoother, TrackMask, TrackOutput, Warp,
};
use rotrack_track::Tracker;

use crate::config::PipelineConfig;
use crate::points::{PointStages, PointsFrame};
use crate::segment_stage::SegmentStats;
use crate::smoothing::{Smoothing, WarpSmoother};
use crate::stats::{FrameStats, StageTimings};

/// A built pipeline for one sequence.
pub struct Pipeline {
    detector: Box<dyn Detector>,
    motion: Box<dyn MotionCompensator>,
    /// The smoothing stage, with the look-ahead queue of the frames waiting for their warp.
    smoothing: Smoothing<Observed>,
    associator: Box<dyn Associator>,
    tracker: Tracker,
    points: Option<PointStages>,
    timings: StageTimings,
    /// Frames motion-estimated so far (the first one measures nothing).
    motion_frames: u64,
    /// The frames tracked by the last [`Pipeline::step`] or [`Pipeline::finish`].
    tracked: Vec<(Warp, FrameStats)>,
    /// The compensator's own warps of those frames, before smoothing.
    tracked_raw: Vec<Warp>,
    /// The masks that came back during the last [`Pipeline::step`] or [`Pipeline::finish`].
    masks: Vec<TrackMask>,
    last: (Warp, FrameStats),
}

/// A frame after stages 1-2, waiting in the smoothing stage for its (smoothed) warp.
struct Observed {
    frame: Frame,
    detections: Vec<Detection>,
    detect: Duration,
    motion: Duration,
    /// The motion compensator's own warp, before smoothing.
    raw: Warp,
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
            smoothing: Smoothing::new(smoother, lookahead),
            associator: associator.ok_or_else(|| missing("associator"))?,
            tracker: Tracker::new(cfg.tracker.clone(), frame_rate),
            points,
            timings: StageTimings::default(),
            motion_frames: 0,
            tracked: Vec::new(),
            tracked_raw: Vec::new(),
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

    /// Whether the 3D target point stages are on (`[locate]`).
    pub fn locates(&self) -> bool {
        self.points.is_some()
    }

    /// How far past each frame's time its IMU samples should reach
    /// ([`MotionCompensator::imu_lookahead_s`]); the runners pass it to the frame source.
    pub fn imu_lookahead_s(&self) -> f64 {
        self.motion.imu_lookahead_s()
    }

    /// How many frames the pipeline looks ahead (the smoother's delay; 0 live).
    pub fn lookahead(&self) -> usize {
        self.smoothing.lookahead()
    }

    /// Processes one frame and returns the reported tracks: this frame's, or, while a delaying
    /// smoother is compensated (offline), those of the frames that became complete (the frame
    /// `lookahead()` back; none for the first frames).
    pub fn step(&mut self, frame: &Frame) -> Result<Vec<TrackOutput>> {
        self.advance(Some((frame, None)))
    }

    /// Like [`step`](Self::step), with this frame's detections from the caller instead of the
    /// config's detector (detector kind `external`, or any other to bypass it).
    pub fn step_with_detections(
        &mut self,
        frame: &Frame,
        detections: Vec<Detection>,
    ) -> Result<Vec<TrackOutput>> {
        self.advance(Some((frame, Some(detections))))
    }

    /// At the end of a sequence: the tracks of the frames still waiting for a delayed smoothed
    /// warp (none without a delaying smoother).
    pub fn finish(&mut self) -> Result<Vec<TrackOutput>> {
        self.advance(None)
    }

    /// The stages of a frame, in order: stages 1-3 for the `next` frame (or, at the end, the
    /// smoothing stage's flush), then stages 4-12 for each frame whose final warp the smoothing
    /// stage released (this one, or earlier ones behind a centred smoother's look-ahead).
    fn advance(
        &mut self,
        next: Option<(&Frame, Option<Vec<Detection>>)>,
    ) -> Result<Vec<TrackOutput>> {
        self.tracked.clear();
        self.tracked_raw.clear();
        self.masks.clear();
        let released = match next {
            Some((frame, given)) => {
                let t0 = Instant::now();
                // 1. detect
                let detections = detect(self.detector.as_mut(), frame, given)?;
                let t1 = Instant::now();
                // 2. motion
                let (warp, measured) = self.estimate_motion(frame, &detections)?;
                // 3. smooth (the look-ahead queue may hold the frame back)
                let observed = || Observed {
                    frame: frame.clone(),
                    detections,
                    detect: t1 - t0,
                    motion: t1.elapsed(),
                    raw: warp,
                };
                self.smoothing.push(&warp, frame, measured, observed)?
            }
            None => self.smoothing.flush()?,
        };
        let mut out = Vec::new();
        for (obs, warp) in released {
            let Observed {
                frame,
                detections: dets,
                detect,
                motion,
                raw,
            } = obs;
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
            let mut tracks = self.tracker.update(frame.index, &dets, &assignment);
            let t1 = Instant::now();
            let mut located = PointsFrame::default();
            if let Some(p) = self.points.as_mut() {
                let ctx = p.context(&frame)?;
                // 8. depth probe
                let probes = p.probe(&ctx, &tracks)?;
                // 9. occlusion decision
                let verdicts = p.judge(&probes);
                // 10. segmentation request
                let requests = p.request(&ctx, &mut tracks, &verdicts)?;
                // 11. segment
                let segmented = p.segment(&frame, &tracks, requests)?;
                // 12. resolve
                located = p.resolve(&ctx, &mut tracks, segmented)?;
                self.masks.extend_from_slice(p.masks());
            }
            let t2 = Instant::now();
            self.record(FrameTimes {
                frame: frame.index,
                warp,
                raw,
                detect,
                motion,
                track: t1 - t0,
                locate: t2 - t1,
                located,
                detections: dets.len(),
                prediction_error_px,
            });
            out.extend(tracks);
        }
        Ok(out)
    }

    /// Stage 2: the motion compensator's warp for `frame`, checked, and whether it measured
    /// anything (not on the first frame, nor on a fallback to the identity).
    fn estimate_motion(&mut self, frame: &Frame, detections: &[Detection]) -> Result<(Warp, bool)> {
        let failures = self.motion.failures();
        let warp = self.motion.estimate(&MotionInput { frame, detections })?;
        check_warp(frame, &warp)?;
        let measured = self.motion_frames > 0 && self.motion.failures() == failures;
        self.motion_frames += 1;
        Ok((warp, measured))
    }

    /// Books a tracked frame's warp, stats and timings.
    fn record(&mut self, t: FrameTimes) {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let stats = FrameStats {
            frame: t.frame,
            detect_ms: ms(t.detect),
            motion_ms: ms(t.motion),
            track_ms: ms(t.track),
            locate_ms: ms(t.locate),
            segmented: t.located.segmented > 0,
            masks_applied: t.located.applied,
            detections: t.detections,
            prediction_error_px: t.prediction_error_px,
        };
        self.timings.frames += 1;
        self.timings.detect += t.detect;
        self.timings.motion += t.motion;
        self.timings.track += t.track;
        self.timings.locate += t.locate;
        self.last = (t.warp, stats);
        self.tracked.push(self.last);
        self.tracked_raw.push(t.raw);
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

    /// The motion compensator's own warp (before the smoothing stage) of each frame of
    /// [`tracked_frames`](Self::tracked_frames), in the same order.
    pub fn tracked_raw_warps(&self) -> &[Warp] {
        &self.tracked_raw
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

/// What [`Pipeline::record`] books for one tracked frame.
struct FrameTimes {
    frame: u32,
    warp: Warp,
    raw: Warp,
    detect: Duration,
    motion: Duration,
    track: Duration,
    locate: Duration,
    located: PointsFrame,
    detections: usize,
    prediction_error_px: Option<f64>,
}

/// Stage 1: the caller's detections, or the detector's; checked.
fn detect(
    detector: &mut dyn Detector,
    frame: &Frame,
    given: Option<Vec<Detection>>,
) -> Result<Vec<Detection>> {
    let detections = match given {
        Some(d) => d,
        None => detector.detect(frame)?,
    };
    check_detections(frame, &detections)?;
    Ok(detections)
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
