//! Constant-velocity Kalman filters on box states, as in ByteTrack and BoT-SORT.
//!
//! Both use an 8-d state (4 box parameters and their velocities), unit time step, and process and
//! measurement noise proportional to the box size (`std_weight_position = 1/20`,
//! `std_weight_velocity = 1/160`). They differ in the box parametrisation:
//! - [`KalmanModel::Xywh`] (BoT-SORT): `[cx, cy, w, h]`, noise scaled by `w` for x-like and `h` for
//!   y-like entries;
//! - [`KalmanModel::Xyah`] (ByteTrack): `[cx, cy, a = w/h, h]`, noise scaled by `h`, with fixed small
//!   noise on the aspect ratio.

use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use rotrack_core::{Affine2, BBox};
use serde::{Deserialize, Serialize};

/// 8-d state vector.
pub type State = SVector<f64, 8>;
/// 8x8 state covariance.
pub type Covariance = SMatrix<f64, 8, 8>;

/// The box parametrisation of the filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KalmanModel {
    /// BoT-SORT: `[cx, cy, w, h, vx, vy, vw, vh]`.
    #[default]
    Xywh,
    /// ByteTrack: `[cx, cy, a, h, va, ...]` with `a = w / h`.
    Xyah,
}

const W_POS: f64 = 1.0 / 20.0;
const W_VEL: f64 = 1.0 / 160.0;

/// A constant-velocity Kalman filter for boxes.
#[derive(Debug, Clone, Copy, Default)]
pub struct KalmanFilter {
    /// The parametrisation.
    pub model: KalmanModel,
}

impl KalmanFilter {
    /// A filter of the given model.
    pub fn new(model: KalmanModel) -> Self {
        KalmanFilter { model }
    }

    /// The measurement vector of a box.
    #[inline]
    pub fn measure(&self, b: &BBox) -> Vector4<f64> {
        // Width and height as the reference computes them from tlbr: x2 - x1.
        let w = b.x2 - b.x1;
        let h = b.y2 - b.y1;
        let cx = b.x1 + w / 2.0;
        let cy = b.y1 + h / 2.0;
        match self.model {
            KalmanModel::Xywh => Vector4::new(cx, cy, w, h),
            KalmanModel::Xyah => Vector4::new(cx, cy, w / h, h),
        }
    }

    /// The box of a state.
    #[inline]
    pub fn bbox(&self, mean: &State) -> BBox {
        let (cx, cy, h) = (mean[0], mean[1], mean[3]);
        let w = match self.model {
            KalmanModel::Xywh => mean[2],
            KalmanModel::Xyah => mean[2] * mean[3],
        };
        BBox::from_tlwh(cx - w / 2.0, cy - h / 2.0, w, h)
    }

    /// Per-entry standard deviations of the 4 box parameters for a given weight.
    #[inline]
    fn box_std(&self, mean: &State, weight: f64, aspect_std: f64) -> [f64; 4] {
        match self.model {
            KalmanModel::Xywh => {
                let (w, h) = (mean[2], mean[3]);
                [weight * w, weight * h, weight * w, weight * h]
            }
            KalmanModel::Xyah => {
                let h = mean[3];
                [weight * h, weight * h, aspect_std, weight * h]
            }
        }
    }

    /// A new track's state from its first measurement.
    pub fn initiate(&self, z: &Vector4<f64>) -> (State, Covariance) {
        let mut mean = State::zeros();
        mean.fixed_rows_mut::<4>(0).copy_from(z);
        let probe = mean;
        let p = self.box_std(&probe, 2.0 * W_POS, 1e-2);
        let v = self.box_std(&probe, 10.0 * W_VEL, 1e-5);
        let mut cov = Covariance::zeros();
        for i in 0..4 {
            cov[(i, i)] = p[i] * p[i];
            cov[(i + 4, i + 4)] = v[i] * v[i];
        }
        (mean, cov)
    }

    /// One prediction step (unit time).
    pub fn predict(&self, mean: &mut State, cov: &mut Covariance) {
        let p = self.box_std(mean, W_POS, 1e-2);
        let v = self.box_std(mean, W_VEL, 1e-5);
        for i in 0..4 {
            mean[i] += mean[i + 4];
        }
        // F P F^T with F = [[I, I], [0, I]] in blocks: [[A+B+B'+C, B+C], [B'+C, C]].
        let a = cov.fixed_view::<4, 4>(0, 0).into_owned();
        let b = cov.fixed_view::<4, 4>(0, 4).into_owned();
        let c = cov.fixed_view::<4, 4>(4, 4).into_owned();
        let bt = b.transpose();
        let bc = b + c;
        cov.fixed_view_mut::<4, 4>(0, 0)
            .copy_from(&(a + b + bt + c));
        cov.fixed_view_mut::<4, 4>(0, 4).copy_from(&bc);
        cov.fixed_view_mut::<4, 4>(4, 0).copy_from(&bc.transpose());
        for i in 0..4 {
            cov[(i, i)] += p[i] * p[i];
            cov[(i + 4, i + 4)] += v[i] * v[i];
        }
    }

    /// One measurement update with box measurement `z`.
    pub fn update(&self, mean: &mut State, cov: &mut Covariance, z: &Vector4<f64>) {
        let r = self.box_std(mean, W_POS, 1e-1);
        let mut s: Matrix4<f64> = cov.fixed_view::<4, 4>(0, 0).into_owned();
        for i in 0..4 {
            s[(i, i)] += r[i] * r[i];
        }
        let pht: SMatrix<f64, 8, 4> = cov.fixed_view::<8, 4>(0, 0).into_owned();
        // K = P H^T S^-1, via the Cholesky factor of S (symmetric positive definite).
        let gain: SMatrix<f64, 8, 4> = match s.cholesky() {
            Some(ch) => ch.solve(&pht.transpose()).transpose(),
            None => match s.try_inverse() {
                Some(inv) => pht * inv,
                None => return,
            },
        };
        let innovation = z - mean.fixed_rows::<4>(0);
        *mean += gain * innovation;
        *cov -= gain * s * gain.transpose();
    }

    /// BoT-SORT's camera-motion update: the 2x2 block of `warp` rotates every 2-vector of the state
    /// (`(cx, cy)`, `(w, h)`, `(vx, vy)`, `(vw, vh)`) and the covariance, and its translation is added
    /// to the centre. Rotating `(w, h)` is BoT-SORT's own choice, kept for faithfulness.
    pub fn apply_affine(&self, mean: &mut State, cov: &mut Covariance, warp: &Affine2) {
        let m = &warp.m;
        let (a, b, c, d) = (m[0][0], m[0][1], m[1][0], m[1][1]);
        let mut r8 = Covariance::zeros();
        for k in 0..4 {
            let i = 2 * k;
            r8[(i, i)] = a;
            r8[(i, i + 1)] = b;
            r8[(i + 1, i)] = c;
            r8[(i + 1, i + 1)] = d;
        }
        *mean = r8 * *mean;
        mean[0] += m[0][2];
        mean[1] += m[1][2];
        *cov = r8 * *cov * r8.transpose();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn update_pulls_state_towards_measurement() {
        for model in [KalmanModel::Xywh, KalmanModel::Xyah] {
            let kf = KalmanFilter::new(model);
            let b = BBox::from_tlwh(100.0, 50.0, 40.0, 120.0);
            let (mut m, mut p) = kf.initiate(&kf.measure(&b));
            assert!((kf.bbox(&m).x2 - b.x2).abs() < 1e-9);
            kf.predict(&mut m, &mut p);
            let moved = BBox::from_tlwh(110.0, 50.0, 40.0, 120.0);
            kf.update(&mut m, &mut p, &kf.measure(&moved));
            let c = kf.bbox(&m).center().0;
            assert!(c > 120.0 && c < 130.0, "{c}");
            assert!(m[4] > 0.0, "velocity should become positive");
            // covariance stays symmetric
            assert!((p - p.transpose()).abs().max() < 1e-9);
        }
    }

    #[test]
    fn translation_warp_moves_centre_only() {
        let kf = KalmanFilter::new(KalmanModel::Xywh);
        let b = BBox::from_tlwh(100.0, 50.0, 40.0, 120.0);
        let (mut m, mut p) = kf.initiate(&kf.measure(&b));
        let p0 = p;
        kf.apply_affine(&mut m, &mut p, &Affine2::translation(5.0, -3.0));
        assert_eq!(m[0], 125.0);
        assert_eq!(m[1], 107.0);
        assert_eq!(m[2], 40.0);
        assert_eq!(p, p0);
    }
}
