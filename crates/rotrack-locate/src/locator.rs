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
    DepthProbe, Error, LocateStats, Mask, OcclusionVerdict, PointContext, PointLocator,
    PointSource, Prompt, Result, SegmentRequest, TrackOutput,
};

use crate::config::LocateConfig;
use crate::mask::{depth_fraction, pick_mask_pixel, reacquire};
use crate::pixels::{anchor_of, clamp_pixel, clip_box, held_point, make_point, offset_pixel};
use crate::state::{Mode, PointState};

/// One track's reading on this frame, kept from the probe stage to the request stage.
#[derive(Debug, Clone, Copy)]
struct Reading {
    /// The anchor pixel and its depth.
    centre: (f64, f64),
    centre_m: Option<f64>,
    /// The tracking pixel (the anchor, or the kept offset), its depth and where it came from.
    pixel: (f64, f64),
    depth_m: Option<f64>,
    source: PointSource,
}

/// What the request stage decided for a triggered track that needs a mask.
struct Wanted {
    /// Pixels on the occluder or the background (not the target), for the prompt.
    background: Vec<(f64, f64)>,
    /// The tracking point's reading that triggered the segmentation.
    depth_m: Option<f64>,
}

/// Locates each track's 3D target point, frame after frame (locate kind `anchor`).
#[derive(Debug)]
pub struct TargetLocator {
    config: LocateConfig,
    states: HashMap<u64, PointState>,
    /// This frame's readings, one per track, from [`PointLocator::probe`].
    readings: Vec<Reading>,
    totals: LocateStats,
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
        })
    }

    /// The config in use.
    pub fn config(&self) -> &LocateConfig {
        &self.config
    }

    /// Reads one track's point: the anchor, or the kept offset unless the anchor reads the
    /// target's depth again.
    fn read(&mut self, ctx: &PointContext<'_>, track: &TrackOutput) -> (Reading, Option<f64>) {
        let (cfg, depth, noise, frame) = (&self.config, ctx.depth, ctx.noise, ctx.frame.index);
        let state = self
            .states
            .entry(track.id)
            .or_insert_with(|| PointState::new(frame));
        state.last_seen = frame;
        // The robust reading; in a hole (a stereo dropout), a wider window's reading when it
        // agrees with the target's depth.
        let reference = state.reference_m;
        let sample = |(u, v): (f64, f64)| {
            depth
                .window_median_m(u, v, cfg.window_radius, cfg.min_valid)
                .or_else(|| {
                    let t = reference?;
                    (cfg.hole_radius > cfg.window_radius)
                        .then(|| depth.window_median_m(u, v, cfg.hole_radius, cfg.min_valid))
                        .flatten()
                        .filter(|z| (z - t).abs() <= cfg.tolerance_m(t, &noise))
                })
        };
        let centre = clamp_pixel(anchor_of(&track.bbox, cfg), depth);
        let centre_m = sample(centre);
        let mut r = Reading {
            centre,
            centre_m,
            pixel: centre,
            depth_m: centre_m,
            source: PointSource::Center,
        };
        if let Mode::Offset { dx, dy } = state.mode {
            let p = offset_pixel(&track.bbox, dx, dy, cfg, depth);
            // Back to the centre when the centre reads the target's depth again. (Not the kept
            // point's reading: when the occluder slides over the kept point too, both read the
            // occluder and would agree.)
            let agrees = matches!((centre_m, state.reference_m), (Some(c), Some(t)) if (c - t).abs() <= cfg.tolerance_m(t, &noise));
            if agrees {
                state.mode = Mode::Center;
                self.totals.returned_to_centre += 1;
            } else {
                (r.pixel, r.depth_m, r.source) = (p, sample(p), PointSource::KeptOffset);
            }
        }
        (r, state.reference_m)
    }

    /// One track's point from its reading and verdict, or what to segment for it.
    fn decide(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        r: Reading,
        verdict: OcclusionVerdict,
        can_segment: bool,
    ) -> Option<Wanted> {
        let (cfg, depth, noise, k) = (&self.config, ctx.depth, ctx.noise, &ctx.intrinsics);
        let frame = ctx.frame.index;
        let stats = &mut self.totals;
        let state = self
            .states
            .entry(track.id)
            .or_insert_with(|| PointState::new(frame));
        let Reading {
            centre,
            centre_m,
            pixel,
            depth_m,
            source,
        } = r;
        let Some(target_m) = state.reference_m.filter(|_| verdict.is_triggered()) else {
            // No trigger (or a new track): the reading is the target's. The target's depth
            // follows it through an exponential average, so that the noise of one reading
            // moves it less.
            if let Some(z) = depth_m {
                let a = cfg.reference_smoothing;
                let z = match state.reference_m {
                    Some(r) if source != PointSource::NewMask && a < 1.0 => a * z + (1.0 - a) * r,
                    _ => z,
                };
                state.confirm(frame, z);
            }
            track.point = Some(make_point(pixel, centre, depth_m, source, cfg, k, stats));
            return None;
        };
        stats.triggers += 1;
        tracing::debug!(frame, track = track.id, ?verdict, ?source, previous = ?state.reference_m, current = ?depth_m, "occlusion trigger");
        if !can_segment {
            // The baseline without handling: the reading is reported and followed.
            if let Some(z) = depth_m {
                state.confirm(frame, z);
            }
            track.point = Some(make_point(pixel, centre, depth_m, source, cfg, k, stats));
            return None;
        }

        let tol = cfg.tolerance_m(target_m, &noise);
        // The point of a target taken to be hidden: held at its depth, or the raw reading.
        let hidden_point = move |stats: &mut LocateStats| {
            if cfg.hold {
                held_point(centre, target_m, k, stats)
            } else {
                make_point(pixel, centre, depth_m, source, cfg, k, stats)
            }
        };
        // Hidden for longer than `max_hold` while still tracked: the target has most likely moved
        // to where the reading is (walked up to the camera behind the "occluder", or the held
        // depth was wrong), so the reading becomes the target's depth.
        if let Some(d) =
            depth_m.filter(|_| frame.saturating_sub(state.reference_frame) > cfg.max_hold)
        {
            tracing::debug!(
                frame,
                track = track.id,
                depth = d,
                "held too long; taking the reading"
            );
            state.confirm(frame, d);
            state.mode = Mode::Center;
            track.point = Some(make_point(pixel, centre, depth_m, source, cfg, k, stats));
            return None;
        }
        // A reading behind the target's depth at the centre: the occluder the track was first seen
        // behind has moved away, or the target walked away while hidden, or the point slipped onto
        // the background. Trusted once it has been steady for `confirm_behind` frames; no
        // segmentation, since a prompt cannot tell the three apart.
        if let (PointSource::Center, Some(d)) = (source, depth_m) {
            if d > target_m + tol {
                if state.behind > 0
                    && (d - state.behind_m).abs() <= cfg.tolerance_m(state.behind_m, &noise)
                {
                    state.behind += 1;
                } else {
                    (state.behind, state.behind_m) = (1, d);
                }
                if state.behind >= cfg.confirm_behind.max(1) {
                    tracing::debug!(
                        frame,
                        track = track.id,
                        depth = d,
                        "reading behind the target confirmed"
                    );
                    state.confirm(frame, d);
                    track.point = Some(make_point(pixel, centre, depth_m, source, cfg, k, stats));
                } else {
                    track.point = Some(hidden_point(stats));
                }
                return None;
            }
        }
        state.behind = 0;

        // Something in front of the point, no depth there, or the kept point lost the target.
        // A mask from a recent segmentation, moved with the box, may still show part of the
        // target: the point moves there without segmenting again.
        let hidden = frame.saturating_sub(state.reference_frame) as f64;
        let drift = (cfg.hidden_drift_m * hidden).min(cfg.max_drift_m);
        let anchor = anchor_of(&track.bbox, cfg);
        let found = state
            .mask
            .as_ref()
            .filter(|m| frame.saturating_sub(m.frame) <= cfg.reuse_mask_for)
            .and_then(|m| reacquire(m, depth, &track.bbox, anchor, target_m, drift, cfg, &noise));
        if let Some((u, v, z)) = found {
            state.keep_offset(&track.bbox, (u, v), cfg);
            state.confirm(frame, z);
            stats.reacquired += 1;
            let source = PointSource::KeptOffset;
            track.point = Some(make_point((u, v), centre, Some(z), source, cfg, k, stats));
            return None;
        }
        // A mask can only help when some of the box still reads the target's depth; when too
        // little does, the target is hidden and the segmenter is not run.
        let b = clip_box(&track.bbox, depth);
        let visible = depth_fraction(depth, &b, target_m, drift, cfg, &noise);
        if visible < cfg.min_visible {
            stats.hidden += 1;
            tracing::debug!(
                frame,
                track = track.id,
                visible,
                "too little of the box at the target's depth; held"
            );
            track.point = Some(hidden_point(stats));
            return None;
        }
        let moved = match (state.failed_reading_m, depth_m) {
            // Only a reading behind the failed one says the occluder moved off the point; a nearer
            // one is another occluder in front.
            (Some(f), Some(d)) => d - f > cfg.tolerance_m(f, &noise),
            // A hole where the occluder was says nothing about the target.
            (Some(_), None) | (None, None) => false,
            (None, Some(_)) => true,
        };
        let rested = state
            .segmented_at
            .is_none_or(|at| frame >= at.saturating_add(cfg.min_interval));
        if rested && (frame >= state.retry_at || moved) {
            state.segmented_at = Some(frame);
            tracing::debug!(
                frame,
                track = track.id,
                ?source,
                ?depth_m,
                target_m,
                moved,
                failures = state.failures,
                "segment"
            );
            let mut background = Vec::new();
            if depth_m.is_some() {
                background.push(pixel);
            }
            if source == PointSource::KeptOffset && centre_m.is_some_and(|c| c < target_m - tol) {
                background.push(centre);
            }
            return Some(Wanted {
                background,
                depth_m,
            });
        }
        // Waiting to retry a failed segmentation: the target is hidden.
        track.point = Some(hidden_point(stats));
        None
    }

    /// Picks the new point from a mask, or holds the target's depth when nothing on the mask
    /// agrees with it.
    fn resolve_one(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        reading_m: Option<f64>,
        mask: &Mask,
    ) {
        let (cfg, depth, noise, k) = (&self.config, ctx.depth, ctx.noise, &ctx.intrinsics);
        let frame = ctx.frame.index;
        let stats = &mut self.totals;
        let state = self
            .states
            .entry(track.id)
            .or_insert_with(|| PointState::new(frame));
        let bbox = clip_box(&track.bbox, depth);
        // The longer the target has been hidden, the further its depth may have drifted.
        let hidden = frame.saturating_sub(state.reference_frame) as f64;
        let drift = (cfg.hidden_drift_m * hidden).min(cfg.max_drift_m);
        let (cx, cy) = anchor_of(&track.bbox, cfg);
        let anchor = clamp_pixel((cx, cy), depth);
        let reference = state.reference_m;
        let (pick, kept) = pick_mask_pixel(
            mask,
            depth,
            &bbox,
            (cx, cy),
            reference,
            drift,
            frame,
            cfg,
            &noise,
        );
        if let Some((u, v, z)) = pick {
            state.keep_offset(&track.bbox, (u, v), cfg);
            state.mask = kept;
            state.confirm(frame, z);
            stats.new_mask += 1;
            let source = PointSource::NewMask;
            track.point = Some(make_point((u, v), anchor, Some(z), source, cfg, k, stats));
            return;
        }
        // Nothing on the mask agrees with the target: it is hidden for now, or it moved. Hold its
        // depth and retry later; after `max_failures` in a row take the reading as the target's
        // new depth.
        stats.segment_failures += 1;
        state.failures += 1;
        state.mode = Mode::Center;
        tracing::debug!(
            frame,
            track = track.id,
            ?reference,
            failures = state.failures,
            "no mask pixel agrees with the target"
        );
        let centre_m = depth.window_median_m(anchor.0, anchor.1, cfg.window_radius, cfg.min_valid);
        let at_centre = PointSource::Center;
        if state.failures >= cfg.max_failures.max(1) || reference.is_none() {
            tracing::debug!(
                frame,
                track = track.id,
                failures = state.failures,
                "segmentation keeps failing; taking the centre's depth"
            );
            if let Some(z) = centre_m {
                state.confirm(frame, z);
            }
            track.point = Some(make_point(
                anchor, anchor, centre_m, at_centre, cfg, k, stats,
            ));
        } else {
            // Back off: a target hidden this long is likely to stay hidden a while.
            let wait = cfg
                .retry_after
                .saturating_mul(1 << (state.failures - 1).min(4));
            state.retry_at = frame.saturating_add(wait);
            state.failed_reading_m = reading_m;
            track.point = Some(match (cfg.hold, reference) {
                (true, Some(z)) => held_point(anchor, z, k, stats),
                _ => make_point(anchor, anchor, centre_m, at_centre, cfg, k, stats),
            });
        }
    }
}

impl PointLocator for TargetLocator {
    fn probe(&mut self, ctx: &PointContext<'_>, tracks: &[TrackOutput]) -> Result<Vec<DepthProbe>> {
        self.readings.clear();
        self.totals.frames += 1;
        let mut probes = Vec::with_capacity(tracks.len());
        for track in tracks {
            if !track.bbox.is_valid() {
                return Err(Error::frame(
                    ctx.frame.index,
                    format!("track {} has an invalid box {:?}", track.id, track.bbox),
                ));
            }
            self.totals.points += 1;
            let (reading, target_m) = self.read(ctx, track);
            probes.push(DepthProbe {
                track_id: track.id,
                target_m,
                current_m: reading.depth_m,
            });
            self.readings.push(reading);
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
        Ok(())
    }

    fn totals(&self) -> LocateStats {
        self.totals
    }
}
