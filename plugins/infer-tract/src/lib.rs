//! # rotrack-infer-tract
//!
//! The `tract` inference backend: ONNX models run by sonos/tract, pure Rust, no system library.
//! It is the default backend of every model-based component.
//!
//! The model is parsed once; it is typed and optimised for concrete input shapes. When every input
//! shape is fixed in the file (YOLOX) that happens at load time; otherwise (MobileSAM's decoder,
//! whose point count is open) on the first run with each new set of shapes, and the plans are kept.
//!
//! Config (`[detector.backend] kind = "tract"`):
//! - `threads` — threads for matrix products, default `0` (every core); `1` runs single-threaded.
//!
//! [`quantize`] makes int8 variants of models (the catalogue's `mobilesam/encoder_int8.onnx`),
//! because this crate is the one that reads ONNX files.

pub mod quantize;
#[cfg(test)]
mod quantize_tests;

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::registry::BuildContext;
use rotrack_infer::{
    check_model_file, ordered_inputs, panic_message, thread_count, BackendLoader, InferError,
    InferenceBackend, Tensor, TensorInfo,
};
use serde::{Deserialize, Serialize};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::{Factoid, InferenceFact};
use tract_onnx::tract_hir::internal::{DimLike, RunOptions};
use tract_onnx::tract_hir::ops::konst::Const;

/// The backend kind name.
pub const KIND: &str = "tract";

/// How many optimised plans (one per set of input shapes) a backend keeps.
const MAX_PLANS: usize = 8;

/// Inputs with at most this many values may be baked into a plan as constants (see `plan`).
const MAX_BAKED_LEN: usize = 8;

/// Config of the `tract` backend.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TractConfig {
    /// Threads for matrix products; 0 means every core.
    pub threads: usize,
}

/// Loads ONNX models with tract.
#[derive(Debug, Clone)]
pub struct TractLoader {
    config: TractConfig,
}

impl TractLoader {
    /// A loader with this config.
    pub fn new(config: TractConfig) -> Self {
        TractLoader { config }
    }
}

impl BackendLoader for TractLoader {
    fn kind(&self) -> &'static str {
        KIND
    }

    fn load(&self, model: &Path) -> rotrack_infer::Result<Box<dyn InferenceBackend>> {
        Ok(Box::new(TractBackend::load(model, &self.config)?))
    }
}

type Plan = Arc<TypedRunnableModel>;

/// One ONNX model loaded in tract.
pub struct TractBackend {
    path: PathBuf,
    model: InferenceModel,
    inputs: Vec<TensorInfo>,
    input_types: Vec<Option<DatumType>>,
    outputs: Vec<TensorInfo>,
    options: RunOptions,
    plans: HashMap<PlanKey, Plan>,
    bake_small_inputs: bool,
}

/// What a plan is specialised for: every input shape, and the values of baked inputs.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct PlanKey {
    shapes: Vec<Vec<usize>>,
    values: Vec<Vec<u32>>,
}

impl std::fmt::Debug for TractBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TractBackend")
            .field("path", &self.path)
            .field("inputs", &self.inputs)
            .finish()
    }
}

fn invalid(path: &Path, message: impl std::fmt::Display) -> InferError {
    InferError::InvalidModel {
        backend: KIND.into(),
        path: path.into(),
        message: format!("{message:#}"),
    }
}

fn run_error(message: impl std::fmt::Display) -> InferError {
    InferError::Run {
        backend: KIND.into(),
        message: format!("{message:#}"),
    }
}

/// Runs `f`, turning a panic inside tract into an error: a malformed model must not abort the caller.
fn guarded<T>(
    f: impl FnOnce() -> Result<T, InferError>,
    on_panic: impl FnOnce(String) -> InferError,
) -> Result<T, InferError> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| {
        Err(on_panic(format!(
            "internal error in tract: {}",
            panic_message(p.as_ref())
        )))
    })
}

fn fact_shape(fact: &InferenceFact) -> Vec<Option<usize>> {
    fact.shape
        .dims()
        .map(|d| d.concretize().and_then(|d| d.to_usize().ok()))
        .collect()
}

impl TractBackend {
    /// Parses `path` and, when its input shapes are fixed, optimises it at once.
    pub fn load(path: &Path, config: &TractConfig) -> rotrack_infer::Result<Self> {
        check_model_file(KIND, path)?;
        let threads = thread_count(config.threads);
        let executor = if threads > 1 {
            let pool = tract_linalg::multithread::Executor::MultiThread(Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("tract-{i}"))
                    .build()
                    .map_err(|e| InferError::Unavailable {
                        backend: KIND.into(),
                        message: format!("thread pool: {e}"),
                    })?,
            ));
            Some(pool)
        } else {
            None
        };
        let options = RunOptions {
            executor,
            ..Default::default()
        };
        let model = guarded(
            || {
                tract_onnx::onnx()
                    .model_for_path(path)
                    .map_err(|e| invalid(path, e))
            },
            |m| invalid(path, m),
        )?;
        let mut inputs = Vec::new();
        let mut input_types = Vec::new();
        for (i, outlet) in model
            .input_outlets()
            .map_err(|e| invalid(path, e))?
            .iter()
            .enumerate()
        {
            let fact = model.input_fact(i).map_err(|e| invalid(path, e))?;
            inputs.push(TensorInfo {
                name: model.node(outlet.node).name.clone(),
                shape: fact_shape(fact),
            });
            input_types.push(fact.datum_type.concretize());
        }
        let output_names: Vec<String> = model
            .output_outlets()
            .map_err(|e| invalid(path, e))?
            .iter()
            .map(|o| {
                model
                    .outlet_label(*o)
                    .map(str::to_string)
                    .unwrap_or_else(|| model.node(o.node).name.clone())
            })
            .collect();
        let mut backend = TractBackend {
            path: path.into(),
            model,
            inputs,
            input_types,
            outputs: output_names
                .iter()
                .map(|n| TensorInfo {
                    name: n.clone(),
                    shape: Vec::new(),
                })
                .collect(),
            options,
            plans: HashMap::new(),
            bake_small_inputs: false,
        };
        let fixed: Option<Vec<Vec<usize>>> =
            backend.inputs.iter().map(TensorInfo::fixed_shape).collect();
        match fixed {
            Some(shapes) => {
                let zeros: Vec<Tensor> = shapes.into_iter().map(Tensor::zeros).collect();
                let (plan, _) =
                    backend
                        .plan(&zeros.iter().collect::<Vec<_>>())
                        .map_err(|e| match e {
                            InferError::Run { message, .. } => invalid(path, message),
                            other => other,
                        })?;
                let outputs = plan
                    .model()
                    .output_outlets()
                    .map_err(|e| invalid(path, e))?;
                for (info, outlet) in backend.outputs.iter_mut().zip(outputs) {
                    let fact = plan
                        .model()
                        .outlet_fact(*outlet)
                        .map_err(|e| invalid(path, e))?;
                    info.shape = fact.shape.iter().map(|d| d.to_usize().ok()).collect();
                }
            }
            None => {
                // Output shapes depend on the inputs: report what the file says (often open).
                for (i, info) in backend.outputs.iter_mut().enumerate() {
                    if let Ok(fact) = backend.model.output_fact(i) {
                        info.shape = fact_shape(fact);
                    }
                }
            }
        }
        tracing::debug!("tract: loaded {} ({} threads)", path.display(), threads);
        Ok(backend)
    }

    /// The optimised plan for these inputs (built and kept on first use), and the indices of the
    /// inputs it holds as constants.
    ///
    /// Some models compute output shapes from input values (MobileSAM's decoder resizes its mask to
    /// `orig_im_size`), which tract can only type when those values are known. When typing with
    /// shapes alone fails, small inputs (at most [`MAX_BAKED_LEN`] values) are baked into the plan
    /// as constants, and plans are then kept per value of those inputs.
    fn plan(&mut self, inputs: &[&Tensor]) -> rotrack_infer::Result<(Plan, Vec<usize>)> {
        let baked: Vec<usize> = if self.bake_small_inputs {
            (0..inputs.len())
                .filter(|&i| self.bakeable(i, inputs[i]))
                .collect()
        } else {
            Vec::new()
        };
        let key = PlanKey {
            shapes: inputs.iter().map(|t| t.shape.clone()).collect(),
            values: baked
                .iter()
                .map(|&i| inputs[i].data.iter().map(|v| v.to_bits()).collect())
                .collect(),
        };
        if let Some(p) = self.plans.get(&key) {
            return Ok((p.clone(), baked));
        }
        match self.build_plan(inputs, &baked) {
            Ok(plan) => {
                if self.plans.len() >= MAX_PLANS {
                    self.plans.clear();
                }
                self.plans.insert(key, plan.clone());
                Ok((plan, baked))
            }
            Err(e)
                if !self.bake_small_inputs
                    && inputs.iter().enumerate().any(|(i, t)| self.bakeable(i, t)) =>
            {
                tracing::debug!("tract: typing with shapes only failed ({e}); retrying with small inputs as constants");
                self.bake_small_inputs = true;
                self.plans.clear();
                self.plan(inputs)
            }
            Err(e) => Err(e),
        }
    }

    /// Small inputs with a fixed shape (flags, sizes) may be baked; open-shaped ones (points) not.
    fn bakeable(&self, i: usize, t: &Tensor) -> bool {
        t.len() <= MAX_BAKED_LEN && self.inputs[i].fixed_shape().is_some()
    }

    fn build_plan(&self, inputs: &[&Tensor], baked: &[usize]) -> rotrack_infer::Result<Plan> {
        let mut model = self.model.clone();
        let outlets = model.input_outlets().map_err(run_error)?.to_vec();
        for &i in baked {
            let t = inputs[i];
            let value =
                tract_onnx::prelude::Tensor::from_shape(&t.shape, &t.data).map_err(run_error)?;
            let value = match self.input_types[i] {
                Some(dt) if dt != DatumType::F32 => {
                    value.cast_to_dt(dt).map_err(run_error)?.into_owned()
                }
                _ => value,
            };
            let konst = Const::new(Arc::new(value)).map_err(run_error)?;
            model.node_mut(outlets[i].node).op = Box::new(konst);
            model
                .set_outlet_fact(outlets[i], InferenceFact::default())
                .map_err(run_error)?;
        }
        let live: Vec<usize> = (0..inputs.len()).filter(|i| !baked.contains(i)).collect();
        model
            .set_input_outlets(&live.iter().map(|&i| outlets[i]).collect::<Vec<_>>())
            .map_err(run_error)?;
        for (j, &i) in live.iter().enumerate() {
            let dt = self.input_types[i].unwrap_or(DatumType::F32);
            model
                .set_input_fact(
                    j,
                    InferenceFact::dt_shape(dt, inputs[i].shape.iter().copied()),
                )
                .map_err(run_error)?;
        }
        let options = self.options.clone();
        let shapes: Vec<&[usize]> = inputs.iter().map(|t| t.shape.as_slice()).collect();
        guarded(
            || {
                model
                    .into_optimized()
                    .and_then(|m| m.into_runnable_with_options(&options))
                    .map_err(|e| {
                        run_error(format!(
                            "cannot prepare the model for input shapes {shapes:?}: {e:#}"
                        ))
                    })
            },
            run_error,
        )
    }
}

impl InferenceBackend for TractBackend {
    fn kind(&self) -> &'static str {
        KIND
    }

    fn inputs(&self) -> &[TensorInfo] {
        &self.inputs
    }

    fn outputs(&self) -> &[TensorInfo] {
        &self.outputs
    }

    fn run(&mut self, inputs: &[(&str, &Tensor)]) -> rotrack_infer::Result<Vec<(String, Tensor)>> {
        let ordered = ordered_inputs(&self.inputs, inputs)?;
        let (plan, baked) = self.plan(&ordered)?;
        let mut values: TVec<TValue> = tvec![];
        for (i, t) in ordered
            .iter()
            .enumerate()
            .filter(|(i, _)| !baked.contains(i))
        {
            let tensor =
                tract_onnx::prelude::Tensor::from_shape(&t.shape, &t.data).map_err(run_error)?;
            let tensor = match self.input_types[i] {
                Some(dt) if dt != DatumType::F32 => {
                    tensor.cast_to_dt(dt).map_err(run_error)?.into_owned()
                }
                _ => tensor,
            };
            values.push(tensor.into_tvalue());
        }
        let outputs = guarded(|| plan.run(values).map_err(run_error), run_error)?;
        outputs
            .into_iter()
            .zip(&self.outputs)
            .map(|(v, info)| {
                let t = v.cast_to::<f32>().map_err(run_error)?;
                let data = t
                    .try_as_plain_ram()
                    .and_then(|v| v.as_slice::<f32>().map(<[f32]>::to_vec))
                    .map_err(run_error)?;
                Ok((
                    info.name.clone(),
                    Tensor {
                        shape: t.shape().to_vec(),
                        data,
                    },
                ))
            })
            .collect()
    }
}

fn build_loader(
    config: TractConfig,
    _: &BuildContext,
) -> rotrack_core::Result<Box<dyn BackendLoader>> {
    Ok(Box::new(TractLoader::new(config)))
}

/// The stated range of every numeric option of [`TractConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const TRACT_RANGES: &[rotrack_core::options::Rule] =
    &[rotrack_core::options::Rule::int("threads", 0, 1024)];

rotrack_core::register_component! {
    role: dyn BackendLoader,
    kind: "tract",
    summary: "ONNX inference with tract (pure Rust, the default)",
    config: TractConfig,
    ranges: TRACT_RANGES,
    build: build_loader,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}
