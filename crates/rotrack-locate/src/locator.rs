//! The per-track tracking-point state machine.
//!
//! Each track's point is in one of two modes:
//! - **centre**: the box centre;
//! - **offset**: the box centre plus an offset found by segmentation (kept in box-relative units
//!   when `scale_offset`, so it stays on the same body part as the box grows or shrinks).
//!
//! Every frame the point's depth is read robustly and judged by the occlusion detector against the
//! point's depth on the previous frame. A trigger queues the track's box (plus, optionally, the
//! occluded point as a background point) for the segmenter; all prompts of a frame go to the
//! segmenter in one call, so a model computes its image embedding once. An unoccluded mask pixel
//! whose depth is consistent with the target becomes the new point and its offset is kept. In offset
//! mode, once the centre's depth agrees with the point's again, the point returns to the centre.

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
    /// After a segmentation that found no pixel agreeing with the target (it is hidden), wait this
    /// many frames before segmenting that track again, unless the reading changes (the occluder
    /// moved); the raw reading is reported meanwhile.
    pub retry_after: u32,
    /// After this many failed segmentations in a row, accept the current reading as the target's
    /// depth (the target itself moved rather than being occluded).
    pub max_failures: u32,
    /// Add the occluded point as a background prompt (it lies on the occluder or on the background).
    pub background_point: bool,
    /// Keep the offset in units of the box width and height (true) or in pixels (false).
    pub scale_offset: bool,
    /// Pixel stride when scanning a mask for candidate points.
    pub mask_stride: u32,
    /// Radius, in stride cells, of the neighbourhood used to prefer mask pixels far from the
    /// occluder's edge.
    pub interior_radius: u32,
    /// Forget a track's state after this many frames without it.
    pub forget_after: u32,
}

impl Default for LocateConfig {
    fn default() -> Self {
        LocateConfig {
            anchor: [0.5, 0.5],
            deproject_at_anchor: true,
            window_radius: 2,
            min_valid: 3,
            agree_m: 0.15,
            noise_sigma_at_1m: 0.004,
            noise_sigmas: 2.0,
            retry_after: 15,
            max_failures: 3,
            background_point: true,
            scale_offset: true,
            mask_stride: 2,
            interior_radius: 3,
            forget_after: 30,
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
    /// Masks with no pixel consistent with the target (the centre reading was taken instead).
    pub segment_failures: usize,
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

#[derive(Debug, Clone, Copy)]
struct PointState {
    mode: Mode,
    /// Depth of the tracking point on the last frame it had one.
    reference_m: Option<f64>,
    last_seen: u32,
    /// Failed segmentations in a row.
    failures: u32,
    /// No segmentation for this track before this frame...
    retry_at: u32,
    /// ...unless the reading moves away from the one that failed (the occluder moved).
    failed_reading_m: Option<f64>,
}

impl PointState {
    fn new(frame: u32) -> Self {
        PointState {
            mode: Mode::Center,
            reference_m: None,
            last_seen: frame,
            failures: 0,
            retry_at: 0,
            failed_reading_m: None,
        }
    }
}

/// A track waiting for its mask.
struct Pending {
    track: usize,
    pixel: (f64, f64),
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
                if self.config.background_point && p.depth_m.is_some() {
                    prompt.background.push(p.pixel);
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
                self.resolve(frame.index, track, mask, depth, &intrinsics, &mut stats);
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
        let sample =
            |(u, v): (f64, f64)| sample_depth(depth, u, v, cfg.window_radius, cfg.min_valid);
        let state = self
            .states
            .entry(track.id)
            .or_insert_with(|| PointState::new(frame));
        state.last_seen = frame;
        let centre = clamp_pixel(anchor_of(&track.bbox, cfg), depth);
        let centre_m = sample(centre);

        let (mut pixel, mut depth_m, mut source) = (centre, centre_m, PointSource::Center);
        if let Mode::Offset { dx, dy } = state.mode {
            let p = offset_pixel(&track.bbox, dx, dy, cfg, depth);
            let p_m = sample(p);
            let point_m = p_m.or(state.reference_m);
            let agrees = matches!((centre_m, point_m), (Some(c), Some(t)) if (c - t).abs() <= cfg.tolerance_m(t));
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
        let triggered = verdict.is_triggered();
        if triggered {
            stats.triggers += 1;
            tracing::debug!(frame, track = track.id, ?verdict, ?source, previous = ?state.reference_m, current = ?depth_m, "occlusion trigger");
            let moved = match (state.failed_reading_m, depth_m) {
                // Only a reading behind the failed one says the occluder moved off the point.
                (Some(f), Some(d)) => d - f > cfg.tolerance_m(f),
                _ => true,
            };
            if self.segmenter.is_some() && (frame >= state.retry_at || moved) {
                return Some(Pending {
                    track: 0,
                    pixel,
                    depth_m,
                });
            }
        }
        // No trigger, or no segmenter to act on it: report the reading as it is. While waiting to
        // retry a failed segmentation, keep the target's last depth as the reference so that the
        // occluder's depth does not become the target's.
        track.point = Some(make_point(pixel, centre, depth_m, source, cfg, k, stats));
        let waiting = triggered && self.segmenter.is_some();
        if depth_m.is_some() && !waiting {
            state.reference_m = depth_m;
        }
        None
    }

    /// Picks the new point from a mask, or falls back to the occluded reading.
    #[allow(clippy::too_many_arguments)]
    fn resolve(
        &mut self,
        frame: u32,
        track: &mut TrackOutput,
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
        match pick_mask_pixel(
            mask,
            depth,
            &bbox,
            anchor_of(&track.bbox, cfg),
            state.reference_m,
            cfg,
        ) {
            Some((u, v, z)) => {
                let (cx, cy) = anchor_of(&track.bbox, cfg);
                let (w, h) = (track.bbox.width().max(1.0), track.bbox.height().max(1.0));
                state.mode = if cfg.scale_offset {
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
                state.reference_m = Some(z);
                state.failures = 0;
                state.failed_reading_m = None;
                stats.new_mask += 1;
                let anchor = clamp_pixel((cx, cy), depth);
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
                // Report the reading at the centre; retry later with the target's depth kept,
                // and after `max_failures` in a row take the reading as the target's new depth.
                stats.segment_failures += 1;
                state.failures += 1;
                tracing::debug!(frame, track = track.id, reference = ?state.reference_m, failures = state.failures, "no mask pixel agrees with the target");
                let centre = clamp_pixel(anchor_of(&track.bbox, cfg), depth);
                let centre_m =
                    sample_depth(depth, centre.0, centre.1, cfg.window_radius, cfg.min_valid);
                state.mode = Mode::Center;
                if state.failures >= cfg.max_failures.max(1) {
                    tracing::debug!(
                        frame,
                        track = track.id,
                        "segmentation failed {} times; taking the centre's depth",
                        state.failures
                    );
                    state.failures = 0;
                    if centre_m.is_some() {
                        state.reference_m = centre_m;
                    }
                } else {
                    state.retry_at = frame + cfg.retry_after;
                    state.failed_reading_m = centre_m;
                }
                track.point = Some(make_point(
                    centre,
                    centre,
                    centre_m,
                    PointSource::Center,
                    cfg,
                    k,
                    stats,
                ));
            }
        }
    }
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

/// Chooses an unoccluded mask pixel whose depth is consistent with the target.
///
/// The target depth is the point's last depth, or the median depth of the mask inside the box when
/// there is none (a track that never had depth). Among consistent pixels (scanned on a stride grid)
/// the one with the most consistent neighbours wins, ties going to the pixel nearest the anchor:
/// a point deep inside the visible part survives the occluder moving a little further.
fn pick_mask_pixel(
    mask: &Mask,
    depth: &DepthImage,
    bbox: &BBox,
    anchor: (f64, f64),
    reference_m: Option<f64>,
    cfg: &LocateConfig,
) -> Option<(f64, f64, f64)> {
    let s = cfg.mask_stride.max(1) as usize;
    let (x0, y0) = (bbox.x1.ceil() as usize, bbox.y1.ceil() as usize);
    let (x1, y1) = (bbox.x2.floor() as usize, bbox.y2.floor() as usize);
    if x1 < x0 || y1 < y0 {
        return None;
    }
    let gw = (x1 - x0) / s + 1;
    let gh = (y1 - y0) / s + 1;
    let width = depth.width as usize;
    let raw_at = |gx: usize, gy: usize| -> Option<u16> {
        let i = (y0 + gy * s) * width + x0 + gx * s;
        (mask.data[i] != 0 && depth.data[i] != 0).then_some(depth.data[i])
    };

    let target_m = match reference_m {
        Some(z) => z,
        None => {
            let mut values: Vec<u16> = (0..gh)
                .flat_map(|gy| (0..gw).map(move |gx| (gx, gy)))
                .filter_map(|(gx, gy)| raw_at(gx, gy))
                .collect();
            if values.is_empty() {
                return None;
            }
            let mid = values.len() / 2;
            *values.select_nth_unstable(mid).1 as f64 * depth.scale_m
        }
    };
    let tol = cfg.tolerance_m(target_m);
    let lo = ((target_m - tol) / depth.scale_m).max(1.0);
    let hi = (target_m + tol) / depth.scale_m;

    // Consistent cells, and their summed-area table with one row and column of padding.
    let ok: Vec<bool> = (0..gh)
        .flat_map(|gy| (0..gw).map(move |gx| (gx, gy)))
        .map(|(gx, gy)| raw_at(gx, gy).is_some_and(|r| (r as f64) >= lo && (r as f64) <= hi))
        .collect();
    if !ok.iter().any(|&b| b) {
        return None;
    }
    let mut sat = vec![0u32; (gw + 1) * (gh + 1)];
    for gy in 0..gh {
        let mut row_sum = 0u32;
        for gx in 0..gw {
            row_sum += ok[gy * gw + gx] as u32;
            sat[(gy + 1) * (gw + 1) + gx + 1] = sat[gy * (gw + 1) + gx + 1] + row_sum;
        }
    }
    let r = cfg.interior_radius as usize;
    let count = |gx: usize, gy: usize| -> u32 {
        let (ax, ay) = (gx.saturating_sub(r), gy.saturating_sub(r));
        let (bx, by) = ((gx + r + 1).min(gw), (gy + r + 1).min(gh));
        sat[by * (gw + 1) + bx] + sat[ay * (gw + 1) + ax]
            - sat[ay * (gw + 1) + bx]
            - sat[by * (gw + 1) + ax]
    };
    let (cx, cy) = anchor;
    let mut best: Option<(u32, f64, usize, usize)> = None;
    for gy in 0..gh {
        for gx in 0..gw {
            if !ok[gy * gw + gx] {
                continue;
            }
            let n = count(gx, gy);
            let (u, v) = ((x0 + gx * s) as f64, (y0 + gy * s) as f64);
            let d2 = (u - cx).powi(2) + (v - cy).powi(2);
            let better = match best {
                None => true,
                Some((bn, bd2, _, _)) => n > bn || (n == bn && d2 < bd2),
            };
            if better {
                best = Some((n, d2, gx, gy));
            }
        }
    }
    let (_, _, gx, gy) = best?;
    let (u, v) = ((x0 + gx * s) as f64, (y0 + gy * s) as f64);
    let raw_m = raw_at(gx, gy)? as f64 * depth.scale_m;
    // The robust reading when it agrees with the surface we picked, else the pixel's own.
    let z = sample_depth(depth, u, v, cfg.window_radius, cfg.min_valid)
        .filter(|z| (z - target_m).abs() <= tol)
        .unwrap_or(raw_m);
    Some((u, v, z))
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
        // Zero depth across both centres.
        for y in 55..65 {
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
        let mut t = [track(1, TARGET)];
        loc.locate(&frame(1, scene(&TARGET, 3.0, &[], &[])), &mut t)
            .unwrap();
        let mut t = [track(2, TARGET)];
        loc.locate(
            &frame(2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[])),
            &mut t,
        )
        .unwrap();
        let p = t[0].point.unwrap();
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
    fn a_fully_hidden_target_is_not_segmented_every_frame() {
        let (mut loc, calls) = locator(true);
        // The occluder covers the whole box: no mask pixel can agree with the target.
        let wall = BBox::new(50.0, 20.0, 110.0, 110.0);
        let mut t = [track(1, TARGET)];
        loc.locate(&frame(1, scene(&TARGET, 3.0, &[], &[])), &mut t)
            .unwrap();
        for f in 2..=16u32 {
            let mut t = [track(f, TARGET)];
            loc.locate(&frame(f, scene(&TARGET, 3.0, &[(wall, 1.0)], &[])), &mut t)
                .unwrap();
            // The raw (occluder) reading is reported meanwhile.
            assert!((t[0].point.unwrap().depth_m - 1.0).abs() < 0.01);
        }
        // One try at frame 2, one retry after `retry_after` = 15 frames (frame 17 not reached).
        assert_eq!(calls.load(Ordering::SeqCst), 1);
        assert_eq!(loc.totals().segment_failures, 1);
        // The occluder leaves: the reading agrees with the kept depth again, no segmentation.
        let mut t = [track(17, TARGET)];
        let st = loc
            .locate(&frame(17, scene(&TARGET, 3.0, &[], &[])), &mut t)
            .unwrap();
        assert_eq!((st.triggers, st.segmenter_calls), (0, 0));
        assert!((t[0].point.unwrap().depth_m - 3.0).abs() < 0.01);
    }

    #[test]
    fn new_mask_points_are_deprojected_along_the_anchor_ray() {
        let (mut loc, _) = locator(true);
        let occluder = BBox::new(40.0, 50.0, 120.0, 80.0);
        let mut t = [track(1, TARGET)];
        loc.locate(&frame(1, scene(&TARGET, 3.0, &[], &[])), &mut t)
            .unwrap();
        let mut t = [track(2, TARGET)];
        loc.locate(
            &frame(2, scene(&TARGET, 3.0, &[(occluder, 1.5)], &[])),
            &mut t,
        )
        .unwrap();
        let p = t[0].point.unwrap();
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
