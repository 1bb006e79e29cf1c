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

/// Convolves each row with `kx` and then each column with `ky` (both odd length).
pub fn separable(img: &GrayImage, kx: &[f32], ky: &[f32]) -> GrayImage {
    let (w, h) = (img.width, img.height);
    let rx = kx.len() / 2;
    let ry = ky.len() / 2;
    let mut tmp = vec![0.0f32; w * h];
    let mut padded = vec![0.0f32; w + 2 * rx];
    for y in 0..h {
        let row = img.row(y);
        for (i, p) in padded.iter_mut().enumerate() {
            *p = row[reflect101(i as isize - rx as isize, w)];
        }
        let out = &mut tmp[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let win = &padded[x..x + kx.len()];
            *o = win.iter().zip(kx).map(|(a, b)| a * b).sum();
        }
    }
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        let dst = &mut out[y * w..(y + 1) * w];
        for (j, &k) in ky.iter().enumerate() {
            let sy = reflect101(y as isize + j as isize - ry as isize, h);
            let src = &tmp[sy * w..(sy + 1) * w];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += k * s;
            }
        }
    }
    GrayImage {
        width: w,
        height: h,
        data: out,
    }
}

/// Gaussian blur with an odd `ksize x ksize` kernel (`sigma <= 0`: OpenCV's default for the size).
pub fn gaussian_blur(img: &GrayImage, ksize: usize, sigma: f64) -> GrayImage {
    let k = gaussian_kernel(ksize, sigma);
    separable(img, &k, &k)
}

/// One pyramid step down: blur with `[1 4 6 4 1] / 16` in both directions and keep every other
/// row and column, giving `((w + 1) / 2) x ((h + 1) / 2)` as OpenCV's `pyrDown`.
pub fn pyr_down(img: &GrayImage) -> GrayImage {
    const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let (w, h) = (img.width, img.height);
    let (ow, oh) = (w.div_ceil(2), h.div_ceil(2));
    // Horizontal pass at even columns only, then vertical at even rows only.
    let mut tmp = vec![0.0f32; ow * h];
    let mut padded = vec![0.0f32; w + 4];
    for y in 0..h {
        let row = img.row(y);
        for (i, p) in padded.iter_mut().enumerate() {
            *p = row[reflect101(i as isize - 2, w)];
        }
        let out = &mut tmp[y * ow..(y + 1) * ow];
        for (ox, o) in out.iter_mut().enumerate() {
            let p = &padded[2 * ox..2 * ox + 5];
            *o = K[0] * (p[0] + p[4]) + K[1] * (p[1] + p[3]) + K[2] * p[2];
        }
    }
    let mut out = vec![0.0f32; ow * oh];
    for oy in 0..oh {
        let dst = &mut out[oy * ow..(oy + 1) * ow];
        for (j, &k) in K.iter().enumerate() {
            let sy = reflect101(2 * oy as isize + j as isize - 2, h);
            let src = &tmp[sy * ow..(sy + 1) * ow];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += k * s;
            }
        }
    }
    GrayImage {
        width: ow,
        height: oh,
        data: out,
    }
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
/// so that a ramp of slope 1 gives 1.
fn gradients3(img: &GrayImage, a: f32, b: f32) -> (GrayImage, GrayImage) {
    let (w, h) = (img.width, img.height);
    let norm = 1.0 / (2.0 * (2.0 * a + b));
    let mut gx = vec![0.0f32; w * h];
    let mut gy = vec![0.0f32; w * h];
    for y in 0..h {
        let up = img.row(reflect101(y as isize - 1, h));
        let mid = img.row(y);
        let dn = img.row(reflect101(y as isize + 1, h));
        for x in 0..w {
            let xl = reflect101(x as isize - 1, w);
            let xr = reflect101(x as isize + 1, w);
            let dx = a * (up[xr] - up[xl]) + b * (mid[xr] - mid[xl]) + a * (dn[xr] - dn[xl]);
            let dy = a * (dn[xl] - up[xl]) + b * (dn[x] - up[x]) + a * (dn[xr] - up[xr]);
            gx[y * w + x] = dx * norm;
            gy[y * w + x] = dy * norm;
        }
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

    #[test]
    fn pyramid_halves_sizes_and_keeps_mean() {
        let img = GrayImage::from_fn(33, 20, |x, y| ((x * 7 + y * 3) % 11) as f32);
        let p = pyramid(&img, 4, 4);
        let sizes: Vec<_> = p.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, vec![(33, 20), (17, 10), (9, 5)]);
        let c = GrayImage::from_fn(10, 10, |_, _| 3.0);
        assert!(pyr_down(&c).data.iter().all(|v| (v - 3.0).abs() < 1e-5));
    }
}
