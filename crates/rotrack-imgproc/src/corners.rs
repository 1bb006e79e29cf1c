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

/// The smaller eigenvalue of the structure tensor summed over `block x block` boxes.
///
/// The box sums are those of [`filter::separable`] with a kernel of ones on each product image
/// (`gx²`, `gx gy`, `gy²`), same operations in the same order, but computed in one pass over
/// the rows with six image buffers instead of twelve. Compiled for AVX2 too, chosen at run time
/// (the same operations in the same order, so the same values).
pub fn min_eigenvalues(img: &GrayImage, block: usize) -> GrayImage {
    crate::avx2_or_portable!(min_eigenvalues_body(img: &GrayImage, block: usize) -> GrayImage)
}

#[inline(always)]
fn min_eigenvalues_body(img: &GrayImage, block: usize) -> GrayImage {
    let (gx, gy) = filter::sobel(img);
    let (w, h) = (img.width, img.height);
    let n = w * h;
    let boxk = vec![1.0f32; block.max(1) | 1];
    let r = boxk.len() / 2;
    // Horizontal box sums of the three products, row by row.
    let (mut hxx, mut hxy, mut hyy) = (vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]);
    let (mut pa, mut pb) = (vec![0.0f32; w + 2 * r], vec![0.0f32; w + 2 * r]);
    let (mut pxx, mut pxy, mut pyy) = (
        vec![0.0f32; w + 2 * r],
        vec![0.0f32; w + 2 * r],
        vec![0.0f32; w + 2 * r],
    );
    for y in 0..h {
        filter::pad_row_reflect101(gx.row(y), r, &mut pa);
        filter::pad_row_reflect101(gy.row(y), r, &mut pb);
        for ((((a, b), xx), xy), yy) in pa.iter().zip(&pb).zip(&mut pxx).zip(&mut pxy).zip(&mut pyy)
        {
            *xx = a * a;
            *xy = a * b;
            *yy = b * b;
        }
        let row = y * w..(y + 1) * w;
        filter::convolve_row(&pxx, &boxk, &mut hxx[row.clone()]);
        filter::convolve_row(&pxy, &boxk, &mut hxy[row.clone()]);
        filter::convolve_row(&pyy, &boxk, &mut hyy[row]);
    }
    // Vertical box sums (accumulated from zero in kernel order, as `separable`), then the
    // eigenvalue.
    let mut data = vec![0.0f32; n];
    let (mut sxx, mut sxy, mut syy) = (vec![0.0f32; w], vec![0.0f32; w], vec![0.0f32; w]);
    for (y, out) in data.chunks_exact_mut(w.max(1)).enumerate().take(h) {
        sxx.fill(0.0);
        sxy.fill(0.0);
        syy.fill(0.0);
        for (j, &k) in boxk.iter().enumerate() {
            let sy = filter::reflect101(y as isize + j as isize - r as isize, h);
            let src = sy * w..(sy + 1) * w;
            for (d, s) in sxx.iter_mut().zip(&hxx[src.clone()]) {
                *d += k * s;
            }
            for (d, s) in sxy.iter_mut().zip(&hxy[src.clone()]) {
                *d += k * s;
            }
            for (d, s) in syy.iter_mut().zip(&hyy[src]) {
                *d += k * s;
            }
        }
        for (((o, xx), xy), yy) in out.iter_mut().zip(&sxx).zip(&sxy).zip(&syy) {
            let (a, b, c) = (xx * 0.5, *xy, yy * 0.5);
            *o = (a + c) - ((a - c) * (a - c) + b * b).sqrt();
        }
    }
    GrayImage {
        width: w,
        height: h,
        data,
    }
}

/// The corners of `img` (pixel coordinates), strongest first.
pub fn good_features(
    img: &GrayImage,
    params: &CornerParams,
    mask: Option<&FeatureMask>,
) -> Vec<[f32; 2]> {
    let (w, h) = (img.width, img.height);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    let eig = min_eigenvalues(img, params.block_size);
    let allowed = |x: usize, y: usize| mask.is_none_or(|m| m.allows(x, y));
    // The strongest allowed response, row by row (a maximum, exact in any order; a masked pixel
    // counts as 0, which the running maximum, never below 0, ignores).
    let mut max = 0.0f32;
    for y in 0..h {
        let row = eig.row(y);
        max = match mask {
            None => row.iter().fold(max, |m, &v| m.max(v)),
            Some(m) => {
                let allowed_row: &[bool] = if y < m.height {
                    &m.allowed[y * m.width..(y + 1) * m.width]
                } else {
                    &[]
                };
                // `allows` is false beyond the mask's width: such pixels are skipped by the zip.
                row.iter()
                    .zip(allowed_row)
                    .fold(max, |m, (&v, &a)| m.max(if a { v } else { 0.0 }))
            }
        };
    }
    if max <= 0.0 {
        return Vec::new();
    }
    let thresh = (params.quality_level * max as f64) as f32;
    // Local maxima of a 3x3 neighbourhood above the threshold (OpenCV skips the outer pixel ring).
    let mut cands: Vec<(f32, u32)> = Vec::new();
    for y in 1..h - 1 {
        let (up, mid, dn) = (eig.row(y - 1), eig.row(y), eig.row(y + 1));
        for x in 1..w - 1 {
            let v = mid[x];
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
    for &(_, i) in &cands {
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
}
