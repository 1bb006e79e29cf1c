//! Shi-Tomasi "good features to track": corners where the smaller eigenvalue of the gradient
//! structure tensor is large (Shi and Tomasi 1994), picked as OpenCV's `goodFeaturesToTrack` does.

use crate::filter;
use crate::gray::GrayImage;
use crate::mask::FeatureMask;

/// Settings of the corner detector (BoT-SORT's `feature_params`).
#[derive(Debug, Clone, Copy)]
pub struct CornerParams {
    /// Most corners kept, strongest first.
    pub max_corners: usize,
    /// Corners weaker than this fraction of the strongest are dropped.
    pub quality_level: f64,
    /// Smallest distance between kept corners, pixels.
    pub min_distance: f64,
    /// Side of the box over which the structure tensor is summed.
    pub block_size: usize,
}

/// The buffers of the corner detector, kept between calls ([`good_features_with`]) so that a
/// frame allocates (and page-faults) nothing once they have grown to the frame size.
#[derive(Debug, Clone, Default)]
pub struct CornerScratch {
    /// The minimum-eigenvalue image, `width * height`.
    eig: Vec<f32>,
    /// A ring of `block` rows of horizontal box sums, three products per row.
    ring: Vec<f32>,
    /// One row of each gradient and of the padded gradients and products.
    rows: Vec<f32>,
    /// Local maxima above the threshold: value and pixel index.
    cands: Vec<(f32, u32)>,
}

/// The smaller eigenvalue of the structure tensor summed over `block x block` boxes.
///
/// The box sums are those of [`filter::separable`] with a kernel of ones on each product image
/// (`gx²`, `gx gy`, `gy²`), same operations in the same order, computed in one pass down the
/// image: each row's Sobel gradients, products and horizontal box sums go into a ring of `block`
/// rows, from which each output row takes its vertical sums, so that only the result is a whole
/// image (the rest stays in the cache). Compiled for AVX2 too, chosen at run time (the same
/// operations in the same order, so the same values).
pub fn min_eigenvalues(img: &GrayImage, block: usize) -> GrayImage {
    let mut scratch = CornerScratch::default();
    min_eigenvalues_into(img, block, &mut scratch);
    GrayImage {
        width: img.width,
        height: img.height,
        data: scratch.eig,
    }
}

/// [`min_eigenvalues`] into `scratch.eig`.
fn min_eigenvalues_into(img: &GrayImage, block: usize, scratch: &mut CornerScratch) {
    crate::avx2_or_portable!(min_eigenvalues_body(
        img: &GrayImage,
        block: usize,
        scratch: &mut CornerScratch,
    ))
}

#[inline(always)]
fn min_eigenvalues_body(img: &GrayImage, block: usize, scratch: &mut CornerScratch) {
    let (w, h) = (img.width, img.height);
    let n = w * h;
    // Every element is written below, so stale values of an earlier frame do no harm.
    scratch.eig.resize(n, 0.0);
    if n == 0 {
        return;
    }
    let boxk = vec![1.0f32; block.max(1) | 1];
    let boxk = &boxk[..];
    let b = boxk.len();
    let r = b / 2;
    let pw = w + 2 * r;
    scratch.ring.resize(3 * b * w, 0.0);
    scratch.rows.resize(2 * w + 5 * pw + 3 * w, 0.0);
    let (gx, rest) = scratch.rows.split_at_mut(w);
    let (gy, rest) = rest.split_at_mut(w);
    let (pa, rest) = rest.split_at_mut(pw);
    let (pb, rest) = rest.split_at_mut(pw);
    let (pxx, rest) = rest.split_at_mut(pw);
    let (pxy, rest) = rest.split_at_mut(pw);
    let (pyy, rest) = rest.split_at_mut(pw);
    let (sxx, rest) = rest.split_at_mut(w);
    let (sxy, syy) = rest.split_at_mut(w);
    let ring = &mut scratch.ring;
    // Row `y`'s horizontal box sums of the three products into ring slot `y % b`.
    let mut next = 0;
    for (y, out) in scratch.eig.chunks_exact_mut(w).enumerate() {
        while next <= (y + r).min(h - 1) {
            filter::gradient_row(img, next, 1.0, 2.0, gx, gy);
            filter::pad_row_reflect101(gx, r, pa);
            filter::pad_row_reflect101(gy, r, pb);
            for ((((a, b), xx), xy), yy) in pa
                .iter()
                .zip(pb.iter())
                .zip(pxx.iter_mut())
                .zip(pxy.iter_mut())
                .zip(pyy.iter_mut())
            {
                *xx = a * a;
                *xy = a * b;
                *yy = b * b;
            }
            let slot = &mut ring[(next % b) * 3 * w..][..3 * w];
            let (hxx, rest) = slot.split_at_mut(w);
            let (hxy, hyy) = rest.split_at_mut(w);
            filter::convolve_row(pxx, boxk, hxx);
            filter::convolve_row(pxy, boxk, hxy);
            filter::convolve_row(pyy, boxk, hyy);
            next += 1;
        }
        // Vertical box sums (accumulated from zero in kernel order, as `separable`: the first
        // tap is added to an explicit 0.0, the same operation as onto a zeroed buffer), then the
        // eigenvalue.
        for (j, &k) in boxk.iter().enumerate() {
            let sy = filter::reflect101(y as isize + j as isize - r as isize, h);
            let slot = &ring[(sy % b) * 3 * w..][..3 * w];
            let (hxx, rest) = slot.split_at(w);
            let (hxy, hyy) = rest.split_at(w);
            for (dst, src) in [(&mut *sxx, hxx), (&mut *sxy, hxy), (&mut *syy, hyy)] {
                if j == 0 {
                    for (d, s) in dst.iter_mut().zip(src) {
                        *d = 0.0 + k * s;
                    }
                } else {
                    for (d, s) in dst.iter_mut().zip(src) {
                        *d += k * s;
                    }
                }
            }
        }
        for (((o, xx), xy), yy) in out
            .iter_mut()
            .zip(sxx.iter())
            .zip(sxy.iter())
            .zip(syy.iter())
        {
            let (a, b, c) = (xx * 0.5, *xy, yy * 0.5);
            *o = (a + c) - ((a - c) * (a - c) + b * b).sqrt();
        }
    }
}

/// The largest of `m` and the values of `row` (NaNs ignored), those whose `allowed` entry is false
/// counted as 0 and those beyond `allowed`'s length skipped. Kept in lane-wise partial maxima so
/// that the loop vectorises (a single running maximum was a serial chain of dependent
/// instructions); a maximum is the same in any order.
fn row_max(m: f32, row: &[f32], allowed: Option<&[bool]>) -> f32 {
    const L: usize = 8;
    // `f32::max` without its NaN-on-the-left handling (`m` and the lanes are never NaN), which
    // is one vector instruction.
    #[inline(always)]
    fn mx(l: f32, v: f32) -> f32 {
        if v > l {
            v
        } else {
            l
        }
    }
    let mut lanes = [m; L];
    match allowed {
        None => {
            let blocks = row.chunks_exact(L);
            for &v in blocks.remainder() {
                lanes[0] = mx(lanes[0], v);
            }
            for b in blocks {
                for (l, &v) in lanes.iter_mut().zip(b) {
                    *l = mx(*l, v);
                }
            }
        }
        Some(allowed) => {
            let n = row.len().min(allowed.len());
            let (row, allowed) = (&row[..n], &allowed[..n]);
            let (blocks, flags) = (row.chunks_exact(L), allowed.chunks_exact(L));
            for (&v, &a) in blocks.remainder().iter().zip(flags.remainder()) {
                lanes[0] = mx(lanes[0], if a { v } else { 0.0 });
            }
            for (b, f) in blocks.zip(flags) {
                for ((l, &v), &a) in lanes.iter_mut().zip(b).zip(f) {
                    *l = mx(*l, if a { v } else { 0.0 });
                }
            }
        }
    }
    lanes.iter().fold(m, |a, &b| mx(a, b))
}

/// The corners of `img` (pixel coordinates), strongest first.
pub fn good_features(
    img: &GrayImage,
    params: &CornerParams,
    mask: Option<&FeatureMask>,
) -> Vec<[f32; 2]> {
    good_features_with(img, params, mask, &mut CornerScratch::default())
}

/// [`good_features`] in the buffers of `scratch` (the same corners), which a caller keeps from
/// frame to frame.
pub fn good_features_with(
    img: &GrayImage,
    params: &CornerParams,
    mask: Option<&FeatureMask>,
    scratch: &mut CornerScratch,
) -> Vec<[f32; 2]> {
    let (w, h) = (img.width, img.height);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    min_eigenvalues_into(img, params.block_size, scratch);
    let eig_rows = &scratch.eig;
    let row_of = |y: usize| &eig_rows[y * w..(y + 1) * w];
    let allowed = |x: usize, y: usize| mask.is_none_or(|m| m.allows(x, y));
    // The strongest allowed response, row by row (a maximum, exact in any order; a masked pixel
    // counts as 0, which the running maximum, never below 0, ignores).
    let mut max = 0.0f32;
    for y in 0..h {
        let row = row_of(y);
        max = match mask {
            None => row_max(max, row, None),
            Some(m) => {
                let allowed_row: &[bool] = if y < m.height {
                    &m.allowed[y * m.width..(y + 1) * m.width]
                } else {
                    &[]
                };
                // `allows` is false beyond the mask's width: such pixels are skipped.
                row_max(max, row, Some(allowed_row))
            }
        };
    }
    if max <= 0.0 {
        return Vec::new();
    }
    let thresh = (params.quality_level * max as f64) as f32;
    // Local maxima of a 3x3 neighbourhood above the threshold (OpenCV skips the outer pixel ring).
    let cands = &mut scratch.cands;
    cands.clear();
    const BLOCK: usize = 8;
    for y in 1..h - 1 {
        let (up, mid, dn) = (row_of(y - 1), row_of(y), row_of(y + 1));
        let mut x = 1;
        while x < w - 1 {
            // Most pixels are below the threshold: skip them a block at a time (one vector
            // compare instead of a branch per pixel; a NaN, never a maximum, is skipped too).
            if x + BLOCK < w
                && !mid[x..x + BLOCK]
                    .iter()
                    .fold(false, |a, &v| a | (v > thresh))
            {
                x += BLOCK;
                continue;
            }
            let v = mid[x];
            x += 1;
            let x = x - 1;
            if v <= thresh || !allowed(x, y) {
                continue;
            }
            let m = up[x - 1]
                .max(up[x])
                .max(up[x + 1])
                .max(mid[x - 1])
                .max(mid[x + 1]);
            let m = m.max(dn[x - 1]).max(dn[x]).max(dn[x + 1]);
            if v >= m {
                cands.push((v, (y * w + x) as u32));
            }
        }
    }
    // Strongest first; ties by raster order so the result is deterministic.
    cands.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let to_xy = |i: u32| [(i as usize % w) as f32, (i as usize / w) as f32];
    if params.min_distance.is_nan() || params.min_distance <= 1.0 {
        // Distinct pixels are at least 1 apart, so only the count limits the result (a NaN
        // distance, which the config refuses, is no limit either rather than a zero grid cell).
        return cands
            .iter()
            .take(params.max_corners)
            .map(|c| to_xy(c.1))
            .collect();
    }
    let md = params.min_distance as f32;
    // At least 2 (md > 1); an infinite distance saturates to one cell over the whole image.
    let cell = (md.ceil() as usize).max(2);
    let (gw, gh) = (w.div_ceil(cell), h.div_ceil(cell));
    let mut grid: Vec<Vec<[f32; 2]>> = vec![Vec::new(); gw * gh];
    let mut out = Vec::new();
    for &(_, i) in cands.iter() {
        if out.len() >= params.max_corners {
            break;
        }
        let p = to_xy(i);
        let (cx, cy) = (p[0] as usize / cell, p[1] as usize / cell);
        let near = (cy.saturating_sub(1)..(cy + 2).min(gh)).any(|gy| {
            (cx.saturating_sub(1)..(cx + 2).min(gw)).any(|gx| {
                grid[gy * gw + gx]
                    .iter()
                    .any(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < md * md)
            })
        });
        if !near {
            grid[cy * gw + cx].push(p);
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_eigenvalues_equal_separable_box_sums_bit_for_bit() {
        for (w, h) in [(37, 23), (4, 3), (1, 2)] {
            let img = GrayImage::from_fn(w, h, |x, y| {
                ((x * 31 + y * 17) % 23) as f32 * 7.0 + (x as f32 * 0.37).sin() * 11.0
            });
            let (gx, gy) = filter::sobel(&img);
            let product = |f: fn(f32, f32) -> f32| GrayImage {
                width: w,
                height: h,
                data: gx
                    .data
                    .iter()
                    .zip(&gy.data)
                    .map(|(&a, &b)| f(a, b))
                    .collect(),
            };
            for block in [1, 3, 5] {
                let k = vec![1.0f32; block];
                let sxx = filter::separable(&product(|a, _| a * a), &k, &k);
                let sxy = filter::separable(&product(|a, b| a * b), &k, &k);
                let syy = filter::separable(&product(|_, b| b * b), &k, &k);
                let expected: Vec<f32> = (0..w * h)
                    .map(|i| {
                        let (a, b, c) = (sxx.data[i] * 0.5, sxy.data[i], syy.data[i] * 0.5);
                        (a + c) - ((a - c) * (a - c) + b * b).sqrt()
                    })
                    .collect();
                assert_eq!(
                    min_eigenvalues(&img, block).data,
                    expected,
                    "{w}x{h}, block {block}"
                );
            }
        }
    }

    #[test]
    fn finds_the_corners_of_a_square() {
        let img = GrayImage::from_fn(40, 40, |x, y| {
            if (10..30).contains(&x) && (10..30).contains(&y) {
                200.0
            } else {
                0.0
            }
        });
        let params = CornerParams {
            max_corners: 4,
            quality_level: 0.1,
            min_distance: 5.0,
            block_size: 3,
        };
        let pts = good_features(&img, &params, None);
        assert_eq!(pts.len(), 4, "{pts:?}");
        for p in &pts {
            let near_corner = [[10.0, 10.0], [29.0, 10.0], [10.0, 29.0], [29.0, 29.0]]
                .iter()
                .any(|c: &[f32; 2]| (c[0] - p[0]).abs() <= 1.5 && (c[1] - p[1]).abs() <= 1.5);
            assert!(near_corner, "{p:?}");
        }
        let mut mask = FeatureMask::all(40, 40);
        mask.clear_box(0.0, 0.0, 20.0, 40.0);
        assert!(good_features(&img, &params, Some(&mask))
            .iter()
            .all(|p| p[0] >= 20.0));
        let flat = GrayImage::zeros(40, 40);
        assert!(good_features(&flat, &params, None).is_empty());
    }

    #[test]
    fn non_finite_min_distance_neither_panics_nor_hangs() {
        // A NaN distance used to give a zero grid cell and a division by zero.
        let img = GrayImage::from_fn(40, 40, |x, y| {
            if (10..30).contains(&x) && (10..30).contains(&y) {
                200.0
            } else {
                0.0
            }
        });
        let with = |min_distance| CornerParams {
            max_corners: 4,
            quality_level: 0.1,
            min_distance,
            block_size: 3,
        };
        // NaN is no limit (as a distance of at most 1): the count limits the result.
        assert_eq!(good_features(&img, &with(f64::NAN), None).len(), 4);
        // An infinite or huge distance keeps only the strongest corner.
        for md in [f64::INFINITY, 1e30, 1e300] {
            assert_eq!(good_features(&img, &with(md), None).len(), 1, "{md}");
        }
    }

    #[test]
    fn a_reused_scratch_gives_the_corners_of_a_fresh_one() {
        let tex = |w: usize, h: usize, seed: usize| {
            GrayImage::from_fn(w, h, |x, y| {
                (((x * 31 + y * 17 + seed) % 23) as f32 * 7.0) + (x as f32 * 0.37).sin() * 11.0
            })
        };
        let mut scratch = CornerScratch::default();
        // Larger, then smaller, then other-shaped images and block sizes through one scratch.
        for (w, h, block, seed) in [
            (60, 50, 5, 1),
            (37, 23, 3, 2),
            (23, 41, 3, 3),
            (12, 9, 1, 4),
        ] {
            let img = tex(w, h, seed);
            let params = CornerParams {
                max_corners: 50,
                quality_level: 0.05,
                min_distance: 2.0,
                block_size: block,
            };
            let fresh = good_features(&img, &params, None);
            assert!(!fresh.is_empty(), "{w}x{h}");
            assert_eq!(
                good_features_with(&img, &params, None, &mut scratch),
                fresh,
                "{w}x{h}, block {block}"
            );
            assert_eq!(
                scratch.eig,
                min_eigenvalues(&img, block).data,
                "{w}x{h}, block {block}"
            );
        }
    }

    #[test]
    fn row_max_equals_a_running_maximum() {
        let mut row: Vec<f32> = (0..37).map(|i| (i * 13 % 17) as f32 - 5.0).collect();
        row[20] = 99.0;
        let allowed: Vec<bool> = (0..30).map(|i| i % 3 != 2 && i != 20).collect();
        for n in [0, 1, 7, 8, 9, 20, 21, 37] {
            let r = &row[..n];
            let plain = r.iter().fold(0.0f32, |m, &v| m.max(v));
            assert_eq!(row_max(0.0, r, None), plain, "{n}");
            let masked = r
                .iter()
                .zip(&allowed)
                .fold(-1.0f32, |m, (&v, &a)| m.max(if a { v } else { 0.0 }));
            assert_eq!(row_max(-1.0, r, Some(&allowed)), masked, "{n}");
        }
        assert_eq!(row_max(0.0, &row, None), 99.0);
        assert_eq!(row_max(0.0, &row, Some(&allowed)), 11.0);
        assert_eq!(row_max(0.0, &[f32::NAN, 2.0, f32::NAN], None), 2.0);
    }

    #[test]
    fn corners_equal_a_per_pixel_reference_with_and_without_a_mask() {
        // Sparse peaks on a flat, slightly noisy background, so that most pixels lie below the
        // threshold (the case the block skip is for), and some peaks sit at block edges.
        let img = GrayImage::from_fn(83, 47, |x, y| {
            let peak = (x % 9 == 4 && y % 7 == 3)
                || (x % 8 == 1 && y % 11 == 5)
                || (x == 81 && y == 20)
                || (x == 1 && y == 1);
            (if peak { 90.0 } else { 0.0 }) + ((x * 7 + y * 13) % 5) as f32 * 0.01
        });
        let params = CornerParams {
            max_corners: 10_000,
            quality_level: 0.6,
            min_distance: 0.0,
            block_size: 3,
        };
        let mut mask = FeatureMask::all(83, 47);
        mask.clear_box(30.0, 10.0, 60.0, 40.0);
        for m in [None, Some(&mask)] {
            let eig = min_eigenvalues(&img, 3);
            let ok = |x: usize, y: usize| m.is_none_or(|m| m.allows(x, y));
            let max = (0..47)
                .flat_map(|y| (0..83).map(move |x| (x, y)))
                .filter(|&(x, y)| ok(x, y))
                .fold(0.0f32, |a, (x, y)| a.max(eig.get(x, y)));
            let thresh = (0.6 * max as f64) as f32;
            let mut want: Vec<(f32, usize, usize)> = Vec::new();
            for y in 1..46 {
                for x in 1..82 {
                    let v = eig.get(x, y);
                    let top = (y - 1..=y + 1)
                        .flat_map(|yy| (x - 1..=x + 1).map(move |xx| (xx, yy)))
                        .all(|(xx, yy)| eig.get(xx, yy) <= v);
                    if v > thresh && ok(x, y) && top {
                        want.push((v, x, y));
                    }
                }
            }
            want.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.2, a.1).cmp(&(b.2, b.1))));
            let want: Vec<[f32; 2]> = want.iter().map(|c| [c.1 as f32, c.2 as f32]).collect();
            assert!(want.len() > 20, "{}", want.len());
            assert_eq!(
                good_features(&img, &params, m),
                want,
                "mask {}",
                m.is_some()
            );
        }
    }
}
