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

#[cfg(test)]
mod tests {
    use super::*;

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
