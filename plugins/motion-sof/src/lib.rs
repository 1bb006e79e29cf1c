//! # rotrack-motion-sof
//!
//! Camera motion compensation by sparse optical flow, BoT-SORT's default CMC method
//! (`tracker/gmc.py`, `sparseOptFlow`), in plain Rust: Shi-Tomasi corners (good features to track)
//! on the previous frame, tracked into the current frame with pyramidal Lucas-Kanade (Bouguet), and a
//! RANSAC partial affine (rotation, uniform scale, translation) through the tracked pairs. Frames are
//! converted to grayscale and downscaled first; the warp's translation is scaled back to full
//! resolution. The first frame, and any frame where estimation fails (too few tracked corners or
//! RANSAC inliers), give the identity with a `tracing::warn!` and a count in `failures()`.
//!
//! Motion kind `sof`. Config keys (defaults are BoT-SORT's and OpenCV's):
//!
//! | key | default | range | meaning |
//! |---|---|---|---|
//! | `downscale` | 2 | 1 to 32 | integer box downscale before estimation |
//! | `max_corners` | 1000 | 1 to 20000 | most corners per frame |
//! | `quality_level` | 0.01 | [0, 1) | corners weaker than this fraction of the best are dropped |
//! | `min_distance` | 1.0 | [0, 1000] | smallest distance between corners, downscaled pixels |
//! | `block_size` | 3 | odd, 1 to 31 | structure tensor box side |
//! | `mask_detections` | true | | exclude detection boxes and a 2% border from corners (gmc.py masks them for ORB only; masking here cuts the SYNTH-640 error from 0.25 to 0.10 px) |
//! | `win_size` | 21 | odd, 3 to 101 | Lucas-Kanade window side |
//! | `max_level` | 3 | 0 to 8 | pyramid levels above the base |
//! | `max_iters` | 30 | 1 to 1000 | Lucas-Kanade steps per level |
//! | `epsilon` | 0.01 | [0, 10] | Lucas-Kanade step length to stop at |
//! | `min_eigen` | 0.001 | [0, 1e6] | smallest mean per-pixel min eigenvalue of a trackable window |
//! | `predict` | true | | start each corner's search where the previous warp predicts it (OpenCV's `OPTFLOW_USE_INITIAL_FLOW`) |
//! | `ransac_threshold` | 3.0 | (0, 1000] | inlier reprojection error, downscaled pixels |
//! | `ransac_max_iters` | 2000 | 1 to 100000 | most RANSAC hypotheses |
//! | `ransac_confidence` | 0.99 | [0, 1] | RANSAC stopping confidence |
//! | `min_inliers` | 5 | 0 to 100000 | fewer RANSAC inliers is a failure |
//! | `seed` | 24301 | any | RANSAC seed (runs are deterministic) |
//!
//! Every numeric option is checked when the compensator is built ([`SofConfig::validate`]): a
//! value outside its range (NaN and infinities included) is a config error naming the key, the
//! value and the range. The upper bounds keep memory and time per frame bounded: a pyramid level
//! holds `(w + 2 win_size + 4) (h + 2 win_size + 4)` floats three times, and a corner costs up to
//! `(max_level + 1) max_iters win_size²` operations.

pub use rotrack_imgproc::corners::{
    good_features, good_features_with, min_eigenvalues, CornerParams, CornerScratch,
};
pub use rotrack_imgproc::lk::{track, track_counted, LkParams, LkPyramid, LkStats};

use rotrack_core::options::check_config;
use rotrack_core::registry::BuildContext;
use rotrack_core::{Affine2, MotionCompensator, Result};
use rotrack_imgproc::cmc::{AlignStep, FrameView, ImageCmc, MaskSpec};
use rotrack_imgproc::fit::{ransac, RansacConfig, WarpModel};
use rotrack_imgproc::options::{Interval, Rule};
use rotrack_imgproc::GrayImage;
use serde::{Deserialize, Serialize};

/// The environment variable that turns on a diagnostic line per frame on stderr (`1`): corners,
/// tracked points, Lucas-Kanade steps, the wall time of each stage and the warp (off by default).
pub const DIAG_ENV: &str = "ROTRACK_SOF_DIAG";

/// The stated range of every numeric option of [`SofConfig`] (checked by `rotrack check` and at
/// build; printed by `rotrack list`).
pub const SOF_RANGES: &[Rule] = &[
    Rule::int("downscale", 1, 32),
    Rule::int("max_corners", 1, 20_000),
    Rule::real("quality_level", Interval::closed_open(0.0, 1.0)),
    Rule::real("min_distance", Interval::closed(0.0, 1000.0)),
    Rule::odd("block_size", 1, 31, false),
    Rule::odd("win_size", 3, 101, false),
    Rule::int("max_level", 0, 8),
    Rule::int("max_iters", 1, 1000),
    Rule::real("epsilon", Interval::closed(0.0, 10.0)),
    Rule::real("min_eigen", Interval::closed(0.0, 1e6)),
    Rule::real("ransac_threshold", Interval::open_closed(0.0, 1000.0)),
    Rule::int("ransac_max_iters", 1, 100_000),
    Rule::real("ransac_confidence", Interval::closed(0.0, 1.0)),
    Rule::int("min_inliers", 0, 100_000),
];

/// Config of the `sof` motion compensator. The range of each numeric field is checked by
/// [`SofConfig::validate`] when the compensator is built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SofConfig {
    /// Integer downscale factor applied before estimation, 1 to 32.
    pub downscale: u32,
    /// Most corners per frame, 1 to 20000.
    pub max_corners: usize,
    /// Corners weaker than this fraction of the strongest are dropped, in [0, 1).
    pub quality_level: f64,
    /// Smallest distance between corners, downscaled pixels, in [0, 1000].
    pub min_distance: f64,
    /// Side of the structure tensor box, odd, 1 to 31.
    pub block_size: usize,
    /// Exclude detection boxes and a 2% border from corner detection.
    pub mask_detections: bool,
    /// Lucas-Kanade window side, odd, 3 to 101.
    pub win_size: usize,
    /// Pyramid levels above the base image, 0 to 8.
    pub max_level: usize,
    /// Most Lucas-Kanade steps per level, 1 to 1000.
    pub max_iters: usize,
    /// Lucas-Kanade step length at which to stop, pixels, in [0, 10].
    pub epsilon: f64,
    /// Smallest mean per-pixel minimum eigenvalue of a trackable window, in [0, 1e6].
    pub min_eigen: f64,
    /// Start each corner's search where the previous frame's warp predicts it.
    pub predict: bool,
    /// RANSAC inlier threshold, downscaled pixels, in (0, 1000].
    pub ransac_threshold: f64,
    /// Most RANSAC hypotheses, 1 to 100000.
    pub ransac_max_iters: usize,
    /// RANSAC stopping confidence, in [0, 1].
    pub ransac_confidence: f64,
    /// Fewer inliers than this is a failure (identity), 0 to 100000.
    pub min_inliers: usize,
    /// RANSAC seed (any).
    pub seed: u64,
}

impl Default for SofConfig {
    fn default() -> Self {
        SofConfig {
            downscale: 2,
            max_corners: 1000,
            quality_level: 0.01,
            min_distance: 1.0,
            block_size: 3,
            mask_detections: true,
            win_size: 21,
            max_level: 3,
            max_iters: 30,
            epsilon: 0.01,
            min_eigen: 1e-3,
            predict: true,
            ransac_threshold: 3.0,
            ransac_max_iters: 2000,
            ransac_confidence: 0.99,
            min_inliers: 5,
            seed: 24301,
        }
    }
}

impl SofConfig {
    /// Checks every numeric option against its range (see the field docs); the error names the
    /// key, the value and the range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        check_config(SOF_RANGES, self)
    }
}

/// A frame prepared for tracking: its pyramid and its corners.
pub struct SofFrame {
    pyramid: LkPyramid,
    corners: Vec<[f32; 2]>,
}

/// The sparse flow step of the shared driver: corners of the previous frame tracked into this one.
pub struct SparseFlow {
    cfg: SofConfig,
    corner_params: CornerParams,
    lk_params: LkParams,
    ransac: RansacConfig,
    /// The pyramid of the frame before the previous one, whose buffers the next frame reuses.
    spare: Option<LkPyramid>,
    /// The corner detector's buffers, kept from frame to frame.
    corner_scratch: CornerScratch,
    /// Whether [`DIAG_ENV`] asks for a line per frame.
    diag: bool,
    /// The current frame's corner count and pyramid and corner times, microseconds (diagnostics).
    prepared_diag: (usize, f64, f64),
}

/// Sparse optical flow CMC: corners of the previous frame tracked into this one.
pub type SparseFlowCompensator = ImageCmc<SparseFlow>;

impl SparseFlow {
    /// The warp between the previous frame and `current` (downscaled pixels), or why there is none.
    fn warp_from(
        &self,
        prev: &SofFrame,
        current: &LkPyramid,
        motion: Option<&Affine2>,
    ) -> std::result::Result<Affine2, String> {
        // Constant camera motion: start each search where the last warp would put the corner.
        let guesses: Option<Vec<[f32; 2]>> = motion.filter(|_| self.cfg.predict).map(|w| {
            prev.corners
                .iter()
                .map(|p| {
                    let (x, y) = w.apply(p[0] as f64, p[1] as f64);
                    [x as f32, y as f32]
                })
                .collect()
        });
        let t0 = std::time::Instant::now();
        let (tracked, stats) = track_counted(
            &prev.pyramid,
            current,
            &prev.corners,
            guesses.as_deref(),
            &self.lk_params,
        );
        let track_us = t0.elapsed().as_secs_f64() * 1e6;
        let (mut src, mut dst) = (Vec::new(), Vec::new());
        for (p, q) in prev.corners.iter().zip(&tracked) {
            if let Some(q) = q {
                src.push(*p);
                dst.push(*q);
            }
        }
        if src.len() < self.cfg.min_inliers.max(2) {
            return Err(format!(
                "only {} of {} corners tracked",
                src.len(),
                prev.corners.len()
            ));
        }
        let t1 = std::time::Instant::now();
        let fit = ransac(&src, &dst, WarpModel::PartialAffine, &self.ransac);
        if self.diag {
            let (n, pyr_us, corner_us) = self.prepared_diag;
            eprintln!(
                "sof diag: prev corners {} tracked {} lk steps {} | this frame corners {n} | us: pyramid {pyr_us:.0} corners {corner_us:.0} track {track_us:.0} ransac {:.0} | warp {:?}",
                prev.corners.len(),
                src.len(),
                stats.steps,
                t1.elapsed().as_secs_f64() * 1e6,
                fit.as_ref().map(|f| f.warp.m)
            );
        }
        let fit =
            fit.ok_or_else(|| format!("RANSAC found no model from {} tracked corners", src.len()))?;
        if fit.num_inliers < self.cfg.min_inliers || !fit.warp.is_finite() {
            return Err(format!(
                "only {} RANSAC inliers of {} tracked corners",
                fit.num_inliers,
                src.len()
            ));
        }
        Ok(fit.warp)
    }
}

impl AlignStep for SparseFlow {
    type Config = SofConfig;
    type Prepared = SofFrame;
    const NAME: &'static str = "motion sof";

    fn new(cfg: SofConfig) -> std::result::Result<Self, String> {
        cfg.validate()?;
        Ok(SparseFlow {
            corner_params: CornerParams {
                max_corners: cfg.max_corners,
                quality_level: cfg.quality_level,
                min_distance: cfg.min_distance,
                block_size: cfg.block_size,
            },
            lk_params: LkParams {
                win_size: cfg.win_size,
                max_level: cfg.max_level,
                max_iters: cfg.max_iters,
                epsilon: cfg.epsilon as f32,
                min_eigen: cfg.min_eigen as f32,
            },
            ransac: RansacConfig {
                threshold: cfg.ransac_threshold,
                max_iters: cfg.ransac_max_iters,
                confidence: cfg.ransac_confidence,
                refine_iters: 10,
                seed: cfg.seed,
            },
            cfg,
            spare: None,
            corner_scratch: CornerScratch::default(),
            diag: std::env::var(DIAG_ENV).is_ok_and(|v| v == "1"),
            prepared_diag: (0, 0.0, 0.0),
        })
    }

    fn downscale(&self) -> usize {
        self.cfg.downscale as usize
    }

    fn mask_spec(&self) -> Option<MaskSpec> {
        self.cfg.mask_detections.then_some(MaskSpec {
            border: 0.02,
            detections: true,
        })
    }

    fn prepare(&mut self, gray: GrayImage, view: &FrameView<'_>) -> SofFrame {
        let t0 = std::time::Instant::now();
        let pyramid = LkPyramid::new_reusing(&gray, &self.lk_params, self.spare.take());
        let t1 = std::time::Instant::now();
        let corners = good_features_with(
            &gray,
            &self.corner_params,
            view.mask,
            &mut self.corner_scratch,
        );
        if self.diag {
            let us = |d: std::time::Duration| d.as_secs_f64() * 1e6;
            self.prepared_diag = (corners.len(), us(t1 - t0), us(t1.elapsed()));
        }
        SofFrame { pyramid, corners }
    }

    fn align(
        &mut self,
        prev: &SofFrame,
        cur: &SofFrame,
        last: Option<&Affine2>,
    ) -> std::result::Result<Affine2, String> {
        self.warp_from(prev, &cur.pyramid, last)
    }

    fn recycle(&mut self, old: SofFrame) {
        self.spare = Some(old.pyramid);
    }
}

fn build(cfg: SofConfig, _ctx: &BuildContext) -> Result<Box<dyn MotionCompensator>> {
    Ok(Box::new(SparseFlowCompensator::new(cfg)?))
}

rotrack_core::register_component! {
    role: dyn MotionCompensator,
    kind: "sof",
    summary: "camera motion from sparse optical flow: Shi-Tomasi corners, pyramidal Lucas-Kanade, RANSAC partial affine",
    config: SofConfig,
    ranges: SOF_RANGES,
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
        crate::eval::assert_config_conventions("win_size = 4", SparseFlowCompensator::new);
    }

    #[test]
    fn numeric_options_out_of_range_are_refused_naming_table_key_value_and_range() {
        // Each of these panicked (division by zero, capacity overflow), asked for 160 GB or hung.
        crate::eval::assert_out_of_range_refused(
            "sof",
            &[
                ("min_distance = nan", "min_distance", "NaN", "[0, 1000]"),
                (
                    "block_size = 9223372036854775807",
                    "block_size",
                    "9223372036854775807",
                    "[1, 31]",
                ),
                ("block_size = 100001", "block_size", "100001", "[1, 31]"),
                ("win_size = 100001", "win_size", "100001", "[3, 101]"),
                ("win_size = 1001", "win_size", "1001", "[3, 101]"),
                (
                    "max_iters = 1000000000",
                    "max_iters",
                    "1000000000",
                    "[1, 1000]",
                ),
                ("max_level = 100", "max_level", "100", "[0, 8]"),
                ("max_corners = 0", "max_corners", "0", "[1, 20000]"),
                ("min_eigen = nan", "min_eigen", "NaN", "[0, 1000000]"),
                ("min_eigen = -1.0", "min_eigen", "-1", "[0, 1000000]"),
                ("epsilon = inf", "epsilon", "inf", "[0, 10]"),
                ("quality_level = -inf", "quality_level", "-inf", "[0, 1)"),
                (
                    "ransac_threshold = 0.0",
                    "ransac_threshold",
                    "0",
                    "(0, 1000]",
                ),
                (
                    "ransac_confidence = 1.5",
                    "ransac_confidence",
                    "1.5",
                    "[0, 1]",
                ),
                (
                    "ransac_max_iters = 0",
                    "ransac_max_iters",
                    "0",
                    "[1, 100000]",
                ),
                (
                    "min_inliers = 1000000",
                    "min_inliers",
                    "1000000",
                    "[0, 100000]",
                ),
                ("downscale = 0", "downscale", "0", "[1, 32]"),
            ],
        );
        assert!(SofConfig::default().validate().is_ok());
    }

    #[test]
    fn mutated_configs_never_panic() {
        let (built, refused) = crate::eval::assert_mutated_configs_never_panic("sof", 3000);
        eprintln!("sof: {built} mutated configs built and ran, {refused} refused");
        assert!(
            built > 300 && refused > 300,
            "{built} built, {refused} refused"
        );
    }
}
