//! The gyro's image-motion models, shared by the motion compensators that read the gyroscope
//! (`motion-imu`'s RMC and `motion-gyroflow`'s gyro-aided CMC): integration of the gyro over a
//! frame interval ([`integrate_gyro`]) and the two warps built from the result ([`gyro_warp`]:
//! the paper's affine, or the exact pure-rotation homography `K·Rᵀ·K⁻¹`).

use serde::{Deserialize, Serialize};

use crate::options::Interval;
use crate::rotation::{
    check_rotation, exp_so3, mat_mul, mat_vec, rotation_homography, transpose, Mat3, IDENTITY3,
    ROTATION_TOLERANCE,
};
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
    /// `ty = sign · fy · tan θ[axis]` (default `"+x"`: a turn about +x tilts the optical axis up, since y points down, and moves the image down).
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

/// The gyro-model keys shared by the compensators that read the gyroscope (`imu` and `gyroflow`):
/// the warp model, the paper model's roll centre and axes, and the overrides of the frame's IMU
/// extrinsics and intrinsics. Each compensator's config holds it `#[serde(flatten)]`, so the keys
/// stay top-level in TOML (`model = "rotation"`, `[axes]`, `imu_to_camera = [...]`, ...).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct GyroModelConfig {
    /// `paper` or `rotation`.
    pub model: WarpModel,
    /// Centre of the paper model's roll.
    pub roll_origin: RollOrigin,
    /// Axis mapping and signs of the paper model.
    pub axes: AxisMap,
    /// Overrides the frame's IMU-to-camera rotation (checked by [`check_rotation`]).
    pub imu_to_camera: Option<Mat3>,
    /// Overrides the frame's IMU clock offset (seconds; IMU time = camera time + offset).
    pub time_offset_s: Option<f64>,
    /// Gyro bias in rad/s, IMU frame.
    pub gyro_bias: Option<[f64; 3]>,
    /// Gyro scale per camera axis, each in [`GYRO_SCALE_RANGE`] (`rotrack calibrate`'s
    /// `gyro_scale`); unset = the frame's (camera.toml's `[imu] gyro_scale`, 1 when absent).
    pub gyro_scale: Option<[f64; 3]>,
    /// Overrides the frame's intrinsics.
    pub intrinsics: Option<Intrinsics>,
    /// Longest tolerated time without an IMU sample (default: the frame interval). Its range is
    /// each compensator's own (checked there).
    pub max_gap_s: Option<f64>,
}

impl GyroModelConfig {
    /// Checks the shared keys: `imu_to_camera` is a rotation, `time_offset_s` and `gyro_bias` are
    /// finite, `gyro_scale` is in range, `intrinsics` are usable and `[axes]` uses three different
    /// axes. The message names the key.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(r) = &self.imu_to_camera {
            check_rotation(r, ROTATION_TOLERANCE)
                .map_err(|e| format!("`imu_to_camera` is not a rotation matrix: {e}"))?;
        }
        if self.time_offset_s.is_some_and(|t| !t.is_finite()) {
            return Err("`time_offset_s` must be finite".into());
        }
        if self
            .gyro_bias
            .is_some_and(|b| !b.iter().all(|v| v.is_finite()))
        {
            return Err("`gyro_bias` must be finite".into());
        }
        if let Some(s) = &self.gyro_scale {
            check_gyro_scale("gyro_scale", s)?;
        }
        if let Some(k) = &self.intrinsics {
            if !(k.fx > 0.0 && k.fy > 0.0 && k.cx.is_finite() && k.cy.is_finite()) {
                return Err("`intrinsics` needs positive fx, fy and finite cx, cy".into());
            }
        }
        let a = &self.axes;
        if a.tx.axis == a.ty.axis || a.tx.axis == a.roll.axis || a.ty.axis == a.roll.axis {
            return Err("`axes` tx, ty and roll must use three different axes".into());
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A compensator config as the plugins write theirs: the shared keys flattened beside its own.
    #[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Outer {
        #[serde(flatten)]
        gyro: GyroModelConfig,
        own: f64,
    }

    #[test]
    fn a_bad_flattened_key_is_named_in_the_config_error() {
        // serde loses the key of a flattened field; the registry's parser finds it again.
        let fields: toml::Table = toml::from_str("own = 1.0\ngyro_scale = [1.0, 2.0]\n").unwrap();
        let e = crate::registry::parse_config::<Outer>(&fields)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`gyro_scale`") && e.contains("length"), "{e}");
        let fields: toml::Table = toml::from_str("own = \"x\"\n").unwrap();
        let e = crate::registry::parse_config::<Outer>(&fields)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`own`"), "{e}");
    }

    #[test]
    fn gyro_model_keys_stay_top_level_when_flattened() {
        let o: Outer = toml::from_str(
            "model = \"rotation\"\nown = 2.5\ntime_offset_s = 1\ngyro_scale = [1.0, 0.9, 1.1]\n\
             imu_to_camera = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]\n\
             [axes]\ntx = \"+x\"\nty = \"-y\"\nroll = \"z\"\n",
        )
        .unwrap();
        assert_eq!(o.own, 2.5);
        assert_eq!(o.gyro.model, WarpModel::Rotation);
        assert_eq!(o.gyro.time_offset_s, Some(1.0));
        assert_eq!(o.gyro.axes.ty, SignedAxis::new(-1.0, 1));
        assert_eq!(o.gyro.validate(), Ok(()));
        let e = toml::from_str::<Outer>("bogus = 1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `bogus`"), "{e}");
        let back: Outer = toml::from_str(&toml::to_string(&o).unwrap()).unwrap();
        assert_eq!(back, o);
        let d: Outer = toml::from_str("").unwrap();
        assert_eq!(d, Outer::default());
    }

    #[test]
    fn gyro_model_checks_name_the_key() {
        let cases: [(&str, GyroModelConfig); 6] = [
            (
                "`imu_to_camera` is not a rotation matrix: the determinant is -1",
                GyroModelConfig {
                    imu_to_camera: Some([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]),
                    ..Default::default()
                },
            ),
            (
                "`time_offset_s` must be finite",
                GyroModelConfig {
                    time_offset_s: Some(f64::NAN),
                    ..Default::default()
                },
            ),
            (
                "`gyro_bias` must be finite",
                GyroModelConfig {
                    gyro_bias: Some([0.0, f64::INFINITY, 0.0]),
                    ..Default::default()
                },
            ),
            (
                "gyro_scale[2]",
                GyroModelConfig {
                    gyro_scale: Some([1.0, 1.0, 20.0]),
                    ..Default::default()
                },
            ),
            (
                "`intrinsics` needs positive fx",
                GyroModelConfig {
                    intrinsics: Some(Intrinsics {
                        fx: 0.0,
                        fy: 1.0,
                        cx: 0.0,
                        cy: 0.0,
                    }),
                    ..Default::default()
                },
            ),
            (
                "`axes` tx, ty and roll must use three different axes",
                GyroModelConfig {
                    axes: AxisMap {
                        tx: SignedAxis::new(1.0, 0),
                        ..AxisMap::default()
                    },
                    ..Default::default()
                },
            ),
        ];
        for (want, c) in cases {
            let e = c.validate().unwrap_err();
            assert!(e.contains(want), "{want}: {e}");
        }
        assert_eq!(GyroModelConfig::default().validate(), Ok(()));
    }
}
