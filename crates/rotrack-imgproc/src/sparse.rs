//! Sparse tracking for a compensator that already has a good prediction of the motion (e.g. from a
//! gyroscope): a few well-spread corners picked on a coarse grid ([`grid_corners`]) and a
//! Lucas-Kanade search seeded at the predicted positions ([`track_seeded`]) that builds nothing for
//! the whole image: no gradient images, no padded pyramid. Each point's template and its gradients
//! are sampled around the point only, so the cost is proportional to the number of points, not to
//! the image size. [`half_pyramid`] gives the few coarser levels by 2x2 box averaging.
//!
//! With a prediction within a few pixels, one or two levels and a handful of iterations suffice;
//! [`track`](crate::lk::track) is the general tracker for unknown motion.

use crate::gray::GrayImage;
use crate::mask::FeatureMask;

/// The settings of [`grid_corners`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCornerParams {
    /// Cells across and down the image; at most one corner per cell.
    pub cells: (usize, usize),
    /// Candidates per cell side (`n x n` candidates, evenly spread over the cell).
    pub candidates: usize,
    /// Half side of the structure-tensor window (the window is `2 half + 1` pixels wide).
    pub half: usize,
    /// Smallest mean per-pixel minimum eigenvalue of the structure tensor (gradients in intensity
    /// per pixel, central differences) of a corner; flatter candidates are dropped.
    pub min_eigen: f32,
}

/// The smaller eigenvalue of the 2x2 symmetric matrix `[a b; b c]`.
#[inline]
fn min_eig(a: f32, b: f32, c: f32) -> f32 {
    let t = 0.5 * (a + c);
    let d = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    t - d
}

/// Mean per-pixel minimum eigenvalue of the structure tensor of `img` in the window of half side
/// `half` around the integer pixel `(x, y)`, which must lie at least `half + 1` pixels inside.
fn corner_score(img: &GrayImage, x: usize, y: usize, half: usize) -> f32 {
    let w = img.width;
    let d = &img.data;
    let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
    for yy in y - half..=y + half {
        let row = yy * w;
        for xx in x - half..=x + half {
            let i = row + xx;
            let gx = 0.5 * (d[i + 1] - d[i - 1]);
            let gy = 0.5 * (d[i + w] - d[i - w]);
            a += gx * gx;
            b += gx * gy;
            c += gy * gy;
        }
    }
    let n = ((2 * half + 1) * (2 * half + 1)) as f32;
    min_eig(a / n, b / n, c / n)
}

/// At most one corner per grid cell: the candidate with the largest structure-tensor minimum
/// eigenvalue among `candidates x candidates` points of the cell that `mask` allows, if that value
/// reaches `min_eigen`. Points lie at least `half + 1` pixels inside the image. The order is cell
/// by cell, row-major; the result is deterministic.
pub fn grid_corners(
    img: &GrayImage,
    mask: Option<&FeatureMask>,
    p: &GridCornerParams,
) -> Vec<[f32; 2]> {
    let (cx, cy) = (p.cells.0.max(1), p.cells.1.max(1));
    let n = p.candidates.max(1);
    let margin = p.half + 1;
    if img.width <= 2 * margin + 1 || img.height <= 2 * margin + 1 {
        return Vec::new();
    }
    let (x_lo, x_hi) = (margin, img.width - margin - 1);
    let (y_lo, y_hi) = (margin, img.height - margin - 1);
    let span_x = (x_hi - x_lo) as f64;
    let span_y = (y_hi - y_lo) as f64;
    let mut out = Vec::with_capacity(cx * cy);
    for j in 0..cy {
        for i in 0..cx {
            let mut best: Option<(f32, usize, usize)> = None;
            for v in 0..n {
                let y =
                    y_lo + ((j as f64 + (v as f64 + 0.5) / n as f64) / cy as f64 * span_y) as usize;
                for u in 0..n {
                    let x = x_lo
                        + ((i as f64 + (u as f64 + 0.5) / n as f64) / cx as f64 * span_x) as usize;
                    if mask.is_some_and(|m| !m.allows(x, y)) {
                        continue;
                    }
                    let s = corner_score(img, x, y, p.half);
                    if s >= p.min_eigen && best.is_none_or(|b| s > b.0) {
                        best = Some((s, x, y));
                    }
                }
            }
            if let Some((_, x, y)) = best {
                out.push([x as f32, y as f32]);
            }
        }
    }
    out
}

/// `img` and `levels` coarser versions, each half the size of the one before (2x2 box average;
/// odd sizes drop the last row or column). Stops early when a level would be smaller than 8x8.
pub fn half_pyramid(img: GrayImage, levels: usize) -> Vec<GrayImage> {
    let mut out = vec![img];
    for _ in 0..levels {
        let last = out.last().expect("non-empty");
        if last.width < 16 || last.height < 16 {
            break;
        }
        match last.downscale(2) {
            Ok(next) => out.push(next),
            Err(_) => break,
        }
    }
    out
}

/// The settings of [`track_seeded`].
/// Fills `out` (`side x side`, row-major) with the bilinear samples of `img` at
/// `(x + u - r, y + v - r)`, `r = side / 2`: one set of weights for the whole window (its pixels
/// share the sub-pixel phase), clamped sampling only where the window leaves the image.
fn sample_window(img: &GrayImage, x: f32, y: f32, side: usize, out: &mut [f32]) {
    let r = (side / 2) as f32;
    let (ox, oy) = (x - r, y - r);
    let (fx, fy) = (ox.floor(), oy.floor());
    let (ax, ay) = (ox - fx, oy - fy);
    let (x0, y0) = (fx as isize, fy as isize);
    let w = img.width;
    if x0 >= 0 && y0 >= 0 && x0 as usize + side < w && y0 as usize + side < img.height {
        let (w00, w10) = ((1.0 - ax) * (1.0 - ay), ax * (1.0 - ay));
        let (w01, w11) = ((1.0 - ax) * ay, ax * ay);
        let d = &img.data;
        for (v, row) in out.chunks_exact_mut(side).enumerate() {
            let base = (y0 as usize + v) * w + x0 as usize;
            let top = &d[base..base + side + 1];
            let bot = &d[base + w..base + w + side + 1];
            for (u, o) in row.iter_mut().enumerate() {
                *o = w00 * top[u] + w10 * top[u + 1] + w01 * bot[u] + w11 * bot[u + 1];
            }
        }
    } else {
        for (k, o) in out.iter_mut().enumerate() {
            *o = img.sample(ox + (k % side) as f32, oy + (k / side) as f32);
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeededLkParams {
    /// Window side, pixels (odd).
    pub win_size: usize,
    /// Pyramid levels above the base used (capped by the levels given).
    pub max_level: usize,
    /// Most Gauss-Newton steps per level.
    pub max_iters: usize,
    /// Stop once a step is shorter than this, pixels.
    pub epsilon: f32,
    /// Smallest mean per-pixel minimum eigenvalue of a trackable window (gradients in intensity per
    /// pixel).
    pub min_eigen: f32,
}

/// Tracks each `points[i]` of the previous frame (pyramid `prev`, level 0 first) into the next
/// (`next`), starting the search at `seeds[i]` (base-level pixels), coarse to fine over
/// `max_level + 1` levels. The template and its gradients (central differences) are sampled around
/// each point only. `None` for a point whose window is too flat, that leaves the image, or whose
/// search does not settle.
pub fn track_seeded(
    prev: &[GrayImage],
    next: &[GrayImage],
    points: &[[f32; 2]],
    seeds: &[[f32; 2]],
    p: &SeededLkParams,
) -> Vec<Option<[f32; 2]>> {
    let levels = prev.len().min(next.len()).min(p.max_level + 1);
    if levels == 0 || seeds.len() != points.len() {
        return vec![None; points.len()];
    }
    let win = p.win_size.max(3) | 1;
    let pw = win + 2;
    let mut patch = vec![0.0f32; pw * pw];
    let mut t = vec![0.0f32; win * win];
    let mut gx = vec![0.0f32; win * win];
    let mut gy = vec![0.0f32; win * win];
    let mut cur = vec![0.0f32; win * win];
    let n = (win * win) as f32;
    let mut out = Vec::with_capacity(points.len());
    'points: for (pt, seed) in points.iter().zip(seeds) {
        let mut guess = [0.0f32; 2];
        for level in (0..levels).rev() {
            let scale = 1.0 / (1u32 << level) as f32;
            let (pi, ni) = (&prev[level], &next[level]);
            let (px, py) = (pt[0] * scale, pt[1] * scale);
            if level == levels - 1 {
                guess = [seed[0] * scale, seed[1] * scale];
            }
            // Template with a one-pixel ring for the gradients.
            sample_window(pi, px, py, pw, &mut patch);
            let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
            for k in 0..win * win {
                let (u, w) = (k % win + 1, k / win + 1);
                let q = w * pw + u;
                t[k] = patch[q];
                gx[k] = 0.5 * (patch[q + 1] - patch[q - 1]);
                gy[k] = 0.5 * (patch[q + pw] - patch[q - pw]);
                a += gx[k] * gx[k];
                b += gx[k] * gy[k];
                c += gy[k] * gy[k];
            }
            if min_eig(a / n, b / n, c / n) < p.min_eigen {
                out.push(None);
                continue 'points;
            }
            let det = a * c - b * b;
            if det.abs() < f32::EPSILON {
                out.push(None);
                continue 'points;
            }
            let lim_x = (ni.width - 1) as f32;
            let lim_y = (ni.height - 1) as f32;
            for _ in 0..p.max_iters {
                if !(guess[0] >= 0.0 && guess[1] >= 0.0 && guess[0] <= lim_x && guess[1] <= lim_y) {
                    out.push(None);
                    continue 'points;
                }
                let (mut ex, mut ey) = (0.0f32, 0.0f32);
                sample_window(ni, guess[0], guess[1], win, &mut cur);
                for k in 0..win * win {
                    let e = cur[k] - t[k];
                    ex += gx[k] * e;
                    ey += gy[k] * e;
                }
                let dx = -(c * ex - b * ey) / det;
                let dy = -(a * ey - b * ex) / det;
                guess[0] += dx;
                guess[1] += dy;
                if dx * dx + dy * dy < p.epsilon * p.epsilon {
                    break;
                }
            }
            if level > 0 {
                guess = [guess[0] * 2.0, guess[1] * 2.0];
            }
        }
        let ok = guess.iter().all(|v| v.is_finite())
            && guess[0] >= 0.0
            && guess[1] >= 0.0
            && guess[0] <= (next[0].width - 1) as f32
            && guess[1] <= (next[0].height - 1) as f32;
        out.push(ok.then_some(guess));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(dx: f32, dy: f32) -> GrayImage {
        GrayImage::from_fn(200, 150, |x, y| {
            let (x, y) = (x as f32 - dx, y as f32 - dy);
            128.0 + 50.0 * (0.31 * x).sin() * (0.23 * y).cos() + 30.0 * (0.11 * x + 0.07 * y).sin()
        })
    }

    const LK: SeededLkParams = SeededLkParams {
        win_size: 11,
        max_level: 1,
        max_iters: 20,
        epsilon: 0.01,
        min_eigen: 1.0,
    };

    #[test]
    fn seeded_search_recovers_a_shift_from_a_rough_seed() {
        let a = half_pyramid(texture(0.0, 0.0), 1);
        let b = half_pyramid(texture(4.3, -2.6), 1);
        let params = GridCornerParams {
            cells: (6, 4),
            candidates: 3,
            half: 2,
            min_eigen: 1.0,
        };
        let pts = grid_corners(&a[0], None, &params);
        assert!(pts.len() >= 20, "{} corners", pts.len());
        // Seeds 1.5 px off the truth, as a gyro prediction would be.
        let seeds: Vec<[f32; 2]> = pts.iter().map(|p| [p[0] + 3.0, p[1] - 1.5]).collect();
        let out = track_seeded(&a, &b, &pts, &seeds, &LK);
        let mut good = 0;
        for (p, q) in pts.iter().zip(&out) {
            if let Some(q) = q {
                if (q[0] - p[0] - 4.3).abs() < 0.05 && (q[1] - p[1] + 2.6).abs() < 0.05 {
                    good += 1;
                }
            }
        }
        assert!(
            good * 10 >= pts.len() * 9,
            "{good} of {} recovered",
            pts.len()
        );
    }

    #[test]
    fn flat_or_masked_images_give_no_corners_and_flat_windows_are_not_tracked() {
        let params = GridCornerParams {
            cells: (6, 4),
            candidates: 3,
            half: 2,
            min_eigen: 1.0,
        };
        let flat = GrayImage::from_fn(200, 150, |_, _| 90.0);
        assert!(grid_corners(&flat, None, &params).is_empty());
        let tex = texture(0.0, 0.0);
        let mut mask = FeatureMask::all(200, 150);
        mask.clear_box(0.0, 0.0, 200.0, 150.0);
        assert!(grid_corners(&tex, Some(&mask), &params).is_empty());
        let fp = half_pyramid(flat, 1);
        let out = track_seeded(&fp, &fp, &[[50.0, 50.0]], &[[50.0, 50.0]], &LK);
        assert_eq!(out, vec![None]);
    }
}
