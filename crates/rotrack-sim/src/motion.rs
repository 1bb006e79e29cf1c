//! The robot's drive and the camera's shake: the camera pose as a smooth function of time.
//!
//! World frame: x along the corridor, y to the left, z up. The robot drives along x at constant
//! speed while its heading oscillates; the camera sits on it at a fixed height, tilted down, and
//! sways, vibrates, bumps and bounces. Everything is an analytic function of time (or a fine
//! table), so the camera's angular velocity — what the gyro measures — is exact up to numerical
//! differentiation at 0.1 ms.

use std::f64::consts::TAU;

use crate::math::{self, Mat3, Vec3};
use crate::rng::Rng;
use crate::scenario::Scenario;

/// Camera axes in robot axes: camera x (right) = robot -y, camera y (down) = robot -z, camera z
/// (forward) = robot x. Columns are the camera axes.
const CAMERA_IN_ROBOT: Mat3 = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]];

/// Standard gravity in m/s².
pub const GRAVITY: f64 = 9.81;

#[derive(Debug, Clone)]
struct Sinusoid {
    amp: f64,
    hz: f64,
    phase: f64,
}

impl Sinusoid {
    fn at(&self, t: f64) -> f64 {
        self.amp * (TAU * self.hz * t + self.phase).sin()
    }
}

#[derive(Debug, Clone)]
struct Bump {
    t0: f64,
    pitch: f64,
    lift_m: f64,
    hz: f64,
}

impl Bump {
    const DECAY_S: f64 = 0.12;

    /// A damped oscillation that starts at `t0`: a wheel over a kerb, a foot on a stone.
    fn shape(&self, t: f64) -> f64 {
        let s = t - self.t0;
        if !(0.0..1.0).contains(&s) {
            return 0.0;
        }
        (-s / Self::DECAY_S).exp() * (TAU * self.hz * s).sin()
    }
}

/// The camera trajectory of one scenario and seed.
#[derive(Debug, Clone)]
pub struct Trajectory {
    speed: f64,
    yaw: Sinusoid,
    height: f64,
    tilt: f64,
    sway_pitch: Sinusoid,
    sway_roll: Sinusoid,
    vibration: [Vec<Sinusoid>; 3],
    bounce: Sinusoid,
    bumps: Vec<Bump>,
    table_t0: f64,
    table_dt: f64,
    table_xy: Vec<[f64; 2]>,
}

impl Trajectory {
    /// Draws the shake phases and the bump times for `seed` and tabulates the planar path over
    /// the sequence (with a margin on both sides for IMU samples).
    pub fn new(s: &Scenario, seed: u64) -> Self {
        let r = &s.robot;
        let mut rng = Rng::new(seed, "trajectory");
        let deg = std::f64::consts::PI / 180.0;
        let yaw = Sinusoid {
            amp: r.yaw_amp_deg * deg,
            hz: 1.0 / r.yaw_period_s,
            phase: rng.range(0.0, TAU),
        };
        let sway_pitch = Sinusoid {
            amp: r.sway_pitch_deg * deg,
            hz: r.sway_hz,
            phase: rng.range(0.0, TAU),
        };
        let sway_roll = Sinusoid {
            amp: r.sway_roll_deg * deg,
            hz: 0.7 * r.sway_hz,
            phase: rng.range(0.0, TAU),
        };
        let vibration: [Vec<Sinusoid>; 3] = std::array::from_fn(|_| {
            r.vibration_hz
                .iter()
                .map(|&hz| Sinusoid {
                    amp: r.vibration_deg * deg * rng.range(0.5, 1.0),
                    hz: hz * rng.range(0.97, 1.03),
                    phase: rng.range(0.0, TAU),
                })
                .collect()
        });
        let bounce = Sinusoid {
            amp: r.bounce_m,
            hz: r.bounce_hz,
            phase: rng.range(0.0, TAU),
        };
        let duration = s.frames as f64 / s.fps;
        let (t_lo, t_hi) = (-2.0, duration + 3.0);
        let mut bumps = Vec::new();
        if r.bump_rate_hz > 0.0 {
            let mut t = t_lo;
            loop {
                // Exponential gaps: a Poisson process of bumps.
                t += -(1.0 - rng.unit()).ln() / r.bump_rate_hz;
                if t > t_hi {
                    break;
                }
                let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
                bumps.push(Bump {
                    t0: t,
                    pitch: sign * r.bump_deg * deg * rng.range(0.5, 1.0),
                    lift_m: 0.01 * rng.range(0.3, 1.0),
                    hz: rng.range(4.0, 8.0),
                });
            }
        }
        let mut traj = Trajectory {
            speed: r.speed_mps,
            yaw,
            height: s.camera.mount_height_m,
            tilt: s.camera.tilt_deg * deg,
            sway_pitch,
            sway_roll,
            vibration,
            bounce,
            bumps,
            table_t0: t_lo,
            table_dt: 1e-3,
            table_xy: Vec::new(),
        };
        traj.tabulate(t_hi);
        traj
    }

    fn tabulate(&mut self, t_hi: f64) {
        let n = ((t_hi - self.table_t0) / self.table_dt).ceil() as usize + 2;
        let mut xy = Vec::with_capacity(n);
        let (mut x, mut y) = (0.0, 0.0);
        let mut prev = self.yaw.at(self.table_t0);
        xy.push([x, y]);
        for i in 1..n {
            let psi = self.yaw.at(self.table_t0 + i as f64 * self.table_dt);
            // Trapezoid rule on the heading: the path error is far below a millimetre.
            x += self.speed * self.table_dt * 0.5 * (prev.cos() + psi.cos());
            y += self.speed * self.table_dt * 0.5 * (prev.sin() + psi.sin());
            xy.push([x, y]);
            prev = psi;
        }
        // Start the sequence at the origin.
        let i0 = ((0.0 - self.table_t0) / self.table_dt).round() as usize;
        let o = xy[i0];
        for p in &mut xy {
            p[0] -= o[0];
            p[1] -= o[1];
        }
        self.table_xy = xy;
    }

    /// The robot's planar position `(x, y)` and heading at time `t` (seconds, camera clock).
    pub fn robot_pose(&self, t: f64) -> (f64, f64, f64) {
        let f = ((t - self.table_t0) / self.table_dt).max(0.0);
        let i = (f.floor() as usize).min(self.table_xy.len() - 2);
        let a = (f - i as f64).min(1.0);
        let p = self.table_xy[i];
        let q = self.table_xy[i + 1];
        (
            p[0] + a * (q[0] - p[0]),
            p[1] + a * (q[1] - p[1]),
            self.yaw.at(t),
        )
    }

    fn height_at(&self, t: f64) -> f64 {
        self.height
            + self.bounce.at(t)
            + self
                .bumps
                .iter()
                .map(|b| b.lift_m * b.shape(t))
                .sum::<f64>()
    }

    /// The camera position in world coordinates.
    pub fn position(&self, t: f64) -> Vec3 {
        let (x, y, _) = self.robot_pose(t);
        [x, y, self.height_at(t)]
    }

    /// The shake angles (pitch about camera x, yaw about camera y, roll about camera z), radians.
    pub fn shake(&self, t: f64) -> Vec3 {
        let mut a = [
            self.sway_pitch.at(t) + self.bumps.iter().map(|b| b.pitch * b.shape(t)).sum::<f64>(),
            0.0,
            self.sway_roll.at(t),
        ];
        for (axis, list) in self.vibration.iter().enumerate() {
            a[axis] += list.iter().map(|s| s.at(t)).sum::<f64>();
        }
        a
    }

    /// The camera orientation: the rotation taking camera-frame vectors to the world frame.
    pub fn rotation(&self, t: f64) -> Mat3 {
        let sh = self.shake(t);
        let shake = math::mul(
            &math::mul(&math::rot_x(sh[0]), &math::rot_y(sh[1])),
            &math::rot_z(sh[2]),
        );
        let base = math::mul(&math::rot_z(self.yaw.at(t)), &CAMERA_IN_ROBOT);
        math::mul(&math::mul(&base, &math::rot_x(-self.tilt)), &shake)
    }

    /// The camera's angular velocity in the camera frame, rad/s (`dR/dt = R [ω]x`).
    pub fn angular_velocity(&self, t: f64) -> Vec3 {
        const H: f64 = 1e-4;
        let a = self.rotation(t - H);
        let b = self.rotation(t + H);
        math::scale(
            math::log_so3(&math::mul(&math::transpose(&a), &b)),
            1.0 / (2.0 * H),
        )
    }

    /// The specific force the accelerometer feels, in the camera frame, m/s² (lever-arm effects of
    /// the shake are left out: the accelerometer is not used for tracking).
    pub fn specific_force(&self, t: f64) -> Vec3 {
        const H: f64 = 1e-3;
        let psi = self.yaw.at(t);
        let psi_dot = (self.yaw.at(t + H) - self.yaw.at(t - H)) / (2.0 * H);
        let z_dd =
            (self.height_at(t + H) - 2.0 * self.height_at(t) + self.height_at(t - H)) / (H * H);
        let acc = [
            -self.speed * psi_dot * psi.sin(),
            self.speed * psi_dot * psi.cos(),
            z_dd,
        ];
        let f = math::sub(acc, [0.0, 0.0, -GRAVITY]);
        math::mul_t_vec(&self.rotation(t), f)
    }

    /// The rotation from frame time `t0` to `t1` in camera coordinates: `v(t1) = R v(t0)` for a
    /// static world direction.
    pub fn relative_rotation(&self, t0: f64, t1: f64) -> Mat3 {
        math::mul(&math::transpose(&self.rotation(t1)), &self.rotation(t0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_looks_along_the_corridor_and_gravity_points_down() {
        let mut s = Scenario::default();
        s.robot.yaw_amp_deg = 0.0;
        s.robot.sway_pitch_deg = 0.0;
        s.robot.sway_roll_deg = 0.0;
        s.robot.vibration_deg = 0.0;
        s.camera.tilt_deg = 0.0;
        s.robot.bounce_m = 0.0;
        let tr = Trajectory::new(&s, 1);
        let r = tr.rotation(0.0);
        // Camera z (forward) is world x; camera y (down) is world -z.
        let fwd = math::mul_vec(&r, [0.0, 0.0, 1.0]);
        let down = math::mul_vec(&r, [0.0, 1.0, 0.0]);
        assert!((fwd[0] - 1.0).abs() < 1e-12 && (down[2] + 1.0).abs() < 1e-12);
        // At rest the accelerometer reads +g upwards, i.e. -g along camera y.
        let f = tr.specific_force(1.0);
        assert!((f[1] + GRAVITY).abs() < 0.05 && f[0].abs() < 1e-6, "{f:?}");
        let (x, _, _) = tr.robot_pose(2.0);
        assert!((x - 0.8).abs() < 1e-6, "{x}");
    }

    #[test]
    fn angular_velocity_integrates_to_the_relative_rotation() {
        let tr = Trajectory::new(&Scenario::default(), 3);
        let (t0, t1) = (0.5, 0.5 + 1.0 / 30.0);
        let n = 400;
        let mut phi = math::IDENTITY;
        for i in 0..n {
            let t = t0 + (i as f64 + 0.5) * (t1 - t0) / n as f64;
            phi = math::mul(
                &phi,
                &math::exp_so3(&math::scale(tr.angular_velocity(t), (t1 - t0) / n as f64)),
            );
        }
        let rel = tr.relative_rotation(t0, t1);
        assert!(math::angle_between(&math::transpose(&phi), &rel) < 1e-7);
    }
}
