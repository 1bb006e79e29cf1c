//! The 3D target-point stages of a frame (stages 8-12 of [`crate::step::Pipeline::step`]): depth
//! probe, occlusion decision, segmentation request, segmentation, point resolution (`[locate]`,
//! `[occlusion]`, `[segmenter]`). The segmenter runs behind one stage interface
//! ([`crate::segment_stage::SegmentStage`]): inside the step (`run = "sync"`, the default) or on
//! its own worker thread (`run = "async"`; [`crate::segment_worker`]).

use rotrack_core::registry::BuildContext;
use rotrack_core::{
    DepthNoise, DepthProbe, Error, Frame, LocateStats, OcclusionDetector, OcclusionVerdict,
    PointContext, PointLocator, Result, SegmentOutcome, SegmentRequest, Segmenter, TrackMask,
    TrackOutput,
};

use crate::segment_stage::{InStep, SegmentStage, SegmentStats, Segmented};
use crate::segment_worker::{Schedule, SegmentWorker};

/// The locate kind used when `[locate]` names none (or is absent while `[occlusion]` is there).
pub const DEFAULT_LOCATE_KIND: &str = "anchor";

/// What the target-point stages did on one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointsFrame {
    /// Tracks sent to the segmenter (0: it did not run, or was not asked).
    pub segmented: usize,
    /// Masks of earlier frames applied on this one (asynchronous segmentation).
    pub applied: usize,
}

/// The target-point stages: the locator, the occlusion detector that triggers segmentation, and
/// the segmenter.
pub struct PointStages {
    locator: Box<dyn PointLocator>,
    occlusion: Option<Box<dyn OcclusionDetector>>,
    segmenter: Option<Box<dyn SegmentStage>>,
    needs_color: bool,
    /// The masks that came back on the last [`PointStages::locate`], cropped.
    masks: Vec<TrackMask>,
}

impl std::fmt::Debug for PointStages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PointStages")
            .field("occlusion", &self.occlusion.is_some())
            .field("segmenter", &self.segmenter.is_some())
            .finish()
    }
}

/// A `[segmenter]` table without the pipeline's schedule keys (`run`, `queue`, `lag_frames`), and
/// the schedule they set.
pub fn split_schedule(table: &toml::Table, source: &str) -> Result<(toml::Table, Schedule)> {
    let mut t = table.clone();
    let schedule = Schedule::take_from(&mut t, source)?;
    Ok((t, schedule))
}

/// The `[locate]` table with its kind: [`DEFAULT_LOCATE_KIND`] when it names none.
pub fn locate_table(locate: Option<&toml::Table>) -> toml::Table {
    let mut t = locate.cloned().unwrap_or_default();
    t.entry("kind")
        .or_insert_with(|| toml::Value::String(DEFAULT_LOCATE_KIND.into()));
    t
}

impl PointStages {
    /// The stages from their tables; `None` when there is no `[locate]` and no `[occlusion]` (3D
    /// points are off). `[occlusion]` without `[segmenter]` counts triggers but keeps the anchor
    /// (the baseline without occlusion handling); `[segmenter]` without `[occlusion]` is an error,
    /// since nothing would ever run it.
    pub fn build(
        ctx: &BuildContext,
        locate: Option<&toml::Table>,
        occlusion: Option<&toml::Table>,
        segmenter: Option<&toml::Table>,
    ) -> Result<Option<Self>> {
        let untriggered = || Error::Config {
            role: "segmenter".into(),
            kind: String::new(),
            source_name: ctx.source.clone(),
            message: "a [segmenter] needs an [occlusion] table to trigger it".into(),
        };
        if occlusion.is_none() && segmenter.is_some() {
            return Err(untriggered());
        }
        if locate.is_none() && occlusion.is_none() {
            return Ok(None);
        }
        let locator = ctx.build::<dyn PointLocator>(&locate_table(locate), "locate")?;
        let occlusion = ctx.build_optional::<dyn OcclusionDetector>(occlusion, "occlusion")?;
        let (segmenter, schedule) = match segmenter {
            Some(t) => {
                let (t, schedule) = split_schedule(t, &ctx.source)?;
                (
                    ctx.build_optional::<dyn Segmenter>(Some(&t), "segmenter")?,
                    schedule,
                )
            }
            None => (None, Schedule::Sync),
        };
        Self::with_schedule(locator, occlusion, segmenter, schedule).map(Some)
    }

    /// The stages from built components, the segmenter running inside the step.
    pub fn new(
        locator: Box<dyn PointLocator>,
        occlusion: Option<Box<dyn OcclusionDetector>>,
        segmenter: Option<Box<dyn Segmenter>>,
    ) -> Result<Self> {
        Self::with_schedule(locator, occlusion, segmenter, Schedule::Sync)
    }

    /// The stages from built components, the segmenter run as `schedule` says (a worker thread is
    /// started for [`Schedule::Async`]).
    pub fn with_schedule(
        locator: Box<dyn PointLocator>,
        occlusion: Option<Box<dyn OcclusionDetector>>,
        segmenter: Option<Box<dyn Segmenter>>,
        schedule: Schedule,
    ) -> Result<Self> {
        if occlusion.is_none() && segmenter.is_some() {
            return Err(Error::component(
                "segmenter",
                "a segmenter needs an occlusion detector to trigger it",
            ));
        }
        let needs_color = segmenter.as_ref().is_some_and(|s| s.needs_color());
        let segmenter: Option<Box<dyn SegmentStage>> = match (segmenter, schedule) {
            (None, _) => None,
            (Some(s), Schedule::Sync) => Some(Box::new(InStep(s))),
            (Some(s), Schedule::Async { queue, lag_frames }) => {
                Some(Box::new(SegmentWorker::start(s, queue, lag_frames)?))
            }
        };
        Ok(PointStages {
            locator,
            occlusion,
            segmenter,
            needs_color,
            masks: Vec::new(),
        })
    }

    /// Whether the segmenter reads colour images.
    pub fn needs_color(&self) -> bool {
        self.needs_color
    }

    /// Whether asynchronous results are applied a fixed number of frames after their request.
    pub fn lag_fixed(&self) -> bool {
        self.segmenter.as_ref().is_some_and(|s| s.lag_fixed())
    }

    /// Counts of the asynchronous segmentation (`None` when the segmenter runs in the step or
    /// there is none).
    pub fn segment_stats(&self) -> Option<SegmentStats> {
        self.segmenter.as_ref().and_then(|s| s.stats())
    }

    /// The depth-noise model every depth comparison uses: the occlusion detector's, or the D435's
    /// without one.
    pub fn noise(&self) -> DepthNoise {
        self.occlusion
            .as_ref()
            .map(|o| o.noise())
            .unwrap_or_default()
    }

    /// Fills `point` of every track on `frame` (which needs a depth image and intrinsics): the
    /// stage calls of [`Pipeline::step`](crate::step::Pipeline::step)'s stages 8-12, for callers
    /// that have the tracks without a pipeline.
    pub fn locate(&mut self, frame: &Frame, tracks: &mut [TrackOutput]) -> Result<PointsFrame> {
        let ctx = self.context(frame)?;
        let probes = self.probe(&ctx, tracks)?;
        let verdicts = self.judge(&probes);
        let requests = self.request(&ctx, tracks, &verdicts)?;
        let segmented = self.segment(frame, tracks, requests)?;
        self.resolve(&ctx, tracks, segmented)
    }

    /// What the stages of `frame` read: its depth image and intrinsics (an error naming the frame
    /// without them), and the depth-noise model.
    pub fn context<'a>(&self, frame: &'a Frame) -> Result<PointContext<'a>> {
        PointContext::of(frame, self.noise())
    }

    /// Stage 8, depth probe: the depth at each track's tracking point.
    pub fn probe(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &[TrackOutput],
    ) -> Result<Vec<DepthProbe>> {
        self.masks.clear();
        self.locator.probe(ctx, tracks)
    }

    /// Stage 9, occlusion decision: the trigger, per probe (never triggered without `[occlusion]`).
    pub fn judge(&mut self, probes: &[DepthProbe]) -> Vec<OcclusionVerdict> {
        match self.occlusion.as_mut() {
            Some(o) => probes
                .iter()
                .map(|p| {
                    if p.skip {
                        OcclusionVerdict::Clear
                    } else {
                        o.check(p)
                    }
                })
                .collect(),
            None => vec![OcclusionVerdict::Clear; probes.len()],
        }
    }

    /// Stage 10, segmentation request: the points that need no mask are set; the others are
    /// requested (only when there is a segmenter).
    pub fn request(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        verdicts: &[OcclusionVerdict],
    ) -> Result<Vec<SegmentRequest>> {
        let can_segment = self.segmenter.is_some();
        self.locator.request(ctx, tracks, verdicts, can_segment)
    }

    /// Stage 11, segment: the requests to the segmenter, in the step or on its worker.
    pub fn segment(
        &mut self,
        frame: &Frame,
        tracks: &[TrackOutput],
        requests: Vec<SegmentRequest>,
    ) -> Result<Segmented> {
        match self.segmenter.as_mut() {
            Some(s) => s.segment(frame, tracks, requests),
            None => Ok(Segmented::Nothing),
        }
    }

    /// Stage 12, resolve: the requested tracks' points from this frame's masks; or, with the
    /// worker, the points of earlier frames' requests whose masks came back, and this frame's
    /// requested tracks held (or in the box's depth layer) until theirs do.
    pub fn resolve(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        segmented: Segmented,
    ) -> Result<PointsFrame> {
        self.masks = segmented.cropped(ctx.frame.index, tracks);
        match segmented {
            Segmented::Nothing => Ok(PointsFrame::default()),
            Segmented::Now { requests, masks } => {
                self.locator.resolve(ctx, tracks, &requests, &masks)?;
                Ok(PointsFrame {
                    segmented: requests.len(),
                    applied: 0,
                })
            }
            Segmented::Later { late, sent } => {
                self.locator.resolve_late(ctx, tracks, &late)?;
                self.locator.defer(ctx, tracks, &sent)?;
                Ok(PointsFrame {
                    segmented: sent.len(),
                    applied: late
                        .iter()
                        .filter(|l| l.outcome != SegmentOutcome::Dropped)
                        .count(),
                })
            }
        }
    }

    /// The masks that came back on the last [`locate`](Self::locate), cropped to their pixels:
    /// this frame's (in the step), or earlier frames' (from the worker; each names its frame).
    pub fn masks(&self) -> &[TrackMask] {
        &self.masks
    }

    /// Stats summed over every frame so far.
    pub fn totals(&self) -> LocateStats {
        self.locator.totals()
    }
}
