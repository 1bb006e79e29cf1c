//! The resolve stage of the `anchor` locator: a requested track's point from its mask.

use rotrack_core::{Mask, PointContext, PointSource, TrackOutput};

use crate::locator::TargetLocator;
use crate::mask::pick_mask_pixel;
use crate::pixels::{anchor_of, clamp_pixel, clip_box, held_point, make_point};
use crate::state::Mode;

impl TargetLocator {
    /// Picks the new point from a mask, or holds the target's depth when nothing on the mask
    /// agrees with it.
    pub(crate) fn resolve_one(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        reading_m: Option<f64>,
        mask: &Mask,
    ) {
        let (depth, noise, k, frame) = (ctx.depth, ctx.noise, &ctx.intrinsics, ctx.frame.index);
        let (cfg, stats, state) = self.parts(track.id, frame);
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
