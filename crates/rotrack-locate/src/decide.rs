//! The request stage of the `anchor` locator: from a track's reading and the occlusion verdict,
//! its point, or a request to segment it. An untriggered reading is the target's; a triggered one
//! goes through the occlusion policy's rules ([`crate::policy`]) in order.

use rotrack_core::{
    BBox, LocateStats, OcclusionVerdict, PointContext, PointSource, TargetPoint, TrackOutput,
};

use crate::config::LocateConfig;
use crate::layer::BoxDepths;
use crate::locator::{Reading, TargetLocator, Wanted};
use crate::mask::{layer_depth, reacquire, KeptMask};
use crate::pixels::{anchor_of, clip_box, make_point};
use crate::policy::{interval, Case, Outcome, TRIGGERED};
use crate::size::beyond;
use crate::state::{hidden_target_point, PointState};

/// How many times the anchor's own layer's score another layer of a new track's box must reach
/// to be taken for the target instead ([`start_on_layer`]).
const BIRTH_MARGIN: f64 = 2.0;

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
        if let (Some(cover), PointSource::Center, false) =
            (r.covered, r.source, verdict.is_triggered())
        {
            if let Some(p) = beside_cover(ctx, track, &r, &cover, cfg, state, stats) {
                track.point = Some(p);
                return None;
            }
        }
        let Some(target_m) = state.expected_m().filter(|_| verdict.is_triggered()) else {
            // No trigger (or a new track): the reading is the target's, unless the box rules
            // it out (a new track's anchor on a pole close to the camera, with no layer of the
            // box at a depth the box allows): then the point has no depth this frame. The
            // target's depth follows the reading through an exponential average, so that the
            // noise of one reading moves it less.
            if let Some(z) = r.depth_m.filter(|&z| beyond(r.size, z)) {
                tracing::debug!(frame, track = track.id, reading = z, size = ?r.size, "the box rules the reading out; no depth");
                stats.size_resets += 1;
                track.point = Some(make_point(r.pixel, r.centre, None, r.source, cfg, k, stats));
                return None;
            }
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

/// A track without a trusted depth whose anchor does not settle it starts on the box's most
/// likely layer ([`BoxDepths::best_in`]: a large share of the box at a depth the box allows),
/// at the pixel deepest inside that layer (source `depth-layer`), with the layer's depth trusted.
/// The anchor does not settle it when its reading is one the size prior rules out (nearer: an
/// occluder in front of the anchor; farther: the background between its legs), when it reads
/// another track's nearer person (`Reading::covered`; then only layers behind it count), or when
/// another layer of the box scores [`BIRTH_MARGIN`] times the anchor's own layer (the anchor on an
/// occluder the prior still allows, with the target's larger, better-fitting layer beside it).
/// `None` when the prior says nothing or the anchor's reading stands (the caller then takes the
/// reading as a new track's).
fn start_on_layer(
    ctx: &PointContext<'_>,
    track: &TrackOutput,
    r: &Reading,
    cfg: &LocateConfig,
    state: &mut PointState,
    stats: &mut LocateStats,
) -> Option<TargetPoint> {
    let (size, z) = (r.size?, r.depth_m?);
    let b = clip_box(&track.bbox, ctx.depth);
    let anchor = anchor_of(&track.bbox, cfg);
    let off = cfg.tolerance_m(z, &ctx.noise);
    let layers = BoxDepths::of(ctx.depth, &b, cfg);
    // The layers searched: the depths the box allows, off the surface the anchor reads when
    // that surface is ruled out or another track's.
    let near = size.too_near(z) || r.covered.is_some();
    let (lo, hi) = if size.too_far(z) {
        (size.near_m, size.far_m.min(z - off))
    } else if near {
        (size.near_m.max(z + off), size.far_m)
    } else {
        (size.near_m, size.far_m)
    };
    if lo >= hi {
        return None;
    }
    let best = layers.best_in((lo, hi), &size, cfg, &ctx.noise)?;
    if !(near || size.too_far(z)) {
        // The anchor's reading is one the box allows: it stands unless another layer is clearly
        // the more likely target.
        let own = layers
            .layer_at(z, &size, cfg, &ctx.noise)
            .map_or(0.0, |l| l.score);
        // A layer whose depth window overlaps the anchor's is not another surface: at range the
        // tolerance is wide, and such a "layer" is the target's and the background's together.
        let apart = off + cfg.tolerance_m(best.depth_m, &ctx.noise);
        if (best.depth_m - z).abs() <= apart || best.score < BIRTH_MARGIN * own {
            return None;
        }
    }
    let target = best.depth_m;
    let (lo, hi) = {
        let t = cfg.tolerance_m(target, &ctx.noise);
        (lo.max(target - t), hi.min(target + t))
    };
    let drift = 0.0;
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
    // The layer's median is the body's depth; the pixel's own reading may be a limb's.
    let found = cfg.anchor_surface(if cfg.layer_depth { target } else { found });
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

/// The point of an established track whose anchor reads another track's nearer person within
/// the trigger's threshold of its own depth (`Reading::covered`, the box `cover`): its depth is
/// that of the part of its box outside the nearer person's box (the median of those cells that
/// agree with the target's depth, as the anchor's surface; source `depth-layer`), or, when too
/// little of it shows there, the hidden target's point. `None` for a track without a depth, or
/// one hidden for longer than `max_hold` (the reading is then taken as the target's).
fn beside_cover(
    ctx: &PointContext<'_>,
    track: &TrackOutput,
    r: &Reading,
    cover: &BBox,
    cfg: &LocateConfig,
    state: &mut PointState,
    stats: &mut LocateStats,
) -> Option<TargetPoint> {
    let (frame, k) = (ctx.frame.index, &ctx.intrinsics);
    let t = state.expected_m()?;
    if frame.saturating_sub(state.reference_frame) > cfg.max_hold {
        return None;
    }
    let b = clip_box(&track.bbox, ctx.depth);
    let outside = |x: usize, y: usize| !cover.contains(x as f64, y as f64);
    let layer = KeptMask::over_box(&b, frame, cfg.mask_stride, outside)
        .and_then(|m| layer_depth(&m, ctx.depth, &b, t, COVER_MIN_CELLS, cfg, &ctx.noise));
    tracing::debug!(frame, track = track.id, reading = ?r.depth_m, target = t, ?layer, "the anchor reads a nearer track's person");
    if let Some((z, _)) = layer {
        let z = cfg.anchor_surface(z);
        state.confirm(frame, z);
        return Some(make_point(
            r.centre,
            r.centre,
            Some(z),
            PointSource::DepthLayer,
            cfg,
            k,
            stats,
        ));
    }
    stats.hidden += 1;
    hidden_target_point(state, r.centre, frame, r.size, cfg, k, stats)
}

/// The fewest cells of a box outside a nearer person's box that make the target's layer
/// ([`beside_cover`]).
const COVER_MIN_CELLS: usize = 8;
