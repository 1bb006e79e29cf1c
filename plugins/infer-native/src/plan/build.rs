//! The builder state the operator builders share (see `dispatch` for the table of operators);
//! fusions that look past one node (SiLU into a convolution, residual `Add`s into a 1x1
//! convolution's store) live here too.

use std::collections::HashMap;

use super::steps::{Binary, Conv, ConvKind, Step, Value};
use crate::error::EngineError;
use crate::isa::Isa;
use crate::kernels::BinOp;
use crate::onnx::{Const, Model, Node};

/// The state of plan building.
pub(super) struct Builder<'a> {
    pub(super) model: &'a Model,
    pub(super) values: HashMap<String, Value>,
    pub(super) shapes: Vec<Vec<usize>>,
    pub(super) steps: Vec<Step>,
    /// How many nodes read each value name (graph outputs count as a reader).
    pub(super) readers: HashMap<&'a str, usize>,
    /// Slots written by a Gather step: its source slot, start offset and element strides.
    pub(super) gathers: HashMap<usize, (usize, usize, Vec<isize>)>,
    /// Nodes already folded into an earlier node's step (the Sigmoid and Mul of a fused SiLU).
    pub(super) skip: Vec<bool>,
    /// Constants used as runtime operands: their slots and values.
    pub(super) consts: Vec<(usize, Vec<f32>)>,
    /// The kernels the plan runs (some convolution kinds exist only with AVX-512).
    pub(super) isa: Isa,
}

pub(super) fn f32_const(shape: Vec<usize>, data: Vec<f32>) -> Value {
    Value::Const(Const::F32 { shape, data })
}

impl<'a> Builder<'a> {
    /// A builder for `model`, with the kernels of `isa`, its constants known and nothing else.
    pub(super) fn new(model: &'a Model, isa: Isa) -> Self {
        let mut readers: HashMap<&str, usize> = HashMap::new();
        for n in &model.nodes {
            for i in &n.inputs {
                *readers.entry(i.as_str()).or_default() += 1;
            }
        }
        for o in &model.outputs {
            *readers.entry(o.as_str()).or_default() += 1;
        }
        Builder {
            model,
            values: model
                .consts
                .iter()
                .map(|(k, v)| (k.clone(), Value::Const(v.clone())))
                .collect(),
            shapes: Vec::new(),
            steps: Vec::new(),
            readers,
            gathers: HashMap::new(),
            skip: vec![false; model.nodes.len()],
            consts: Vec::new(),
            isa,
        }
    }

    pub(super) fn new_slot(&mut self, shape: Vec<usize>) -> usize {
        self.shapes.push(shape);
        self.shapes.len() - 1
    }

    pub(super) fn input(&self, node: &Node, i: usize) -> Result<&Value, EngineError> {
        let name = node
            .inputs
            .get(i)
            .filter(|n| !n.is_empty())
            .ok_or_else(|| node.bad(format!("input {i} is missing")))?;
        self.values
            .get(name)
            .ok_or_else(|| node.bad(format!("input `{name}` is not produced before this node")))
    }

    pub(super) fn opt_input(&self, node: &Node, i: usize) -> Result<Option<&Value>, EngineError> {
        match node.inputs.get(i) {
            Some(n) if !n.is_empty() => self.input(node, i).map(Some),
            _ => Ok(None),
        }
    }

    pub(super) fn shape_of(&self, v: &Value) -> Vec<usize> {
        match v {
            Value::Slot(s) => self.shapes[*s].clone(),
            Value::Const(c) => c.shape().to_vec(),
        }
    }

    /// The slot holding a value, materialising a constant used as a runtime operand.
    pub(super) fn slot(&mut self, v: &Value) -> usize {
        match v {
            Value::Slot(s) => *s,
            Value::Const(c) => {
                let s = self.new_slot(c.shape().to_vec());
                self.consts.push((s, c.as_f32()));
                s
            }
        }
    }

    pub(super) fn constant(
        &self,
        node: &Node,
        i: usize,
        what: &str,
    ) -> Result<Option<Const>, EngineError> {
        match self.opt_input(node, i)? {
            None => Ok(None),
            Some(Value::Const(c)) => Ok(Some(c.clone())),
            Some(Value::Slot(_)) => Err(node.bad(format!(
                "{what} (input {i}) is computed at run time; this engine needs it constant"
            ))),
        }
    }

    pub(super) fn set_output(&mut self, node: &Node, v: Value) {
        if let Some(name) = node.outputs.first() {
            self.values.insert(name.clone(), v);
        }
    }
}

/// If `node` (a Conv) is followed by `Sigmoid(y)` and `Mul(y, sigmoid)` and nothing else reads
/// `y` or the sigmoid, the indices of those two nodes and the Mul's output.
pub(super) fn silu_after(b: &Builder, idx: usize, y: &str) -> Option<(usize, usize)> {
    let nodes = &b.model.nodes;
    if b.readers.get(y).copied() != Some(2) {
        return None;
    }
    let sig = (idx + 1..nodes.len()).find(|&j| nodes[j].inputs.iter().any(|i| i == y))?;
    if nodes[sig].op_type != "Sigmoid" {
        return None;
    }
    let s_out = nodes[sig].outputs.first()?;
    if b.readers.get(s_out.as_str()).copied() != Some(1) {
        return None;
    }
    let mul = (sig + 1..nodes.len()).find(|&j| nodes[j].inputs.iter().any(|i| i == s_out))?;
    let m = &nodes[mul];
    let pair_ok = m.inputs.len() == 2
        && ((m.inputs[0] == *y && m.inputs[1] == *s_out)
            || (m.inputs[1] == *y && m.inputs[0] == *s_out));
    (m.op_type == "Mul" && pair_ok).then_some((sig, mul))
}

/// Folds `Add(conv, r)` into the 1x1 convolution that computes `conv` when the two operands and
/// the sum have one shape and nothing else reads the convolution's output: the convolution adds
/// `r` as it stores (after its activation) and writes the sum's slot, and the Add step goes.
pub(super) fn fuse_residuals(steps: &mut Vec<Step>, shapes: &[Vec<usize>], outputs: &[usize]) {
    let mut readers = vec![0usize; shapes.len()];
    for step in steps.iter() {
        for x in step.reads() {
            readers[x] += 1;
        }
    }
    for &o in outputs {
        readers[o] += 1;
    }
    let mut producer: Vec<Option<usize>> = vec![None; shapes.len()];
    for (i, step) in steps.iter().enumerate() {
        if let Some(y) = step.output() {
            producer[y] = Some(i);
        }
    }
    let mut gone = vec![false; steps.len()];
    for i in 0..steps.len() {
        let Step::Binary(Binary {
            op: BinOp::Add,
            a,
            b,
            y,
            ..
        }) = steps[i]
        else {
            continue;
        };
        if shapes[a] != shapes[y] || shapes[b] != shapes[y] || a == b {
            continue;
        }
        // Either operand may be the convolution; the other must exist before it runs.
        for (c, r) in [(a, b), (b, a)] {
            let Some(p) = producer[c] else { continue };
            let ready = producer[r].is_none_or(|q| q < p);
            if let Step::Conv(Conv {
                kind: ConvKind::Pointwise,
                y: cy,
                residual: res @ None,
                ..
            }) = &mut steps[p]
            {
                if readers[c] == 1 && ready {
                    *res = Some(r);
                    *cy = y;
                    gone[i] = true;
                    break;
                }
            }
        }
    }
    let mut k = 0;
    steps.retain(|_| {
        k += 1;
        !gone[k - 1]
    });
}
