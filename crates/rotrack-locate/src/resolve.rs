//! The resolve stage of the `anchor` locator: a requested track's point from its mask, on the
//! request's frame (synchronous segmentation) or on a later one (asynchronous: the mask is carried
//! forward with the box, as a remembered mask is).

use rotrack_core::{LateMask, Mask, PointContext, PointSource, SegmentOutcome, TrackOutput};

use crate::locator::TargetLocator;
use crate::mask::{pick_mask_pixel, reacquire};
use crate::pixels::{anchor_of, clamp_pixel, clip_box, make_point};
use crate::size::{beyond, SizeRange};
use crate::state::{hidden_target_point, Mode};

impl TargetLocator {
    /// Picks the new point from a mask of this frame, or holds the target's depth when nothing on
    /// the mask agrees with it.
    pub(crate) fn resolve_one(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        reading_m: Option<f64>,
        mask: &Mask,
    ) {
        let (depth, noise, frame) = (ctx.depth, ctx.noise, ctx.frame.index);
        let (cfg, _, state) = self.parts(track.id, frame);
        let bbox = clip_box(&track.bbox, depth);
        // The longer the target has been hidden, the further its depth may have drifted.
        let hidden = frame.saturating_sub(state.reference_frame) as f64;
        let drift = (cfg.hidden_drift_m * hidden).min(cfg.max_drift_m);
        let (cx, cy) = anchor_of(&track.bbox, cfg);
        // `trust_mask`: the mask is the target's visible part; its own median depth, not the
        // target's last depth, says which of its pixels are on it.
        let reference = state.reference_m.filter(|_| !cfg.trust_mask);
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
        let size = SizeRange::of(cfg, &track.bbox, &ctx.intrinsics, depth.height);
        match pick.filter(|&(_, _, z)| !beyond(size, z)) {
            Some(p) => {
                self.parts(track.id, frame).2.mask = kept;
                self.take_pick(ctx, track, p);
            }
            None => self.fail_one(ctx, track, reading_m),
        }
    }

    /// Applies a mask computed on an earlier frame: the mask is remembered in the cells of the box
    /// it was computed for, moved with the box to this frame, and the deepest cell that reads the
    /// target's depth now becomes the point. A mask with no such cell counts as a failed
    /// segmentation; a failed or dropped request only ends the wait.
    pub(crate) fn resolve_late_one(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        late: &LateMask,
    ) {
        let (noise, frame) = (ctx.noise, ctx.frame.index);
        let (cfg, stats, state) = self.parts(track.id, frame);
        state.in_flight = None;
        let mask = match &late.outcome {
            SegmentOutcome::Mask(m) => m,
            SegmentOutcome::Failed(why) => {
                stats.segment_errors += 1;
                tracing::warn!(
                    frame,
                    track = track.id,
                    requested = late.frame,
                    "segmentation failed: {why}"
                );
                return self.fail_one(ctx, track, late.reading_m);
            }
            SegmentOutcome::Dropped => return,
        };
        let then = &late.depth;
        let hidden = frame.saturating_sub(state.reference_frame) as f64;
        let drift = (cfg.hidden_drift_m * hidden).min(cfg.max_drift_m);
        let box_then = clip_box(&late.bbox, then);
        let anchor_then = anchor_of(&late.bbox, cfg);
        let (pick_then, kept) = pick_mask_pixel(
            mask,
            then,
            &box_then,
            anchor_then,
            state.reference_m.filter(|_| !cfg.trust_mask),
            drift,
            late.frame,
            cfg,
            &noise,
        );
        let target_m = if cfg.trust_mask {
            pick_then.map(|p| p.2)
        } else {
            state.reference_m.or(pick_then.map(|p| p.2))
        };
        let pick = match (&kept, target_m) {
            (Some(kept), Some(target_m)) => reacquire(
                kept,
                ctx.depth,
                &track.bbox,
                anchor_of(&track.bbox, cfg),
                target_m,
                drift,
                cfg,
                &noise,
            ),
            _ => None,
        };
        let size = SizeRange::of(cfg, &track.bbox, &ctx.intrinsics, ctx.depth.height);
        match pick.filter(|&(_, _, z)| !beyond(size, z)) {
            Some(p) => {
                self.parts(track.id, frame).2.mask = kept;
                self.take_pick(ctx, track, p);
            }
            None => self.fail_one(ctx, track, late.reading_m),
        }
    }

    /// The mask pixel `(u, v)` at depth `z` becomes the track's point; its offset is kept.
    fn take_pick(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        (u, v, z): (f64, f64, f64),
    ) {
        let (depth, k, frame) = (ctx.depth, &ctx.intrinsics, ctx.frame.index);
        let (cfg, stats, state) = self.parts(track.id, frame);
        let anchor = clamp_pixel(anchor_of(&track.bbox, cfg), depth);
        state.keep_offset(&track.bbox, (u, v), cfg);
        let z = cfg.anchor_surface(z);
        state.confirm(frame, z);
        stats.new_mask += 1;
        let source = PointSource::NewMask;
        track.point = Some(make_point((u, v), anchor, Some(z), source, cfg, k, stats));
    }

    /// Nothing on the mask agrees with the target: it is hidden for now, or it moved. Holds its
    /// depth and retries later; after `max_failures` in a row the reading becomes the target's new
    /// depth.
    fn fail_one(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        reading_m: Option<f64>,
    ) {
        let (depth, k, frame) = (ctx.depth, &ctx.intrinsics, ctx.frame.index);
        let (cfg, stats, state) = self.parts(track.id, frame);
        let anchor = clamp_pixel(anchor_of(&track.bbox, cfg), depth);
        let reference = state.reference_m;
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
        let size = SizeRange::of(cfg, &track.bbox, k, depth.height);
        let centre_ruled_out = centre_m.is_some_and(|z| beyond(size, z));
        if (state.failures >= cfg.max_failures.max(1) && !centre_ruled_out) || reference.is_none() {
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
            let hidden = hidden_target_point(state, anchor, frame, size, cfg, k, stats);
            track.point =
                Some(hidden.unwrap_or_else(|| {
                    make_point(anchor, anchor, centre_m, at_centre, cfg, k, stats)
                }));
        }
    }
}
