//! Mask geometry: choosing the tracking pixel on a new mask, remembering a mask in box-relative
//! cells so it moves with the box, finding the target again inside it, and how much of a box still
//! reads the target's depth.

use rotrack_core::{BBox, DepthImage, DepthNoise, Mask};

use crate::config::LocateConfig;

/// Chamfer distance (3 per axis step, 4 per diagonal step) of every cell of a `w x h` grid to the
/// nearest `false` cell, the cells outside the grid counting as `false`; 0 on `false` cells.
pub(crate) fn chamfer_distance(ok: &[bool], w: usize, h: usize) -> Vec<u32> {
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

/// A mask remembered from a track's last segmentation: which cells of a stride grid over its box
/// were on the mask, with the cells' positions as fractions of that box, so that the mask moves
/// and scales with the box on later frames.
#[derive(Debug, Clone)]
pub(crate) struct KeptMask {
    /// The frame it was segmented on.
    pub(crate) frame: u32,
    gw: usize,
    gh: usize,
    /// Fractions of the box width (per column) and height (per row) of the cells.
    fx: Vec<f64>,
    fy: Vec<f64>,
    cells: Vec<bool>,
}

impl KeptMask {
    /// The cells of `bbox` on the stride grid, each on the mask where `on(x, y)` holds for its
    /// pixel; `None` for an empty box.
    pub(crate) fn over_box(
        bbox: &BBox,
        frame: u32,
        stride: u32,
        on: impl Fn(usize, usize) -> bool,
    ) -> Option<Self> {
        let s = stride.max(1) as usize;
        let (x0, y0) = (bbox.x1.ceil() as usize, bbox.y1.ceil() as usize);
        let (x1, y1) = (bbox.x2.floor() as usize, bbox.y2.floor() as usize);
        if x1 < x0 || y1 < y0 {
            return None;
        }
        let (gw, gh) = ((x1 - x0) / s + 1, (y1 - y0) / s + 1);
        let (bw, bh) = (bbox.width().max(1.0), bbox.height().max(1.0));
        Some(KeptMask {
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
                .map(|(gx, gy)| on(x0 + gx * s, y0 + gy * s))
                .collect(),
        })
    }

    /// Every cell of `bbox` (a mask that is the whole box), or `None` for an empty box.
    pub(crate) fn whole_box(bbox: &BBox, frame: u32, stride: u32) -> Option<Self> {
        Self::over_box(bbox, frame, stride, |_, _| true)
    }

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
pub(crate) fn depth_fraction(
    depth: &DepthImage,
    bbox: &BBox,
    target_m: f64,
    drift_m: f64,
    cfg: &LocateConfig,
    noise: &DepthNoise,
) -> f64 {
    let s = cfg.mask_stride.max(1) as usize;
    let (x0, y0) = (bbox.x1.ceil() as usize, bbox.y1.ceil() as usize);
    let (x1, y1) = (bbox.x2.floor() as usize, bbox.y2.floor() as usize);
    if x1 < x0 || y1 < y0 {
        return 0.0;
    }
    let (_, lo, hi) = raw_bounds(target_m, drift_m, depth, cfg, noise);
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
    noise: &DepthNoise,
) -> (f64, f64, f64) {
    let tol = cfg.tolerance_m(target_m, noise) + drift_m;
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
        depth
            .window_median_m(u as f64, v as f64, cfg.window_radius, cfg.min_valid)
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
pub(crate) fn pick_mask_pixel(
    mask: &Mask,
    depth: &DepthImage,
    bbox: &BBox,
    anchor: (f64, f64),
    reference_m: Option<f64>,
    drift_m: f64,
    frame: u32,
    cfg: &LocateConfig,
    noise: &DepthNoise,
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
    let kept = KeptMask::over_box(bbox, frame, cfg.mask_stride, |x, y| {
        mask.data[y * width + x] != 0
    })
    .filter(|k| k.cells.iter().any(|&c| c));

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
    let (tol, lo, hi) = raw_bounds(target_m, drift_m, depth, cfg, noise);
    let pick = deepest_cell(gw, gh, raw_at, pixel_of, (lo, hi), anchor).and_then(|(gx, gy)| {
        let p = pixel_of(gx, gy);
        chosen_depth(depth, p, target_m, tol, cfg).map(|z| (p.0 as f64, p.1 as f64, z))
    });
    (pick, kept)
}

/// Finds the target again inside a remembered mask moved with the box: the deepest cell whose
/// current depth agrees with the target's. `None` when the whole remembered mask is covered.
#[allow(clippy::too_many_arguments)]
pub(crate) fn reacquire(
    kept: &KeptMask,
    depth: &DepthImage,
    bbox: &BBox,
    anchor: (f64, f64),
    target_m: f64,
    drift_m: f64,
    cfg: &LocateConfig,
    noise: &DepthNoise,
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
    let (tol, lo, hi) = raw_bounds(target_m, drift_m, depth, cfg, noise);
    let (gx, gy) = deepest_cell(kept.gw, kept.gh, raw_at, pixel_of, (lo, hi), anchor)?;
    let p = pixel_of(gx, gy);
    chosen_depth(depth, p, target_m, tol, cfg).map(|z| (p.0 as f64, p.1 as f64, z))
}

/// The fewest remembered-mask cells at a depth that make a layer ([`body_depth`]).
const LAYER_MIN_CELLS: usize = 5;

/// The depth a point read off the anchor at depth `z_m` stands for: with `layer_depth`, the
/// remembered mask's layer at `z_m` ([`layer_depth`], with the count of its cells) when it has
/// enough cells, else `z_m` itself; as the anchor's surface ([`LocateConfig::anchor_surface`]).
pub(crate) fn body_depth(
    cfg: &LocateConfig,
    kept: Option<&KeptMask>,
    depth: &DepthImage,
    bbox: &BBox,
    z_m: f64,
    noise: &DepthNoise,
) -> (f64, Option<usize>) {
    let layer = kept
        .filter(|_| cfg.layer_depth)
        .and_then(|m| layer_depth(m, depth, bbox, z_m, LAYER_MIN_CELLS, cfg, noise));
    let (z, n) = layer.map_or((z_m, None), |(zl, n)| (zl, Some(n)));
    (cfg.anchor_surface(z), n)
}

/// The target's depth over its visible layer: the median raw depth of the remembered mask's cells
/// (moved with the box) whose depth agrees with `z_m`, and how many there are; `None` with fewer
/// than `min_cells`. A kept point on an arm or a leg reads that limb's depth; the layer's median
/// is the body's.
pub(crate) fn layer_depth(
    kept: &KeptMask,
    depth: &DepthImage,
    bbox: &BBox,
    z_m: f64,
    min_cells: usize,
    cfg: &LocateConfig,
    noise: &DepthNoise,
) -> Option<(f64, usize)> {
    let (_, lo, hi) = raw_bounds(z_m, 0.0, depth, cfg, noise);
    let width = depth.width as usize;
    let mut values: Vec<u16> = Vec::new();
    for gy in 0..kept.gh {
        for gx in 0..kept.gw {
            if !kept.cells[gy * kept.gw + gx] {
                continue;
            }
            let (u, v) = kept.pixel(bbox, depth, gx, gy);
            let raw = depth.data[v * width + u];
            if raw != 0 && (raw as f64) >= lo && (raw as f64) <= hi {
                values.push(raw);
            }
        }
    }
    if values.len() < min_cells.max(1) {
        return None;
    }
    let n = values.len();
    let (_, m, _) = values.select_nth_unstable(n / 2);
    Some((*m as f64 * depth.scale_m, n))
}
