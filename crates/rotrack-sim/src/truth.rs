//! Ground truth of one frame: full boxes, visibility, 3D target points, the true warp.

use rotrack_core::{Affine2, BBox};

use crate::math::{self, Mat3, Vec3};
use crate::render::{intersect, CameraPose, Renderer};
use crate::scene::{Body, Shape};

/// The 26 directions of a 3x3x3 cube's neighbours, normalised: sample points on a sphere's
/// silhouette that bound its projection to within 1 - cos(22.5°) of its radius.
fn directions() -> [Vec3; 26] {
    let mut out = [[0.0; 3]; 26];
    let mut k = 0;
    for x in -1i32..=1 {
        for y in -1i32..=1 {
            for z in -1i32..=1 {
                if x == 0 && y == 0 && z == 0 {
                    continue;
                }
                let v = [x as f64, y as f64, z as f64];
                out[k] = math::scale(v, 1.0 / math::norm(v));
                k += 1;
            }
        }
    }
    out
}

/// The full (unclipped) image box of a body, from points on its parts' surfaces; `None` when any
/// of them is behind the camera.
pub fn full_box(r: &Renderer, pose: &CameraPose, body: &Body) -> Option<BBox> {
    let dirs = directions();
    let (mut x1, mut y1, mut x2, mut y2) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for part in &body.parts {
        let (ends, rad) = match part.shape {
            Shape::Capsule { a, b, r } => ([a, b], r),
            Shape::Cylinder { x, y, r, z0, z1 } => ([[x, y, z0], [x, y, z1]], r),
            Shape::Cuboid { min, max } => ([min, max], 0.0),
        };
        for e in ends {
            for d in dirs {
                let (u, v, _) = r.project(pose, math::add(e, math::scale(d, rad)))?;
                x1 = x1.min(u);
                y1 = y1.min(v);
                x2 = x2.max(u);
                y2 = y2.max(v);
            }
        }
    }
    Some(BBox::new(x1, y1, x2, y2))
}

/// The ground-truth target point: where the ray from the camera centre toward the torso axis
/// point first meets the torso surface (what a depth camera sees at the box centre when nothing is
/// in front). Returns the world point.
pub fn torso_point(pose: &CameraPose, body: &Body, axis_point: Vec3) -> Vec3 {
    let d = math::sub(axis_point, pose.position);
    let t = intersect(&body.parts[body.torso].shape, pose.position, d);
    if t.is_finite() {
        math::add(pose.position, math::scale(d, t))
    } else {
        axis_point
    }
}

/// The pure-rotation homography `K R K^-1` for the rotation `R` from the previous camera frame to
/// the current one (`v_k = R v_{k-1}`).
pub fn rotation_homography(fx: f64, fy: f64, cx: f64, cy: f64, r: &Mat3) -> Mat3 {
    let k = [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]];
    let k_inv = [
        [1.0 / fx, 0.0, -cx / fx],
        [0.0, 1.0 / fy, -cy / fy],
        [0.0, 0.0, 1.0],
    ];
    math::mul(&math::mul(&k, r), &k_inv)
}

/// The affine map closest (least squares over a 16 x 12 grid of pixels spanning the image) to the
/// homography `h`: the true warp written to `gt/warps.txt`, which holds affine maps only.
pub fn fit_affine(h: &Mat3, width: f64, height: f64) -> Affine2 {
    let mut ata = [[0.0; 3]; 3];
    let mut atu = [0.0; 3];
    let mut atv = [0.0; 3];
    for j in 0..12 {
        for i in 0..16 {
            let x = width * (i as f64 + 0.5) / 16.0;
            let y = height * (j as f64 + 0.5) / 12.0;
            let w = h[2][0] * x + h[2][1] * y + h[2][2];
            let u = (h[0][0] * x + h[0][1] * y + h[0][2]) / w;
            let v = (h[1][0] * x + h[1][1] * y + h[1][2]) / w;
            let row = [x, y, 1.0];
            for a in 0..3 {
                for b in 0..3 {
                    ata[a][b] += row[a] * row[b];
                }
                atu[a] += row[a] * u;
                atv[a] += row[a] * v;
            }
        }
    }
    let p = solve3(&ata, atu);
    let q = solve3(&ata, atv);
    Affine2::new([p[0], p[1], p[2], q[0], q[1], q[2]])
}

/// Solves `a x = b` by Cramer's rule (the grid's normal matrix is well conditioned).
fn solve3(a: &Mat3, b: Vec3) -> Vec3 {
    let det = |m: &Mat3| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut m = *a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *xc = det(&m) / d;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_fit_is_exact_for_an_affine_homography() {
        let h = [[1.01, -0.02, 5.0], [0.02, 0.99, -3.0], [0.0, 0.0, 1.0]];
        let a = fit_affine(&h, 640.0, 480.0);
        let want = Affine2::new([1.01, -0.02, 5.0, 0.02, 0.99, -3.0]);
        assert!(a.corner_distance(&want, 640.0, 480.0) < 1e-9);
    }
}
