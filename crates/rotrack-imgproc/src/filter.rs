//! Separable filters: Gaussian blur, pyramids, Sobel and Scharr gradients.
//!
//! Borders follow OpenCV's default `BORDER_REFLECT_101` (`gfedcb|abcdefgh|gfedcba`), so that results
//! near the border agree with the OpenCV-based references.

use crate::gray::GrayImage;

/// Index `i` reflected into `0..n` without repeating the edge pixel (`BORDER_REFLECT_101`).
#[inline]
pub fn reflect101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    // Loop, since very small images can reflect more than once.
    loop {
        if i < 0 {
            i = -i;
        } else if i >= n {
            i = 2 * n - 2 - i;
        } else {
            return i as usize;
        }
    }
}

/// A normalised 1-D Gaussian kernel of odd length `ksize`. `sigma <= 0` picks OpenCV's choice: its
/// fixed binomial tables up to length 7, else `sigma = 0.3 * ((ksize - 1) / 2 - 1) + 0.8`.
pub fn gaussian_kernel(ksize: usize, sigma: f64) -> Vec<f32> {
    let n = ksize.max(1) | 1;
    if sigma <= 0.0 {
        match n {
            1 => return vec![1.0],
            3 => return vec![0.25, 0.5, 0.25],
            5 => return vec![0.0625, 0.25, 0.375, 0.25, 0.0625],
            7 => {
                return vec![
                    0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125,
                ]
            }
            _ => {}
        }
    }
    let sigma = if sigma > 0.0 {
        sigma
    } else {
        0.3 * ((n as f64 - 1.0) * 0.5 - 1.0) + 0.8
    };
    let c = (n as f64 - 1.0) / 2.0;
    let k: Vec<f64> = (0..n)
        .map(|i| (-((i as f64 - c).powi(2)) / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = k.iter().sum();
    k.iter().map(|v| (v / s) as f32).collect()
}

/// Fills `padded` (`row.len() + 2 * r` long) with `row` and `r` reflected pixels on each side
/// (`BORDER_REFLECT_101`); only the border pixels are reflected one by one. A buffer of another
/// length gets the same layout as far as it goes (zeros for an empty row).
#[inline(always)]
pub fn pad_row_reflect101(row: &[f32], r: usize, padded: &mut [f32]) {
    let w = row.len();
    if w == 0 {
        padded.fill(0.0);
        return;
    }
    let start = r.min(padded.len());
    let inner = (padded.len() - start).min(w);
    padded[start..start + inner].copy_from_slice(&row[..inner]);
    for i in (0..start).chain(start + inner..padded.len()) {
        padded[i] = row[reflect101(i as isize - r as isize, w)];
    }
}

/// `out[x] = Σ_j k[j] · padded[x + j]`, summed in the order of `j` (as a sequential `sum`, so the
/// values do not depend on how the loop is vectorised across `x`); `padded` is at least
/// `out.len() + k.len() - 1` long.
#[inline(always)]
pub fn convolve_row(padded: &[f32], k: &[f32], out: &mut [f32]) {
    let Some((&k0, rest)) = k.split_first() else {
        out.fill(0.0);
        return;
    };
    for (o, p) in out.iter_mut().zip(padded) {
        *o = k0 * p;
    }
    for (j, &kj) in rest.iter().enumerate() {
        for (o, p) in out.iter_mut().zip(&padded[j + 1..]) {
            *o += kj * p;
        }
    }
}

/// Convolves each row with `kx` and then each column with `ky` (both odd length).
pub fn separable(img: &GrayImage, kx: &[f32], ky: &[f32]) -> GrayImage {
    let mut out = GrayImage::zeros(0, 0);
    separable_into(img, kx, ky, &mut Vec::new(), &mut out);
    out
}

/// [`separable`] into `out` (resized to the image), with `tmp` as scratch: buffers kept between
/// calls are reused instead of allocated (and page-faulted in) again.
pub fn separable_into(
    img: &GrayImage,
    kx: &[f32],
    ky: &[f32],
    tmp: &mut Vec<f32>,
    out: &mut GrayImage,
) {
    let (w, h) = (img.width, img.height);
    let rx = kx.len() / 2;
    let ry = ky.len() / 2;
    tmp.clear();
    tmp.resize(w * h, 0.0);
    let mut padded = vec![0.0f32; w + 2 * rx];
    for y in 0..h {
        pad_row_reflect101(img.row(y), rx, &mut padded);
        convolve_row(&padded, kx, &mut tmp[y * w..(y + 1) * w]);
    }
    out.width = w;
    out.height = h;
    out.data.clear();
    out.data.resize(w * h, 0.0);
    for y in 0..h {
        let dst = &mut out.data[y * w..(y + 1) * w];
        for (j, &k) in ky.iter().enumerate() {
            let sy = reflect101(y as isize + j as isize - ry as isize, h);
            let src = &tmp[sy * w..(sy + 1) * w];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += k * s;
            }
        }
    }
}

/// Gaussian blur with an odd `ksize x ksize` kernel (`sigma <= 0`: OpenCV's default for the size).
pub fn gaussian_blur(img: &GrayImage, ksize: usize, sigma: f64) -> GrayImage {
    let k = gaussian_kernel(ksize, sigma);
    separable(img, &k, &k)
}

/// [`gaussian_blur`] into `out`, with `tmp` as scratch (see [`separable_into`]).
pub fn gaussian_blur_into(
    img: &GrayImage,
    ksize: usize,
    sigma: f64,
    tmp: &mut Vec<f32>,
    out: &mut GrayImage,
) {
    let k = gaussian_kernel(ksize, sigma);
    separable_into(img, &k, &k, tmp, out);
}

/// One pyramid step down: blur with `[1 4 6 4 1] / 16` in both directions and keep every other
/// row and column, giving `((w + 1) / 2) x ((h + 1) / 2)` as OpenCV's `pyrDown`. Compiled for
/// AVX2 too, chosen at run time (the same operations in the same order, so the same values).
pub fn pyr_down(img: &GrayImage) -> GrayImage {
    let mut out = GrayImage::zeros(0, 0);
    pyr_down_into(img, &mut Vec::new(), &mut out);
    out
}

/// [`pyr_down`] into `out`, reusing its buffer and `tmp` (a caller keeps both from frame to
/// frame, so that nothing is allocated once they have grown): the same values.
pub fn pyr_down_into(img: &GrayImage, tmp: &mut Vec<f32>, out: &mut GrayImage) {
    crate::avx2_or_portable!(pyr_down_body(img: &GrayImage, tmp: &mut Vec<f32>, out: &mut GrayImage))
}

#[inline(always)]
fn pyr_down_body(img: &GrayImage, tmp: &mut Vec<f32>, dst_img: &mut GrayImage) {
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let (w, h) = (img.width, img.height);
    let (ow, oh) = (w.div_ceil(2), h.div_ceil(2));
    // Horizontal pass at even columns only, then vertical at even rows only. `tmp` is wholly
    // written before it is read; `out` is accumulated from zero.
    tmp.resize(ow * h, 0.0);
    let mut padded = vec![0.0f32; w + 4];
    for y in 0..h {
        pad_row_reflect101(img.row(y), 2, &mut padded);
        let out = &mut tmp[y * ow..(y + 1) * ow];
        for (ox, o) in out.iter_mut().enumerate() {
            let p = &padded[2 * ox..2 * ox + 5];
            *o = K[0] * (p[0] + p[4]) + K[1] * (p[1] + p[3]) + K[2] * p[2];
        }
    }
    // Every element is written by the first tap (added to an explicit 0.0, the same operation as
    // onto a zeroed buffer), so stale values of a reused buffer do no harm.
    let mut out = std::mem::take(&mut dst_img.data);
    out.resize(ow * oh, 0.0);
    for oy in 0..oh {
        let dst = &mut out[oy * ow..(oy + 1) * ow];
        for (j, &k) in K.iter().enumerate() {
            let sy = reflect101(2 * oy as isize + j as isize - 2, h);
            let src = &tmp[sy * ow..(sy + 1) * ow];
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
    *dst_img = GrayImage {
        width: ow,
        height: oh,
        data: out,
    };
}

/// A Gaussian pyramid: level 0 is `img`, each next level is [`pyr_down`] of the previous. Stops
/// early when a level would be smaller than `min_size` pixels on a side.
pub fn pyramid(img: &GrayImage, levels: usize, min_size: usize) -> Vec<GrayImage> {
    let mut out = vec![img.clone()];
    while out.len() < levels.max(1) {
        let last = &out[out.len() - 1];
        if last.width.div_ceil(2) < min_size || last.height.div_ceil(2) < min_size {
            break;
        }
        let next = pyr_down(last);
        out.push(next);
    }
    out
}

/// Horizontal and vertical gradients with a 3x3 derivative kernel `[-1 0 1] x [a b a]`, normalised
/// so that a ramp of slope 1 gives 1, written row by row into `gx` and `gy`: row `y` of the image
/// goes to `[origin + y * stride..][..width]` of each. Compiled for AVX2 too, chosen at run time
/// (the same operations in the same order, so the same values).
fn gradients3_into(
    img: &GrayImage,
    a: f32,
    b: f32,
    gx: &mut [f32],
    gy: &mut [f32],
    stride: usize,
    origin: usize,
) {
    crate::avx2_or_portable!(gradients3_into_body(
        img: &GrayImage,
        a: f32,
        b: f32,
        gx: &mut [f32],
        gy: &mut [f32],
        stride: usize,
        origin: usize,
    ))
}

#[inline(always)]
fn gradients3_into_body(
    img: &GrayImage,
    a: f32,
    b: f32,
    gx: &mut [f32],
    gy: &mut [f32],
    stride: usize,
    origin: usize,
) {
    let w = img.width;
    for y in 0..img.height {
        let o = origin + y * stride;
        gradient_row(img, y, a, b, &mut gx[o..o + w], &mut gy[o..o + w]);
    }
}

/// Row `y` of the gradients of [`gradients3_into`] into `ox` and `oy` (`width` long each); inlined
/// into its callers so that it is compiled for their instruction set.
#[inline(always)]
pub(crate) fn gradient_row(
    img: &GrayImage,
    y: usize,
    a: f32,
    b: f32,
    ox: &mut [f32],
    oy: &mut [f32],
) {
    let (w, h) = (img.width, img.height);
    let norm = 1.0 / (2.0 * (2.0 * a + b));
    let up = img.row(reflect101(y as isize - 1, h));
    let mid = img.row(y);
    let dn = img.row(reflect101(y as isize + 1, h));
    let at = |x: usize, xl: usize, xr: usize| {
        let dx = a * (up[xr] - up[xl]) + b * (mid[xr] - mid[xl]) + a * (dn[xr] - dn[xl]);
        let dy = a * (dn[xl] - up[xl]) + b * (dn[x] - up[x]) + a * (dn[xr] - up[xr]);
        (dx * norm, dy * norm)
    };
    // Border columns reflect; the interior needs no index arithmetic (and vectorises).
    for x in [0, w - 1] {
        let (dx, dy) = at(
            x,
            reflect101(x as isize - 1, w),
            reflect101(x as isize + 1, w),
        );
        ox[x] = dx;
        oy[x] = dy;
    }
    if w < 3 {
        return;
    }
    let rows = up.windows(3).zip(mid.windows(3)).zip(dn.windows(3));
    let outs = ox[1..w - 1].iter_mut().zip(&mut oy[1..w - 1]);
    for (((u, m), d), (gxo, gyo)) in rows.zip(outs) {
        let dx = a * (u[2] - u[0]) + b * (m[2] - m[0]) + a * (d[2] - d[0]);
        let dy = a * (d[0] - u[0]) + b * (d[1] - u[1]) + a * (d[2] - u[2]);
        *gxo = dx * norm;
        *gyo = dy * norm;
    }
}

/// [`gradients3_into`] as two new images.
fn gradients3(img: &GrayImage, a: f32, b: f32) -> (GrayImage, GrayImage) {
    let (w, h) = (img.width, img.height);
    let mut gx = vec![0.0f32; w * h];
    let mut gy = vec![0.0f32; w * h];
    if w > 0 {
        gradients3_into(img, a, b, &mut gx, &mut gy, w, 0);
    }
    (
        GrayImage {
            width: w,
            height: h,
            data: gx,
        },
        GrayImage {
            width: w,
            height: h,
            data: gy,
        },
    )
}

/// Sobel gradients (`[-1 0 1] x [1 2 1] / 8`): intensity change per pixel along x and y.
pub fn sobel(img: &GrayImage) -> (GrayImage, GrayImage) {
    gradients3(img, 1.0, 2.0)
}

/// Scharr gradients (`[-1 0 1] x [3 10 3] / 32`), more rotation-invariant than Sobel (what OpenCV's
/// pyramidal Lucas-Kanade uses).
pub fn scharr(img: &GrayImage) -> (GrayImage, GrayImage) {
    gradients3(img, 3.0, 10.0)
}

/// [`scharr`] written into caller buffers (e.g. padded ones): row `y` of the gradients goes to
/// `gx[origin + y * stride..][..width]` and the same of `gy`. `None`, writing nothing, when the
/// buffers are too short for that layout or `stride < width`.
pub fn scharr_into(
    img: &GrayImage,
    gx: &mut [f32],
    gy: &mut [f32],
    stride: usize,
    origin: usize,
) -> Option<()> {
    let (w, h) = (img.width, img.height);
    if w == 0 || h == 0 {
        return Some(());
    }
    let end = origin + (h - 1) * stride + w;
    if stride < w || gx.len() < end || gy.len() < end {
        return None;
    }
    gradients3_into(img, 3.0, 10.0, gx, gy, stride, origin);
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect101_mirrors_without_repeating_the_edge() {
        let v: Vec<usize> = (-3..8).map(|i| reflect101(i, 5)).collect();
        assert_eq!(v, vec![3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
        assert_eq!(reflect101(-1, 1), 0);
    }

    #[test]
    fn gaussian_kernel_matches_opencv_defaults() {
        assert_eq!(
            gaussian_kernel(5, 0.0),
            vec![0.0625, 0.25, 0.375, 0.25, 0.0625]
        );
        // getGaussianKernel(3, 1.5): exp(-1 / 4.5) normalised.
        let k = gaussian_kernel(3, 1.5);
        for (a, b) in k.iter().zip([0.3078, 0.3844, 0.3078]) {
            assert!((a - b).abs() < 1e-4, "{k:?}");
        }
        let k = gaussian_kernel(9, 0.0);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6 && k[4] > k[3]);
    }

    #[test]
    fn blur_keeps_constants_and_gradients_measure_slope() {
        let c = GrayImage::from_fn(9, 7, |_, _| 5.0);
        assert!(gaussian_blur(&c, 5, 1.0)
            .data
            .iter()
            .all(|v| (v - 5.0).abs() < 1e-5));
        let ramp = GrayImage::from_fn(9, 7, |x, y| 2.0 * x as f32 - 0.5 * y as f32);
        for (gx, gy) in [sobel(&ramp), scharr(&ramp)] {
            // Interior pixels see the true slope; reflected borders see 0.
            assert!((gx.get(4, 3) - 2.0).abs() < 1e-5 && (gy.get(4, 3) + 0.5).abs() < 1e-5);
            assert!(gx.get(0, 3).abs() < 1e-5);
        }
    }

    /// A texture with no symmetry, so that border handling errors show.
    fn texture(w: usize, h: usize) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            ((x * 31 + y * 17) % 23) as f32 * 7.0 + (x as f32 * 0.37).sin() * 11.0 - y as f32
        })
    }

    #[test]
    fn fast_paths_equal_the_direct_per_pixel_formulas_bit_for_bit() {
        for (w, h) in [(37, 23), (5, 4), (2, 3), (1, 1)] {
            let img = texture(w, h);
            // Separable convolution: the per-pixel reflected window and a sequential sum.
            let k = gaussian_kernel(7, 2.0);
            let r = k.len() / 2;
            let horizontal = GrayImage::from_fn(w, h, |x, y| {
                (0..k.len())
                    .map(|j| k[j] * img.get(reflect101(x as isize + j as isize - r as isize, w), y))
                    .sum()
            });
            let direct = GrayImage::from_fn(w, h, |x, y| {
                let mut v = 0.0f32;
                for (j, kj) in k.iter().enumerate() {
                    v +=
                        kj * horizontal.get(x, reflect101(y as isize + j as isize - r as isize, h));
                }
                v
            });
            assert_eq!(separable(&img, &k, &k), direct, "{w}x{h}");
            // Gradients: every pixel through reflect101.
            let (a, b) = (3.0f32, 10.0f32);
            let norm = 1.0 / (2.0 * (2.0 * a + b));
            let px = |x: isize, y: isize| img.get(reflect101(x, w), reflect101(y, h));
            let (gx, gy) = scharr(&img);
            for y in 0..h as isize {
                for x in 0..w as isize {
                    let dx = a * (px(x + 1, y - 1) - px(x - 1, y - 1))
                        + b * (px(x + 1, y) - px(x - 1, y))
                        + a * (px(x + 1, y + 1) - px(x - 1, y + 1));
                    let dy = a * (px(x - 1, y + 1) - px(x - 1, y - 1))
                        + b * (px(x, y + 1) - px(x, y - 1))
                        + a * (px(x + 1, y + 1) - px(x + 1, y - 1));
                    let (x, y) = (x as usize, y as usize);
                    assert_eq!(
                        (gx.get(x, y), gy.get(x, y)),
                        (dx * norm, dy * norm),
                        "{w}x{h}"
                    );
                }
            }
            // Into a padded layout: the same values, zeros around.
            let (stride, pad) = (w + 4, 2);
            let (mut px_, mut py_) = (vec![0.0; stride * (h + 4)], vec![0.0; stride * (h + 4)]);
            assert!(scharr_into(&img, &mut px_, &mut py_, stride, pad * stride + pad).is_some());
            assert_eq!(
                px_[(pad + h - 1) * stride + pad + w - 1],
                gx.get(w - 1, h - 1)
            );
            assert_eq!(px_[0], 0.0);
            if w * h > 3 {
                assert!(scharr_into(&img, &mut px_[..3], &mut py_, stride, 0).is_none());
            }
        }
        let mut padded = [9.0f32; 3];
        pad_row_reflect101(&[], 1, &mut padded);
        assert_eq!(padded, [0.0; 3]);
        pad_row_reflect101(&[1.0, 2.0, 3.0], 2, &mut padded);
        assert_eq!(
            padded,
            [3.0, 2.0, 1.0],
            "a short buffer gets the layout as far as it goes"
        );
    }

    #[test]
    fn pyramid_halves_sizes_and_keeps_mean() {
        let img = GrayImage::from_fn(33, 20, |x, y| ((x * 7 + y * 3) % 11) as f32);
        let p = pyramid(&img, 4, 4);
        let sizes: Vec<_> = p.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, vec![(33, 20), (17, 10), (9, 5)]);
        let c = GrayImage::from_fn(10, 10, |_, _| 3.0);
        assert!(pyr_down(&c).data.iter().all(|v| (v - 3.0).abs() < 1e-5));
    }

    #[test]
    fn pyr_down_into_dirty_reused_buffers_equals_pyr_down_bit_for_bit() {
        // Buffers left from a larger and from a smaller image, full of other values.
        for (w, h, (dw, dh)) in [(37, 23, (40, 30)), (37, 23, (3, 2)), (5, 4, (9, 9))] {
            let img = texture(w, h);
            let mut out = GrayImage::from_fn(dw, dh, |x, y| 1e6 + (x * y) as f32);
            let mut tmp = vec![f32::NAN; dw * dh * 3];
            pyr_down_into(&img, &mut tmp, &mut out);
            let fresh = pyr_down(&img);
            assert_eq!((out.width, out.height), (fresh.width, fresh.height));
            let bits = |g: &GrayImage| g.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&fresh), "{w}x{h} after {dw}x{dh}");
        }
    }
}
