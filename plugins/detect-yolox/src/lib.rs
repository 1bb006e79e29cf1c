//! # rotrack-detect-yolox
//!
//! The `yolox` detector: YOLOX (Ge et al., 2021, Megvii-BaseDetection/YOLOX) on any inference backend
//! of `rotrack-infer`. Pre- and post-processing follow the reference ONNX demo: letterbox at the
//! top-left with 114 padding, BGR 0-255 input, grid decoding for strides 8/16/32, class-wise NMS.
//! It works with any YOLOX ONNX export with the standard raw-grid output `[1, rows, 5 + classes]`;
//! the input size is read from the model.
//!
//! Config (`[detector] kind = "yolox"`), with defaults:
//! - `model = "yolox_nano.onnx"` — a catalogue name (resolved and sha256-checked by
//!   `rotrack_infer::models`) or a path (relative to the config's folder);
//! - `sha256` — the expected hash of `model` (required to check a custom file), default none;
//! - `classes = ["person"]` — class names to report (any COCO name, e.g. `"sports ball"`); `[]` = all;
//! - `score_thresh = 0.1` — minimum objectness times class score;
//! - `nms_thresh = 0.45` — IoU above which a lower-scored box of the same class is dropped;
//! - `labels` — class names for a non-COCO export (default: the 80 COCO names);
//! - `[detector.backend]` — the inference backend (default `kind = "tract"`), see `rotrack_infer`.

pub mod coco;
pub mod postprocess;
pub mod preprocess;

use std::path::Path;
use std::time::{Duration, Instant};

use rotrack_core::registry::BuildContext;
use rotrack_core::{ColorImage, Detection, Detector, Frame};
use rotrack_infer::{InferError, InferenceBackend, Tensor, TensorInfo};
use serde::{Deserialize, Serialize};

pub use coco::COCO_CLASSES;
pub use postprocess::{decode, DecodeOptions, Grid, STRIDES};
pub use preprocess::{letterbox_bgr, letterbox_geometry, PAD_VALUE};

/// What can go wrong in the YOLOX detector.
#[derive(Debug, thiserror::Error)]
pub enum YoloxError {
    /// The backend failed (model missing, inference error).
    #[error(transparent)]
    Infer(#[from] InferError),
    /// The model's inputs or outputs are not those of a YOLOX export.
    #[error("not a YOLOX model: {0}")]
    Signature(String),
    /// An image the detector cannot use (empty, grayscale, 16-bit, inconsistent buffer).
    #[error("{0}")]
    Image(String),
    /// A config value that does not fit the model (unknown class, wrong label count).
    #[error("{0}")]
    Config(String),
}

/// Config of the `yolox` detector.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct YoloxConfig {
    /// Model: a catalogue name or a path.
    pub model: String,
    /// Expected sha256 of the model file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
    /// Class names to report; empty reports every class.
    pub classes: Vec<String>,
    /// Minimum score (objectness times class score).
    pub score_thresh: f64,
    /// NMS IoU threshold, per class.
    pub nms_thresh: f64,
    /// Class names of a non-COCO export.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub labels: Option<Vec<String>>,
    /// The inference backend table (`kind = "tract"` when absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend: Option<toml::Table>,
}

impl Default for YoloxConfig {
    fn default() -> Self {
        YoloxConfig {
            model: "yolox_nano.onnx".into(),
            sha256: None,
            classes: vec!["person".into()],
            score_thresh: 0.1,
            nms_thresh: 0.45,
            labels: None,
            backend: None,
        }
    }
}

/// Wall time of the three stages of the last [`YoloxDetector::detect_image`] call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Letterboxing into the input tensor.
    pub preprocess: Duration,
    /// The backend run.
    pub inference: Duration,
    /// Decoding and NMS.
    pub postprocess: Duration,
}

/// A YOLOX model on a backend, with its decoding settings.
pub struct YoloxDetector {
    backend: Box<dyn InferenceBackend>,
    input_name: String,
    output_name: String,
    width: usize,
    height: usize,
    grid: Grid,
    labels: Vec<String>,
    options: DecodeOptions,
    input: Tensor,
    last: StageTimes,
}

impl std::fmt::Debug for YoloxDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("YoloxDetector")
            .field("backend", &self.backend.kind())
            .field("input", &(self.width, self.height))
            .field("options", &self.options)
            .finish()
    }
}

/// The `[1, 3, H, W]` input of a YOLOX model: `(name, W, H)`.
fn image_input(inputs: &[TensorInfo]) -> Result<(String, usize, usize), YoloxError> {
    let [info] = inputs else {
        return Err(YoloxError::Signature(format!(
            "expected one image input [1,3,H,W], the model has {}: {}",
            inputs.len(),
            inputs
                .iter()
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    };
    match info.shape.as_slice() {
        [n, Some(3), Some(h), Some(w)]
            if n.is_none_or(|n| n == 1) && h % 32 == 0 && w % 32 == 0 && *h > 0 && *w > 0 =>
        {
            Ok((info.name.clone(), *w, *h))
        }
        _ => Err(YoloxError::Signature(format!(
            "input {info} is not [1,3,H,W] with fixed H and W that are multiples of 32"
        ))),
    }
}

impl YoloxDetector {
    /// Wraps a loaded model, checking that it is a YOLOX export, and sets the class filter.
    ///
    /// `labels` names the model's classes (COCO when `None` and the model has 80); `classes` picks the
    /// reported ones by name (all when empty).
    pub fn new(
        backend: Box<dyn InferenceBackend>,
        labels: Option<Vec<String>>,
        classes: &[String],
        score_thresh: f32,
        nms_thresh: f32,
    ) -> Result<Self, YoloxError> {
        let (input_name, width, height) = image_input(backend.inputs())?;
        let grid = Grid::new(width, height);
        let output = backend
            .outputs()
            .first()
            .ok_or_else(|| YoloxError::Signature("the model has no output".into()))?;
        let n_classes = match output.shape.as_slice() {
            [_, rows, Some(cols)] if *cols > 5 && rows.is_none_or(|r| r == grid.len()) => cols - 5,
            _ => {
                return Err(YoloxError::Signature(format!(
                "output {output} is not the raw grid [1,{},5+classes] of a {width}x{height} input",
                grid.len()
            )))
            }
        };
        let labels = match labels {
            Some(l) if l.len() == n_classes => l,
            Some(l) => {
                return Err(YoloxError::Config(format!(
                    "`labels` has {} names but the model has {n_classes} classes",
                    l.len()
                )))
            }
            None if n_classes == COCO_CLASSES.len() => {
                COCO_CLASSES.iter().map(|s| s.to_string()).collect()
            }
            None => (0..n_classes).map(|i| format!("class{i}")).collect(),
        };
        let mut allowed = vec![classes.is_empty(); n_classes];
        for name in classes {
            let i = labels.iter().position(|l| l == name).ok_or_else(|| {
                YoloxError::Config(format!(
                    "unknown class `{name}` in `classes`; the model's classes are: {}",
                    labels.join(", ")
                ))
            })?;
            allowed[i] = true;
        }
        if !(0.0..=1.0).contains(&score_thresh) || !(0.0..=1.0).contains(&nms_thresh) {
            return Err(YoloxError::Config(format!(
                "`score_thresh` ({score_thresh}) and `nms_thresh` ({nms_thresh}) must lie in 0..1"
            )));
        }
        Ok(YoloxDetector {
            output_name: output.name.clone(),
            backend,
            input_name,
            width,
            height,
            grid,
            labels,
            options: DecodeOptions {
                score_thresh,
                nms_thresh,
                allowed,
            },
            input: Tensor::full(vec![1, 3, height, width], PAD_VALUE),
            last: StageTimes::default(),
        })
    }

    /// The network input size `(width, height)`.
    pub fn input_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The class names of the model, indexed by `Detection::class_id`.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The backend kind.
    pub fn backend_kind(&self) -> &'static str {
        self.backend.kind()
    }

    /// Stage times of the last detection.
    pub fn last_times(&self) -> StageTimes {
        self.last
    }

    /// Letterboxes `img` into the input tensor; returns the scale to divide boxes by.
    pub fn preprocess(&mut self, img: &ColorImage) -> Result<f64, YoloxError> {
        check_image(img)?;
        Ok(letterbox_bgr(
            img,
            self.width,
            self.height,
            &mut self.input.data,
        ))
    }

    /// Runs the network on the current input tensor and returns its raw output.
    pub fn infer(&mut self) -> Result<Tensor, YoloxError> {
        let outputs = self.backend.run(&[(&self.input_name, &self.input)])?;
        let (_, out) = outputs
            .into_iter()
            .find(|(n, _)| *n == self.output_name)
            .ok_or_else(|| {
                YoloxError::Signature(format!(
                    "the backend returned no output `{}`",
                    self.output_name
                ))
            })?;
        let cols = 5 + self.labels.len();
        if out.data.len() != self.grid.len() * cols {
            return Err(YoloxError::Signature(format!(
                "output `{}` has shape {:?}, expected [1,{},{cols}]",
                self.output_name,
                out.shape,
                self.grid.len()
            )));
        }
        Ok(out)
    }

    /// Decodes a raw output for an image letterboxed with scale `ratio`.
    pub fn postprocess(&self, output: &Tensor, ratio: f64) -> Vec<Detection> {
        decode(&output.data, &self.grid, ratio, &self.options)
    }

    /// The raw network output for `img` (for comparing backends).
    pub fn raw_output(&mut self, img: &ColorImage) -> Result<Tensor, YoloxError> {
        self.preprocess(img)?;
        self.infer()
    }

    /// Detects objects on an RGB image, boxes in its pixels, highest score first.
    pub fn detect_image(&mut self, img: &ColorImage) -> Result<Vec<Detection>, YoloxError> {
        let t0 = Instant::now();
        // The backend's workers wake up while the frame is letterboxed.
        self.backend.prepare();
        let ratio = self.preprocess(img)?;
        let t1 = Instant::now();
        let out = self.infer()?;
        let t2 = Instant::now();
        let dets = self.postprocess(&out, ratio);
        self.last = StageTimes {
            preprocess: t1 - t0,
            inference: t2 - t1,
            postprocess: t2.elapsed(),
        };
        Ok(dets)
    }
}

/// Checks that an image is a non-empty 8-bit RGB buffer.
pub fn check_image(img: &ColorImage) -> Result<(), YoloxError> {
    if img.width == 0 || img.height == 0 {
        return Err(YoloxError::Image(format!(
            "image has zero size ({}x{})",
            img.width, img.height
        )));
    }
    let pixels = img.width as usize * img.height as usize;
    if img.data.len() != pixels * 3 {
        let hint = if img.data.len() == pixels {
            " (one byte per pixel: a grayscale buffer?)"
        } else if img.data.len() == pixels * 6 {
            " (six bytes per pixel: a 16-bit RGB buffer?)"
        } else {
            ""
        };
        return Err(YoloxError::Image(format!(
            "a {}x{} RGB image needs {} bytes, the buffer has {}{hint}",
            img.width,
            img.height,
            pixels * 3,
            img.data.len()
        )));
    }
    Ok(())
}

/// Loads an 8-bit RGB (or RGBA, alpha dropped) image file for the detector. Grayscale and 16-bit
/// images are refused with an error naming the file, rather than converted silently: a depth PNG
/// passed by mistake would otherwise give plausible-looking garbage.
pub fn load_image(path: &Path) -> Result<ColorImage, YoloxError> {
    let img = image::open(path)
        .map_err(|e| YoloxError::Image(format!("{}: cannot decode image: {e}", path.display())))?;
    let color = img.color();
    let rgb = match img {
        image::DynamicImage::ImageRgb8(b) => b,
        image::DynamicImage::ImageRgba8(_) => img.to_rgb8(),
        _ => {
            let what = if color.has_color() { "" } else { "grayscale, " };
            return Err(YoloxError::Image(format!(
                "{}: YOLOX needs an 8-bit RGB image, this one is {what}{color:?} ({} bits per channel)",
                path.display(),
                color.bits_per_pixel() / color.channel_count() as u16
            )));
        }
    };
    let (w, h) = rgb.dimensions();
    let img = ColorImage {
        width: w,
        height: h,
        data: rgb.into_raw(),
    };
    check_image(&img).map_err(|e| YoloxError::Image(format!("{}: {e}", path.display())))?;
    Ok(img)
}

const COMPONENT: &str = "detector yolox";

impl Detector for YoloxDetector {
    fn detect(&mut self, frame: &Frame) -> rotrack_core::Result<Vec<Detection>> {
        let img = frame.color.as_ref().ok_or_else(|| {
            rotrack_core::Error::frame(frame.index, "the yolox detector needs the colour image")
        })?;
        self.detect_image(img).map_err(|e| match e {
            YoloxError::Image(m) => rotrack_core::Error::frame(frame.index, m),
            other => rotrack_core::Error::plugin(COMPONENT, other),
        })
    }

    fn needs_color(&self) -> bool {
        true
    }
}

/// Builds the detector from its config: resolves the model, loads it on the configured backend.
pub fn build(config: YoloxConfig, ctx: &BuildContext) -> rotrack_core::Result<Box<dyn Detector>> {
    let base = ctx.vars.get("config_dir").map(Path::new);
    let spec = ctx.expand(&config.model)?;
    let path = rotrack_infer::models::resolve(&spec, config.sha256.as_deref(), base)
        .map_err(|e| rotrack_core::Error::plugin(COMPONENT, e))?;
    let backend =
        rotrack_infer::load_backend(config.backend.as_ref(), "detector.backend", ctx, &path)?;
    let det = YoloxDetector::new(
        backend,
        config.labels,
        &config.classes,
        config.score_thresh as f32,
        config.nms_thresh as f32,
    )
    .map_err(|e| match e {
        YoloxError::Config(message) => rotrack_core::Error::Config {
            role: "detector".into(),
            kind: "yolox".into(),
            source_name: ctx.source.clone(),
            message,
        },
        other => rotrack_core::Error::plugin(format!("{COMPONENT} ({})", path.display()), other),
    })?;
    Ok(Box::new(det))
}

/// The stated range of every numeric option of [`YoloxConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const YOLOX_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::real(
        "score_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::real(
        "nms_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
];

rotrack_core::register_component! {
    role: dyn Detector,
    kind: "yolox",
    summary: "YOLOX on an ONNX backend (letterbox, grid decoding, class-wise NMS, class filter by name)",
    config: YoloxConfig,
    ranges: YOLOX_RANGES,
    build: build,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
