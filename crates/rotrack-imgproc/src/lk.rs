//! Pyramidal Lucas-Kanade feature tracking (Bouguet's formulation, as OpenCV's
//! `calcOpticalFlowPyrLK`): per feature, a Gauss-Newton search for the window displacement,
//! coarse to fine, with the previous frame's gradients fixed (inverse compositional in spirit, so the
//! 2x2 system is built once per level).

use crate::filter;
use crate::gray::GrayImage;
use rayon::prelude::*;

/// Settings of the tracker (OpenCV's defaults).
#[derive(Debug, Clone, Copy)]
pub struct LkParams {
    /// Side of the square search window, pixels (odd).
    pub win_size: usize,
    /// Pyramid levels above the base image.
    pub max_level: usize,
    /// Most Gauss-Newton steps per level.
    pub max_iters: usize,
    /// Stop once a step is shorter than this, pixels.
    pub epsilon: f32,
    /// Smallest mean per-pixel minimum eigenvalue of the window's structure tensor; flatter windows
    /// cannot be tracked and are dropped.
    pub min_eigen: f32,
}

/// One pyramid level with a border of `pad` pixels on every side (image reflected as OpenCV's
/// `BORDER_REFLECT_101`, gradients zero outside as its `BORDER_CONSTANT`), so that windows near the
/// border need no bounds checks.
#[derive(Debug, Clone)]
struct Level {
    width: usize,
    height: usize,
    pad: usize,
    stride: usize,
    img: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
}

impl Level {
    /// The level of `g`, in the buffers of `spare` when given (reused: no new allocation when they
    /// are large enough).
    fn new(g: &GrayImage, pad: usize, spare: Option<Level>) -> Self {
        let (w, h) = (g.width, g.height);
        let stride = w + 2 * pad;
        let rows = h + 2 * pad;
        let (mut img, mut gx, mut gy) =
            spare.map_or_else(Default::default, |l| (l.img, l.gx, l.gy));
        for buf in [&mut img, &mut gx, &mut gy] {
            buf.clear();
            buf.resize(stride * rows, 0.0);
        }
        for (py, dst) in img.chunks_exact_mut(stride).enumerate() {
            let sy = filter::reflect101(py as isize - pad as isize, h);
            filter::pad_row_reflect101(g.row(sy), pad, dst);
        }
        // Gradients straight into the zeroed padded buffers (zero outside the image).
        // Cannot fail: the padded buffers are laid out for this image.
        let _ = filter::scharr_into(g, &mut gx, &mut gy, stride, pad * stride + pad);
        Level {
            width: w,
            height: h,
            pad,
            stride,
            img,
            gx,
            gy,
        }
    }

    /// The buffer offset of the top-left window pixel for a window starting at integer `(x, y)`,
    /// when the window of side `win` (plus one for bilinear) lies inside the padded buffer.
    #[inline]
    fn window_origin(&self, x: i64, y: i64, win: usize) -> Option<usize> {
        let p = self.pad as i64;
        let inside = x >= -p
            && y >= -p
            && x + (win as i64) < self.width as i64 + p
            && y + (win as i64) < self.height as i64 + p;
        inside.then(|| ((y + p) as usize) * self.stride + (x + p) as usize)
    }
}

/// A frame prepared for tracking: its Gaussian pyramid with gradients.
#[derive(Debug, Clone)]
pub struct LkPyramid {
    levels: Vec<Level>,
}

impl LkPyramid {
    /// Builds `max_level + 1` levels (fewer when the image gets too small for the window).
    pub fn new(img: &GrayImage, params: &LkParams) -> Self {
        Self::new_reusing(img, params, None)
    }

    /// As [`Self::new`], in the buffers of `spare` (a pyramid no longer needed, e.g. of an older
    /// frame of the same size), which saves allocating and page-faulting them in again.
    pub fn new_reusing(img: &GrayImage, params: &LkParams, spare: Option<LkPyramid>) -> Self {
        let pad = params.win_size + 2;
        let min_size = params.win_size.div_ceil(2) + 1;
        let wanted = (params.max_level + 1).max(1);
        let mut spare = spare.map(|p| p.levels).unwrap_or_default().into_iter();
        let mut levels = Vec::with_capacity(wanted);
        levels.push(Level::new(img, pad, spare.next()));
        // The levels above the base as `filter::pyramid` makes them, without copying the base.
        let mut last: Option<GrayImage> = None;
        while levels.len() < wanted {
            let cur = last.as_ref().unwrap_or(img);
            if cur.width.div_ceil(2) < min_size || cur.height.div_ceil(2) < min_size {
                break;
            }
            let next = filter::pyr_down(cur);
            levels.push(Level::new(&next, pad, spare.next()));
            last = Some(next);
        }
        LkPyramid { levels }
    }
}

/// Interpolates a `win x win` window at buffer offset `o` with bilinear weights `wt` into `out`.
#[inline]
fn sample_window(buf: &[f32], stride: usize, o: usize, win: usize, wt: [f32; 4], out: &mut [f32]) {
    for (r, dst) in out.chunks_exact_mut(win).enumerate() {
        let a = &buf[o + r * stride..o + r * stride + win + 1];
        let b = &buf[o + (r + 1) * stride..o + (r + 1) * stride + win + 1];
        // Zipped iterators carry no bounds checks, so this loop vectorises.
        for (((d, (a0, a1)), b0), b1) in dst
            .iter_mut()
            .zip(a.iter().zip(&a[1..]))
            .zip(b)
            .zip(&b[1..])
        {
            *d = wt[0] * a0 + wt[1] * a1 + wt[2] * b0 + wt[3] * b1;
        }
    }
}

/// Copies a `win x win` window at buffer offset `o` into `out`.
#[inline]
fn copy_window(buf: &[f32], stride: usize, o: usize, win: usize, out: &mut [f32]) {
    for (r, dst) in out.chunks_exact_mut(win).enumerate() {
        dst.copy_from_slice(&buf[o + r * stride..o + r * stride + win]);
    }
}

const LANES: usize = 8;

/// `(Σ x², Σ x y, Σ y²)` with lane-wise partial sums (a fixed order, so results are reproducible,
/// and vectorisable since the compiler may not reorder a single float sum).
#[inline]
fn structure_sums(x: &[f32], y: &[f32]) -> (f32, f32, f32) {
    let (mut xx, mut xy, mut yy) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    let (cx, cy) = (x.chunks_exact(LANES), y.chunks_exact(LANES));
    let (rx, ry) = (cx.remainder(), cy.remainder());
    for (a, b) in cx.zip(cy) {
        for l in 0..LANES {
            xx[l] += a[l] * a[l];
            xy[l] += a[l] * b[l];
            yy[l] += b[l] * b[l];
        }
    }
    for (l, (a, b)) in rx.iter().zip(ry).enumerate() {
        xx[l] += a * a;
        xy[l] += a * b;
        yy[l] += b * b;
    }
    (xx.iter().sum(), xy.iter().sum(), yy.iter().sum())
}

/// `(Σ (j - i) gx, Σ (j - i) gy)` with lane-wise partial sums.
#[inline]
fn mismatch_sums(j: &[f32], i: &[f32], gx: &[f32], gy: &[f32]) -> (f32, f32) {
    let (mut b1, mut b2) = ([0.0f32; LANES], [0.0f32; LANES]);
    let mut k = 0;
    while k + LANES <= j.len() {
        let (jj, ii, xx, yy) = (
            &j[k..k + LANES],
            &i[k..k + LANES],
            &gx[k..k + LANES],
            &gy[k..k + LANES],
        );
        for l in 0..LANES {
            let d = jj[l] - ii[l];
            b1[l] += d * xx[l];
            b2[l] += d * yy[l];
        }
        k += LANES;
    }
    for (l, k) in (k..j.len()).enumerate() {
        let d = j[k] - i[k];
        b1[l] += d * gx[k];
        b2[l] += d * gy[k];
    }
    (b1.iter().sum(), b2.iter().sum())
}

#[inline]
fn bilinear_weights(ax: f32, ay: f32) -> [f32; 4] {
    [
        (1.0 - ax) * (1.0 - ay),
        ax * (1.0 - ay),
        (1.0 - ax) * ay,
        ax * ay,
    ]
}

struct Scratch {
    i: Vec<f32>,
    ix: Vec<f32>,
    iy: Vec<f32>,
    j: Vec<f32>,
}

#[inline(always)]
fn track_one(
    prev: &LkPyramid,
    next: &LkPyramid,
    p0: [f32; 2],
    init: [f32; 2],
    params: &LkParams,
    s: &mut Scratch,
) -> Option<[f32; 2]> {
    let win = params.win_size;
    let half = (win as f32 - 1.0) / 2.0;
    let n_levels = prev.levels.len().min(next.levels.len());
    let top = n_levels - 1;
    let scale_top = 1.0 / (1u32 << top) as f32;
    let mut guess = [init[0] * scale_top, init[1] * scale_top];
    let area = (win * win) as f32;
    for level in (0..n_levels).rev() {
        let scale = 1.0 / (1u32 << level) as f32;
        let (px, py) = (p0[0] * scale - half, p0[1] * scale - half);
        let lp = &prev.levels[level];
        let ln = &next.levels[level];
        let (fx, fy) = (px.floor(), py.floor());
        let Some(o) = lp.window_origin(fx as i64, fy as i64, win) else {
            if level == 0 {
                return None;
            }
            guess = [guess[0] * 2.0, guess[1] * 2.0];
            continue;
        };
        let (ax, ay) = (px - fx, py - fy);
        if ax == 0.0 && ay == 0.0 {
            // Integer position (every corner at the base level): plain copies.
            copy_window(&lp.img, lp.stride, o, win, &mut s.i);
            copy_window(&lp.gx, lp.stride, o, win, &mut s.ix);
            copy_window(&lp.gy, lp.stride, o, win, &mut s.iy);
        } else {
            let wt = bilinear_weights(ax, ay);
            sample_window(&lp.img, lp.stride, o, win, wt, &mut s.i);
            sample_window(&lp.gx, lp.stride, o, win, wt, &mut s.ix);
            sample_window(&lp.gy, lp.stride, o, win, wt, &mut s.iy);
        }
        let (a11, a12, a22) = structure_sums(&s.ix, &s.iy);
        let det = a11 * a22 - a12 * a12;
        let min_eig = (a22 + a11 - ((a11 - a22).powi(2) + 4.0 * a12 * a12).sqrt()) / (2.0 * area);
        if min_eig < params.min_eigen || det < 1e-6 {
            if level == 0 {
                return None;
            }
            guess = [guess[0] * 2.0, guess[1] * 2.0];
            continue;
        }
        let inv_det = 1.0 / det;
        let mut prev_delta = [0.0f32; 2];
        for it in 0..params.max_iters {
            let (nx, ny) = (guess[0] - half, guess[1] - half);
            let (gfx, gfy) = (nx.floor(), ny.floor());
            let Some(on) = ln.window_origin(gfx as i64, gfy as i64, win) else {
                if level == 0 {
                    return None;
                }
                break;
            };
            sample_window(
                &ln.img,
                ln.stride,
                on,
                win,
                bilinear_weights(nx - gfx, ny - gfy),
                &mut s.j,
            );
            let (b1, b2) = mismatch_sums(&s.j, &s.i, &s.ix, &s.iy);
            let delta = [
                (a12 * b2 - a22 * b1) * inv_det,
                (a12 * b1 - a11 * b2) * inv_det,
            ];
            guess[0] += delta[0];
            guess[1] += delta[1];
            if delta[0] * delta[0] + delta[1] * delta[1] <= params.epsilon * params.epsilon {
                break;
            }
            // An oscillating step: settle halfway, as OpenCV does.
            if it > 0
                && (delta[0] + prev_delta[0]).abs() < 0.01
                && (delta[1] + prev_delta[1]).abs() < 0.01
            {
                guess[0] -= delta[0] * 0.5;
                guess[1] -= delta[1] * 0.5;
                break;
            }
            prev_delta = delta;
        }
        if level > 0 {
            guess = [guess[0] * 2.0, guess[1] * 2.0];
        }
    }
    let inside = guess[0] >= 0.0
        && guess[1] >= 0.0
        && guess[0] <= (next.levels[0].width - 1) as f32
        && guess[1] <= (next.levels[0].height - 1) as f32;
    (inside && guess[0].is_finite() && guess[1].is_finite()).then_some(guess)
}

/// Tracks `points` of the previous frame into the next one; `None` for a point that was lost.
///
/// `initial`, when given (one per point), is where each point is expected in the next frame (e.g.
/// from the previous frame's camera motion); the search starts there instead of at the point
/// itself, which saves steps when the camera moves steadily.
///
/// Points are independent, so they are tracked in parallel in chunks; the output order (and every
/// value) does not depend on the thread count.
pub fn track(
    prev: &LkPyramid,
    next: &LkPyramid,
    points: &[[f32; 2]],
    initial: Option<&[[f32; 2]]>,
    params: &LkParams,
) -> Vec<Option<[f32; 2]>> {
    if prev.levels.is_empty() || next.levels.is_empty() {
        return vec![None; points.len()];
    }
    let n = params.win_size * params.win_size;
    let init: Vec<[f32; 2]> = match initial {
        Some(g) if g.len() == points.len() => g.to_vec(),
        _ => points.to_vec(),
    };
    points
        .par_chunks(64)
        .zip(init.par_chunks(64))
        .flat_map_iter(|(chunk, guesses)| {
            let mut s = Scratch {
                i: vec![0.0; n],
                ix: vec![0.0; n],
                iy: vec![0.0; n],
                j: vec![0.0; n],
            };
            track_chunk(prev, next, chunk, guesses, params, &mut s)
        })
        .collect()
}

/// Tracks one chunk of points, with the widest vector instructions the CPU has (the window loops
/// keep a fixed summation order, so every value is the same on every path).
fn track_chunk(
    prev: &LkPyramid,
    next: &LkPyramid,
    points: &[[f32; 2]],
    guesses: &[[f32; 2]],
    params: &LkParams,
    s: &mut Scratch,
) -> Vec<Option<[f32; 2]>> {
    #[inline(always)]
    fn body(
        prev: &LkPyramid,
        next: &LkPyramid,
        points: &[[f32; 2]],
        guesses: &[[f32; 2]],
        params: &LkParams,
        s: &mut Scratch,
    ) -> Vec<Option<[f32; 2]>> {
        // A plain loop (not `map` + `collect`, whose `fold` would be a separate function compiled
        // for the baseline target), so that `track_one` is inlined into each version.
        let mut out = Vec::with_capacity(points.len());
        for (&p, &g) in points.iter().zip(guesses) {
            out.push(track_one(prev, next, p, g, params, s));
        }
        out
    }
    crate::avx2_or_portable!(body(
        prev: &LkPyramid,
        next: &LkPyramid,
        points: &[[f32; 2]],
        guesses: &[[f32; 2]],
        params: &LkParams,
        s: &mut Scratch,
    ) -> Vec<Option<[f32; 2]>>)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(dx: f32, dy: f32) -> GrayImage {
        GrayImage::from_fn(160, 120, |x, y| {
            let (x, y) = (x as f32 - dx, y as f32 - dy);
            128.0 + 50.0 * (0.31 * x).sin() * (0.23 * y).cos() + 30.0 * (0.11 * x + 0.07 * y).sin()
        })
    }

    #[test]
    fn recovers_a_subpixel_shift_of_several_pixels() {
        let params = LkParams {
            win_size: 21,
            max_level: 3,
            max_iters: 30,
            epsilon: 0.01,
            min_eigen: 1e-3,
        };
        let a = LkPyramid::new(&texture(0.0, 0.0), &params);
        let b = LkPyramid::new(&texture(6.3, -2.6), &params);
        let pts = [[40.0, 40.0], [80.0, 60.0], [120.0, 90.0]];
        let out = track(&a, &b, &pts, None, &params);
        let guesses: Vec<[f32; 2]> = pts.iter().map(|p| [p[0] + 5.0, p[1] - 2.0]).collect();
        assert_eq!(track(&a, &b, &pts, Some(&guesses), &params).len(), 3);
        for (p, q) in pts.iter().zip(&out) {
            let q = q.expect("tracked");
            assert!(
                (q[0] - p[0] - 6.3).abs() < 0.05 && (q[1] - p[1] + 2.6).abs() < 0.05,
                "{p:?} -> {q:?}"
            );
        }
        let flat = LkPyramid::new(&GrayImage::zeros(160, 120), &params);
        assert!(track(&flat, &flat, &pts, None, &params)
            .iter()
            .all(|q| q.is_none()));
    }
}
