//! Gyro and accelerometer synthesis from the true camera motion.
//!
//! The IMU sits in the camera frame (RealSense axes: x right, y down, z forward; `camera.toml`
//! writes the identity rotation). Sample `i` is taken at IMU time `τ_i = t_start + i / rate` and
//! measures the true motion at camera time `τ_i - time_offset_s`. The gyro reads the true angular
//! rate plus a constant per-axis bias and white noise, quantised to `gyro_quant_dps`.

use rotrack_core::ImuSample;

use crate::motion::Trajectory;
use crate::rng::Rng;
use crate::scenario::Scenario;

/// The IMU samples covering the sequence, from 0.5 s before the first frame to 0.5 s after the
/// last (IMU clock), and the gyro bias that was drawn (rad/s).
pub fn synthesize(s: &Scenario, seed: u64, traj: &Trajectory) -> (Vec<ImuSample>, [f64; 3]) {
    let c = &s.imu;
    let deg = std::f64::consts::PI / 180.0;
    let mut rng = Rng::new(seed, "imu");
    let bias = [0; 3].map(|_| rng.range(-c.gyro_bias_dps, c.gyro_bias_dps) * deg);
    let quant = c.gyro_quant_dps * deg;
    let dt = 1.0 / c.rate_hz;
    let t_end = (s.frames - 1) as f64 / s.fps + 0.5 + c.time_offset_s;
    let t_start = -0.5 + c.time_offset_s;
    let n = ((t_end - t_start) / dt).ceil() as usize + 1;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        // Round the stamp to the microsecond so the text file and memory agree exactly.
        let tau = ((t_start + i as f64 * dt) * 1e6).round() / 1e6;
        let t_cam = tau - c.time_offset_s;
        let w = traj.angular_velocity(t_cam);
        let f = traj.specific_force(t_cam);
        let mut gyro = [0.0; 3];
        let mut accel = [0.0; 3];
        for k in 0..3 {
            let g = w[k] + bias[k] + c.gyro_noise_dps * deg * rng.normal();
            gyro[k] = if quant > 0.0 {
                (g / quant).round() * quant
            } else {
                g
            };
            accel[k] = f[k] + c.accel_noise_mps2 * rng.normal();
        }
        out.push(ImuSample {
            t: tau,
            gyro,
            accel,
        });
    }
    (out, bias)
}
