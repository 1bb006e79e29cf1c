//! # rotrack-infer-ort
//!
//! The `ort` inference backend: ONNX Runtime through pykeio/ort, with the runtime library loaded at
//! run time (`load-dynamic`), so nothing is downloaded or linked at build time. The library is the
//! `libonnxruntime.so` of the PyPI wheel `onnxruntime==1.31.1` (`scripts/install-ort.sh` fetches it).
//!
//! A missing or unloadable library is an [`InferError::Unavailable`] error, never a panic: it is
//! loaded with `ort::init_from`, which reports failure, instead of `ort::init`, which panics. ONNX
//! Runtime allows one environment per process: the first successful load fixes the library; a
//! later config naming another library gets the loaded one and a warning.
//!
//! Config (`[detector.backend] kind = "ort"`):
//! - `threads` — intra-op threads, default `0` (every core);
//! - `library` — path of `libonnxruntime.so`, default: the `ORT_DYLIB_PATH` environment variable;
//! - `spin_wait` — whether idle threads spin-wait for the next run (ONNX Runtime's default when
//!   absent; `false` when the model shares the cores with other work);
//! - `execution_provider` — `cpu` (default), `cuda` or `tensorrt` (with `device_id`, default 0).
//!   A GPU provider needs a GPU build of the library (the `onnxruntime-gpu` wheel's
//!   `libonnxruntime.so`, with CUDA and cuDNN on the library path); when the loaded library has
//!   no such provider, or registering it fails, the model runs on the CPU and a warning says why.
//!   The backend's choice line names the provider that runs the model.

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::environment::Environment;
use ort::session::{Session, SessionInputValue};
use ort::value::{TensorRef, ValueType};
use rotrack_core::registry::BuildContext;
use rotrack_infer::{
    check_inputs, check_model_file, thread_count, BackendLoader, InferError, InferenceBackend,
    Tensor, TensorInfo,
};
use serde::{Deserialize, Serialize};

/// The backend kind name.
pub const KIND: &str = "ort";

/// The environment variable naming the ONNX Runtime library when the config does not.
pub const LIBRARY_ENV: &str = "ORT_DYLIB_PATH";

/// Config of the `ort` backend.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrtConfig {
    /// Intra-op threads; 0 means every core.
    pub threads: usize,
    /// Path of the ONNX Runtime shared library; `ORT_DYLIB_PATH` when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub library: Option<PathBuf>,
    /// Whether idle intra-op threads spin-wait for the next run (ONNX Runtime's default, when
    /// absent). `false` gives the cores back between runs: for models that share the CPU with
    /// other work, such as a detector beside a segmenter on its worker thread.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spin_wait: Option<bool>,
    /// Where ONNX Runtime runs the model.
    pub execution_provider: Provider,
    /// The GPU of a `cuda` or `tensorrt` provider.
    pub device_id: u32,
}

/// The execution providers the `ort` backend can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Provider {
    /// ONNX Runtime's CPU provider.
    #[default]
    Cpu,
    /// NVIDIA CUDA (`CUDAExecutionProvider`).
    Cuda,
    /// NVIDIA TensorRT (`TensorrtExecutionProvider`), with CUDA for what TensorRT does not run.
    Tensorrt,
}

impl Provider {
    /// ONNX Runtime's name of the provider.
    pub fn ort_name(self) -> &'static str {
        match self {
            Provider::Cpu => "CPUExecutionProvider",
            Provider::Cuda => "CUDAExecutionProvider",
            Provider::Tensorrt => "TensorrtExecutionProvider",
        }
    }
}

/// The providers the loaded ONNX Runtime library offers (after [`environment`]).
pub fn available_providers() -> rotrack_infer::Result<Vec<String>> {
    let mut out = Vec::new();
    for p in [Provider::Cpu, Provider::Cuda, Provider::Tensorrt] {
        let ok = match p {
            Provider::Cpu => true,
            Provider::Cuda => <ort::ep::CUDA as ort::ep::ExecutionProvider>::is_available()
                .map_err(|e| unavailable(e.to_string()))?,
            Provider::Tensorrt => <ort::ep::TensorRT as ort::ep::ExecutionProvider>::is_available()
                .map_err(|e| unavailable(e.to_string()))?,
        };
        if ok {
            out.push(p.ort_name().to_string());
        }
    }
    Ok(out)
}

/// Asks for `provider` on `builder`; returns the provider the session will use and, on a
/// fallback to the CPU, why.
fn request_provider(
    builder: ort::session::builder::SessionBuilder,
    provider: Provider,
    device_id: u32,
) -> (
    ort::session::builder::SessionBuilder,
    &'static str,
    Option<String>,
) {
    use ort::ep::ExecutionProvider as _;
    let available = match provider {
        Provider::Cpu => return (builder, Provider::Cpu.ort_name(), None),
        Provider::Cuda => ort::ep::CUDA::is_available(),
        Provider::Tensorrt => ort::ep::TensorRT::is_available(),
    };
    match available {
        Ok(true) => {}
        Ok(false) => {
            return (
                builder,
                Provider::Cpu.ort_name(),
                Some(format!(
                    "the loaded ONNX Runtime library has no {} (a CPU build; a GPU build comes with the onnxruntime-gpu wheel)",
                    provider.ort_name()
                )),
            )
        }
        Err(e) => {
            return (
                builder,
                Provider::Cpu.ort_name(),
                Some(format!("cannot list the library's providers: {e}")),
            )
        }
    }
    let ep = match provider {
        Provider::Tensorrt => ort::ep::TensorRT::default()
            .with_device_id(device_id as i32)
            .build()
            .error_on_failure(),
        _ => ort::ep::CUDA::default()
            .with_device_id(device_id as i32)
            .build()
            .error_on_failure(),
    };
    match builder.with_execution_providers([ep]) {
        Ok(b) => (b, provider.ort_name(), None),
        Err(e) => {
            let why = format!("{} did not register: {e}", provider.ort_name());
            (e.recover(), Provider::Cpu.ort_name(), Some(why))
        }
    }
}

fn unavailable(message: impl Into<String>) -> InferError {
    InferError::Unavailable {
        backend: KIND.into(),
        message: message.into(),
    }
}

/// The process-wide ONNX Runtime environment and the library it came from.
static ENVIRONMENT: Mutex<Option<(PathBuf, Environment)>> = Mutex::new(None);

/// The library path from the config or `ORT_DYLIB_PATH`.
pub fn library_path(config: &OrtConfig) -> rotrack_infer::Result<PathBuf> {
    let path = match &config.library {
        Some(p) => p.clone(),
        None => match std::env::var_os(LIBRARY_ENV).filter(|v| !v.is_empty()) {
            Some(p) => PathBuf::from(p),
            None => {
                return Err(unavailable(format!(
                    "no ONNX Runtime library: set `library` in the backend config or {LIBRARY_ENV} \
                     (scripts/install-ort.sh downloads one)"
                )))
            }
        },
    };
    if !path.is_file() {
        return Err(unavailable(format!(
            "the ONNX Runtime library {} does not exist",
            path.display()
        )));
    }
    Ok(path)
}

/// Loads the library (once per process) and returns the environment.
pub fn environment(config: &OrtConfig) -> rotrack_infer::Result<Environment> {
    let mut guard = ENVIRONMENT
        .lock()
        .map_err(|_| unavailable("environment lock poisoned"))?;
    if let Some((loaded, env)) = guard.as_ref() {
        if let Some(wanted) = &config.library {
            if wanted != loaded {
                tracing::warn!(
                    "ort: {} requested but {} is already loaded (one ONNX Runtime per process)",
                    wanted.display(),
                    loaded.display()
                );
            }
        }
        return Ok(env.clone());
    }
    let path = library_path(config)?;
    let builder = ort::init_from(&path).map_err(|e| unavailable(e.to_string()))?;
    let env = builder
        .with_name("rotrack")
        .build()
        .map_err(|e| unavailable(e.to_string()))?;
    *guard = Some((path, env.clone()));
    Ok(env)
}

/// Loads ONNX models with ONNX Runtime.
#[derive(Debug, Clone)]
pub struct OrtLoader {
    config: OrtConfig,
}

impl OrtLoader {
    /// A loader with this config.
    pub fn new(config: OrtConfig) -> Self {
        OrtLoader { config }
    }
}

impl BackendLoader for OrtLoader {
    fn kind(&self) -> &'static str {
        KIND
    }

    fn load(&self, model: &Path) -> rotrack_infer::Result<Box<dyn InferenceBackend>> {
        Ok(Box::new(OrtBackend::load(model, &self.config)?))
    }
}

/// One ONNX model in an ONNX Runtime session.
#[derive(Debug)]
pub struct OrtBackend {
    session: Session,
    inputs: Vec<TensorInfo>,
    outputs: Vec<TensorInfo>,
    /// The provider that runs the model, when one other than the CPU was asked for.
    provider: Option<String>,
}

fn serde_plain(p: Provider) -> &'static str {
    match p {
        Provider::Cpu => "cpu",
        Provider::Cuda => "cuda",
        Provider::Tensorrt => "tensorrt",
    }
}

fn info(name: &str, ty: &ValueType) -> TensorInfo {
    let shape = match ty {
        ValueType::Tensor { shape, .. } => shape.iter().map(|&d| usize::try_from(d).ok()).collect(),
        _ => Vec::new(),
    };
    TensorInfo {
        name: name.to_string(),
        shape,
    }
}

fn run_error(e: impl std::fmt::Display) -> InferError {
    InferError::Run {
        backend: KIND.into(),
        message: e.to_string(),
    }
}

impl OrtBackend {
    /// Loads the runtime library if needed, then `path` into a session.
    pub fn load(path: &Path, config: &OrtConfig) -> rotrack_infer::Result<Self> {
        check_model_file(KIND, path)?;
        let env = environment(config)?;
        let invalid = |e: &dyn std::fmt::Display| InferError::InvalidModel {
            backend: KIND.into(),
            path: path.into(),
            message: e.to_string(),
        };
        let mut builder = Session::builder(&env)
            .map_err(|e| invalid(&e))?
            .with_intra_threads(thread_count(config.threads))
            .map_err(|e| invalid(&e))?;
        if let Some(spin) = config.spin_wait {
            builder = builder
                .with_intra_op_spinning(spin)
                .map_err(|e| invalid(&e))?
                .with_inter_op_spinning(spin)
                .map_err(|e| invalid(&e))?;
        }
        let (mut builder, provider, fallback) =
            request_provider(builder, config.execution_provider, config.device_id);
        if let Some(why) = &fallback {
            tracing::warn!(
                "ort: execution_provider = \"{}\" for {}: {why}; running on the CPU",
                serde_plain(config.execution_provider),
                path.display()
            );
        }
        let session = builder.commit_from_file(path).map_err(|e| invalid(&e))?;
        let inputs = session
            .inputs()
            .iter()
            .map(|o| info(o.name(), o.dtype()))
            .collect();
        let outputs = session
            .outputs()
            .iter()
            .map(|o| info(o.name(), o.dtype()))
            .collect();
        Ok(OrtBackend {
            session,
            inputs,
            outputs,
            provider: match (&fallback, config.execution_provider) {
                (None, Provider::Cpu) => None,
                (None, _) => Some(provider.to_string()),
                (Some(_), _) => Some(format!("{provider} (fallback)")),
            },
        })
    }
}

impl InferenceBackend for OrtBackend {
    fn kind(&self) -> &'static str {
        KIND
    }

    fn inputs(&self) -> &[TensorInfo] {
        &self.inputs
    }

    fn outputs(&self) -> &[TensorInfo] {
        &self.outputs
    }

    fn device(&self) -> Option<String> {
        self.provider.clone()
    }

    fn run(&mut self, inputs: &[(&str, &Tensor)]) -> rotrack_infer::Result<Vec<(String, Tensor)>> {
        check_inputs(&self.inputs, inputs)?;
        let mut values: Vec<(Cow<'_, str>, SessionInputValue<'_>)> =
            Vec::with_capacity(inputs.len());
        for (name, t) in inputs {
            let view = TensorRef::from_array_view((t.shape.clone(), t.data.as_slice()))
                .map_err(run_error)?;
            values.push((Cow::Borrowed(*name), view.into()));
        }
        let outputs = self.session.run(values).map_err(run_error)?;
        let mut result = Vec::with_capacity(outputs.len());
        for (name, value) in &outputs {
            let (shape, data) = value
                .try_extract_tensor::<f32>()
                .map_err(|e| InferError::Run {
                    backend: KIND.into(),
                    message: format!("output `{name}`: {e} (only f32 outputs are supported)"),
                })?;
            let shape = shape
                .iter()
                .map(|&d| usize::try_from(d).unwrap_or(0))
                .collect();
            result.push((
                name.to_string(),
                Tensor {
                    shape,
                    data: data.to_vec(),
                },
            ));
        }
        Ok(result)
    }
}

fn build_loader(
    config: OrtConfig,
    _: &BuildContext,
) -> rotrack_core::Result<Box<dyn BackendLoader>> {
    Ok(Box::new(OrtLoader::new(config)))
}

/// The stated range of every numeric option of [`OrtConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const ORT_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::int("threads", 0, 1024),
    rotrack_core::options::Rule::int("device_id", 0, 64),
];

rotrack_core::register_component! {
    role: dyn BackendLoader,
    kind: "ort",
    summary: "ONNX inference with ONNX Runtime (library from `library` or ORT_DYLIB_PATH)",
    config: OrtConfig,
    ranges: ORT_RANGES,
    build: build_loader,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
