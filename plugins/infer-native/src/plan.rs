//! A model prepared for fixed input shapes: every value's shape known, constants folded into the
//! steps that use them, SiLU (`x * sigmoid(x)`) fused into the convolution that produces `x`, and
//! one buffer per value kept across runs.
//!
//! - `build`: the builder state and the table from operator to builder, plus the fusions;
//! - `ops`: one builder per operator;
//! - `shape`: window geometry, broadcasting and axes;
//! - `memory`: the buffers the steps' slots live in;
//! - `exec`: one function per step kind.

mod build;
mod exec;
mod memory;
mod ops;
mod shape;

use std::sync::Arc;

use crate::isa::Isa;
use crate::kernels::{self, Act, BinOp, Window};
use crate::onnx::{Const, Model};
use crate::pointwise::PackedWeights;
use crate::team::Team;
use crate::EngineError;

pub(crate) use build::SUPPORTED;
use build::{fuse_residuals, Builder};
use exec::{exec, Ctx};
use memory::Memory;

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

/// A convolution step.
#[derive(Debug, Clone)]
struct Conv {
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
}

/// An element-wise binary step, `y = a op b` with broadcasting.
#[derive(Debug, Clone)]
struct Binary {
    op: BinOp,
    a: usize,
    b: usize,
    y: usize,
    /// The operands' strides over `shape` (0 on broadcast axes).
    sa: Vec<usize>,
    sb: Vec<usize>,
    shape: Vec<usize>,
}

/// A Concat step.
#[derive(Debug, Clone)]
struct Concat {
    xs: Vec<usize>,
    y: usize,
    /// Product of the dims before the axis, and each input's block size (dims from the axis).
    outer: usize,
    blocks: Vec<usize>,
    /// Per input: copied at run time, or false when it was written in place (see `Memory`).
    copy: Vec<bool>,
}

/// A strided gather (Slice, Transpose): `y` of `shape` from `x` at `start` with element
/// `strides`.
#[derive(Debug, Clone)]
struct Gather {
    x: usize,
    y: usize,
    start: usize,
    strides: Vec<isize>,
    shape: Vec<usize>,
}

/// One step of a plan, over value slots.
#[derive(Debug, Clone)]
enum Step {
    Conv(Conv),
    Unary {
        x: usize,
        y: usize,
        act: Act,
        exp: bool,
    },
    Binary(Binary),
    Concat(Concat),
    Gather(Gather),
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

impl Step {
    /// The slots this step reads.
    fn reads(&self) -> Vec<usize> {
        match self {
            Step::Conv(Conv {
                x,
                residual: Some(r),
                ..
            }) => vec![*x, *r],
            Step::Conv(Conv { x, .. })
            | Step::Unary { x, .. }
            | Step::Gather(Gather { x, .. })
            | Step::MaxPool { x, .. }
            | Step::Copy { x, .. }
            | Step::IndexGather { x, .. } => vec![*x],
            Step::Binary(Binary { a, b, .. }) => vec![*a, *b],
            Step::Concat(Concat { xs, copy, .. }) => xs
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
            Step::Conv(Conv { y, .. })
            | Step::Unary { y, .. }
            | Step::Binary(Binary { y, .. })
            | Step::Concat(Concat { y, .. })
            | Step::Gather(Gather { y, .. })
            | Step::MaxPool { y, .. }
            | Step::Copy { y, .. }
            | Step::IndexGather { y, .. } => Some(*y),
        }
    }

    /// The step's profile label: its kind (and kernel) and output shape.
    fn label(&self, shapes: &[Vec<usize>]) -> String {
        match self {
            Step::Conv(c) => format!(
                "Conv {} {}x{} cin {} -> {:?}",
                c.kind.name(),
                c.g.kh,
                c.g.kw,
                c.cin,
                shapes[c.y]
            ),
            Step::Unary { y, .. } => format!("Unary {:?}", shapes[*y]),
            Step::Binary(b) => format!("Binary {:?}", shapes[b.y]),
            Step::Concat(c) => format!("Concat {:?}", shapes[c.y]),
            Step::Gather(g) => format!("Gather {:?}", shapes[g.y]),
            Step::MaxPool { y, g, .. } => format!("MaxPool {}x{} {:?}", g.kh, g.kw, shapes[*y]),
            Step::Copy { y, .. } => format!("Copy {:?}", shapes[*y]),
            Step::IndexGather { y, .. } => format!("Resize {:?}", shapes[*y]),
        }
    }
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
    /// The kernels the steps run.
    isa: Isa,
}

impl Plan {
    /// Prepares `model` for these input shapes (in the model's input order), to run the kernels
    /// of `isa`.
    pub(crate) fn build(
        model: &Model,
        shapes: &[Vec<usize>],
        isa: Isa,
    ) -> Result<Plan, EngineError> {
        let mut b = Builder::new(model, isa);
        let mut inputs = Vec::new();
        for (info, shape) in model.inputs.iter().zip(shapes) {
            let s = b.new_slot(shape.clone());
            b.values.insert(info.name.clone(), Value::Slot(s));
            inputs.push(s);
        }
        b.nodes()?;
        let mut outputs = Vec::new();
        for name in &model.outputs {
            let v =
                b.values.get(name).cloned().ok_or_else(|| {
                    EngineError::Model(format!("output `{name}` is never produced"))
                })?;
            outputs.push(b.slot(&v));
        }
        let mut steps = b.steps;
        fuse_residuals(&mut steps, &b.shapes, &outputs);
        let kept: Vec<usize> = inputs.iter().chain(&outputs).copied().collect();
        let mem = Memory::new(&b.shapes, &mut steps, b.consts, &kept);
        Ok(Plan {
            steps,
            mem,
            shapes: b.shapes,
            inputs,
            outputs,
            scratch: Vec::new(),
            isa,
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
        let mut cx = Ctx::new(team, self.isa, &mut self.scratch);
        let mut times = Vec::with_capacity(self.steps.len());
        for step in &self.steps {
            let t = std::time::Instant::now();
            exec(step, &mut self.mem, &mut cx);
            times.push((step.label(&self.shapes), t.elapsed().as_secs_f64()));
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
        let mut cx = Ctx::new(team, self.isa, &mut self.scratch);
        for step in &self.steps {
            exec(step, &mut self.mem, &mut cx);
        }
        self.outputs
            .iter()
            .map(|&s| (self.shapes[s].clone(), self.mem.get(s).to_vec()))
            .collect()
    }
}
