//! # rotrack-infer-native
//!
//! The `native` inference backend: rotrack's own pure-Rust engine for convolutional ONNX models
//! such as YOLOX detectors. No system library, like `tract`, and built for speed on the operators
//! a CNN detector is made of:
//!
//! - 1x1 convolutions are one matrix product on the NCHW data as it lies: on AVX-512 CPUs a
//!   register-blocked kernel of this crate, elsewhere the `gemm` crate; other convolutions an
//!   im2col in cache-sized blocks plus the same product; depthwise ones a direct kernel per
//!   channel;
//! - `x * sigmoid(x)` (SiLU) after a convolution is fused into it: bias and activation are applied
//!   in registers before the store (AVX-512) or in one pass while the output is in cache; a
//!   residual `Add` right after a 1x1 convolution is folded into the same store;
//!   element-wise loops are compiled for AVX-512, AVX2 and the baseline and picked at run time;
//! - shapes are fixed per plan, every buffer is allocated once, constants are folded, concat
//!   inputs are written in place into the concat's buffer, chains of slices become one gather;
//!   values whose lifetimes do not overlap share a buffer, the most recently freed one first, so
//!   outputs land in memory that is still cached;
//! - stride-1 convolutions such as the stem run straight from a zero-padded copy of their input
//!   on the 1x1 kernel's register tile; stride-2 depthwise ones read the input rows directly;
//! - a thread team of the crate's own runs each step in parts, a thread first on the part of the
//!   image it computed in the step before, then on any part still unclaimed; the workers spin
//!   between steps (waking a sleeping thread costs far more than a step here) and are woken ahead
//!   of a run by [`InferenceBackend::prepare`].
//!
//! It runs the ONNX operators listed in [`SUPPORTED_OPERATORS`] (all a standard YOLOX export
//! uses). A model with any other operator is refused at load time with an error naming the node,
//! so a `fallback = ["tract"]` entry takes over.
//!
//! Config (`[detector.backend] kind = "native"`):
//! - `threads` — worker threads, default `0` (every core); `1` runs single-threaded.
//!
//! ## Instruction sets
//!
//! Each backend runs one of three kernel sets, the best the CPU has unless told otherwise:
//! `"avx512"` (this crate's AVX-512 kernels, element-wise loops compiled for AVX-512),
//! `"avx2"` (the `gemm` crate for matrix products, element-wise loops compiled for AVX2+FMA) or
//! `"portable"` (the `gemm` crate and loops compiled for the baseline target; `gemm` still picks
//! its own kernels at run time). [`isa_path`] says which set a backend gets by default and
//! [`NativeBackend::isa_path`] which one a loaded backend runs.
//!
//! The portable set can be forced, so that it is tested (and usable) on any CPU:
//! - for one backend: [`NativeLoader::with_portable`] or [`NativeBackend::load_portable`];
//! - for the whole process: the environment variable `ROTRACK_NATIVE_PORTABLE=1` ([`PORTABLE_ENV`];
//!   `1`, `true`, `yes` or `on`), read once, at the first backend load.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

mod error;
mod isa;
mod kernels;
mod onnx;
mod plan;
mod pointwise;
mod team;

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use rotrack_core::registry::BuildContext;
use rotrack_infer::{
    check_model_file, ordered_inputs, panic_message, thread_count, BackendLoader, InferError,
    InferenceBackend, Tensor, TensorInfo,
};
use serde::{Deserialize, Serialize};

/// The backend kind name.
pub const KIND: &str = "native";

/// The ONNX operators the engine runs.
pub const SUPPORTED_OPERATORS: &[&str] = plan::SUPPORTED;

pub use error::EngineError;
pub use isa::PORTABLE_ENV;

/// The kernel set a backend loaded with the default settings runs on this CPU: `"avx512"`,
/// `"avx2"` or `"portable"` (the latter also when [`PORTABLE_ENV`] forces it). See the crate docs.
pub fn isa_path() -> &'static str {
    isa::Isa::select(false).name()
}

/// How long the worker threads stay awake after [`InferenceBackend::prepare`] if no run comes
/// (a run ends the wait): about the time a detector takes to letterbox a frame, with a margin.
const WARM_AHEAD: std::time::Duration = std::time::Duration::from_millis(5);

/// How many plans (one per set of input shapes) a backend keeps.
const MAX_PLANS: usize = 4;

/// Config of the `native` backend.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NativeConfig {
    /// Worker threads; 0 means every core.
    pub threads: usize,
}

/// Loads ONNX models into the native engine.
#[derive(Debug, Clone)]
pub struct NativeLoader {
    config: NativeConfig,
    portable: bool,
}

impl NativeLoader {
    /// A loader with this config.
    pub fn new(config: NativeConfig) -> Self {
        NativeLoader {
            config,
            portable: false,
        }
    }

    /// With `portable`, the backends this loader loads run the portable kernels whatever the
    /// CPU has (see the crate docs); without, the best of the CPU (unless [`PORTABLE_ENV`]
    /// forces the portable ones).
    pub fn with_portable(mut self, portable: bool) -> Self {
        self.portable = portable;
        self
    }
}

impl BackendLoader for NativeLoader {
    fn kind(&self) -> &'static str {
        KIND
    }

    fn load(&self, model: &Path) -> rotrack_infer::Result<Box<dyn InferenceBackend>> {
        Ok(Box::new(NativeBackend::open(
            model,
            &self.config,
            isa::Isa::select(self.portable),
        )?))
    }
}

/// One ONNX model loaded in the native engine.
pub struct NativeBackend {
    path: PathBuf,
    model: onnx::Model,
    inputs: Vec<TensorInfo>,
    outputs: Vec<TensorInfo>,
    /// The `gemm` crate's threads, for CPUs without AVX-512 (the crate's own kernels run on
    /// `team`).
    pool: Option<rayon::ThreadPool>,
    team: team::Team,
    plans: HashMap<Vec<Vec<usize>>, plan::Plan>,
    /// The kernels of every plan.
    isa: isa::Isa,
}

impl std::fmt::Debug for NativeBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NativeBackend")
            .field("path", &self.path)
            .field("inputs", &self.inputs)
            .field("threads", &self.team.size())
            .field("isa", &self.isa.name())
            .finish()
    }
}

/// Runs `f`, turning a panic (an engine bug on an unusual model) into an error, never an abort of
/// the caller.
fn guarded<T>(f: impl FnOnce() -> Result<T, EngineError>) -> Result<T, EngineError> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| {
        Err(EngineError::Model(format!(
            "internal error in the native engine: {}",
            panic_message(p.as_ref())
        )))
    })
}

fn invalid(path: &Path, e: EngineError) -> InferError {
    InferError::InvalidModel {
        backend: KIND.into(),
        path: path.into(),
        message: e.to_string(),
    }
}

impl NativeBackend {
    /// Reads `path`, checks that every operator is supported and, when the input shapes are fixed
    /// in the file, prepares the plan at once (so shape errors surface at load time). Runs the
    /// best kernels of the CPU unless [`PORTABLE_ENV`] forces the portable ones.
    pub fn load(path: &Path, config: &NativeConfig) -> rotrack_infer::Result<Self> {
        Self::open(path, config, isa::Isa::select(false))
    }

    /// Like [`load`](Self::load), with the portable kernels whatever the CPU has.
    pub fn load_portable(path: &Path, config: &NativeConfig) -> rotrack_infer::Result<Self> {
        Self::open(path, config, isa::Isa::PORTABLE)
    }

    /// The kernel set this backend runs: `"avx512"`, `"avx2"` or `"portable"`.
    pub fn isa_path(&self) -> &'static str {
        self.isa.name()
    }

    fn open(path: &Path, config: &NativeConfig, isa: isa::Isa) -> rotrack_infer::Result<Self> {
        check_model_file(KIND, path)?;
        let model = onnx::load(path).map_err(|e| invalid(path, e))?;
        if let Some(n) = model
            .nodes
            .iter()
            .find(|n| !plan::SUPPORTED.contains(&n.op_type.as_str()))
        {
            return Err(invalid(
                path,
                n.bad(format!(
                    "operator `{}` is not supported by the native engine (it runs {}); use the `tract` or `ort` backend for this model",
                    n.op_type,
                    plan::SUPPORTED.join(", ")
                )),
            ));
        }
        let threads = thread_count(config.threads);
        let pool = if isa.avx512() {
            None
        } else {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("rotrack-native-pool-{i}"))
                .build()
                .map_err(|e| InferError::Unavailable {
                    backend: KIND.into(),
                    message: format!("thread pool: {e}"),
                })?;
            Some(pool)
        };
        let team = team::Team::new(threads).map_err(|e| InferError::Unavailable {
            backend: KIND.into(),
            message: format!("worker threads: {e}"),
        })?;
        let inputs: Vec<TensorInfo> = model
            .inputs
            .iter()
            .map(|i| TensorInfo {
                name: i.name.clone(),
                shape: i.shape.clone(),
            })
            .collect();
        let outputs = model
            .outputs
            .iter()
            .map(|n| TensorInfo {
                name: n.clone(),
                shape: Vec::new(),
            })
            .collect();
        let mut backend = NativeBackend {
            path: path.into(),
            model,
            inputs,
            outputs,
            pool,
            team,
            plans: HashMap::new(),
            isa,
        };
        let fixed: Option<Vec<Vec<usize>>> =
            backend.inputs.iter().map(TensorInfo::fixed_shape).collect();
        if let Some(shapes) = fixed {
            let plan = guarded(|| plan::Plan::build(&backend.model, &shapes, isa))
                .map_err(|e| invalid(path, e))?;
            for (info, shape) in backend.outputs.iter_mut().zip(plan.output_shapes()) {
                info.shape = shape.into_iter().map(Some).collect();
            }
            backend.plans.insert(shapes, plan);
        }
        tracing::debug!(
            "native: loaded {} ({} threads, {} kernels)",
            path.display(),
            threads,
            isa.name()
        );
        Ok(backend)
    }
}

impl InferenceBackend for NativeBackend {
    fn kind(&self) -> &'static str {
        KIND
    }

    fn inputs(&self) -> &[TensorInfo] {
        &self.inputs
    }

    fn outputs(&self) -> &[TensorInfo] {
        &self.outputs
    }

    fn prepare(&mut self) {
        self.team.warm(WARM_AHEAD);
    }

    fn run(&mut self, inputs: &[(&str, &Tensor)]) -> rotrack_infer::Result<Vec<(String, Tensor)>> {
        let ordered = ordered_inputs(&self.inputs, inputs)?;
        let key: Vec<Vec<usize>> = ordered.iter().map(|t| t.shape.clone()).collect();
        if !self.plans.contains_key(&key) {
            let isa = self.isa;
            let plan = guarded(|| plan::Plan::build(&self.model, &key, isa)).map_err(|e| {
                InferError::Run {
                    backend: KIND.into(),
                    message: format!("cannot prepare the model for input shapes {key:?}: {e}"),
                }
            })?;
            if self.plans.len() >= MAX_PLANS {
                self.plans.clear();
            }
            self.plans.insert(key.clone(), plan);
        }
        let plan = self.plans.get_mut(&key).expect("plan inserted above");
        let data: Vec<&[f32]> = ordered.iter().map(|t| t.data.as_slice()).collect();
        let results = catch_unwind(AssertUnwindSafe(|| {
            let team = &self.team;
            match &self.pool {
                Some(pool) => pool.install(|| plan.run(&data, team)),
                None => plan.run(&data, team),
            }
        }))
        .map_err(|p| InferError::Run {
            backend: KIND.into(),
            message: format!(
                "internal error in the native engine: {}",
                panic_message(p.as_ref())
            ),
        })?;
        Ok(results
            .into_iter()
            .zip(&self.outputs)
            .map(|((shape, data), info)| (info.name.clone(), Tensor { shape, data }))
            .collect())
    }
}

impl NativeBackend {
    /// Runs once on `inputs` (model order, the fixed input shapes) and returns each step's wall
    /// time with a label (operator, kernel, output shape): where the time goes.
    pub fn profile(&mut self, inputs: &[&Tensor]) -> rotrack_infer::Result<Vec<(String, f64)>> {
        let key: Vec<Vec<usize>> = inputs.iter().map(|t| t.shape.clone()).collect();
        let plan = self.plans.get_mut(&key).ok_or_else(|| InferError::Run {
            backend: KIND.into(),
            message: format!("no plan for input shapes {key:?}; profile the fixed shapes"),
        })?;
        let data: Vec<&[f32]> = inputs.iter().map(|t| t.data.as_slice()).collect();
        let team = &self.team;
        Ok(match &self.pool {
            Some(pool) => pool.install(|| plan.run_timed(&data, team)),
            None => plan.run_timed(&data, team),
        })
    }
}

fn build_loader(
    config: NativeConfig,
    _: &BuildContext,
) -> rotrack_core::Result<Box<dyn BackendLoader>> {
    Ok(Box::new(NativeLoader::new(config)))
}

/// The stated range of every numeric option of [`NativeConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const NATIVE_RANGES: &[rotrack_core::options::Rule] =
    &[rotrack_core::options::Rule::int("threads", 0, 1024)];

rotrack_core::register_component! {
    role: dyn BackendLoader,
    kind: "native",
    summary: "rotrack's own pure-Rust engine for convolutional ONNX models (YOLOX): fastest pure-Rust option",
    config: NativeConfig,
    ranges: NATIVE_RANGES,
    build: build_loader,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
