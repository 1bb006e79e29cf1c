//! One builder per operator (see the table in `build`): each reads its node's inputs and
//! attributes, checks them, and adds steps or folds the node into a constant.

use std::sync::Arc;

use super::build::{f32_const, silu_after, Builder};
use super::shape::{axis, broadcast, window};
use super::steps::{Binary, Concat, Conv, ConvKind, Direct, Gather, Step, Value};
use crate::error::EngineError;
use crate::isa::Isa;
use crate::kernels::{self, Act, BinOp, Window};
use crate::onnx::{Attr, Const, Node};
use crate::pointwise::PackedWeights;

/// `Constant`: a value from its `value`, `value_ints`, `value_int` or `value_float` attribute.
pub(super) fn constant(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let c = match node.attrs.get("value") {
        Some(Attr::Tensor(t)) => t.clone(),
        _ => {
            if let Some(v) = node.ints("value_ints")? {
                Const::I64 {
                    shape: vec![v.len()],
                    data: v,
                }
            } else if let Some(Attr::Int(v)) = node.attrs.get("value_int") {
                Const::I64 {
                    shape: vec![],
                    data: vec![*v],
                }
            } else if let Some(Attr::Float(v)) = node.attrs.get("value_float") {
                Const::F32 {
                    shape: vec![],
                    data: vec![*v],
                }
            } else {
                return Err(node.bad("a Constant without a tensor value"));
            }
        }
    };
    b.set_output(node, Value::Const(c));
    Ok(())
}

/// How a convolution with weight `[cout, cin_g, kh, kw]`, `groups` groups and window `g` over
/// `cin` channels is computed.
fn conv_kind(
    isa: Isa,
    g: &Window,
    groups: usize,
    cin: usize,
    cout: usize,
    cin_g: usize,
) -> ConvKind {
    let unit = g.kh == 1 && g.kw == 1 && g.sh == 1 && g.sw == 1;
    if groups == 1 && unit && g.pt == 0 && g.pl == 0 && g.oh == g.ih && g.ow == g.iw {
        ConvKind::Pointwise
    } else if groups == cin && cout == cin && cin_g == 1 {
        ConvKind::Depthwise(Box::new(kernels::Depthwise::new(g, isa)))
    } else if groups == 1 && g.sh == 1 && g.sw == 1 && g.dh == 1 && g.dw == 1 && isa.avx512() {
        ConvKind::Direct(Box::new(Direct::new(g, cin)))
    } else {
        ConvKind::General
    }
}

/// `Conv` (2-D, constant weight and bias), with a following SiLU fused in.
pub(super) fn conv(b: &mut Builder<'_>, idx: usize, node: &Node) -> Result<(), EngineError> {
    let xv = b.input(node, 0)?.clone();
    let xs = b.shape_of(&xv);
    let wc = b
        .constant(node, 1, "the weight")?
        .ok_or_else(|| node.bad("no weight"))?;
    let ws = wc.shape().to_vec();
    if ws.len() != 4 {
        return Err(node.bad(format!(
            "weight of shape {ws:?}: only 2-D convolutions are supported"
        )));
    }
    let groups = node.int("group", 1)?.max(1) as usize;
    let (cout, cin_g, kh, kw) = (ws[0], ws[1], ws[2], ws[3]);
    if let Some(k) = node.ints("kernel_shape")? {
        if k != [kh as i64, kw as i64] {
            return Err(node.bad(format!(
                "kernel_shape {k:?} disagrees with the weight {ws:?}"
            )));
        }
    }
    let g = window(node, &xs, (kh, kw))?;
    let cin = xs[1];
    if cin != cin_g * groups || cout % groups != 0 {
        return Err(node.bad(format!(
            "input of {cin} channels, weight {ws:?} and {groups} groups do not fit"
        )));
    }
    let bias = match b.constant(node, 2, "the bias")? {
        Some(c) if c.shape().iter().product::<usize>() == cout => c.as_f32(),
        Some(c) => {
            return Err(node.bad(format!("bias of shape {:?} for {cout} outputs", c.shape())))
        }
        None => vec![0.0; cout],
    };
    let kind = conv_kind(b.isa, &g, groups, cin, cout, cin_g);
    let x = b.slot(&xv);
    let out_name = node.outputs.first().ok_or_else(|| node.bad("no output"))?;
    let (act, last) = match silu_after(b, idx, out_name) {
        Some((sig, mul)) => {
            b.skip[sig] = true;
            b.skip[mul] = true;
            (Act::Silu, &b.model.nodes[mul])
        }
        None => (Act::None, node),
    };
    let y = b.new_slot(vec![xs[0], cout, g.oh, g.ow]);
    let wdata = wc.as_f32();
    let k = cin_g * kh * kw;
    let cout_g = cout / groups;
    let packed = match kind {
        ConvKind::Depthwise(_) => Vec::new(),
        _ => (0..groups)
            .map(|gi| PackedWeights::new(&wdata[gi * cout_g * k..(gi + 1) * cout_g * k], cout_g, k))
            .collect(),
    };
    b.steps.push(Step::Conv(Conv {
        x,
        y,
        kind,
        packed: Arc::new(packed),
        w: Arc::new(wdata),
        bias: Arc::new(bias),
        groups,
        batch: xs[0],
        cin,
        cout,
        g,
        act,
        residual: None,
    }));
    let out = last.outputs[0].clone();
    b.values.insert(out, Value::Slot(y));
    Ok(())
}

/// `Relu`, `Sigmoid`, `Exp`; a Sigmoid followed by `Mul(x, sigmoid)` with no other reader
/// becomes one SiLU step.
pub(super) fn unary(b: &mut Builder<'_>, idx: usize, node: &Node) -> Result<(), EngineError> {
    let op = node.op_type.as_str();
    let xv = b.input(node, 0)?.clone();
    let shape = b.shape_of(&xv);
    let mut act = match op {
        "Relu" => Act::Relu,
        "Sigmoid" => Act::Sigmoid,
        _ => Act::None,
    };
    let mut out_node = node;
    if op == "Sigmoid" {
        if let Some(m) = silu_mul(b, idx, node) {
            b.skip[m] = true;
            act = Act::Silu;
            out_node = &b.model.nodes[m];
        }
    }
    let x = b.slot(&xv);
    let y = b.new_slot(shape);
    b.steps.push(Step::Unary {
        x,
        y,
        act,
        exp: op == "Exp",
    });
    b.set_output(out_node, Value::Slot(y));
    Ok(())
}

/// The `Mul(x, sigmoid)` after Sigmoid node `idx` when nothing else reads the sigmoid.
fn silu_mul(b: &Builder<'_>, idx: usize, node: &Node) -> Option<usize> {
    let (xname, sname) = (node.inputs.first()?, node.outputs.first()?);
    if b.readers.get(sname.as_str()).copied() != Some(1) {
        return None;
    }
    let nodes = &b.model.nodes;
    let m = (idx + 1..nodes.len()).find(|&j| nodes[j].inputs.iter().any(|i| i == sname))?;
    let mn = &nodes[m];
    (mn.op_type == "Mul" && mn.inputs.len() == 2 && mn.inputs.iter().any(|i| i == xname))
        .then_some(m)
}

/// `Add`, `Sub`, `Mul`, `Div`, with broadcasting.
pub(super) fn binary(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let av = b.input(node, 0)?.clone();
    let bv = b.input(node, 1)?.clone();
    let (sa_shape, sb_shape) = (b.shape_of(&av), b.shape_of(&bv));
    let shape = broadcast(node, &sa_shape, &sb_shape)?;
    let op = match node.op_type.as_str() {
        "Add" => BinOp::Add,
        "Sub" => BinOp::Sub,
        "Mul" => BinOp::Mul,
        _ => BinOp::Div,
    };
    let a = b.slot(&av);
    let bb = b.slot(&bv);
    let y = b.new_slot(shape.clone());
    b.steps.push(Step::Binary(Binary {
        op,
        a,
        b: bb,
        y,
        sa: kernels::broadcast_strides(&sa_shape, &shape),
        sb: kernels::broadcast_strides(&sb_shape, &shape),
        shape,
    }));
    b.set_output(node, Value::Slot(y));
    Ok(())
}

/// `Concat`.
pub(super) fn concat(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let vals: Vec<Value> = (0..node.inputs.len())
        .map(|i| b.input(node, i).cloned())
        .collect::<Result<_, _>>()?;
    if vals.is_empty() {
        return Err(node.bad("no inputs"));
    }
    let shapes: Vec<Vec<usize>> = vals.iter().map(|v| b.shape_of(v)).collect();
    let ax = axis(node, node.int("axis", 0)?, shapes[0].len())?;
    let mut out = shapes[0].clone();
    out[ax] = 0;
    for s in &shapes {
        if s.len() != out.len() || s.iter().enumerate().any(|(i, &d)| i != ax && d != out[i]) {
            return Err(node.bad(format!(
                "inputs of shapes {shapes:?} cannot be joined on axis {ax}"
            )));
        }
        out[ax] += s[ax];
    }
    let outer: usize = out[..ax].iter().product();
    let blocks = shapes.iter().map(|s| s[ax..].iter().product()).collect();
    let xs = vals.iter().map(|v| b.slot(v)).collect();
    let y = b.new_slot(out);
    let copy = vec![true; vals.len()];
    b.steps.push(Step::Concat(Concat {
        xs,
        y,
        outer,
        blocks,
        copy,
    }));
    b.set_output(node, Value::Slot(y));
    Ok(())
}

/// A Slice's starts, ends, axes and steps (inputs from opset 10, attributes before).
type SliceArgs = (Vec<i64>, Vec<i64>, Vec<i64>, Vec<i64>);

fn slice_args(b: &Builder<'_>, node: &Node) -> Result<SliceArgs, EngineError> {
    let (starts, ends, axes, steps) = if b.model.opset >= 10 {
        let get = |i: usize, what: &str| -> Result<Option<Vec<i64>>, EngineError> {
            Ok(b.constant(node, i, what)?.map(|c| c.as_i64()))
        };
        (
            get(1, "starts")?.ok_or_else(|| node.bad("no starts"))?,
            get(2, "ends")?.ok_or_else(|| node.bad("no ends"))?,
            get(3, "axes")?,
            get(4, "steps")?,
        )
    } else {
        (
            node.ints("starts")?.ok_or_else(|| node.bad("no starts"))?,
            node.ints("ends")?.ok_or_else(|| node.bad("no ends"))?,
            node.ints("axes")?,
            None,
        )
    };
    let axes = axes.unwrap_or_else(|| (0..starts.len() as i64).collect());
    let steps = steps.unwrap_or_else(|| vec![1; starts.len()]);
    if ends.len() != starts.len() || axes.len() != starts.len() || steps.len() != starts.len() {
        return Err(node.bad("starts, ends, axes and steps differ in length"));
    }
    Ok((starts, ends, axes, steps))
}

/// A slice of an input of `shape` as a strided gather.
struct SliceGather {
    out: Vec<usize>,
    /// Element strides of the output's axes in the input, and the first element read.
    strides: Vec<isize>,
    start: usize,
    /// Per axis: first index and step (for composing with an earlier slice).
    per_axis: Vec<(usize, isize)>,
}

fn slice_gather(node: &Node, shape: &[usize], args: SliceArgs) -> Result<SliceGather, EngineError> {
    let (starts, ends, axes, steps) = args;
    let rank = shape.len();
    let st = kernels::strides(shape);
    let mut out = shape.to_vec();
    let mut estr: Vec<isize> = st.iter().map(|&s| s as isize).collect();
    let mut start_off = 0usize;
    let mut per_axis: Vec<(usize, isize)> = vec![(0, 1); rank];
    for i in 0..starts.len() {
        let a = axis(node, axes[i], rank)?;
        let d = shape[a] as i64;
        let step = steps[i];
        if step == 0 {
            return Err(node.bad("a step of 0"));
        }
        let norm = |v: i64| if v < 0 { v + d } else { v };
        let (s, e) = if step > 0 {
            (norm(starts[i]).clamp(0, d), norm(ends[i]).clamp(0, d))
        } else {
            (
                norm(starts[i]).clamp(0, d - 1),
                norm(ends[i]).clamp(-1, d - 1),
            )
        };
        let count = if step > 0 {
            if e > s {
                (e - s + step - 1) / step
            } else {
                0
            }
        } else if s > e {
            (s - e + (-step) - 1) / (-step)
        } else {
            0
        };
        out[a] = count as usize;
        if count > 0 {
            start_off += s as usize * st[a];
            per_axis[a] = (s as usize, step as isize);
        }
        estr[a] = st[a] as isize * step as isize;
    }
    Ok(SliceGather {
        out,
        strides: estr,
        start: start_off,
        per_axis,
    })
}

/// `Slice`: folded on constants, else a gather (merged with the gather of a slice it reads).
pub(super) fn slice(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let xv = b.input(node, 0)?.clone();
    let shape = b.shape_of(&xv);
    let args = slice_args(b, node)?;
    let sg = slice_gather(node, &shape, args)?;
    let out = sg.out;
    match xv {
        Value::Const(c) => {
            // Shape arithmetic on constants: fold now.
            let data = c.as_f32();
            let mut y = vec![0.0; out.iter().product()];
            if !y.is_empty() {
                kernels::gather_strided(b.isa, &data, sg.start, &sg.strides, &out, &mut y);
            }
            b.set_output(node, f32_const(out, y));
        }
        Value::Slot(x) => {
            let (mut src, mut start, mut strides) = (x, sg.start, sg.strides);
            // A slice of a gather that nothing else reads (YOLOX's Focus: rows, then columns):
            // one gather from the original, the intermediate never computed.
            let only_reader = b.readers.get(node.inputs[0].as_str()).copied() == Some(1);
            if let (true, Some((s0, start0, strides0))) = (only_reader, b.gathers.get(&x).cloned())
            {
                if let Some(pos) = b.steps.iter().position(|st| st.output() == Some(x)) {
                    b.steps.remove(pos);
                    src = s0;
                    start = start0
                        + sg.per_axis
                            .iter()
                            .zip(&strides0)
                            .map(|(&(s, _), &k)| s as isize * k)
                            .sum::<isize>() as usize;
                    strides = sg
                        .per_axis
                        .iter()
                        .zip(&strides0)
                        .map(|(&(_, step), &k)| step * k)
                        .collect();
                }
            }
            let y = b.new_slot(out.clone());
            if !out.contains(&0) {
                b.gathers.insert(y, (src, start, strides.clone()));
                b.steps.push(Step::Gather(Gather {
                    x: src,
                    y,
                    start,
                    strides,
                    shape: out,
                }));
            }
            b.set_output(node, Value::Slot(y));
        }
    }
    Ok(())
}

/// `MaxPool` (2-D, no Indices output).
pub(super) fn maxpool(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let xv = b.input(node, 0)?.clone();
    let xs = b.shape_of(&xv);
    if node.outputs.len() > 1 && node.outputs[1..].iter().any(|o| !o.is_empty()) {
        return Err(node.bad("the Indices output is not supported"));
    }
    if node.int("storage_order", 0)? != 0 {
        return Err(node.bad("storage_order 1 is not supported"));
    }
    let k = node
        .ints("kernel_shape")?
        .ok_or_else(|| node.bad("no kernel_shape"))?;
    if k.len() != 2 || k.iter().any(|&v| v < 1) {
        return Err(node.bad(format!("kernel_shape {k:?}: only 2-D pooling is supported")));
    }
    let g = window(node, &xs, (k[0] as usize, k[1] as usize))?;
    let x = b.slot(&xv);
    let y = b.new_slot(vec![xs[0], xs[1], g.oh, g.ow]);
    b.steps.push(Step::MaxPool {
        x,
        y,
        planes: xs[0] * xs[1],
        g,
    });
    b.set_output(node, Value::Slot(y));
    Ok(())
}

/// The output shape and per-axis scale of a Resize or Upsample on an input of shape `xs`.
fn resize_shape(
    b: &Builder<'_>,
    node: &Node,
    xs: &[usize],
) -> Result<(Vec<usize>, Vec<f32>), EngineError> {
    let upsample = node.op_type == "Upsample";
    // Scales and sizes: Upsample(X, scales) (opset 9) / Resize(X, scales) (10) /
    // Resize(X, roi, scales, sizes) (11+).
    let (scales, sizes) = if upsample || b.model.opset < 11 {
        let s = match b.constant(node, 1, "scales")? {
            Some(c) => c.as_f32(),
            None => node
                .floats("scales")?
                .ok_or_else(|| node.bad("no scales"))?,
        };
        (Some(s), None)
    } else {
        let s = b
            .constant(node, 2, "scales")?
            .map(|c| c.as_f32())
            .filter(|v| !v.is_empty());
        let z = b
            .constant(node, 3, "sizes")?
            .map(|c| c.as_i64())
            .filter(|v| !v.is_empty());
        (s, z)
    };
    let rank = xs.len();
    match (scales, sizes) {
        (_, Some(z)) if z.len() == rank => Ok((
            z.iter().map(|&v| v.max(0) as usize).collect(),
            z.iter()
                .zip(xs)
                .map(|(&o, &i)| o as f32 / i as f32)
                .collect(),
        )),
        (Some(s), _) if s.len() == rank => Ok((
            s.iter()
                .zip(xs)
                .map(|(&f, &i)| (f * i as f32).floor() as usize)
                .collect(),
            s,
        )),
        _ => Err(node.bad(format!("scales or sizes of rank {rank} are needed"))),
    }
}

/// The source index along one axis (input size `i`, output size `o`, scale `s`) of each
/// output index, per the node's coordinate transformation and nearest modes.
fn resize_map(
    node: &Node,
    (ctm, nearest): (&str, &str),
    (i, o, s): (usize, usize, f32),
) -> Result<Vec<usize>, EngineError> {
    let mut m = Vec::with_capacity(o);
    for oi in 0..o {
        let src = match ctm {
            "asymmetric" => oi as f32 / s,
            "half_pixel" => (oi as f32 + 0.5) / s - 0.5,
            "pytorch_half_pixel" => {
                if o > 1 {
                    (oi as f32 + 0.5) / s - 0.5
                } else {
                    0.0
                }
            }
            "align_corners" => {
                if o > 1 {
                    oi as f32 * (i as f32 - 1.0) / (o as f32 - 1.0)
                } else {
                    0.0
                }
            }
            other => {
                return Err(node.bad(format!(
                    "coordinate_transformation_mode `{other}` is not supported"
                )))
            }
        };
        let r = match nearest {
            "floor" => src.floor(),
            "ceil" => src.ceil(),
            "round_prefer_floor" => {
                if src.fract() == 0.5 {
                    src.floor()
                } else {
                    src.round()
                }
            }
            "round_prefer_ceil" => src.round(),
            other => return Err(node.bad(format!("nearest_mode `{other}` is not supported"))),
        };
        m.push((r.max(0.0) as usize).min(i.saturating_sub(1)));
    }
    Ok(m)
}

/// `Resize` and `Upsample` (nearest): an index gather.
pub(super) fn resize(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let upsample = node.op_type == "Upsample";
    let xv = b.input(node, 0)?.clone();
    let xs = b.shape_of(&xv);
    let mode = node.string("mode", "nearest")?;
    if mode != "nearest" {
        return Err(node.bad(format!("mode `{mode}`: only nearest resizing is supported")));
    }
    let ctm = node.string(
        "coordinate_transformation_mode",
        if upsample { "asymmetric" } else { "half_pixel" },
    )?;
    let nearest = node.string(
        "nearest_mode",
        if upsample {
            "floor"
        } else {
            "round_prefer_floor"
        },
    )?;
    let (out, scale) = resize_shape(b, node, &xs)?;
    // Source index along each axis, per output index.
    let maps: Vec<Vec<usize>> = (0..xs.len())
        .map(|a| resize_map(node, (&ctm, &nearest), (xs[a], out[a], scale[a])))
        .collect::<Result<_, _>>()?;
    let st = kernels::strides(&xs);
    let x = b.slot(&xv);
    let y = b.new_slot(out.clone());
    let offsets = Arc::new(resize_offsets(&maps, &st, &out));
    b.steps.push(Step::IndexGather { x, y, offsets });
    b.set_output(node, Value::Slot(y));
    Ok(())
}

/// Nearest resizing as an index gather: the source offset of every output element, computed
/// once (resize outputs are the upsampled feature maps of a detector neck: small).
fn resize_offsets(maps: &[Vec<usize>], st: &[usize], out: &[usize]) -> Vec<usize> {
    let total: usize = out.iter().product();
    let mut idx = vec![0usize; out.len()];
    let mut offsets = Vec::with_capacity(total);
    for _ in 0..total {
        offsets.push(
            idx.iter()
                .enumerate()
                .map(|(a, &i)| maps[a][i] * st[a])
                .sum(),
        );
        for a in (0..out.len()).rev() {
            idx[a] += 1;
            if idx[a] < out[a] {
                break;
            }
            idx[a] = 0;
        }
    }
    offsets
}

/// The output shape of a `Reshape` with shape spec `spec` (0 copies the input's dim unless
/// `allow_zero`, one -1 is inferred).
fn reshape_target(
    node: &Node,
    xs: &[usize],
    spec: &[i64],
    allow_zero: bool,
) -> Result<Vec<usize>, EngineError> {
    let total: usize = xs.iter().product();
    let mut out: Vec<usize> = Vec::new();
    let mut infer = None;
    for (i, &d) in spec.iter().enumerate() {
        match d {
            -1 if infer.is_none() => {
                infer = Some(i);
                out.push(1);
            }
            0 if !allow_zero => out.push(
                *xs.get(i)
                    .ok_or_else(|| node.bad("0 in the shape past the input's rank"))?,
            ),
            d if d >= 0 => out.push(d as usize),
            _ => return Err(node.bad(format!("shape {spec:?} is not valid"))),
        }
    }
    if let Some(i) = infer {
        let known: usize = out.iter().product();
        if known == 0 || !total.is_multiple_of(known) {
            return Err(node.bad(format!("cannot reshape {xs:?} into {spec:?}")));
        }
        out[i] = total / known;
    }
    Ok(out)
}

/// `Reshape`, `Flatten`, `Identity`: folded on constants, else a copy.
pub(super) fn reshape(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let xv = b.input(node, 0)?.clone();
    let xs = b.shape_of(&xv);
    let total: usize = xs.iter().product();
    let out = match node.op_type.as_str() {
        "Identity" => xs.clone(),
        "Flatten" => {
            let r = xs.len() as i64;
            let a = node.int("axis", 1)?;
            let a = if a < 0 { a + r } else { a };
            if a < 0 || a > r {
                return Err(node.bad(format!("axis {a} is out of range")));
            }
            let a = a as usize;
            vec![xs[..a].iter().product(), xs[a..].iter().product()]
        }
        _ => {
            let spec = b
                .constant(node, 1, "the shape")?
                .ok_or_else(|| node.bad("no shape"))?
                .as_i64();
            reshape_target(node, &xs, &spec, node.int("allowzero", 0)? != 0)?
        }
    };
    if out.iter().product::<usize>() != total {
        return Err(node.bad(format!(
            "cannot reshape {xs:?} ({total} values) into {out:?}"
        )));
    }
    match xv {
        Value::Const(c) => b.set_output(node, f32_const(out, c.as_f32())),
        Value::Slot(x) => {
            let y = b.new_slot(out);
            b.steps.push(Step::Copy { x, y });
            b.set_output(node, Value::Slot(y));
        }
    }
    Ok(())
}

/// `Transpose`: a gather.
pub(super) fn transpose(b: &mut Builder<'_>, _: usize, node: &Node) -> Result<(), EngineError> {
    let xv = b.input(node, 0)?.clone();
    let xs = b.shape_of(&xv);
    let rank = xs.len();
    let perm: Vec<usize> = match node.ints("perm")? {
        Some(p) => p
            .iter()
            .map(|&a| axis(node, a, rank))
            .collect::<Result<_, _>>()?,
        None => (0..rank).rev().collect(),
    };
    let mut seen = vec![false; rank];
    for &p in &perm {
        if p >= rank || std::mem::replace(&mut seen[p], true) {
            return Err(node.bad(format!("perm {perm:?} is not a permutation")));
        }
    }
    if perm.len() != rank {
        return Err(node.bad(format!("perm {perm:?} for rank {rank}")));
    }
    let st = kernels::strides(&xs);
    let out: Vec<usize> = perm.iter().map(|&p| xs[p]).collect();
    let estr: Vec<isize> = perm.iter().map(|&p| st[p] as isize).collect();
    let x = b.slot(&xv);
    let y = b.new_slot(out.clone());
    if !out.contains(&0) {
        b.steps.push(Step::Gather(Gather {
            x,
            y,
            start: 0,
            strides: estr,
            shape: out,
        }));
    }
    b.set_output(node, Value::Slot(y));
    Ok(())
}
