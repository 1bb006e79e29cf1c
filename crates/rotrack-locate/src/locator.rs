//! The `anchor` locator: the paper's per-track tracking-point state machine, driven through the
//! three stages of [`PointLocator`] (probe, request, resolve).
//!
//! Each track's point is in one of two modes:
//! - **centre**: the box's anchor (its centre by default);
//! - **offset**: the anchor plus an offset found by segmentation (kept in box-relative units
//!   when `scale_offset`, so it stays on the same body part as the box grows or shrinks).
//!
//! **Probe.** Every frame the point's depth is read robustly (a window median; a wider window in a
//! hole); in offset mode the point returns to the centre once the centre reads the target's depth
//! again. The probe carries that reading and the target's depth (an exponential average of the
//! trusted readings) to the occlusion detector.
//!
//! **Request.** Without a trigger the reading is the target's. On a trigger:
//! - a reading *behind* the target at the centre (the occluder a track was first seen behind moved
//!   away, or the target walked off while hidden) is trusted once steady for `confirm_behind`
//!   frames, the target being held meanwhile;
//! - otherwise something is in front of the point (or it has no depth): the target's visible part
//!   is first looked for inside the mask of the track's last segmentation, moved with the box;
//!   failing that, when enough of the box still reads the target's depth (`min_visible`), the box
//!   (plus background points on the occluder) is requested from the segmenter;
//! - when nothing of the target is visible, or a retry is not due, the target is **held**: its last
//!   depth along the anchor's ray (source `held`).
//!
//! **Resolve.** The deepest mask pixel whose depth agrees with the target becomes the point and its
//! offset is kept; a mask with no such pixel holds the target and backs off the next retry.
//!
//! Every depth comparison uses the tolerance `agree_m + noise_sigmas · σ(z)` with the occlusion
//! detector's noise model σ(z) ([`PointContext::noise`]).

use std::collections::HashMap;

use rotrack_core::{
    BBox, DepthProbe, Error, IouConvention, LateMask, LocateStats, Mask, OcclusionVerdict,
    PointContext, PointLocator, PointSource, Prompt, Result, SegmentOutcome, SegmentRequest,
    TrackOutput,
};

use crate::config::{LocateConfig, Targets};
use crate::mask::body_depth;
use crate::pixels::{anchor_of, clamp_pixel, clip_box, make_point, offset_pixel};
use crate::size::{beyond, SizeRange};
use crate::state::{hidden_target_point, point_sigma, Mode, PointState};

/// How much better (in |ln(z / expected)|, about 5%) a reading must fit the box than the
/// target's depth for the size prior to side with it (5%: on the simulator's `occlusion` and
/// `crowd` scenarios 1.9% of records are over 0.5 m off, against 3.4% at 10% held for three
/// frames; BENCHMARKS.md).
const SIZE_MARGIN: f64 = 0.05;

/// Below this overlap with its box a frame or two before, a track's box has jumped to another
/// detection, and its point starts over ([`jumped`]).
const JUMP_IOU: f64 = 0.5;

/// The most frames between two boxes of a track for [`jumped`] to compare them.
const JUMP_GAP: u32 = 2;

/// Whether a track's box `now` has jumped from `before` (a few frames earlier at most) to another
/// detection: they overlap by less than [`JUMP_IOU`]. (A height change alone, 20% in a frame or
/// two, also flags some hand-overs, but starting those over cost more than it won on the
/// simulator.)
fn jumped(before: &BBox, now: &BBox) -> bool {
    before.iou(now, IouConvention::Continuous) < JUMP_IOU
}

/// One track's reading on this frame, kept from the probe stage to the request stage.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reading {
    /// The anchor pixel and its depth.
    pub(crate) centre: (f64, f64),
    pub(crate) centre_m: Option<f64>,
    /// The tracking pixel (the anchor, or the kept offset), its depth and where it came from.
    pub(crate) pixel: (f64, f64),
    pub(crate) depth_m: Option<f64>,
    /// How many readings `depth_m` is the median of.
    pub(crate) samples: usize,
    pub(crate) source: PointSource,
    /// The depths the track's box allows (the size prior), when it gives any.
    pub(crate) size: Option<SizeRange>,
    /// How many readings `centre_m` is the median of.
    pub(crate) centre_samples: usize,
    /// Not located (`[locate] targets` names other tracks).
    pub(crate) skip: bool,
    /// The box of another track whose nearer person the anchor reads ([`mark_covered`]): that
    /// person stands in front of this track's target.
    pub(crate) covered: Option<BBox>,
}

/// What the request stage decided for a triggered track that needs a mask.
pub(crate) struct Wanted {
    /// Pixels on the occluder or the background (not the target), for the prompt.
    pub(crate) background: Vec<(f64, f64)>,
    /// The tracking point's reading that triggered the segmentation.
    pub(crate) depth_m: Option<f64>,
}

/// Locates each track's 3D target point, frame after frame (locate kind `anchor`).
#[derive(Debug)]
pub struct TargetLocator {
    pub(crate) config: LocateConfig,
    pub(crate) states: HashMap<u64, PointState>,
    /// This frame's readings, one per track, from [`PointLocator::probe`].
    pub(crate) readings: Vec<Reading>,
    pub(crate) totals: LocateStats,
    /// With `targets = "largest"`: the chosen track.
    pub(crate) chosen: Option<u64>,
}

impl TargetLocator {
    /// A locator with a validated config.
    pub fn new(config: LocateConfig) -> Result<Self> {
        config.validate()?;
        Ok(TargetLocator {
            config,
            states: HashMap::new(),
            readings: Vec::new(),
            totals: LocateStats::default(),
            chosen: None,
        })
    }

    /// The config in use.
    pub fn config(&self) -> &LocateConfig {
        &self.config
    }

    /// Which of `tracks` get a point on this frame (`[locate] targets`).
    fn select(&mut self, tracks: &[TrackOutput]) -> Vec<bool> {
        match &self.config.targets {
            Targets::All => vec![true; tracks.len()],
            Targets::Ids(ids) => tracks.iter().map(|t| ids.contains(&t.id)).collect(),
            Targets::Largest => {
                let kept = self.chosen.filter(|id| tracks.iter().any(|t| t.id == *id));
                self.chosen = kept.or_else(|| {
                    tracks
                        .iter()
                        .max_by(|a, b| {
                            let area = |t: &TrackOutput| t.bbox.width() * t.bbox.height();
                            area(a).total_cmp(&area(b))
                        })
                        .map(|t| t.id)
                });
                tracks.iter().map(|t| Some(t.id) == self.chosen).collect()
            }
        }
    }

    /// The config, the running totals and `id`'s state (created on first sight at `frame`), to
    /// be borrowed together by the stages.
    pub(crate) fn parts(
        &mut self,
        id: u64,
        frame: u32,
    ) -> (&LocateConfig, &mut LocateStats, &mut PointState) {
        let state = self
            .states
            .entry(id)
            .or_insert_with(|| PointState::new(frame));
        (&self.config, &mut self.totals, state)
    }

    /// Reads one track's point: the anchor, or the kept offset unless the anchor reads the
    /// target's depth again.
    fn read(&mut self, ctx: &PointContext<'_>, track: &TrackOutput) -> Reading {
        let (cfg, depth, noise, frame) = (&self.config, ctx.depth, ctx.noise, ctx.frame.index);
        let state = self
            .states
            .entry(track.id)
            .or_insert_with(|| PointState::new(frame));
        let previous = state.last_box.filter(|_| {
            frame.saturating_sub(state.last_seen) <= JUMP_GAP && state.reference_m.is_some()
        });
        state.last_seen = frame;
        state.last_box = Some(track.bbox);
        if let Some(b) = previous.filter(|b| jumped(b, &track.bbox)) {
            // The box jumped within a frame or two: the tracker moved the track to another
            // detection (a person passing in front took it over). What the point remembered (its
            // depth, offset and mask) belongs to the box before.
            tracing::debug!(frame, track = track.id, before = ?b, now = ?track.bbox, "the box jumped; starting over");
            state.forget_depth();
            self.totals.size_resets += 1;
        }
        let size = SizeRange::of(cfg, &track.bbox, &ctx.intrinsics, depth.height);
        if let Some(t) = state.expected_m().filter(|&t| beyond(size, t)) {
            // The box is too large for a target that far: it holds a nearer target now (another
            // person took the track over), or the kept point slid onto the background.
            tracing::debug!(
                frame,
                track = track.id,
                depth = t,
                ?size,
                "the box rules out the target's depth; starting over"
            );
            state.forget_depth();
            self.totals.size_resets += 1;
        }
        // The robust reading; in a hole (a stereo dropout), a wider window's reading when it
        // agrees with the target's depth.
        let reference = state.reference_m;
        let counted = |(u, v): (f64, f64)| {
            let scale = depth.scale_m;
            let at = |r| {
                depth
                    .window_median_counted(u, v, r, cfg.min_valid)
                    .map(|(raw, n)| (raw as f64 * scale, n))
            };
            at(cfg.window_radius).or_else(|| {
                let t = reference?;
                (cfg.hole_radius > cfg.window_radius)
                    .then(|| at(cfg.hole_radius))
                    .flatten()
                    .filter(|(z, _)| (z - t).abs() <= cfg.tolerance_m(t, &noise))
            })
        };
        let centre = clamp_pixel(anchor_of(&track.bbox, cfg), depth);
        let (centre_m, centre_n) = counted(centre).unzip();
        let mut r = Reading {
            centre,
            centre_m,
            pixel: centre,
            depth_m: centre_m,
            samples: centre_n.unwrap_or(0),
            centre_samples: centre_n.unwrap_or(0),
            source: PointSource::Center,
            size,
            skip: false,
            covered: None,
        };
        if let Mode::Offset { dx, dy } = state.mode {
            let p = offset_pixel(&track.bbox, dx, dy, cfg, depth);
            // Back to the centre when the centre reads the target's depth again. (Not the kept
            // point's reading: when the occluder slides over the kept point too, both read the
            // occluder and would agree.)
            let agrees = matches!((centre_m, state.expected_m()), (Some(c), Some(t)) if (c - t).abs() <= cfg.tolerance_m(t, &noise));
            // The kept point is read only when the centre does not settle it.
            let (z, n) = if agrees {
                (None, None)
            } else {
                counted(p).unzip()
            };
            // A kept point whose reading the box rules out (nearer or farther than the target
            // can be) has left the target: back to the centre, which the trigger then judges.
            let off_target = z.is_some_and(|z| size.is_some_and(|sz| !sz.contains(z)));
            if agrees || off_target {
                state.mode = Mode::Center;
                self.totals.returned_to_centre += 1;
            } else {
                (r.pixel, r.depth_m, r.samples) = (p, z, n.unwrap_or(0));
                r.source = PointSource::KeptOffset;
                // The body's depth rather than that of the limb the kept pixel may be on, as the
                // anchor's surface.
                if let Some(z) = z {
                    let m = state.mask.as_ref();
                    let (zb, nl) = body_depth(cfg, m, depth, &track.bbox, z, &noise);
                    r.depth_m = Some(zb);
                    r.samples = nl.unwrap_or(r.samples);
                }
            }
        }
        r
    }

    /// The size prior arbitrates between the anchor's reading and the target's depth when they
    /// disagree: a reading that fits the box better (by [`SIZE_MARGIN`] in log depth) is the
    /// target: it came back out, or the trusted depth was another surface's (the background, or
    /// the person the track was on before the tracker moved its box). An occluder in front fits
    /// the box no better than the target does, a box that shrinks to a target's visible part
    /// favours depths farther than the occluder's, and a reading on another track's nearer person
    /// ([`Reading::covered`]) is not taken.
    fn arbitrate(
        &mut self,
        frame: u32,
        id: u64,
        r: &mut Reading,
        noise: &rotrack_core::DepthNoise,
    ) {
        let Some(state) = self.states.get_mut(&id) else {
            return;
        };
        let (cfg, Some(sz), Some(c), Some(t)) =
            (&self.config, r.size, r.centre_m, state.expected_m())
        else {
            return;
        };
        let misfit = |z: f64| (z / sz.expected_m).ln().abs();
        let disagree = (c - t).abs() > cfg.tolerance_m(t, noise);
        if r.covered.is_some() || !disagree || misfit(c) + SIZE_MARGIN >= misfit(t) {
            return;
        }
        tracing::debug!(frame, track = id, reading = c, target = t, size = ?r.size, "the reading fits the box better; it is the target");
        state.forget_depth();
        state.confirm(frame, c);
        self.totals.size_resets += 1;
        (r.pixel, r.depth_m, r.samples) = (r.centre, r.centre_m, r.centre_samples);
        r.source = PointSource::Center;
    }
}

/// How much taller (a nearer person) another track's box must be for its depth at this track's
/// anchor to count as that person's.
const COVER_RATIO: f64 = 1.1;

/// Marks the readings whose anchor lies in another track's box, agrees with that track's own
/// centre reading, and is that nearer person's ([`Reading::covered`]): the other box is clearly
/// taller, or both targets have a depth and the other's is nearer than this one's and closer to
/// the reading (two people a few decimetres apart in depth, within the trigger's threshold of
/// each other, where only the order of their depths tells whose surface the anchor reads).
/// `expected` holds each track's expected depth.
fn mark_covered(
    readings: &mut [Reading],
    tracks: &[TrackOutput],
    expected: &[Option<f64>],
    cfg: &LocateConfig,
    noise: &rotrack_core::DepthNoise,
) {
    for i in 0..readings.len() {
        let (Some(z), (u, v)) = (readings[i].centre_m, readings[i].centre) else {
            continue;
        };
        if readings[i].skip {
            continue;
        }
        let h = tracks[i].bbox.height();
        // A new track's depth is its reading.
        let nearer = |j: usize| match (expected[i], expected[j].or(readings[j].centre_m)) {
            (Some(ti), Some(tj)) => tj < ti && (z - tj).abs() < (z - ti).abs(),
            _ => false,
        };
        readings[i].covered = tracks
            .iter()
            .zip(readings.iter())
            .enumerate()
            .find(|&(j, (t, r))| {
                let b = &t.bbox;
                j != i
                    && (b.height() > COVER_RATIO * h || nearer(j))
                    && b.contains(u, v)
                    && r.centre_m
                        .is_some_and(|zj| (zj - z).abs() <= cfg.tolerance_m(z, noise))
            })
            .map(|(_, (t, _))| t.bbox);
    }
}

impl TargetLocator {
    /// Sets each reported point's `sigma_m` ([`point_sigma`]): after every stage that writes
    /// points, so the last writer's source decides.
    fn set_uncertainty(&self, ctx: &PointContext<'_>, tracks: &mut [TrackOutput]) {
        for t in tracks.iter_mut() {
            if let Some(p) = t.point.as_mut() {
                let since = self
                    .states
                    .get(&t.id)
                    .map(|s| ctx.frame.index.saturating_sub(s.reference_frame));
                p.sigma_m = point_sigma(p, since, &ctx.noise, &self.config);
            }
        }
    }
}

impl PointLocator for TargetLocator {
    fn probe(&mut self, ctx: &PointContext<'_>, tracks: &[TrackOutput]) -> Result<Vec<DepthProbe>> {
        self.readings.clear();
        self.totals.frames += 1;
        let mut probes = Vec::with_capacity(tracks.len());
        let selected = self.select(tracks);
        for (i, track) in tracks.iter().enumerate() {
            if !track.bbox.is_valid() {
                return Err(Error::frame(
                    ctx.frame.index,
                    format!("track {} has an invalid box {:?}", track.id, track.bbox),
                ));
            }
            if !selected[i] {
                let at = track.bbox.center();
                self.readings.push(Reading {
                    centre: at,
                    centre_m: None,
                    pixel: at,
                    depth_m: None,
                    samples: 0,
                    centre_samples: 0,
                    source: PointSource::NoDepth,
                    size: None,
                    skip: true,
                    covered: None,
                });
                continue;
            }
            self.totals.points += 1;
            let reading = self.read(ctx, track);
            self.readings.push(reading);
        }
        if self.config.target_height_m > 0.0 {
            let expected: Vec<Option<f64>> = tracks
                .iter()
                .map(|t| self.states.get(&t.id).and_then(|s| s.expected_m()))
                .collect();
            mark_covered(
                &mut self.readings,
                tracks,
                &expected,
                &self.config,
                &ctx.noise,
            );
            for (i, track) in tracks.iter().enumerate().filter(|(i, _)| selected[*i]) {
                let mut r = self.readings[i];
                self.arbitrate(ctx.frame.index, track.id, &mut r, &ctx.noise);
                self.readings[i] = r;
            }
        }
        for (track, reading) in tracks.iter().zip(&self.readings) {
            probes.push(DepthProbe {
                track_id: track.id,
                target_m: self.states.get(&track.id).and_then(|s| s.expected_m()),
                current_m: reading.depth_m,
                samples: reading.samples,
                skip: reading.skip,
            });
        }
        Ok(probes)
    }

    fn request(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        verdicts: &[OcclusionVerdict],
        can_segment: bool,
    ) -> Result<Vec<SegmentRequest>> {
        if verdicts.len() != tracks.len() || self.readings.len() != tracks.len() {
            return Err(Error::frame(
                ctx.frame.index,
                format!(
                    "locate: {} tracks, {} probes and {} verdicts; probe every track, then judge each probe",
                    tracks.len(),
                    self.readings.len(),
                    verdicts.len()
                ),
            ));
        }
        let mut requests = Vec::new();
        for (i, track) in tracks.iter_mut().enumerate() {
            let reading = self.readings[i];
            if reading.skip {
                track.point = None;
                continue;
            }
            if let Some(w) = self.decide(ctx, track, reading, verdicts[i], can_segment) {
                let mut prompt = Prompt {
                    bbox: Some(clip_box(&track.bbox, ctx.depth)),
                    ..Default::default()
                };
                if self.config.background_point {
                    prompt.background = w.background;
                }
                requests.push(SegmentRequest {
                    track: i,
                    prompt,
                    reading_m: w.depth_m,
                });
            }
        }
        self.set_uncertainty(ctx, tracks);
        let (now, keep) = (ctx.frame.index, self.config.forget_after);
        self.states
            .retain(|_, s| now.saturating_sub(s.last_seen) <= keep);
        Ok(requests)
    }

    fn resolve(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        requests: &[SegmentRequest],
        masks: &[Mask],
    ) -> Result<()> {
        let frame = ctx.frame.index;
        if masks.len() != requests.len() {
            return Err(Error::frame(
                frame,
                format!(
                    "segmenter returned {} masks for {} prompts",
                    masks.len(),
                    requests.len()
                ),
            ));
        }
        if requests.is_empty() {
            return Ok(());
        }
        self.totals.segmenter_calls += 1;
        self.totals.prompts += requests.len();
        for (req, mask) in requests.iter().zip(masks) {
            let (w, h) = (ctx.depth.width, ctx.depth.height);
            if mask.width != w || mask.height != h {
                return Err(Error::frame(
                    frame,
                    format!(
                        "segmenter mask is {}x{} but the frame is {w}x{h}",
                        mask.width, mask.height
                    ),
                ));
            }
            let n = tracks.len();
            let track = tracks.get_mut(req.track).ok_or_else(|| {
                Error::frame(
                    frame,
                    format!("segment request for track index {} of {n}", req.track),
                )
            })?;
            self.resolve_one(ctx, track, req.reading_m, mask);
        }
        self.set_uncertainty(ctx, tracks);
        Ok(())
    }

    fn defer(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        requests: &[SegmentRequest],
    ) -> Result<()> {
        let (frame, k) = (ctx.frame.index, &ctx.intrinsics);
        for req in requests {
            let (n, reading) = (tracks.len(), self.readings.get(req.track).copied());
            let (Some(track), Some(r)) = (tracks.get_mut(req.track), reading) else {
                return Err(Error::frame(
                    frame,
                    format!("deferred request for track index {} of {n}", req.track),
                ));
            };
            let (cfg, stats, state) = self.parts(track.id, frame);
            state.in_flight = Some(frame);
            // Until the mask comes back the target is taken to be hidden, as while a retry is due.
            let hidden = hidden_target_point(state, r.centre, frame, r.size, cfg, k, stats);
            track.point = Some(hidden.unwrap_or_else(|| {
                make_point(r.pixel, r.centre, r.depth_m, r.source, cfg, k, stats)
            }));
        }
        self.set_uncertainty(ctx, tracks);
        Ok(())
    }

    fn resolve_late(
        &mut self,
        ctx: &PointContext<'_>,
        tracks: &mut [TrackOutput],
        late: &[LateMask],
    ) -> Result<()> {
        let frame = ctx.frame.index;
        let mut calls: Vec<u32> = late
            .iter()
            .filter(|l| matches!(l.outcome, SegmentOutcome::Mask(_)))
            .map(|l| l.frame)
            .collect();
        calls.dedup();
        self.totals.segmenter_calls += calls.len();
        for l in late {
            if let SegmentOutcome::Mask(m) = &l.outcome {
                if (m.width, m.height) != (l.depth.width, l.depth.height) {
                    return Err(Error::frame(
                        frame,
                        format!(
                            "segmenter mask of frame {} is {}x{} but that frame is {}x{}",
                            l.frame, m.width, m.height, l.depth.width, l.depth.height
                        ),
                    ));
                }
                self.totals.prompts += 1;
            }
            match tracks.iter_mut().find(|t| t.id == l.track_id) {
                Some(track) => self.resolve_late_one(ctx, track, l),
                // The track is not reported on this frame: its mask is of no use any more.
                None => {
                    if let Some(s) = self.states.get_mut(&l.track_id) {
                        s.in_flight = None;
                    }
                }
            }
        }
        self.set_uncertainty(ctx, tracks);
        Ok(())
    }

    fn totals(&self) -> LocateStats {
        self.totals
    }
}
