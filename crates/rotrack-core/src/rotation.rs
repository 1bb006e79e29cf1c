//! Rotation helpers for 3x3 work (row-major `[[f64; 3]; 3]` matrices, rotation vectors), shared by
//! the IMU motion compensator, the motion-smoothing stage and the simulator.

use crate::types::Intrinsics;

/// A row-major 3x3 matrix.
pub type Mat3 = [[f64; 3]; 3];

/// The identity matrix.
pub const IDENTITY3: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `a · b`.
#[inline]
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// `aᵀ`.
#[inline]
pub fn transpose(a: &Mat3) -> Mat3 {
    [
        [a[0][0], a[1][0], a[2][0]],
        [a[0][1], a[1][1], a[2][1]],
        [a[0][2], a[1][2], a[2][2]],
    ]
}

/// `a · v`.
#[inline]
pub fn mat_vec(a: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

/// The rotation `exp([θ]×)` of a rotation vector (Rodrigues' formula; a series near zero keeps
/// full precision for tiny rotations).
pub fn exp_so3(theta: &[f64; 3]) -> Mat3 {
    let [x, y, z] = *theta;
    let a2 = x * x + y * y + z * z;
    let k = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]];
    let k2 = mat_mul(&k, &k);
    let (s, c) = if a2 < 1e-12 {
        (1.0 - a2 / 6.0, 0.5 - a2 / 24.0)
    } else {
        let a = a2.sqrt();
        (a.sin() / a, (1.0 - a.cos()) / a2)
    };
    let mut r = IDENTITY3;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] += s * k[i][j] + c * k2[i][j];
        }
    }
    r
}

/// The rotation vector of a rotation matrix (inverse of [`exp_so3`] for angles below π).
pub fn log_so3(r: &Mat3) -> [f64; 3] {
    let v = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    let cos = ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
    let sin = 0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let angle = sin.atan2(cos);
    let f = if sin < 1e-9 {
        0.5 * (1.0 + angle * angle / 6.0)
    } else {
        angle / (2.0 * sin)
    };
    [f * v[0], f * v[1], f * v[2]]
}

/// The determinant of `m`.
pub fn det3(m: &Mat3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// The camera matrix `K` of `k` and its inverse.
pub fn camera_matrices(k: &Intrinsics) -> (Mat3, Mat3) {
    let kk = [[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]];
    let kinv = [
        [1.0 / k.fx, 0.0, -k.cx / k.fx],
        [0.0, 1.0 / k.fy, -k.cy / k.fy],
        [0.0, 0.0, 1.0],
    ];
    (kk, kinv)
}

/// The pure-rotation homography `K·M·K⁻¹`, scaled so that `h22 = 1`.
pub fn rotation_homography(k: &Intrinsics, m: &Mat3) -> Mat3 {
    let (kk, kinv) = camera_matrices(k);
    let mut h = mat_mul(&mat_mul(&kk, m), &kinv);
    let s = h[2][2];
    if s.abs() > 1e-12 {
        h.iter_mut().flatten().for_each(|v| *v /= s);
    }
    h
}

/// How far `r` is from a rotation: the largest entry of `rᵀr − I` (0 for a rotation), or infinity
/// for a reflection (negative determinant).
pub fn orthonormality_error(r: &Mat3) -> f64 {
    let det = det3(r);
    if det.is_nan() || det <= 0.0 {
        return f64::INFINITY;
    }
    let g = mat_mul(&transpose(r), r);
    let mut worst: f64 = 0.0;
    for (i, row) in g.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            let want = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((v - want).abs());
        }
    }
    worst
}

/// The tolerance of [`check_rotation`] for a matrix read from a config or a file: each entry of
/// `R·Rᵀ` may differ from the identity's by at most this much (enough for matrices written with
/// four decimals, far too little to pass a scaled or sheared matrix).
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// Why a 3x3 matrix is not a rotation ([`check_rotation`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RotationError {
    /// An entry is NaN or infinite.
    #[error("entry [{row}][{col}] is not finite ({value})")]
    NotFinite {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The entry.
        value: f64,
    },
    /// Two rows (or one row with itself) break orthonormality: `row_i · row_j` is off by more than
    /// the tolerance from 1 (same row) or 0 (different rows).
    #[error(
        "rows {i} and {j} are not orthonormal: their dot product is {dot}, expected {expected} \
         within {tolerance}"
    )]
    NotOrthonormal {
        /// First row.
        i: usize,
        /// Second row (`i <= j`).
        j: usize,
        /// `row_i · row_j`.
        dot: f64,
        /// 1 for `i == j`, else 0.
        expected: f64,
        /// The tolerance checked against.
        tolerance: f64,
    },
    /// Orthonormal, but the determinant is −1: a reflection, not a rotation.
    #[error("the determinant is {det}, not +1: a reflection, not a rotation")]
    Reflection {
        /// The determinant.
        det: f64,
    },
}

/// Checks that `r` is a rotation: every entry finite, orthonormal rows (each entry of `R·Rᵀ`
/// within `tolerance` of the identity's, see [`ROTATION_TOLERANCE`]) and a positive determinant
/// (a reflection, determinant −1, is refused). The first rule that fails is reported, naming the
/// entry, the row pair or the determinant.
pub fn check_rotation(r: &Mat3, tolerance: f64) -> Result<(), RotationError> {
    for (row, values) in r.iter().enumerate() {
        for (col, &value) in values.iter().enumerate() {
            if !value.is_finite() {
                return Err(RotationError::NotFinite { row, col, value });
            }
        }
    }
    for i in 0..3 {
        for j in i..3 {
            let dot = r[i][0] * r[j][0] + r[i][1] * r[j][1] + r[i][2] * r[j][2];
            let expected = if i == j { 1.0 } else { 0.0 };
            // A NaN product (huge finite entries) is refused too.
            if dot.is_nan() || (dot - expected).abs() > tolerance {
                return Err(RotationError::NotOrthonormal {
                    i,
                    j,
                    dot,
                    expected,
                    tolerance,
                });
            }
        }
    }
    let det = det3(r);
    // Orthonormal rows leave a determinant of about ±1; its sign tells a rotation from a reflection.
    if det.is_nan() || det <= 0.0 {
        return Err(RotationError::Reflection { det });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_rotation_accepts_rotations_and_names_the_broken_rule() {
        assert_eq!(check_rotation(&IDENTITY3, ROTATION_TOLERANCE), Ok(()));
        let r = exp_so3(&[0.4, -1.2, 2.5]);
        assert_eq!(check_rotation(&r, 1e-12), Ok(()));
        // Written with four decimals: still a rotation at the config tolerance.
        let rounded = r.map(|row| row.map(|v| (v * 1e4).round() / 1e4));
        assert_eq!(check_rotation(&rounded, ROTATION_TOLERANCE), Ok(()));

        let mut nan = IDENTITY3;
        nan[1][2] = f64::NAN;
        match check_rotation(&nan, ROTATION_TOLERANCE) {
            Err(RotationError::NotFinite { row: 1, col: 2, .. }) => {}
            other => panic!("{other:?}"),
        }
        let mut inf = IDENTITY3;
        inf[2][0] = f64::INFINITY;
        let e = check_rotation(&inf, ROTATION_TOLERANCE).unwrap_err();
        assert_eq!(e.to_string(), "entry [2][0] is not finite (inf)");

        let scaled = [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let e = check_rotation(&scaled, ROTATION_TOLERANCE).unwrap_err();
        assert!(
            matches!(e, RotationError::NotOrthonormal { i: 0, j: 0, dot, expected, .. }
                if dot == 4.0 && expected == 1.0),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .starts_with("rows 0 and 0 are not orthonormal"),
            "{e}"
        );

        let sheared = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.1, 0.995]];
        let e = check_rotation(&sheared, ROTATION_TOLERANCE).unwrap_err();
        assert!(
            matches!(e, RotationError::NotOrthonormal { i: 1, j: 2, .. }),
            "{e:?}"
        );
        // Just outside / inside the tolerance.
        let mut off = IDENTITY3;
        off[0][0] = 1.0 + 0.6e-3; // row 0 · row 0 ≈ 1 + 1.2e-3
        assert!(check_rotation(&off, ROTATION_TOLERANCE).is_err());
        off[0][0] = 1.0 + 0.4e-3; // ≈ 1 + 0.8e-3
        assert_eq!(check_rotation(&off, ROTATION_TOLERANCE), Ok(()));
    }

    #[test]
    fn check_rotation_refuses_reflections() {
        let flip_z = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        let e = check_rotation(&flip_z, ROTATION_TOLERANCE).unwrap_err();
        assert_eq!(e, RotationError::Reflection { det: -1.0 });
        assert!(e.to_string().contains("determinant is -1"), "{e}");
        // A rotation times a reflection is still a reflection; `-I` too.
        let r = mat_mul(&exp_so3(&[0.2, 0.3, -0.1]), &flip_z);
        assert!(matches!(
            check_rotation(&r, 1e-9),
            Err(RotationError::Reflection { det }) if (det + 1.0).abs() < 1e-12
        ));
        let minus_i = IDENTITY3.map(|row| row.map(|v| -v));
        assert!(matches!(
            check_rotation(&minus_i, ROTATION_TOLERANCE),
            Err(RotationError::Reflection { .. })
        ));
    }

    #[test]
    fn exp_and_log_are_inverse_and_rotations_are_orthonormal() {
        for w in [
            [0.1, -0.05, 0.2],
            [1e-8, 2e-8, -3e-9],
            [0.0; 3],
            [2.0, 0.5, -1.0],
        ] {
            let r = exp_so3(&w);
            assert!(orthonormality_error(&r) < 1e-14);
            let back = log_so3(&r);
            for i in 0..3 {
                assert!((back[i] - w[i]).abs() < 1e-12, "{w:?} -> {back:?}");
            }
        }
        let flip = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        assert_eq!(orthonormality_error(&flip), f64::INFINITY);
        let r = exp_so3(&[0.3, 0.0, 0.0]);
        let v = mat_vec(&r, &[0.0, 1.0, 0.0]);
        assert!((v[1] - 0.3f64.cos()).abs() < 1e-15 && (v[2] - 0.3f64.sin()).abs() < 1e-15);
        assert_eq!(mat_mul(&r, &transpose(&r))[0][0], 1.0);
    }
}
