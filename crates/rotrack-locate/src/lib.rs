//! # rotrack-locate
//!
//! Occlusion-resistant 3D target points, the second and third ideas of the ROTrack paper: each
//! track's tracking point starts at its box centre and its 3D position comes from the aligned depth
//! image (read robustly: the median of a small window, zeros ignored) deprojected with the colour
//! intrinsics. When an [`OcclusionDetector`](rotrack_core::OcclusionDetector) triggers (the point's
//! depth jumps or vanishes), a [`Segmenter`](rotrack_core::Segmenter) is run with the track's box as
//! prompt, an unoccluded mask pixel with a depth consistent with the target becomes the point, and its
//! offset from the box centre is kept for later frames (no segmentation there) until the centre's depth
//! agrees with the point's again. Segmentation therefore runs only on trigger frames, and all prompts of
//! one frame go in one call so that a model's image embedding is computed once.
//!
//! The pipeline builds a [`TargetLocator`] with [`TargetLocator::from_tables`] from the optional
//! `[locate]`, `[occlusion]` and `[segmenter]` tables and calls [`TargetLocator::locate`] once per frame
//! after tracking; [`write_points_csv`] writes the points beside the MOT results.
//!
//! `[locate]` keys and defaults (see [`LocateConfig`] for each one's meaning): `anchor = [0.5, 0.5]`
//! (the default tracking point as fractions of the box; the paper's box centre),
//! `deproject_at_anchor = true` (a kept-offset or new-mask point gives the depth, the anchor's ray
//! the direction, so a pixel on the legs does not move the 3D point down by the offset),
//! `window_radius = 2`, `hole_radius = 6`, `min_valid = 3`, `agree_m = 0.15`,
//! `noise_sigma_at_1m = 0.004`, `noise_sigmas = 2.0` (two depths agree within
//! `agree_m + noise_sigmas * noise_sigma_at_1m * z²`), `reference_smoothing = 0.5`, `hold = true`
//! (a hidden target keeps its last depth, source `held`), `confirm_behind = 3`,
//! `hidden_drift_m = 0.03` and `max_drift_m = 1.0` (the tolerance grows while a target is hidden),
//! `reuse_mask_for = 45` (a lost point is looked for inside the last mask first),
//! `min_visible = 0.05` (no segmentation when less of the box reads the target's depth),
//! `min_interval = 5`, `retry_after = 15` (doubling after each failure) and `max_failures = 3`,
//! `background_point = true`, `scale_offset = true`, `mask_stride = 2`, `forget_after = 10`.

pub mod depth;
pub mod locator;
pub mod points;

pub use depth::{deproject, sample_depth};
pub use locator::{LocateConfig, LocateStats, TargetLocator};
pub use points::{format_point_row, write_points_csv, POINTS_HEADER};

use rotrack_core::registry::{parse_config, BuildContext};
use rotrack_core::{Error, OcclusionDetector, Result, Segmenter};

impl TargetLocator {
    /// Builds a locator from the pipeline's config tables; `None` when there is no `[locate]` and
    /// no `[occlusion]` table (the stage is off).
    ///
    /// `[occlusion]` without `[segmenter]` counts triggers but keeps the centre (the baseline
    /// without occlusion handling); `[segmenter]` without `[occlusion]` is an error, since nothing
    /// would ever run it.
    pub fn from_tables(
        ctx: &BuildContext,
        locate: Option<&toml::Table>,
        occlusion: Option<&toml::Table>,
        segmenter: Option<&toml::Table>,
    ) -> Result<Option<TargetLocator>> {
        if locate.is_none() && occlusion.is_none() {
            if segmenter.is_some() {
                return Err(Error::Config {
                    role: "segmenter".into(),
                    kind: String::new(),
                    source_name: ctx.source.clone(),
                    message: "a [segmenter] needs an [occlusion] table to trigger it".into(),
                });
            }
            return Ok(None);
        }
        let config: LocateConfig = match locate {
            Some(t) => parse_config(t).map_err(|e| match e {
                Error::Config { message, .. } => Error::Config {
                    role: "locate".into(),
                    kind: "locate".into(),
                    source_name: ctx.source.clone(),
                    message,
                },
                other => other,
            })?,
            None => LocateConfig::default(),
        };
        let occlusion = ctx.build_optional::<dyn OcclusionDetector>(occlusion, "occlusion")?;
        if occlusion.is_none() && segmenter.is_some() {
            return Err(Error::Config {
                role: "segmenter".into(),
                kind: String::new(),
                source_name: ctx.source.clone(),
                message: "a [segmenter] needs an [occlusion] table to trigger it".into(),
            });
        }
        let segmenter = ctx.build_optional::<dyn Segmenter>(segmenter, "segmenter")?;
        TargetLocator::new(config, occlusion, segmenter)
            .map(Some)
            .map_err(|e| match e {
                Error::Config {
                    role,
                    kind,
                    message,
                    ..
                } => Error::Config {
                    role,
                    kind,
                    source_name: ctx.source.clone(),
                    message,
                },
                other => other,
            })
    }
}
