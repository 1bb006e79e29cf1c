//! Axis-aligned boxes and IoU.

use serde::{Deserialize, Serialize};

/// An axis-aligned box in pixels, corners `(x1, y1)` top-left and `(x2, y2)` bottom-right.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BBox {
    /// Left edge.
    pub x1: f64,
    /// Top edge.
    pub y1: f64,
    /// Right edge.
    pub x2: f64,
    /// Bottom edge.
    pub y2: f64,
}

/// How box areas are measured when computing IoU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IouConvention {
    /// Continuous geometry: `area = (x2 - x1) * (y2 - y1)`. The sound default.
    #[default]
    Continuous,
    /// The `+1` pixel convention of `cython_bbox` used by ByteTrack and BoT-SORT:
    /// `area = (x2 - x1 + 1) * (y2 - y1 + 1)`. Needed to reproduce their outputs exactly.
    PlusOne,
}

impl IouConvention {
    /// The extra length added to every side length.
    #[inline]
    pub fn pad(self) -> f64 {
        match self {
            IouConvention::Continuous => 0.0,
            IouConvention::PlusOne => 1.0,
        }
    }
}

impl BBox {
    /// A box from its corners.
    pub const fn new(x1: f64, y1: f64, x2: f64, y2: f64) -> Self {
        BBox { x1, y1, x2, y2 }
    }

    /// A box from MOTChallenge `left, top, width, height`.
    ///
    /// The right and bottom edges are computed as `left + width` exactly as the reference trackers
    /// are fed (`x2 = left + width`).
    pub fn from_tlwh(left: f64, top: f64, width: f64, height: f64) -> Self {
        BBox {
            x1: left,
            y1: top,
            x2: left + width,
            y2: top + height,
        }
    }

    /// A box from its centre and size.
    pub fn from_cxcywh(cx: f64, cy: f64, w: f64, h: f64) -> Self {
        BBox {
            x1: cx - w / 2.0,
            y1: cy - h / 2.0,
            x2: cx + w / 2.0,
            y2: cy + h / 2.0,
        }
    }

    /// Width `x2 - x1`.
    #[inline]
    pub fn width(&self) -> f64 {
        self.x2 - self.x1
    }

    /// Height `y2 - y1`.
    #[inline]
    pub fn height(&self) -> f64 {
        self.y2 - self.y1
    }

    /// The centre `(cx, cy)`.
    #[inline]
    pub fn center(&self) -> (f64, f64) {
        ((self.x1 + self.x2) / 2.0, (self.y1 + self.y2) / 2.0)
    }

    /// Whether the point `(x, y)` lies in the box, its edges included.
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.x1..=self.x2).contains(&x) && (self.y1..=self.y2).contains(&y)
    }

    /// `[left, top, width, height]`.
    #[inline]
    pub fn tlwh(&self) -> [f64; 4] {
        [self.x1, self.y1, self.width(), self.height()]
    }

    /// Whether every coordinate is finite and the box is not inverted.
    pub fn is_valid(&self) -> bool {
        [self.x1, self.y1, self.x2, self.y2]
            .iter()
            .all(|v| v.is_finite())
            && self.x2 >= self.x1
            && self.y2 >= self.y1
    }

    /// Area with the given convention.
    #[inline]
    pub fn area(&self, conv: IouConvention) -> f64 {
        let p = conv.pad();
        (self.width() + p) * (self.height() + p)
    }

    /// Intersection over union with the given convention (0 when the boxes do not overlap).
    #[inline]
    pub fn iou(&self, other: &BBox, conv: IouConvention) -> f64 {
        let p = conv.pad();
        let iw = self.x2.min(other.x2) - self.x1.max(other.x1) + p;
        if iw <= 0.0 {
            return 0.0;
        }
        let ih = self.y2.min(other.y2) - self.y1.max(other.y1) + p;
        if ih <= 0.0 {
            return 0.0;
        }
        let inter = iw * ih;
        let union = self.area(conv) + other.area(conv) - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plus_one_iou_matches_reference_example() {
        let a = BBox::new(0.0, 0.0, 10.0, 10.0);
        let b = BBox::new(5.0, 0.0, 15.0, 10.0);
        assert!((a.iou(&b, IouConvention::PlusOne) - 0.375).abs() < 1e-12);
        assert!((a.iou(&b, IouConvention::Continuous) - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn disjoint_boxes_have_zero_iou() {
        let a = BBox::new(0.0, 0.0, 10.0, 10.0);
        let b = BBox::new(20.0, 20.0, 30.0, 30.0);
        assert_eq!(a.iou(&b, IouConvention::PlusOne), 0.0);
        assert_eq!(a.iou(&b, IouConvention::Continuous), 0.0);
    }

    #[test]
    fn contains_includes_the_edges() {
        let b = BBox::new(1.0, 2.0, 3.0, 5.0);
        assert!(b.contains(1.0, 2.0) && b.contains(3.0, 5.0) && b.contains(2.0, 4.0));
        assert!(!b.contains(0.9, 3.0) && !b.contains(2.0, 5.1) && !b.contains(f64::NAN, 3.0));
    }
}
