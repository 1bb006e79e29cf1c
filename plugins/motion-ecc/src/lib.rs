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
use rotrack_core::{Affine2, Detection, Error, MotionCompensator, MotionInput, Result, Warp};
use rotrack_imgproc::{filter, frame_gray, rescale_warp, FeatureMask, GrayImage};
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

struct Previous {
    pyramid: Vec<GrayImage>,
    detections: Vec<Detection>,
}

/// ECC CMC: the previous frame aligned to the current one.
pub struct EccCompensator {
    cfg: EccConfig,
    previous: Option<Previous>,
    failures: u64,
}

impl EccCompensator {
    /// A compensator with the given config (checked).
    pub fn new(cfg: EccConfig) -> Result<Self> {
        cfg.validate().map_err(|message| Error::Config {
            role: String::new(),
            kind: String::new(),
            source_name: String::new(),
            message,
        })?;
        Ok(EccCompensator {
            cfg,
            previous: None,
            failures: 0,
        })
    }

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
        prev: &Previous,
        current: &[GrayImage],
    ) -> std::result::Result<Affine2, String> {
        let ds = self.cfg.downscale as f64;
        let masks: Vec<Option<FeatureMask>> = prev
            .pyramid
            .iter()
            .enumerate()
            .map(|(l, img)| {
                (self.cfg.mask_detections && !prev.detections.is_empty()).then(|| {
                    FeatureMask::for_frame(
                        img.width,
                        img.height,
                        0.0,
                        &prev.detections,
                        ds * (1u32 << l) as f64,
                    )
                })
            })
            .collect();
        let params = EccParams {
            model: self.cfg.motion,
            max_iters: self.cfg.max_iters,
            epsilon: self.cfg.epsilon,
        };
        let r = align(
            &prev.pyramid,
            current,
            &masks,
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

impl MotionCompensator for EccCompensator {
    fn estimate(&mut self, input: &MotionInput<'_>) -> Result<Warp> {
        let ds = self.cfg.downscale as usize;
        let gray = frame_gray(input, ds, "motion ecc")?;
        let pyramid = self.pyramid(gray);
        let previous = self.previous.take();
        let warp = match &previous {
            None => Warp::IDENTITY,
            Some(prev)
                if (prev.pyramid[0].width, prev.pyramid[0].height)
                    != (pyramid[0].width, pyramid[0].height) =>
            {
                return Err(Error::frame(
                    input.frame.index,
                    "motion ecc: frame size differs from the previous frame",
                ))
            }
            Some(prev) => match self.warp_from(prev, &pyramid) {
                Ok(w) => Warp::Affine(rescale_warp(&w, ds as f64)),
                Err(why) => {
                    self.failures += 1;
                    tracing::warn!(
                        frame = input.frame.index,
                        "motion ecc: {why}; using the identity"
                    );
                    Warp::IDENTITY
                }
            },
        };
        self.previous = Some(Previous {
            pyramid,
            detections: input.detections.to_vec(),
        });
        Ok(warp)
    }

    fn needs_color(&self) -> bool {
        true
    }

    fn failures(&self) -> u64 {
        self.failures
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_rejects_unknown_keys_and_bad_values() {
        rotrack_imgproc::eval::assert_config_conventions("blur_ksize = 4", EccCompensator::new);
    }
}
