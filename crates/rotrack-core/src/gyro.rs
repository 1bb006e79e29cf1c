//! The gyro's image-motion models, shared by the motion compensators that read the gyroscope
//! (`motion-imu`'s RMC and `motion-gyroflow`'s gyro-aided CMC): integration of the gyro over a
//! frame interval ([`integrate_gyro`]) and the two warps built from the result ([`gyro_warp`]:
//! the paper's affine, or the exact pure-rotation homography `K·Rᵀ·K⁻¹`).

use serde::{Deserialize, Serialize};

use crate::options::Interval;
use crate::rotation::{exp_so3, mat_mul, mat_vec, rotation_homography, transpose, Mat3, IDENTITY3};
use crate::types::{ImuSample, Intrinsics};
use crate::warp::{Affine2, Warp};

/// The range of each axis of a gyro scale (`gyro_scale` of the `imu` and `gyroflow` kinds,
/// camera.toml's `[imu] gyro_scale`, what `rotrack calibrate --write` writes): `[0.1, 10]`.
pub const GYRO_SCALE_RANGE: Interval = Interval::closed(0.1, 10.0);

/// `Ok` when every axis of `scale` lies in [`GYRO_SCALE_RANGE`], else a message naming
/// `key[axis]`, the value and the range.
pub fn check_gyro_scale(key: &str, scale: &[f64; 3]) -> Result<(), String> {
    for (i, &s) in scale.iter().enumerate() {
        GYRO_SCALE_RANGE.check(&format!("{key}[{i}]"), s)?;
    }
    Ok(())
}

/// Which warp the compensator produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WarpModel {
    /// The paper's affine (roll + small-rotation shift).
    #[default]
    Paper,
    /// The exact pure-rotation homography `K Rᵀ K⁻¹`.
    Rotation,
}

/// The centre of the paper model's roll.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RollOrigin {
    /// The principal point `(cx, cy)`: what a camera roll does to the image.
    #[default]
    PrincipalPoint,
    /// Pixel `(0, 0)`, as the paper's equation and BoT-SORT's affine are written.
    TopLeft,
}

/// A camera axis with a sign, written `"+x"`, `"-y"`, `"z"` (= `"+z"`) in configs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedAxis {
    /// 0 = x, 1 = y, 2 = z.
    pub axis: usize,
    /// +1 or -1.
    pub sign: f64,
}

impl SignedAxis {
    const fn new(sign: f64, axis: usize) -> Self {
        SignedAxis { axis, sign }
    }

    /// `sign · v[axis]`.
    #[inline]
    pub fn pick(&self, v: &[f64; 3]) -> f64 {
        self.sign * v[self.axis]
    }
}

impl TryFrom<String> for SignedAxis {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        let t = s.trim();
        let (sign, rest) = match t.strip_prefix('-') {
            Some(r) => (-1.0, r),
            None => (1.0, t.strip_prefix('+').unwrap_or(t)),
        };
        let axis = match rest {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => {
                return Err(format!(
                    "expected a signed axis like \"+x\", \"-y\" or \"z\", found \"{s}\""
                ))
            }
        };
        Ok(SignedAxis { axis, sign })
    }
}

impl From<SignedAxis> for String {
    fn from(a: SignedAxis) -> String {
        format!(
            "{}{}",
            if a.sign < 0.0 { '-' } else { '+' },
            ["x", "y", "z"][a.axis]
        )
    }
}

impl Serialize for SignedAxis {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&String::from(*self))
    }
}

impl<'de> Deserialize<'de> for SignedAxis {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        SignedAxis::try_from(String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// Which camera-frame angle drives each paper-model parameter, with its sign.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisMap {
    /// `tx = sign · fx · tan θ[axis]` (default `"-y"`: turning right about +y moves the image left).
    pub tx: SignedAxis,
    /// `ty = sign · fy · tan θ[axis]` (default `"+x"`: pitching down about +x moves the image down).
    pub ty: SignedAxis,
    /// Roll angle of the affine, `φ = sign · θ[axis]` (default `"-z"`: a camera roll about +z turns
    /// the image the other way in pixel coordinates).
    pub roll: SignedAxis,
}

impl Default for AxisMap {
    fn default() -> Self {
        AxisMap {
            tx: SignedAxis::new(-1.0, 1),
            ty: SignedAxis::new(1.0, 0),
            roll: SignedAxis::new(-1.0, 2),
        }
    }
}

/// The paper's affine: roll `phi` about `origin`, then the shift `(tx, ty)`.
pub fn paper_affine(phi: f64, tx: f64, ty: f64, origin: (f64, f64)) -> Affine2 {
    let (s, c) = phi.sin_cos();
    let (ox, oy) = origin;
    // p' = A (p - o) + o + t
    Affine2 {
        m: [
            [c, -s, ox - (c * ox - s * oy) + tx],
            [s, c, oy - (s * ox + c * oy) + ty],
        ],
    }
}

/// Why a frame's rotation could not be integrated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntegrationError {
    /// No sample lies within `max_gap` of the interval.
    #[error("no IMU samples cover [{t0:.6}, {t1:.6}] s (IMU clock)")]
    NoSamples {
        /// Interval start.
        t0: f64,
        /// Interval end.
        t1: f64,
    },
    /// Two consecutive samples (or an interval end and its nearest sample) are too far apart.
    #[error("IMU gap of {gap:.4} s at {at:.6} s exceeds the {max:.4} s limit")]
    Gap {
        /// The gap length.
        gap: f64,
        /// Where it starts.
        at: f64,
        /// The limit.
        max: f64,
    },
}

/// The camera rotation over one interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalRotation {
    /// `∫ω dt` per camera axis (the paper's θx, θy, θz), radians.
    pub angles: [f64; 3],
    /// The composed rotation of the camera over the interval (camera k-1 to camera k orientation,
    /// body frame): a static direction `v` seen at k-1 is `Rᵀ v` at k.
    pub rotation: Mat3,
}

/// Integrates the bias-corrected, camera-frame gyro over exactly `[t0, t1]`.
///
/// `samples` must increase strictly in time. The rate is linear between samples and held constant
/// beyond the first / last sample for at most `max_gap` seconds; each piece contributes its exact
/// integral `(ω_a + ω_b)/2 · dt` to the angles and `exp` of it to the composed rotation.
pub fn integrate_gyro(
    samples: &[ImuSample],
    t0: f64,
    t1: f64,
    imu_to_camera: &Mat3,
    bias: &[f64; 3],
    max_gap: f64,
) -> std::result::Result<IntervalRotation, IntegrationError> {
    let rate = |s: &ImuSample| {
        let w = [
            s.gyro[0] - bias[0],
            s.gyro[1] - bias[1],
            s.gyro[2] - bias[2],
        ];
        mat_vec(imu_to_camera, &w)
    };
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return Err(IntegrationError::NoSamples { t0, t1 });
    };
    // Nothing newer than the previous frame (or nothing before this one): no samples for the frame.
    if last.t <= t0 || first.t >= t1 {
        return Err(IntegrationError::NoSamples { t0, t1 });
    }
    if first.t > t0 && first.t - t0 > max_gap {
        return Err(IntegrationError::Gap {
            gap: first.t - t0,
            at: t0,
            max: max_gap,
        });
    }
    if last.t < t1 && t1 - last.t > max_gap {
        return Err(IntegrationError::Gap {
            gap: t1 - last.t,
            at: last.t,
            max: max_gap,
        });
    }
    let mut angles = [0.0; 3];
    let mut rotation = IDENTITY3;
    let mut add = |w0: [f64; 3], w1: [f64; 3], dt: f64| {
        if dt <= 0.0 {
            return;
        }
        let d = [
            0.5 * (w0[0] + w1[0]) * dt,
            0.5 * (w0[1] + w1[1]) * dt,
            0.5 * (w0[2] + w1[2]) * dt,
        ];
        for i in 0..3 {
            angles[i] += d[i];
        }
        rotation = mat_mul(&rotation, &exp_so3(&d));
    };
    // Held rate before the first sample.
    if first.t > t0 {
        let w = rate(first);
        add(w, w, first.t.min(t1) - t0);
    }
    // Start at the last sample at or before t0.
    let start = samples.partition_point(|s| s.t <= t0).saturating_sub(1);
    for pair in samples[start..].windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.t >= t1 {
            break;
        }
        let lo = a.t.max(t0);
        let hi = b.t.min(t1);
        if hi <= lo {
            continue;
        }
        if b.t - a.t > max_gap {
            return Err(IntegrationError::Gap {
                gap: b.t - a.t,
                at: a.t,
                max: max_gap,
            });
        }
        let (wa, wb) = (rate(a), rate(b));
        let at = |t: f64| {
            let f = (t - a.t) / (b.t - a.t);
            [
                wa[0] + f * (wb[0] - wa[0]),
                wa[1] + f * (wb[1] - wa[1]),
                wa[2] + f * (wb[2] - wa[2]),
            ]
        };
        add(at(lo), at(hi), hi - lo);
    }
    // Held rate after the last sample.
    if last.t < t1 {
        let w = rate(last);
        add(w, w, t1 - last.t.max(t0));
    }
    Ok(IntervalRotation { angles, rotation })
}

/// The warp of one interval's rotation `rot` for intrinsics `k`: the paper's affine (angles mapped
/// by `axes`, the roll about `roll_origin`) or the exact rotation homography.
pub fn gyro_warp(
    rot: &IntervalRotation,
    k: &Intrinsics,
    model: WarpModel,
    axes: &AxisMap,
    roll_origin: RollOrigin,
) -> Warp {
    match model {
        WarpModel::Paper => {
            let p = [
                axes.roll.pick(&rot.angles),
                k.fx * axes.tx.pick(&rot.angles).tan(),
                k.fy * axes.ty.pick(&rot.angles).tan(),
            ];
            let origin = match roll_origin {
                RollOrigin::PrincipalPoint => (k.cx, k.cy),
                RollOrigin::TopLeft => (0.0, 0.0),
            };
            Warp::Affine(paper_affine(p[0], p[1], p[2], origin))
        }
        WarpModel::Rotation => Warp::Homography(rotation_homography(k, &transpose(&rot.rotation))),
    }
}
