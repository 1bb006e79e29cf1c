//! # rotrack-motion-ecc
//!
//! Camera motion compensation by ECC image alignment (Evangelidis and Psarakis 2008, the `ecc`
//! method of BoT-SORT's `tracker/gmc.py`), in plain Rust: the previous frame is the template, the
//! current frame the input, and the enhanced correlation coefficient between them is maximised by
//! Gauss-Newton steps over a translation, euclidean (default) or affine warp, coarse to fine over a
//! Gaussian pyramid. Frames are converted to grayscale, downscaled and optionally Gaussian blurred
//! first; the translation is scaled back to full resolution; the previous frame is replaced every
//! frame (the original gmc.py never updates it, see `testdata/README.md`). Detection boxes of the
//! previous frame can be left out of the template so moving objects do not pull the estimate. The
//! first frame, and any frame where alignment fails (flat template, divergence), give the identity
//! with a `tracing::warn!` and a count in `failures()`.
//!
//! Motion kind `ecc`. Config keys:
//!
//! | key | default | range | meaning |
//! |---|---|---|---|
//! | `downscale` | 2 | 1 to 32 | integer box downscale before estimation |
//! | `motion` | `"euclidean"` | | `translation`, `euclidean` or `affine` |
//! | `levels` | 3 | 1 to 8 | pyramid levels (1 = no pyramid) |
//! | `max_iters` | 50 | 1 to 1000 | most Gauss-Newton steps per level |
//! | `epsilon` | 1e-4 | (0, 10] | stop a level when the parameter step is shorter |
//! | `blur_ksize` | 5 | 0 or odd, 1 to 31 | Gaussian pre-blur kernel side, 0 = none (OpenCV's `gaussFiltSize`: 5) |
//! | `blur_sigma` | 0.0 | [0, 100] | its sigma, 0 = OpenCV's default for the kernel |
//! | `margin` | 0.04 | [0, 0.4) | template border left out, fraction of the shorter side |
//! | `mask_detections` | true | | leave the previous frame's detection boxes out of the template |
//! | `min_correlation` | 0.3 | [0, 1] | a final correlation below this is a failure |
//!
//! Every numeric option is checked when the compensator is built ([`EccConfig::validate`]): a
//! value outside its range (NaN and infinities included) is a config error naming the key, the
//! value and the range. The upper bounds keep memory and time per frame bounded (a Gaussian kernel
//! of `blur_ksize` taps, at most `levels max_iters` image-sized steps).

mod align;

pub use align::{align, EccFailure, EccParams, EccResult, MotionModel};

use rotrack_core::options::check_config;
use rotrack_core::registry::BuildContext;
use rotrack_core::{Affine2, MotionCompensator, Result};
use rotrack_imgproc::cmc::{AlignStep, FrameView, ImageCmc, MaskSpec};
use rotrack_imgproc::options::{Interval, Rule};
use rotrack_imgproc::{filter, FeatureMask, GrayImage};
use serde::{Deserialize, Serialize};

/// The stated range of every numeric option of [`EccConfig`] (checked by `rotrack check` and at
/// build; printed by `rotrack list`).
pub const ECC_RANGES: &[Rule] = &[
    Rule::int("downscale", 1, 32),
    Rule::int("levels", 1, 8),
    Rule::int("max_iters", 1, 1000),
    Rule::real("epsilon", Interval::open_closed(0.0, 10.0)),
    Rule::odd("blur_ksize", 1, 31, true),
    Rule::real("blur_sigma", Interval::closed(0.0, 100.0)),
    Rule::real("margin", Interval::closed_open(0.0, 0.4)),
    Rule::real("min_correlation", Interval::closed(0.0, 1.0)),
];

/// Config of the `ecc` motion compensator. The range of each numeric field is checked by
/// [`EccConfig::validate`] when the compensator is built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EccConfig {
    /// Integer downscale factor applied before estimation, 1 to 32.
    pub downscale: u32,
    /// The warp family.
    pub motion: MotionModel,
    /// Pyramid levels, 1 = no pyramid, at most 8.
    pub levels: usize,
    /// Most Gauss-Newton steps per level, 1 to 1000.
    pub max_iters: usize,
    /// Stop a level when the parameter step is shorter than this, in (0, 10].
    pub epsilon: f64,
    /// Gaussian pre-blur kernel side, odd, 1 to 31; 0 (or 1) = none.
    pub blur_ksize: usize,
    /// Gaussian pre-blur sigma, 0 = the default for the kernel, in [0, 100].
    pub blur_sigma: f64,
    /// Template border left out, fraction of the shorter side, in [0, 0.4).
    pub margin: f64,
    /// Leave the previous frame's detection boxes out of the template.
    pub mask_detections: bool,
    /// A final correlation below this is a failure, in [0, 1].
    pub min_correlation: f64,
}

impl Default for EccConfig {
    fn default() -> Self {
        EccConfig {
            downscale: 2,
            motion: MotionModel::Euclidean,
            levels: 3,
            max_iters: 50,
            epsilon: 1e-4,
            blur_ksize: 5,
            blur_sigma: 0.0,
            margin: 0.04,
            mask_detections: true,
            min_correlation: 0.3,
        }
    }
}

impl EccConfig {
    /// Checks every numeric option against its range (see the field docs); the error names the
    /// key, the value and the range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        check_config(ECC_RANGES, self)
    }
}

/// A frame prepared for alignment: its (blurred) pyramid and, when detections are masked, the mask
/// of each level (used when the frame is the template).
pub struct EccFrame {
    pyramid: Vec<GrayImage>,
    masks: Vec<Option<FeatureMask>>,
}

/// The ECC step of the shared driver: the previous frame aligned to the current one.
pub struct Ecc {
    cfg: EccConfig,
}

/// ECC CMC: the previous frame aligned to the current one.
pub type EccCompensator = ImageCmc<Ecc>;

impl Ecc {
    fn pyramid(&self, gray: GrayImage) -> Vec<GrayImage> {
        let blurred = if self.cfg.blur_ksize > 1 {
            filter::gaussian_blur(&gray, self.cfg.blur_ksize, self.cfg.blur_sigma)
        } else {
            gray
        };
        filter::pyramid(&blurred, self.cfg.levels, 16)
    }

    fn warp_from(
        &self,
        prev: &EccFrame,
        current: &[GrayImage],
    ) -> std::result::Result<Affine2, String> {
        let params = EccParams {
            model: self.cfg.motion,
            max_iters: self.cfg.max_iters,
            epsilon: self.cfg.epsilon,
        };
        let r = align(
            &prev.pyramid,
            current,
            &prev.masks,
            self.cfg.margin,
            Affine2::IDENTITY,
            &params,
        )
        .map_err(|e| e.to_string())?;
        if r.correlation < self.cfg.min_correlation {
            return Err(format!(
                "correlation {:.3} below `min_correlation` {}",
                r.correlation, self.cfg.min_correlation
            ));
        }
        Ok(r.warp)
    }
}

impl AlignStep for Ecc {
    type Config = EccConfig;
    type Prepared = EccFrame;
    const NAME: &'static str = "motion ecc";

    fn new(cfg: EccConfig) -> std::result::Result<Self, String> {
        cfg.validate()?;
        Ok(Ecc { cfg })
    }

    fn downscale(&self) -> usize {
        self.cfg.downscale as usize
    }

    /// None: the template's detection boxes are masked per pyramid level in [`Self::prepare`].
    fn mask_spec(&self) -> Option<MaskSpec> {
        None
    }

    fn prepare(&mut self, gray: GrayImage, view: &FrameView<'_>) -> EccFrame {
        let pyramid = self.pyramid(gray);
        let masks = pyramid
            .iter()
            .enumerate()
            .map(|(l, img)| {
                (self.cfg.mask_detections && !view.detections.is_empty())
                    .then(|| view.mask_for(img.width, img.height, 0.0, (1u32 << l) as f64))
            })
            .collect();
        EccFrame { pyramid, masks }
    }

    fn align(
        &mut self,
        prev: &EccFrame,
        cur: &EccFrame,
        _last: Option<&Affine2>,
    ) -> std::result::Result<Affine2, String> {
        self.warp_from(prev, &cur.pyramid)
    }
}

fn build(cfg: EccConfig, _ctx: &BuildContext) -> Result<Box<dyn MotionCompensator>> {
    Ok(Box::new(EccCompensator::new(cfg)?))
}

rotrack_core::register_component! {
    role: dyn MotionCompensator,
    kind: "ecc",
    summary: "camera motion from ECC image alignment (euclidean, affine or translation), coarse to fine",
    config: EccConfig,
    ranges: ECC_RANGES,
    build: build,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

// The plugins' test and bench harness (the dev-only test kit).
#[cfg(test)]
use rotrack_testkit::eval;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_rejects_unknown_keys_and_bad_values() {
        crate::eval::assert_config_conventions("blur_ksize = 4", EccCompensator::new);
    }

    #[test]
    fn numeric_options_out_of_range_are_refused_naming_table_key_value_and_range() {
        // A huge `blur_ksize` panicked (capacity overflow); the floats took NaN, inf and negatives.
        crate::eval::assert_out_of_range_refused(
            "ecc",
            &[
                (
                    "blur_ksize = 9223372036854775807",
                    "blur_ksize",
                    "9223372036854775807",
                    "[1, 31] or 0",
                ),
                ("blur_ksize = 33", "blur_ksize", "33", "[1, 31] or 0"),
                ("epsilon = nan", "epsilon", "NaN", "(0, 10]"),
                ("epsilon = inf", "epsilon", "inf", "(0, 10]"),
                ("epsilon = -1.0", "epsilon", "-1", "(0, 10]"),
                ("min_correlation = nan", "min_correlation", "NaN", "[0, 1]"),
                (
                    "min_correlation = -inf",
                    "min_correlation",
                    "-inf",
                    "[0, 1]",
                ),
                (
                    "min_correlation = -0.5",
                    "min_correlation",
                    "-0.5",
                    "[0, 1]",
                ),
                ("blur_sigma = nan", "blur_sigma", "NaN", "[0, 100]"),
                ("blur_sigma = inf", "blur_sigma", "inf", "[0, 100]"),
                ("blur_sigma = -2.0", "blur_sigma", "-2", "[0, 100]"),
                ("margin = nan", "margin", "NaN", "[0, 0.4)"),
                ("levels = 1000", "levels", "1000", "[1, 8]"),
                (
                    "max_iters = 1000000000",
                    "max_iters",
                    "1000000000",
                    "[1, 1000]",
                ),
                ("downscale = 0", "downscale", "0", "[1, 32]"),
            ],
        );
        assert!(EccConfig::default().validate().is_ok());
    }

    #[test]
    fn mutated_configs_never_panic() {
        let (built, refused) = crate::eval::assert_mutated_configs_never_panic("ecc", 3000);
        eprintln!("ecc: {built} mutated configs built and ran, {refused} refused");
        assert!(
            built > 300 && refused > 300,
            "{built} built, {refused} refused"
        );
    }
}
