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
        // A spare level of the same layout needs no clearing: the image is wholly rewritten, and
        // the gradients' border, never written, is still zero.
        let same = spare
            .as_ref()
            .is_some_and(|l| (l.width, l.height, l.pad) == (w, h, pad));
        let (mut img, mut gx, mut gy) =
            spare.map_or_else(Default::default, |l| (l.img, l.gx, l.gy));
        if !same {
            for buf in [&mut img, &mut gx, &mut gy] {
                buf.clear();
                buf.resize(stride * rows, 0.0);
            }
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
    /// The levels above the base, unpadded, as [`filter::pyr_down`] makes them (kept for the
    /// buffers' reuse), and its scratch row buffer.
    halves: Vec<GrayImage>,
    tmp: Vec<f32>,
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
        let (spare_levels, mut spare_halves, mut tmp) =
            spare.map_or_else(Default::default, |p| (p.levels, p.halves, p.tmp));
        let mut spare = spare_levels.into_iter();
        let mut levels = Vec::with_capacity(wanted);
        levels.push(Level::new(img, pad, spare.next()));
        // The levels above the base as `filter::pyramid` makes them, without copying the base.
        let mut halves: Vec<GrayImage> = Vec::with_capacity(wanted.saturating_sub(1));
        spare_halves.reverse();
        while levels.len() < wanted {
            let cur = halves.last().unwrap_or(img);
            if cur.width.div_ceil(2) < min_size || cur.height.div_ceil(2) < min_size {
                break;
            }
            let mut next = spare_halves.pop().unwrap_or_else(|| GrayImage::zeros(0, 0));
            filter::pyr_down_into(cur, &mut tmp, &mut next);
            levels.push(Level::new(&next, pad, spare.next()));
            halves.push(next);
        }
        LkPyramid {
            levels,
            halves,
            tmp,
        }
    }
}

/// The lane count of the window loops' partial sums and blocks.
const LANES: usize = 8;

/// Interpolates a `win x win` window at buffer offset `o` with bilinear weights `wt` into `out`.
///
/// Each row goes in blocks of [`LANES`] outputs; a row whose width is not a multiple of it ends
/// with one block that overlaps the one before (its first outputs are computed twice, with the
/// same operations on the same inputs, so the same values) instead of a scalar tail, which at 21
/// columns was a quarter of the pixels at several times the cost.
#[inline(always)]
fn sample_window(buf: &[f32], stride: usize, o: usize, win: usize, wt: [f32; 4], out: &mut [f32]) {
    #[inline(always)]
    fn block(a: &[f32; LANES + 1], b: &[f32; LANES + 1], wt: [f32; 4], d: &mut [f32; LANES]) {
        for l in 0..LANES {
            d[l] = wt[0] * a[l] + wt[1] * a[l + 1] + wt[2] * b[l] + wt[3] * b[l + 1];
        }
    }
    for (r, dst) in out.chunks_exact_mut(win).enumerate() {
        let a = &buf[o + r * stride..o + r * stride + win + 1];
        let b = &buf[o + (r + 1) * stride..o + (r + 1) * stride + win + 1];
        if win < LANES {
            for (((d, (a0, a1)), b0), b1) in dst
                .iter_mut()
                .zip(a.iter().zip(&a[1..]))
                .zip(b)
                .zip(&b[1..])
            {
                *d = wt[0] * a0 + wt[1] * a1 + wt[2] * b0 + wt[3] * b1;
            }
            continue;
        }
        let mut x = 0;
        loop {
            let at = x.min(win - LANES);
            let (ab, bb) = (&a[at..at + LANES + 1], &b[at..at + LANES + 1]);
            let db = &mut dst[at..at + LANES];
            // Cannot fail: the slices have these lengths.
            if let (Ok(ab), Ok(bb), Ok(db)) = (ab.try_into(), bb.try_into(), db.try_into()) {
                block(ab, bb, wt, db);
            }
            if at + LANES >= win {
                break;
            }
            x += LANES;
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
    structure_tail(rx, ry, xx, xy, yy)
}

/// The last elements (fewer than [`LANES`]) into lanes `0..`, then the lanes summed in order:
/// the end of [`structure_sums`] and of its AVX2 copy.
#[inline(always)]
fn structure_tail(
    rx: &[f32],
    ry: &[f32],
    mut xx: [f32; LANES],
    mut xy: [f32; LANES],
    mut yy: [f32; LANES],
) -> (f32, f32, f32) {
    for (l, (a, b)) in rx.iter().zip(ry).enumerate() {
        xx[l] += a * a;
        xy[l] += a * b;
        yy[l] += b * b;
    }
    (xx.iter().sum(), xy.iter().sum(), yy.iter().sum())
}

/// [`structure_sums`] with AVX2 intrinsics (lane `l` of each register is lane `l` of the portable
/// partial sums, the same operations in the same order, so the same values).
///
/// # Safety
/// The CPU must have AVX2; `y` at least as long as `x`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn structure_sums_avx2(x: &[f32], y: &[f32]) -> (f32, f32, f32) {
    use std::arch::x86_64::{
        _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps, _mm256_storeu_ps,
    };
    let (mut vxx, mut vxy, mut vyy) = (
        _mm256_setzero_ps(),
        _mm256_setzero_ps(),
        _mm256_setzero_ps(),
    );
    let full = x.len() - x.len() % LANES;
    let mut k = 0;
    while k < full {
        // SAFETY: `k + LANES <= x.len() <= y.len()`.
        let (a, b) = unsafe {
            (
                _mm256_loadu_ps(x.as_ptr().add(k)),
                _mm256_loadu_ps(y.as_ptr().add(k)),
            )
        };
        vxx = _mm256_add_ps(vxx, _mm256_mul_ps(a, a));
        vxy = _mm256_add_ps(vxy, _mm256_mul_ps(a, b));
        vyy = _mm256_add_ps(vyy, _mm256_mul_ps(b, b));
        k += LANES;
    }
    let (mut xx, mut xy, mut yy) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    // SAFETY: each array holds `LANES` = 8 floats.
    unsafe {
        _mm256_storeu_ps(xx.as_mut_ptr(), vxx);
        _mm256_storeu_ps(xy.as_mut_ptr(), vxy);
        _mm256_storeu_ps(yy.as_mut_ptr(), vyy);
    }
    structure_tail(&x[full..], &y[full..y.len().min(x.len())], xx, xy, yy)
}

/// [`structure_sums`], through its AVX2 copy when `wide` (set only when [`crate::simd::avx2`]
/// holds).
#[inline(always)]
fn structure(wide: bool, x: &[f32], y: &[f32]) -> (f32, f32, f32) {
    #[cfg(target_arch = "x86_64")]
    if wide && y.len() == x.len() {
        // SAFETY: `wide` only when the CPU has AVX2; the lengths are equal.
        return unsafe { structure_sums_avx2(x, y) };
    }
    let _ = wide;
    structure_sums(x, y)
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
    mismatch_tail(j, i, gx, gy, k, b1, b2)
}

/// The elements from `k` on (fewer than [`LANES`]) into lanes `0..`, then the lanes summed in
/// order: the end of [`mismatch_sums`] and of its AVX2 copy.
#[inline(always)]
fn mismatch_tail(
    j: &[f32],
    i: &[f32],
    gx: &[f32],
    gy: &[f32],
    k: usize,
    mut b1: [f32; LANES],
    mut b2: [f32; LANES],
) -> (f32, f32) {
    for (l, k) in (k..j.len()).enumerate() {
        let d = j[k] - i[k];
        b1[l] += d * gx[k];
        b2[l] += d * gy[k];
    }
    (b1.iter().sum(), b2.iter().sum())
}

/// [`mismatch_sums`] with AVX2 intrinsics: lane `l` of each register is lane `l` of the portable
/// version's partial sums, with the same operations in the same order (no FMA), so the same values.
/// Written out because, inlined into the AVX2 copy of the tracker, the portable loop was left
/// scalar by the compiler; a separate function is compiled for the baseline target only.
///
/// # Safety
/// The CPU must have AVX2; `i`, `gx` and `gy` at least as long as `j`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn mismatch_sums_avx2(j: &[f32], i: &[f32], gx: &[f32], gy: &[f32]) -> (f32, f32) {
    use std::arch::x86_64::{
        _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps, _mm256_storeu_ps,
        _mm256_sub_ps,
    };
    let (mut v1, mut v2) = (_mm256_setzero_ps(), _mm256_setzero_ps());
    let mut k = 0;
    while k + LANES <= j.len() {
        // SAFETY: `k + LANES <= j.len()`, and the others are at least as long (the caller's
        // contract).
        let (jj, ii, xx, yy) = unsafe {
            (
                _mm256_loadu_ps(j.as_ptr().add(k)),
                _mm256_loadu_ps(i.as_ptr().add(k)),
                _mm256_loadu_ps(gx.as_ptr().add(k)),
                _mm256_loadu_ps(gy.as_ptr().add(k)),
            )
        };
        let d = _mm256_sub_ps(jj, ii);
        v1 = _mm256_add_ps(v1, _mm256_mul_ps(d, xx));
        v2 = _mm256_add_ps(v2, _mm256_mul_ps(d, yy));
        k += LANES;
    }
    let (mut b1, mut b2) = ([0.0f32; LANES], [0.0f32; LANES]);
    // SAFETY: each array holds `LANES` = 8 floats.
    unsafe {
        _mm256_storeu_ps(b1.as_mut_ptr(), v1);
        _mm256_storeu_ps(b2.as_mut_ptr(), v2);
    }
    mismatch_tail(j, i, gx, gy, k, b1, b2)
}

/// [`sample_window`] with AVX2 intrinsics (the same blocks, overlapping last block included, and
/// the same operations in the same order, so the same values).
///
/// # Safety
/// The CPU must have AVX2; `win >= LANES`, `out.len() == win * win` and
/// `o + win * stride + win + 1 <= buf.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn sample_window_avx2(
    buf: &[f32],
    stride: usize,
    o: usize,
    win: usize,
    wt: [f32; 4],
    out: &mut [f32],
) {
    use std::arch::x86_64::{
        _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_storeu_ps,
    };
    let (w0, w1) = (_mm256_set1_ps(wt[0]), _mm256_set1_ps(wt[1]));
    let (w2, w3) = (_mm256_set1_ps(wt[2]), _mm256_set1_ps(wt[3]));
    let last = win - LANES;
    let src = buf.as_ptr();
    let dst = out.as_mut_ptr();
    for r in 0..win {
        // SAFETY: rows `r` and `r + 1` from column `o` to `o + win + 1` lie inside `buf`, and
        // `r * win + win` inside `out` (the caller's contract); each block starts at most at
        // `last`, so it ends at most at `win`.
        unsafe {
            let a = src.add(o + r * stride);
            let b = src.add(o + (r + 1) * stride);
            let d = dst.add(r * win);
            let block = |at: usize| {
                let v = _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_add_ps(
                            _mm256_mul_ps(w0, _mm256_loadu_ps(a.add(at))),
                            _mm256_mul_ps(w1, _mm256_loadu_ps(a.add(at + 1))),
                        ),
                        _mm256_mul_ps(w2, _mm256_loadu_ps(b.add(at))),
                    ),
                    _mm256_mul_ps(w3, _mm256_loadu_ps(b.add(at + 1))),
                );
                _mm256_storeu_ps(d.add(at), v);
            };
            let mut at = 0;
            while at < last {
                block(at);
                at += LANES;
            }
            // The last block, overlapping the one before unless `win` is a multiple of `LANES`.
            block(last);
        }
    }
}

/// [`copy_window`] with AVX2 loads and stores (blocks as [`sample_window_avx2`]'s).
///
/// # Safety
/// The CPU must have AVX2; `win >= LANES`, `out.len() == win * win` and
/// `o + (win - 1) * stride + win <= buf.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn copy_window_avx2(buf: &[f32], stride: usize, o: usize, win: usize, out: &mut [f32]) {
    use std::arch::x86_64::{_mm256_loadu_ps, _mm256_storeu_ps};
    let last = win - LANES;
    for r in 0..win {
        // SAFETY: row `r` from column `o` to `o + win` lies inside `buf`, and `r * win + win`
        // inside `out` (the caller's contract).
        unsafe {
            let a = buf.as_ptr().add(o + r * stride);
            let d = out.as_mut_ptr().add(r * win);
            let mut at = 0;
            while at < last {
                _mm256_storeu_ps(d.add(at), _mm256_loadu_ps(a.add(at)));
                at += LANES;
            }
            _mm256_storeu_ps(d.add(last), _mm256_loadu_ps(a.add(last)));
        }
    }
}

/// [`copy_window`], through its AVX2 copy when `wide` (set only when [`crate::simd::avx2`]
/// holds) and the window is wide enough.
#[inline(always)]
fn copy(wide: bool, buf: &[f32], stride: usize, o: usize, win: usize, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if wide && win >= LANES && out.len() == win * win && o + (win - 1) * stride + win <= buf.len() {
        // SAFETY: `wide` only when the CPU has AVX2; the bounds are checked.
        unsafe { copy_window_avx2(buf, stride, o, win, out) };
        return;
    }
    let _ = wide;
    copy_window(buf, stride, o, win, out);
}

/// [`sample_window`], through its AVX2 copy when `wide` (set only when [`crate::simd::avx2`]
/// holds) and the window is wide enough.
#[inline(always)]
fn sample(
    wide: bool,
    buf: &[f32],
    stride: usize,
    o: usize,
    win: usize,
    wt: [f32; 4],
    out: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    if wide && win >= LANES && out.len() == win * win && o + win * stride + win < buf.len() {
        // SAFETY: `wide` only when the CPU has AVX2; the bounds are checked.
        unsafe { sample_window_avx2(buf, stride, o, win, wt, out) };
        return;
    }
    let _ = wide;
    sample_window(buf, stride, o, win, wt, out);
}

/// [`mismatch_sums`], through its AVX2 copy when `wide` (which the caller sets only when
/// [`crate::simd::avx2`] holds).
#[inline(always)]
fn mismatch(wide: bool, j: &[f32], i: &[f32], gx: &[f32], gy: &[f32]) -> (f32, f32) {
    #[cfg(target_arch = "x86_64")]
    if wide && i.len() >= j.len() && gx.len() >= j.len() && gy.len() >= j.len() {
        // SAFETY: `wide` only when the CPU has AVX2; the lengths are checked.
        return unsafe { mismatch_sums_avx2(j, i, gx, gy) };
    }
    let _ = wide;
    mismatch_sums(j, i, gx, gy)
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
    /// Gauss-Newton steps taken so far.
    steps: u64,
    /// Whether the window loops take their AVX2 copies (set only when [`crate::simd::avx2`]
    /// holds).
    wide: bool,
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
    let wide = s.wide;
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
            copy(wide, &lp.img, lp.stride, o, win, &mut s.i);
            copy(wide, &lp.gx, lp.stride, o, win, &mut s.ix);
            copy(wide, &lp.gy, lp.stride, o, win, &mut s.iy);
        } else {
            let wt = bilinear_weights(ax, ay);
            sample(wide, &lp.img, lp.stride, o, win, wt, &mut s.i);
            sample(wide, &lp.gx, lp.stride, o, win, wt, &mut s.ix);
            sample(wide, &lp.gy, lp.stride, o, win, wt, &mut s.iy);
        }
        let (a11, a12, a22) = structure(wide, &s.ix, &s.iy);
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
            s.steps += 1;
            let (nx, ny) = (guess[0] - half, guess[1] - half);
            let (gfx, gfy) = (nx.floor(), ny.floor());
            let Some(on) = ln.window_origin(gfx as i64, gfy as i64, win) else {
                if level == 0 {
                    return None;
                }
                break;
            };
            sample(
                wide,
                &ln.img,
                ln.stride,
                on,
                win,
                bilinear_weights(nx - gfx, ny - gfy),
                &mut s.j,
            );
            let (b1, b2) = mismatch(wide, &s.j, &s.i, &s.ix, &s.iy);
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
    track_counted(prev, next, points, initial, params).0
}

/// What [`track_counted`] counts besides the tracked points.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LkStats {
    /// Gauss-Newton steps taken, all points and levels together (each samples one window of the
    /// next frame).
    pub steps: u64,
}

/// As [`track`], and how many Gauss-Newton steps it took (for diagnostics).
pub fn track_counted(
    prev: &LkPyramid,
    next: &LkPyramid,
    points: &[[f32; 2]],
    initial: Option<&[[f32; 2]]>,
    params: &LkParams,
) -> (Vec<Option<[f32; 2]>>, LkStats) {
    if prev.levels.is_empty() || next.levels.is_empty() {
        return (vec![None; points.len()], LkStats::default());
    }
    let n = params.win_size * params.win_size;
    let init: Vec<[f32; 2]> = match initial {
        Some(g) if g.len() == points.len() => g.to_vec(),
        _ => points.to_vec(),
    };
    let chunks: Vec<(Vec<Option<[f32; 2]>>, u64)> = points
        .par_chunks(64)
        .zip(init.par_chunks(64))
        .map(|(chunk, guesses)| {
            let mut s = Scratch {
                i: vec![0.0; n],
                ix: vec![0.0; n],
                iy: vec![0.0; n],
                j: vec![0.0; n],
                steps: 0,
                wide: false,
            };
            let out = track_chunk(prev, next, chunk, guesses, params, &mut s);
            (out, s.steps)
        })
        .collect();
    let mut stats = LkStats::default();
    let mut out = Vec::with_capacity(points.len());
    for (pts, steps) in chunks {
        out.extend(pts);
        stats.steps += steps;
    }
    (out, stats)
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
    // The AVX2 copy runs only when `s.wide` holds, and the portable one only when it does not.
    s.wide = crate::simd::avx2();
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

    fn params(win_size: usize) -> LkParams {
        LkParams {
            win_size,
            max_level: 3,
            max_iters: 30,
            epsilon: 0.01,
            min_eigen: 1e-3,
        }
    }

    #[test]
    fn wide_and_portable_trackers_agree_bit_for_bit_and_count_their_steps() {
        // Integer and sub-pixel starts, near the border too; windows narrower than, equal to and
        // wider than a vector, multiples of it or not.
        let pts = [
            [40.0, 40.0],
            [80.25, 60.5],
            [120.0, 90.0],
            [3.0, 4.0],
            [150.7, 110.2],
        ];
        let guesses: Vec<[f32; 2]> = pts.iter().map(|p| [p[0] + 5.5, p[1] - 2.25]).collect();
        let was = crate::simd::portable();
        for win in [5, 7, 9, 15, 21, 31] {
            let params = params(win);
            let a = LkPyramid::new(&texture(0.0, 0.0), &params);
            let b = LkPyramid::new(&texture(6.3, -2.6), &params);
            let mut runs = Vec::new();
            for portable in [false, true] {
                // Both paths give the same values, so other tests running meanwhile are unaffected.
                crate::simd::force_portable(portable);
                let none = track_counted(&a, &b, &pts, None, &params);
                let seeded = track_counted(&a, &b, &pts, Some(&guesses), &params);
                crate::simd::force_portable(was);
                runs.push((none, seeded));
            }
            let bits = |r: &(Vec<Option<[f32; 2]>>, LkStats)| {
                let pts: Vec<Option<[u32; 2]>> =
                    r.0.iter()
                        .map(|q| q.map(|q| [q[0].to_bits(), q[1].to_bits()]))
                        .collect();
                (pts, r.1)
            };
            assert_eq!(bits(&runs[0].0), bits(&runs[1].0), "win {win}, no guesses");
            assert_eq!(bits(&runs[0].1), bits(&runs[1].1), "win {win}, guesses");
            let (tracked, stats) = &runs[0].0;
            assert!(
                tracked.iter().filter(|q| q.is_some()).count() >= 3,
                "win {win}"
            );
            // At least one step per tracked point and level, at most the limit.
            let n = pts.len() as u64;
            assert!(
                stats.steps >= 3 && stats.steps <= n * 4 * 30,
                "win {win}: {stats:?}"
            );
            assert_eq!(&track(&a, &b, &pts, None, &params), tracked);
        }
        // Flat windows are dropped before any step.
        let params = params(21);
        let flat = LkPyramid::new(&GrayImage::zeros(160, 120), &params);
        assert_eq!(track_counted(&flat, &flat, &pts, None, &params).1.steps, 0);
    }

    #[test]
    fn a_pyramid_in_reused_buffers_equals_a_fresh_one() {
        let params = params(21);
        let fresh = LkPyramid::new(&texture(2.5, 1.0), &params);
        let same_size = LkPyramid::new(&texture(0.0, 0.0), &params);
        let other_size =
            LkPyramid::new(&GrayImage::from_fn(200, 90, |x, y| (x * y) as f32), &params);
        for spare in [same_size, other_size] {
            let reused = LkPyramid::new_reusing(&texture(2.5, 1.0), &params, Some(spare));
            assert_eq!(reused.levels.len(), fresh.levels.len());
            for (r, f) in reused.levels.iter().zip(&fresh.levels) {
                assert_eq!(
                    (r.width, r.height, r.pad, r.stride),
                    (f.width, f.height, f.pad, f.stride)
                );
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&r.img), bits(&f.img));
                assert_eq!(bits(&r.gx), bits(&f.gx));
                assert_eq!(bits(&r.gy), bits(&f.gy));
            }
        }
    }
}
