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
//! | key | default | meaning |
//! |---|---|---|
//! | `downscale` | 2 | integer box downscale before estimation |
//! | `motion` | `"euclidean"` | `translation`, `euclidean` or `affine` |
//! | `levels` | 3 | pyramid levels (1 = no pyramid) |
//! | `max_iters` | 50 | most Gauss-Newton steps per level |
//! | `epsilon` | 1e-4 | stop a level when the parameter step is shorter |
//! | `blur_ksize` | 5 | Gaussian pre-blur kernel side, 0 = none (OpenCV's `gaussFiltSize`: 5) |
//! | `blur_sigma` | 0.0 | its sigma, 0 = OpenCV's default for the kernel |
//! | `margin` | 0.04 | template border left out, fraction of the shorter side |
//! | `mask_detections` | true | leave the previous frame's detection boxes out of the template |
//! | `min_correlation` | 0.3 | a final correlation below this is a failure |

mod align;

pub use align::{align, EccFailure, EccParams, EccResult, MotionModel};

use rotrack_core::registry::BuildContext;
use rotrack_core::{Affine2, MotionCompensator, Result};
use rotrack_imgproc::cmc::{AlignStep, FrameView, ImageCmc, MaskSpec};
use rotrack_imgproc::{filter, FeatureMask, GrayImage};
use serde::{Deserialize, Serialize};

/// Config of the `ecc` motion compensator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EccConfig {
    /// Integer downscale factor applied before estimation.
    pub downscale: u32,
    /// The warp family.
    pub motion: MotionModel,
    /// Pyramid levels, 1 = no pyramid.
    pub levels: usize,
    /// Most Gauss-Newton steps per level.
    pub max_iters: usize,
    /// Stop a level when the parameter step is shorter than this.
    pub epsilon: f64,
    /// Gaussian pre-blur kernel side (odd), 0 = none.
    pub blur_ksize: usize,
    /// Gaussian pre-blur sigma, 0 = the default for the kernel.
    pub blur_sigma: f64,
    /// Template border left out, fraction of the shorter side.
    pub margin: f64,
    /// Leave the previous frame's detection boxes out of the template.
    pub mask_detections: bool,
    /// A final correlation below this is a failure.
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
    fn validate(&self) -> std::result::Result<(), String> {
        if self.downscale == 0 || self.levels == 0 || self.max_iters == 0 {
            return Err("`downscale`, `levels` and `max_iters` must be at least 1".into());
        }
        if self.blur_ksize != 0 && self.blur_ksize.is_multiple_of(2) {
            return Err(format!(
                "`blur_ksize` must be odd or 0, got {}",
                self.blur_ksize
            ));
        }
        if !(0.0..0.4).contains(&self.margin) {
            return Err(format!("`margin` must be in [0, 0.4), got {}", self.margin));
        }
        if self.epsilon.is_nan() || self.epsilon <= 0.0 {
            return Err("`epsilon` must be positive".into());
        }
        Ok(())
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
    build: build,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

// The plugins' test and bench harness (not part of any library).
#[cfg(test)]
#[path = "../../../crates/rotrack-imgproc/benches/support/eval.rs"]
mod eval;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_rejects_unknown_keys_and_bad_values() {
        crate::eval::assert_config_conventions("blur_ksize = 4", EccCompensator::new);
    }
}
