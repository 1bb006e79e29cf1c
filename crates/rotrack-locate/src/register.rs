//! The `anchor` locator's registration: its factory, the stated ranges of its options, and the
//! [`link`] that keeps the registration in a binary.

use rotrack_core::registry::BuildContext;
use rotrack_core::{PointLocator, Result};

use crate::config::LocateConfig;
use crate::locator::TargetLocator;

fn build_anchor(config: LocateConfig, _: &BuildContext) -> Result<Box<dyn PointLocator>> {
    Ok(Box::new(TargetLocator::new(config)?))
}

/// The stated range of every numeric option of [`LocateConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const LOCATE_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::reals("anchor", rotrack_core::options::Interval::closed(0.0, 1.0)),
    rotrack_core::options::Rule::int("window_radius", 0, 1000),
    rotrack_core::options::Rule::int("hole_radius", 0, 1000),
    rotrack_core::options::Rule::int("min_valid", 0, 1_000_000),
    rotrack_core::options::Rule::real(
        "agree_m",
        rotrack_core::options::Interval::open_closed(0.0, 100.0),
    ),
    rotrack_core::options::Rule::real(
        "noise_sigmas",
        rotrack_core::options::Interval::closed(0.0, 100.0),
    ),
    rotrack_core::options::Rule::real(
        "reference_smoothing",
        rotrack_core::options::Interval::open_closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::int("retry_after", 0, 1_000_000),
    rotrack_core::options::Rule::int("confirm_behind", 0, 1_000_000),
    rotrack_core::options::Rule::real(
        "hidden_drift_m",
        rotrack_core::options::Interval::closed(0.0, 100.0),
    ),
    rotrack_core::options::Rule::real(
        "max_drift_m",
        rotrack_core::options::Interval::closed(0.0, 100.0),
    ),
    rotrack_core::options::Rule::int("reuse_mask_for", 0, 1_000_000),
    rotrack_core::options::Rule::int("min_interval", 0, 1_000_000),
    rotrack_core::options::Rule::int("max_hold", 0, 1_000_000),
    rotrack_core::options::Rule::real(
        "min_visible",
        rotrack_core::options::Interval::closed_open(0.0, 1.0),
    ),
    rotrack_core::options::Rule::int("max_failures", 0, 1_000_000),
    rotrack_core::options::Rule::int("mask_stride", 1, 64),
    rotrack_core::options::Rule::int("forget_after", 0, 1_000_000),
    rotrack_core::options::Rule::real(
        "target_height_m",
        rotrack_core::options::Interval::closed(0.0, 100.0),
    ),
    rotrack_core::options::Rule::real(
        "size_tolerance",
        rotrack_core::options::Interval::closed(0.0, 10.0),
    ),
    rotrack_core::options::Rule::real(
        "target_min_width_m",
        rotrack_core::options::Interval::closed(0.0, 100.0),
    ),
    rotrack_core::options::Rule::real(
        "body_relief_m",
        rotrack_core::options::Interval::closed(0.0, 10.0),
    ),
];

rotrack_core::register_component! {
    role: dyn PointLocator,
    kind: "anchor",
    summary: "the paper's 3D target point: the box anchor's depth, moved onto the unoccluded part of the target by the segmenter when the occlusion detector triggers",
    config: LocateConfig,
    ranges: LOCATE_RANGES,
    validate: LocateConfig::validate,
    build: build_anchor,
}

/// Referenced by the pipeline and the `rotrack` facade so that the linker keeps this crate's
/// registration.
pub fn link() {}
