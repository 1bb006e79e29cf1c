//! The request stage of the `anchor` locator: from a track's reading and the occlusion verdict,
//! its point, or a request to segment it. An untriggered reading is the target's; a triggered one
//! goes through the occlusion policy's rules ([`crate::policy`]) in order.

use rotrack_core::{OcclusionVerdict, PointContext, PointSource, TrackOutput};

use crate::locator::{Reading, TargetLocator, Wanted};
use crate::pixels::make_point;
use crate::policy::{interval, Case, Outcome, TRIGGERED};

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
        let Some(target_m) = state.reference_m.filter(|_| verdict.is_triggered()) else {
            // No trigger (or a new track): the reading is the target's. The target's depth
            // follows it through an exponential average, so that the noise of one reading
            // moves it less.
            if let Some(z) = r.depth_m {
                let a = cfg.reference_smoothing;
                let z = match state.reference_m {
                    Some(t) if r.source != PointSource::NewMask && a < 1.0 => a * z + (1.0 - a) * t,
                    _ => z,
                };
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
