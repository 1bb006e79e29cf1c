//! The request stage of the `anchor` locator: from a track's reading and the occlusion verdict,
//! its point (clear, held, confirmed behind, found again in a remembered mask) or a request to
//! segment it.

use rotrack_core::{LocateStats, OcclusionVerdict, PointContext, PointSource, TrackOutput};

use crate::config::Interim;
use crate::locator::{Reading, TargetLocator, Wanted};
use crate::mask::{depth_fraction, reacquire, KeptMask};
use crate::pixels::{anchor_of, clip_box, held_point, make_point};
use crate::state::Mode;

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
        let (depth, noise, k, frame) = (ctx.depth, ctx.noise, &ctx.intrinsics, ctx.frame.index);
        let (cfg, stats, state) = self.parts(track.id, frame);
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
        if let (PointSource::Center, Some(d), false) = (source, depth_m, cfg.segment_behind) {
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
        // A mask requested on an earlier frame is still being computed (asynchronous
        // segmentation): the target is held until it comes back.
        if state.in_flight.is_some() {
            let interim = match cfg.interim {
                Interim::Hold => None,
                Interim::Depth => KeptMask::whole_box(&b, frame, cfg.mask_stride)
                    .and_then(|m| reacquire(&m, depth, &b, anchor, target_m, drift, cfg, &noise)),
            };
            track.point = Some(match interim {
                Some((u, v, z)) => {
                    state.confirm(frame, z);
                    let source = PointSource::DepthLayer;
                    make_point((u, v), centre, Some(z), source, cfg, k, stats)
                }
                None => hidden_point(stats),
            });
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
}
