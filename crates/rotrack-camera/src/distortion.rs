//! Lens distortion models of real cameras, as ROS `CameraInfo` and calibration files state them.
//!
//! The tracker itself works in pinhole coordinates: a reader that meets a distorted camera
//! undistorts the images once on the way in, so the 3D points and the RMC warp are right. This
//! module holds the models and the point maps both ways; building a per-pixel remap is the
//! reader's job.

use serde::{Deserialize, Serialize};

/// A lens distortion model on normalised image coordinates `(x, y) = ((u - cx) / fx, (v - cy) / fy)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Distortion {
    /// No distortion (a pinhole camera, or one whose coefficients are all zero).
    #[default]
    None,
    /// Brown-Conrady radial-tangential (`plumb_bob` in ROS, `radtan` in Kalibr/EuRoC, OpenCV's
    /// default): `k1 k2 p1 p2 k3`.
    PlumbBob {
        /// Radial coefficient r².
        k1: f64,
        /// Radial coefficient r⁴.
        k2: f64,
        /// Tangential coefficient 1.
        p1: f64,
        /// Tangential coefficient 2.
        p2: f64,
        /// Radial coefficient r⁶.
        k3: f64,
    },
    /// The Kannala-Brandt fisheye model (`equidistant` in ROS and Kalibr, OpenCV's `fisheye`): `k1..k4`.
    Equidistant {
        /// θ³ coefficient.
        k1: f64,
        /// θ⁵ coefficient.
        k2: f64,
        /// θ⁷ coefficient.
        k3: f64,
        /// θ⁹ coefficient.
        k4: f64,
    },
}

/// The model names [`Distortion::from_named`] accepts.
pub const DISTORTION_MODELS: &str =
    "plumb_bob (radtan, brown_conrady), rational_polynomial with k4..k6 = 0, equidistant (fisheye, kannala_brandt), none";

impl Distortion {
    /// A model from its name and coefficients as ROS `CameraInfo`, Kalibr or `camera.toml` give them.
    ///
    /// All-zero coefficients (or none) give [`Distortion::None`]. `rational_polynomial` is taken when
    /// its extra coefficients `k4 k5 k6` are zero (RealSense drivers state it that way). An unknown
    /// name or a wrong number of coefficients is an error naming them.
    pub fn from_named(model: &str, coeffs: &[f64]) -> Result<Distortion, String> {
        if let Some(c) = coeffs.iter().find(|c| !c.is_finite()) {
            return Err(format!("distortion coefficient {c} is not finite"));
        }
        let all_zero = coeffs.iter().all(|&c| c == 0.0);
        let name = model.trim().to_ascii_lowercase();
        let want = |n: usize| -> Result<(), String> {
            if coeffs.len() < n {
                Err(format!(
                    "distortion model `{model}` needs {n} coefficients, got {}",
                    coeffs.len()
                ))
            } else if coeffs[n..].iter().any(|&c| c != 0.0) {
                Err(format!(
                    "distortion model `{model}` takes {n} coefficients, got {} with non-zero extras",
                    coeffs.len()
                ))
            } else {
                Ok(())
            }
        };
        match name.as_str() {
            "" | "none" | "pinhole" if all_zero => Ok(Distortion::None),
            "plumb_bob" | "radtan" | "radial-tangential" | "brown_conrady" | "brown" => {
                if all_zero {
                    return Ok(Distortion::None);
                }
                // Four coefficients (k3 = 0) as OpenCV allows, or five as ROS writes.
                if coeffs.len() < 4 {
                    return Err(format!(
                        "distortion model `{model}` needs 5 coefficients (k1 k2 p1 p2 k3), got {}",
                        coeffs.len()
                    ));
                }
                want(5.min(coeffs.len()))?;
                let c = |i: usize| coeffs.get(i).copied().unwrap_or(0.0);
                Ok(Distortion::PlumbBob {
                    k1: c(0),
                    k2: c(1),
                    p1: c(2),
                    p2: c(3),
                    k3: c(4),
                })
            }
            "rational_polynomial" => {
                if all_zero {
                    return Ok(Distortion::None);
                }
                if coeffs.len() < 5 {
                    return Err(format!(
                        "distortion model `{model}` needs 8 coefficients, got {}",
                        coeffs.len()
                    ));
                }
                if coeffs[5..].iter().any(|&c| c != 0.0) {
                    return Err(format!(
                        "distortion model `{model}` with non-zero k4..k6 is not supported; supported: {DISTORTION_MODELS}"
                    ));
                }
                Ok(Distortion::PlumbBob {
                    k1: coeffs[0],
                    k2: coeffs[1],
                    p1: coeffs[2],
                    p2: coeffs[3],
                    k3: coeffs[4],
                })
            }
            "equidistant" | "fisheye" | "kannala_brandt" | "kb4" => {
                if all_zero {
                    return Ok(Distortion::None);
                }
                want(4)?;
                Ok(Distortion::Equidistant {
                    k1: coeffs[0],
                    k2: coeffs[1],
                    k3: coeffs[2],
                    k4: coeffs[3],
                })
            }
            _ if all_zero && !coeffs.is_empty() => Ok(Distortion::None),
            _ => Err(format!(
                "distortion model `{model}` is not supported; supported: {DISTORTION_MODELS}"
            )),
        }
    }

    /// Whether this is the identity.
    pub fn is_none(&self) -> bool {
        matches!(self, Distortion::None)
    }

    /// Distorts normalised pinhole coordinates: where an undistorted ray `(x, y, 1)` lands in the
    /// image, in normalised coordinates.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        match *self {
            Distortion::None => (x, y),
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => {
                let r2 = x * x + y * y;
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
                let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
                (xd, yd)
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                let r = (x * x + y * y).sqrt();
                if r < 1e-12 {
                    return (x, y);
                }
                let th = r.atan();
                let t2 = th * th;
                let thd = th * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
                let s = thd / r;
                (x * s, y * s)
            }
        }
    }

    /// Undistorts normalised image coordinates (the inverse of [`distort`](Self::distort)) by
    /// Gauss-Newton on the forward model; `None` when it does not converge (far outside the
    /// calibrated field of view).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        if self.is_none() {
            return Some((xd, yd));
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex * ex + ey * ey < 1e-24 {
                return Some((x, y));
            }
            // Numerical Jacobian of the forward model.
            let h = 1e-7;
            let (ax, ay) = self.distort(x + h, y);
            let (bx, by) = self.distort(x, y + h);
            let (j00, j10) = ((ax - fx) / h, (ay - fy) / h);
            let (j01, j11) = ((bx - fx) / h, (by - fy) / h);
            let det = j00 * j11 - j01 * j10;
            if !det.is_finite() || det.abs() < 1e-12 {
                return None;
            }
            x -= (j11 * ex - j01 * ey) / det;
            y -= (-j10 * ex + j00 * ey) / det;
            if !(x.is_finite() && y.is_finite()) {
                return None;
            }
        }
        let (fx, fy) = self.distort(x, y);
        ((fx - xd).powi(2) + (fy - yd).powi(2) < 1e-16).then_some((x, y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_coefficients() {
        assert_eq!(
            Distortion::from_named("plumb_bob", &[0.0; 5]),
            Ok(Distortion::None)
        );
        assert_eq!(
            Distortion::from_named("rational_polynomial", &[0.0; 8]),
            Ok(Distortion::None)
        );
        assert!(matches!(
            Distortion::from_named("plumb_bob", &[0.1, 0.0, 0.0, 0.0, 0.0]),
            Ok(Distortion::PlumbBob { k1, .. }) if k1 == 0.1
        ));
        let e = Distortion::from_named("double_sphere", &[0.1, 0.2]).unwrap_err();
        assert!(
            e.contains("double_sphere") && e.contains("plumb_bob"),
            "{e}"
        );
        let e = Distortion::from_named("equidistant", &[0.1, 0.2]).unwrap_err();
        assert!(e.contains("4 coefficients"), "{e}");
        let e = Distortion::from_named("rational_polynomial", &[0.1, 0., 0., 0., 0., 0.2, 0., 0.])
            .unwrap_err();
        assert!(e.contains("k4..k6"), "{e}");
        assert!(Distortion::from_named("plumb_bob", &[f64::NAN; 5]).is_err());
    }

    #[test]
    fn undistort_inverts_distort() {
        for d in [
            Distortion::PlumbBob {
                k1: -0.28,
                k2: 0.07,
                p1: 0.0002,
                p2: 0.00002,
                k3: 0.0,
            },
            Distortion::Equidistant {
                k1: -0.01,
                k2: 0.05,
                k3: -0.05,
                k4: 0.01,
            },
        ] {
            for i in -5..=5 {
                for j in -4..=4 {
                    let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
                    let (xd, yd) = d.distort(x, y);
                    let (xu, yu) = d.undistort(xd, yd).expect("converges");
                    assert!(
                        (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
                        "{d:?} {x} {y}"
                    );
                }
            }
        }
    }
}
