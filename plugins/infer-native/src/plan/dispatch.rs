//! The table of operators ([`OPS`]): each operator name with the function that turns one node
//! into steps (or folds it into a constant), and the walk over the model's nodes.

use super::build::Builder;
use super::ops;
use crate::error::EngineError;
use crate::onnx::Node;

/// Turns node `idx` (`node`) into steps or a folded constant.
type OpBuilder = fn(&mut Builder<'_>, usize, &Node) -> Result<(), EngineError>;

/// The operators this engine runs, each with its builder.
const OPS: &[(&str, OpBuilder)] = &[
    ("Conv", ops::conv),
    ("Relu", ops::unary),
    ("Sigmoid", ops::unary),
    ("Exp", ops::unary),
    ("Add", ops::binary),
    ("Sub", ops::binary),
    ("Mul", ops::binary),
    ("Div", ops::binary),
    ("Concat", ops::concat),
    ("Slice", ops::slice),
    ("MaxPool", ops::maxpool),
    ("Resize", ops::resize),
    ("Upsample", ops::resize),
    ("Reshape", ops::reshape),
    ("Flatten", ops::reshape),
    ("Transpose", ops::transpose),
    ("Identity", ops::reshape),
    ("Constant", ops::constant),
];

const OP_NAMES: [&str; OPS.len()] = {
    let mut names = [""; OPS.len()];
    let mut i = 0;
    while i < OPS.len() {
        names[i] = OPS[i].0;
        i += 1;
    }
    names
};

/// The operators this engine runs (the names of [`OPS`]).
pub(crate) const SUPPORTED: &[&str] = &OP_NAMES;

/// Builds every node of `b`'s model not folded into an earlier one, in graph order.
pub(super) fn build_nodes(b: &mut Builder<'_>) -> Result<(), EngineError> {
    let model = b.model;
    for (idx, node) in model.nodes.iter().enumerate() {
        if !b.skip[idx] {
            build_node(b, idx, node)?;
        }
    }
    Ok(())
}

/// Builds one node with the builder of its operator.
fn build_node(b: &mut Builder<'_>, idx: usize, node: &Node) -> Result<(), EngineError> {
    match OPS.iter().find(|(op, _)| *op == node.op_type) {
        Some((_, build)) => build(b, idx, node),
        None => Err(node.bad(format!(
            "operator `{}` is not supported by the native engine (it runs {}); use the `tract` or `ort` backend for this model",
            node.op_type,
            SUPPORTED.join(", ")
        ))),
    }
}
