//! Built-in components that need no plugin: the `none` smoother, the `none` motion compensator and
//! the `external` detector (detections passed in by the caller with each frame).

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::registry::BuildContext;
use crate::roles::{Detector, MotionCompensator, MotionInput, Smoother};
use crate::types::{Detection, Frame};
use crate::warp::Warp;

/// Config of the `none` components (no keys).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoConfig {}

/// A smoother that returns its input.
#[derive(Debug, Default)]
pub struct PassThrough;

impl Smoother for PassThrough {
    fn smooth(&mut self, sample: &[f64]) -> Vec<f64> {
        sample.to_vec()
    }
    fn reset(&mut self) {}
    fn delay(&self) -> usize {
        0
    }
    fn flush(&mut self) -> Vec<Vec<f64>> {
        Vec::new()
    }
}

/// A motion compensator that always returns the identity (a static camera).
#[derive(Debug, Default)]
pub struct NoMotion;

impl MotionCompensator for NoMotion {
    fn estimate(&mut self, _input: &MotionInput<'_>) -> Result<Warp> {
        Ok(Warp::IDENTITY)
    }
    fn needs_color(&self) -> bool {
        false
    }
    fn failures(&self) -> u64 {
        0
    }
}

/// The `external` detector: the caller passes each frame's detections to the pipeline
/// (`Pipeline::step_with_detections`, or the live tracker's `push_frame` with detections); asked
/// to detect by itself, it says so.
#[derive(Debug, Default)]
pub struct ExternalDetections;

impl Detector for ExternalDetections {
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>> {
        Err(crate::error::Error::frame(
            frame.index,
            "detector kind `external` takes its detections from the caller with each frame \
             (Pipeline::step_with_detections, or LiveTracker::push_frame with detections); \
             none were passed",
        ))
    }
    fn needs_color(&self) -> bool {
        false
    }
}

fn build_external(_: NoConfig, _: &BuildContext) -> Result<Box<dyn Detector>> {
    Ok(Box::new(ExternalDetections))
}

crate::register_component! {
    role: dyn Detector,
    kind: "external",
    summary: "detections passed in by the caller with each frame (a robot's own detector)",
    config: NoConfig,
    build: build_external,
}

fn build_pass_through(_: NoConfig, _: &BuildContext) -> Result<Box<dyn Smoother>> {
    Ok(Box::new(PassThrough))
}

fn build_no_motion(_: NoConfig, _: &BuildContext) -> Result<Box<dyn MotionCompensator>> {
    Ok(Box::new(NoMotion))
}

crate::register_component! {
    role: dyn Smoother,
    kind: "none",
    summary: "no smoothing: returns each sample unchanged",
    config: NoConfig,
    build: build_pass_through,
}

crate::register_component! {
    role: dyn MotionCompensator,
    kind: "none",
    summary: "no motion compensation: the identity warp on every frame",
    config: NoConfig,
    build: build_no_motion,
}

#[cfg(test)]
mod tests {
    use crate::error::Error;
    use crate::registry::{kinds, BuildContext};
    use crate::roles::Smoother;

    #[test]
    fn builds_none_smoother_and_rejects_unknowns() {
        let ctx = BuildContext::new("test.toml");
        let t: toml::Table = "kind = \"none\"".parse().unwrap();
        let mut s = ctx.build::<dyn Smoother>(&t, "motion.smoother").unwrap();
        assert_eq!(s.smooth(&[1.0, 2.0]), vec![1.0, 2.0]);

        let t: toml::Table = "kind = \"nope\"".parse().unwrap();
        let e = ctx
            .build::<dyn Smoother>(&t, "motion.smoother")
            .err()
            .unwrap();
        assert!(matches!(e, Error::UnknownKind { .. }));
        let msg = e.to_string();
        assert!(
            msg.contains("`nope`") && msg.contains("motion.smoother") && msg.contains("test.toml"),
            "{msg}"
        );
        assert!(msg.contains("none"), "{msg}");

        let t: toml::Table = "kind = \"none\"\nwindow = 3".parse().unwrap();
        let msg = ctx
            .build::<dyn Smoother>(&t, "motion.smoother")
            .err()
            .unwrap()
            .to_string();
        assert!(
            msg.contains("window") && msg.contains("motion.smoother") && msg.contains("test.toml"),
            "{msg}"
        );
        assert!(kinds("smoother").contains(&"none"));
    }

    #[test]
    fn expands_variables_and_rejects_unknown_ones() {
        let ctx = BuildContext::new("x.toml").with_var("sequence", "TUD-Campus");
        assert_eq!(ctx.expand("a/{sequence}/b").unwrap(), "a/TUD-Campus/b");
        assert!(ctx.expand("{nope}").is_err());
    }
}
