//! The per-track tracking-point state machine.
//!
//! Each track's point is in one of two modes:
//! - **centre**: the box's anchor (its centre by default);
//! - **offset**: the anchor plus an offset found by segmentation (kept in box-relative units
//!   when `scale_offset`, so it stays on the same body part as the box grows or shrinks).
//!
//! Every frame the point's depth is read robustly (a window median; a wider window in a hole) and
//! the occlusion detector compares it with the target's depth (an exponential average of the
//! trusted readings). On a trigger:
//! - a reading *behind* the target at the centre (the occluder a track was first seen behind moved
//!   away, or the target walked off while hidden) is trusted once steady for `confirm_behind`
//!   frames, the target being held meanwhile;
//! - otherwise something is in front of the point (or it has no depth): the target's visible part
//!   is first looked for inside the mask of the track's last segmentation, moved with the box;
//!   failing that, when enough of the box still reads the target's depth (`min_visible`), the
//!   box (plus background points on the occluder) goes to the segmenter. All prompts of a frame go
//!   in one call, so a model computes its image embedding once. The deepest mask pixel whose depth
//!   agrees with the target becomes the point and its offset is kept.
//! - When nothing of the target is visible, or a segmentation found nothing, the target is
//!   **held**: its last depth along the anchor's ray (source `held`), with retries backing off.
//!
//! In offset mode, once the centre reads the target's depth again, the point returns to the centre.

use std::collections::HashMap;

use rotrack_core::{
    BBox, DepthImage, DepthProbe, Error, Frame, Intrinsics, Mask, OcclusionDetector,
    OcclusionVerdict, PointSource, Prompt, Result, Segmenter, TargetPoint, TrackOutput,
};
use serde::{Deserialize, Serialize};

use crate::depth::sample_depth;

/// Config of the locator (`[locate]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocateConfig {
    /// Where the default tracking point sits in the box, as fractions of its width and height
    /// (`[0.5, 0.5]`: the box centre, as in the paper; `[0.5, 0.4]` puts it on a person's torso).
    pub anchor: [f64; 2],
    /// Deproject the anchor pixel at the tracking point's depth, rather than the tracking pixel
    /// itself. A kept-offset or new-mask pixel has the target's depth but may lie far from the
    /// target's centre (on the legs, the head), so its own XYZ is off by that offset.
    pub deproject_at_anchor: bool,
    /// Half-size of the depth sampling window: `(2 r + 1)²` pixels, zeros ignored.
    pub window_radius: u32,
    /// When the window holds too few readings (a stereo dropout), a window of this half-size is
    /// read instead, and its reading used when it agrees with the target's depth.
    pub hole_radius: u32,
    /// Fewest valid readings in the window for a depth to count.
    pub min_valid: usize,
    /// Two depths agree (a mask pixel with the target's last depth; in offset mode, the centre with
    /// the point, which sends the point back to the centre) when they differ by at most
    /// `agree_m + noise_sigmas * noise_sigma_at_1m * z²` metres.
    pub agree_m: f64,
    /// Depth noise σ at 1 m of the camera, metres (σ grows with z²; D435: about 0.004).
    pub noise_sigma_at_1m: f64,
    /// How many σ of depth noise the agreement tolerance allows on top of `agree_m`.
    pub noise_sigmas: f64,
    /// Weight of a new reading in the target's depth, which the occlusion detector compares the
    /// next reading with (1: the last reading; smaller: an exponential average that halves the
    /// noise of the comparison at 0.5, at a lag of about a frame for a walking target).
    pub reference_smoothing: f64,
    /// After a segmentation that found no pixel agreeing with the target (it is hidden), wait this
    /// many frames before segmenting that track again, unless the reading changes (the occluder
    /// moved); the target is held meanwhile (see `hold`).
    pub retry_after: u32,
    /// While the target is hidden, report its last depth along the anchor's ray (source `held`);
    /// `false` reports the raw reading (on the occluder) instead.
    pub hold: bool,
    /// A reading behind the target's depth at the centre (the occluder the track was first seen
    /// behind moved away, or the target walked away while hidden) becomes the target's depth once
    /// it has been steady for this many frames; the target is held until then.
    pub confirm_behind: u32,
    /// How far the target's depth may drift per frame while it is hidden, metres: a mask pixel
    /// agrees with a target hidden for `n` frames within the tolerance plus `n` times this
    /// (0.03 m is about 1 m/s at 30 frames/s)...
    pub hidden_drift_m: f64,
    /// ...but at most this much, metres.
    pub max_drift_m: f64,
    /// For this many frames after a segmentation, a lost point is first looked for inside that
    /// mask (moved and scaled with the box) among the pixels that still read the target's depth;
    /// only when none does is the segmenter run again. 0 turns this off.
    pub reuse_mask_for: u32,
    /// Fewest frames between two segmentations of one track; the target is held in between.
    pub min_interval: u32,
    /// Longest a target is held (frames since its depth was last read): after that the reading
    /// at its point becomes its depth, since a target that stays tracked this long has likely
    /// moved to where the reading is.
    pub max_hold: u32,
    /// The segmenter runs only when at least this fraction of the box reads the target's depth
    /// (within the tolerance and drift); below it the target is taken as hidden and held, since no
    /// mask could show a visible part of it. 0 always segments.
    pub min_visible: f64,
    /// After this many failed segmentations in a row, accept the current reading as the target's
    /// depth (the target itself moved rather than being occluded).
    pub max_failures: u32,
    /// Add the occluded point as a background prompt (it lies on the occluder or on the background).
    pub background_point: bool,
    /// Keep the offset in units of the box width and height (true) or in pixels (false).
    pub scale_offset: bool,
    /// Pixel stride when scanning a mask for candidate points.
    pub mask_stride: u32,
    /// Forget a track's state after this many frames without it.
    pub forget_after: u32,
}

impl Default for LocateConfig {
    fn default() -> Self {
        LocateConfig {
            anchor: [0.5, 0.5],
            deproject_at_anchor: true,
            window_radius: 2,
            hole_radius: 6,
            min_valid: 3,
            agree_m: 0.15,
            noise_sigma_at_1m: 0.004,
            noise_sigmas: 2.0,
            reference_smoothing: 0.5,
            retry_after: 15,
            hold: true,
            confirm_behind: 3,
            hidden_drift_m: 0.03,
            max_drift_m: 1.0,
            reuse_mask_for: 45,
            min_visible: 0.05,
            min_interval: 5,
            max_hold: 30,
            max_failures: 3,
            background_point: true,
            scale_offset: true,
            mask_stride: 2,
            forget_after: 10,
        }
    }
}

impl LocateConfig {
    /// Checks the numbers, naming the field that is wrong.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("agree_m", self.agree_m),
            ("noise_sigma_at_1m", self.noise_sigma_at_1m),
            ("noise_sigmas", self.noise_sigmas),
            ("hidden_drift_m", self.hidden_drift_m),
            ("max_drift_m", self.max_drift_m),
            ("min_visible", self.min_visible),
        ] {
            if !(v.is_finite() && v >= 0.0) || (name == "agree_m" && v == 0.0) {
                return Err(locate_config_error(format!(
                    "`{name}` must be a positive number, got {v}"
                )));
            }
        }
        if !self.anchor.iter().all(|a| (0.0..=1.0).contains(a)) {
            return Err(locate_config_error(format!(
                "`anchor` must be two fractions in [0, 1], got {:?}",
                self.anchor
            )));
        }
        if self.mask_stride == 0 {
            return Err(locate_config_error(
                "`mask_stride` must be at least 1".into(),
            ));
        }
        if !(self.reference_smoothing > 0.0 && self.reference_smoothing <= 1.0) {
            return Err(locate_config_error(format!(
                "`reference_smoothing` must be in (0, 1], got {}",
                self.reference_smoothing
            )));
        }
        if self.min_visible >= 1.0 {
            return Err(locate_config_error(format!(
                "`min_visible` must be a fraction below 1, got {}",
                self.min_visible
            )));
        }
        Ok(())
    }
}

impl LocateConfig {
    /// The agreement tolerance at depth `z_m`.
    pub fn tolerance_m(&self, z_m: f64) -> f64 {
        self.agree_m + self.noise_sigmas * self.noise_sigma_at_1m * z_m * z_m
    }
}

fn locate_config_error(message: String) -> Error {
    Error::Config {
        role: "locate".into(),
        kind: "locate".into(),
        source_name: String::new(),
        message,
    }
}

/// What happened on one frame (or, summed, on a run).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LocateStats {
    /// Frames located.
    pub frames: usize,
    /// Track points located.
    pub points: usize,
    /// Occlusion triggers.
    pub triggers: usize,
    /// Calls to the segmenter (at most one per frame).
    pub segmenter_calls: usize,
    /// Prompts segmented.
    pub prompts: usize,
    /// Points taken from a new mask.
    pub new_mask: usize,
    /// Points that returned from a kept offset to the centre.
    pub returned_to_centre: usize,
    /// Masks with no pixel consistent with the target (it was held, or after `max_failures` the
    /// centre reading was taken).
    pub segment_failures: usize,
    /// Points held at the hidden target's last depth.
    pub held: usize,
    /// Points found again inside a remembered mask, without segmenting.
    pub reacquired: usize,
    /// Triggers not segmented because too little of the box read the target's depth.
    pub hidden: usize,
    /// Points without any depth.
    pub no_depth: usize,
}

impl LocateStats {
    /// Adds another frame's stats.
    pub fn add(&mut self, other: &LocateStats) {
        self.frames += other.frames;
        self.points += other.points;
        self.triggers += other.triggers;
        self.segmenter_calls += other.segmenter_calls;
        self.prompts += other.prompts;
        self.new_mask += other.new_mask;
        self.returned_to_centre += other.returned_to_centre;
        self.segment_failures += other.segment_failures;
        self.held += other.held;
        self.reacquired += other.reacquired;
        self.hidden += other.hidden;
        self.no_depth += other.no_depth;
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Center,
    /// Offset from the box centre: fractions of the box size when scaled, pixels otherwise.
    Offset {
        dx: f64,
        dy: f64,
    },
}

#[derive(Debug, Clone)]
struct PointState {
    mode: Mode,
    /// The target's depth: the tracking point's depth on the last frame it was trusted.
    reference_m: Option<f64>,
    /// The frame on which `reference_m` was last read.
    reference_frame: u32,
    last_seen: u32,
    /// Failed segmentations in a row.
    failures: u32,
    /// No segmentation for this track before this frame...
    retry_at: u32,
    /// The last frame this track was segmented on.
    segmented_at: Option<u32>,
    /// ...unless the reading moves away from the one that failed (the occluder moved).
    failed_reading_m: Option<f64>,
    /// Frames in a row whose reading lay behind the target's depth, and the first such reading.
    behind: u32,
    behind_m: f64,
    /// The mask of the last successful segmentation.
    mask: Option<KeptMask>,
}

impl PointState {
    fn new(frame: u32) -> Self {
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
        }
    }

    /// Keeps the tracking point at pixel `(u, v)` of box `b` as an offset from its anchor.
    fn keep_offset(&mut self, b: &BBox, (u, v): (f64, f64), cfg: &LocateConfig) {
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
    fn confirm(&mut self, frame: u32, z: f64) {
        self.reference_m = Some(z);
        self.reference_frame = frame;
        self.failures = 0;
        self.failed_reading_m = None;
        self.behind = 0;
    }
}

/// A track waiting for its mask.
struct Pending {
    track: usize,
    /// Pixels on the occluder or the background (not the target), for the prompt.
    background: Vec<(f64, f64)>,
    /// The tracking point's reading that triggered the segmentation.
    depth_m: Option<f64>,
}

/// Locates each track's 3D target point, frame after frame.
pub struct TargetLocator {
    config: LocateConfig,
    occlusion: Option<Box<dyn OcclusionDetector>>,
    segmenter: Option<Box<dyn Segmenter>>,
    states: HashMap<u64, PointState>,
    totals: LocateStats,
}

impl std::fmt::Debug for TargetLocator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TargetLocator")
            .field("config", &self.config)
            .field("occlusion", &self.occlusion.is_some())
            .field("segmenter", &self.segmenter.is_some())
            .field("tracks", &self.states.len())
            .finish()
    }
}

impl TargetLocator {
    /// A locator. Without an occlusion detector every point is the box centre; with one but without
    /// a segmenter, triggers are counted but the centre is still used (the "no handling" baseline).
    pub fn new(
        config: LocateConfig,
        occlusion: Option<Box<dyn OcclusionDetector>>,
        segmenter: Option<Box<dyn Segmenter>>,
    ) -> Result<Self> {
        config.validate()?;
        Ok(TargetLocator {
            config,
            occlusion,
            segmenter,
            states: HashMap::new(),
            totals: LocateStats::default(),
        })
    }

    /// Whether the segmenter reads colour images (the pipeline must then load them).
    pub fn needs_color(&self) -> bool {
        self.segmenter.as_ref().is_some_and(|s| s.needs_color())
    }

    /// The config in use.
    pub fn config(&self) -> &LocateConfig {
        &self.config
    }

    /// Stats summed over every frame so far.
    pub fn totals(&self) -> &LocateStats {
        &self.totals
    }

    /// Fills `point` of every track on `frame`. The frame needs a depth image and intrinsics.
    pub fn locate(&mut self, frame: &Frame, tracks: &mut [TrackOutput]) -> Result<LocateStats> {
        let mut stats = LocateStats {
            frames: 1,
            ..Default::default()
        };
        let depth = frame.depth.as_deref().ok_or_else(|| {
            Error::frame(
                frame.index,
                "locating 3D target points needs a depth image; the frame has none",
            )
        })?;
        let intrinsics = frame.intrinsics.ok_or_else(|| {
            Error::frame(
                frame.index,
                "locating 3D target points needs camera intrinsics; the frame has none",
            )
        })?;
        if depth.width != frame.width || depth.height != frame.height {
            return Err(Error::frame(
                frame.index,
                format!(
                    "depth image is {}x{} but the frame is {}x{}",
                    depth.width, depth.height, frame.width, frame.height
                ),
            ));
        }

        let mut pending = Vec::new();
        let mut prompts = Vec::new();
        for (i, track) in tracks.iter_mut().enumerate() {
            if !track.bbox.is_valid() {
                return Err(Error::frame(
                    frame.index,
                    format!("track {} has an invalid box {:?}", track.id, track.bbox),
                ));
            }
            stats.points += 1;
            if let Some(p) = self.step(frame.index, track, depth, &intrinsics, &mut stats) {
                let mut prompt = Prompt {
                    bbox: Some(clip_box(&track.bbox, depth)),
                    ..Default::default()
                };
                if self.config.background_point {
                    prompt.background.clone_from(&p.background);
                }
                prompts.push(prompt);
                pending.push(Pending { track: i, ..p });
            }
        }

        if !pending.is_empty() {
            let segmenter = self.segmenter.as_mut().ok_or_else(|| {
                Error::component(
                    "locate",
                    "internal: a segmentation was queued without a segmenter",
                )
            })?;
            let masks = segmenter.segment(frame, &prompts)?;
            if masks.len() != prompts.len() {
                return Err(Error::frame(
                    frame.index,
                    format!(
                        "segmenter returned {} masks for {} prompts",
                        masks.len(),
                        prompts.len()
                    ),
                ));
            }
            stats.segmenter_calls += 1;
            stats.prompts += prompts.len();
            for (p, mask) in pending.iter().zip(&masks) {
                if mask.width != depth.width || mask.height != depth.height {
                    return Err(Error::frame(
                        frame.index,
                        format!(
                            "segmenter mask is {}x{} but the frame is {}x{}",
                            mask.width, mask.height, depth.width, depth.height
                        ),
                    ));
                }
                let track = &mut tracks[p.track];
                self.resolve(
                    frame.index,
                    track,
                    p.depth_m,
                    mask,
                    depth,
                    &intrinsics,
                    &mut stats,
                );
            }
        }

        let (now, keep) = (frame.index, self.config.forget_after);
        self.states
            .retain(|_, s| now.saturating_sub(s.last_seen) <= keep);
        self.totals.add(&stats);
        Ok(stats)
    }

    /// One track: emits its point, or returns what to segment when occlusion triggered.
    fn step(
        &mut self,
        frame: u32,
        track: &mut TrackOutput,
        depth: &DepthImage,
        k: &Intrinsics,
        stats: &mut LocateStats,
    ) -> Option<Pending> {
        let cfg = &self.config;
        let state = self
            .states
            .entry(track.id)
            .or_insert_with(|| PointState::new(frame));
        state.last_seen = frame;
        // The robust reading; in a hole (a stereo dropout), a wider window's reading when it
        // agrees with the target's depth.
        let reference = state.reference_m;
        let sample = |(u, v): (f64, f64)| {
            sample_depth(depth, u, v, cfg.window_radius, cfg.min_valid).or_else(|| {
                let t = reference?;
                (cfg.hole_radius > cfg.window_radius)
                    .then(|| sample_depth(depth, u, v, cfg.hole_radius, cfg.min_valid))
                    .flatten()
                    .filter(|z| (z - t).abs() <= cfg.tolerance_m(t))
            })
        };
        let centre = clamp_pixel(anchor_of(&track.bbox, cfg), depth);
        let centre_m = sample(centre);

        let (mut pixel, mut depth_m, mut source) = (centre, centre_m, PointSource::Center);
        if let Mode::Offset { dx, dy } = state.mode {
            let p = offset_pixel(&track.bbox, dx, dy, cfg, depth);
            let p_m = sample(p);
            // Back to the centre when the centre reads the target's depth again. (Not the kept
            // point's reading: when the occluder slides over the kept point too, both read the
            // occluder and would agree.)
            let agrees = matches!((centre_m, state.reference_m), (Some(c), Some(t)) if (c - t).abs() <= cfg.tolerance_m(t));
            if agrees {
                state.mode = Mode::Center;
                stats.returned_to_centre += 1;
            } else {
                (pixel, depth_m, source) = (p, p_m, PointSource::KeptOffset);
            }
        }

        let verdict = match self.occlusion.as_mut() {
            Some(o) => o.check(&DepthProbe {
                track_id: track.id,
                previous_m: state.reference_m,
                current_m: depth_m,
            }),
            None => OcclusionVerdict::Clear,
        };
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
        if self.segmenter.is_none() {
            // The baseline without handling: the reading is reported and followed.
            if let Some(z) = depth_m {
                state.confirm(frame, z);
            }
            track.point = Some(make_point(pixel, centre, depth_m, source, cfg, k, stats));
            return None;
        }

        let tol = cfg.tolerance_m(target_m);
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
                "held for too long; taking the reading"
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
                if state.behind > 0 && (d - state.behind_m).abs() <= cfg.tolerance_m(state.behind_m)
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
        let found = state
            .mask
            .as_ref()
            .filter(|m| frame.saturating_sub(m.frame) <= cfg.reuse_mask_for)
            .and_then(|m| {
                reacquire(
                    m,
                    depth,
                    &track.bbox,
                    anchor_of(&track.bbox, cfg),
                    target_m,
                    drift,
                    cfg,
                )
            });
        if let Some((u, v, z)) = found {
            state.keep_offset(&track.bbox, (u, v), cfg);
            state.confirm(frame, z);
            stats.reacquired += 1;
            track.point = Some(make_point(
                (u, v),
                centre,
                Some(z),
                PointSource::KeptOffset,
                cfg,
                k,
                stats,
            ));
            return None;
        }
        // A mask can only help when some of the box still reads the target's depth; when too
        // little does, the target is hidden and the segmenter is not run.
        let visible = depth_fraction(depth, &clip_box(&track.bbox, depth), target_m, drift, cfg);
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
            (Some(f), Some(d)) => d - f > cfg.tolerance_m(f),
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
            return Some(Pending {
                track: 0,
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
    #[allow(clippy::too_many_arguments)]
    fn resolve(
        &mut self,
        frame: u32,
        track: &mut TrackOutput,
        reading_m: Option<f64>,
        mask: &Mask,
        depth: &DepthImage,
        k: &Intrinsics,
        stats: &mut LocateStats,
    ) {
        let cfg = &self.config;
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
        let (pick, kept) = pick_mask_pixel(
            mask,
            depth,
            &bbox,
            (cx, cy),
            state.reference_m,
            drift,
            frame,
            cfg,
        );
        match pick {
            Some((u, v, z)) => {
                state.keep_offset(&track.bbox, (u, v), cfg);
                state.mask = kept;
                state.confirm(frame, z);
                stats.new_mask += 1;
                track.point = Some(make_point(
                    (u, v),
                    anchor,
                    Some(z),
                    PointSource::NewMask,
                    cfg,
                    k,
                    stats,
                ));
            }
            None => {
                // Nothing on the mask agrees with the target: it is hidden for now, or it moved.
                // Hold its depth and retry later; after `max_failures` in a row take the reading
                // as the target's new depth.
                stats.segment_failures += 1;
                state.failures += 1;
                state.mode = Mode::Center;
                tracing::debug!(frame, track = track.id, reference = ?state.reference_m, failures = state.failures, "no mask pixel agrees with the target");
                let centre_m =
                    sample_depth(depth, anchor.0, anchor.1, cfg.window_radius, cfg.min_valid);
                let reference = state.reference_m;
                if state.failures >= cfg.max_failures.max(1) || reference.is_none() {
                    tracing::debug!(
                        frame,
                        track = track.id,
                        "segmentation failed {} times; taking the centre's depth",
                        state.failures
                    );
                    if let Some(z) = centre_m {
                        state.confirm(frame, z);
                    }
                    track.point = Some(make_point(
                        anchor,
                        anchor,
                        centre_m,
                        PointSource::Center,
                        cfg,
                        k,
                        stats,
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
                        _ => {
                            make_point(anchor, anchor, centre_m, PointSource::Center, cfg, k, stats)
                        }
                    });
                }
            }
        }
    }
}

/// The held point of a hidden target: its depth `z_m` along the anchor's ray.
fn held_point(
    anchor: (f64, f64),
    z_m: f64,
    k: &Intrinsics,
    stats: &mut LocateStats,
) -> TargetPoint {
    stats.held += 1;
    TargetPoint {
        pixel: anchor,
        depth_m: z_m,
        xyz: k.deproject(anchor.0, anchor.1, z_m),
        source: PointSource::Held,
    }
}

/// Chamfer distance (3 per axis step, 4 per diagonal step) of every cell of a `w x h` grid to the
/// nearest `false` cell, the cells outside the grid counting as `false`; 0 on `false` cells.
fn chamfer_distance(ok: &[bool], w: usize, h: usize) -> Vec<u32> {
    const INF: u32 = u32::MAX / 2;
    let mut d: Vec<u32> = ok.iter().map(|&b| if b { INF } else { 0 }).collect();
    // Outside the grid is 0, so a border cell is at most one step from it.
    let at = |d: &[u32], x: isize, y: isize| -> u32 {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            0
        } else {
            d[y as usize * w + x as usize]
        }
    };
    for y in 0..h as isize {
        for x in 0..w as isize {
            let i = y as usize * w + x as usize;
            if d[i] == 0 {
                continue;
            }
            let m = (at(&d, x - 1, y) + 3)
                .min(at(&d, x, y - 1) + 3)
                .min(at(&d, x - 1, y - 1) + 4)
                .min(at(&d, x + 1, y - 1) + 4);
            d[i] = d[i].min(m);
        }
    }
    for y in (0..h as isize).rev() {
        for x in (0..w as isize).rev() {
            let i = y as usize * w + x as usize;
            if d[i] == 0 {
                continue;
            }
            let m = (at(&d, x + 1, y) + 3)
                .min(at(&d, x, y + 1) + 3)
                .min(at(&d, x + 1, y + 1) + 4)
                .min(at(&d, x - 1, y + 1) + 4);
            d[i] = d[i].min(m);
        }
    }
    d
}

/// The point of a track: read at `pixel`, deprojected there or along the anchor's ray.
fn make_point(
    pixel: (f64, f64),
    anchor: (f64, f64),
    depth_m: Option<f64>,
    source: PointSource,
    cfg: &LocateConfig,
    k: &Intrinsics,
    stats: &mut LocateStats,
) -> TargetPoint {
    let (u, v) = if cfg.deproject_at_anchor {
        anchor
    } else {
        pixel
    };
    match depth_m {
        Some(z) => TargetPoint {
            pixel,
            depth_m: z,
            xyz: k.deproject(u, v, z),
            source,
        },
        None => {
            stats.no_depth += 1;
            TargetPoint {
                pixel,
                depth_m: 0.0,
                xyz: [0.0; 3],
                source: PointSource::NoDepth,
            }
        }
    }
}

/// The pixel nearest to `p` inside the image.
fn clamp_pixel((u, v): (f64, f64), depth: &DepthImage) -> (f64, f64) {
    (
        u.clamp(0.0, (depth.width - 1) as f64),
        v.clamp(0.0, (depth.height - 1) as f64),
    )
}

/// The box clipped to the image.
fn clip_box(b: &BBox, depth: &DepthImage) -> BBox {
    let (w, h) = ((depth.width - 1) as f64, (depth.height - 1) as f64);
    BBox::new(
        b.x1.clamp(0.0, w),
        b.y1.clamp(0.0, h),
        b.x2.clamp(0.0, w),
        b.y2.clamp(0.0, h),
    )
}

/// The default tracking point of a box: `anchor` fractions of its size from its top-left corner.
fn anchor_of(b: &BBox, cfg: &LocateConfig) -> (f64, f64) {
    (
        b.x1 + cfg.anchor[0] * b.width(),
        b.y1 + cfg.anchor[1] * b.height(),
    )
}

/// The kept-offset pixel for a box, kept inside the box and the image.
fn offset_pixel(b: &BBox, dx: f64, dy: f64, cfg: &LocateConfig, depth: &DepthImage) -> (f64, f64) {
    let (cx, cy) = anchor_of(b, cfg);
    let (ox, oy) = if cfg.scale_offset {
        (dx * b.width(), dy * b.height())
    } else {
        (dx, dy)
    };
    let u = (cx + ox).clamp(b.x1, b.x2.max(b.x1));
    let v = (cy + oy).clamp(b.y1, b.y2.max(b.y1));
    clamp_pixel((u, v), depth)
}

/// A mask remembered from a track's last segmentation: which cells of a stride grid over its box
/// were on the mask, with the cells' positions as fractions of that box, so that the mask moves
/// and scales with the box on later frames.
#[derive(Debug, Clone)]
struct KeptMask {
    /// The frame it was segmented on.
    frame: u32,
    gw: usize,
    gh: usize,
    /// Fractions of the box width (per column) and height (per row) of the cells.
    fx: Vec<f64>,
    fy: Vec<f64>,
    cells: Vec<bool>,
}

impl KeptMask {
    /// The pixel of cell `(gx, gy)` in box `b`, inside the image.
    fn pixel(&self, b: &BBox, depth: &DepthImage, gx: usize, gy: usize) -> (usize, usize) {
        let u = (b.x1 + self.fx[gx] * b.width()).round();
        let v = (b.y1 + self.fy[gy] * b.height()).round();
        (
            u.clamp(0.0, (depth.width - 1) as f64) as usize,
            v.clamp(0.0, (depth.height - 1) as f64) as usize,
        )
    }
}

/// The fraction of the box's pixels (on the mask-stride grid) whose depth agrees with `target_m`
/// within the tolerance plus `drift_m`.
fn depth_fraction(
    depth: &DepthImage,
    bbox: &BBox,
    target_m: f64,
    drift_m: f64,
    cfg: &LocateConfig,
) -> f64 {
    let s = cfg.mask_stride.max(1) as usize;
    let (x0, y0) = (bbox.x1.ceil() as usize, bbox.y1.ceil() as usize);
    let (x1, y1) = (bbox.x2.floor() as usize, bbox.y2.floor() as usize);
    if x1 < x0 || y1 < y0 {
        return 0.0;
    }
    let (_, lo, hi) = raw_bounds(target_m, drift_m, depth, cfg);
    let (mut n, mut hit) = (0usize, 0usize);
    for y in (y0..=y1).step_by(s) {
        let row = &depth.data[y * depth.width as usize..];
        for &raw in row[x0..=x1].iter().step_by(s) {
            n += 1;
            hit += (raw as f64 >= lo && raw as f64 <= hi) as usize;
        }
    }
    hit as f64 / n.max(1) as f64
}

/// The target depth's bounds in raw depth units: `target_m` ± the agreement tolerance + `drift_m`.
fn raw_bounds(
    target_m: f64,
    drift_m: f64,
    depth: &DepthImage,
    cfg: &LocateConfig,
) -> (f64, f64, f64) {
    let tol = cfg.tolerance_m(target_m) + drift_m;
    let lo = ((target_m - tol) / depth.scale_m).max(1.0);
    let hi = (target_m + tol) / depth.scale_m;
    (tol, lo, hi)
}

/// Among the cells of a `gw x gh` grid whose raw depth (`raw_at`, `None` off the mask or without
/// depth) lies in `[lo, hi]`, the one farthest from any other cell and from the grid's edge, ties
/// going to the cell whose pixel (`pixel_of`) is nearest the anchor. Returns the cell.
fn deepest_cell(
    gw: usize,
    gh: usize,
    raw_at: impl Fn(usize, usize) -> Option<u16>,
    pixel_of: impl Fn(usize, usize) -> (usize, usize),
    (lo, hi): (f64, f64),
    anchor: (f64, f64),
) -> Option<(usize, usize)> {
    let ok: Vec<bool> = (0..gh)
        .flat_map(|gy| (0..gw).map(move |gx| (gx, gy)))
        .map(|(gx, gy)| raw_at(gx, gy).is_some_and(|r| (r as f64) >= lo && (r as f64) <= hi))
        .collect();
    if !ok.iter().any(|&b| b) {
        return None;
    }
    let dist = chamfer_distance(&ok, gw, gh);
    let (cx, cy) = anchor;
    let mut best: Option<(u32, f64, usize, usize)> = None;
    for gy in 0..gh {
        for gx in 0..gw {
            let n = dist[gy * gw + gx];
            if n == 0 {
                continue;
            }
            let (u, v) = pixel_of(gx, gy);
            let d2 = (u as f64 - cx).powi(2) + (v as f64 - cy).powi(2);
            let better = match best {
                None => true,
                Some((bn, bd2, _, _)) => n > bn || (n == bn && d2 < bd2),
            };
            if better {
                best = Some((n, d2, gx, gy));
            }
        }
    }
    best.map(|(_, _, gx, gy)| (gx, gy))
}

/// The depth at a chosen pixel: the robust reading when it agrees with the target, else the
/// pixel's own.
fn chosen_depth(
    depth: &DepthImage,
    (u, v): (usize, usize),
    target_m: f64,
    tol: f64,
    cfg: &LocateConfig,
) -> Option<f64> {
    let raw = depth.data[v * depth.width as usize + u];
    if raw == 0 {
        return None;
    }
    let raw_m = raw as f64 * depth.scale_m;
    Some(
        sample_depth(depth, u as f64, v as f64, cfg.window_radius, cfg.min_valid)
            .filter(|z| (z - target_m).abs() <= tol)
            .unwrap_or(raw_m),
    )
}

/// Chooses an unoccluded mask pixel whose depth is consistent with the target, and returns the
/// mask to remember for later frames.
///
/// The target depth is the point's last depth, or the median depth of the mask inside the box when
/// there is none (a track that never had depth); `drift_m` widens the tolerance for a target that
/// has been hidden a while. Among consistent pixels (scanned on a stride grid) the one farthest
/// from any inconsistent pixel and from the box's edge wins, ties going to the pixel nearest the
/// anchor: a point deep inside the visible part survives the occluder (or the target) moving on for
/// the most frames before it has to be found again.
#[allow(clippy::too_many_arguments)]
fn pick_mask_pixel(
    mask: &Mask,
    depth: &DepthImage,
    bbox: &BBox,
    anchor: (f64, f64),
    reference_m: Option<f64>,
    drift_m: f64,
    frame: u32,
    cfg: &LocateConfig,
) -> (Option<(f64, f64, f64)>, Option<KeptMask>) {
    let s = cfg.mask_stride.max(1) as usize;
    let (x0, y0) = (bbox.x1.ceil() as usize, bbox.y1.ceil() as usize);
    let (x1, y1) = (bbox.x2.floor() as usize, bbox.y2.floor() as usize);
    if x1 < x0 || y1 < y0 {
        return (None, None);
    }
    let gw = (x1 - x0) / s + 1;
    let gh = (y1 - y0) / s + 1;
    let width = depth.width as usize;
    let pixel_of = |gx: usize, gy: usize| (x0 + gx * s, y0 + gy * s);
    let raw_at = |gx: usize, gy: usize| -> Option<u16> {
        let i = (y0 + gy * s) * width + x0 + gx * s;
        (mask.data[i] != 0 && depth.data[i] != 0).then_some(depth.data[i])
    };
    let (bw, bh) = (bbox.width().max(1.0), bbox.height().max(1.0));
    let kept = KeptMask {
        frame,
        gw,
        gh,
        fx: (0..gw)
            .map(|gx| ((x0 + gx * s) as f64 - bbox.x1) / bw)
            .collect(),
        fy: (0..gh)
            .map(|gy| ((y0 + gy * s) as f64 - bbox.y1) / bh)
            .collect(),
        cells: (0..gh)
            .flat_map(|gy| (0..gw).map(move |gx| (gx, gy)))
            .map(|(gx, gy)| mask.data[(y0 + gy * s) * width + x0 + gx * s] != 0)
            .collect(),
    };
    let kept = kept.cells.iter().any(|&c| c).then_some(kept);

    let target_m = match reference_m {
        Some(z) => z,
        None => {
            let mut values: Vec<u16> = (0..gh)
                .flat_map(|gy| (0..gw).map(move |gx| (gx, gy)))
                .filter_map(|(gx, gy)| raw_at(gx, gy))
                .collect();
            if values.is_empty() {
                return (None, kept);
            }
            let mid = values.len() / 2;
            *values.select_nth_unstable(mid).1 as f64 * depth.scale_m
        }
    };
    let (tol, lo, hi) = raw_bounds(target_m, drift_m, depth, cfg);
    let pick = deepest_cell(gw, gh, raw_at, pixel_of, (lo, hi), anchor).and_then(|(gx, gy)| {
        let p = pixel_of(gx, gy);
        chosen_depth(depth, p, target_m, tol, cfg).map(|z| (p.0 as f64, p.1 as f64, z))
    });
    (pick, kept)
}

/// Finds the target again inside a remembered mask moved with the box: the deepest cell whose
/// current depth agrees with the target's. `None` when the whole remembered mask is covered.
fn reacquire(
    kept: &KeptMask,
    depth: &DepthImage,
    bbox: &BBox,
    anchor: (f64, f64),
    target_m: f64,
    drift_m: f64,
    cfg: &LocateConfig,
) -> Option<(f64, f64, f64)> {
    let width = depth.width as usize;
    let pixel_of = |gx: usize, gy: usize| kept.pixel(bbox, depth, gx, gy);
    let raw_at = |gx: usize, gy: usize| -> Option<u16> {
        if !kept.cells[gy * kept.gw + gx] {
            return None;
        }
        let (u, v) = pixel_of(gx, gy);
        let raw = depth.data[v * width + u];
        (raw != 0).then_some(raw)
    };
    let (tol, lo, hi) = raw_bounds(target_m, drift_m, depth, cfg);
    let (gx, gy) = deepest_cell(kept.gw, kept.gh, raw_at, pixel_of, (lo, hi), anchor)?;
    let p = pixel_of(gx, gy);
    chosen_depth(depth, p, target_m, tol, cfg).map(|z| (p.0 as f64, p.1 as f64, z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;

    use rotrack_occlusion_depth::{DepthJumpConfig, DepthJumpTrigger};

    const W: u32 = 160;
    const H: u32 = 120;
    const K: Intrinsics = Intrinsics {
        fx: 200.0,
        fy: 200.0,
        cx: 80.0,
        cy: 60.0,
    };

    /// A scene: wall at 5 m, the target's box at `target_m`, and optional rectangles in front.
    fn scene(
        target: &BBox,
        target_m: f64,
        occluders: &[(BBox, f64)],
        holes: &[BBox],
    ) -> DepthImage {
        let mut data = vec![5000u16; (W * H) as usize];
        let mut paint = |b: &BBox, raw: u16| {
            for y in b.y1 as u32..(b.y2 as u32).min(H) {
                for x in b.x1 as u32..(b.x2 as u32).min(W) {
                    data[(y * W + x) as usize] = raw;
                }
            }
        };
        paint(target, (target_m * 1000.0) as u16);
        for (b, z) in occluders {
            paint(b, (z * 1000.0) as u16);
        }
        for b in holes {
            paint(b, 0);
        }
        DepthImage {
            width: W,
            height: H,
            data,
            scale_m: 0.001,
        }
    }

    fn frame(index: u32, depth: DepthImage) -> Frame {
        Frame {
            index,
            width: W,
            height: H,
            depth: Some(Arc::new(depth)),
            intrinsics: Some(K),
            ..Default::default()
        }
    }

    fn track(frame: u32, bbox: BBox) -> TrackOutput {
        TrackOutput {
            frame,
            id: 7,
            bbox,
            score: 0.9,
            point: None,
        }
    }

    /// A segmenter that returns the box as the mask, counting calls and prompts.
    struct BoxSegmenter {
        calls: Arc<AtomicUsize>,
        prompts: Arc<AtomicUsize>,
    }

    impl Segmenter for BoxSegmenter {
        fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> Result<Vec<Mask>> {
            self.calls.fetch_add(1, Ordering::SeqCst);
            self.prompts.fetch_add(prompts.len(), Ordering::SeqCst);
            Ok(prompts
                .iter()
                .map(|p| {
                    let b = p.bbox.unwrap_or_default();
                    let mut data = vec![0u8; (frame.width * frame.height) as usize];
                    for y in b.y1 as u32..=b.y2 as u32 {
                        for x in b.x1 as u32..=b.x2 as u32 {
                            data[(y * frame.width + x) as usize] = 1;
                        }
                    }
                    Mask {
                        width: frame.width,
                        height: frame.height,
                        data,
                        score: 1.0,
                    }
                })
                .collect())
        }
        fn needs_color(&self) -> bool {
            false
        }
    }

    fn locator(with_segmenter: bool) -> (TargetLocator, Arc<AtomicUsize>) {
        let calls = Arc::new(AtomicUsize::new(0));
        let seg: Option<Box<dyn Segmenter>> = with_segmenter.then(|| {
            Box::new(BoxSegmenter {
                calls: calls.clone(),
                prompts: Arc::new(AtomicUsize::new(0)),
            }) as _
        });
        let occ = Box::new(DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap());
        (
            TargetLocator::new(LocateConfig::default(), Some(occ), seg).unwrap(),
            calls,
        )
    }

    const TARGET: BBox = BBox {
        x1: 60.0,
        y1: 30.0,
        x2: 100.0,
        y2: 100.0,
    };

    /// Locates the one track `TARGET` on frame `f` of `depth`: its point and the frame's stats.
    fn at(loc: &mut TargetLocator, f: u32, depth: DepthImage) -> (TargetPoint, LocateStats) {
        let mut t = [track(f, TARGET)];
        let st = loc.locate(&frame(f, depth), &mut t).unwrap();
        (t[0].point.unwrap(), st)
    }

    #[test]
    fn smooth_motion_never_triggers_and_stays_at_the_centre() {
        let (mut loc, calls) = locator(true);
        for f in 1..=20u32 {
            // Walks towards the camera by 3 cm per frame and sideways by one pixel.
            let b = BBox {
                x1: TARGET.x1 + f as f64,
                x2: TARGET.x2 + f as f64,
                ..TARGET
            };
            let z = 3.0 - 0.03 * f as f64;
            let mut tracks = [track(f, b)];
            let st = loc
                .locate(&frame(f, scene(&b, z, &[], &[])), &mut tracks)
                .unwrap();
            assert_eq!(st.triggers, 0, "frame {f}");
            let p = tracks[0].point.unwrap();
            assert_eq!(p.source, PointSource::Center);
            assert!(
                (p.depth_m - z).abs() < 0.002,
                "frame {f}: {} vs {z}",
                p.depth_m
            );
            let (cx, cy) = b.center();
            assert_eq!(p.pixel, (cx, cy));
            let expect = K.deproject(cx, cy, p.depth_m);
            assert!(p.xyz.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-12));
        }
        assert_eq!(calls.load(Ordering::SeqCst), 0);
    }

    #[test]
    fn jump_triggers_segmentation_keeps_the_offset_and_returns_to_the_centre() {
        let (mut loc, calls) = locator(true);
        // An occluder at 1.5 m covering the middle band of the target (at 3 m) from frame 3 to 6.
        let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
        let mut sources = Vec::new();
        for f in 1..=9u32 {
            let occ: Vec<_> = if (3..=6).contains(&f) {
                vec![(occluder, 1.5)]
            } else {
                vec![]
            };
            let mut tracks = [track(f, TARGET)];
            let st = loc
                .locate(&frame(f, scene(&TARGET, 3.0, &occ, &[])), &mut tracks)
                .unwrap();
            let p = tracks[0].point.unwrap();
            sources.push(p.source);
            if f == 3 {
                assert_eq!(st.triggers, 1);
                assert_eq!(st.segmenter_calls, 1);
            } else {
                assert_eq!(st.segmenter_calls, 0, "frame {f} should not segment");
            }
            // Whatever the state, the point is on the target, not on the occluder.
            assert!(
                (p.depth_m - 3.0).abs() < 0.01,
                "frame {f}: depth {} from {:?}",
                p.depth_m,
                p.source
            );
            if !occ.is_empty() {
                assert!(
                    p.pixel.1 < 50.0 || p.pixel.1 >= 80.0,
                    "frame {f}: point {:?} on the occluder",
                    p.pixel
                );
            }
        }
        use PointSource::*;
        assert_eq!(
            sources,
            [Center, Center, NewMask, KeptOffset, KeptOffset, KeptOffset, Center, Center, Center]
        );
        assert_eq!(calls.load(Ordering::SeqCst), 1);
        assert_eq!(loc.totals().returned_to_centre, 1);
    }

    #[test]
    fn zero_depth_triggers_and_finds_a_pixel_with_depth() {
        let (mut loc, calls) = locator(true);
        let hole = BBox::new(70.0, 55.0, 90.0, 75.0);
        let mut t1 = [track(1, TARGET)];
        loc.locate(&frame(1, scene(&TARGET, 2.0, &[], &[])), &mut t1)
            .unwrap();
        let mut t2 = [track(2, TARGET)];
        let st = loc
            .locate(&frame(2, scene(&TARGET, 2.0, &[], &[hole])), &mut t2)
            .unwrap();
        assert_eq!((st.triggers, st.segmenter_calls), (1, 1));
        let p = t2[0].point.unwrap();
        assert_eq!(p.source, PointSource::NewMask);
        assert!((p.depth_m - 2.0).abs() < 0.01);
        assert!(
            !(hole.x1..hole.x2).contains(&p.pixel.0) || !(hole.y1..hole.y2).contains(&p.pixel.1)
        );
        assert_eq!(calls.load(Ordering::SeqCst), 1);
    }

    #[test]
    fn without_a_segmenter_the_occluder_depth_is_reported() {
        let (mut loc, _) = locator(false);
        let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
        let mut t1 = [track(1, TARGET)];
        loc.locate(&frame(1, scene(&TARGET, 3.0, &[], &[])), &mut t1)
            .unwrap();
        let mut t2 = [track(2, TARGET)];
        let st = loc
            .locate(
                &frame(2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[])),
                &mut t2,
            )
            .unwrap();
        assert_eq!((st.triggers, st.segmenter_calls), (1, 0));
        let p = t2[0].point.unwrap();
        assert_eq!(p.source, PointSource::Center);
        assert!((p.depth_m - 1.5).abs() < 0.01);
    }

    #[test]
    fn all_prompts_of_a_frame_go_in_one_call() {
        let calls = Arc::new(AtomicUsize::new(0));
        let prompts = Arc::new(AtomicUsize::new(0));
        let seg = Box::new(BoxSegmenter {
            calls: calls.clone(),
            prompts: prompts.clone(),
        });
        let occ = Box::new(DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap());
        let mut loc = TargetLocator::new(LocateConfig::default(), Some(occ), Some(seg)).unwrap();
        let a = BBox::new(10.0, 20.0, 50.0, 100.0);
        let b = BBox::new(100.0, 20.0, 140.0, 100.0);
        let two = |f: u32| {
            [
                TrackOutput {
                    id: 1,
                    ..track(f, a)
                },
                TrackOutput {
                    id: 2,
                    ..track(f, b)
                },
            ]
        };
        let mut depth = scene(&a, 2.0, &[], &[]);
        let depth_b = scene(&b, 2.5, &[], &[]);
        for (i, v) in depth.data.iter_mut().enumerate() {
            *v = (*v).min(depth_b.data[i]);
        }
        let mut t = two(1);
        loc.locate(&frame(1, depth.clone()), &mut t).unwrap();
        // Zero depth across both centres, wider than the hole window.
        for y in 50..71 {
            for x in 0..W {
                depth.data[(y * W + x) as usize] = 0;
            }
        }
        let mut t = two(2);
        let st = loc.locate(&frame(2, depth), &mut t).unwrap();
        assert_eq!((st.triggers, st.segmenter_calls, st.prompts), (2, 1, 2));
        assert_eq!(calls.load(Ordering::SeqCst), 1);
        assert_eq!(prompts.load(Ordering::SeqCst), 2);
        assert!((t[0].point.unwrap().depth_m - 2.0).abs() < 0.01);
        assert!((t[1].point.unwrap().depth_m - 2.5).abs() < 0.01);
    }

    #[test]
    fn kept_offset_scales_with_the_box() {
        let (mut loc, _) = locator(true);
        let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
        at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
        let (p, _) = at(&mut loc, 2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[]));
        let (cx, cy) = TARGET.center();
        let rel = (
            (p.pixel.0 - cx) / TARGET.width(),
            (p.pixel.1 - cy) / TARGET.height(),
        );
        // The box doubles in size about the same centre: the offset doubles in pixels.
        let big = BBox::from_cxcywh(cx, cy, TARGET.width() * 2.0, TARGET.height() * 1.5);
        let big = BBox {
            y1: big.y1.max(0.0),
            y2: big.y2.min(119.0),
            ..big
        };
        let mut t = [track(3, big)];
        let occluder_big = BBox::new(0.0, 50.0, 160.0, 80.0);
        loc.locate(
            &frame(3, scene(&big, 3.0, &[(occluder_big, 1.5)], &[])),
            &mut t,
        )
        .unwrap();
        let q = t[0].point.unwrap();
        assert_eq!(q.source, PointSource::KeptOffset);
        let (bx, by) = big.center();
        assert!((q.pixel.0 - (bx + rel.0 * big.width())).abs() < 1e-9);
        assert!((q.pixel.1 - (by + rel.1 * big.height())).abs() < 1e-9);
    }

    #[test]
    fn a_fully_hidden_target_is_held_and_not_segmented() {
        let (mut loc, calls) = locator(true);
        // The occluder covers the whole box: no part of it reads the target's depth.
        let wall = BBox::new(50.0, 20.0, 110.0, 110.0);
        at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
        for f in 2..=16u32 {
            let mut t = [track(f, TARGET)];
            let st = loc
                .locate(&frame(f, scene(&TARGET, 3.0, &[(wall, 1.0)], &[])), &mut t)
                .unwrap();
            assert_eq!((st.triggers, st.hidden, st.held), (1, 1, 1), "frame {f}");
            // The target's last depth is held along the anchor's ray, not the wall's.
            let p = t[0].point.unwrap();
            assert_eq!(p.source, PointSource::Held);
            assert!((p.depth_m - 3.0).abs() < 0.01, "frame {f}: {}", p.depth_m);
            let (cx, cy) = TARGET.center();
            assert_eq!(p.xyz, K.deproject(cx, cy, p.depth_m));
        }
        assert_eq!(calls.load(Ordering::SeqCst), 0);
        // The wall leaves: the reading agrees with the held depth again.
        let mut t = [track(17, TARGET)];
        let st = loc
            .locate(&frame(17, scene(&TARGET, 3.0, &[], &[])), &mut t)
            .unwrap();
        assert_eq!((st.triggers, st.segmenter_calls), (0, 0));
        assert_eq!(t[0].point.unwrap().source, PointSource::Center);
        assert!((t[0].point.unwrap().depth_m - 3.0).abs() < 0.01);
    }

    /// A segmenter whose masks are always empty (the target is never found).
    struct EmptySegmenter(Arc<AtomicUsize>);

    impl Segmenter for EmptySegmenter {
        fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> Result<Vec<Mask>> {
            self.0.fetch_add(1, Ordering::SeqCst);
            Ok(prompts
                .iter()
                .map(|_| Mask {
                    width: frame.width,
                    height: frame.height,
                    data: vec![0; (frame.width * frame.height) as usize],
                    score: 0.0,
                })
                .collect())
        }
        fn needs_color(&self) -> bool {
            false
        }
    }

    #[test]
    fn failed_segmentations_hold_the_target_and_back_off() {
        let calls = Arc::new(AtomicUsize::new(0));
        let occ = Box::new(DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap());
        let cfg = LocateConfig {
            max_failures: 10,
            max_hold: 100,
            ..Default::default()
        };
        let mut loc = TargetLocator::new(
            cfg,
            Some(occ),
            Some(Box::new(EmptySegmenter(calls.clone()))),
        )
        .unwrap();
        // The occluder hides the middle band; the top of the target stays visible, so the
        // segmenter is worth running, but its masks never show the target.
        let band = BBox::new(40.0, 45.0, 120.0, 100.0);
        at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
        let mut segmented_on = Vec::new();
        for f in 2..=60u32 {
            let mut t = [track(f, TARGET)];
            let st = loc
                .locate(&frame(f, scene(&TARGET, 3.0, &[(band, 1.0)], &[])), &mut t)
                .unwrap();
            if st.segmenter_calls > 0 {
                segmented_on.push(f);
            }
            let p = t[0].point.unwrap();
            assert_eq!(p.source, PointSource::Held, "frame {f}");
            assert!((p.depth_m - 3.0).abs() < 0.01, "frame {f}: {}", p.depth_m);
        }
        // First try, then retries after 15, 30 and 60 frames.
        assert_eq!(segmented_on, [2, 17, 47]);
        assert_eq!(calls.load(Ordering::SeqCst), 3);
        assert_eq!(loc.totals().segment_failures, 3);
    }

    #[test]
    fn a_track_first_seen_behind_an_occluder_takes_the_target_depth_once_it_is_steady() {
        let (mut loc, calls) = locator(true);
        let pole = BBox::new(75.0, 0.0, 85.0, 120.0);
        let mut sources = Vec::new();
        for f in 1..=8u32 {
            // Frames 1-2: a pole at 1.2 m in front of the box centre; then it is gone.
            let occ: Vec<_> = if f <= 2 { vec![(pole, 1.2)] } else { vec![] };
            let (p, _) = at(&mut loc, f, scene(&TARGET, 3.0, &occ, &[]));
            sources.push((p.source, (p.depth_m * 10.0).round() / 10.0));
        }
        use PointSource::*;
        // Frames 3-4: the reading behind the first depth waits (held at the pole's depth, which
        // is all the track has seen); on the third steady frame it becomes the target's.
        assert_eq!(
            sources,
            [
                (Center, 1.2),
                (Center, 1.2),
                (Held, 1.2),
                (Held, 1.2),
                (Center, 3.0),
                (Center, 3.0),
                (Center, 3.0),
                (Center, 3.0)
            ]
        );
        assert_eq!(calls.load(Ordering::SeqCst), 0);
    }

    #[test]
    fn a_lost_kept_point_is_found_again_inside_the_remembered_mask() {
        let (mut loc, calls) = locator(true);
        at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
        // A panel slides from the right over the target, 4 px per frame, covering its centre
        // from frame 2 on.
        let mut kept = Vec::new();
        for f in 2..=6u32 {
            let x1 = 78.0 - 4.0 * (f - 2) as f64;
            let panel = BBox::new(x1, 0.0, 160.0, 120.0);
            let mut t = [track(f, TARGET)];
            let st = loc
                .locate(&frame(f, scene(&TARGET, 3.0, &[(panel, 1.0)], &[])), &mut t)
                .unwrap();
            let p = t[0].point.unwrap();
            assert!(
                p.pixel.0 < x1,
                "frame {f}: {:?} under the panel at {x1}",
                p.pixel
            );
            assert!((p.depth_m - 3.0).abs() < 0.01, "frame {f}: {}", p.depth_m);
            kept.push((p.source, st.segmenter_calls, st.reacquired));
        }
        assert_eq!(kept[0], (PointSource::NewMask, 1, 0));
        // Later frames: either the kept point is still clear, or it moved within the mask.
        assert!(kept[1..]
            .iter()
            .all(|&(s, c, _)| s == PointSource::KeptOffset && c == 0));
        assert!(loc.totals().reacquired >= 1, "{:?}", loc.totals());
        assert_eq!(calls.load(Ordering::SeqCst), 1);
    }

    #[test]
    fn a_small_hole_at_the_point_is_read_around() {
        let (mut loc, calls) = locator(true);
        let (cx, cy) = TARGET.center();
        // 5x5 zeros at the centre: the 5x5 window is empty, the wider window reads the target.
        let hole = BBox::new(cx - 2.0, cy - 2.0, cx + 3.0, cy + 3.0);
        at(&mut loc, 1, scene(&TARGET, 2.5, &[], &[]));
        let mut t = [track(2, TARGET)];
        let st = loc
            .locate(&frame(2, scene(&TARGET, 2.5, &[], &[hole])), &mut t)
            .unwrap();
        assert_eq!((st.triggers, st.segmenter_calls), (0, 0));
        let p = t[0].point.unwrap();
        assert_eq!(p.source, PointSource::Center);
        assert!((p.depth_m - 2.5).abs() < 0.01);
        assert_eq!(calls.load(Ordering::SeqCst), 0);
    }

    #[test]
    fn a_target_held_too_long_takes_the_reading() {
        let (mut loc, calls) = locator(true);
        at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
        // From frame 2 the whole box reads 1.5 m (the target itself came closer while the locator
        // took it for an occluder; further than the drift allowance): held for `max_hold` = 30
        // frames, then the reading is taken.
        let mut sources = Vec::new();
        for f in 2..=34u32 {
            let (p, _) = at(&mut loc, f, scene(&TARGET, 1.5, &[], &[]));
            sources.push((f, p.source, (p.depth_m * 10.0).round() / 10.0));
        }
        assert!(
            sources[..30]
                .iter()
                .all(|&(_, s, z)| s == PointSource::Held && z == 3.0),
            "{:?}",
            &sources[..30]
        );
        assert!(
            sources[30..]
                .iter()
                .all(|&(_, s, z)| s == PointSource::Center && z == 1.5),
            "{:?}",
            &sources[28..]
        );
        assert_eq!(calls.load(Ordering::SeqCst), 0);
    }

    #[test]
    fn chamfer_distance_grows_inwards() {
        // A 5x5 block of true cells: 3 at the border (one step from outside), 6, then 9 at the
        // centre.
        let ok = vec![true; 25];
        let d = chamfer_distance(&ok, 5, 5);
        assert_eq!(d[0], 3);
        assert_eq!(d[6], 6);
        assert_eq!(d[12], 9);
        let mut ok = vec![true; 25];
        ok[12] = false;
        let d = chamfer_distance(&ok, 5, 5);
        assert_eq!((d[12], d[7], d[6]), (0, 3, 4));
    }

    #[test]
    fn new_mask_points_are_deprojected_along_the_anchor_ray() {
        let (mut loc, _) = locator(true);
        let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
        at(&mut loc, 1, scene(&TARGET, 3.0, &[], &[]));
        let (p, _) = at(&mut loc, 2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[]));
        assert_eq!(p.source, PointSource::NewMask);
        let (cx, cy) = TARGET.center();
        let expect = K.deproject(cx, cy, p.depth_m);
        assert!(
            p.xyz.iter().zip(expect).all(|(a, b)| (a - b).abs() < 1e-12),
            "{:?} vs {expect:?}",
            p.xyz
        );
        assert_ne!(p.pixel, (cx, cy));
    }

    #[test]
    fn missing_depth_or_intrinsics_is_a_frame_error() {
        let (mut loc, _) = locator(true);
        let mut t = [track(4, TARGET)];
        let f = Frame {
            index: 4,
            width: W,
            height: H,
            intrinsics: Some(K),
            ..Default::default()
        };
        let msg = loc.locate(&f, &mut t).unwrap_err().to_string();
        assert!(msg.contains("frame 4") && msg.contains("depth"), "{msg}");
        let f = Frame {
            intrinsics: None,
            ..frame(5, scene(&TARGET, 2.0, &[], &[]))
        };
        let msg = loc.locate(&f, &mut t).unwrap_err().to_string();
        assert!(
            msg.contains("frame 5") && msg.contains("intrinsics"),
            "{msg}"
        );
    }
}
