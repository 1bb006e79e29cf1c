//! The steps of a plan: what each computes, with which weights and buffers.

use std::sync::Arc;

use crate::kernels::{self, Act, BinOp, Window};
use crate::onnx::Const;
use crate::pointwise::PackedWeights;

/// How a convolution is computed.
#[derive(Debug, Clone)]
pub(super) enum ConvKind {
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
pub(super) struct Direct {
    /// Row length and rows of each padded plane (one spare row).
    pub(super) pitch: usize,
    pub(super) rows: usize,
    /// Per weight column `(ci, ky, kx)`: where its input row starts, from the output pixel.
    pub(super) offs: Vec<isize>,
}

impl Direct {
    pub(super) fn new(g: &Window, cin: usize) -> Direct {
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
    pub(super) fn name(&self) -> &'static str {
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
pub(super) struct Conv {
    pub(super) x: usize,
    pub(super) y: usize,
    pub(super) kind: ConvKind,
    /// `[groups][cout/groups][cin/groups * kh * kw]` (read by the depthwise kernel).
    pub(super) w: Arc<Vec<f32>>,
    /// The same, packed for the matrix-product kernel, per group.
    pub(super) packed: Arc<Vec<PackedWeights>>,
    pub(super) bias: Arc<Vec<f32>>,
    pub(super) groups: usize,
    pub(super) batch: usize,
    pub(super) cin: usize,
    pub(super) cout: usize,
    pub(super) g: Window,
    pub(super) act: Act,
    /// A same-shaped value added after the activation (a residual connection folded into a
    /// 1x1 convolution's store).
    pub(super) residual: Option<usize>,
}

/// An element-wise binary step, `y = a op b` with broadcasting.
#[derive(Debug, Clone)]
pub(super) struct Binary {
    pub(super) op: BinOp,
    pub(super) a: usize,
    pub(super) b: usize,
    pub(super) y: usize,
    /// The operands' strides over `shape` (0 on broadcast axes).
    pub(super) sa: Vec<usize>,
    pub(super) sb: Vec<usize>,
    pub(super) shape: Vec<usize>,
}

/// A Concat step.
#[derive(Debug, Clone)]
pub(super) struct Concat {
    pub(super) xs: Vec<usize>,
    pub(super) y: usize,
    /// Product of the dims before the axis, and each input's block size (dims from the axis).
    pub(super) outer: usize,
    pub(super) blocks: Vec<usize>,
    /// Per input: copied at run time, or false when it was written in place (see `Memory`).
    pub(super) copy: Vec<bool>,
}

/// A strided gather (Slice, Transpose): `y` of `shape` from `x` at `start` with element
/// `strides`.
#[derive(Debug, Clone)]
pub(super) struct Gather {
    pub(super) x: usize,
    pub(super) y: usize,
    pub(super) start: usize,
    pub(super) strides: Vec<isize>,
    pub(super) shape: Vec<usize>,
}

/// One step of a plan, over value slots.
#[derive(Debug, Clone)]
pub(super) enum Step {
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
    pub(super) fn reads(&self) -> Vec<usize> {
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
    pub(super) fn output(&self) -> Option<usize> {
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
    pub(super) fn label(&self, shapes: &[Vec<usize>]) -> String {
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
pub(super) enum Value {
    /// A runtime buffer (slot index).
    Slot(usize),
    /// A constant from the file or folded at plan time.
    Const(Const),
}
