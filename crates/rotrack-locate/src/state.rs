//! The per-track state of the tracking point: its mode (the box anchor, or an offset found by
//! segmentation), the target's depth, and the bookkeeping of holds, retries and the last mask.

use rotrack_core::{BBox, DepthNoise, Intrinsics, LocateStats, PointSource, TargetPoint};

use crate::config::LocateConfig;
use crate::mask::KeptMask;
use crate::pixels::{anchor_of, held_point};
use crate::size::SizeRange;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    Center,
    /// Offset from the box centre: fractions of the box size when scaled, pixels otherwise.
    Offset {
        dx: f64,
        dy: f64,
    },
}

#[derive(Debug, Clone)]
pub(crate) struct PointState {
    pub(crate) mode: Mode,
    /// The target's depth: an exponential average of the tracking point's trusted readings
    /// (`reference_smoothing`; at 1, the last trusted reading), or a mask pixel's depth.
    pub(crate) reference_m: Option<f64>,
    /// The frame on which `reference_m` was last read.
    pub(crate) reference_frame: u32,
    pub(crate) last_seen: u32,
    /// Failed segmentations in a row.
    pub(crate) failures: u32,
    /// No segmentation for this track before this frame...
    pub(crate) retry_at: u32,
    /// The last frame this track was segmented on.
    pub(crate) segmented_at: Option<u32>,
    /// ...unless the reading moves away from the one that failed (the occluder moved).
    pub(crate) failed_reading_m: Option<f64>,
    /// Frames in a row whose reading lay behind the target's depth, and the first such reading.
    pub(crate) behind: u32,
    pub(crate) behind_m: f64,
    /// The mask of the last successful segmentation.
    pub(crate) mask: Option<KeptMask>,
    /// Asynchronous segmentation: the frame of this track's request whose mask has not come back.
    pub(crate) in_flight: Option<u32>,
    /// The target's depth velocity, metres per frame: an exponential average over consecutive
    /// trusted readings.
    pub(crate) velocity_m: f64,
    /// While the target is hidden and `predict` is on, the depth it is predicted at (what the
    /// next reading is compared with); `None` once a reading is trusted again.
    pub(crate) predicted_m: Option<f64>,
    /// The track's box on `last_seen`.
    pub(crate) last_box: Option<BBox>,
}

impl PointState {
    pub(crate) fn new(frame: u32) -> Self {
        PointState {
            mode: Mode::Center,
            reference_m: None,
            reference_frame: frame,
            last_seen: frame,
            failures: 0,
            retry_at: 0,
            segmented_at: None,
            failed_reading_m: None,
            behind: 0,
            behind_m: 0.0,
            mask: None,
            in_flight: None,
            velocity_m: 0.0,
            predicted_m: None,
            last_box: None,
        }
    }

    /// The depth the target is expected at: its prediction while hidden, else its trusted depth.
    pub(crate) fn expected_m(&self) -> Option<f64> {
        self.predicted_m.or(self.reference_m)
    }

    /// Follows the target's depth velocity with a reading `z` trusted on the frame after the last
    /// one (a reading after a gap, or of a different surface, says nothing about its motion),
    /// at most `max_step` metres per frame.
    pub(crate) fn follow_velocity(&mut self, frame: u32, z: f64, max_step: f64) {
        match self.reference_m {
            Some(t) if frame == self.reference_frame + 1 && self.predicted_m.is_none() => {
                let v = (z - t).clamp(-max_step, max_step);
                self.velocity_m = 0.8 * self.velocity_m + 0.2 * v;
            }
            _ => {}
        }
    }

    /// The hidden target's depth on `frame`: the trusted depth moved at the velocity it had for
    /// the frames since (at most `max_drift` away, inside `[near, far]` when given), or the
    /// trusted depth itself without `predict`.
    pub(crate) fn hidden_depth(
        &self,
        frame: u32,
        cfg: &LocateConfig,
        range: Option<(f64, f64)>,
    ) -> Option<f64> {
        let t = self.reference_m?;
        if !cfg.predict {
            return Some(t);
        }
        let n = frame.saturating_sub(self.reference_frame) as f64;
        let step = (self.velocity_m * n).clamp(-cfg.max_drift_m, cfg.max_drift_m);
        let z = t + step;
        Some(match range {
            Some((near, far)) if near <= far => z.clamp(near.min(t), far.max(t)),
            _ => z,
        })
    }

    /// Forgets the trusted depth (the track's box rules it out): the track starts over as new.
    pub(crate) fn forget_depth(&mut self) {
        self.reference_m = None;
        self.predicted_m = None;
        self.mode = Mode::Center;
        self.mask = None;
        self.velocity_m = 0.0;
        self.failures = 0;
        self.failed_reading_m = None;
        self.behind = 0;
    }

    /// Keeps the tracking point at pixel `(u, v)` of box `b` as an offset from its anchor.
    pub(crate) fn keep_offset(&mut self, b: &BBox, (u, v): (f64, f64), cfg: &LocateConfig) {
        let (cx, cy) = anchor_of(b, cfg);
        let (w, h) = (b.width().max(1.0), b.height().max(1.0));
        self.mode = if cfg.scale_offset {
            Mode::Offset {
                dx: (u - cx) / w,
                dy: (v - cy) / h,
            }
        } else {
            Mode::Offset {
                dx: u - cx,
                dy: v - cy,
            }
        };
    }

    /// Trusts `z` as the target's depth on `frame`.
    pub(crate) fn confirm(&mut self, frame: u32, z: f64) {
        self.predicted_m = None;
        self.reference_m = Some(z);
        self.reference_frame = frame;
        self.failures = 0;
        self.failed_reading_m = None;
        self.behind = 0;
    }
}

/// The point of a hidden target, from its state: predicted (`[locate] predict`) or held along the
/// anchor's ray; `None` without `[locate] hold` (the caller reports the raw reading) or when the
/// target never had a trusted depth.
pub(crate) fn hidden_target_point(
    state: &mut PointState,
    anchor: (f64, f64),
    frame: u32,
    size: Option<SizeRange>,
    cfg: &LocateConfig,
    k: &Intrinsics,
    stats: &mut LocateStats,
) -> Option<TargetPoint> {
    if !cfg.hold {
        return None;
    }
    let z = state.hidden_depth(frame, cfg, size.map(|s| (s.near_m, s.far_m)))?;
    if !cfg.predict {
        return Some(held_point(anchor, z, k, stats));
    }
    state.predicted_m = Some(z);
    stats.predicted += 1;
    Some(TargetPoint {
        pixel: anchor,
        depth_m: z,
        xyz: k.deproject(anchor.0, anchor.1, z),
        source: PointSource::Predicted,
        sigma_m: 0.0,
    })
}

/// The 1σ depth uncertainty of a reported point ([`TargetPoint::sigma_m`]): the noise model's
/// σ(z) at its depth; for a `held` or `predicted` point also a drift that grows linearly with the
/// frames since the target's depth was trusted (`since_trusted`), reaching `max_drift_m` at
/// `max_hold` frames (the longest hold and the largest drift the locator allows), added in
/// quadrature; 0 for a point without depth.
pub(crate) fn point_sigma(
    p: &TargetPoint,
    since_trusted: Option<u32>,
    noise: &DepthNoise,
    cfg: &LocateConfig,
) -> f64 {
    if p.source == PointSource::NoDepth || !(p.depth_m.is_finite() && p.depth_m > 0.0) {
        return 0.0;
    }
    let reading = noise.sigma(p.depth_m);
    match p.source {
        PointSource::Held | PointSource::Predicted => {
            let n = since_trusted.unwrap_or(0).min(cfg.max_hold.max(1)) as f64;
            let drift = cfg.max_drift_m * n / cfg.max_hold.max(1) as f64;
            reading.hypot(drift)
        }
        _ => reading,
    }
}
