//! # rotrack-infer
//!
//! Inference for the model-based components (the YOLOX detector, the MobileSAM segmenter): the
//! [`InferenceBackend`] role, a plain f32 [`Tensor`], backend selection from config with an ordered
//! fallback list ([`load_backend`]), and model resolution by name and sha256 ([`models`]).
//!
//! Backends are plugin crates registered in the core registry under the role `backend`: each
//! registers a [`BackendLoader`] (built from its config table) that loads an ONNX file into an
//! [`InferenceBackend`]. `tract` (pure Rust, `rotrack-infer-tract`) is the default; `ort` (ONNX
//! Runtime loaded at run time, `rotrack-infer-ort`) is the other. The split follows sonos/tract's
//! and pykeio/ort's own layering: runtimes behind one small trait, chosen by name.
//!
//! Config of a backend table (`[detector.backend]`, `[segmenter.backend]`):
//! - `kind` — `"tract"` (default when the table is absent) or `"ort"`;
//! - `threads` — intra-op threads, default `0` (every core);
//! - `fallback` — kinds (or tables) to try in order when this one is unavailable, default `[]`;
//! - backend-specific keys (e.g. `ort`'s `library`).
//!
//! Loading and running a model (the crate of the backend must be linked, e.g. through `rotrack`):
//! ```no_run
//! use rotrack_core::registry::BuildContext;
//! use rotrack_infer::{load_backend, models, Tensor};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // A catalogue name is looked up in ROTRACK_MODEL_CACHE and the user folder, sha256-checked.
//! let path = models::resolve("mobilesam/decoder.onnx", None, None)?;
//! let backend: toml::Table = "kind = \"tract\"\nthreads = 2".parse()?;
//! let ctx = BuildContext::new("my.toml");
//! let mut net = load_backend(Some(&backend), "segmenter.backend", &ctx, &path)?;
//! for input in net.inputs() {
//!     println!("input {input}"); // e.g. `point_coords [1,?,2]`
//! }
//! let embedding = Tensor::zeros(vec![1, 256, 64, 64]);
//! let coords = Tensor::new(vec![1, 2, 2], vec![10.0, 20.0, 300.0, 400.0])?;
//! # let labels = Tensor::new(vec![1, 2], vec![2.0, 3.0])?;
//! # let mask = Tensor::zeros(vec![1, 1, 256, 256]);
//! # let has_mask = Tensor::zeros(vec![1]);
//! # let size = Tensor::new(vec![2], vec![512.0, 512.0])?;
//! let outputs = net.run(&[
//!     ("image_embeddings", &embedding),
//!     ("point_coords", &coords),
//!     // ... every other model input, by name
//! #   ("point_labels", &labels), ("mask_input", &mask), ("has_mask_input", &has_mask), ("orig_im_size", &size),
//! ])?;
//! let (name, masks) = &outputs[0];
//! println!("{name}: {:?}", masks.shape);
//! # Ok(())
//! # }
//! ```

pub mod backend;
pub mod error;
pub mod models;
pub mod tensor;

pub use backend::{
    check_model_file, load_backend, panic_message, take_choices, thread_count, BackendChoice,
    BackendLoader, InferenceBackend, AUTO_ORDER, DEFAULT_BACKEND,
};
pub use error::{InferError, Result};
pub use tensor::{check_inputs, ordered_inputs, Tensor, TensorInfo};
