//! Frame-to-frame image warps produced by motion compensators.

/// A 2x3 affine map `p' = A p + t` on pixel coordinates, stored row-major `[[a, b, tx], [c, d, ty]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine2 {
    /// The two rows.
    pub m: [[f64; 3]; 2],
}

impl Default for Affine2 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Affine2 {
    /// The identity map.
    pub const IDENTITY: Affine2 = Affine2 {
        m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    };

    /// From the six coefficients `h00 h01 h02 h10 h11 h12`.
    pub const fn new(h: [f64; 6]) -> Self {
        Affine2 {
            m: [[h[0], h[1], h[2]], [h[3], h[4], h[5]]],
        }
    }

    /// A pure translation.
    pub const fn translation(tx: f64, ty: f64) -> Self {
        Affine2 {
            m: [[1.0, 0.0, tx], [0.0, 1.0, ty]],
        }
    }

    /// Applies the map to a point.
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let m = &self.m;
        (
            m[0][0] * x + m[0][1] * y + m[0][2],
            m[1][0] * x + m[1][1] * y + m[1][2],
        )
    }

    /// `self ∘ other` (first `other`, then `self`).
    pub fn compose(&self, other: &Affine2) -> Affine2 {
        let a = &self.m;
        let b = &other.m;
        let mut r = [[0.0; 3]; 2];
        for (i, row) in r.iter_mut().enumerate() {
            row[0] = a[i][0] * b[0][0] + a[i][1] * b[1][0];
            row[1] = a[i][0] * b[0][1] + a[i][1] * b[1][1];
            row[2] = a[i][0] * b[0][2] + a[i][1] * b[1][2] + a[i][2];
        }
        Affine2 { m: r }
    }

    /// The inverse map, `None` when singular.
    pub fn inverse(&self) -> Option<Affine2> {
        let m = &self.m;
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        if det.abs() < 1e-12 || !det.is_finite() {
            return None;
        }
        let (a, b, c, d) = (m[1][1] / det, -m[0][1] / det, -m[1][0] / det, m[0][0] / det);
        let tx = -(a * m[0][2] + b * m[1][2]);
        let ty = -(c * m[0][2] + d * m[1][2]);
        Some(Affine2 {
            m: [[a, b, tx], [c, d, ty]],
        })
    }

    /// Whether all six coefficients are finite.
    pub fn is_finite(&self) -> bool {
        self.m.iter().flatten().all(|v| v.is_finite())
    }

    /// The largest distance between where `self` and `other` send the 4 corners and the centre of a
    /// `width x height` image: the error measure of the CMC benchmarks.
    pub fn corner_distance(&self, other: &Affine2, width: f64, height: f64) -> f64 {
        Self::probe_points(width, height)
            .iter()
            .map(|&(x, y)| {
                let (a, b) = self.apply(x, y);
                let (c, d) = other.apply(x, y);
                ((a - c).powi(2) + (b - d).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    }

    /// The mean distance between where `self` and `other` send the 4 corners and the centre.
    pub fn mean_corner_distance(&self, other: &Affine2, width: f64, height: f64) -> f64 {
        Warp::Affine(*self).mean_corner_distance(&Warp::Affine(*other), width, height)
    }

    fn probe_points(width: f64, height: f64) -> [(f64, f64); 5] {
        [
            (0.0, 0.0),
            (width, 0.0),
            (0.0, height),
            (width, height),
            (width / 2.0, height / 2.0),
        ]
    }
}

/// The motion of the image from the previous frame to the current one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Warp {
    /// One affine map for the whole image (CMC, the paper's RMC model).
    Affine(Affine2),
    /// A projective map `p' ~ H p` (the exact pure-rotation model `K R K^-1`), applied to each track
    /// through its local affine linearisation at the track centre.
    Homography([[f64; 3]; 3]),
}

impl Default for Warp {
    fn default() -> Self {
        Warp::Affine(Affine2::IDENTITY)
    }
}

impl Warp {
    /// The identity warp.
    pub const IDENTITY: Warp = Warp::Affine(Affine2::IDENTITY);

    /// Whether this is exactly the identity.
    pub fn is_identity(&self) -> bool {
        match self {
            Warp::Affine(a) => *a == Affine2::IDENTITY,
            Warp::Homography(h) => *h == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// Maps a point of the previous frame to the current frame.
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        match self {
            Warp::Affine(a) => a.apply(x, y),
            Warp::Homography(h) => {
                let w = h[2][0] * x + h[2][1] * y + h[2][2];
                (
                    (h[0][0] * x + h[0][1] * y + h[0][2]) / w,
                    (h[1][0] * x + h[1][1] * y + h[1][2]) / w,
                )
            }
        }
    }

    /// The mean distance between where `self` and `other` send the 4 corners and the centre of
    /// a `width` × `height` image (a homography evaluated at those points): the warp error
    /// statistic of the motion benches.
    pub fn mean_corner_distance(&self, other: &Warp, width: f64, height: f64) -> f64 {
        self.mean_distance_at(other, &Affine2::probe_points(width, height))
    }

    /// The mean distance between where `self` and `other` send the points `pts` (0 for none).
    pub fn mean_distance_at(&self, other: &Warp, pts: &[(f64, f64)]) -> f64 {
        if pts.is_empty() {
            return 0.0;
        }
        pts.iter()
            .map(|&(x, y)| {
                let (a, b) = self.apply(x, y);
                let (c, d) = other.apply(x, y);
                ((a - c).powi(2) + (b - d).powi(2)).sqrt()
            })
            .sum::<f64>()
            / pts.len() as f64
    }

    /// The affine map that agrees with this warp to first order at `(x, y)`: the warp itself when it
    /// is affine, the Jacobian of the homography at that point otherwise.
    pub fn local_affine(&self, x: f64, y: f64) -> Affine2 {
        match self {
            Warp::Affine(a) => *a,
            Warp::Homography(h) => {
                let w = h[2][0] * x + h[2][1] * y + h[2][2];
                let u = (h[0][0] * x + h[0][1] * y + h[0][2]) / w;
                let v = (h[1][0] * x + h[1][1] * y + h[1][2]) / w;
                let j00 = (h[0][0] - u * h[2][0]) / w;
                let j01 = (h[0][1] - u * h[2][1]) / w;
                let j10 = (h[1][0] - v * h[2][0]) / w;
                let j11 = (h[1][1] - v * h[2][1]) / w;
                Affine2 {
                    m: [
                        [j00, j01, u - (j00 * x + j01 * y)],
                        [j10, j11, v - (j10 * x + j11 * y)],
                    ],
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_inverse_roundtrip() {
        let a = Affine2::new([1.01, -0.02, 5.0, 0.02, 1.01, -3.0]);
        let inv = a.inverse().unwrap();
        let (x, y) = a.apply(100.0, 50.0);
        let (bx, by) = inv.apply(x, y);
        assert!((bx - 100.0).abs() < 1e-9 && (by - 50.0).abs() < 1e-9);
    }

    #[test]
    fn local_affine_of_homography_is_first_order() {
        let h = [[1.0, 0.01, 3.0], [-0.01, 1.0, -2.0], [1e-5, -2e-5, 1.0]];
        let w = Warp::Homography(h);
        let a = w.local_affine(300.0, 200.0);
        let (u0, v0) = w.apply(300.0, 200.0);
        let (a0, b0) = a.apply(300.0, 200.0);
        assert!((u0 - a0).abs() < 1e-9 && (v0 - b0).abs() < 1e-9);
        let (u1, v1) = w.apply(301.0, 200.5);
        let (a1, b1) = a.apply(301.0, 200.5);
        assert!((u1 - a1).abs() < 1e-3 && (v1 - b1).abs() < 1e-3);
    }
}
