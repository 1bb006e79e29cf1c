//! The robust fit of the motion the gyro prediction left: iteratively reweighted least squares
//! (Tukey's biweight) of a small warp taking the gyro-predicted corner positions to the tracked
//! ones, started from the median shift.

use rotrack_core::Affine2;
use serde::{Deserialize, Serialize};

/// Which residual warp is fitted on top of the gyro prediction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResidualModel {
    /// Shift and uniform scale about the image centre (3 parameters): what camera translation,
    /// a gyro scale error or a time offset leave, to first order.
    #[default]
    TranslationScale,
    /// Shift, uniform scale and rotation (4 parameters).
    Similarity,
    /// A full affine (6 parameters).
    Affine,
}

impl ResidualModel {
    fn params(self) -> usize {
        match self {
            ResidualModel::TranslationScale => 3,
            ResidualModel::Similarity => 4,
            ResidualModel::Affine => 6,
        }
    }

    /// The two Jacobian rows (x then y) of the displacement at normalised position `(x, y)`.
    fn rows(self, x: f64, y: f64) -> ([f64; 6], [f64; 6]) {
        match self {
            // p = [k, tx, ty]: dx = k x + tx, dy = k y + ty
            ResidualModel::TranslationScale => {
                ([x, 1.0, 0.0, 0.0, 0.0, 0.0], [y, 0.0, 1.0, 0.0, 0.0, 0.0])
            }
            // p = [a, b, tx, ty]: dx = a x - b y + tx, dy = b x + a y + ty
            ResidualModel::Similarity => ([x, -y, 1.0, 0.0, 0.0, 0.0], [y, x, 0.0, 1.0, 0.0, 0.0]),
            // p = [a11, a12, tx, a21, a22, ty]
            ResidualModel::Affine => ([x, y, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, x, y, 1.0]),
        }
    }

    /// `(M, t)` of the displacement `d = M [x, y] + t` for parameters `p`.
    fn linear(self, p: &[f64; 6]) -> ([[f64; 2]; 2], [f64; 2]) {
        match self {
            ResidualModel::TranslationScale => ([[p[0], 0.0], [0.0, p[0]]], [p[1], p[2]]),
            ResidualModel::Similarity => ([[p[0], -p[1]], [p[1], p[0]]], [p[2], p[3]]),
            ResidualModel::Affine => ([[p[0], p[1]], [p[3], p[4]]], [p[2], p[5]]),
        }
    }
}

/// A fitted residual warp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualFit {
    /// The warp taking predicted positions to observed ones, full-resolution pixels.
    pub warp: Affine2,
    /// Pairs within the inlier distance of the fit.
    pub inliers: usize,
}

/// Solves the `n x n` system `a x = b` (row-major in the first `n` entries) by Gaussian elimination
/// with partial pivoting; `None` when (nearly) singular.
fn solve(a: &mut [[f64; 7]; 7], b: &mut [f64; 7], n: usize) -> Option<[f64; 7]> {
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let pivot_row = a[col];
        let pivot_b = b[col];
        for row in col + 1..n {
            let f = a[row][col] / pivot_row[col];
            for (v, p) in a[row][col..n].iter_mut().zip(&pivot_row[col..n]) {
                *v -= f * p;
            }
            b[row] -= f * pivot_b;
        }
    }
    let mut x = [0.0; 7];
    for row in (0..n).rev() {
        let mut s = b[row];
        for k in row + 1..n {
            s -= a[row][k] * x[k];
        }
        x[row] = s / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Solves a small least-squares problem given its normal equations; shared with the online
/// estimator. `n <= 7`.
pub(crate) fn solve_normal(a: &[[f64; 7]; 7], b: &[f64; 7], n: usize) -> Option<[f64; 7]> {
    let (mut a, mut b) = (*a, *b);
    solve(&mut a, &mut b, n)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Fits `model` to the pairs `pred[i] -> obs[i]` (full-resolution pixels) by IRLS with Tukey
/// weights, coordinates normalised about `centre` by `norm`. Starts from the median shift; the
/// weight cut-off shrinks from `4 inlier_px` to `2.5 inlier_px`. `None` with fewer pairs than the
/// model has parameters, or a degenerate system.
pub fn fit_residual(
    pred: &[[f64; 2]],
    obs: &[[f64; 2]],
    model: ResidualModel,
    centre: [f64; 2],
    norm: f64,
    inlier_px: f64,
) -> Option<ResidualFit> {
    let n = model.params();
    if pred.len() != obs.len() || pred.len() < n.max(2) {
        return None;
    }
    let pts: Vec<([f64; 2], [f64; 2])> = pred
        .iter()
        .zip(obs)
        .map(|(p, o)| {
            (
                [(p[0] - centre[0]) / norm, (p[1] - centre[1]) / norm],
                [o[0] - p[0], o[1] - p[1]],
            )
        })
        .collect();
    let mut dx: Vec<f64> = pts.iter().map(|(_, d)| d[0]).collect();
    let mut dy: Vec<f64> = pts.iter().map(|(_, d)| d[1]).collect();
    let (mx, my) = (median(&mut dx), median(&mut dy));
    let mut m = [[0.0; 2]; 2];
    let mut t = [mx, my];
    let resid = |m: &[[f64; 2]; 2], t: &[f64; 2], x: &[f64; 2], d: &[f64; 2]| {
        let ex = d[0] - (m[0][0] * x[0] + m[0][1] * x[1] + t[0]);
        let ey = d[1] - (m[1][0] * x[0] + m[1][1] * x[1] + t[1]);
        (ex * ex + ey * ey).sqrt()
    };
    for iter in 0..8 {
        let c = if iter < 3 { 4.0 } else { 2.5 } * inlier_px;
        let mut ata = [[0.0; 7]; 7];
        let mut atb = [0.0; 7];
        let mut used = 0;
        for (x, d) in &pts {
            let r = resid(&m, &t, x, d);
            if r >= c {
                continue;
            }
            let u = 1.0 - (r / c) * (r / c);
            let w = u * u;
            used += 1;
            let (jx, jy) = model.rows(x[0], x[1]);
            for i in 0..n {
                for j in 0..n {
                    ata[i][j] += w * (jx[i] * jx[j] + jy[i] * jy[j]);
                }
                atb[i] += w * (jx[i] * d[0] + jy[i] * d[1]);
            }
        }
        if used < n.max(2) {
            return None;
        }
        let p = solve_normal(&ata, &atb, n)?;
        let mut p6 = [0.0; 6];
        p6.copy_from_slice(&p[..6]);
        (m, t) = model.linear(&p6);
    }
    let inliers = pts
        .iter()
        .filter(|(x, d)| resid(&m, &t, x, d) < inlier_px)
        .count();
    // d = M (p - c) / norm + t  =>  p' = (I + M/norm) p + t - M c / norm
    let (a, b) = (
        [
            [m[0][0] / norm, m[0][1] / norm],
            [m[1][0] / norm, m[1][1] / norm],
        ],
        centre,
    );
    let warp = Affine2 {
        m: [
            [
                1.0 + a[0][0],
                a[0][1],
                t[0] - a[0][0] * b[0] - a[0][1] * b[1],
            ],
            [
                a[1][0],
                1.0 + a[1][1],
                t[1] - a[1][0] * b[0] - a[1][1] * b[1],
            ],
        ],
    };
    warp.is_finite().then_some(ResidualFit { warp, inliers })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<[f64; 2]> {
        (0..10)
            .flat_map(|j| (0..12).map(move |i| [30.0 + 50.0 * i as f64, 25.0 + 45.0 * j as f64]))
            .collect()
    }

    #[test]
    fn recovers_each_model_and_ignores_outliers() {
        let truths = [
            (
                ResidualModel::TranslationScale,
                Affine2::new([1.01, 0.0, -3.2 + 0.5, 0.0, 1.01, -2.4 + 1.0]),
            ),
            (
                ResidualModel::Similarity,
                Affine2::new([1.005, -0.01, 1.5, 0.01, 1.005, -2.0]),
            ),
            (
                ResidualModel::Affine,
                Affine2::new([1.01, 0.004, -1.0, -0.003, 0.995, 2.0]),
            ),
        ];
        for (model, truth) in truths {
            let pred = grid();
            let mut obs: Vec<[f64; 2]> = pred
                .iter()
                .map(|p| {
                    let (x, y) = truth.apply(p[0], p[1]);
                    [x, y]
                })
                .collect();
            // A quarter of the corners on a moving person: 15 px off.
            for o in obs.iter_mut().step_by(4) {
                o[0] += 15.0;
                o[1] -= 9.0;
            }
            let fit = fit_residual(&pred, &obs, model, [320.0, 240.0], 320.0, 1.5).unwrap();
            let err = fit.warp.mean_corner_distance(&truth, 640.0, 480.0);
            assert!(err < 1e-6, "{model:?}: error {err}");
            assert_eq!(
                fit.inliers,
                pred.len() - pred.len().div_ceil(4),
                "{model:?}"
            );
        }
    }

    #[test]
    fn too_few_pairs_give_none() {
        let p = [[1.0, 2.0], [3.0, 4.0]];
        assert!(fit_residual(&p, &p, ResidualModel::Affine, [0.0, 0.0], 1.0, 1.0).is_none());
        assert!(fit_residual(
            &p,
            &p[..1],
            ResidualModel::TranslationScale,
            [0.0, 0.0],
            1.0,
            1.0
        )
        .is_none());
    }
}
