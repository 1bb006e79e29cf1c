//! Depth layers of a box: where a new track's target most likely is when its anchor does not
//! settle it. A layer is the set of the box's pixels (on the mask-stride grid) within the
//! agreement tolerance of one depth; its score is its share of the box, times the share of the
//! bands just outside the box (its sides and top) that do not continue it (a surface that goes on
//! beyond the box is a wall behind the target or a panel in front, not the target; parts of the
//! bands that read nearer hide what lies beyond and do not count), times how well that depth fits
//! the box's size prior (a Gaussian in log depth whose 2σ is the prior's tolerance).

use rotrack_core::{BBox, DepthImage, DepthNoise};

use crate::config::LocateConfig;
use crate::size::SizeRange;

/// One layer of a box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Layer {
    /// The median depth of the layer's pixels, metres.
    pub(crate) depth_m: f64,
    /// Its share of the box's grid pixels, times the share of the bands around the box that are
    /// not at its depth, times the size prior's weight of `depth_m`.
    pub(crate) score: f64,
}

/// The depths of a box's pixels on the mask-stride grid, in metres, sorted, and the number of
/// grid pixels (with and without depth).
pub(crate) struct BoxDepths {
    values: Vec<f64>,
    total: usize,
    /// The depths, sorted, of the bands just outside the box's sides and top ([`RING`]; not
    /// below it, where the floor meets the target's feet at the target's depth).
    ring: Vec<f64>,
}

/// The width of the bands around a box that [`BoxDepths`] reads, as a fraction of the box's
/// width (at least two grid steps).
const RING: f64 = 0.15;

impl BoxDepths {
    /// The depths of `bbox` (clipped to the image) on the grid of `cfg.mask_stride`.
    pub(crate) fn of(depth: &DepthImage, bbox: &BBox, cfg: &LocateConfig) -> BoxDepths {
        let s = cfg.mask_stride.max(1) as usize;
        if depth.width == 0 || depth.height == 0 {
            return BoxDepths {
                values: Vec::new(),
                total: 0,
                ring: Vec::new(),
            };
        }
        let (x0, y0) = (
            bbox.x1.max(0.0).ceil() as usize,
            bbox.y1.max(0.0).ceil() as usize,
        );
        let x1 = (bbox.x2.floor().max(0.0) as usize).min(depth.width as usize - 1);
        let y1 = (bbox.y2.floor().max(0.0) as usize).min(depth.height as usize - 1);
        let mut values = Vec::new();
        let mut total = 0;
        if x1 >= x0 && y1 >= y0 {
            for y in (y0..=y1).step_by(s) {
                let row = &depth.data[y * depth.width as usize..];
                for &raw in row[x0..=x1].iter().step_by(s) {
                    total += 1;
                    if raw != 0 {
                        values.push(raw as f64 * depth.scale_m);
                    }
                }
            }
        }
        values.sort_by(f64::total_cmp);
        let mut ring = Vec::new();
        if x1 >= x0 && y1 >= y0 {
            let band = ((RING * (x1 - x0) as f64) as usize).max(2 * s);
            let (w, h) = (depth.width as usize, depth.height as usize);
            let (bx0, by0) = (x0.saturating_sub(band), y0.saturating_sub(band));
            let bx1 = (x1 + band).min(w - 1);
            for y in (by0..=y1.min(h - 1)).step_by(s) {
                for x in (bx0..=bx1).step_by(s) {
                    let inside = (x0..=x1).contains(&x) && y >= y0;
                    let raw = depth.data[y * w + x];
                    if !inside && raw != 0 {
                        ring.push(raw as f64 * depth.scale_m);
                    }
                }
            }
        }
        ring.sort_by(f64::total_cmp);
        BoxDepths {
            values,
            total,
            ring,
        }
    }

    /// How much a surface at `z_m` continues beyond the box (a wall behind the target, a panel
    /// in front of it), which the target, an object inside its box, does not: the share of the
    /// ring's readings within `tol` of `z_m` among those not nearer (where something nearer
    /// covers the ring, a surface at `z_m` could not show there). 0 when none is that far.
    fn beyond_share(&self, z_m: f64, tol: f64) -> f64 {
        let a = self.ring.partition_point(|&v| v < z_m - tol);
        let b = self.ring.partition_point(|&v| v <= z_m + tol);
        let seen = self.ring.len() - a;
        if seen == 0 {
            return 0.0;
        }
        (b - a) as f64 / seen as f64
    }

    /// The layer around `z_m`: its median depth and score. `None` when no pixel is within the
    /// tolerance of `z_m`.
    pub(crate) fn layer_at(
        &self,
        z_m: f64,
        size: &SizeRange,
        cfg: &LocateConfig,
        noise: &DepthNoise,
    ) -> Option<Layer> {
        let tol = cfg.tolerance_m(z_m, noise);
        let a = self.values.partition_point(|&v| v < z_m - tol);
        let b = self.values.partition_point(|&v| v <= z_m + tol);
        if b <= a {
            return None;
        }
        let depth_m = self.values[a + (b - a) / 2];
        let share = (b - a) as f64 / self.total.max(1) as f64;
        let inside = 1.0 - self.beyond_share(depth_m, tol);
        Some(Layer {
            depth_m,
            score: share * inside * prior_weight(depth_m, size, cfg),
        })
    }

    /// The best-scoring layer whose depth lies in `[lo_m, hi_m]` (candidates: every few of the
    /// sorted depths there). `None` when no pixel lies in the range.
    pub(crate) fn best_in(
        &self,
        (lo_m, hi_m): (f64, f64),
        size: &SizeRange,
        cfg: &LocateConfig,
        noise: &DepthNoise,
    ) -> Option<Layer> {
        let a = self.values.partition_point(|&v| v < lo_m);
        let b = self.values.partition_point(|&v| v <= hi_m);
        let step = ((b.saturating_sub(a)) / 64).max(1);
        (a..b)
            .step_by(step)
            .filter_map(|i| self.layer_at(self.values[i], size, cfg, noise))
            .filter(|l| (lo_m..=hi_m).contains(&l.depth_m))
            .max_by(|x, y| x.score.total_cmp(&y.score))
    }
}

/// How well a depth fits the box's size prior: 1 at the depth the box implies, e^-2 at the edge
/// of the prior's range.
fn prior_weight(z_m: f64, size: &SizeRange, cfg: &LocateConfig) -> f64 {
    let sigma = 0.5 * (1.0 + cfg.size_tolerance).ln().max(1e-6);
    let d = (z_m / size.expected_m).ln() / sigma;
    (-0.5 * d * d).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::Intrinsics;

    fn noise() -> DepthNoise {
        DepthNoise::default()
    }

    /// The size prior for people, on the full-resolution grid.
    fn people() -> LocateConfig {
        LocateConfig {
            target_height_m: 1.75,
            mask_stride: 1,
            ..Default::default()
        }
    }

    /// A camera whose 1.75 m spans 100 px at 4.99 m, with its principal point at `(cx, cy)`.
    fn camera(cx: f64, cy: f64) -> Intrinsics {
        Intrinsics {
            fx: 285.0,
            fy: 285.0,
            cx,
            cy,
        }
    }

    #[test]
    fn the_layer_that_fits_the_box_wins_over_a_larger_one_that_does_not() {
        // A 40 x 100 box: the left 60% at 3.0 m (an occluder), the right 40% at 5.0 m.
        let depth = painted(40, 100, 5.0, &[(0, 24, 0, 100, 3.0)]);
        let (cfg, k) = (people(), camera(20.0, 50.0));
        // 1.75 m spans 100 px at 4.99 m.
        let b = BBox::from_tlwh(0.0, 0.0, 39.0, 99.0);
        let size = SizeRange::of(&cfg, &BBox::from_tlwh(0.0, 10.0, 39.0, 100.0), &k, 480).unwrap();
        let d = BoxDepths::of(&depth, &b, &cfg);
        let best = d.best_in((0.5, 9.0), &size, &cfg, &noise()).unwrap();
        assert!((best.depth_m - 5.0).abs() < 1e-9, "{best:?}");
        let occluder = d.layer_at(3.0, &size, &cfg, &noise()).unwrap();
        assert!(occluder.score < 0.1 * best.score, "{occluder:?} {best:?}");
        assert!(d.layer_at(7.0, &size, &cfg, &noise()).is_none());
        // A box off the image, and an empty image: no layers, no panic.
        let off = BBox::from_tlwh(500.0, 500.0, 10.0, 10.0);
        let none = BoxDepths::of(&depth, &off, &cfg);
        assert!(none.best_in((0.5, 9.0), &size, &cfg, &noise()).is_none());
        let empty = DepthImage {
            width: 0,
            height: 0,
            data: Vec::new(),
            scale_m: 0.001,
        };
        assert!(BoxDepths::of(&empty, &b, &cfg)
            .best_in((0.5, 9.0), &size, &cfg, &noise())
            .is_none());
    }

    /// A depth image `w` x `h` at `wall_m`, with each `(x0, x1, y0, y1, depth)` painted over it.
    fn painted(w: u32, h: u32, wall_m: f64, rects: &[(u32, u32, u32, u32, f64)]) -> DepthImage {
        let mut data = vec![(wall_m * 1000.0) as u16; (w * h) as usize];
        for &(x0, x1, y0, y1, z) in rects {
            for y in y0..y1 {
                for x in x0..x1 {
                    data[(y * w + x) as usize] = (z * 1000.0) as u16;
                }
            }
        }
        DepthImage {
            width: w,
            height: h,
            data,
            scale_m: 0.001,
        }
    }

    #[test]
    fn a_surface_that_continues_beyond_the_box_is_not_its_target() {
        // A 40 x 100 box at columns 40-79 of a 120 x 140 image: its middle 16 columns at 4.0 m
        // (the person), the rest at 5.0 m, which fits the box's size prior better and fills more
        // of it, but is the wall behind: it continues on both sides of the box and above it.
        let (cfg, k) = (people(), camera(60.0, 70.0));
        let b = BBox::from_tlwh(40.0, 20.0, 39.0, 99.0);
        let size = SizeRange::of(&cfg, &b, &k, 140).unwrap();
        let wall = painted(120, 140, 5.0, &[(52, 68, 20, 120, 4.0)]);
        let d = BoxDepths::of(&wall, &b, &cfg);
        let best = d.best_in((0.5, 9.0), &size, &cfg, &noise()).unwrap();
        assert!((best.depth_m - 4.0).abs() < 1e-9, "{best:?}");
        // The same 5.0 m surface ending at the box's edges (beyond them: a far wall at 9 m) is
        // another object in the box, and its larger, better-fitting layer wins.
        let object = painted(
            120,
            140,
            9.0,
            &[(40, 80, 20, 120, 5.0), (52, 68, 20, 120, 4.0)],
        );
        let d = BoxDepths::of(&object, &b, &cfg);
        let best = d.best_in((0.5, 9.0), &size, &cfg, &noise()).unwrap();
        assert!((best.depth_m - 5.0).abs() < 1e-9, "{best:?}");
        // Something nearer over the ring hides what lies beyond it, and does not count: the wall
        // showing only right of the box (a 3.0 m occluder covers the left band and the top) is
        // still the wall.
        let covered = painted(
            120,
            140,
            5.0,
            &[
                (0, 40, 0, 140, 3.0),
                (0, 120, 0, 20, 3.0),
                (52, 68, 20, 120, 4.0),
            ],
        );
        let d = BoxDepths::of(&covered, &b, &cfg);
        let best = d.best_in((3.5, 9.0), &size, &cfg, &noise()).unwrap();
        assert!((best.depth_m - 4.0).abs() < 1e-9, "{best:?}");
    }
}
