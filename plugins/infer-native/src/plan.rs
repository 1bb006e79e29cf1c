//! A model prepared for fixed input shapes: every value's shape known, constants folded into the
//! steps that use them, SiLU (`x * sigmoid(x)`) fused into the convolution that produces `x`, and
//! one buffer per value kept across runs.

use std::collections::HashMap;
use std::sync::Arc;

use crate::team::{split, Team};

use crate::kernels::{self, Act, BinOp, Window};
use crate::onnx::{Const, Model, Node};
use crate::pointwise::{self, PackedWeights, SharedOut};
use crate::EngineError;

/// The operators this engine runs.
pub(crate) const SUPPORTED: &[&str] = &[
    "Conv",
    "Relu",
    "Sigmoid",
    "Exp",
    "Add",
    "Sub",
    "Mul",
    "Div",
    "Concat",
    "Slice",
    "MaxPool",
    "Resize",
    "Upsample",
    "Reshape",
    "Flatten",
    "Transpose",
    "Identity",
    "Constant",
];

/// How a convolution is computed.
#[derive(Debug, Clone)]
enum ConvKind {
    /// 1x1, stride 1, no padding, one group: a matrix product.
    Pointwise,
    /// One filter per channel, with the kernel's set-up for the step's window.
    Depthwise(Box<kernels::Depthwise>),
    /// Stride 1, one group, no dilation, on an AVX-512 CPU: the register tile straight from a
    /// zero-padded copy of the input.
    Direct(Box<Direct>),
    /// Anything else: im2col and a matrix product per group.
    General,
}

/// The padded input layout of a [`ConvKind::Direct`] convolution.
#[derive(Debug, Clone)]
struct Direct {
    /// Row length and rows of each padded plane (one spare row).
    pitch: usize,
    rows: usize,
    /// Per weight column `(ci, ky, kx)`: where its input row starts, from the output pixel.
    offs: Vec<isize>,
}

impl Direct {
    fn new(g: &Window, cin: usize) -> Direct {
        let pitch = (g.iw + g.pl).max(g.ow + g.kw - 1);
        let rows = (g.ih + g.pt).max(g.oh + g.kh - 1) + 1;
        let pplane = rows * pitch;
        let offs = (0..cin)
            .flat_map(|c| {
                (0..g.kh).flat_map(move |ky| {
                    (0..g.kw).map(move |kx| (c * pplane + ky * pitch + kx) as isize)
                })
            })
            .collect();
        Direct { pitch, rows, offs }
    }
}

impl ConvKind {
    /// The kind's name, for profile labels.
    fn name(&self) -> &'static str {
        match self {
            ConvKind::Pointwise => "Pointwise",
            ConvKind::Depthwise(_) => "Depthwise",
            ConvKind::Direct(_) => "Direct",
            ConvKind::General => "General",
        }
    }
}

#[derive(Debug, Clone)]
enum Step {
    Conv {
        x: usize,
        y: usize,
        kind: ConvKind,
        /// `[groups][cout/groups][cin/groups * kh * kw]` (read by the depthwise kernel).
        w: Arc<Vec<f32>>,
        /// The same, packed for the matrix-product kernel, per group.
        packed: Arc<Vec<PackedWeights>>,
        bias: Arc<Vec<f32>>,
        groups: usize,
        batch: usize,
        cin: usize,
        cout: usize,
        g: Window,
        act: Act,
        /// A same-shaped value added after the activation (a residual connection folded into a
        /// 1x1 convolution's store).
        residual: Option<usize>,
    },
    Unary {
        x: usize,
        y: usize,
        act: Act,
        exp: bool,
    },
    Binary {
        op: BinOp,
        a: usize,
        b: usize,
        y: usize,
        sa: Vec<usize>,
        sb: Vec<usize>,
        shape: Vec<usize>,
    },
    Concat {
        xs: Vec<usize>,
        y: usize,
        /// Product of the dims before the axis, and each input's block size (dims from the axis).
        outer: usize,
        blocks: Vec<usize>,
        /// Per input: copied at run time, or false when it was written in place (see `Memory`).
        copy: Vec<bool>,
    },
    Gather {
        x: usize,
        y: usize,
        start: usize,
        strides: Vec<isize>,
        shape: Vec<usize>,
    },
    MaxPool {
        x: usize,
        y: usize,
        planes: usize,
        g: Window,
    },
    Copy {
        x: usize,
        y: usize,
    },
    /// `y[i] = x[offsets[i]]`.
    IndexGather {
        x: usize,
        y: usize,
        offsets: Arc<Vec<usize>>,
    },
}

/// Where a value lives.
#[derive(Debug, Clone)]
enum Value {
    /// A runtime buffer (slot index).
    Slot(usize),
    /// A constant from the file or folded at plan time.
    Const(Const),
}

/// A runnable plan.
#[derive(Debug)]
pub(crate) struct Plan {
    steps: Vec<Step>,
    mem: Memory,
    shapes: Vec<Vec<usize>>,
    inputs: Vec<usize>,
    outputs: Vec<usize>,
    scratch: Vec<f32>,
}

struct Builder<'a> {
    model: &'a Model,
    values: HashMap<String, Value>,
    shapes: Vec<Vec<usize>>,
    steps: Vec<Step>,
    /// How many nodes read each value name (graph outputs count as a reader).
    readers: HashMap<&'a str, usize>,
    /// Slots written by a Gather step: its source slot, start offset and element strides.
    gathers: HashMap<usize, (usize, usize, Vec<isize>)>,
}

fn f32_const(shape: Vec<usize>, data: Vec<f32>) -> Value {
    Value::Const(Const::F32 { shape, data })
}

impl<'a> Builder<'a> {
    fn new_slot(&mut self, shape: Vec<usize>) -> usize {
        self.shapes.push(shape);
        self.shapes.len() - 1
    }

    fn input(&self, node: &Node, i: usize) -> Result<&Value, EngineError> {
        let name = node
            .inputs
            .get(i)
            .filter(|n| !n.is_empty())
            .ok_or_else(|| node.bad(format!("input {i} is missing")))?;
        self.values
            .get(name)
            .ok_or_else(|| node.bad(format!("input `{name}` is not produced before this node")))
    }

    fn opt_input(&self, node: &Node, i: usize) -> Result<Option<&Value>, EngineError> {
        match node.inputs.get(i) {
            Some(n) if !n.is_empty() => self.input(node, i).map(Some),
            _ => Ok(None),
        }
    }

    fn shape_of(&self, v: &Value) -> Vec<usize> {
        match v {
            Value::Slot(s) => self.shapes[*s].clone(),
            Value::Const(c) => c.shape().to_vec(),
        }
    }

    /// The slot holding a value, materialising a constant used as a runtime operand.
    fn slot(&mut self, v: &Value, consts: &mut Vec<(usize, Vec<f32>)>) -> usize {
        match v {
            Value::Slot(s) => *s,
            Value::Const(c) => {
                let s = self.new_slot(c.shape().to_vec());
                consts.push((s, c.as_f32()));
                s
            }
        }
    }

    fn constant(&self, node: &Node, i: usize, what: &str) -> Result<Option<Const>, EngineError> {
        match self.opt_input(node, i)? {
            None => Ok(None),
            Some(Value::Const(c)) => Ok(Some(c.clone())),
            Some(Value::Slot(_)) => Err(node.bad(format!(
                "{what} (input {i}) is computed at run time; this engine needs it constant"
            ))),
        }
    }

    fn set_output(&mut self, node: &Node, v: Value) {
        if let Some(name) = node.outputs.first() {
            self.values.insert(name.clone(), v);
        }
    }
}

/// Output size of a window along one axis, per ONNX's pads or auto_pad rules, and the leading pad.
#[allow(clippy::too_many_arguments)]
fn window_axis(
    node: &Node,
    input: usize,
    k: usize,
    s: usize,
    d: usize,
    pads: (usize, usize),
    auto_pad: &str,
    ceil: bool,
) -> Result<(usize, usize), EngineError> {
    let reach = d * (k - 1) + 1;
    let (out, lead) = match auto_pad {
        "NOTSET" | "" => {
            let span = input + pads.0 + pads.1;
            if span < reach {
                return Err(node.bad(format!(
                    "the window ({reach} wide) is larger than the padded input ({span})"
                )));
            }
            let mut out = if ceil {
                (span - reach).div_ceil(s) + 1
            } else {
                (span - reach) / s + 1
            };
            // ONNX/PyTorch rule: the last window must start inside the input or the leading pad.
            if ceil && (out - 1) * s >= input + pads.0 {
                out -= 1;
            }
            (out, pads.0)
        }
        "VALID" => {
            if input < reach {
                return Err(node.bad("the window is larger than the input"));
            }
            ((input - reach) / s + 1, 0)
        }
        "SAME_UPPER" | "SAME_LOWER" => {
            let out = input.div_ceil(s);
            let total = ((out - 1) * s + reach).saturating_sub(input);
            let lead = if auto_pad == "SAME_UPPER" {
                total / 2
            } else {
                total - total / 2
            };
            (out, lead)
        }
        other => return Err(node.bad(format!("auto_pad `{other}` is not an ONNX value"))),
    };
    Ok((out, lead))
}

/// The 2-D window of a Conv or MaxPool node over an NCHW input of shape `x`.
fn window(node: &Node, x: &[usize], kernel: (usize, usize)) -> Result<Window, EngineError> {
    if x.len() != 4 {
        return Err(node.bad(format!(
            "input of shape {x:?}: this engine runs 2-D windows over NCHW tensors only"
        )));
    }
    let two = |name: &str, default: usize| -> Result<(usize, usize), EngineError> {
        match node.ints(name)? {
            None => Ok((default, default)),
            Some(v) if v.len() == 2 && v.iter().all(|&e| e >= 1) => {
                Ok((v[0] as usize, v[1] as usize))
            }
            Some(v) => Err(node.bad(format!("`{name}` {v:?} is not two positive values"))),
        }
    };
    let (sh, sw) = two("strides", 1)?;
    let (dh, dw) = two("dilations", 1)?;
    let pads = match node.ints("pads")? {
        None => [0; 4],
        Some(p) if p.len() == 4 && p.iter().all(|&e| e >= 0) => {
            [p[0] as usize, p[1] as usize, p[2] as usize, p[3] as usize]
        }
        Some(p) => return Err(node.bad(format!("`pads` {p:?} is not four non-negative values"))),
    };
    let auto_pad = node.string("auto_pad", "NOTSET")?;
    let ceil = node.int("ceil_mode", 0)? != 0;
    let (kh, kw) = kernel;
    if kh == 0 || kw == 0 {
        return Err(node.bad("empty kernel"));
    }
    let (oh, pt) = window_axis(node, x[2], kh, sh, dh, (pads[0], pads[2]), &auto_pad, ceil)?;
    let (ow, pl) = window_axis(node, x[3], kw, sw, dw, (pads[1], pads[3]), &auto_pad, ceil)?;
    Ok(Window {
        kh,
        kw,
        sh,
        sw,
        dh,
        dw,
        pt,
        pl,
        ih: x[2],
        iw: x[3],
        oh,
        ow,
    })
}

fn broadcast(node: &Node, a: &[usize], b: &[usize]) -> Result<Vec<usize>, EngineError> {
    let rank = a.len().max(b.len());
    let mut out = vec![0; rank];
    for i in 0..rank {
        let da = if i + a.len() >= rank {
            a[i + a.len() - rank]
        } else {
            1
        };
        let db = if i + b.len() >= rank {
            b[i + b.len() - rank]
        } else {
            1
        };
        out[i] = match (da, db) {
            (x, y) if x == y => x,
            (1, y) => y,
            (x, 1) => x,
            _ => return Err(node.bad(format!("shapes {a:?} and {b:?} do not broadcast"))),
        };
    }
    Ok(out)
}

fn axis(node: &Node, a: i64, rank: usize) -> Result<usize, EngineError> {
    let r = rank as i64;
    if a < -r || a >= r {
        return Err(node.bad(format!("axis {a} is out of range for rank {rank}")));
    }
    Ok(if a < 0 { (a + r) as usize } else { a as usize })
}

impl Plan {
    /// Prepares `model` for these input shapes (in the model's input order).
    pub(crate) fn build(model: &Model, shapes: &[Vec<usize>]) -> Result<Plan, EngineError> {
        let mut readers: HashMap<&str, usize> = HashMap::new();
        for n in &model.nodes {
            for i in &n.inputs {
                *readers.entry(i.as_str()).or_default() += 1;
            }
        }
        for o in &model.outputs {
            *readers.entry(o.as_str()).or_default() += 1;
        }
        let mut b = Builder {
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
        };
        let mut inputs = Vec::new();
        for (info, shape) in model.inputs.iter().zip(shapes) {
            let s = b.new_slot(shape.clone());
            b.values.insert(info.name.clone(), Value::Slot(s));
            inputs.push(s);
        }
        let mut consts: Vec<(usize, Vec<f32>)> = Vec::new();
        let mut skip = vec![false; model.nodes.len()];
        for idx in 0..model.nodes.len() {
            if skip[idx] {
                continue;
            }
            let node = &model.nodes[idx];
            build_node(&mut b, idx, node, &mut skip, &mut consts)?;
        }
        let mut outputs = Vec::new();
        for name in &model.outputs {
            let v =
                b.values.get(name).cloned().ok_or_else(|| {
                    EngineError::Model(format!("output `{name}` is never produced"))
                })?;
            outputs.push(b.slot(&v, &mut consts));
        }
        let mut steps = b.steps;
        fuse_residuals(&mut steps, &b.shapes, &outputs);
        let kept: Vec<usize> = inputs.iter().chain(&outputs).copied().collect();
        let mem = Memory::new(&b.shapes, &mut steps, consts, &kept);
        Ok(Plan {
            steps,
            mem,
            shapes: b.shapes,
            inputs,
            outputs,
            scratch: Vec::new(),
        })
    }

    /// Runs like [`run`](Self::run) and returns the wall time of each step, labelled by its kind
    /// and output shape (for the `profile` example).
    pub(crate) fn run_timed(&mut self, inputs: &[&[f32]], team: &Team) -> Vec<(String, f64)> {
        for (&slot, data) in self.inputs.iter().zip(inputs) {
            self.mem.get_mut(slot).copy_from_slice(data);
        }
        let team = (team.size() > 1).then_some(team);
        let _open = team.map(Team::open);
        let mut times = Vec::with_capacity(self.steps.len());
        for step in &self.steps {
            let t = std::time::Instant::now();
            exec(step, &mut self.mem, team, &mut self.scratch);
            let label = match step {
                Step::Conv {
                    kind, y, g, cin, ..
                } => format!(
                    "Conv {} {}x{} cin {cin} -> {:?}",
                    kind.name(),
                    g.kh,
                    g.kw,
                    self.shapes[*y]
                ),
                Step::Unary { y, .. } => format!("Unary {:?}", self.shapes[*y]),
                Step::Binary { y, .. } => format!("Binary {:?}", self.shapes[*y]),
                Step::Concat { y, .. } => format!("Concat {:?}", self.shapes[*y]),
                Step::Gather { y, .. } => format!("Gather {:?}", self.shapes[*y]),
                Step::MaxPool { y, g, .. } => {
                    format!("MaxPool {}x{} {:?}", g.kh, g.kw, self.shapes[*y])
                }
                Step::Copy { y, .. } => format!("Copy {:?}", self.shapes[*y]),
                Step::IndexGather { y, .. } => format!("Resize {:?}", self.shapes[*y]),
            };
            times.push((label, t.elapsed().as_secs_f64()));
        }
        times
    }

    /// Output shapes, in graph order.
    pub(crate) fn output_shapes(&self) -> Vec<Vec<usize>> {
        self.outputs
            .iter()
            .map(|&s| self.shapes[s].clone())
            .collect()
    }

    /// Runs on `inputs` (model order, shapes as planned) and returns the outputs.
    pub(crate) fn run(&mut self, inputs: &[&[f32]], team: &Team) -> Vec<(Vec<usize>, Vec<f32>)> {
        for (&slot, data) in self.inputs.iter().zip(inputs) {
            self.mem.get_mut(slot).copy_from_slice(data);
        }
        let team = (team.size() > 1).then_some(team);
        let _open = team.map(Team::open);
        for step in &self.steps {
            exec(step, &mut self.mem, team, &mut self.scratch);
        }
        self.outputs
            .iter()
            .map(|&s| (self.shapes[s].clone(), self.mem.get(s).to_vec()))
            .collect()
    }
}

/// Where each value slot lives: a range of one of a few buffers. A Concat whose inputs lie
/// side by side in its output (every axis before the joined one has size 1) gets those inputs as
/// views of its own buffer, so their producers write in place and the Concat copies nothing.
#[derive(Debug)]
struct Memory {
    bufs: Vec<Vec<f32>>,
    /// Per slot: buffer, offset, length.
    views: Vec<(usize, usize, usize)>,
}

impl Memory {
    /// Buffers for the slots of `shapes`: concat inputs as views of the concat's buffer, and
    /// values whose lifetimes do not overlap in one shared buffer, the most recently freed one
    /// first (so a step's output mostly lands in memory still in the cache). Constants and the
    /// `kept` slots (graph inputs and outputs) keep buffers of their own; slots no step touches
    /// (left behind by step folding) get none.
    fn new(
        shapes: &[Vec<usize>],
        steps: &mut [Step],
        consts: Vec<(usize, Vec<f32>)>,
        kept: &[usize],
    ) -> Memory {
        let n = shapes.len();
        let len: Vec<usize> = shapes.iter().map(|s| s.iter().product()).collect();
        // Which slots a step writes (in full); constants and graph inputs are written by none.
        let mut produced = vec![false; n];
        for step in steps.iter() {
            if let Some(y) = step.output() {
                produced[y] = true;
            }
        }
        let mut parent: Vec<Option<(usize, usize)>> = vec![None; n];
        for step in steps.iter_mut() {
            if let Step::Concat {
                xs,
                y,
                outer,
                blocks,
                copy,
            } = step
            {
                if *outer != 1 {
                    continue;
                }
                let mut off = 0;
                for (i, &x) in xs.iter().enumerate() {
                    let unique = xs.iter().filter(|&&o| o == x).count() == 1;
                    if unique && produced[x] && parent[x].is_none() && x != *y {
                        parent[x] = Some((*y, off));
                        copy[i] = false;
                    }
                    off += blocks[i];
                }
            }
        }
        let mut root_buf = vec![usize::MAX; n];
        let mut views = vec![(0, 0, 0); n];
        let root = |mut s: usize| {
            let mut off = 0;
            while let Some((p, o)) = parent[s] {
                off += o;
                s = p;
            }
            (s, off)
        };
        // Lifetime of each root buffer: the first step writing into it, the last step reading it.
        let mut first = vec![usize::MAX; n];
        let mut last = vec![0usize; n];
        let mut read = vec![false; n];
        for (i, step) in steps.iter().enumerate() {
            if let Some(y) = step.output() {
                let r = root(y).0;
                first[r] = first[r].min(i);
                last[r] = last[r].max(i);
            }
            for x in step.reads() {
                let r = root(x).0;
                last[r] = last[r].max(i);
                read[r] = true;
            }
        }
        let mut pinned = vec![false; n];
        for &o in kept.iter().chain(consts.iter().map(|(s, _)| s)) {
            pinned[root(o).0] = true;
        }
        // Buffer 0 is empty: the one of untouched slots.
        let mut bufs: Vec<Vec<f32>> = vec![Vec::new()];
        // Roots by the step that first writes them; pinned ones have buffers of their own.
        let mut born: Vec<Vec<usize>> = vec![Vec::new(); steps.len()];
        let mut dies: Vec<Vec<usize>> = vec![Vec::new(); steps.len()];
        let mut untouched = vec![false; n];
        for s in 0..n {
            if parent[s].is_some() {
                continue;
            }
            if pinned[s] || (first[s] == usize::MAX && read[s]) {
                root_buf[s] = bufs.len();
                bufs.push(vec![0.0; len[s]]);
            } else if first[s] == usize::MAX {
                root_buf[s] = 0;
                untouched[s] = true;
            } else {
                born[first[s]].push(s);
                dies[last[s]].push(s);
            }
        }
        let mut free: Vec<usize> = Vec::new();
        let mut sizes: Vec<usize> = bufs.iter().map(Vec::len).collect();
        for i in 0..steps.len() {
            for &s in &born[i] {
                // The most recently freed buffer that is big enough, else the most recently
                // freed one grown, else a new one.
                let pick = free
                    .iter()
                    .rposition(|&b| sizes[b] >= len[s])
                    .or_else(|| free.len().checked_sub(1));
                let b = match pick {
                    Some(k) => free.remove(k),
                    None => {
                        sizes.push(0);
                        sizes.len() - 1
                    }
                };
                sizes[b] = sizes[b].max(len[s]);
                root_buf[s] = b;
            }
            // Freed after the step: its outputs must not take its inputs' memory.
            for &s in &dies[i] {
                free.push(root_buf[s]);
            }
        }
        bufs.extend(sizes[bufs.len()..].iter().map(|&l| vec![0.0; l]));
        for (s, v) in views.iter_mut().enumerate() {
            let (r, off) = root(s);
            *v = if untouched[r] {
                (0, 0, 0)
            } else {
                (root_buf[r], off, len[s])
            };
        }
        for (s, data) in consts {
            let (b, o, l) = views[s];
            bufs[b][o..o + l].copy_from_slice(&data);
        }
        Memory { bufs, views }
    }

    fn get(&self, s: usize) -> &[f32] {
        let (b, o, l) = self.views[s];
        &self.bufs[b][o..o + l]
    }

    fn get_mut(&mut self, s: usize) -> &mut [f32] {
        let (b, o, l) = self.views[s];
        &mut self.bufs[b][o..o + l]
    }

    /// Slots `xs` to read and slot `y` to write, which must not overlap (views of one buffer
    /// are disjoint unless one contains the other: a Concat and its inputs).
    fn io(&mut self, xs: &[usize], y: usize) -> (Vec<&[f32]>, &mut [f32]) {
        let (yb, yo, yl) = self.views[y];
        for &x in xs {
            let (xb, xo, xl) = self.views[x];
            assert!(
                xb != yb || xo + xl <= yo || yo + yl <= xo,
                "a step reads and writes overlapping memory"
            );
        }
        let bufs = self.bufs.as_mut_ptr();
        // SAFETY: every range lies inside its buffer (built so in `new`), the written range
        // overlaps none of the read ones (checked above), and all borrows end with `self`'s.
        unsafe {
            let base = |b: usize| (*bufs.add(b)).as_mut_ptr();
            let ins = xs
                .iter()
                .map(|&x| {
                    let (b, o, l) = self.views[x];
                    std::slice::from_raw_parts(base(b).add(o) as *const f32, l)
                })
                .collect();
            (ins, std::slice::from_raw_parts_mut(base(yb).add(yo), yl))
        }
    }

    fn pair(&mut self, x: usize, y: usize) -> (&[f32], &mut [f32]) {
        let (mut ins, out) = self.io(&[x], y);
        (ins.remove(0), out)
    }
}

impl Step {
    /// The slots this step reads.
    fn reads(&self) -> Vec<usize> {
        match self {
            Step::Conv {
                x,
                residual: Some(r),
                ..
            } => vec![*x, *r],
            Step::Conv { x, .. }
            | Step::Unary { x, .. }
            | Step::Gather { x, .. }
            | Step::MaxPool { x, .. }
            | Step::Copy { x, .. }
            | Step::IndexGather { x, .. } => vec![*x],
            Step::Binary { a, b, .. } => vec![*a, *b],
            Step::Concat { xs, copy, .. } => xs
                .iter()
                .zip(copy)
                .filter(|(_, &c)| c)
                .map(|(&x, _)| x)
                .collect(),
        }
    }

    /// The slot this step writes.
    fn output(&self) -> Option<usize> {
        match self {
            Step::Conv { y, .. }
            | Step::Unary { y, .. }
            | Step::Binary { y, .. }
            | Step::Concat { y, .. }
            | Step::Gather { y, .. }
            | Step::MaxPool { y, .. }
            | Step::Copy { y, .. }
            | Step::IndexGather { y, .. } => Some(*y),
        }
    }
}

/// Folds `Add(conv, r)` into the 1x1 convolution that computes `conv` when the two operands and
/// the sum have one shape and nothing else reads the convolution's output: the convolution adds
/// `r` as it stores (after its activation) and writes the sum's slot, and the Add step goes.
fn fuse_residuals(steps: &mut Vec<Step>, shapes: &[Vec<usize>], outputs: &[usize]) {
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
        let Step::Binary {
            op: BinOp::Add,
            a,
            b,
            y,
            ..
        } = steps[i]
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
            if let Step::Conv {
                kind: ConvKind::Pointwise,
                y: cy,
                residual: res @ None,
                ..
            } = &mut steps[p]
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

/// Runs `f(range, &mut out[range])` on contiguous ranges of `out` (boundaries at multiples of 16),
/// one per part of `team`; on all of `out` at once without a team or below `min` values.
fn split_out(
    team: Option<&Team>,
    out: &mut [f32],
    min: usize,
    f: &(dyn Fn(std::ops::Range<usize>, &mut [f32]) + Sync),
) {
    let n = out.len();
    match team {
        Some(t) if n >= min => {
            let parts = t.parts();
            let ptr = SharedOut(out.as_mut_ptr());
            t.run(&|part| {
                let r = split(n, parts, part, 16);
                // SAFETY: parts take disjoint ranges of `out`, and `run` returns after all of
                // them, while `out` is still borrowed here.
                let o = unsafe { std::slice::from_raw_parts_mut(ptr.ptr().add(r.start), r.len()) };
                f(r, o);
            })
        }
        _ => f(0..n, out),
    }
}

thread_local! {
    /// Scratch space of the pool's workers, kept across steps and runs: a fresh buffer per task
    /// would be a large allocation (and its page faults) every time.
    static SCRATCH: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Runs `f` with this thread's scratch buffer.
fn with_scratch<R>(f: impl FnOnce(&mut Vec<f32>) -> R) -> R {
    SCRATCH.with(|s| match s.try_borrow_mut() {
        Ok(mut v) => f(&mut v),
        // Re-entered (a nested task on this thread): a private buffer, rather than a panic.
        Err(_) => f(&mut Vec::new()),
    })
}

/// Output pixels per im2col block: keeps the patch matrix near the L2 cache.
const IM2COL_BLOCK_BYTES: usize = 512 * 1024;

fn exec(step: &Step, mem: &mut Memory, team: Option<&Team>, scratch: &mut Vec<f32>) {
    let parts = team.map_or(1, Team::parts);
    match step {
        Step::Conv {
            x,
            y,
            kind,
            w,
            packed,
            bias,
            groups,
            batch,
            cin,
            cout,
            g,
            act,
            residual,
        } => {
            let (xin, res, yout) = match residual {
                Some(r) => {
                    let (ins, out) = mem.io(&[*x, *r], *y);
                    (ins[0], Some(ins[1]), out)
                }
                None => {
                    let (xin, out) = mem.pair(*x, *y);
                    (xin, None, out)
                }
            };
            let in_plane = g.ih * g.iw;
            let out_plane = g.oh * g.ow;
            for n in 0..*batch {
                let xb = &xin[n * cin * in_plane..(n + 1) * cin * in_plane];
                let yb = &mut yout[n * cout * out_plane..(n + 1) * cout * out_plane];
                match kind {
                    ConvKind::Pointwise => {
                        // SAFETY: yb is cout x out_plane, xb is cin x out_plane.
                        unsafe {
                            pointwise::product(
                                &packed[0],
                                bias,
                                *act,
                                xb.as_ptr(),
                                out_plane,
                                out_plane,
                                yb.as_mut_ptr(),
                                out_plane,
                                res.map(|r| r[n * cout * out_plane..].as_ptr()),
                                team,
                            )
                        };
                    }
                    ConvKind::Depthwise(dw) => {
                        let kk = g.kh * g.kw;
                        let out_ptr = SharedOut(yb.as_mut_ptr());
                        // Tall planes split by rows (each thread keeps to the part of the image
                        // it computed in earlier steps), short ones by channels.
                        let by_rows = g.oh >= 4 * parts;
                        let work = |part: usize, phase: &mut Vec<f32>| {
                            let (chans, rows) = if by_rows {
                                (0..*cout, split(g.oh, parts, part, 1))
                            } else {
                                (split(*cout, parts, part, 1), 0..g.oh)
                            };
                            for c in chans {
                                // SAFETY: plane c, rows `rows`: parts write disjoint rows or
                                // planes of yb, and `run` returns after all of them.
                                let out = unsafe {
                                    std::slice::from_raw_parts_mut(
                                        out_ptr.ptr().add(c * out_plane),
                                        out_plane,
                                    )
                                };
                                dw.plane(
                                    &xb[c * in_plane..(c + 1) * in_plane],
                                    &w[c * kk..(c + 1) * kk],
                                    bias[c],
                                    *act,
                                    out,
                                    phase,
                                    rows.clone(),
                                );
                            }
                        };
                        match team {
                            Some(t) if cout * out_plane >= 8 * 1024 => {
                                t.run(&|part| with_scratch(|phase| work(part, phase)))
                            }
                            _ => (0..parts).for_each(|part| work(part, scratch)),
                        }
                    }
                    ConvKind::Direct(d) => {
                        let pitch = d.pitch;
                        let pplane = d.rows * pitch;
                        if scratch.len() < cin * pplane {
                            scratch.resize(cin * pplane, 0.0);
                        }
                        // The padded planes, channels split over the team: the image rows,
                        // zeros around them (the buffer is shared scratch, so the borders are
                        // written every time).
                        let pad = SharedOut(scratch.as_mut_ptr());
                        let fill = |part: usize| {
                            for c in split(*cin, parts, part, 1) {
                                // SAFETY: plane c of the padded buffer (sized above); parts fill
                                // distinct planes and `run` joins them.
                                let dst = unsafe {
                                    std::slice::from_raw_parts_mut(
                                        pad.ptr().add(c * pplane),
                                        pplane,
                                    )
                                };
                                let src = &xb[c * in_plane..(c + 1) * in_plane];
                                dst[..g.pt * pitch].fill(0.0);
                                for (iy, row) in src.chunks_exact(g.iw).enumerate() {
                                    let d = &mut dst[(iy + g.pt) * pitch..(iy + g.pt + 1) * pitch];
                                    d[..g.pl].fill(0.0);
                                    d[g.pl..g.pl + g.iw].copy_from_slice(row);
                                    d[g.pl + g.iw..].fill(0.0);
                                }
                                dst[(g.ih + g.pt) * pitch..].fill(0.0);
                            }
                        };
                        match team {
                            Some(t) => t.run(&fill),
                            None => (0..parts).for_each(fill),
                        }
                        // SAFETY: the AVX-512 kernel is available (plan); the largest read is
                        // (oh-1)*pitch + ow-1 + offs.max() < cin*pplane (one spare row), and
                        // yb holds cout planes of oh*ow.
                        unsafe {
                            pointwise::direct(
                                &packed[0],
                                bias,
                                *act,
                                scratch.as_ptr(),
                                &d.offs,
                                pitch,
                                (g.oh, g.ow),
                                yb.as_mut_ptr(),
                                out_plane,
                                team,
                            )
                        };
                    }
                    ConvKind::General => {
                        let cin_g = cin / groups;
                        let cout_g = cout / groups;
                        let k = cin_g * g.kh * g.kw;
                        let rows_per_block =
                            (IM2COL_BLOCK_BYTES / (4 * k * g.ow).max(1)).clamp(1, g.oh);
                        let blocks: Vec<(usize, usize, usize)> = (0..*groups)
                            .flat_map(|gi| {
                                (0..g.oh)
                                    .step_by(rows_per_block)
                                    .map(move |oy0| (gi, oy0, (oy0 + rows_per_block).min(g.oh)))
                            })
                            .collect();
                        let out_ptr = SharedOut(yb.as_mut_ptr());
                        let work =
                            |cols: &mut Vec<f32>, &(gi, oy0, oy1): &(usize, usize, usize)| {
                                let width = (oy1 - oy0) * g.ow;
                                // im2col writes every value (zeros for padding).
                                cols.resize(k * width, 0.0);
                                kernels::im2col(
                                    &xb[gi * cin_g * in_plane..(gi + 1) * cin_g * in_plane],
                                    cin_g,
                                    g,
                                    oy0,
                                    oy1,
                                    cols,
                                );
                                // SAFETY: block (gi, oy0..oy1) writes rows gi*cout_g.. of columns
                                // oy0*ow..oy1*ow only; blocks are disjoint.
                                unsafe {
                                    pointwise::product(
                                        &packed[gi],
                                        &bias[gi * cout_g..(gi + 1) * cout_g],
                                        *act,
                                        cols.as_ptr(),
                                        width,
                                        width,
                                        out_ptr.ptr().add(gi * cout_g * out_plane + oy0 * g.ow),
                                        out_plane,
                                        None,
                                        None,
                                    )
                                };
                            };
                        match team {
                            Some(t) if blocks.len() > 1 => t.run(&|part| {
                                with_scratch(|cols| {
                                    for b in &blocks[split(blocks.len(), parts, part, 1)] {
                                        work(cols, b);
                                    }
                                })
                            }),
                            _ => blocks.iter().for_each(|b| work(scratch, b)),
                        }
                    }
                }
            }
        }
        Step::Unary { x, y, act, exp } => {
            let (xin, yout) = mem.pair(*x, *y);
            split_out(team, yout, 32 * 1024, &|r, o| {
                kernels::unary(&xin[r], o, *act, *exp)
            });
        }
        Step::Binary {
            op,
            a,
            b,
            y,
            sa,
            sb,
            shape,
        } => {
            let (ins, out) = mem.io(&[*a, *b], *y);
            let same = sa == sb && ins[0].len() == out.len() && ins[1].len() == out.len();
            if same {
                // Same shapes: a flat range, split over the team.
                split_out(team, out, 32 * 1024, &|r, o| {
                    kernels::binary_row(*op, &ins[0][r.clone()], 1, &ins[1][r], 1, o)
                });
            } else {
                kernels::binary(*op, ins[0], sa, ins[1], sb, shape, out);
            }
        }
        Step::Concat {
            xs,
            y,
            outer,
            blocks,
            copy,
        } => {
            if !copy.iter().any(|&c| c) {
                return; // every input was written in place
            }
            let sources: Vec<usize> = xs
                .iter()
                .zip(copy)
                .filter(|(_, &c)| c)
                .map(|(&x, _)| x)
                .collect();
            let (ins, out) = mem.io(&sources, *y);
            let row: usize = blocks.iter().sum();
            for o in 0..*outer {
                let mut at = o * row;
                let mut src = ins.iter();
                for (&bl, &c) in blocks.iter().zip(copy) {
                    if c {
                        let x = src.next().expect("one source per copied input");
                        out[at..at + bl].copy_from_slice(&x[o * bl..(o + 1) * bl]);
                    }
                    at += bl;
                }
            }
        }
        Step::Gather {
            x,
            y,
            start,
            strides,
            shape,
        } => {
            let (xin, yout) = mem.pair(*x, *y);
            // Split along the first axis longer than 1 (the axes before it have size 1, so each
            // part's output is one contiguous run).
            let axis = shape.iter().position(|&d| d > 1);
            match (team, axis) {
                (Some(t), Some(a)) if yout.len() >= 32 * 1024 => {
                    let inner: usize = shape[a + 1..].iter().product();
                    let out_ptr = SharedOut(yout.as_mut_ptr());
                    t.run(&|part| {
                        let r = split(shape[a], parts, part, 1);
                        if r.is_empty() {
                            return;
                        }
                        let mut sub = shape.clone();
                        sub[a] = r.len();
                        let first = *start as isize + r.start as isize * strides[a];
                        // SAFETY: parts write disjoint runs of yout; `run` joins them.
                        let o = unsafe {
                            std::slice::from_raw_parts_mut(
                                out_ptr.ptr().add(r.start * inner),
                                r.len() * inner,
                            )
                        };
                        let first = usize::try_from(first).expect("gather starts inside its input");
                        kernels::gather_strided(xin, first, strides, &sub, o);
                    })
                }
                _ => kernels::gather_strided(xin, *start, strides, shape, yout),
            }
        }
        Step::MaxPool { x, y, planes, g } => {
            let (xin, yout) = mem.pair(*x, *y);
            let (ip, op) = (g.ih * g.iw, g.oh * g.ow);
            match team {
                Some(t) if planes * op >= 16 * 1024 => {
                    let out_ptr = SharedOut(yout.as_mut_ptr());
                    t.run(&|part| {
                        with_scratch(|tmp| {
                            for c in split(*planes, parts, part, 1) {
                                // SAFETY: parts write disjoint planes; `run` joins them.
                                let out = unsafe {
                                    std::slice::from_raw_parts_mut(out_ptr.ptr().add(c * op), op)
                                };
                                kernels::maxpool_plane(&xin[c * ip..(c + 1) * ip], g, tmp, out);
                            }
                        })
                    })
                }
                _ => {
                    for (c, out) in yout.chunks_mut(op).enumerate() {
                        kernels::maxpool_plane(&xin[c * ip..(c + 1) * ip], g, scratch, out);
                    }
                }
            }
        }
        Step::Copy { x, y } => {
            let (xin, yout) = mem.pair(*x, *y);
            split_out(team, yout, 64 * 1024, &|r, o| o.copy_from_slice(&xin[r]));
        }
        Step::IndexGather { x, y, offsets } => {
            let (xin, yout) = mem.pair(*x, *y);
            split_out(team, yout, 32 * 1024, &|r, o| {
                o.iter_mut()
                    .zip(&offsets[r])
                    .for_each(|(o, &i)| *o = xin[i])
            });
        }
    }
}

/// If `node` (a Conv) is followed by `Sigmoid(y)` and `Mul(y, sigmoid)` and nothing else reads
/// `y` or the sigmoid, the indices of those two nodes and the Mul's output.
fn silu_after(b: &Builder, idx: usize, y: &str) -> Option<(usize, usize)> {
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

fn build_node(
    b: &mut Builder,
    idx: usize,
    node: &Node,
    skip: &mut [bool],
    consts: &mut Vec<(usize, Vec<f32>)>,
) -> Result<(), EngineError> {
    let op = node.op_type.as_str();
    match op {
        "Constant" => {
            let c = match node.attrs.get("value") {
                Some(crate::onnx::Attr::Tensor(t)) => t.clone(),
                _ => {
                    if let Some(v) = node.ints("value_ints")? {
                        Const::I64 { shape: vec![v.len()], data: v }
                    } else if let Some(crate::onnx::Attr::Int(v)) = node.attrs.get("value_int") {
                        Const::I64 { shape: vec![], data: vec![*v] }
                    } else if let Some(crate::onnx::Attr::Float(v)) = node.attrs.get("value_float") {
                        Const::F32 { shape: vec![], data: vec![*v] }
                    } else {
                        return Err(node.bad("a Constant without a tensor value"));
                    }
                }
            };
            b.set_output(node, Value::Const(c));
        }
        "Conv" => {
            let xv = b.input(node, 0)?.clone();
            let xs = b.shape_of(&xv);
            let wc = b
                .constant(node, 1, "the weight")?
                .ok_or_else(|| node.bad("no weight"))?;
            let ws = wc.shape().to_vec();
            if ws.len() != 4 {
                return Err(node.bad(format!("weight of shape {ws:?}: only 2-D convolutions are supported")));
            }
            let groups = node.int("group", 1)?.max(1) as usize;
            let (cout, cin_g, kh, kw) = (ws[0], ws[1], ws[2], ws[3]);
            if let Some(k) = node.ints("kernel_shape")? {
                if k != [kh as i64, kw as i64] {
                    return Err(node.bad(format!("kernel_shape {k:?} disagrees with the weight {ws:?}")));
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
                Some(c) => return Err(node.bad(format!("bias of shape {:?} for {cout} outputs", c.shape()))),
                None => vec![0.0; cout],
            };
            let kind = if groups == 1 && kh == 1 && kw == 1 && g.sh == 1 && g.sw == 1 && g.pt == 0 && g.pl == 0 && g.oh == g.ih && g.ow == g.iw {
                ConvKind::Pointwise
            } else if groups == cin && cout == cin && cin_g == 1 {
                ConvKind::Depthwise(Box::new(kernels::Depthwise::new(&g)))
            } else if groups == 1 && g.sh == 1 && g.sw == 1 && g.dh == 1 && g.dw == 1 && pointwise::fast() {
                ConvKind::Direct(Box::new(Direct::new(&g, cin)))
            } else {
                ConvKind::General
            };
            let x = b.slot(&xv, consts);
            let out_name = node.outputs.first().ok_or_else(|| node.bad("no output"))?;
            let (act, last) = match silu_after(b, idx, out_name) {
                Some((sig, mul)) => {
                    skip[sig] = true;
                    skip[mul] = true;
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
            b.steps.push(Step::Conv {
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
            });
            let out = last.outputs[0].clone();
            b.values.insert(out, Value::Slot(y));
        }
        "Relu" | "Sigmoid" | "Exp" => {
            let xv = b.input(node, 0)?.clone();
            let shape = b.shape_of(&xv);
            let act = match op {
                "Relu" => Act::Relu,
                "Sigmoid" => Act::Sigmoid,
                _ => Act::None,
            };
            // Sigmoid followed by Mul(x, sigmoid) with no other reader: one SiLU step.
            let mut act = act;
            let mut out_node = node;
            if op == "Sigmoid" {
                if let (Some(xname), Some(sname)) = (node.inputs.first(), node.outputs.first()) {
                    if b.readers.get(sname.as_str()).copied() == Some(1) {
                        let nodes = &b.model.nodes;
                        if let Some(m) = (idx + 1..nodes.len()).find(|&j| nodes[j].inputs.iter().any(|i| i == sname)) {
                            let mn = &nodes[m];
                            if mn.op_type == "Mul" && mn.inputs.len() == 2 && mn.inputs.iter().any(|i| i == xname) {
                                skip[m] = true;
                                act = Act::Silu;
                                out_node = mn;
                            }
                        }
                    }
                }
            }
            let x = b.slot(&xv, consts);
            let y = b.new_slot(shape);
            b.steps.push(Step::Unary { x, y, act, exp: op == "Exp" });
            b.set_output(out_node, Value::Slot(y));
        }
        "Add" | "Sub" | "Mul" | "Div" => {
            let av = b.input(node, 0)?.clone();
            let bv = b.input(node, 1)?.clone();
            let (sa_shape, sb_shape) = (b.shape_of(&av), b.shape_of(&bv));
            let shape = broadcast(node, &sa_shape, &sb_shape)?;
            let bop = match op {
                "Add" => BinOp::Add,
                "Sub" => BinOp::Sub,
                "Mul" => BinOp::Mul,
                _ => BinOp::Div,
            };
            let a = b.slot(&av, consts);
            let bb = b.slot(&bv, consts);
            let y = b.new_slot(shape.clone());
            b.steps.push(Step::Binary {
                op: bop,
                a,
                b: bb,
                y,
                sa: kernels::broadcast_strides(&sa_shape, &shape),
                sb: kernels::broadcast_strides(&sb_shape, &shape),
                shape,
            });
            b.set_output(node, Value::Slot(y));
        }
        "Concat" => {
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
                    return Err(node.bad(format!("inputs of shapes {shapes:?} cannot be joined on axis {ax}")));
                }
                out[ax] += s[ax];
            }
            let outer: usize = out[..ax].iter().product();
            let blocks = shapes.iter().map(|s| s[ax..].iter().product()).collect();
            let xs = vals.iter().map(|v| b.slot(v, consts)).collect();
            let y = b.new_slot(out);
            let copy = vec![true; vals.len()];
            b.steps.push(Step::Concat {
                xs,
                y,
                outer,
                blocks,
                copy,
            });
            b.set_output(node, Value::Slot(y));
        }
        "Slice" => {
            let xv = b.input(node, 0)?.clone();
            let shape = b.shape_of(&xv);
            let rank = shape.len();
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
            let st = kernels::strides(&shape);
            let mut out = shape.clone();
            let mut estr: Vec<isize> = st.iter().map(|&s| s as isize).collect();
            let mut start_off = 0usize;
            // Per axis: first index and step (for composing with an earlier slice).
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
                    (norm(starts[i]).clamp(0, d - 1), norm(ends[i]).clamp(-1, d - 1))
                };
                let count = if step > 0 {
                    if e > s { (e - s + step - 1) / step } else { 0 }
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
            match xv {
                Value::Const(c) => {
                    // Shape arithmetic on constants: fold now.
                    let data = c.as_f32();
                    let mut y = vec![0.0; out.iter().product()];
                    if !y.is_empty() {
                        kernels::gather_strided(&data, start_off, &estr, &out, &mut y);
                    }
                    b.set_output(node, f32_const(out, y));
                }
                Value::Slot(x) => {
                    let (mut src, mut start, mut strides) = (x, start_off, estr);
                    // A slice of a gather that nothing else reads (YOLOX's Focus: rows, then
                    // columns): one gather from the original, the intermediate never computed.
                    let only_reader = b.readers.get(node.inputs[0].as_str()).copied() == Some(1);
                    if let (true, Some((s0, start0, strides0))) = (only_reader, b.gathers.get(&x).cloned()) {
                        if let Some(pos) = b.steps.iter().position(|st| st.output() == Some(x)) {
                            b.steps.remove(pos);
                            src = s0;
                            start = start0 + per_axis.iter().zip(&strides0).map(|(&(s, _), &k)| s as isize * k).sum::<isize>() as usize;
                            strides = per_axis.iter().zip(&strides0).map(|(&(_, step), &k)| step * k).collect();
                        }
                    }
                    let y = b.new_slot(out.clone());
                    if !out.contains(&0) {
                        b.gathers.insert(y, (src, start, strides.clone()));
                        b.steps.push(Step::Gather { x: src, y, start, strides, shape: out });
                    }
                    b.set_output(node, Value::Slot(y));
                }
            }
        }
        "MaxPool" => {
            let xv = b.input(node, 0)?.clone();
            let xs = b.shape_of(&xv);
            if node.outputs.len() > 1 && node.outputs[1..].iter().any(|o| !o.is_empty()) {
                return Err(node.bad("the Indices output is not supported"));
            }
            if node.int("storage_order", 0)? != 0 {
                return Err(node.bad("storage_order 1 is not supported"));
            }
            let k = node.ints("kernel_shape")?.ok_or_else(|| node.bad("no kernel_shape"))?;
            if k.len() != 2 || k.iter().any(|&v| v < 1) {
                return Err(node.bad(format!("kernel_shape {k:?}: only 2-D pooling is supported")));
            }
            let g = window(node, &xs, (k[0] as usize, k[1] as usize))?;
            let x = b.slot(&xv, consts);
            let y = b.new_slot(vec![xs[0], xs[1], g.oh, g.ow]);
            b.steps.push(Step::MaxPool { x, y, planes: xs[0] * xs[1], g });
            b.set_output(node, Value::Slot(y));
        }
        "Resize" | "Upsample" => {
            let xv = b.input(node, 0)?.clone();
            let xs = b.shape_of(&xv);
            let mode = node.string("mode", "nearest")?;
            if mode != "nearest" {
                return Err(node.bad(format!("mode `{mode}`: only nearest resizing is supported")));
            }
            let ctm = node.string("coordinate_transformation_mode", if op == "Upsample" { "asymmetric" } else { "half_pixel" })?;
            let nearest = node.string("nearest_mode", if op == "Upsample" { "floor" } else { "round_prefer_floor" })?;
            // Scales and sizes: Upsample(X, scales) (opset 9) / Resize(X, scales) (10) /
            // Resize(X, roi, scales, sizes) (11+).
            let (scales, sizes) = if op == "Upsample" || b.model.opset < 11 {
                let s = match b.constant(node, 1, "scales")? {
                    Some(c) => c.as_f32(),
                    None => node.floats("scales")?.ok_or_else(|| node.bad("no scales"))?,
                };
                (Some(s), None)
            } else {
                let s = b.constant(node, 2, "scales")?.map(|c| c.as_f32()).filter(|v| !v.is_empty());
                let z = b.constant(node, 3, "sizes")?.map(|c| c.as_i64()).filter(|v| !v.is_empty());
                (s, z)
            };
            let rank = xs.len();
            let (out, scale): (Vec<usize>, Vec<f32>) = match (scales, sizes) {
                (_, Some(z)) if z.len() == rank => (
                    z.iter().map(|&v| v.max(0) as usize).collect(),
                    z.iter().zip(&xs).map(|(&o, &i)| o as f32 / i as f32).collect(),
                ),
                (Some(s), _) if s.len() == rank => (
                    s.iter().zip(&xs).map(|(&f, &i)| (f * i as f32).floor() as usize).collect(),
                    s,
                ),
                _ => return Err(node.bad(format!("scales or sizes of rank {rank} are needed"))),
            };
            // Source index along each axis, per output index.
            let mut maps: Vec<Vec<usize>> = Vec::new();
            for a in 0..rank {
                let (i, o, s) = (xs[a], out[a], scale[a]);
                let mut m = Vec::with_capacity(o);
                for oi in 0..o {
                    let src = match ctm.as_str() {
                        "asymmetric" => oi as f32 / s,
                        "half_pixel" => (oi as f32 + 0.5) / s - 0.5,
                        "pytorch_half_pixel" => if o > 1 { (oi as f32 + 0.5) / s - 0.5 } else { 0.0 },
                        "align_corners" => if o > 1 { oi as f32 * (i as f32 - 1.0) / (o as f32 - 1.0) } else { 0.0 },
                        other => return Err(node.bad(format!("coordinate_transformation_mode `{other}` is not supported"))),
                    };
                    let r = match nearest.as_str() {
                        "floor" => src.floor(),
                        "ceil" => src.ceil(),
                        "round_prefer_floor" => if src.fract() == 0.5 { src.floor() } else { src.round() },
                        "round_prefer_ceil" => src.round(),
                        other => return Err(node.bad(format!("nearest_mode `{other}` is not supported"))),
                    };
                    m.push((r.max(0.0) as usize).min(i.saturating_sub(1)));
                }
                maps.push(m);
            }
            let st = kernels::strides(&xs);
            let x = b.slot(&xv, consts);
            let y = b.new_slot(out.clone());
            let offsets = Arc::new(resize_offsets(&maps, &st, &out));
            b.steps.push(Step::IndexGather { x, y, offsets });
            b.set_output(node, Value::Slot(y));
        }
        "Reshape" | "Flatten" | "Identity" => {
            let xv = b.input(node, 0)?.clone();
            let xs = b.shape_of(&xv);
            let total: usize = xs.iter().product();
            let out = match op {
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
                    let spec = b.constant(node, 1, "the shape")?.ok_or_else(|| node.bad("no shape"))?.as_i64();
                    let allow_zero = node.int("allowzero", 0)? != 0;
                    let mut out: Vec<usize> = Vec::new();
                    let mut infer = None;
                    for (i, &d) in spec.iter().enumerate() {
                        match d {
                            -1 if infer.is_none() => {
                                infer = Some(i);
                                out.push(1);
                            }
                            0 if !allow_zero => out.push(*xs.get(i).ok_or_else(|| node.bad("0 in the shape past the input's rank"))?),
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
                    out
                }
            };
            if out.iter().product::<usize>() != total {
                return Err(node.bad(format!("cannot reshape {xs:?} ({total} values) into {out:?}")));
            }
            match xv {
                Value::Const(c) => b.set_output(node, f32_const(out, c.as_f32())),
                Value::Slot(x) => {
                    let y = b.new_slot(out);
                    b.steps.push(Step::Copy { x, y });
                    b.set_output(node, Value::Slot(y));
                }
            }
        }
        "Transpose" => {
            let xv = b.input(node, 0)?.clone();
            let xs = b.shape_of(&xv);
            let rank = xs.len();
            let perm: Vec<usize> = match node.ints("perm")? {
                Some(p) => p.iter().map(|&a| axis(node, a, rank)).collect::<Result<_, _>>()?,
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
            let x = b.slot(&xv, consts);
            let y = b.new_slot(out.clone());
            if !out.contains(&0) {
                b.steps.push(Step::Gather { x, y, start: 0, strides: estr, shape: out });
            }
            b.set_output(node, Value::Slot(y));
        }
        other => {
            return Err(node.bad(format!(
                "operator `{other}` is not supported by the native engine (it runs {}); use the `tract` or `ort` backend for this model",
                SUPPORTED.join(", ")
            )))
        }
    }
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
