//! # rotrack-segment-mobilesam
//!
//! The `mobilesam` segmenter: MobileSAM (Zhang et al. 2023, "Faster Segment Anything"; the TinyViT
//! image encoder distilled from SAM's ViT-H, with SAM's prompt encoder and mask decoder) as two ONNX
//! models on any [`rotrack_infer`] backend. The I/O contract is the one in `MODELS.md`:
//! - encoder: RGB, long side resized to 1024 (bilinear), normalised with SAM's mean and std, zero
//!   padded bottom/right to 1024x1024 -> the `[1,256,64,64]` image embedding;
//! - decoder: the embedding plus prompt points in the resized 1024 frame (a box is two points with
//!   labels 2 and 3, foreground points label 1, background label 0, and a `(0,0)` label -1 padding
//!   point when there is no box) -> mask logits at the original image size, thresholded at 0.
//!
//! The encoder is the expensive half (about 2 s per image on a 2-core CPU), so the embedding is
//! computed once per frame and reused for every prompt of that frame and for later calls on the same
//! frame; [`MobileSam::encoder_runs`] counts the runs.
//!
//! Config keys (`[segmenter]`, `kind = "mobilesam"`) and defaults:
//! - `encoder = "mobilesam/encoder.onnx"`, `decoder = "mobilesam/decoder.onnx"`: catalogue names
//!   (resolved and sha256-checked by `rotrack_infer::models`) or paths;
//! - `encoder_sha256`, `decoder_sha256`: pin other files (unset);
//! - `mask_threshold = 0.0`: logit threshold of the mask;
//! - `[segmenter.backend]`: the inference backend table (`kind = "tract"` when absent, or `"ort"`).

mod preprocess;

use std::path::Path;

use rotrack_core::registry::BuildContext;
use rotrack_core::{BBox, ColorImage, Frame, Mask, Prompt, Segmenter};
use rotrack_infer::{InferError, InferenceBackend, Tensor};
use serde::{Deserialize, Serialize};

pub use preprocess::{encoder_input, resize_scale, ENCODER_SIZE, PIXEL_MEAN, PIXEL_STD};

/// The side of the decoder's low-resolution mask input.
const MASK_INPUT_SIDE: usize = 256;

/// Config of the `mobilesam` segmenter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MobileSamConfig {
    /// The image encoder: a catalogue name or a path.
    pub encoder: String,
    /// The prompt encoder + mask decoder: a catalogue name or a path.
    pub decoder: String,
    /// Accepted sha256 of the encoder file, replacing the catalogue's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoder_sha256: Option<String>,
    /// Accepted sha256 of the decoder file, replacing the catalogue's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decoder_sha256: Option<String>,
    /// Mask logits above this are inside the mask.
    pub mask_threshold: f32,
    /// The inference backend table (`kind = "tract"` when absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend: Option<toml::Table>,
}

impl Default for MobileSamConfig {
    fn default() -> Self {
        MobileSamConfig {
            encoder: "mobilesam/encoder.onnx".into(),
            decoder: "mobilesam/decoder.onnx".into(),
            encoder_sha256: None,
            decoder_sha256: None,
            mask_threshold: 0.0,
            backend: None,
        }
    }
}

/// What can go wrong in the segmenter.
#[derive(Debug, thiserror::Error)]
pub enum MobileSamError {
    /// An image the encoder cannot take.
    #[error("bad image: {0}")]
    Image(String),
    /// A prompt the decoder cannot take.
    #[error("bad prompt {index}: {message}")]
    Prompt {
        /// Index of the prompt in the call.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// A model whose outputs do not follow the MobileSAM contract.
    #[error("unexpected model output: {0}")]
    Output(String),
    /// The backend failed.
    #[error(transparent)]
    Infer(#[from] InferError),
}

/// Which frame an embedding belongs to: its index, size and the colour buffer's address (a new
/// frame with a reused index, e.g. in another run, has another buffer).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct FrameKey {
    index: u32,
    width: u32,
    height: u32,
    buffer: usize,
}

/// MobileSAM on two loaded models.
pub struct MobileSam {
    encoder: Box<dyn InferenceBackend>,
    decoder: Box<dyn InferenceBackend>,
    mask_threshold: f32,
    cached: Option<(FrameKey, Tensor)>,
    encoder_runs: u64,
    decoder_runs: u64,
}

impl std::fmt::Debug for MobileSam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MobileSam")
            .field("backend", &self.encoder.kind())
            .field("encoder_runs", &self.encoder_runs)
            .field("decoder_runs", &self.decoder_runs)
            .finish()
    }
}

/// The output of one prompt.
#[derive(Debug, Clone, PartialEq)]
pub struct SamMask {
    /// The mask in image coordinates.
    pub mask: Mask,
    /// The decoder's predicted IoU.
    pub predicted_iou: f32,
}

fn output<'a>(outputs: &'a [(String, Tensor)], name: &str) -> Result<&'a Tensor, MobileSamError> {
    outputs
        .iter()
        .find(|(n, _)| n == name)
        .or_else(|| {
            if name == "output" {
                outputs.first()
            } else {
                None
            }
        })
        .map(|(_, t)| t)
        .ok_or_else(|| {
            let names: Vec<_> = outputs.iter().map(|(n, _)| n.as_str()).collect();
            MobileSamError::Output(format!("no output `{name}` (the model has {names:?})"))
        })
}

impl MobileSam {
    /// Wraps loaded encoder and decoder models, checking their input names.
    pub fn new(
        encoder: Box<dyn InferenceBackend>,
        decoder: Box<dyn InferenceBackend>,
        mask_threshold: f32,
    ) -> Result<Self, MobileSamError> {
        if encoder.inputs().len() != 1 {
            return Err(MobileSamError::Output(format!(
                "the encoder should have one input, it has {}",
                encoder.inputs().len()
            )));
        }
        let want = [
            "image_embeddings",
            "point_coords",
            "point_labels",
            "mask_input",
            "has_mask_input",
            "orig_im_size",
        ];
        for name in want {
            if !decoder.inputs().iter().any(|i| i.name == name) {
                let have: Vec<_> = decoder.inputs().iter().map(|i| i.name.as_str()).collect();
                return Err(MobileSamError::Output(format!(
                    "the decoder has no input `{name}` (it has {have:?})"
                )));
            }
        }
        if !mask_threshold.is_finite() {
            return Err(MobileSamError::Output(format!(
                "mask_threshold must be finite, got {mask_threshold}"
            )));
        }
        Ok(MobileSam {
            encoder,
            decoder,
            mask_threshold,
            cached: None,
            encoder_runs: 0,
            decoder_runs: 0,
        })
    }

    /// How many times the encoder has run.
    pub fn encoder_runs(&self) -> u64 {
        self.encoder_runs
    }

    /// How many times the decoder has run (one per prompt).
    pub fn decoder_runs(&self) -> u64 {
        self.decoder_runs
    }

    /// The backend kind of the encoder.
    pub fn backend_kind(&self) -> &'static str {
        self.encoder.kind()
    }

    /// Runs the encoder on `img`: the `[1,256,64,64]` image embedding.
    pub fn embed(&mut self, img: &ColorImage) -> Result<Tensor, MobileSamError> {
        let input = encoder_input(img).map_err(MobileSamError::Image)?;
        let name = self.encoder.inputs()[0].name.clone();
        let outputs = self.encoder.run(&[(name.as_str(), &input)])?;
        self.encoder_runs += 1;
        let emb = output(&outputs, "output")?.clone();
        if emb.shape != [1, 256, 64, 64] {
            return Err(MobileSamError::Output(format!(
                "embedding shape {:?}, expected [1, 256, 64, 64]",
                emb.shape
            )));
        }
        Ok(emb)
    }

    /// The embedding of a frame: from the cache when it is the frame last embedded.
    fn embedding_for(&mut self, key: FrameKey, img: &ColorImage) -> Result<Tensor, MobileSamError> {
        if let Some((k, t)) = &self.cached {
            if *k == key {
                return Ok(t.clone());
            }
        }
        let t = self.embed(img)?;
        self.cached = Some((key, t.clone()));
        Ok(t)
    }

    /// Decodes one prompt against an embedding of an image of `width x height`.
    pub fn decode(
        &mut self,
        embedding: &Tensor,
        width: u32,
        height: u32,
        prompt: &Prompt,
        index: usize,
    ) -> Result<SamMask, MobileSamError> {
        let (coords, labels) = prompt_points(prompt, width, height)
            .map_err(|message| MobileSamError::Prompt { index, message })?;
        let n = labels.len();
        let coords = Tensor::new(vec![1, n, 2], coords)?;
        let labels = Tensor::new(vec![1, n], labels)?;
        let mask_input = Tensor::zeros(vec![1, 1, MASK_INPUT_SIDE, MASK_INPUT_SIDE]);
        let has_mask = Tensor::zeros(vec![1]);
        let size = Tensor::new(vec![2], vec![height as f32, width as f32])?;
        let outputs = self.decoder.run(&[
            ("image_embeddings", embedding),
            ("point_coords", &coords),
            ("point_labels", &labels),
            ("mask_input", &mask_input),
            ("has_mask_input", &has_mask),
            ("orig_im_size", &size),
        ])?;
        self.decoder_runs += 1;
        let masks = output(&outputs, "masks")?;
        let (w, h) = (width as usize, height as usize);
        if masks.shape.len() != 4
            || masks.shape[2] != h
            || masks.shape[3] != w
            || masks.shape[1] == 0
        {
            return Err(MobileSamError::Output(format!(
                "masks shape {:?}, expected [1, 1, {h}, {w}]",
                masks.shape
            )));
        }
        let predicted_iou = output(&outputs, "iou_predictions")
            .ok()
            .and_then(|t| t.data.first().copied())
            .unwrap_or(1.0);
        // The first mask (the model's single-mask output).
        let data: Vec<u8> = masks.data[..w * h]
            .iter()
            .map(|&v| (v > self.mask_threshold) as u8)
            .collect();
        Ok(SamMask {
            mask: Mask {
                width,
                height,
                data,
                score: predicted_iou,
            },
            predicted_iou,
        })
    }

    /// Segments `img` once per prompt, encoding the image once.
    pub fn segment_image(
        &mut self,
        img: &ColorImage,
        prompts: &[Prompt],
    ) -> Result<Vec<SamMask>, MobileSamError> {
        let embedding = self.embed(img)?;
        prompts
            .iter()
            .enumerate()
            .map(|(i, p)| self.decode(&embedding, img.width, img.height, p, i))
            .collect()
    }
}

/// The decoder's point coordinates (in the resized 1024 frame) and labels for a prompt.
pub fn prompt_points(
    prompt: &Prompt,
    width: u32,
    height: u32,
) -> Result<(Vec<f32>, Vec<f32>), String> {
    let scale = resize_scale(width, height);
    let mut coords = Vec::new();
    let mut labels = Vec::new();
    let mut push = |(x, y): (f64, f64), label: f32, what: &str| -> Result<(), String> {
        if !(x.is_finite() && y.is_finite()) {
            return Err(format!("{what} point ({x}, {y}) is not finite"));
        }
        coords.extend([(x * scale) as f32, (y * scale) as f32]);
        labels.push(label);
        Ok(())
    };
    for &p in &prompt.foreground {
        push(p, 1.0, "foreground")?;
    }
    for &p in &prompt.background {
        push(p, 0.0, "background")?;
    }
    match prompt.bbox {
        Some(b) => {
            if !b.is_valid() {
                return Err(format!("box {b:?} is not a valid box"));
            }
            let BBox { x1, y1, x2, y2 } = b;
            push((x1, y1), 2.0, "box")?;
            push((x2, y2), 3.0, "box")?;
        }
        None => {
            if prompt.foreground.is_empty() && prompt.background.is_empty() {
                return Err("a prompt needs a box or at least one point".into());
            }
            // SAM's convention for prompts without a box: one padding point with label -1.
            push((0.0, 0.0), -1.0, "padding")?;
        }
    }
    Ok((coords, labels))
}

const COMPONENT: &str = "segmenter mobilesam";

impl Segmenter for MobileSam {
    fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> rotrack_core::Result<Vec<Mask>> {
        if prompts.is_empty() {
            return Ok(Vec::new());
        }
        let img = frame.color.as_ref().ok_or_else(|| {
            rotrack_core::Error::frame(
                frame.index,
                "the mobilesam segmenter needs the colour image",
            )
        })?;
        let key = FrameKey {
            index: frame.index,
            width: img.width,
            height: img.height,
            buffer: img.data.as_ptr() as usize,
        };
        let wrap = |e: MobileSamError| match e {
            MobileSamError::Image(m) => rotrack_core::Error::frame(frame.index, m),
            MobileSamError::Prompt { index, message } => rotrack_core::Error::frame(
                frame.index,
                format!("segmenter prompt {index}: {message}"),
            ),
            other => rotrack_core::Error::plugin(COMPONENT, other),
        };
        let embedding = self.embedding_for(key, img).map_err(wrap)?;
        prompts
            .iter()
            .enumerate()
            .map(|(i, p)| {
                self.decode(&embedding, img.width, img.height, p, i)
                    .map(|m| m.mask)
                    .map_err(wrap)
            })
            .collect()
    }

    fn needs_color(&self) -> bool {
        true
    }
}

/// Builds the segmenter: resolves both models and loads them on the configured backend.
pub fn build(
    config: MobileSamConfig,
    ctx: &BuildContext,
) -> rotrack_core::Result<Box<dyn Segmenter>> {
    let base = ctx.vars.get("config_dir").map(Path::new);
    let resolve = |spec: &str, sha: Option<&str>| -> rotrack_core::Result<std::path::PathBuf> {
        let spec = ctx.expand(spec)?;
        rotrack_infer::models::resolve(&spec, sha, base)
            .map_err(|e| rotrack_core::Error::plugin(COMPONENT, e))
    };
    let enc_path = resolve(&config.encoder, config.encoder_sha256.as_deref())?;
    let dec_path = resolve(&config.decoder, config.decoder_sha256.as_deref())?;
    let encoder =
        rotrack_infer::load_backend(config.backend.as_ref(), "segmenter.backend", ctx, &enc_path)?;
    let decoder =
        rotrack_infer::load_backend(config.backend.as_ref(), "segmenter.backend", ctx, &dec_path)?;
    let sam = MobileSam::new(encoder, decoder, config.mask_threshold).map_err(|e| {
        rotrack_core::Error::Config {
            role: "segmenter".into(),
            kind: "mobilesam".into(),
            source_name: ctx.source.clone(),
            message: e.to_string(),
        }
    })?;
    Ok(Box::new(sam))
}

/// The stated range of every numeric option of [`MobileSamConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const MOBILESAM_RANGES: &[rotrack_core::options::Rule] = &[rotrack_core::options::Rule::real(
    "mask_threshold",
    rotrack_core::options::Interval::closed(-100.0, 100.0),
)];

rotrack_core::register_component! {
    role: dyn Segmenter,
    kind: "mobilesam",
    summary: "MobileSAM encoder + decoder on an inference backend; the image embedding is computed once per frame",
    config: MobileSamConfig,
    ranges: MOBILESAM_RANGES,
    build: build,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_prompt_is_two_labelled_corners_in_the_1024_frame() {
        let p = Prompt {
            bbox: Some(BBox::new(11.0, 20.0, 369.0, 507.0)),
            ..Default::default()
        };
        let (c, l) = prompt_points(&p, 512, 512).unwrap();
        assert_eq!(c, vec![22.0, 40.0, 738.0, 1014.0]);
        assert_eq!(l, vec![2.0, 3.0]);
    }

    #[test]
    fn points_come_before_the_box_and_pad_without_one() {
        let p = Prompt {
            bbox: Some(BBox::new(0.0, 0.0, 320.0, 240.0)),
            foreground: vec![(100.0, 50.0)],
            background: vec![(10.0, 20.0)],
        };
        // 640x480: scale 1.6.
        let (c, l) = prompt_points(&p, 640, 480).unwrap();
        assert_eq!(l, vec![1.0, 0.0, 2.0, 3.0]);
        assert_eq!(c, vec![160.0, 80.0, 16.0, 32.0, 0.0, 0.0, 512.0, 384.0]);
        let p = Prompt {
            background: vec![(10.0, 20.0)],
            ..Default::default()
        };
        let (_, l) = prompt_points(&p, 640, 480).unwrap();
        assert_eq!(l, vec![0.0, -1.0]);
        assert!(prompt_points(&Prompt::default(), 640, 480)
            .unwrap_err()
            .contains("needs a box"));
        let bad = Prompt {
            bbox: Some(BBox::new(5.0, 5.0, 1.0, 1.0)),
            ..Default::default()
        };
        assert!(prompt_points(&bad, 640, 480).is_err());
    }
}
