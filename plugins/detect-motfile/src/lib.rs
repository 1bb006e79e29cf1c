//! # rotrack-detect-motfile
//!
//! Detections read from a MOTChallenge `det.txt` (public detections, or the simulator's detector
//! output). Registered as detector kind `motfile`. The whole file is read and validated when the
//! component is built, so a malformed line fails before any frame runs.
//!
//! Config keys (defaults): `path = "{sequence_dir}/det/det.txt"` (variables: `{sequence}`,
//! `{sequence_dir}`), `min_score` (none: keep every row).

use rotrack_core::registry::BuildContext;
use rotrack_core::{Detection, Detector, Frame, Result};
use serde::{Deserialize, Serialize};

/// Config of the `motfile` detector.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotFileConfig {
    /// The det.txt file.
    pub path: String,
    /// Drop rows below this score.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_score: Option<f64>,
}

impl Default for MotFileConfig {
    fn default() -> Self {
        MotFileConfig {
            path: "{sequence_dir}/det/det.txt".into(),
            min_score: None,
        }
    }
}

/// Replays the rows of a det.txt: streamed frame by frame from the file (memory flat in the
/// sequence length; [`rotrack_mot::DetectionStream`]) or from lists given in code.
#[derive(Debug)]
pub struct MotFileDetector {
    source: Rows,
}

#[derive(Debug)]
enum Rows {
    Lists(Vec<Vec<Detection>>),
    File(Box<rotrack_mot::DetectionStream>),
}

impl MotFileDetector {
    /// A detector over per-frame detection lists (index 0 = frame 1).
    pub fn new(frames: Vec<Vec<Detection>>) -> Self {
        MotFileDetector {
            source: Rows::Lists(frames),
        }
    }

    /// A detector reading a det.txt as frames are asked for.
    pub fn from_stream(stream: rotrack_mot::DetectionStream) -> Self {
        MotFileDetector {
            source: Rows::File(Box::new(stream)),
        }
    }
}

impl Detector for MotFileDetector {
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>> {
        match &mut self.source {
            Rows::Lists(frames) => Ok(frame
                .index
                .checked_sub(1)
                .and_then(|i| frames.get(i as usize))
                .cloned()
                .unwrap_or_default()),
            Rows::File(stream) => stream.frame(frame.index),
        }
    }

    fn needs_color(&self) -> bool {
        false
    }
}

fn build(cfg: MotFileConfig, ctx: &BuildContext) -> Result<Box<dyn Detector>> {
    let path = ctx.path(&cfg.path)?;
    let seq_length = ctx.vars.get("seq_length").and_then(|s| s.parse().ok());
    if !path.exists() {
        // The usual case: a robot recording or a video, which has no detections file.
        return Err(rotrack_core::Error::io(
            &path,
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "no detections file: this config reads its detections from a file (detector \
                 kind `motfile`); for a recording or video without one, run a config with a \
                 detector: configs/recording/yolox-sof.toml (image CMC), yolox-imu.toml (RMC \
                 and 3D points), yolox-gyroflow.toml or full.toml (with MobileSAM)",
            ),
        ));
    }
    let stream =
        rotrack_mot::DetectionStream::open(&path, seq_length)?.with_min_score(cfg.min_score);
    Ok(Box::new(MotFileDetector::from_stream(stream)))
}

/// The stated range of [`MotFileConfig`]'s `min_score`.
pub const MOTFILE_RANGES: &[rotrack_core::options::Rule] = &[rotrack_core::options::Rule::real(
    "min_score",
    rotrack_core::options::Interval::closed(-1e6, 1e6),
)];

rotrack_core::register_component! {
    role: dyn Detector,
    kind: "motfile",
    summary: "detections from a MOTChallenge det.txt",
    config: MotFileConfig,
    ranges: MOTFILE_RANGES,
    build: build,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
