//! The occlusion policy of the `anchor` locator's request stage, as small named rules.
//!
//! A triggered track (the occlusion detector flagged its reading, and a segmenter can run) goes
//! through the rules of [`TRIGGERED`] in order; the first that settles its point wins, and the last
//! ([`interval`]) always settles it: a segmentation request, or the target held while a retry is
//! not due. Every rule sees one [`Case`]: the track's reading, the target's depth and the tolerance
//! around it, and the per-track state it may update.

use rotrack_core::{
    BBox, DepthImage, DepthNoise, Intrinsics, LocateStats, PointSource, TargetPoint,
};

use crate::config::{Interim, LocateConfig};
use crate::locator::{Reading, Wanted};
use crate::mask::{body_depth, depth_fraction, reacquire, KeptMask};
use crate::pixels::{anchor_of, clip_box, make_point};
use crate::size::beyond;
use crate::state::{hidden_target_point, Mode, PointState};

/// What a rule decided for a triggered track.
pub(crate) enum Outcome {
    /// The track's point on this frame (no segmentation).
    Point(TargetPoint),
    /// Segment the track's box; its point comes from the mask.
    Segment(Wanted),
}

/// One triggered track on one frame, as the rules see it.
pub(crate) struct Case<'a> {
    pub(crate) cfg: &'a LocateConfig,
    pub(crate) stats: &'a mut LocateStats,
    pub(crate) state: &'a mut PointState,
    pub(crate) depth: &'a DepthImage,
    pub(crate) noise: DepthNoise,
    pub(crate) k: &'a Intrinsics,
    pub(crate) frame: u32,
    pub(crate) track_id: u64,
    pub(crate) bbox: BBox,
    pub(crate) reading: Reading,
    /// The target's depth (the trusted reference).
    pub(crate) target_m: f64,
    /// How far a depth may lie from `target_m` and still agree with it.
    pub(crate) tol_m: f64,
}

impl Case<'_> {
    /// The reading, reported as it is.
    pub(crate) fn reading_point(&mut self) -> TargetPoint {
        let r = self.reading;
        make_point(
            r.pixel, r.centre, r.depth_m, r.source, self.cfg, self.k, self.stats,
        )
    }

    /// The point of a target taken to be hidden: held at its depth or predicted (`hold`,
    /// `predict`), or the raw reading.
    fn hidden_point(&mut self) -> TargetPoint {
        let r = self.reading;
        hidden_target_point(
            self.state, r.centre, self.frame, r.size, self.cfg, self.k, self.stats,
        )
        .unwrap_or_else(|| self.reading_point())
    }

    /// Frames since the target's depth was last trusted.
    fn hidden_frames(&self) -> u32 {
        self.frame.saturating_sub(self.state.reference_frame)
    }

    /// How far the target's depth may have drifted while hidden.
    fn drift_m(&self) -> f64 {
        (self.cfg.hidden_drift_m * self.hidden_frames() as f64).min(self.cfg.max_drift_m)
    }
}

/// A rule: settles a triggered track's point, or passes it on (`None`) to the next rule.
pub(crate) type Rule = fn(&mut Case<'_>) -> Option<Outcome>;

/// The rules a triggered track goes through, in order, before [`interval`] settles it.
pub(crate) const TRIGGERED: [Rule; 5] = [hold_limit, behind, reuse, min_visible, in_flight];

/// **Hold limit** (`max_hold`): hidden for longer than that while still tracked, the target has
/// most likely moved to where the reading is (walked up to the camera behind the "occluder", or
/// the held depth was wrong), so the reading becomes the target's depth.
pub(crate) fn hold_limit(c: &mut Case<'_>) -> Option<Outcome> {
    let d = c
        .reading
        .depth_m
        .filter(|&d| c.hidden_frames() > c.cfg.max_hold && !beyond(c.reading.size, d))?;
    tracing::debug!(
        frame = c.frame,
        track = c.track_id,
        depth = d,
        "held too long; taking the reading"
    );
    c.state.confirm(c.frame, d);
    c.state.mode = Mode::Center;
    Some(Outcome::Point(c.reading_point()))
}

/// **Behind** (`confirm_behind`): a reading behind the target's depth at the centre means the
/// occluder the track was first seen behind has moved away, or the target walked away while
/// hidden, or the point slipped onto the background. It is trusted once it has been steady for
/// `confirm_behind` frames (the target held meanwhile); no segmentation, since a prompt cannot tell
/// the three apart. The same holds for a triggered reading within the agreement tolerance of the
/// target's depth, nearer or farther (the trigger's threshold, on the window median's noise, is
/// the tighter one): the target walking toward or away from the camera faster than the trigger
/// allows, which a mask at the old depth would only move onto the wrong surface. Any other
/// reading ends a run.
pub(crate) fn behind(c: &mut Case<'_>) -> Option<Outcome> {
    let r = c.reading;
    if let (PointSource::Center, Some(d), false) = (r.source, r.depth_m, c.cfg.segment_behind) {
        // Behind the target's tolerance, or within it (both sides): anything not nearer.
        if d >= c.target_m - c.tol_m {
            if beyond(r.size, d) {
                // Farther than the box allows: the background, not the target. Hidden.
                c.state.behind = 0;
                return Some(Outcome::Point(c.hidden_point()));
            }
            let s = &mut *c.state;
            if s.behind > 0 && (d - s.behind_m).abs() <= c.cfg.tolerance_m(s.behind_m, &c.noise) {
                s.behind += 1;
            } else {
                (s.behind, s.behind_m) = (1, d);
            }
            if s.behind >= c.cfg.confirm_behind.max(1) {
                tracing::debug!(
                    frame = c.frame,
                    track = c.track_id,
                    depth = d,
                    "steady reading confirmed (behind the target, or within its tolerance)"
                );
                s.confirm(c.frame, d);
                return Some(Outcome::Point(c.reading_point()));
            }
            return Some(Outcome::Point(c.hidden_point()));
        }
    }
    c.state.behind = 0;
    None
}

/// **Reuse** (`reuse_mask_for`): something is in front of the point, no depth there, or the kept
/// point lost the target. A mask from a recent segmentation, moved with the box, may still show
/// part of the target: the point moves there without segmenting again.
pub(crate) fn reuse(c: &mut Case<'_>) -> Option<Outcome> {
    let (drift, anchor) = (c.drift_m(), anchor_of(&c.bbox, c.cfg));
    let (u, v, z) = c
        .state
        .mask
        .as_ref()
        .filter(|m| c.frame.saturating_sub(m.frame) <= c.cfg.reuse_mask_for)
        .and_then(|m| {
            reacquire(
                m, c.depth, &c.bbox, anchor, c.target_m, drift, c.cfg, &c.noise,
            )
        })
        .filter(|&(_, _, z)| !beyond(c.reading.size, z))?;
    // The body's depth over the remembered mask's layer at the found pixel's, not the one
    // pixel's (which may be a limb, or the floor between the legs within the tolerance).
    let mask = c.state.mask.as_ref();
    let (z, _) = body_depth(c.cfg, mask, c.depth, &c.bbox, z, &c.noise);
    c.state.keep_offset(&c.bbox, (u, v), c.cfg);
    c.state.confirm(c.frame, z);
    c.stats.reacquired += 1;
    let source = PointSource::KeptOffset;
    let centre = c.reading.centre;
    Some(Outcome::Point(make_point(
        (u, v),
        centre,
        Some(z),
        source,
        c.cfg,
        c.k,
        c.stats,
    )))
}

/// **Visible** (`min_visible`): a mask can only help when some of the box still reads the target's
/// depth; when too little does, the target is hidden and the segmenter is not run.
pub(crate) fn min_visible(c: &mut Case<'_>) -> Option<Outcome> {
    let b = clip_box(&c.bbox, c.depth);
    let visible = depth_fraction(c.depth, &b, c.target_m, c.drift_m(), c.cfg, &c.noise);
    if visible >= c.cfg.min_visible {
        return None;
    }
    c.stats.hidden += 1;
    tracing::debug!(
        frame = c.frame,
        track = c.track_id,
        visible,
        "too little of the box at the target's depth; held"
    );
    Some(Outcome::Point(c.hidden_point()))
}

/// **In flight** (asynchronous segmentation): a mask requested on an earlier frame is still being
/// computed; the target is held until it comes back (or, with `interim = "depth"`, found in the
/// box's layer at its depth).
pub(crate) fn in_flight(c: &mut Case<'_>) -> Option<Outcome> {
    c.state.in_flight?;
    let b = clip_box(&c.bbox, c.depth);
    let (drift, anchor) = (c.drift_m(), anchor_of(&c.bbox, c.cfg));
    let interim = match c.cfg.interim {
        Interim::Hold => None,
        Interim::Depth => KeptMask::whole_box(&b, c.frame, c.cfg.mask_stride)
            .and_then(|m| reacquire(&m, c.depth, &b, anchor, c.target_m, drift, c.cfg, &c.noise)),
    };
    Some(Outcome::Point(match interim {
        Some((u, v, z)) => {
            let z = c.cfg.anchor_surface(z);
            c.state.confirm(c.frame, z);
            let source = PointSource::DepthLayer;
            let centre = c.reading.centre;
            make_point((u, v), centre, Some(z), source, c.cfg, c.k, c.stats)
        }
        None => c.hidden_point(),
    }))
}

/// **Back-off** (`retry_after`, doubling after each failure): whether a retry is due, or the
/// reading moved away from the one whose segmentation failed (the occluder moved off the point).
pub(crate) fn retry_due(c: &Case<'_>) -> (bool, bool) {
    let moved = match (c.state.failed_reading_m, c.reading.depth_m) {
        // Only a reading behind the failed one says the occluder moved off the point; a nearer
        // one is another occluder in front.
        (Some(f), Some(d)) => d - f > c.cfg.tolerance_m(f, &c.noise),
        // A hole where the occluder was says nothing about the target.
        (Some(_), None) | (None, None) => false,
        (None, Some(_)) => true,
    };
    (c.frame >= c.state.retry_at || moved, moved)
}

/// **Rested** (`min_interval`): whether enough frames have passed since the track's last
/// segmentation.
pub(crate) fn rested(c: &Case<'_>) -> bool {
    c.state
        .segmented_at
        .is_none_or(|at| c.frame >= at.saturating_add(c.cfg.min_interval))
}

/// **Interval** (the last rule): segment when the track has rested and a retry is due (or the
/// occluder moved); otherwise the target is held until then.
pub(crate) fn interval(c: &mut Case<'_>) -> Outcome {
    let (due, moved) = retry_due(c);
    if !(rested(c) && due) {
        // Waiting to retry a failed segmentation: the target is hidden.
        return Outcome::Point(c.hidden_point());
    }
    c.state.segmented_at = Some(c.frame);
    let r = c.reading;
    tracing::debug!(
        frame = c.frame,
        track = c.track_id,
        source = ?r.source,
        depth_m = ?r.depth_m,
        target_m = c.target_m,
        moved,
        failures = c.state.failures,
        "segment"
    );
    let mut background = Vec::new();
    if r.depth_m.is_some() {
        background.push(r.pixel);
    }
    if r.source == PointSource::KeptOffset && r.centre_m.is_some_and(|m| m < c.target_m - c.tol_m) {
        background.push(r.centre);
    }
    Outcome::Segment(Wanted {
        background,
        depth_m: r.depth_m,
    })
}
