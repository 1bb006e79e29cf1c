//! # rotrack-motion-orb
//!
//! Camera motion compensation by ORB feature matching, as BoT-SORT's `tracker/gmc.py` (`orb`
//! method), in plain Rust: FAST-9 corners on the downscaled grayscale frame, with the image border
//! (2%) and every detection box masked out so moving objects do not vote; oriented by the intensity
//! centroid and described by rotated BRIEF (256 bits, our own Gaussian pair pattern); matched to
//! the previous frame's by Hamming distance with a ratio test among candidates within a quarter of
//! the image size; displacement outliers beyond 2.5 standard deviations dropped; and a RANSAC partial
//! affine (rotation, uniform scale, translation) fitted through the rest. The warp's translation is
//! scaled back to full resolution. The first frame, and any frame where estimation fails (too few
//! keypoints, matches or inliers), give the identity with a `tracing::warn!` and a count in
//! `failures()`.
//!
//! Motion kind `orb`. Config keys:
//!
//! | key | default | range | meaning |
//! |---|---|---|---|
//! | `downscale` | 2 | 1 to 32 | integer box downscale before estimation |
//! | `fast_threshold` | 20.0 | [0, 255] | FAST intensity threshold (gmc.py: 20) |
//! | `max_keypoints` | 1500 | 1 to 20000 | strongest keypoints kept per frame |
//! | `border` | 0.02 | [0, 0.5) | masked border, fraction of each side (gmc.py: 0.02) |
//! | `mask_detections` | true | | mask the detection boxes (gmc.py does) |
//! | `blur_ksize` | 7 | odd, 1 to 31 | Gaussian kernel of the descriptor's smoothing (ORB: 7) |
//! | `blur_sigma` | 2.0 | [0, 100] | its sigma, 0 = the default for the kernel (ORB: 2) |
//! | `ratio` | 0.9 | (0, 1] | ratio test: best distance below `ratio` times the second best (gmc.py: 0.9) |
//! | `max_distance` | 64 | 0 to 256 | largest Hamming distance of a match |
//! | `max_displacement` | 0.25 | (0, 1] | largest displacement of a match, fraction of width and height (gmc.py: 0.25) |
//! | `std_factor` | 2.5 | (0, 100] | displacements further than this many standard deviations from the mean are dropped (gmc.py: 2.5) |
//! | `ransac_threshold` | 3.0 | (0, 1000] | inlier reprojection error, downscaled pixels |
//! | `ransac_max_iters` | 2000 | 1 to 100000 | most RANSAC hypotheses |
//! | `ransac_confidence` | 0.99 | [0, 1] | RANSAC stopping confidence |
//! | `min_inliers` | 5 | 0 to 100000 | fewer RANSAC inliers is a failure |
//! | `seed` | 24301 | any | seed of the RANSAC sampler and of the BRIEF pattern |
//!
//! Every numeric option is checked when the compensator is built ([`OrbConfig::validate`]): a
//! value outside its range (NaN and infinities included) is a config error naming the key, the
//! value and the range. The upper bounds keep memory and time per frame bounded (a Gaussian kernel
//! of `blur_ksize` taps, matching at most `max_keypoints` keypoints against as many).

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

mod brief;
mod fast;

pub use brief::{hamming, Descriptor, Pattern, PATCH_RADIUS};
pub use fast::{detect, detect_into, Corner};

use rotrack_core::options::check_config;
use rotrack_core::registry::BuildContext;
use rotrack_core::{Affine2, MotionCompensator, Result};
use rotrack_imgproc::cmc::{AlignStep, FrameView, ImageCmc, MaskSpec};
use rotrack_imgproc::fit::{ransac, RansacConfig, WarpModel};
use rotrack_imgproc::options::{Interval, Rule};
use rotrack_imgproc::{filter, FeatureMask, GrayImage};
use serde::{Deserialize, Serialize};

/// The stated range of every numeric option of [`OrbConfig`] (checked by `rotrack check` and at
/// build; printed by `rotrack list`).
pub const ORB_RANGES: &[Rule] = &[
    Rule::int("downscale", 1, 32),
    Rule::real("fast_threshold", Interval::closed(0.0, 255.0)),
    Rule::int("max_keypoints", 1, 20_000),
    Rule::real("border", Interval::closed_open(0.0, 0.5)),
    Rule::odd("blur_ksize", 1, 31, false),
    Rule::real("blur_sigma", Interval::closed(0.0, 100.0)),
    Rule::real("ratio", Interval::open_closed(0.0, 1.0)),
    Rule::int("max_distance", 0, 256),
    Rule::real("max_displacement", Interval::open_closed(0.0, 1.0)),
    Rule::real("std_factor", Interval::open_closed(0.0, 100.0)),
    Rule::real("ransac_threshold", Interval::open_closed(0.0, 1000.0)),
    Rule::int("ransac_max_iters", 1, 100_000),
    Rule::real("ransac_confidence", Interval::closed(0.0, 1.0)),
    Rule::int("min_inliers", 0, 100_000),
];

/// Config of the `orb` motion compensator. The range of each numeric field is checked by
/// [`OrbConfig::validate`] when the compensator is built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrbConfig {
    /// Integer downscale factor applied before estimation, 1 to 32.
    pub downscale: u32,
    /// FAST intensity threshold, in [0, 255].
    pub fast_threshold: f64,
    /// Strongest keypoints kept per frame, 1 to 20000.
    pub max_keypoints: usize,
    /// Masked border, fraction of each side, in [0, 0.5).
    pub border: f64,
    /// Mask the detection boxes.
    pub mask_detections: bool,
    /// Gaussian kernel side of the descriptor smoothing, odd, 1 to 31.
    pub blur_ksize: usize,
    /// Gaussian sigma of the descriptor smoothing, 0 = the default for the kernel, in [0, 100].
    pub blur_sigma: f64,
    /// Lowe ratio test threshold, in (0, 1].
    pub ratio: f64,
    /// Largest Hamming distance of a match, 0 to 256.
    pub max_distance: u32,
    /// Largest match displacement, fraction of the image width and height, in (0, 1].
    pub max_displacement: f64,
    /// Displacement outlier cut, in standard deviations, in (0, 100].
    pub std_factor: f64,
    /// RANSAC inlier threshold, downscaled pixels, in (0, 1000].
    pub ransac_threshold: f64,
    /// Most RANSAC hypotheses, 1 to 100000.
    pub ransac_max_iters: usize,
    /// RANSAC stopping confidence, in [0, 1].
    pub ransac_confidence: f64,
    /// Fewer inliers than this is a failure (identity), 0 to 100000.
    pub min_inliers: usize,
    /// Seed of the RANSAC sampler and the BRIEF pattern (any).
    pub seed: u64,
}

impl Default for OrbConfig {
    fn default() -> Self {
        OrbConfig {
            downscale: 2,
            fast_threshold: 20.0,
            max_keypoints: 1500,
            border: 0.02,
            mask_detections: true,
            blur_ksize: 7,
            blur_sigma: 2.0,
            ratio: 0.9,
            max_distance: 64,
            max_displacement: 0.25,
            std_factor: 2.5,
            ransac_threshold: 3.0,
            ransac_max_iters: 2000,
            ransac_confidence: 0.99,
            min_inliers: 5,
            seed: 24301,
        }
    }
}

impl OrbConfig {
    /// Checks every numeric option against its range (see the field docs); the error names the
    /// key, the value and the range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        check_config(ORB_RANGES, self)
    }
}

/// Keypoints and descriptors of one frame.
#[derive(Debug, Clone, Default)]
pub struct Features {
    /// Keypoint positions, downscaled pixels.
    pub points: Vec<[f32; 2]>,
    /// One descriptor per keypoint.
    pub descriptors: Vec<Descriptor>,
}

/// The ORB step of the shared driver: FAST + rotated BRIEF features, matched to the previous
/// frame's.
pub struct Orb {
    cfg: OrbConfig,
    ransac: RansacConfig,
    pattern: Option<Pattern>,
    /// Per-frame buffers kept between frames: the FAST scores, the blur's intermediate rows and
    /// the smoothed image.
    score: Vec<f32>,
    blur_tmp: Vec<f32>,
    smooth: GrayImage,
}

/// ORB CMC: FAST + rotated BRIEF features matched to the previous frame's.
pub type OrbCompensator = ImageCmc<Orb>;

impl Orb {
    /// Detects and describes the features of a downscaled grayscale frame.
    pub fn features(&mut self, gray: &GrayImage, mask: Option<&FeatureMask>) -> Features {
        if self
            .pattern
            .as_ref()
            .is_none_or(|p| p.width() != gray.width)
        {
            self.pattern = Some(Pattern::new(gray.width, self.cfg.seed));
        }
        let Some(pattern) = self.pattern.as_ref() else {
            return Features::default();
        };
        let corners = detect_into(
            gray,
            self.cfg.fast_threshold as f32,
            PATCH_RADIUS + 1,
            mask,
            self.cfg.max_keypoints,
            &mut self.score,
        );
        let smooth = &mut self.smooth;
        filter::gaussian_blur_into(
            gray,
            self.cfg.blur_ksize,
            self.cfg.blur_sigma,
            &mut self.blur_tmp,
            smooth,
        );
        let mut f = Features {
            points: Vec::with_capacity(corners.len()),
            descriptors: Vec::with_capacity(corners.len()),
        };
        for c in &corners {
            let angle = pattern.orientation(gray, c.x, c.y);
            f.points.push([c.x as f32, c.y as f32]);
            f.descriptors
                .push(pattern.describe(smooth, c.x, c.y, angle));
        }
        f
    }

    /// Matched point pairs `(previous, current)`: nearest descriptor among current keypoints within
    /// the displacement window, kept when it passes the ratio test and the distance limit.
    pub fn match_features(
        &self,
        prev: &Features,
        cur: &Features,
        size: (usize, usize),
    ) -> (Vec<[f32; 2]>, Vec<[f32; 2]>) {
        #[cfg(target_arch = "x86_64")]
        {
            // The Hamming distances dominate; the baseline x86-64 target has no `popcnt`.
            #[target_feature(enable = "popcnt")]
            fn with_popcnt(
                orb: &Orb,
                prev: &Features,
                cur: &Features,
                size: (usize, usize),
            ) -> (Vec<[f32; 2]>, Vec<[f32; 2]>) {
                orb.match_body(prev, cur, size)
            }
            if rotrack_imgproc::simd::popcnt() {
                // SAFETY: the running CPU has the feature `with_popcnt` is compiled for.
                return unsafe { with_popcnt(self, prev, cur, size) };
            }
        }
        self.match_body(prev, cur, size)
    }

    /// [`Self::match_features`], inlined into each target-feature version.
    #[inline(always)]
    fn match_body(
        &self,
        prev: &Features,
        cur: &Features,
        size: (usize, usize),
    ) -> (Vec<[f32; 2]>, Vec<[f32; 2]>) {
        let (mx, my) = (
            self.cfg.max_displacement * size.0 as f64,
            self.cfg.max_displacement * size.1 as f64,
        );
        // The window test in f32: for an f32 `a`, `a as f64 >= m` exactly when `a >= ceil_f32(m)`.
        let (tx, ty) = (ceil_to_f32(mx), ceil_to_f32(my));
        // Bucket the current keypoints so each query only visits its displacement window: cells in
        // raster order, each cell's keypoints contiguous (in keypoint order), so a row of cells
        // is one contiguous run.
        const CELL: f32 = 16.0;
        let gw = (size.0 as f32 / CELL).ceil() as usize + 1;
        let gh = (size.1 as f32 / CELL).ceil() as usize + 1;
        let cell_of = |p: &[f32; 2]| {
            let (cx, cy) = ((p[0] / CELL) as usize, (p[1] / CELL) as usize);
            cy.min(gh - 1) * gw + cx.min(gw - 1)
        };
        let mut start = vec![0usize; gw * gh + 1];
        for p in &cur.points {
            start[cell_of(p) + 1] += 1;
        }
        for c in 0..gw * gh {
            start[c + 1] += start[c];
        }
        let n = cur.points.len();
        let (mut pts, mut descs, mut ids) = (vec![[0.0f32; 2]; n], vec![[0u64; 4]; n], vec![0; n]);
        let mut next = start.clone();
        for (j, (p, d)) in cur.points.iter().zip(&cur.descriptors).enumerate() {
            let c = cell_of(p);
            let k = next[c];
            next[c] += 1;
            (pts[k], descs[k], ids[k]) = (*p, *d, j);
        }
        let (mut src, mut dst) = (Vec::new(), Vec::new());
        for (p, d) in prev.points.iter().zip(&prev.descriptors) {
            let (x0, x1) = ((p[0] as f64 - mx).max(0.0), p[0] as f64 + mx);
            let (y0, y1) = ((p[1] as f64 - my).max(0.0), p[1] as f64 + my);
            let (cx0, cx1) = (
                (x0 as f32 / CELL) as usize,
                ((x1 as f32 / CELL) as usize).min(gw - 1),
            );
            let (cy0, cy1) = (
                (y0 as f32 / CELL) as usize,
                ((y1 as f32 / CELL) as usize).min(gh - 1),
            );
            let (mut best, mut second, mut best_j) = (u32::MAX, u32::MAX, usize::MAX);
            for cy in cy0..=cy1 {
                let run = start[cy * gw + cx0]..start[cy * gw + cx1 + 1];
                for ((q, e), &j) in pts[run.clone()]
                    .iter()
                    .zip(&descs[run.clone()])
                    .zip(&ids[run])
                {
                    if (q[0] - p[0]).abs() >= tx || (q[1] - p[1]).abs() >= ty {
                        continue;
                    }
                    let dist = hamming(d, e);
                    if dist < best || (dist == best && j < best_j) {
                        second = best;
                        best = dist;
                        best_j = j;
                    } else if dist < second {
                        second = dist;
                    }
                }
            }
            let passes_ratio = second == u32::MAX || (best as f64) < self.cfg.ratio * second as f64;
            if best_j != usize::MAX && best <= self.cfg.max_distance && passes_ratio {
                src.push(*p);
                dst.push(cur.points[best_j]);
            }
        }
        (src, dst)
    }

    /// Drops matches whose displacement is further than `std_factor` standard deviations from the
    /// mean in x or y (gmc.py's filter, made two-sided).
    fn drop_displacement_outliers(&self, src: &mut Vec<[f32; 2]>, dst: &mut Vec<[f32; 2]>) {
        let n = src.len();
        if n < 3 {
            return;
        }
        let disp: Vec<[f64; 2]> = src
            .iter()
            .zip(dst.iter())
            .map(|(p, q)| [(q[0] - p[0]) as f64, (q[1] - p[1]) as f64])
            .collect();
        let mut mean = [0.0; 2];
        for d in &disp {
            mean[0] += d[0] / n as f64;
            mean[1] += d[1] / n as f64;
        }
        let mut var = [0.0; 2];
        for d in &disp {
            var[0] += (d[0] - mean[0]).powi(2) / n as f64;
            var[1] += (d[1] - mean[1]).powi(2) / n as f64;
        }
        let lim = [
            self.cfg.std_factor * var[0].sqrt(),
            self.cfg.std_factor * var[1].sqrt(),
        ];
        let keep: Vec<bool> = disp
            .iter()
            .map(|d| (d[0] - mean[0]).abs() <= lim[0] && (d[1] - mean[1]).abs() <= lim[1])
            .collect();
        let mut k = keep.iter();
        src.retain(|_| *k.next().unwrap_or(&false));
        let mut k = keep.iter();
        dst.retain(|_| *k.next().unwrap_or(&false));
    }

    fn warp_from(
        &self,
        prev: &Features,
        cur: &Features,
        size: (usize, usize),
    ) -> std::result::Result<Affine2, String> {
        if prev.points.len() < self.cfg.min_inliers.max(2)
            || cur.points.len() < self.cfg.min_inliers.max(2)
        {
            return Err(format!(
                "too few keypoints ({} previous, {} current)",
                prev.points.len(),
                cur.points.len()
            ));
        }
        let (mut src, mut dst) = self.match_features(prev, cur, size);
        self.drop_displacement_outliers(&mut src, &mut dst);
        if src.len() < self.cfg.min_inliers.max(2) {
            return Err(format!("only {} matches", src.len()));
        }
        let fit = ransac(&src, &dst, WarpModel::PartialAffine, &self.ransac)
            .ok_or_else(|| format!("RANSAC found no model from {} matches", src.len()))?;
        if fit.num_inliers < self.cfg.min_inliers || !fit.warp.is_finite() {
            return Err(format!(
                "only {} RANSAC inliers of {} matches",
                fit.num_inliers,
                src.len()
            ));
        }
        Ok(fit.warp)
    }
}

/// The smallest `f32` not below `v`.
fn ceil_to_f32(v: f64) -> f32 {
    let t = v as f32;
    if (t as f64) < v {
        t.next_up()
    } else {
        t
    }
}

impl AlignStep for Orb {
    type Config = OrbConfig;
    type Prepared = (Features, (usize, usize));
    const NAME: &'static str = "motion orb";

    fn new(cfg: OrbConfig) -> std::result::Result<Self, String> {
        cfg.validate()?;
        Ok(Orb {
            ransac: RansacConfig {
                threshold: cfg.ransac_threshold,
                max_iters: cfg.ransac_max_iters,
                confidence: cfg.ransac_confidence,
                refine_iters: 10,
                seed: cfg.seed,
            },
            cfg,
            pattern: None,
            score: Vec::new(),
            blur_tmp: Vec::new(),
            smooth: GrayImage::zeros(0, 0),
        })
    }

    fn downscale(&self) -> usize {
        self.cfg.downscale as usize
    }

    fn mask_spec(&self) -> Option<MaskSpec> {
        Some(MaskSpec {
            border: self.cfg.border,
            detections: self.cfg.mask_detections,
        })
    }

    fn prepare(&mut self, gray: GrayImage, view: &FrameView<'_>) -> Self::Prepared {
        (self.features(&gray, view.mask), (gray.width, gray.height))
    }

    fn align(
        &mut self,
        prev: &Self::Prepared,
        cur: &Self::Prepared,
        _last: Option<&Affine2>,
    ) -> std::result::Result<Affine2, String> {
        self.warp_from(&prev.0, &cur.0, cur.1)
    }
}

fn build(cfg: OrbConfig, _ctx: &BuildContext) -> Result<Box<dyn MotionCompensator>> {
    Ok(Box::new(OrbCompensator::new(cfg)?))
}

rotrack_core::register_component! {
    role: dyn MotionCompensator,
    kind: "orb",
    summary: "camera motion from ORB features (FAST + rotated BRIEF) matched with a ratio test and a RANSAC partial affine",
    config: OrbConfig,
    ranges: ORB_RANGES,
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
        crate::eval::assert_config_conventions("ratio = 1.5", OrbCompensator::new);
    }

    #[test]
    fn numeric_options_out_of_range_are_refused_naming_table_key_value_and_range() {
        // A huge `blur_ksize` panicked (capacity overflow); the floats took NaN, inf and negatives.
        crate::eval::assert_out_of_range_refused(
            "orb",
            &[
                (
                    "blur_ksize = 9223372036854775807",
                    "blur_ksize",
                    "9223372036854775807",
                    "[1, 31]",
                ),
                ("blur_ksize = 33", "blur_ksize", "33", "[1, 31]"),
                ("fast_threshold = nan", "fast_threshold", "NaN", "[0, 255]"),
                ("fast_threshold = inf", "fast_threshold", "inf", "[0, 255]"),
                ("fast_threshold = -5.0", "fast_threshold", "-5", "[0, 255]"),
                ("blur_sigma = nan", "blur_sigma", "NaN", "[0, 100]"),
                ("blur_sigma = -2.0", "blur_sigma", "-2", "[0, 100]"),
                ("std_factor = nan", "std_factor", "NaN", "(0, 100]"),
                ("std_factor = -1.0", "std_factor", "-1", "(0, 100]"),
                (
                    "max_displacement = inf",
                    "max_displacement",
                    "inf",
                    "(0, 1]",
                ),
                (
                    "ransac_threshold = nan",
                    "ransac_threshold",
                    "NaN",
                    "(0, 1000]",
                ),
                (
                    "ransac_confidence = nan",
                    "ransac_confidence",
                    "NaN",
                    "[0, 1]",
                ),
                ("ratio = nan", "ratio", "NaN", "(0, 1]"),
                ("border = -0.1", "border", "-0.1", "[0, 0.5)"),
                (
                    "max_keypoints = 1000000000",
                    "max_keypoints",
                    "1000000000",
                    "[1, 20000]",
                ),
                ("max_distance = 1000", "max_distance", "1000", "[0, 256]"),
                (
                    "ransac_max_iters = 0",
                    "ransac_max_iters",
                    "0",
                    "[1, 100000]",
                ),
                ("downscale = 100", "downscale", "100", "[1, 32]"),
            ],
        );
        assert!(OrbConfig::default().validate().is_ok());
    }

    #[test]
    fn mutated_configs_never_panic() {
        let (built, refused) = crate::eval::assert_mutated_configs_never_panic("orb", 3000);
        eprintln!("orb: {built} mutated configs built and ran, {refused} refused");
        assert!(
            built > 300 && refused > 300,
            "{built} built, {refused} refused"
        );
    }
}
