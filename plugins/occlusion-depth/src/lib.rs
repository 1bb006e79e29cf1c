//! # rotrack-occlusion-depth
//!
//! The occlusion trigger of ROTrack (occlusion kind `depth-jump`): a track's tracking point is
//! judged occluded when its depth differs from the target's depth (by default an exponential
//! average of the point's trusted readings, `[locate] reference_smoothing`; the last trusted
//! reading at 1) by more than a threshold (the paper uses 0.1 m between frames), or when the camera
//! has no depth there. A trigger makes the target-point stage look for the target's visible part
//! (and run the segmenter for it when needed).
//!
//! This detector also states the camera's depth-noise model (`sigma_at_1m`), which the target-point
//! stage uses for all its depth comparisons: σ(z) is configured here and nowhere else.
//!
//! A fixed threshold false-triggers at range, because the depth noise of a D435-class stereo camera
//! grows with the square of the distance (about 4 mm at 1 m, 15 mm at 2 m, 60 mm at 4 m). With
//! `noise_scaled = true` the threshold becomes `max(jump_m, noise_sigmas * sqrt(2) * sigma_at_1m * z²)`
//! at the target depth `z`: `sqrt(2)` because the change is the difference of two noisy readings.
//!
//! Config keys (`[occlusion]`, `kind = "depth-jump"`) and defaults:
//! - `jump_m = 0.1`: the depth change that triggers, metres;
//! - `trigger_on_no_depth = true`: whether a point without depth triggers;
//! - `noise_scaled = false`: scale the threshold with the depth noise model;
//! - `sigma_at_1m = 0.004`: depth noise σ at 1 m, metres (σ(z) = sigma_at_1m · z²);
//! - `noise_sigmas = 3.0`: how many σ of the frame-to-frame difference a jump must exceed;
//! - `window_noise = false`: with `noise_scaled`, take σ of the reading the locator actually
//!   compares, the median of its window's `n` readings (σ(z) √(π / 2n), a quarter of one pixel's
//!   σ for a full 5×5 window), rather than one pixel's σ(z). One pixel's σ makes the threshold
//!   0.6 m at 6 m, so a person 0.5 m behind another never triggers.

use rotrack_core::registry::BuildContext;
use rotrack_core::{DepthNoise, DepthProbe, Error, OcclusionDetector, OcclusionVerdict, Result};
use serde::{Deserialize, Serialize};

/// Config of the `depth-jump` occlusion detector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthJumpConfig {
    /// The depth change that triggers, metres (the paper's 0.1 m).
    pub jump_m: f64,
    /// Whether a tracking point without depth (raw 0 or outside the image) triggers.
    pub trigger_on_no_depth: bool,
    /// Whether the threshold grows with the depth noise at the point's distance.
    pub noise_scaled: bool,
    /// Depth noise σ at 1 m, metres; σ(z) = `sigma_at_1m · z²`.
    pub sigma_at_1m: f64,
    /// How many σ of the frame-to-frame depth difference a change must exceed when `noise_scaled`.
    pub noise_sigmas: f64,
    /// With `noise_scaled`: the noise of a reading is that of the median of its window's readings
    /// ([`DepthNoise::median_sigma`]), not one pixel's.
    pub window_noise: bool,
}

impl Default for DepthJumpConfig {
    fn default() -> Self {
        DepthJumpConfig {
            jump_m: 0.1,
            trigger_on_no_depth: true,
            noise_scaled: false,
            sigma_at_1m: 0.004,
            noise_sigmas: 3.0,
            window_noise: false,
        }
    }
}

impl DepthJumpConfig {
    /// Checks that every number is finite and positive, naming the field otherwise.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("jump_m", self.jump_m),
            ("sigma_at_1m", self.sigma_at_1m),
            ("noise_sigmas", self.noise_sigmas),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(config_error(format!(
                    "`{name}` must be a positive number, got {v}"
                )));
            }
        }
        Ok(())
    }

    /// The depth-noise model: σ(z) = `sigma_at_1m · z²`.
    pub fn noise(&self) -> DepthNoise {
        DepthNoise {
            sigma_at_1m: self.sigma_at_1m,
        }
    }

    /// The trigger threshold for a point whose target depth is `z_m` metres (one pixel's
    /// reading; see [`Self::threshold_for`]).
    pub fn threshold_m(&self, z_m: f64) -> f64 {
        self.threshold_for(z_m, 1)
    }

    /// The trigger threshold for a reading that is the median of `samples` readings at a target
    /// depth of `z_m` metres: the difference of two such readings, `noise_sigmas` σ of it.
    pub fn threshold_for(&self, z_m: f64, samples: usize) -> f64 {
        if !self.noise_scaled {
            return self.jump_m;
        }
        let noise = self.noise();
        if self.window_noise {
            // The target's own depth relief (the anchor slides over a body) plus the noise.
            let sigma = noise.median_sigma(z_m, samples);
            return self.jump_m + self.noise_sigmas * std::f64::consts::SQRT_2 * sigma;
        }
        self.jump_m
            .max(self.noise_sigmas * std::f64::consts::SQRT_2 * noise.sigma(z_m))
    }
}

fn config_error(message: String) -> Error {
    // Role, kind and file are filled in by the registry's `BuildContext::build`.
    Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message,
    }
}

/// The paper's trigger: a depth jump above a (possibly noise-scaled) threshold, or no depth.
#[derive(Debug, Clone, Default)]
pub struct DepthJumpTrigger {
    config: DepthJumpConfig,
    triggers: u64,
}

impl DepthJumpTrigger {
    /// A trigger with a validated config.
    pub fn new(config: DepthJumpConfig) -> Result<Self> {
        config.validate()?;
        Ok(DepthJumpTrigger {
            config,
            triggers: 0,
        })
    }

    /// The config in use.
    pub fn config(&self) -> &DepthJumpConfig {
        &self.config
    }

    /// How many probes have triggered so far.
    pub fn triggers(&self) -> u64 {
        self.triggers
    }

    fn judge(&self, probe: &DepthProbe) -> OcclusionVerdict {
        match (probe.target_m, probe.current_m) {
            (_, None) if self.config.trigger_on_no_depth => OcclusionVerdict::NoDepth,
            (_, None) => OcclusionVerdict::Clear,
            // A first reading (new track, or after a frame without depth) has nothing to jump from.
            (None, Some(_)) => OcclusionVerdict::Clear,
            (Some(prev), Some(cur)) => {
                let change = cur - prev;
                if change.abs() > self.config.threshold_for(prev, probe.samples) {
                    OcclusionVerdict::DepthJump(change)
                } else {
                    OcclusionVerdict::Clear
                }
            }
        }
    }
}

impl OcclusionDetector for DepthJumpTrigger {
    fn check(&mut self, probe: &DepthProbe) -> OcclusionVerdict {
        let verdict = self.judge(probe);
        if verdict.is_triggered() {
            self.triggers += 1;
        }
        verdict
    }

    fn noise(&self) -> DepthNoise {
        self.config.noise()
    }
}

fn build_depth_jump(
    config: DepthJumpConfig,
    _: &BuildContext,
) -> Result<Box<dyn OcclusionDetector>> {
    Ok(Box::new(DepthJumpTrigger::new(config)?))
}

/// The stated range of every numeric option of [`DepthJumpConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const DEPTH_JUMP_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::real(
        "jump_m",
        rotrack_core::options::Interval::open_closed(0.0, 100.0),
    ),
    rotrack_core::options::Rule::real(
        "sigma_at_1m",
        rotrack_core::options::Interval::open_closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::real(
        "noise_sigmas",
        rotrack_core::options::Interval::open_closed(0.0, 100.0),
    ),
];

rotrack_core::register_component! {
    role: dyn OcclusionDetector,
    kind: "depth-jump",
    summary: "occluded when the tracking point's depth jumps by more than jump_m (optionally scaled with the z² depth noise) or reads 0",
    config: DepthJumpConfig,
    ranges: DEPTH_JUMP_RANGES,
    validate: DepthJumpConfig::validate,
    build: build_depth_jump,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

#[cfg(test)]
mod tests {
    use super::*;

    fn probe(prev: Option<f64>, cur: Option<f64>) -> DepthProbe {
        DepthProbe {
            track_id: 1,
            target_m: prev,
            current_m: cur,
            samples: 1,
            skip: false,
        }
    }

    #[test]
    fn triggers_on_a_jump_either_way_and_not_on_small_changes() {
        let mut t = DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap();
        assert_eq!(
            t.check(&probe(Some(3.0), Some(3.05))),
            OcclusionVerdict::Clear
        );
        assert_eq!(
            t.check(&probe(Some(3.0), Some(2.95))),
            OcclusionVerdict::Clear
        );
        match t.check(&probe(Some(3.0), Some(1.5))) {
            OcclusionVerdict::DepthJump(d) => assert!((d + 1.5).abs() < 1e-12),
            v => panic!("expected a jump, got {v:?}"),
        }
        assert!(
            matches!(t.check(&probe(Some(1.0), Some(1.2))), OcclusionVerdict::DepthJump(d) if d > 0.0)
        );
        assert_eq!(t.triggers(), 2);
    }

    #[test]
    fn no_depth_triggers_unless_disabled() {
        let mut t = DepthJumpTrigger::new(DepthJumpConfig::default()).unwrap();
        assert_eq!(t.check(&probe(Some(2.0), None)), OcclusionVerdict::NoDepth);
        assert_eq!(t.check(&probe(None, None)), OcclusionVerdict::NoDepth);
        assert_eq!(t.check(&probe(None, Some(2.0))), OcclusionVerdict::Clear);
        let cfg = DepthJumpConfig {
            trigger_on_no_depth: false,
            ..Default::default()
        };
        let mut t = DepthJumpTrigger::new(cfg).unwrap();
        assert_eq!(t.check(&probe(Some(2.0), None)), OcclusionVerdict::Clear);
    }

    #[test]
    fn noise_scaled_threshold_follows_z_squared() {
        let cfg = DepthJumpConfig {
            noise_scaled: true,
            ..Default::default()
        };
        // Near: the paper's 0.1 m floor.
        assert_eq!(cfg.threshold_m(1.0), 0.1);
        assert_eq!(cfg.threshold_m(2.0), 0.1);
        // Far: 3 * sqrt(2) * 0.004 * 16 = 0.2715 m at 4 m.
        assert!((cfg.threshold_m(4.0) - 3.0 * 2f64.sqrt() * 0.064).abs() < 1e-12);
        let mut t = DepthJumpTrigger::new(cfg).unwrap();
        assert_eq!(
            t.check(&probe(Some(4.0), Some(4.2))),
            OcclusionVerdict::Clear
        );
        assert!(t.check(&probe(Some(4.0), Some(3.0))).is_triggered());
    }

    /// Gaussian samples from a fixed-seed generator, so the rates below are reproducible.
    fn gaussian(rng: &mut rotrack_testkit::Lcg) -> f64 {
        // `unit` is in [0, 1): take 1 - u for the logarithm.
        let (a, b) = (1.0 - rng.unit(), rng.unit());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }

    fn false_trigger_rate(cfg: DepthJumpConfig, z: f64) -> f64 {
        let mut t = DepthJumpTrigger::new(cfg).unwrap();
        let mut s = rotrack_testkit::Lcg(42);
        let sigma = 0.004 * z * z;
        let n = 20_000;
        let mut prev = z + sigma * gaussian(&mut s);
        for _ in 0..n {
            let cur = z + sigma * gaussian(&mut s);
            t.check(&probe(Some(prev), Some(cur)));
            prev = cur;
        }
        t.triggers() as f64 / n as f64
    }

    #[test]
    fn fixed_threshold_false_triggers_at_range_and_scaled_does_not() {
        let fixed = DepthJumpConfig::default();
        let scaled = DepthJumpConfig {
            noise_scaled: true,
            ..Default::default()
        };
        // At 1 m the noise (4 mm) never reaches 0.1 m.
        assert_eq!(false_trigger_rate(fixed, 1.0), 0.0);
        // At 4 m the difference of two readings has σ = 90 mm: a fixed 0.1 m fires on ~27% of frames.
        let f4 = false_trigger_rate(fixed, 4.0);
        assert!(f4 > 0.2 && f4 < 0.35, "fixed 0.1 m at 4 m: {f4}");
        let s4 = false_trigger_rate(scaled, 4.0);
        assert!(s4 < 0.01, "noise-scaled at 4 m: {s4}");
    }

    #[test]
    fn registry_builds_it_and_rejects_bad_fields() {
        let ctx = BuildContext::new("occ.toml");
        let t: toml::Table = "kind = \"depth-jump\"\njump_m = 0.2".parse().unwrap();
        let mut d = ctx.build::<dyn OcclusionDetector>(&t, "occlusion").unwrap();
        assert_eq!(
            d.check(&probe(Some(2.0), Some(2.15))),
            OcclusionVerdict::Clear
        );
        let t: toml::Table = "kind = \"depth-jump\"\njump = 0.2".parse().unwrap();
        let msg = ctx
            .build::<dyn OcclusionDetector>(&t, "occlusion")
            .err()
            .unwrap()
            .to_string();
        assert!(
            msg.contains("jump") && msg.contains("occ.toml") && msg.contains("occlusion"),
            "{msg}"
        );
        let t: toml::Table = "kind = \"depth-jump\"\njump_m = -1.0".parse().unwrap();
        let msg = ctx
            .build::<dyn OcclusionDetector>(&t, "occlusion")
            .err()
            .unwrap()
            .to_string();
        assert!(msg.contains("jump_m") && msg.contains("occ.toml"), "{msg}");
    }
}
