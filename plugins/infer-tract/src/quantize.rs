//! Int8 weights for an ONNX model's matrix products (dynamic quantization), written in Rust so that
//! `rotrack models fetch mobilesam/encoder_int8.onnx` needs no Python.
//!
//! Every `MatMul` whose second input is a constant f32 matrix (an initializer) becomes
//!
//! ```text
//! DynamicQuantizeLinear(A) -> A_q (u8), A_scale, A_zero_point      (once per activation)
//! MatMulInteger(A_q, W_q, A_zero_point, W_zero_point) -> i32
//! Cast(to f32) · (A_scale · W_scale) -> the MatMul's output
//! ```
//!
//! with `W_q` the weights rounded to int8 on one symmetric scale per matrix (`max |w| / 127`, zero
//! point 0, ties to even). This is the graph ONNX Runtime's own `quantize_dynamic(...,
//! op_types_to_quantize=["MatMul"], weight_type=QInt8)` writes, and ONNX Runtime fuses it into its
//! int8 matrix kernels at load time. Convolutions, and products of two activations (attention's
//! `q·kᵀ`), stay in f32: quantizing the convolutions too makes MobileSAM's encoder slower on a CPU
//! (BENCHMARKS.md). The output is a pure function of the input bytes, so its sha256 can be pinned
//! in the model catalogue.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use prost::Message;
use rotrack_infer::InferError;
use tract_onnx::pb::{
    attribute_proto::AttributeType, tensor_proto::DataType, AttributeProto, ModelProto, NodeProto,
    TensorProto,
};

/// The recipe name of [`quantize_matmul_int8`] in the model catalogue.
pub use rotrack_infer::models::RECIPE_INT8_MATMUL;

/// The smallest default-domain opset with `DynamicQuantizeLinear`.
const MIN_OPSET: i64 = 11;

/// What [`quantize_matmul_int8`] changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QuantizeReport {
    /// `MatMul` nodes rewritten to int8.
    pub quantized: usize,
    /// `MatMul` nodes left in f32 (both inputs computed, or an unsupported weight).
    pub kept: usize,
    /// Weight values converted to int8.
    pub weights: usize,
}

/// Rewrites the ONNX model in `bytes` (see the module docs); returns the new model's bytes.
/// `source` names the model in errors.
pub fn quantize_matmul_int8(
    bytes: &[u8],
    source: &Path,
) -> Result<(Vec<u8>, QuantizeReport), InferError> {
    let bad = |message: String| InferError::InvalidModel {
        backend: "quantize".into(),
        path: source.into(),
        message,
    };
    let mut model =
        ModelProto::decode(bytes).map_err(|e| bad(format!("not an ONNX model: {e}")))?;
    let opset = model
        .opset_import
        .iter()
        .filter(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map(|o| o.version)
        .max()
        .unwrap_or(0);
    if opset < MIN_OPSET {
        return Err(bad(format!(
            "default-domain opset {opset}; int8 quantization needs at least {MIN_OPSET} (DynamicQuantizeLinear)"
        )));
    }
    let graph = model
        .graph
        .as_mut()
        .ok_or_else(|| bad("the model has no graph".into()))?;

    let init_index: HashMap<String, usize> = graph
        .initializer
        .iter()
        .enumerate()
        .map(|(i, t)| (t.name.clone(), i))
        .collect();
    // How many readers each value has (node inputs and graph outputs), to know which f32
    // weights no node reads any more once their MatMuls are rewritten.
    let mut uses: HashMap<String, usize> = HashMap::new();
    let readers = graph.node.iter().flat_map(|n| n.input.iter());
    for name in readers.chain(graph.output.iter().map(|o| &o.name)) {
        *uses.entry(name.clone()).or_default() += 1;
    }
    let mut taken: HashSet<String> = graph
        .node
        .iter()
        .flat_map(|n| n.output.iter().cloned())
        .chain(graph.initializer.iter().map(|t| t.name.clone()))
        .chain(graph.input.iter().map(|v| v.name.clone()))
        .collect();
    let mut fresh = |name: String| -> Result<String, InferError> {
        if taken.insert(name.clone()) {
            Ok(name)
        } else {
            Err(bad(format!(
                "the quantized graph would reuse the name `{name}`"
            )))
        }
    };

    let mut report = QuantizeReport {
        quantized: 0,
        kept: 0,
        weights: 0,
    };
    let mut quantized_inputs: HashSet<String> = HashSet::new();
    let mut quantized_weights: HashSet<String> = HashSet::new();
    let mut new_inits: Vec<TensorProto> = Vec::new();
    let mut nodes = Vec::with_capacity(graph.node.len() + 64);
    for node in std::mem::take(&mut graph.node) {
        let weight = (node.op_type == "MatMul"
            && node.domain.is_empty()
            && node.input.len() == 2
            && node.output.len() == 1)
            .then(|| {
                init_index
                    .get(&node.input[1])
                    .map(|&i| &graph.initializer[i])
            })
            .flatten()
            .filter(|w| w.data_type == DataType::Float as i32 && w.dims.len() == 2);
        let Some(w) = weight else {
            if node.op_type == "MatMul" && node.domain.is_empty() {
                report.kept += 1;
            }
            nodes.push(node);
            continue;
        };
        let a = node.input[0].clone();
        let b = node.input[1].clone();
        let y = node.output[0].clone();
        if !quantized_weights.contains(&b) {
            let values = float_values(w).map_err(|m| bad(format!("initializer `{b}`: {m}")))?;
            let (q, scale) =
                quantize_symmetric(&values).map_err(|m| bad(format!("initializer `{b}`: {m}")))?;
            report.weights += q.len();
            new_inits.push(TensorProto {
                name: fresh(format!("{b}_quantized"))?,
                dims: w.dims.clone(),
                data_type: DataType::Int8 as i32,
                raw_data: q.iter().map(|&v| v as u8).collect(),
                ..Default::default()
            });
            new_inits.push(TensorProto {
                name: fresh(format!("{b}_scale"))?,
                data_type: DataType::Float as i32,
                raw_data: scale.to_le_bytes().to_vec(),
                ..Default::default()
            });
            new_inits.push(TensorProto {
                name: fresh(format!("{b}_zero_point"))?,
                data_type: DataType::Int8 as i32,
                raw_data: vec![0],
                ..Default::default()
            });
            quantized_weights.insert(b.clone());
        }
        if !quantized_inputs.contains(&a) {
            nodes.push(NodeProto {
                name: fresh(format!("{a}_QuantizeLinear"))?,
                op_type: "DynamicQuantizeLinear".into(),
                input: vec![a.clone()],
                output: vec![
                    fresh(format!("{a}_quantized"))?,
                    fresh(format!("{a}_scale"))?,
                    fresh(format!("{a}_zero_point"))?,
                ],
                ..Default::default()
            });
            quantized_inputs.insert(a.clone());
        }
        let base = if node.name.is_empty() {
            y.clone()
        } else {
            node.name.clone()
        };
        let product = fresh(format!("{y}_output_quantized"))?;
        let cast = fresh(format!("{y}_output_quantized_cast_output"))?;
        let scales = fresh(format!("{base}_quant_scales_mul:0"))?;
        nodes.push(NodeProto {
            name: fresh(format!("{base}_quant"))?,
            op_type: "MatMulInteger".into(),
            input: vec![
                format!("{a}_quantized"),
                format!("{b}_quantized"),
                format!("{a}_zero_point"),
                format!("{b}_zero_point"),
            ],
            output: vec![product.clone()],
            ..Default::default()
        });
        nodes.push(NodeProto {
            name: fresh(format!("{y}_output_quantized_cast"))?,
            op_type: "Cast".into(),
            input: vec![product],
            output: vec![cast.clone()],
            attribute: vec![AttributeProto {
                name: "to".into(),
                r#type: AttributeType::Int as i32,
                i: DataType::Float as i64,
                ..Default::default()
            }],
            ..Default::default()
        });
        nodes.push(NodeProto {
            name: fresh(format!("{base}_quant_scales_mul"))?,
            op_type: "Mul".into(),
            input: vec![format!("{a}_scale"), format!("{b}_scale")],
            output: vec![scales.clone()],
            ..Default::default()
        });
        nodes.push(NodeProto {
            name: fresh(format!("{base}_quant_output_scale_mul"))?,
            op_type: "Mul".into(),
            input: vec![cast, scales],
            output: vec![y],
            ..Default::default()
        });
        if let Some(n) = uses.get_mut(&b) {
            *n -= 1;
        }
        report.quantized += 1;
    }
    graph.node = nodes;
    // The f32 weights no other node reads are dropped (and from the inputs of old exports that
    // list initializers there).
    let unused = |name: &str| quantized_weights.contains(name) && uses.get(name) == Some(&0);
    graph.initializer.retain(|t| !unused(&t.name));
    graph.input.retain(|v| !unused(&v.name));
    graph.initializer.extend(new_inits);
    Ok((model.encode_to_vec(), report))
}

/// Reads `input`, quantizes it ([`quantize_matmul_int8`]) and writes `output` (through a
/// temporary file, so a failure leaves no partial model).
pub fn quantize_file(input: &Path, output: &Path) -> Result<QuantizeReport, InferError> {
    let bytes = std::fs::read(input).map_err(|e| InferError::io(input, e))?;
    let (out, report) = quantize_matmul_int8(&bytes, input)?;
    if report.quantized == 0 {
        return Err(InferError::InvalidModel {
            backend: "quantize".into(),
            path: input.into(),
            message: "no MatMul with a constant f32 weight matrix: nothing to quantize".into(),
        });
    }
    let part = output.with_extension("quantize.part");
    std::fs::write(&part, &out).map_err(|e| InferError::io(&part, e))?;
    std::fs::rename(&part, output).map_err(|e| InferError::io(output, e))?;
    Ok(report)
}

/// Makes a derived catalogue model (the [`rotrack_infer::models::Deriver`] of this backend):
/// `recipe` is [`RECIPE_INT8_MATMUL`].
pub fn derive(recipe: &str, from: &Path, to: &Path) -> Result<String, InferError> {
    match recipe {
        RECIPE_INT8_MATMUL => {
            let r = quantize_file(from, to)?;
            Ok(format!(
                "{} MatMuls to int8 ({} weights), {} left in f32",
                r.quantized, r.weights, r.kept
            ))
        }
        other => Err(InferError::Unavailable {
            backend: "quantize".into(),
            message: format!("unknown model recipe `{other}` (known: {RECIPE_INT8_MATMUL})"),
        }),
    }
}

/// The f32 values of an initializer held in the file (raw little-endian bytes or `float_data`).
fn float_values(t: &TensorProto) -> Result<Vec<f32>, String> {
    if !t.external_data.is_empty() {
        return Err("weights in an external data file are not supported".into());
    }
    let count = t
        .dims
        .iter()
        .try_fold(1usize, |acc, &d| {
            usize::try_from(d).ok().and_then(|d| acc.checked_mul(d))
        })
        .ok_or_else(|| format!("bad dimensions {:?}", t.dims))?;
    let values: Vec<f32> = if !t.raw_data.is_empty() {
        t.raw_data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    } else {
        t.float_data.clone()
    };
    if values.len() != count || (!t.raw_data.is_empty() && t.raw_data.len() != 4 * count) {
        return Err(format!(
            "holds {} values for dimensions {:?} ({count})",
            values.len(),
            t.dims
        ));
    }
    Ok(values)
}

/// Symmetric int8 quantization on one scale: `scale = max |w| / 127` (1 for an all-zero matrix),
/// `q = round_half_even(w / scale)` clamped to ±127.
pub fn quantize_symmetric(values: &[f32]) -> Result<(Vec<i8>, f32), String> {
    let mut absmax = 0f32;
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(format!("value {i} is {v}"));
        }
        absmax = absmax.max(v.abs());
    }
    let scale = if absmax > 0.0 {
        absmax * 2.0 / 254.0
    } else {
        1.0
    };
    let q = values
        .iter()
        .map(|v| (v / scale).round_ties_even().clamp(-127.0, 127.0) as i8)
        .collect();
    Ok((q, scale))
}
