//! Depth readings: the one depth-noise model every stage that compares depths uses, and the
//! robust window read of a depth image.
//!
//! Stereo RGB-D cameras (Intel RealSense D435 and kin) measure depth with a noise that grows with
//! the square of the distance: σ(z) = `sigma_at_1m · z²` (about 4 mm at 1 m, 15 mm at 2 m, 60 mm
//! at 4 m). The occlusion detector states the model ([`crate::OcclusionDetector::noise`]); the
//! target-point stage takes its agreement tolerances from the same model, so a camera with another
//! noise level is configured in one place (`[occlusion] sigma_at_1m`).

use serde::{Deserialize, Serialize};

use crate::image::DepthImage;

/// The depth noise model: σ(z) = `sigma_at_1m · z²` metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthNoise {
    /// Depth noise σ at 1 m, metres.
    pub sigma_at_1m: f64,
}

impl Default for DepthNoise {
    /// The D435's noise level, 4 mm at 1 m.
    fn default() -> Self {
        DepthNoise::D435
    }
}

impl DepthNoise {
    /// An Intel RealSense D435: σ = 4 mm at 1 m.
    pub const D435: DepthNoise = DepthNoise { sigma_at_1m: 0.004 };

    /// σ of one reading at depth `z_m`, metres.
    #[inline]
    pub fn sigma(&self, z_m: f64) -> f64 {
        self.sigma_at_1m * z_m * z_m
    }

    /// `k` σ of one reading at depth `z_m`, metres (a tolerance of `k` standard deviations).
    #[inline]
    pub fn sigmas(&self, k: f64, z_m: f64) -> f64 {
        k * self.sigma_at_1m * z_m * z_m
    }

    /// σ of the difference of two independent readings at depth `z_m` (√2 σ(z)), metres: what a
    /// frame-to-frame depth change is compared against.
    #[inline]
    pub fn difference_sigma(&self, z_m: f64) -> f64 {
        std::f64::consts::SQRT_2 * self.sigma_at_1m * z_m * z_m
    }

    /// σ of the median of `n` independent readings at depth `z_m`, metres: `σ(z) √(π / 2n)`
    /// (the median's large-sample efficiency), and `σ(z)` itself for fewer than three readings.
    /// Independent pixel noise is the model's assumption; a camera whose noise is correlated
    /// across a window states a larger `sigma_at_1m`.
    #[inline]
    pub fn median_sigma(&self, z_m: f64, n: usize) -> f64 {
        let s = self.sigma(z_m);
        if n < 3 {
            s
        } else {
            s * (std::f64::consts::FRAC_PI_2 / n as f64).sqrt()
        }
    }

    /// Whether the model is usable (a finite, positive σ at 1 m).
    pub fn is_valid(&self) -> bool {
        self.sigma_at_1m.is_finite() && self.sigma_at_1m > 0.0
    }
}

impl DepthImage {
    /// The median raw reading of the valid (non-zero) pixels in the `(2 radius + 1)²` window
    /// around `(u, v)` (rounded to the nearest pixel; the window is clipped at the image border);
    /// `None` when fewer than `min_valid` (at least one) readings exist or `(u, v)` is not finite.
    ///
    /// The median rather than the mean, so that a window straddling a depth edge returns one
    /// side's depth, not a value in between that belongs to neither surface.
    pub fn window_median_raw(&self, u: f64, v: f64, radius: u32, min_valid: usize) -> Option<u16> {
        self.window_median_counted(u, v, radius, min_valid)
            .map(|(raw, _)| raw)
    }

    /// [`Self::window_median_raw`] with the number of valid readings it is the median of.
    pub fn window_median_counted(
        &self,
        u: f64,
        v: f64,
        radius: u32,
        min_valid: usize,
    ) -> Option<(u16, usize)> {
        if !(u.is_finite() && v.is_finite()) {
            return None;
        }
        let (x0, y0) = (u.round() as i64, v.round() as i64);
        let r = radius as i64;
        let side = (2 * r + 1).min(64) as usize;
        let mut values: Vec<u16> = Vec::with_capacity(side * side);
        for y in y0.saturating_sub(r).max(0)..=y0.saturating_add(r).min(self.height as i64 - 1) {
            let row = y as usize * self.width as usize;
            for x in x0.saturating_sub(r).max(0)..=x0.saturating_add(r).min(self.width as i64 - 1) {
                let raw = self.data[row + x as usize];
                if raw != 0 {
                    values.push(raw);
                }
            }
        }
        if values.len() < min_valid.max(1) {
            return None;
        }
        let (n, mid) = (values.len(), values.len() / 2);
        let (_, median, _) = values.select_nth_unstable(mid);
        Some((*median, n))
    }

    /// [`Self::window_median_raw`] in metres.
    pub fn window_median_m(&self, u: f64, v: f64, radius: u32, min_valid: usize) -> Option<f64> {
        self.window_median_raw(u, v, radius, min_valid)
            .map(|raw| raw as f64 * self.scale_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(width: u32, height: u32, raw: u16) -> DepthImage {
        DepthImage {
            width,
            height,
            data: vec![raw; (width * height) as usize],
            scale_m: 0.001,
        }
    }

    #[test]
    fn noise_grows_with_z_squared() {
        let n = DepthNoise::D435;
        assert!((n.sigma(1.0) - 0.004).abs() < 1e-15);
        assert!((n.sigma(2.0) - 0.016).abs() < 1e-15);
        assert!((n.sigmas(3.0, 4.0) - 0.192).abs() < 1e-12);
        assert!((n.difference_sigma(1.0) - 0.004 * 2f64.sqrt()).abs() < 1e-15);
        // A 5x5 median: σ √(π/50), a quarter of one pixel's σ; one or two readings: σ itself.
        assert!(
            (n.median_sigma(2.0, 25) - 0.016 * (std::f64::consts::PI / 50.0).sqrt()).abs() < 1e-15
        );
        assert_eq!(n.median_sigma(2.0, 2), n.sigma(2.0));
        assert!(
            n.is_valid()
                && !DepthNoise {
                    sigma_at_1m: f64::NAN
                }
                .is_valid()
        );
    }

    #[test]
    fn window_median_ignores_zeros_and_clips_at_the_border() {
        let mut d = flat(10, 10, 2000);
        d.data[5 * 10 + 5] = 0;
        d.data[4 * 10 + 5] = 0;
        d.data[6 * 10 + 6] = 9000;
        assert_eq!(d.window_median_raw(5.0, 5.0, 1, 1), Some(2000));
        assert_eq!(d.window_median_m(5.0, 5.0, 1, 1), Some(2.0));
        assert_eq!(d.window_median_raw(5.0, 5.0, 0, 1), None);
        assert_eq!(d.window_median_raw(5.0, 5.0, 1, 8), None);
        assert_eq!(d.window_median_raw(0.0, 0.0, 2, 1), Some(2000));
        assert_eq!(d.window_median_raw(-10.0, 0.0, 2, 1), None);
        assert_eq!(d.window_median_raw(f64::NAN, 0.0, 2, 1), None);
        assert_eq!(d.window_median_raw(1e300, 0.0, 2, 1), None);
    }
}
