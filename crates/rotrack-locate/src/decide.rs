//! The request stage of the `anchor` locator: from a track's reading and the occlusion verdict,
//! its point, or a request to segment it. An untriggered reading is the target's; a triggered one
//! goes through the occlusion policy's rules ([`crate::policy`]) in order.

use rotrack_core::{
    LocateStats, OcclusionVerdict, PointContext, PointSource, TargetPoint, TrackOutput,
};

use crate::config::LocateConfig;
use crate::locator::{Reading, TargetLocator, Wanted};
use crate::mask::{reacquire, KeptMask};
use crate::pixels::{anchor_of, clip_box, make_point};
use crate::policy::{interval, Case, Outcome, TRIGGERED};
use crate::state::PointState;

impl TargetLocator {
    /// One track's point from its reading and verdict, or what to segment for it.
    pub(crate) fn decide(
        &mut self,
        ctx: &PointContext<'_>,
        track: &mut TrackOutput,
        r: Reading,
        verdict: OcclusionVerdict,
        can_segment: bool,
    ) -> Option<Wanted> {
        let (k, frame) = (&ctx.intrinsics, ctx.frame.index);
        let (cfg, stats, state) = self.parts(track.id, frame);
        if state.reference_m.is_none() && can_segment {
            if let Some(p) = start_on_layer(ctx, track, &r, cfg, state, stats) {
                stats.reacquired += 1;
                track.point = Some(p);
                return None;
            }
        }
        let Some(target_m) = state.expected_m().filter(|_| verdict.is_triggered()) else {
            // No trigger (or a new track): the reading is the target's. The target's depth
            // follows it through an exponential average, so that the noise of one reading
            // moves it less.
            if let Some(z) = r.depth_m {
                let a = cfg.reference_smoothing;
                let z = match state.expected_m() {
                    Some(t) if r.source != PointSource::NewMask && a < 1.0 => a * z + (1.0 - a) * t,
                    _ => z,
                };
                state.follow_velocity(frame, z, cfg.hidden_drift_m);
                state.confirm(frame, z);
            }
            let point = make_point(r.pixel, r.centre, r.depth_m, r.source, cfg, k, stats);
            track.point = Some(point);
            return None;
        };
        stats.triggers += 1;
        tracing::debug!(frame, track = track.id, ?verdict, source = ?r.source, previous = ?state.reference_m, current = ?r.depth_m, "occlusion trigger");
        if !can_segment {
            // The baseline without handling: the reading is reported and followed.
            if let Some(z) = r.depth_m {
                state.confirm(frame, z);
            }
            let point = make_point(r.pixel, r.centre, r.depth_m, r.source, cfg, k, stats);
            track.point = Some(point);
            return None;
        }
        let mut case = Case {
            cfg,
            stats,
            state,
            depth: ctx.depth,
            noise: ctx.noise,
            k,
            frame,
            track_id: track.id,
            bbox: track.bbox,
            reading: r,
            target_m,
            tol_m: cfg.tolerance_m(target_m, &ctx.noise),
        };
        let outcome = TRIGGERED
            .iter()
            .find_map(|rule| rule(&mut case))
            .unwrap_or_else(|| interval(&mut case));
        match outcome {
            Outcome::Point(p) => {
                track.point = Some(p);
                None
            }
            Outcome::Segment(w) => Some(w),
        }
    }
}

/// A track without a trusted depth whose anchor reads a depth the size prior rules out (nearer:
/// an occluder in front of the anchor; farther: the background between its legs), or reads
/// another track's nearer person (`Reading::covered`): it starts on
/// the box's pixels at a depth the box allows, the deepest inside that layer (source
/// `depth-layer`), with that depth trusted. `None` when the prior says nothing or no such layer
/// shows (the caller then takes the reading as a new track's).
fn start_on_layer(
    ctx: &PointContext<'_>,
    track: &TrackOutput,
    r: &Reading,
    cfg: &LocateConfig,
    state: &mut PointState,
    stats: &mut LocateStats,
) -> Option<TargetPoint> {
    let (size, z) = (r.size?, r.depth_m?);
    // On another track's nearer person: look behind it, as for a reading too near.
    let near = size.too_near(z) || r.covered;
    if !(near || size.too_far(z)) {
        return None;
    }
    let b = clip_box(&track.bbox, ctx.depth);
    let anchor = anchor_of(&track.bbox, cfg);
    // The layer searched: the depths the box allows, off the surface the anchor reads.
    let off = cfg.tolerance_m(z, &ctx.noise);
    let (lo, hi) = if near {
        (size.near_m.max(z + off), size.far_m)
    } else {
        (size.near_m, size.far_m.min(z - off))
    };
    if lo >= hi {
        return None;
    }
    let target = 0.5 * (lo + hi);
    let drift = (0.5 * (hi - lo) - cfg.tolerance_m(target, &ctx.noise)).max(0.0);
    let (u, v, found) = KeptMask::whole_box(&b, ctx.frame.index, cfg.mask_stride)
        .and_then(|m| reacquire(&m, ctx.depth, &b, anchor, target, drift, cfg, &ctx.noise))
        .filter(|&(_, _, found)| (lo..=hi).contains(&found))?;
    tracing::debug!(
        frame = ctx.frame.index,
        track = track.id,
        reading = z,
        found,
        ?size,
        "anchor off the target; starting on the box's layer"
    );
    state.keep_offset(&track.bbox, (u, v), cfg);
    state.confirm(ctx.frame.index, found);
    Some(make_point(
        (u, v),
        r.centre,
        Some(found),
        PointSource::DepthLayer,
        cfg,
        &ctx.intrinsics,
        stats,
    ))
}
