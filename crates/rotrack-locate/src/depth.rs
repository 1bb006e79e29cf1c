//! Robust depth reading and deprojection.

use rotrack_core::{DepthImage, Intrinsics};

/// Reads the depth at `(u, v)` robustly: the median of the valid (non-zero) readings in the
/// `(2 radius + 1)²` window around the pixel, `None` when fewer than `min_valid` readings exist.
///
/// The median rather than the mean so that a window straddling a depth edge returns one side's
/// depth, not a value in between that belongs to neither surface.
pub fn sample_depth(
    depth: &DepthImage,
    u: f64,
    v: f64,
    radius: u32,
    min_valid: usize,
) -> Option<f64> {
    if !(u.is_finite() && v.is_finite()) {
        return None;
    }
    let (x0, y0) = (u.round() as i64, v.round() as i64);
    let r = radius as i64;
    let mut values: Vec<u16> = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
    for y in (y0 - r).max(0)..=(y0 + r).min(depth.height as i64 - 1) {
        let row = y as usize * depth.width as usize;
        for x in (x0 - r).max(0)..=(x0 + r).min(depth.width as i64 - 1) {
            let raw = depth.data[row + x as usize];
            if raw != 0 {
                values.push(raw);
            }
        }
    }
    if values.len() < min_valid.max(1) {
        return None;
    }
    let mid = values.len() / 2;
    let (_, median, _) = values.select_nth_unstable(mid);
    Some(*median as f64 * depth.scale_m)
}

/// Camera-frame XYZ (x right, y down, z forward) of pixel `(u, v)` at depth `z` metres.
#[inline]
pub fn deproject(intrinsics: &Intrinsics, u: f64, v: f64, z: f64) -> [f64; 3] {
    intrinsics.deproject(u, v, z)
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
    fn ignores_zeros_and_takes_the_median() {
        let mut d = flat(10, 10, 2000);
        // Holes and one outlier in the 3x3 window around (5, 5).
        d.data[5 * 10 + 5] = 0;
        d.data[4 * 10 + 5] = 0;
        d.data[6 * 10 + 6] = 9000;
        assert_eq!(sample_depth(&d, 5.0, 5.0, 1, 1), Some(2.0));
        // Window 0 at the hole: no depth.
        assert_eq!(sample_depth(&d, 5.0, 5.0, 0, 1), None);
        // Too few valid readings.
        assert_eq!(sample_depth(&d, 5.0, 5.0, 1, 8), None);
    }

    #[test]
    fn clips_the_window_at_the_border_and_rejects_non_finite() {
        let d = flat(4, 4, 1500);
        assert_eq!(sample_depth(&d, 0.0, 0.0, 2, 1), Some(1.5));
        assert_eq!(sample_depth(&d, -10.0, 0.0, 2, 1), None);
        assert_eq!(sample_depth(&d, f64::NAN, 0.0, 2, 1), None);
    }

    #[test]
    fn deprojects_with_the_intrinsics() {
        let k = Intrinsics {
            fx: 500.0,
            fy: 400.0,
            cx: 320.0,
            cy: 240.0,
        };
        let p = deproject(&k, 420.0, 140.0, 2.0);
        assert!((p[0] - 0.4).abs() < 1e-12 && (p[1] + 0.5).abs() < 1e-12 && p[2] == 2.0);
        let (u, v) = k.project(p).unwrap();
        assert!((u - 420.0).abs() < 1e-9 && (v - 140.0).abs() < 1e-9);
    }
}
