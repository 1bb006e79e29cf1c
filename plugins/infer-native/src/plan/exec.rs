//! Running a plan: [`exec`] hands each step to the function of its kind, which splits the work
//! over the thread team (when there is one and the step is large enough).

use super::memory::Memory;
use super::steps::{Binary, Concat, Conv, ConvKind, Direct, Gather, Step};
use crate::isa::Isa;
use crate::kernels::{self, Window};
use crate::pointwise::{self, SharedOut};
use crate::team::{split, Team};

/// What the steps of one run share.
pub(super) struct Ctx<'a> {
    /// The thread team, when there is more than one thread.
    pub(super) team: Option<&'a Team>,
    /// Parts of the team's work (1 without a team).
    pub(super) parts: usize,
    /// The kernels to run.
    pub(super) isa: Isa,
    /// The calling thread's scratch space (padded planes, im2col blocks, pooling rows).
    pub(super) scratch: &'a mut Vec<f32>,
}

impl<'a> Ctx<'a> {
    pub(super) fn new(team: Option<&'a Team>, isa: Isa, scratch: &'a mut Vec<f32>) -> Self {
        Ctx {
            team,
            parts: team.map_or(1, Team::parts),
            isa,
            scratch,
        }
    }
}

/// Runs one step.
pub(super) fn exec(step: &Step, mem: &mut Memory, cx: &mut Ctx<'_>) {
    let isa = cx.isa;
    match step {
        Step::Conv(c) => conv(c, mem, cx),
        Step::Unary { x, y, act, exp } => {
            let (xin, yout) = mem.pair(*x, *y);
            split_out(cx.team, yout, 32 * 1024, &|r, o| {
                kernels::unary(isa, &xin[r], o, *act, *exp)
            });
        }
        Step::Binary(b) => binary(b, mem, cx),
        Step::Concat(c) => concat(c, mem),
        Step::Gather(g) => gather(g, mem, cx),
        Step::MaxPool { x, y, planes, g } => maxpool(mem, cx, (*x, *y), *planes, g),
        Step::Copy { x, y } => {
            let (xin, yout) = mem.pair(*x, *y);
            split_out(cx.team, yout, 64 * 1024, &|r, o| o.copy_from_slice(&xin[r]));
        }
        Step::IndexGather { x, y, offsets } => {
            let (xin, yout) = mem.pair(*x, *y);
            split_out(cx.team, yout, 32 * 1024, &|r, o| {
                o.iter_mut()
                    .zip(&offsets[r])
                    .for_each(|(o, &i)| *o = xin[i])
            });
        }
    }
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

/// A convolution, image by image, by its kind.
fn conv(c: &Conv, mem: &mut Memory, cx: &mut Ctx<'_>) {
    let (xin, res, yout) = match c.residual {
        Some(r) => {
            let (ins, out) = mem.io(&[c.x, r], c.y);
            (ins[0], Some(ins[1]), out)
        }
        None => {
            let (xin, out) = mem.pair(c.x, c.y);
            (xin, None, out)
        }
    };
    let in_plane = c.g.ih * c.g.iw;
    let out_plane = c.g.oh * c.g.ow;
    let (cin, cout) = (c.cin, c.cout);
    for n in 0..c.batch {
        let xb = &xin[n * cin * in_plane..(n + 1) * cin * in_plane];
        let yb = &mut yout[n * cout * out_plane..(n + 1) * cout * out_plane];
        match &c.kind {
            ConvKind::Pointwise => {
                // SAFETY: yb is cout x out_plane, xb is cin x out_plane.
                unsafe {
                    pointwise::product(
                        cx.isa,
                        &c.packed[0],
                        &c.bias,
                        c.act,
                        xb.as_ptr(),
                        out_plane,
                        out_plane,
                        yb.as_mut_ptr(),
                        out_plane,
                        res.map(|r| r[n * cout * out_plane..].as_ptr()),
                        cx.team,
                    )
                };
            }
            ConvKind::Depthwise(dw) => depthwise(c, dw, xb, yb, cx),
            ConvKind::Direct(d) => direct(c, d, xb, yb, cx),
            ConvKind::General => general(c, xb, yb, cx),
        }
    }
}

/// A depthwise convolution of one image: one plane per channel.
fn depthwise(c: &Conv, dw: &kernels::Depthwise, xb: &[f32], yb: &mut [f32], cx: &mut Ctx<'_>) {
    let (g, parts, cout) = (&c.g, cx.parts, c.cout);
    let (in_plane, out_plane) = (g.ih * g.iw, g.oh * g.ow);
    let kk = g.kh * g.kw;
    let out_ptr = SharedOut(yb.as_mut_ptr());
    // Tall planes split by rows (each thread keeps to the part of the image it computed in
    // earlier steps), short ones by channels.
    let by_rows = g.oh >= 4 * parts;
    let work = |part: usize, phase: &mut Vec<f32>| {
        let (chans, rows) = if by_rows {
            (0..cout, split(g.oh, parts, part, 1))
        } else {
            (split(cout, parts, part, 1), 0..g.oh)
        };
        for ch in chans {
            // SAFETY: plane ch, rows `rows`: parts write disjoint rows or planes of yb, and
            // `run` returns after all of them.
            let out = unsafe {
                std::slice::from_raw_parts_mut(out_ptr.ptr().add(ch * out_plane), out_plane)
            };
            dw.plane(
                &xb[ch * in_plane..(ch + 1) * in_plane],
                &c.w[ch * kk..(ch + 1) * kk],
                c.bias[ch],
                c.act,
                out,
                phase,
                rows.clone(),
            );
        }
    };
    match cx.team {
        Some(t) if cout * out_plane >= 8 * 1024 => {
            t.run(&|part| with_scratch(|phase| work(part, phase)))
        }
        _ => (0..parts).for_each(|part| work(part, cx.scratch)),
    }
}

/// A stride-1 convolution of one image on the AVX-512 register tile, from a zero-padded copy
/// of the input.
fn direct(c: &Conv, d: &Direct, xb: &[f32], yb: &mut [f32], cx: &mut Ctx<'_>) {
    let (g, parts, cin) = (&c.g, cx.parts, c.cin);
    let in_plane = g.ih * g.iw;
    let pitch = d.pitch;
    let pplane = d.rows * pitch;
    let scratch = &mut *cx.scratch;
    if scratch.len() < cin * pplane {
        scratch.resize(cin * pplane, 0.0);
    }
    // The padded planes, channels split over the team: the image rows, zeros around them (the
    // buffer is shared scratch, so the borders are written every time).
    let pad = SharedOut(scratch.as_mut_ptr());
    let fill = |part: usize| {
        for ch in split(cin, parts, part, 1) {
            // SAFETY: plane ch of the padded buffer (sized above); parts fill distinct planes
            // and `run` joins them.
            let dst = unsafe { std::slice::from_raw_parts_mut(pad.ptr().add(ch * pplane), pplane) };
            let src = &xb[ch * in_plane..(ch + 1) * in_plane];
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
    match cx.team {
        Some(t) => t.run(&fill),
        None => (0..parts).for_each(fill),
    }
    // SAFETY: the AVX-512 kernel is available (plan); the largest read is
    // (oh-1)*pitch + ow-1 + offs.max() < cin*pplane (one spare row), and yb holds cout planes
    // of oh*ow.
    unsafe {
        pointwise::direct(
            &c.packed[0],
            &c.bias,
            c.act,
            scratch.as_ptr(),
            &d.offs,
            pitch,
            (g.oh, g.ow),
            yb.as_mut_ptr(),
            g.oh * g.ow,
            cx.team,
        )
    };
}

/// Any other convolution of one image: im2col blocks of output rows, per group, each followed
/// by a matrix product.
fn general(c: &Conv, xb: &[f32], yb: &mut [f32], cx: &mut Ctx<'_>) {
    let (g, parts, groups) = (&c.g, cx.parts, c.groups);
    let (in_plane, out_plane) = (g.ih * g.iw, g.oh * g.ow);
    let cin_g = c.cin / groups;
    let cout_g = c.cout / groups;
    let k = cin_g * g.kh * g.kw;
    let isa = cx.isa;
    let rows_per_block = (IM2COL_BLOCK_BYTES / (4 * k * g.ow).max(1)).clamp(1, g.oh);
    let blocks: Vec<(usize, usize, usize)> = (0..groups)
        .flat_map(|gi| {
            (0..g.oh)
                .step_by(rows_per_block)
                .map(move |oy0| (gi, oy0, (oy0 + rows_per_block).min(g.oh)))
        })
        .collect();
    let out_ptr = SharedOut(yb.as_mut_ptr());
    let work = |cols: &mut Vec<f32>, &(gi, oy0, oy1): &(usize, usize, usize)| {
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
        // SAFETY: block (gi, oy0..oy1) writes rows gi*cout_g.. of columns oy0*ow..oy1*ow only;
        // blocks are disjoint.
        unsafe {
            pointwise::product(
                isa,
                &c.packed[gi],
                &c.bias[gi * cout_g..(gi + 1) * cout_g],
                c.act,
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
    match cx.team {
        Some(t) if blocks.len() > 1 => t.run(&|part| {
            with_scratch(|cols| {
                for b in &blocks[split(blocks.len(), parts, part, 1)] {
                    work(cols, b);
                }
            })
        }),
        _ => blocks.iter().for_each(|b| work(cx.scratch, b)),
    }
}

/// An element-wise binary operator: a flat range split over the team when both operands have
/// the output's shape, else the broadcasting loop.
fn binary(b: &Binary, mem: &mut Memory, cx: &mut Ctx<'_>) {
    let isa = cx.isa;
    let (ins, out) = mem.io(&[b.a, b.b], b.y);
    let same = b.sa == b.sb && ins[0].len() == out.len() && ins[1].len() == out.len();
    if same {
        split_out(cx.team, out, 32 * 1024, &|r, o| {
            kernels::binary_row(isa, b.op, &ins[0][r.clone()], 1, &ins[1][r], 1, o)
        });
    } else {
        kernels::binary(isa, b.op, ins[0], &b.sa, ins[1], &b.sb, &b.shape, out);
    }
}

/// A Concat: copies the inputs that were not written in place into its buffer.
fn concat(c: &Concat, mem: &mut Memory) {
    if !c.copy.iter().any(|&k| k) {
        return; // every input was written in place
    }
    let sources: Vec<usize> =
        c.xs.iter()
            .zip(&c.copy)
            .filter(|(_, &k)| k)
            .map(|(&x, _)| x)
            .collect();
    let (ins, out) = mem.io(&sources, c.y);
    let row: usize = c.blocks.iter().sum();
    for o in 0..c.outer {
        let mut at = o * row;
        let mut src = ins.iter();
        for (&bl, &k) in c.blocks.iter().zip(&c.copy) {
            if k {
                let x = src.next().expect("one source per copied input");
                out[at..at + bl].copy_from_slice(&x[o * bl..(o + 1) * bl]);
            }
            at += bl;
        }
    }
}

/// A strided gather (Slice, Transpose), split along its first axis longer than 1 (the axes
/// before it have size 1, so each part's output is one contiguous run).
fn gather(gs: &Gather, mem: &mut Memory, cx: &mut Ctx<'_>) {
    let (xin, yout) = mem.pair(gs.x, gs.y);
    let (shape, strides, parts, isa) = (&gs.shape, &gs.strides, cx.parts, cx.isa);
    let axis = shape.iter().position(|&d| d > 1);
    match (cx.team, axis) {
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
                let first = gs.start as isize + r.start as isize * strides[a];
                // SAFETY: parts write disjoint runs of yout; `run` joins them.
                let o = unsafe {
                    std::slice::from_raw_parts_mut(
                        out_ptr.ptr().add(r.start * inner),
                        r.len() * inner,
                    )
                };
                let first = usize::try_from(first).expect("gather starts inside its input");
                kernels::gather_strided(isa, xin, first, strides, &sub, o);
            })
        }
        _ => kernels::gather_strided(isa, xin, gs.start, strides, shape, yout),
    }
}

/// Max pooling, plane by plane.
fn maxpool(mem: &mut Memory, cx: &mut Ctx<'_>, (x, y): (usize, usize), planes: usize, g: &Window) {
    let (xin, yout) = mem.pair(x, y);
    let (ip, op) = (g.ih * g.iw, g.oh * g.ow);
    let parts = cx.parts;
    match cx.team {
        Some(t) if planes * op >= 16 * 1024 => {
            let out_ptr = SharedOut(yout.as_mut_ptr());
            t.run(&|part| {
                with_scratch(|tmp| {
                    for c in split(planes, parts, part, 1) {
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
                kernels::maxpool_plane(&xin[c * ip..(c + 1) * ip], g, cx.scratch, out);
            }
        }
    }
}
