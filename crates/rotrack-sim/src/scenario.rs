//! Scenario files: everything that shapes a synthetic sequence, with defaults for every key.
//!
//! A scenario is a TOML file (see `configs/sim/*.toml`); every table and key is optional and unknown
//! keys are errors that name the file and the key.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Sequence name written to `seqinfo.ini`.
    pub name: String,
    /// Number of frames.
    pub frames: u32,
    /// Camera frame rate in Hz.
    pub fps: f64,
    /// The colour/depth camera.
    pub camera: CameraConfig,
    /// The depth noise model.
    pub depth: DepthConfig,
    /// How the robot drives, turns and shakes.
    pub robot: RobotConfig,
    /// The static world: corridor, pillars, poles.
    pub world: WorldConfig,
    /// Walking people (the tracked targets).
    pub people: PeopleConfig,
    /// Scheduled occlusions: crossing panels and centre-hiding poles.
    pub occluders: OccluderConfig,
    /// The IMU.
    pub imu: ImuConfig,
    /// The simulated detector that writes `det/det.txt`.
    pub detector: DetectorConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "sim".into(),
            frames: 300,
            fps: 30.0,
            camera: CameraConfig::default(),
            depth: DepthConfig::default(),
            robot: RobotConfig::default(),
            world: WorldConfig::default(),
            people: PeopleConfig::default(),
            occluders: OccluderConfig::default(),
            imu: ImuConfig::default(),
            detector: DetectorConfig::default(),
        }
    }
}

/// Pinhole camera (D435i colour stream defaults) and its mounting on the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: f64,
    /// Focal length y, pixels.
    pub fy: f64,
    /// Principal point x (default: the image centre).
    pub cx: Option<f64>,
    /// Principal point y (default: the image centre).
    pub cy: Option<f64>,
    /// Camera height above the ground, metres.
    pub mount_height_m: f64,
    /// Downward tilt of the optical axis, degrees.
    pub tilt_deg: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: None,
            cy: None,
            mount_height_m: 0.9,
            tilt_deg: 4.0,
        }
    }
}

/// D435-like depth: `σ(z) = sigma_k · z²` (4 mm at 1 m, 15 mm at 2 m, 60 mm at 4 m for the default),
/// random holes, a stereo shadow left of near edges, and a valid range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthConfig {
    /// Metres per raw unit of the depth PNGs.
    pub scale_m: f64,
    /// Closer readings are invalid (0).
    pub min_m: f64,
    /// Farther readings are invalid (0).
    pub max_m: f64,
    /// Noise coefficient in 1/m: σ = sigma_k · z².
    pub sigma_k: f64,
    /// Fraction of pixels dropped at random.
    pub hole_fraction: f64,
    /// Stereo baseline in metres; sets the width of the invalid band left of near objects
    /// (`fx · baseline · (1/z_near - 1/z_far)` pixels). 0 turns the band off.
    pub baseline_m: f64,
}

impl Default for DepthConfig {
    fn default() -> Self {
        DepthConfig {
            scale_m: 0.001,
            min_m: 0.2,
            max_m: 10.0,
            sigma_k: 0.0037,
            hole_fraction: 0.01,
            baseline_m: 0.05,
        }
    }
}

/// Robot motion: forward drive, yaw oscillation, and the shaking of the camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Amplitude of the heading oscillation, degrees.
    pub yaw_amp_deg: f64,
    /// Period of the heading oscillation, seconds (peak yaw rate `2π · amp / period`).
    pub yaw_period_s: f64,
    /// Pitch sway amplitude, degrees.
    pub sway_pitch_deg: f64,
    /// Roll sway amplitude, degrees.
    pub sway_roll_deg: f64,
    /// Sway frequency, Hz (roll uses 0.7 times this, so the two do not lock).
    pub sway_hz: f64,
    /// Vibration amplitude per axis, degrees.
    pub vibration_deg: f64,
    /// Vibration frequencies, Hz (each axis gets each frequency with its own phase).
    pub vibration_hz: Vec<f64>,
    /// Mean number of bumps per second (Poisson).
    pub bump_rate_hz: f64,
    /// Peak pitch of a bump, degrees.
    pub bump_deg: f64,
    /// Vertical bounce amplitude, metres.
    pub bounce_m: f64,
    /// Bounce frequency, Hz.
    pub bounce_hz: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            speed_mps: 0.4,
            yaw_amp_deg: 15.0,
            yaw_period_s: 8.0,
            sway_pitch_deg: 1.0,
            sway_roll_deg: 1.0,
            sway_hz: 0.8,
            vibration_deg: 0.05,
            vibration_hz: vec![11.0, 17.0],
            bump_rate_hz: 0.0,
            bump_deg: 2.0,
            bounce_m: 0.005,
            bounce_hz: 1.8,
        }
    }
}

/// The static world: an endless textured corridor with pillars and thin poles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Half the corridor width (walls at `y = ±half_width_m`), metres.
    pub half_width_m: f64,
    /// Ceiling height, metres.
    pub ceiling_m: f64,
    /// Distance between pillars along each side, metres (0: no pillars).
    pub pillar_spacing_m: f64,
    /// Pillar radius, metres.
    pub pillar_radius_m: f64,
    /// Distance of the pillar rows from the corridor axis, metres.
    pub pillar_offset_m: f64,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            half_width_m: 7.0,
            ceiling_m: 4.0,
            pillar_spacing_m: 7.0,
            pillar_radius_m: 0.3,
            pillar_offset_m: 5.0,
        }
    }
}

/// Walking people.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PeopleConfig {
    /// Number of people.
    pub count: u32,
    /// Smallest body height, metres.
    pub height_min_m: f64,
    /// Largest body height, metres.
    pub height_max_m: f64,
    /// Slowest walking speed, m/s.
    pub speed_min_mps: f64,
    /// Fastest walking speed, m/s.
    pub speed_max_mps: f64,
    /// Vertical gait bob (peak to peak), metres.
    pub gait_bob_m: f64,
    /// Nearest waypoint distance ahead of the robot, metres.
    pub near_m: f64,
    /// Farthest waypoint distance ahead of the robot, metres.
    pub far_m: f64,
    /// Largest lateral offset of a waypoint from the robot's axis, metres.
    pub lateral_m: f64,
    /// Probability of pausing at a waypoint (0.5-2 s).
    pub pause_prob: f64,
}

impl Default for PeopleConfig {
    fn default() -> Self {
        PeopleConfig {
            count: 5,
            height_min_m: 1.6,
            height_max_m: 1.9,
            speed_min_mps: 0.8,
            speed_max_mps: 1.5,
            gait_bob_m: 0.04,
            near_m: 3.0,
            far_m: 9.0,
            lateral_m: 4.0,
            pause_prob: 0.15,
        }
    }
}

/// Scheduled occlusions. Each event picks a person at a time and places an occluder on its line of
/// sight so that the person is hidden for about the event's duration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OccluderConfig {
    /// Number of crossing panels (boxes that move across a person's line of sight).
    pub crossers: u32,
    /// Shortest occlusion of a crossing, seconds.
    pub duration_min_s: f64,
    /// Longest occlusion of a crossing, seconds.
    pub duration_max_s: f64,
    /// Narrowest panel, metres.
    pub width_min_m: f64,
    /// Widest panel, metres.
    pub width_max_m: f64,
    /// Lowest panel top, metres (a low panel hides the legs only: partial occlusion).
    pub top_min_m: f64,
    /// Highest panel top, metres.
    pub top_max_m: f64,
    /// Number of thin static poles placed on a person's line of sight, hiding the box centre
    /// but not its sides.
    pub centre_poles: u32,
    /// Pole radius, metres.
    pub pole_radius_m: f64,
}

impl Default for OccluderConfig {
    fn default() -> Self {
        OccluderConfig {
            crossers: 2,
            duration_min_s: 0.5,
            duration_max_s: 2.0,
            width_min_m: 0.6,
            width_max_m: 1.4,
            top_min_m: 1.0,
            top_max_m: 2.2,
            centre_poles: 1,
            pole_radius_m: 0.08,
        }
    }
}

/// Gyro and accelerometer (RealSense axes: the camera frame, x right, y down, z forward).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuConfig {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Gyro white noise per sample (standard deviation), degrees/s.
    pub gyro_noise_dps: f64,
    /// Largest constant gyro bias per axis (drawn uniformly in ±this), degrees/s.
    pub gyro_bias_dps: f64,
    /// Gyro quantisation step, degrees/s (0: none).
    pub gyro_quant_dps: f64,
    /// Accelerometer white noise per sample, m/s².
    pub accel_noise_mps2: f64,
    /// Clock offset: the IMU time of an event that the camera stamps `t` is `t + time_offset_s`.
    pub time_offset_s: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        ImuConfig {
            rate_hz: 200.0,
            gyro_noise_dps: 0.1,
            gyro_bias_dps: 0.2,
            gyro_quant_dps: 0.1,
            accel_noise_mps2: 0.02,
            time_offset_s: 0.0,
        }
    }
}

/// The simulated person detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorConfig {
    /// Recall of a fully visible person.
    pub recall: f64,
    /// Below this visibility a person is never detected.
    pub min_visibility: f64,
    /// From this visibility on the recall is `recall` (smooth step in between).
    pub full_visibility: f64,
    /// Box edge jitter as a fraction of the box size (standard deviation).
    pub jitter: f64,
    /// How far an occluded person's box moves from the full box toward the visible part (0..1).
    pub visible_pull: f64,
    /// Mean false positives per frame (Poisson).
    pub false_positives: f64,
    /// Standard deviation of the score noise.
    pub score_noise: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            recall: 0.95,
            min_visibility: 0.15,
            full_visibility: 0.6,
            jitter: 0.03,
            visible_pull: 0.5,
            false_positives: 0.3,
            score_noise: 0.08,
        }
    }
}

impl Scenario {
    /// Parses scenario text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario> {
        let s: Scenario =
            toml::from_str(text).map_err(|e| SimError::scenario(path, e.to_string()))?;
        s.validate(path)?;
        Ok(s)
    }

    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::io(path, e))?;
        Self::parse(&text, path)
    }

    /// The principal point, defaulting to the image centre.
    pub fn principal_point(&self) -> (f64, f64) {
        (
            self.camera.cx.unwrap_or(self.camera.width as f64 / 2.0),
            self.camera.cy.unwrap_or(self.camera.height as f64 / 2.0),
        )
    }

    /// Checks value ranges, naming the offending key.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad =
            |field: &str, why: &str| Err(SimError::scenario(path, format!("`{field}` {why}")));
        let c = &self.camera;
        if self.frames == 0 {
            return bad("frames", "must be at least 1");
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad("fps", "must be positive");
        }
        if c.width < 16 || c.height < 16 || c.width > 8192 || c.height > 8192 {
            return bad("camera.width/height", "must be between 16 and 8192 pixels");
        }
        if !(c.fx > 0.0 && c.fy > 0.0 && c.fx.is_finite() && c.fy.is_finite()) {
            return bad("camera.fx/fy", "must be positive");
        }
        if !(c.mount_height_m > 0.05 && c.mount_height_m < self.world.ceiling_m - 0.05) {
            return bad(
                "camera.mount_height_m",
                "must lie between the ground and the ceiling",
            );
        }
        let d = &self.depth;
        if !(d.scale_m > 0.0 && d.min_m >= 0.0 && d.max_m > d.min_m) {
            return bad("depth", "needs scale_m > 0 and 0 <= min_m < max_m");
        }
        if d.max_m / d.scale_m > 65535.0 {
            return bad("depth.max_m", "does not fit a 16-bit PNG at depth.scale_m");
        }
        if !(0.0..=1.0).contains(&d.hole_fraction) || d.sigma_k < 0.0 || d.baseline_m < 0.0 {
            return bad(
                "depth.hole_fraction/sigma_k/baseline_m",
                "out of range (hole_fraction 0..1, others >= 0)",
            );
        }
        let r = &self.robot;
        if r.yaw_period_s <= 0.0 || r.sway_hz < 0.0 || r.bounce_hz < 0.0 || r.bump_rate_hz < 0.0 {
            return bad(
                "robot",
                "periods must be positive and frequencies non-negative",
            );
        }
        if r.vibration_hz.iter().any(|f| !(f.is_finite() && *f >= 0.0)) {
            return bad("robot.vibration_hz", "must hold non-negative frequencies");
        }
        let w = &self.world;
        if w.half_width_m <= w.pillar_offset_m + w.pillar_radius_m || w.ceiling_m <= 0.5 {
            return bad(
                "world",
                "needs pillar_offset_m + pillar_radius_m < half_width_m and a ceiling above 0.5 m",
            );
        }
        let p = &self.people;
        if p.count > 64 {
            return bad("people.count", "must be at most 64");
        }
        if !(p.height_min_m > 0.3 && p.height_max_m >= p.height_min_m) {
            return bad("people.height_min_m/height_max_m", "need 0.3 < min <= max");
        }
        if !(p.speed_min_mps > 0.0 && p.speed_max_mps >= p.speed_min_mps) {
            return bad("people.speed_min_mps/speed_max_mps", "need 0 < min <= max");
        }
        if !(p.near_m > 0.5 && p.far_m > p.near_m && p.lateral_m >= 0.0) {
            return bad(
                "people.near_m/far_m/lateral_m",
                "need 0.5 < near < far and lateral >= 0",
            );
        }
        let o = &self.occluders;
        if !(o.duration_min_s > 0.0 && o.duration_max_s >= o.duration_min_s) {
            return bad(
                "occluders.duration_min_s/duration_max_s",
                "need 0 < min <= max",
            );
        }
        if !(o.width_min_m > 0.0
            && o.width_max_m >= o.width_min_m
            && o.top_max_m >= o.top_min_m
            && o.top_min_m > 0.0)
        {
            return bad("occluders.width_*/top_*", "need 0 < min <= max");
        }
        let i = &self.imu;
        if !(i.rate_hz >= self.fps && i.rate_hz <= 10_000.0) {
            return bad(
                "imu.rate_hz",
                "must be at least the frame rate and at most 10 kHz",
            );
        }
        if i.gyro_noise_dps < 0.0
            || i.gyro_bias_dps < 0.0
            || i.gyro_quant_dps < 0.0
            || i.accel_noise_mps2 < 0.0
        {
            return bad("imu", "noise, bias and quantisation must be non-negative");
        }
        if i.time_offset_s.is_nan() || i.time_offset_s.abs() >= 1.0 {
            return bad("imu.time_offset_s", "must be below 1 s in magnitude");
        }
        let t = &self.detector;
        if !(0.0..=1.0).contains(&t.recall)
            || t.full_visibility.partial_cmp(&t.min_visibility) != Some(std::cmp::Ordering::Greater)
            || t.false_positives < 0.0
        {
            return bad(
                "detector",
                "needs recall in 0..1, full_visibility > min_visibility, false_positives >= 0",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let p = Path::new("configs/sim/x.toml");
        let e = Scenario::parse("frames = 10\n[robot]\nspeeed_mps = 1.0\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("speeed_mps"), "{e}");
        let e = Scenario::parse("frames = 0\n", p).unwrap_err().to_string();
        assert!(e.contains("`frames`"), "{e}");
        let e = Scenario::parse("[imu]\nrate_hz = 10.0\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("imu.rate_hz"), "{e}");
        let s = Scenario::parse("name = \"t\"\n[camera]\nwidth = 320\n", p).unwrap();
        assert_eq!(s.camera.width, 320);
        assert_eq!(s.principal_point(), (160.0, 240.0));
    }
}
