//! The size prior: the depth range a track's box allows for a target of known physical height
//! (`[locate] target_height_m`), with a pinhole camera: a target `H` metres tall at depth `z`
//! spans `fy · H / z` pixels. With `[locate] target_min_width_m` the box's width bounds the depth
//! from below as well: a target no narrower than `W` metres at depth `z` spans at least
//! `fx · W / z` pixels.

use rotrack_core::{BBox, Intrinsics};

use crate::config::LocateConfig;

/// Boxes shorter than this many pixels give no prior (their height is mostly jitter).
const MIN_HEIGHT_PX: f64 = 8.0;

/// The depths a box allows for its target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SizeRange {
    /// The depth the box's height implies, metres.
    pub(crate) expected_m: f64,
    /// Nearest and farthest plausible depths, metres.
    pub(crate) near_m: f64,
    pub(crate) far_m: f64,
    /// The nearest possible depth (the box's width and the narrowest target part), metres; 0
    /// without the width bound. Nearer is ruled out, as farther than `far_m` is.
    pub(crate) min_m: f64,
}

impl SizeRange {
    /// The range of `bbox` in an image `image_height` pixels tall, or `None` when the prior is off
    /// or the box tells nothing (cut by the image's top or bottom edge, or too small).
    pub(crate) fn of(
        cfg: &LocateConfig,
        bbox: &BBox,
        k: &Intrinsics,
        image_height: u32,
    ) -> Option<SizeRange> {
        let h = bbox.height();
        let cut = bbox.y1 <= 1.0 || bbox.y2 >= image_height as f64 - 2.0;
        let usable = h.is_finite() && h >= MIN_HEIGHT_PX && k.fy.is_finite() && k.fy > 0.0;
        if cfg.target_height_m <= 0.0 || cut || !usable {
            return None;
        }
        let expected_m = k.fy * cfg.target_height_m / h;
        let f = 1.0 + cfg.size_tolerance;
        let w = bbox.width();
        let min_m = if cfg.target_min_width_m > 0.0 && w.is_finite() && w > 0.0 && k.fx > 0.0 {
            // Never above the height's own nearest: the width bound only rules out what no
            // target part could be.
            (k.fx * cfg.target_min_width_m / w).min(expected_m / f)
        } else {
            0.0
        };
        Some(SizeRange {
            expected_m,
            near_m: expected_m / f,
            far_m: expected_m * f,
            min_m,
        })
    }

    /// Whether a depth lies beyond the range: the target's box would be smaller than it is.
    pub(crate) fn too_far(&self, z_m: f64) -> bool {
        z_m > self.far_m
    }

    /// Whether the box rules a depth out: too far, or so near that the target would be narrower
    /// than `target_min_width_m`.
    pub(crate) fn ruled_out(&self, z_m: f64) -> bool {
        self.too_far(z_m) || z_m < self.min_m
    }

    /// Whether a depth lies inside the range.
    pub(crate) fn contains(&self, z_m: f64) -> bool {
        !self.too_far(z_m) && !self.too_near(z_m)
    }

    /// Whether a depth lies before the range: something nearer than the target, or a box that
    /// shrank to the target's visible part.
    pub(crate) fn too_near(&self, z_m: f64) -> bool {
        z_m < self.near_m
    }
}

/// Whether the box rules `z_m` out ([`SizeRange::ruled_out`]; false without a prior).
pub(crate) fn beyond(size: Option<SizeRange>, z_m: f64) -> bool {
    size.is_some_and(|s| s.ruled_out(z_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Intrinsics = Intrinsics {
        fx: 500.0,
        fy: 500.0,
        cx: 320.0,
        cy: 240.0,
    };

    fn cfg(h: f64) -> LocateConfig {
        LocateConfig {
            target_height_m: h,
            size_tolerance: 0.35,
            ..Default::default()
        }
    }

    #[test]
    fn a_box_implies_its_targets_depth() {
        // 1.75 m at 5 m spans 175 px with fy = 500.
        let b = BBox::from_tlwh(100.0, 100.0, 60.0, 175.0);
        let r = SizeRange::of(&cfg(1.75), &b, &K, 480).unwrap();
        assert!((r.expected_m - 5.0).abs() < 1e-12);
        assert!((r.far_m - 6.75).abs() < 1e-12 && (r.near_m - 5.0 / 1.35).abs() < 1e-12);
        assert!(r.too_far(7.0) && !r.too_far(6.5) && r.too_near(3.5) && !r.too_near(4.0));
        assert!(beyond(Some(r), 9.0) && !beyond(None, 9.0));
        // No width bound unless asked for.
        assert_eq!(r.min_m, 0.0);
        assert!(!beyond(Some(r), 0.5));
    }

    #[test]
    fn a_narrow_box_rules_out_a_near_depth() {
        // 20 px wide with fx = 500: a 0.15 m wide part is at least 3.75 m away.
        let b = BBox::from_tlwh(100.0, 100.0, 20.0, 125.0);
        let c = LocateConfig {
            target_min_width_m: 0.15,
            ..cfg(1.75)
        };
        let r = SizeRange::of(&c, &b, &K, 480).unwrap();
        assert!((r.min_m - 3.75).abs() < 1e-12);
        assert!(beyond(Some(r), 1.2) && !beyond(Some(r), 4.0) && !beyond(Some(r), 7.0));
        // A wide box: the bound stays under the height's nearest depth.
        let wide = BBox::from_tlwh(100.0, 100.0, 2.0, 125.0);
        let r = SizeRange::of(&c, &wide, &K, 480).unwrap();
        assert!((r.min_m - r.near_m).abs() < 1e-12);
    }

    #[test]
    fn no_prior_when_off_cut_or_tiny() {
        let b = BBox::from_tlwh(100.0, 100.0, 60.0, 175.0);
        assert!(SizeRange::of(&cfg(0.0), &b, &K, 480).is_none());
        let top = BBox::from_tlwh(100.0, 0.0, 60.0, 175.0);
        assert!(SizeRange::of(&cfg(1.75), &top, &K, 480).is_none());
        let bottom = BBox::from_tlwh(100.0, 400.0, 60.0, 79.0);
        assert!(SizeRange::of(&cfg(1.75), &bottom, &K, 480).is_none());
        let tiny = BBox::from_tlwh(100.0, 100.0, 3.0, 5.0);
        assert!(SizeRange::of(&cfg(1.75), &tiny, &K, 480).is_none());
    }
}
