//! The ONNX file as this engine sees it: nodes with their attributes, constant tensors (weights,
//! shape and index parameters), and the graph's inputs and outputs.
//!
//! The protobuf is decoded with `prost` into this crate's own message types ([`pb`]: the subset
//! of onnx.proto the engine reads); everything after decoding is this crate's too.

mod pb;

use std::collections::HashMap;
use std::path::Path;

use prost::Message;

use crate::error::EngineError;

/// A constant tensor from an initializer or a `Constant` node.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Const {
    /// Floating-point values (f32, or f64/f16 converted).
    F32 { shape: Vec<usize>, data: Vec<f32> },
    /// Integer values (int64, int32, ...), as shape and index parameters are.
    I64 { shape: Vec<usize>, data: Vec<i64> },
}

impl Const {
    pub(crate) fn shape(&self) -> &[usize] {
        match self {
            Const::F32 { shape, .. } | Const::I64 { shape, .. } => shape,
        }
    }

    /// The values as integers (floats are truncated; used for shape parameters only).
    pub(crate) fn as_i64(&self) -> Vec<i64> {
        match self {
            Const::F32 { data, .. } => data.iter().map(|&v| v as i64).collect(),
            Const::I64 { data, .. } => data.clone(),
        }
    }

    /// The values as floats.
    pub(crate) fn as_f32(&self) -> Vec<f32> {
        match self {
            Const::F32 { data, .. } => data.clone(),
            Const::I64 { data, .. } => data.iter().map(|&v| v as f32).collect(),
        }
    }
}

/// One attribute value.
#[derive(Debug, Clone)]
pub(crate) enum Attr {
    Int(i64),
    Ints(Vec<i64>),
    Float(f32),
    Floats(Vec<f32>),
    Str(String),
    Tensor(Const),
    /// A kind this engine never reads (graphs, sparse tensors, ...).
    Other,
}

/// One graph node.
#[derive(Debug, Clone)]
pub(crate) struct Node {
    pub name: String,
    pub op_type: String,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub attrs: HashMap<String, Attr>,
}

impl Node {
    /// A message prefix naming the node.
    pub(crate) fn at(&self) -> String {
        if self.name.is_empty() {
            format!(
                "{} node producing `{}`",
                self.op_type,
                self.outputs.join(", ")
            )
        } else {
            format!("{} node `{}`", self.op_type, self.name)
        }
    }

    pub(crate) fn int(&self, name: &str, default: i64) -> Result<i64, EngineError> {
        match self.attrs.get(name) {
            None => Ok(default),
            Some(Attr::Int(v)) => Ok(*v),
            Some(_) => Err(self.bad(format!("attribute `{name}` is not an integer"))),
        }
    }

    pub(crate) fn ints(&self, name: &str) -> Result<Option<Vec<i64>>, EngineError> {
        match self.attrs.get(name) {
            None => Ok(None),
            Some(Attr::Ints(v)) => Ok(Some(v.clone())),
            Some(Attr::Int(v)) => Ok(Some(vec![*v])),
            Some(_) => Err(self.bad(format!("attribute `{name}` is not a list of integers"))),
        }
    }

    pub(crate) fn floats(&self, name: &str) -> Result<Option<Vec<f32>>, EngineError> {
        match self.attrs.get(name) {
            None => Ok(None),
            Some(Attr::Floats(v)) => Ok(Some(v.clone())),
            Some(Attr::Float(v)) => Ok(Some(vec![*v])),
            Some(_) => Err(self.bad(format!("attribute `{name}` is not a list of floats"))),
        }
    }

    pub(crate) fn string(&self, name: &str, default: &str) -> Result<String, EngineError> {
        match self.attrs.get(name) {
            None => Ok(default.to_string()),
            Some(Attr::Str(v)) => Ok(v.clone()),
            Some(_) => Err(self.bad(format!("attribute `{name}` is not a string"))),
        }
    }

    /// An error about this node.
    pub(crate) fn bad(&self, message: impl std::fmt::Display) -> EngineError {
        EngineError::Node {
            node: self.at(),
            message: message.to_string(),
        }
    }
}

/// A graph input: its name and dimensions (`None` for a symbolic or unknown one).
#[derive(Debug, Clone)]
pub(crate) struct Input {
    pub name: String,
    pub shape: Vec<Option<usize>>,
}

/// A decoded model.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    pub opset: i64,
    pub inputs: Vec<Input>,
    pub outputs: Vec<String>,
    pub nodes: Vec<Node>,
    pub consts: HashMap<String, Const>,
}

const FLOAT: i32 = 1;
const UINT8: i32 = 2;
const INT8: i32 = 3;
const INT32: i32 = 6;
const INT64: i32 = 7;
const BOOL: i32 = 9;
const FLOAT16: i32 = 10;
const DOUBLE: i32 = 11;

fn type_name(t: i32) -> &'static str {
    match t {
        FLOAT => "float32",
        UINT8 => "uint8",
        INT8 => "int8",
        INT32 => "int32",
        INT64 => "int64",
        BOOL => "bool",
        FLOAT16 => "float16",
        DOUBLE => "float64",
        _ => "another element type",
    }
}

/// Decodes a constant tensor.
pub(crate) fn tensor(t: &pb::TensorProto) -> Result<Const, String> {
    let shape = t
        .dims
        .iter()
        .map(|&d| usize::try_from(d).map_err(|_| format!("tensor `{}` has dimension {d}", t.name)))
        .collect::<Result<Vec<usize>, String>>()?;
    let len: usize = shape.iter().product();
    if t.data_location == Some(1) || !t.external_data.is_empty() {
        return Err(format!(
            "tensor `{}` keeps its data in an external file, which this engine does not read",
            t.name
        ));
    }
    let raw = &t.raw_data;
    let check = |n: usize| {
        if n == len {
            Ok(())
        } else {
            Err(format!(
                "tensor `{}` of shape {shape:?} holds {n} values, expected {len}",
                t.name
            ))
        }
    };
    let c = match t.data_type {
        FLOAT => {
            let data: Vec<f32> = if raw.is_empty() {
                t.float_data.clone()
            } else {
                raw.chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect()
            };
            check(data.len())?;
            Const::F32 { shape, data }
        }
        DOUBLE => {
            let data: Vec<f32> = if raw.is_empty() {
                t.double_data.iter().map(|&v| v as f32).collect()
            } else {
                raw.chunks_exact(8)
                    .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as f32)
                    .collect()
            };
            check(data.len())?;
            Const::F32 { shape, data }
        }
        INT64 => {
            let data: Vec<i64> = if raw.is_empty() {
                t.int64_data.clone()
            } else {
                raw.chunks_exact(8)
                    .map(|b| i64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
                    .collect()
            };
            check(data.len())?;
            Const::I64 { shape, data }
        }
        INT32 | INT8 | UINT8 | BOOL => {
            let data: Vec<i64> = if raw.is_empty() {
                t.int32_data.iter().map(|&v| v as i64).collect()
            } else {
                match t.data_type {
                    INT32 => raw
                        .chunks_exact(4)
                        .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as i64)
                        .collect(),
                    INT8 => raw.iter().map(|&b| b as i8 as i64).collect(),
                    _ => raw.iter().map(|&b| b as i64).collect(),
                }
            };
            check(data.len())?;
            Const::I64 { shape, data }
        }
        other => {
            return Err(format!(
                "tensor `{}` is {}, which this engine does not support",
                t.name,
                type_name(other)
            ))
        }
    };
    Ok(c)
}

fn attr(a: &pb::AttributeProto) -> Result<Attr, String> {
    use pb::attribute_type as T;
    // Values outside onnx.proto's AttributeType (0..=14) count as unset.
    const UNDEFINED: i32 = 0;
    let kind = if (0..=14).contains(&a.r#type) {
        a.r#type
    } else {
        UNDEFINED
    };
    Ok(match kind {
        T::INT => Attr::Int(a.i),
        T::INTS => Attr::Ints(a.ints.clone()),
        T::FLOAT => Attr::Float(a.f),
        T::FLOATS => Attr::Floats(a.floats.clone()),
        T::STRING => Attr::Str(String::from_utf8_lossy(&a.s).into_owned()),
        T::TENSOR => match &a.t {
            Some(t) => Attr::Tensor(tensor(t)?),
            None => Attr::Other,
        },
        // Files from old exporters leave the type unset: infer it from what is filled in.
        UNDEFINED if !a.ints.is_empty() => Attr::Ints(a.ints.clone()),
        UNDEFINED if !a.floats.is_empty() => Attr::Floats(a.floats.clone()),
        UNDEFINED if !a.s.is_empty() => Attr::Str(String::from_utf8_lossy(&a.s).into_owned()),
        _ => Attr::Other,
    })
}

/// Reads and decodes `path`.
pub(crate) fn load(path: &Path) -> Result<Model, EngineError> {
    let bad = |m: String| EngineError::Model(m);
    let bytes = std::fs::read(path).map_err(|e| bad(format!("not a readable ONNX file: {e}")))?;
    let proto = pb::ModelProto::decode(bytes.as_slice())
        .map_err(|e| bad(format!("not a readable ONNX file: {e}")))?;
    let opset = proto
        .opset_import
        .iter()
        .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map(|o| o.version)
        .unwrap_or(0);
    let graph = proto
        .graph
        .ok_or_else(|| bad("the file holds no graph".into()))?;
    let mut consts = HashMap::new();
    for t in &graph.initializer {
        consts.insert(t.name.clone(), tensor(t).map_err(bad)?);
    }
    let mut inputs = Vec::new();
    for vi in &graph.input {
        if consts.contains_key(&vi.name) {
            continue; // an initializer listed as an input (IR < 4 files): a constant here
        }
        let tensor_type = match vi.r#type.as_ref().and_then(|t| t.tensor_type.as_ref()) {
            Some(t) => t,
            None => return Err(bad(format!("input `{}` is not a tensor", vi.name))),
        };
        if tensor_type.elem_type != FLOAT {
            return Err(bad(format!(
                "input `{}` is {}; this engine takes float32 inputs only",
                vi.name,
                type_name(tensor_type.elem_type)
            )));
        }
        let shape = tensor_type
            .shape
            .as_ref()
            .map(|s| {
                s.dim
                    .iter()
                    .map(|d| match d.dim_value {
                        Some(v) if v > 0 => Some(v as usize),
                        _ => None,
                    })
                    .collect()
            })
            .unwrap_or_default();
        inputs.push(Input {
            name: vi.name.clone(),
            shape,
        });
    }
    let mut nodes = Vec::new();
    for n in &graph.node {
        if !(n.domain.is_empty() || n.domain == "ai.onnx") {
            return Err(bad(format!(
                "node `{}` uses operator `{}` of domain `{}`, which this engine does not support",
                n.name, n.op_type, n.domain
            )));
        }
        let mut attrs = HashMap::new();
        for a in &n.attribute {
            attrs.insert(
                a.name.clone(),
                attr(a).map_err(|m| bad(format!("node `{}`: {m}", n.name)))?,
            );
        }
        nodes.push(Node {
            name: n.name.clone(),
            op_type: n.op_type.clone(),
            inputs: n.input.clone(),
            outputs: n.output.clone(),
            attrs,
        });
    }
    if graph.output.is_empty() {
        return Err(bad("the graph has no outputs".into()));
    }
    Ok(Model {
        opset,
        inputs,
        outputs: graph.output.iter().map(|o| o.name.clone()).collect(),
        nodes,
        consts,
    })
}
