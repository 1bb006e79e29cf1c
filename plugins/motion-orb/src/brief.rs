//! Oriented keypoints and rotated BRIEF descriptors (the "rBRIEF" half of ORB, Rublee et al. 2011):
//! orientation from the intensity centroid of a circular patch, then 256 intensity comparisons on
//! a smoothed image at point pairs rotated by that orientation.
//!
//! The pair pattern is our own: drawn once from an isotropic Gaussian (sigma = patch / 5, the BRIEF
//! paper's best choice) with a fixed seed, not ORB's learned table.

use rotrack_imgproc::{GrayImage, SplitMix64};

/// Radius of the orientation patch (ORB's 31x31 patch).
pub const PATCH_RADIUS: usize = 15;
/// Largest |coordinate| of a pattern point, so that rotated points stay inside the patch.
const PATTERN_EXTENT: f64 = 10.5;
/// Orientation bins of the precomputed rotated patterns (12 degrees each, as ORB).
const ANGLE_BINS: usize = 30;

/// A 256-bit binary descriptor.
pub type Descriptor = [u64; 4];

/// Hamming distance between two descriptors.
#[inline]
pub fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
    (a[0] ^ b[0]).count_ones()
        + (a[1] ^ b[1]).count_ones()
        + (a[2] ^ b[2]).count_ones()
        + (a[3] ^ b[3]).count_ones()
}

/// The comparison pattern, pre-rotated for every orientation bin as offsets into an image of a
/// given width.
pub struct Pattern {
    width: usize,
    /// `[bin][bit] = (offset_a, offset_b)`.
    rotated: Vec<[(isize, isize); 256]>,
    /// Half-widths of the circular orientation patch per row offset `0..=PATCH_RADIUS`.
    umax: [usize; PATCH_RADIUS + 1],
}

impl Pattern {
    /// The pattern for images `width` pixels wide.
    pub fn new(width: usize, seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let sigma = (2.0 * PATCH_RADIUS as f64 + 1.0) / 5.0;
        let mut draw = || loop {
            let (x, y) = (rng.normal() * sigma, rng.normal() * sigma);
            if x.abs() <= PATTERN_EXTENT && y.abs() <= PATTERN_EXTENT {
                return (x, y);
            }
        };
        let pairs: Vec<((f64, f64), (f64, f64))> = (0..256).map(|_| (draw(), draw())).collect();
        let w = width as isize;
        let rotated = (0..ANGLE_BINS)
            .map(|bin| {
                let a = bin as f64 * std::f64::consts::TAU / ANGLE_BINS as f64;
                let (s, c) = a.sin_cos();
                let off = |(x, y): (f64, f64)| {
                    let (rx, ry) = (
                        (c * x - s * y).round() as isize,
                        (s * x + c * y).round() as isize,
                    );
                    ry * w + rx
                };
                let mut t = [(0isize, 0isize); 256];
                for (slot, &(p, q)) in t.iter_mut().zip(&pairs) {
                    *slot = (off(p), off(q));
                }
                t
            })
            .collect();
        let mut umax = [0usize; PATCH_RADIUS + 1];
        for (v, u) in umax.iter_mut().enumerate() {
            let r = PATCH_RADIUS as f64 + 0.5;
            *u = (r * r - (v * v) as f64)
                .max(0.0)
                .sqrt()
                .floor()
                .min(PATCH_RADIUS as f64) as usize;
        }
        Pattern {
            width,
            rotated,
            umax,
        }
    }

    /// The image width the offsets were made for.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The orientation (radians) of the intensity centroid of the circular patch around `(x, y)`,
    /// which must be at least [`PATCH_RADIUS`] from the border.
    pub fn orientation(&self, img: &GrayImage, x: usize, y: usize) -> f32 {
        let (mut m10, mut m01) = (0.0f32, 0.0f32);
        let r = PATCH_RADIUS;
        for dv in 0..=r {
            let u = self.umax[dv];
            let up = img.row(y - dv);
            let dn = img.row(y + dv);
            let mut row_sum_diff = 0.0f32;
            for du in 0..=2 * u {
                let xx = x + du - u;
                let dx = du as f32 - u as f32;
                if dv == 0 {
                    m10 += dx * up[xx];
                } else {
                    m10 += dx * (up[xx] + dn[xx]);
                    row_sum_diff += dn[xx] - up[xx];
                }
            }
            m01 += dv as f32 * row_sum_diff;
        }
        m01.atan2(m10)
    }

    /// The descriptor of the keypoint `(x, y)` with orientation `angle`, on the smoothed image
    /// `smooth` (same width as the pattern; the point at least [`PATCH_RADIUS`] from the border).
    pub fn describe(&self, smooth: &GrayImage, x: usize, y: usize, angle: f32) -> Descriptor {
        let tau = std::f32::consts::TAU;
        let bin = ((angle.rem_euclid(tau) / tau * ANGLE_BINS as f32).round() as usize) % ANGLE_BINS;
        let centre = (y * self.width + x) as isize;
        let d = &smooth.data;
        let mut out = [0u64; 4];
        for (k, &(a, b)) in self.rotated[bin].iter().enumerate() {
            let bit = d[(centre + a) as usize] < d[(centre + b) as usize];
            out[k / 64] |= (bit as u64) << (k % 64);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_points_to_the_bright_side_and_descriptors_tell_places_apart() {
        let p = Pattern::new(64, 1);
        let img = GrayImage::from_fn(64, 64, |x, _| x as f32);
        assert!(
            p.orientation(&img, 32, 32).abs() < 1e-3,
            "bright to the right: angle 0"
        );
        let img = GrayImage::from_fn(64, 64, |_, y| y as f32);
        assert!((p.orientation(&img, 32, 32) - std::f32::consts::FRAC_PI_2).abs() < 1e-3);
        let tex =
            |x: usize, y: usize| ((x * 37 + y * 91) % 17) as f32 + (x as f32 * 0.3).sin() * 5.0;
        let a = GrayImage::from_fn(64, 64, tex);
        let da = p.describe(&a, 32, 32, 0.0);
        assert_eq!(hamming(&da, &da), 0);
        let other = p.describe(&a, 35, 29, 0.0);
        assert!(
            hamming(&da, &other) > 40,
            "different places give different descriptors"
        );
    }
}
