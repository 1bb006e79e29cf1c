//! # rotrack-locate
//!
//! Occlusion-resistant 3D target points, the second and third ideas of the ROTrack paper (locate
//! kind `anchor`, the `[locate]` table): each track's tracking point starts at its box anchor (the
//! centre by default) and its 3D position comes from the aligned depth image (read robustly: the
//! median of a small window, zeros ignored) deprojected with the colour intrinsics. When the
//! occlusion detector triggers (the point's depth jumps or vanishes), the track's box goes to the
//! segmenter as a prompt, an unoccluded mask pixel with a depth consistent with the target becomes
//! the point, and its offset from the anchor is kept for later frames (no segmentation there) until
//! the anchor's depth agrees with the point's again. Segmentation therefore runs only on trigger
//! frames, and all prompts of one frame go in one call so that a model's image embedding is
//! computed once.
//!
//! [`TargetLocator`] implements the [`PointLocator`](rotrack_core::PointLocator) role; the pipeline
//! (`rotrack-pipeline`) runs its stages in order with the occlusion detector and the segmenter
//! between them. Modules: [`config`] (the `[locate]` keys), `state` (the per-track state machine's
//! state), `locator` (the three stages: probe, and the glue of request and resolve), `decide` (the
//! request stage: an untriggered reading, or the occlusion policy), `policy` (the policy's named
//! rules: hold limit, behind, reuse, min_visible, in flight, interval and back-off), `resolve` (a
//! point from a mask), `mask` (mask geometry), `layer` (a box's depth layers, for new tracks),
//! `size` (the size prior), `pixels` (anchor and offset geometry), `register` (the registration),
//! [`points`] (the points CSV written beside the MOT results), [`mask_file`] (the masks CSV written
//! beside them when a run segmented).
//!
//! `[locate]` keys and defaults (see [`LocateConfig`] for each one's meaning): `anchor = [0.5, 0.5]`
//! (the default tracking point as fractions of the box; the paper's box centre),
//! `deproject_at_anchor = true` (a kept-offset or new-mask point gives the depth, the anchor's ray
//! the direction, so a pixel on the legs does not move the 3D point down by the offset),
//! `window_radius = 2`, `hole_radius = 6`, `min_valid = 3`, `agree_m = 0.15`, `noise_sigmas = 2.0`
//! (two depths agree within `agree_m + noise_sigmas · σ(z)`, σ(z) the occlusion detector's depth
//! noise), `reference_smoothing = 0.5`, `hold = true` (a hidden target keeps its last depth, source
//! `held`), `confirm_behind = 3`, `hidden_drift_m = 0.03` and `max_drift_m = 1.0` (the tolerance
//! grows while a target is hidden), `reuse_mask_for = 45` (a lost point is looked for inside the
//! last mask first), `min_visible = 0.05` (no segmentation when less of the box reads the target's
//! depth), `min_interval = 5`, `retry_after = 15` (doubling after each failure), `max_hold = 30`,
//! `max_failures = 3`, `background_point = true`, `scale_offset = true`, `mask_stride = 2`,
//! `forget_after = 10`; the size prior `target_height_m = 0` (off; 1.75 for people),
//! `size_tolerance = 0.25` and `target_min_width_m = 0` (off; 0.15 for people), with which a new
//! track starts on its box's most likely depth layer (module `layer`: share of the box, not
//! continued beyond it, fit to the prior) when the anchor does not settle it (a layer within the
//! sum of the two tolerances of the anchor's reading is not another surface); `body_relief_m = 0`
//! (0.05 for people: a point read off the anchor reports its depth that much nearer, as the
//! anchor's surface).
//!
//! Rules without keys: with the size prior on, an anchor inside another track's box that reads
//! that track's depth, when that depth is nearer than this target's and closer to the reading, is
//! on that person (two people a few decimetres apart, within the trigger's threshold of each
//! other): the target then takes the depth of the part of its box outside the other's box
//! (source `depth-layer`), or is hidden. A triggered reading within the agreement tolerance of
//! the target's depth is trusted once it has been steady for `confirm_behind` frames, as a reading
//! behind it is. A box that overlaps its previous frame's by less than half has jumped to another
//! detection: the point forgets its depth, offset and mask and starts over.

pub mod config;
mod decide;
mod layer;
mod locator;
mod mask;
pub mod mask_file;
mod pixels;
pub mod points;
mod policy;
mod register;
mod resolve;
mod size;
mod state;

#[cfg(test)]
mod tests;

pub use config::{Interim, LocateConfig, Targets};
pub use locator::TargetLocator;
pub use mask_file::{read_masks_csv, write_masks_csv, MASKS_HEADER};
pub use points::{
    format_point_row, read_points_csv, write_points_csv, PointRow, PointsWriter, POINTS_HEADER,
    POINTS_HEADER_V1,
};
pub use register::{link, LOCATE_RANGES};
pub use rotrack_core::LocateStats;
