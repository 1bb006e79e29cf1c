//! The `f32` grayscale image.

use rotrack_core::ColorImage;

/// Errors of the image primitives (bad buffers and sizes from callers).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    /// A buffer whose length does not match the stated size.
    #[error("image buffer of {got} values does not match {width}x{height} (expected {expected})")]
    BadBuffer {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// The length the size implies.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// An image too small for the operation (e.g. smaller than the downscale factor).
    #[error("image of {width}x{height} is too small: {why}")]
    TooSmall {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// What needed more pixels.
        why: &'static str,
    },
}

/// A row-major grayscale image of `f32` intensities (0..255 for images made from 8-bit colour).
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` intensities, row by row.
    pub data: Vec<f32>,
}

// BT.601 luma weights, as OpenCV's COLOR_RGB2GRAY.
const LUMA: [f32; 3] = [0.299, 0.587, 0.114];

/// `acc[x] += l[2x] + l[2x + 1]`, with AVX2 where the CPU has it (same values on every path).
fn add_pair_sums(acc: &mut [f32], l: &[f32]) {
    #[inline(always)]
    fn body(acc: &mut [f32], l: &[f32]) {
        for (a, p) in acc.iter_mut().zip(l.chunks_exact(2)) {
            *a += p[0] + p[1];
        }
    }
    crate::avx2_or_portable!(body(acc: &mut [f32], l: &[f32]))
}

/// The luma of each RGB8 pixel of `rgb` into `out` (one per pixel), with AVX2 where the CPU has it
/// (the same operations in the same order on every path, so the same values).
fn luma_row(rgb: &[u8], out: &mut [f32]) {
    #[inline(always)]
    fn body(rgb: &[u8], out: &mut [f32]) {
        for (o, p) in out.iter_mut().zip(rgb.chunks_exact(3)) {
            *o = LUMA[0] * p[0] as f32 + LUMA[1] * p[1] as f32 + LUMA[2] * p[2] as f32;
        }
    }
    crate::avx2_or_portable!(body(rgb: &[u8], out: &mut [f32]))
}

impl GrayImage {
    /// Wraps a buffer, checking its length.
    pub fn new(width: usize, height: usize, data: Vec<f32>) -> Result<Self, ImageError> {
        let expected = width * height;
        if data.len() != expected {
            return Err(ImageError::BadBuffer {
                width,
                height,
                expected,
                got: data.len(),
            });
        }
        Ok(GrayImage {
            width,
            height,
            data,
        })
    }

    /// An image of zeros.
    pub fn zeros(width: usize, height: usize) -> Self {
        GrayImage {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        GrayImage {
            width,
            height,
            data,
        }
    }

    /// The luma of an RGB8 image.
    pub fn from_color(color: &ColorImage) -> Result<Self, ImageError> {
        Self::from_color_downscaled(color, 1)
    }

    /// The luma of an RGB8 image, averaged over `factor x factor` blocks (`factor >= 1`): the output
    /// is `(width / factor) x (height / factor)`, trailing pixels dropped as `cv2.resize(w // f, h // f)`.
    ///
    /// Converting and downscaling in one pass reads the colour buffer once.
    pub fn from_color_downscaled(color: &ColorImage, factor: usize) -> Result<Self, ImageError> {
        let (w, h) = (color.width as usize, color.height as usize);
        let expected = w * h * 3;
        if color.data.len() != expected {
            return Err(ImageError::BadBuffer {
                width: w,
                height: h,
                expected,
                got: color.data.len(),
            });
        }
        let f = factor.max(1);
        let (ow, oh) = (w / f, h / f);
        if ow == 0 || oh == 0 {
            return Err(ImageError::TooSmall {
                width: w,
                height: h,
                why: "smaller than the downscale factor",
            });
        }
        let mut data = vec![0.0f32; ow * oh];
        let norm = 1.0 / (f * f) as f32;
        let mut acc = vec![0.0f32; ow];
        let mut lum = vec![0.0f32; ow * f];
        for (oy, out_row) in data.chunks_exact_mut(ow).enumerate() {
            acc.iter_mut().for_each(|a| *a = 0.0);
            for y in oy * f..oy * f + f {
                // The row's luma first (a loop the compiler vectorises), then the block sums, in
                // the order of a per-pixel loop: `0 + l0 + l1 + ...`, so every value is the same.
                luma_row(&color.data[y * w * 3..(y * w + ow * f) * 3], &mut lum);
                if f == 2 {
                    add_pair_sums(&mut acc, &lum);
                } else {
                    for (a, block) in acc.iter_mut().zip(lum.chunks_exact(f)) {
                        *a += block.iter().fold(0.0f32, |s, v| s + v);
                    }
                }
            }
            for (o, a) in out_row.iter_mut().zip(&acc) {
                *o = a * norm;
            }
        }
        Ok(GrayImage {
            width: ow,
            height: oh,
            data,
        })
    }

    /// The image averaged over `factor x factor` blocks (`factor >= 1`), trailing pixels dropped.
    pub fn downscale(&self, factor: usize) -> Result<Self, ImageError> {
        let f = factor.max(1);
        if f == 1 {
            return Ok(self.clone());
        }
        let (ow, oh) = (self.width / f, self.height / f);
        if ow == 0 || oh == 0 {
            return Err(ImageError::TooSmall {
                width: self.width,
                height: self.height,
                why: "smaller than the downscale factor",
            });
        }
        let norm = 1.0 / (f * f) as f32;
        if f == 2 {
            // The pyramid's case: row pair sums with the wide kernel, in the order of the
            // per-pixel loop below (`(0 + (a + b)) + (c + d)`), so the same values.
            let mut data = vec![0.0f32; ow * oh];
            for (oy, out) in data.chunks_exact_mut(ow).enumerate() {
                for y in 2 * oy..2 * oy + 2 {
                    add_pair_sums(out, &self.data[y * self.width..y * self.width + 2 * ow]);
                }
                out.iter_mut().for_each(|v| *v *= norm);
            }
            return Ok(GrayImage {
                width: ow,
                height: oh,
                data,
            });
        }
        Ok(GrayImage::from_fn(ow, oh, |x, y| {
            let mut s = 0.0;
            for yy in y * f..y * f + f {
                let row = &self.data[yy * self.width + x * f..yy * self.width + x * f + f];
                s += row.iter().sum::<f32>();
            }
            s * norm
        }))
    }

    /// The pixel at `(x, y)` (must be inside).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Row `y`.
    #[inline]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// The pixel at `(x, y)` with coordinates clamped into the image (replicated border).
    #[inline]
    pub fn get_clamped(&self, x: isize, y: isize) -> f32 {
        let xc = x.clamp(0, self.width as isize - 1) as usize;
        let yc = y.clamp(0, self.height as isize - 1) as usize;
        self.data[yc * self.width + xc]
    }

    /// Bilinear interpolation at `(x, y)` (pixel centres at integer coordinates), replicated border.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let fx = x.floor();
        let fy = y.floor();
        let (ax, ay) = (x - fx, y - fy);
        let (x0, y0) = (fx as isize, fy as isize);
        if x0 >= 0 && y0 >= 0 && (x0 as usize) + 1 < self.width && (y0 as usize) + 1 < self.height {
            let i = y0 as usize * self.width + x0 as usize;
            let d = &self.data;
            let top = d[i] + ax * (d[i + 1] - d[i]);
            let bot = d[i + self.width] + ax * (d[i + self.width + 1] - d[i + self.width]);
            return top + ay * (bot - top);
        }
        let p00 = self.get_clamped(x0, y0);
        let p10 = self.get_clamped(x0 + 1, y0);
        let p01 = self.get_clamped(x0, y0 + 1);
        let p11 = self.get_clamped(x0 + 1, y0 + 1);
        let top = p00 + ax * (p10 - p00);
        let bot = p01 + ax * (p11 - p01);
        top + ay * (bot - top)
    }

    /// Whether `(x, y)` lies where [`Self::sample`] needs no border replication.
    #[inline]
    pub fn contains_interior(&self, x: f32, y: f32) -> bool {
        x >= 0.0 && y >= 0.0 && x < (self.width - 1) as f32 && y < (self.height - 1) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_of_color_matches_bt601_and_downscale_averages_blocks() {
        let data: Vec<u8> = (0..4 * 2 * 3).map(|i| (i * 10) as u8).collect();
        let c = ColorImage::new(4, 2, data).unwrap();
        let g = GrayImage::from_color(&c).unwrap();
        let expected = c.to_gray_f32();
        for (a, b) in g.data.iter().zip(&expected) {
            assert!((a - b).abs() < 1e-4);
        }
        let d = GrayImage::from_color_downscaled(&c, 2).unwrap();
        assert_eq!((d.width, d.height), (2, 1));
        let mean = (g.get(0, 0) + g.get(1, 0) + g.get(0, 1) + g.get(1, 1)) / 4.0;
        assert!((d.get(0, 0) - mean).abs() < 1e-3);
        assert_eq!(g.downscale(2).unwrap().data.len(), 2);
        let bad = ColorImage {
            width: 4,
            height: 2,
            data: vec![0; 5],
        };
        assert!(matches!(
            GrayImage::from_color(&bad),
            Err(ImageError::BadBuffer { .. })
        ));
        assert!(matches!(
            GrayImage::from_color_downscaled(&c, 3),
            Err(ImageError::TooSmall { .. })
        ));
    }

    #[test]
    fn bilinear_sampling_is_exact_on_a_plane_and_clamps_outside() {
        let g = GrayImage::from_fn(8, 6, |x, y| 2.0 * x as f32 + 3.0 * y as f32);
        assert!((g.sample(2.25, 3.5) - (4.5 + 10.5)).abs() < 1e-5);
        assert!((g.sample(6.9, 4.99) - (13.8 + 14.97)).abs() < 1e-4);
        assert_eq!(g.sample(-5.0, -5.0), 0.0);
        assert!((g.sample(100.0, 0.0) - 14.0).abs() < 1e-6);
    }

    #[test]
    fn halving_equals_the_per_pixel_block_loop_bit_for_bit_on_both_paths() {
        let (w, h) = (41usize, 13usize);
        let g = GrayImage::from_fn(w, h, |x, y| ((x * 31 + y * 17) % 97) as f32 * 0.37 + 0.01);
        let was = crate::simd::portable();
        for portable in [false, true] {
            // Both paths give the same values, so other tests running meanwhile are unaffected.
            crate::simd::force_portable(portable);
            let d = g.downscale(2).unwrap();
            crate::simd::force_portable(was);
            assert_eq!((d.width, d.height), (w / 2, h / 2));
            for oy in 0..h / 2 {
                for ox in 0..w / 2 {
                    let mut s = 0.0f32;
                    for y in 2 * oy..2 * oy + 2 {
                        s += g.get(2 * ox, y) + g.get(2 * ox + 1, y);
                    }
                    assert_eq!(
                        d.get(ox, oy).to_bits(),
                        (s * 0.25).to_bits(),
                        "({ox}, {oy})"
                    );
                }
            }
        }
    }

    #[test]
    fn downscaled_grey_equals_the_per_pixel_block_loop_bit_for_bit() {
        let (w, h) = (37usize, 11usize);
        let data: Vec<u8> = (0..w * h * 3).map(|i| (i * 97 % 251) as u8).collect();
        let c = ColorImage {
            width: w as u32,
            height: h as u32,
            data,
        };
        for f in 1..=3 {
            let d = GrayImage::from_color_downscaled(&c, f).unwrap();
            let norm = 1.0 / (f * f) as f32;
            for oy in 0..h / f {
                for ox in 0..w / f {
                    let mut a = 0.0f32;
                    for y in oy * f..oy * f + f {
                        let mut s = 0.0f32;
                        for x in ox * f..ox * f + f {
                            let p = &c.data[(y * w + x) * 3..(y * w + x) * 3 + 3];
                            s += LUMA[0] * p[0] as f32
                                + LUMA[1] * p[1] as f32
                                + LUMA[2] * p[2] as f32;
                        }
                        a += s;
                    }
                    assert_eq!(
                        d.get(ox, oy).to_bits(),
                        (a * norm).to_bits(),
                        "f {f} ({ox}, {oy})"
                    );
                }
            }
        }
    }
}
