//! The `gyroflow` kind's config, its stated option ranges ([`GYROFLOW_RANGES`]) and their checks.

use serde::{Deserialize, Serialize};

use rotrack_core::gyro::GyroModelConfig;
use rotrack_core::options::{check_config, int_in, Interval, Rule};

use crate::fit::ResidualModel;

/// The stated ranges of the top-level numeric options (the `[online]` table is checked by
/// [`OnlineConfig::validate`]).
pub const GYROFLOW_RANGES: &[Rule] = &[
    Rule::reals("gyro_scale", rotrack_core::gyro::GYRO_SCALE_RANGE),
    Rule::real("max_gap_s", Interval::open_closed(0.0, 1e6)),
    Rule::int("downscale", 1, 16),
    Rule::int("max_corners", 4, 2000),
    Rule::int("corner_candidates", 1, 8),
    Rule::real("corner_min_eigen", Interval::closed(0.0, 1e6)),
    Rule::odd("win_size", 3, 51, false),
    Rule::int("max_level", 0, 4),
    Rule::int("max_iters", 1, 100),
    Rule::real("epsilon", Interval::closed(0.0, 10.0)),
    Rule::real("inlier_px", Interval::open_closed(0.0, 100.0)),
    Rule::int("min_inliers", 3, 10_000),
    Rule::real("min_inlier_ratio", Interval::closed(0.0, 1.0)),
    Rule::real("max_correction_px", Interval::open_closed(0.0, 1e4)),
    Rule::real("gate_px", Interval::closed(0.0, 100.0)),
    Rule::real("gate_gain", Interval::closed(0.0, 1.0)),
];

/// The `[online]` table: online estimation of the time offset and the gyro scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OnlineConfig {
    /// Whether to estimate at all.
    pub enabled: bool,
    /// Frames in the sliding window, 20 to 1000.
    pub window_frames: usize,
    /// Largest offset correction, seconds, in (0, 1].
    pub max_offset_s: f64,
    /// An axis that turned less than this over the window keeps its scale, degrees, in [0, 360].
    pub min_rotation_deg: f64,
    /// Estimate the time offset.
    pub estimate_offset: bool,
    /// Estimate the gyro scale.
    pub estimate_scale: bool,
    /// Frames between two offset searches, 1 to 1000.
    pub every_frames: usize,
}

impl Default for OnlineConfig {
    fn default() -> Self {
        OnlineConfig {
            enabled: false,
            window_frames: 90,
            max_offset_s: 0.1,
            min_rotation_deg: 3.0,
            estimate_offset: true,
            estimate_scale: true,
            every_frames: 10,
        }
    }
}

/// Config of the `gyroflow` motion compensator; see the crate docs for each key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GyroflowConfig {
    /// The gyro-model keys shared with `imu` (`model`, `roll_origin`, `[axes]`, `imu_to_camera`,
    /// `time_offset_s`, `gyro_bias`, `gyro_scale`, `intrinsics`, `max_gap_s`), top-level in TOML.
    #[serde(flatten)]
    pub gyro: GyroModelConfig,
    /// Integer downscale before tracking, 1 to 16.
    pub downscale: u32,
    /// Grid cells (at most one corner each), 4 to 2000.
    pub max_corners: usize,
    /// Candidates per cell side, 1 to 8.
    pub corner_candidates: usize,
    /// Smallest corner strength, in [0, 1e6].
    pub corner_min_eigen: f64,
    /// Keep corners out of the detection boxes.
    pub mask_detections: bool,
    /// Lucas-Kanade window side, odd, 3 to 51.
    pub win_size: usize,
    /// Pyramid levels above the base, 0 to 4.
    pub max_level: usize,
    /// Lucas-Kanade steps per level, 1 to 100.
    pub max_iters: usize,
    /// Lucas-Kanade step length to stop at, in [0, 10].
    pub epsilon: f64,
    /// The residual model.
    pub residual: ResidualModel,
    /// Inlier distance, full-resolution pixels, in (0, 100].
    pub inlier_px: f64,
    /// Fewest agreeing corners, 3 to 10000.
    pub min_inliers: usize,
    /// Smallest inlier fraction of the tracked corners, in [0, 1].
    pub min_inlier_ratio: f64,
    /// Largest correction at the image corners, pixels, in (0, 10000].
    pub max_correction_px: f64,
    /// Significance gate: the gyro-only prediction's median residual over the fit's inliers must
    /// exceed this (full-resolution pixels, in [0, 100]) for the correction to be applied.
    pub gate_px: f64,
    /// Significance gate: the correction must cut that median residual by at least this fraction,
    /// in [0, 1].
    pub gate_gain: f64,
    /// Online estimation of the time offset and the gyro scale.
    pub online: OnlineConfig,
}

impl OnlineConfig {
    /// Checks the `[online]` table's ranges (keys named `online.<key>`).
    pub fn validate(&self) -> std::result::Result<(), String> {
        int_in("online.window_frames", self.window_frames, 20..=1000)?;
        Interval::open_closed(0.0, 1.0).check("online.max_offset_s", self.max_offset_s)?;
        Interval::closed(0.0, 360.0).check("online.min_rotation_deg", self.min_rotation_deg)?;
        int_in("online.every_frames", self.every_frames, 1..=1000)?;
        Ok(())
    }
}

impl Default for GyroflowConfig {
    fn default() -> Self {
        GyroflowConfig {
            gyro: GyroModelConfig::default(),
            downscale: 2,
            max_corners: 160,
            corner_candidates: 3,
            corner_min_eigen: 4.0,
            mask_detections: true,
            win_size: 9,
            max_level: 1,
            max_iters: 8,
            epsilon: 0.03,
            residual: ResidualModel::TranslationScale,
            inlier_px: 2.0,
            min_inliers: 12,
            min_inlier_ratio: 0.4,
            max_correction_px: 40.0,
            gate_px: 2.0,
            gate_gain: 0.5,
            online: OnlineConfig::default(),
        }
    }
}

impl GyroflowConfig {
    /// Checks every option against its range; the error names the key, the value and the range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        self.gyro.validate()?;
        check_config(GYROFLOW_RANGES, self)?;
        self.online.validate()
    }
}
