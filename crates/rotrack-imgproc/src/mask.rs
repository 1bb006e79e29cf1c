//! Where features may be detected: BoT-SORT's `gmc.py` masks a border of 2% of the image and every
//! detection box, so that moving objects do not vote for the camera motion.

use rotrack_core::Detection;

/// A binary feature mask: `true` where features are allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMask {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// One flag per pixel, row-major.
    pub allowed: Vec<bool>,
}

impl FeatureMask {
    /// Everything allowed.
    pub fn all(width: usize, height: usize) -> Self {
        FeatureMask {
            width,
            height,
            allowed: vec![true; width * height],
        }
    }

    /// Masks the outer `border` fraction of each side (BoT-SORT: 0.02) and every detection box; the
    /// boxes are in full-resolution pixels and the mask is for an image downscaled by `downscale`.
    pub fn for_frame(
        width: usize,
        height: usize,
        border: f64,
        detections: &[Detection],
        downscale: f64,
    ) -> Self {
        let mut m = FeatureMask {
            width,
            height,
            allowed: vec![false; width * height],
        };
        // gmc.py: mask[int(0.02 h) : int(0.98 h), int(0.02 w) : int(0.98 w)] = 255.
        let (x0, x1) = (
            (border * width as f64) as usize,
            ((1.0 - border) * width as f64) as usize,
        );
        let (y0, y1) = (
            (border * height as f64) as usize,
            ((1.0 - border) * height as f64) as usize,
        );
        for y in y0..y1.min(height) {
            m.allowed[y * width + x0..y * width + x1.min(width)].fill(true);
        }
        for d in detections {
            m.clear_box(
                d.bbox.x1 / downscale,
                d.bbox.y1 / downscale,
                d.bbox.x2 / downscale,
                d.bbox.y2 / downscale,
            );
        }
        m
    }

    /// Disallows the pixels of the box `[x1, x2) x [y1, y2)` (truncated to integers as `gmc.py`
    /// does, clipped to the image; non-finite boxes are ignored).
    pub fn clear_box(&mut self, x1: f64, y1: f64, x2: f64, y2: f64) {
        if ![x1, y1, x2, y2].iter().all(|v| v.is_finite()) {
            return;
        }
        let clip = |v: f64, n: usize| v.max(0.0).min(n as f64) as usize;
        let (xa, xb) = (clip(x1, self.width), clip(x2, self.width));
        let (ya, yb) = (clip(y1, self.height), clip(y2, self.height));
        if xa >= xb {
            return;
        }
        for y in ya..yb {
            self.allowed[y * self.width + xa..y * self.width + xb].fill(false);
        }
    }

    /// Whether `(x, y)` is allowed (false outside).
    #[inline]
    pub fn allows(&self, x: usize, y: usize) -> bool {
        x < self.width && y < self.height && self.allowed[y * self.width + x]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::BBox;

    #[test]
    fn masks_border_and_scaled_boxes() {
        let dets = [Detection::new(BBox::new(20.0, 20.0, 40.0, 60.0), 0.9)];
        let m = FeatureMask::for_frame(100, 50, 0.02, &dets, 2.0);
        assert!(!m.allows(0, 10) && !m.allows(10, 0) && !m.allows(99, 10));
        assert!(m.allows(2, 10) && m.allows(50, 25));
        assert!(!m.allows(10, 10) && !m.allows(19, 29) && m.allows(20, 10) && m.allows(10, 30));
        assert!(!m.allows(1000, 10));
    }
}
