//! Numeric kernels on plain row-major f32 buffers.
//!
//! Loops are written so that the compiler vectorises them, and the hot ones are compiled several
//! times (AVX-512, AVX2+FMA, baseline) with the widest chosen at run time (`multiversion!`). Matrix
//! products go to the `gemm` crate, which carries its own run-time dispatched kernels.

/// An activation fused into the op that produces a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Act {
    None,
    Relu,
    Sigmoid,
    /// `x * sigmoid(x)` (SiLU, Swish).
    Silu,
}

/// Defines `fn $name(args)` whose body is compiled for AVX-512, for AVX2+FMA and for the baseline
/// target, and dispatches on the running CPU.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])* #[allow(clippy::too_many_arguments)] $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn wide($($arg: $ty),*) { body($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn mid($($arg: $ty),*) { body($($arg),*) }
                if std::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the features `wide` is compiled for.
                    return unsafe { wide($($arg),*) };
                }
                if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                    // SAFETY: as above, for `mid`.
                    return unsafe { mid($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

/// `e^x` to about 2e-7 relative error for x in [-87, 88] (clamped outside; NaN stays NaN),
/// branch-free so that it vectorises: `x = n ln2 + r`, a degree-6 polynomial for `e^r`, `2^n`
/// built in the exponent bits.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.clamp(-87.0, 88.0);
    let n = (x * std::f32::consts::LOG2_E + 0.5).floor();
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // 2^n without a float-to-int conversion (which does not vectorise): n + 127 + 2^23 holds
    // n + 127 in its low mantissa bits, and the shift moves them into the exponent field.
    let biased = n + (127.0 + 8_388_608.0);
    let scale = f32::from_bits(biased.to_bits() << 23);
    p * scale
}

#[inline(always)]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[inline(always)]
fn act_body(y: &mut [f32], bias: f32, act: Act) {
    match act {
        Act::None => y.iter_mut().for_each(|v| *v += bias),
        Act::Relu => y.iter_mut().for_each(|v| *v = (*v + bias).max(0.0)),
        Act::Sigmoid => y.iter_mut().for_each(|v| *v = sigmoid(*v + bias)),
        Act::Silu => y.iter_mut().for_each(|v| {
            let t = *v + bias;
            *v = t / (1.0 + exp(-t));
        }),
    }
}

multiversion! {
    /// `y = act(y + bias)` in place.
    pub(crate) fn bias_act(y: &mut [f32], bias: f32, act: Act) {
        act_body(y, bias, act)
    }
}

multiversion! {
    /// `y = act(x)`.
    pub(crate) fn unary(x: &[f32], y: &mut [f32], act: Act, exp_only: bool) {
        if exp_only {
            y.iter_mut().zip(x).for_each(|(o, &v)| *o = exp(v));
        } else {
            y.copy_from_slice(x);
            act_body(y, 0.0, act);
        }
    }
}

/// A binary element-wise operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
}

#[inline(always)]
fn apply(op: BinOp, a: f32, b: f32) -> f32 {
    match op {
        BinOp::Add => a + b,
        BinOp::Sub => a - b,
        BinOp::Mul => a * b,
        BinOp::Div => a / b,
    }
}

multiversion! {
    /// `y[i] = a[i * sa] op b[i * sb]` along one row (`sa`, `sb` are 0 or 1: broadcast or not).
    pub(crate) fn binary_row(op: BinOp, a: &[f32], sa: usize, b: &[f32], sb: usize, y: &mut [f32]) {
        match (sa, sb) {
            (1, 1) => y.iter_mut().zip(a.iter().zip(b)).for_each(|(o, (&x, &z))| *o = apply(op, x, z)),
            (1, 0) => {
                let z = b[0];
                y.iter_mut().zip(a).for_each(|(o, &x)| *o = apply(op, x, z))
            }
            (0, 1) => {
                let x = a[0];
                y.iter_mut().zip(b).for_each(|(o, &z)| *o = apply(op, x, z))
            }
            _ => {
                let v = apply(op, a[0], b[0]);
                y.iter_mut().for_each(|o| *o = v)
            }
        }
    }
}

/// Row-major strides of `shape`.
pub(crate) fn strides(shape: &[usize]) -> Vec<usize> {
    let mut s = vec![1; shape.len()];
    for i in (0..shape.len().saturating_sub(1)).rev() {
        s[i] = s[i + 1] * shape[i + 1];
    }
    s
}

/// Calls `f(offset_a, offset_b, offset_out)` for each row (all axes but the last) of an
/// iteration over `shape`, where `sa` and `sb` are the input strides (0 on broadcast axes).
fn for_rows(shape: &[usize], sa: &[usize], sb: &[usize], mut f: impl FnMut(usize, usize, usize)) {
    let rank = shape.len();
    if rank == 0 {
        f(0, 0, 0);
        return;
    }
    let inner = shape[rank - 1];
    let outer: usize = shape[..rank - 1].iter().product();
    let mut idx = vec![0usize; rank - 1];
    let (mut oa, mut ob) = (0usize, 0usize);
    for row in 0..outer {
        f(oa, ob, row * inner);
        // Odometer increment over the outer axes.
        for ax in (0..rank - 1).rev() {
            idx[ax] += 1;
            oa += sa[ax];
            ob += sb[ax];
            if idx[ax] < shape[ax] {
                break;
            }
            oa -= sa[ax] * shape[ax];
            ob -= sb[ax] * shape[ax];
            idx[ax] = 0;
        }
    }
}

/// Broadcast strides of an input of shape `s` (right-aligned) against output shape `out`.
pub(crate) fn broadcast_strides(s: &[usize], out: &[usize]) -> Vec<usize> {
    let own = strides(s);
    let pad = out.len() - s.len();
    (0..out.len())
        .map(|i| {
            if i < pad || s[i - pad] == 1 {
                0
            } else {
                own[i - pad]
            }
        })
        .collect()
}

/// `y = a op b` with NumPy broadcasting; `out` is the broadcast shape.
pub(crate) fn binary(
    op: BinOp,
    a: &[f32],
    sa: &[usize],
    b: &[f32],
    sb: &[usize],
    out: &[usize],
    y: &mut [f32],
) {
    if sa.iter().zip(sb).all(|(x, z)| x == z) && a.len() == y.len() && b.len() == y.len() {
        binary_row(op, a, 1, b, 1, y);
        return;
    }
    let rank = out.len();
    let inner = out.last().copied().unwrap_or(1);
    let (la, lb) = if rank == 0 {
        (0, 0)
    } else {
        (sa[rank - 1], sb[rank - 1])
    };
    for_rows(out, sa, sb, |oa, ob, oy| {
        let ra = if la == 0 {
            &a[oa..oa + 1]
        } else {
            &a[oa..oa + inner]
        };
        let rb = if lb == 0 {
            &b[ob..ob + 1]
        } else {
            &b[ob..ob + inner]
        };
        binary_row(op, ra, la, rb, lb, &mut y[oy..oy + inner]);
    });
}

/// Steps the multi-index `idx` over `shape` (last axis fastest) and moves the element offset
/// `off` by the strides `st` along with it.
fn advance(idx: &mut [usize], off: &mut isize, shape: &[usize], st: &[isize]) {
    for ax in (0..idx.len()).rev() {
        idx[ax] += 1;
        *off += st[ax];
        if idx[ax] < shape[ax] {
            break;
        }
        *off -= st[ax] * shape[ax] as isize;
        idx[ax] = 0;
    }
}

/// Copies `x` (shape `shape`, element strides `st`, starting at `start`) into contiguous `y`:
/// the general gather behind Slice and Transpose.
pub(crate) fn gather_strided(
    x: &[f32],
    start: usize,
    st: &[isize],
    shape: &[usize],
    y: &mut [f32],
) {
    let rank = shape.len();
    if rank == 0 {
        y[0] = x[start];
        return;
    }
    let inner = shape[rank - 1];
    let step = st[rank - 1];
    if rank >= 2 && st[rank - 2] == 1 && step > 2 {
        // A transpose of the last two axes: copy in square tiles so that both the reads and
        // the writes stay within a few cache lines.
        let rows = shape[rank - 2];
        let plane = rows * inner;
        let outer: usize = shape[..rank - 2].iter().product();
        let mut idx = vec![0usize; rank - 2];
        let mut off = start as isize;
        const T: usize = 16;
        let step = step as usize;
        for o in 0..outer {
            let out = &mut y[o * plane..(o + 1) * plane];
            let base = usize::try_from(off).expect("transpose starts inside its input");
            // Every read below is base + r + c * step for r < rows, c < inner.
            assert!(
                plane == 0 || base + (rows - 1) + (inner - 1) * step < x.len(),
                "transpose reads past its input"
            );
            #[cfg(target_arch = "x86_64")]
            let wide = std::is_x86_feature_detected!("avx512f");
            for r0 in (0..rows).step_by(T) {
                for c0 in (0..inner).step_by(T) {
                    let c1 = (c0 + T).min(inner);
                    #[cfg(target_arch = "x86_64")]
                    if wide && r0 + T <= rows && c1 - c0 == T {
                        // SAFETY: AVX-512F is available; the 16 source rows base + r0 + c*step
                        // (c in c0..c0+16) hold 16 values each, in range by the assertion above,
                        // and the 16 output rows r0.. hold 16 values from column c0.
                        unsafe {
                            dw512::transpose16(
                                x.as_ptr().add(base + r0 + c0 * step),
                                step,
                                out.as_mut_ptr().add(r0 * inner + c0),
                                inner,
                            )
                        };
                        continue;
                    }
                    for r in r0..(r0 + T).min(rows) {
                        let src = base + r + c0 * step;
                        for (j, d) in out[r * inner + c0..r * inner + c1].iter_mut().enumerate() {
                            // SAFETY: src + j * step = base + r + c * step with c < inner,
                            // in range by the assertion above.
                            *d = unsafe { *x.get_unchecked(src + j * step) };
                        }
                    }
                }
            }
            advance(&mut idx, &mut off, &shape[..rank - 2], st);
        }
        return;
    }
    let outer: usize = shape[..rank - 1].iter().product();
    let mut idx = vec![0usize; rank - 1];
    let mut off = start as isize;
    for row in 0..outer {
        let out = &mut y[row * inner..(row + 1) * inner];
        if step == 1 {
            let o = off as usize;
            out.copy_from_slice(&x[o..o + inner]);
        } else if !(step == 2 && every_other(&x[off as usize..], out)) {
            for (i, v) in out.iter_mut().enumerate() {
                *v = x[(off + i as isize * step) as usize];
            }
        }
        advance(&mut idx, &mut off, &shape[..rank - 1], st);
    }
}

/// `out[i] = x[2 i]` with AVX-512 permutes; false (nothing done) without AVX-512.
fn every_other(x: &[f32], out: &mut [f32]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx512f") {
        assert!(
            x.len() > 2 * (out.len().max(1) - 1),
            "strided gather past its input"
        );
        // SAFETY: the CPU has AVX-512F; lengths checked above.
        unsafe { dw512::every_other(x, out) };
        return true;
    }
    let _ = (x, out);
    false
}

/// 2-D window geometry of a convolution or pooling over an NCHW tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Window {
    pub kh: usize,
    pub kw: usize,
    pub sh: usize,
    pub sw: usize,
    pub dh: usize,
    pub dw: usize,
    /// Padding at the top and at the left (bottom and right only shape the output size).
    pub pt: usize,
    pub pl: usize,
    pub ih: usize,
    pub iw: usize,
    pub oh: usize,
    pub ow: usize,
}

impl Window {
    /// The output columns `[lo, hi)` whose tap at kernel column offset `off = kx*dw - pl` reads
    /// inside the input row, for stride `s`, input width `w`, output width `o`.
    #[inline]
    fn valid(off: isize, s: usize, w: usize, o: usize) -> (usize, usize) {
        // ix = ox*s + off in [0, w)
        let lo = if off >= 0 {
            0
        } else {
            ((-off) as usize).div_ceil(s)
        };
        let last = w as isize - 1 - off;
        let hi = if last < 0 {
            0
        } else {
            (last as usize / s + 1).min(o)
        };
        (lo.min(hi), hi)
    }

    /// Input row for output row `oy` and kernel row `ky`, if inside the image.
    #[inline]
    fn row(&self, oy: usize, ky: usize) -> Option<usize> {
        let iy = (oy * self.sh + ky * self.dh) as isize - self.pt as isize;
        (iy >= 0 && (iy as usize) < self.ih).then_some(iy as usize)
    }
}

/// What every plane of one depthwise convolution shares: the window, and on AVX-512 CPUs the
/// per-column tap ranges and edge masks the kernel would otherwise rebuild for each channel.
#[derive(Debug, Clone)]
pub(crate) struct Depthwise {
    g: Window,
    /// Per kernel column: first and last+1 output column whose tap reads inside the row, and the
    /// offset of the tap's first read within a (phase-split) row.
    taps: Vec<(isize, isize, isize)>,
    /// Output columns where every tap reads inside the row.
    inner: (usize, usize),
    /// 16-lane vectors per block: 1, 2 or 4 (narrow planes waste no lanes); blocks span
    /// `4 / nv` output rows, so that every block runs four independent accumulations.
    nv: usize,
    /// Zeros that stand in for the rows above and below the image (`row_len + 64` long).
    zeros: Vec<f32>,
    /// Load masks of each block's vectors per kernel column, `[block][kx][vector]`; for `pairs`
    /// `[block][kx][vector][2]`, one per half of the 32 inputs a 16-output vector spans.
    masks: Vec<u16>,
    /// Whether the register kernel serves this window (AVX-512 and at most 25 taps).
    fast: bool,
    /// Stride 2 read straight from the input: each tap loads 32 consecutive columns and keeps the
    /// even ones (a permute), instead of splitting the rows into phases first.
    pairs: bool,
}

impl Depthwise {
    /// The shared set-up of a depthwise convolution over windows `g`.
    pub(crate) fn new(g: &Window) -> Depthwise {
        let s = g.sw;
        let per = g.iw.div_ceil(s);
        #[cfg(target_arch = "x86_64")]
        let fast = std::is_x86_feature_detected!("avx512f") && g.kh * g.kw <= 25 && g.kh <= 8;
        #[cfg(not(target_arch = "x86_64"))]
        let fast = false;
        let pairs = fast && s == 2;
        let taps: Vec<(isize, isize, isize)> = (0..g.kw)
            .map(|kx| {
                let off = (kx * g.dw) as isize - g.pl as isize;
                let (lo, hi) = Window::valid(off, s, g.iw, g.ow);
                let start = if s == 1 || pairs {
                    // Raw column offset (for pairs: into the unsplit row).
                    off
                } else {
                    let p = off.rem_euclid(s as isize);
                    p * per as isize + (off - p) / s as isize
                };
                (lo as isize, hi as isize, start)
            })
            .collect();
        let inner = (
            taps.iter().map(|t| t.0).max().unwrap_or(0).max(0) as usize,
            taps.iter().map(|t| t.1).min().unwrap_or(0).max(0) as usize,
        );
        let nv = match g.ow {
            0..=16 => 1,
            17..=32 => 2,
            _ => 4,
        };
        let width = 16 * nv;
        let blocks = g.ow.div_ceil(width);
        let mut masks = Vec::with_capacity(blocks * g.kw * nv * if pairs { 2 } else { 1 });
        for b in 0..blocks {
            for &(lo, hi, start) in &taps {
                for v in 0..nv {
                    if pairs {
                        // The lanes of the two loads whose column lies in 0..iw.
                        let q0 = 2 * (b * width + 16 * v) as isize + start;
                        let iw = g.iw as isize;
                        masks.push(range_mask(-q0, iw - q0));
                        masks.push(range_mask(-q0 - 16, iw - q0 - 16));
                    } else {
                        let xi = (b * width + 16 * v) as isize;
                        masks.push(range_mask(lo - xi, hi - xi));
                    }
                }
            }
        }
        let row_len = if s == 1 || pairs { g.iw } else { s * per };
        Depthwise {
            g: *g,
            taps,
            inner,
            nv,
            zeros: if fast {
                vec![0.0; row_len + 64]
            } else {
                Vec::new()
            },
            masks,
            fast,
            pairs,
        }
    }

    /// One channel, output rows `rows`: `out = act(bias + conv(inp, w))` there; `phase` is
    /// scratch for strided windows.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn plane(
        &self,
        inp: &[f32],
        w: &[f32],
        bias: f32,
        act: Act,
        out: &mut [f32],
        phase: &mut Vec<f32>,
        rows: std::ops::Range<usize>,
    ) {
        let g = &self.g;
        assert!(
            inp.len() >= g.ih * g.iw
                && out.len() >= g.oh * g.ow
                && w.len() >= g.kh * g.kw
                && rows.end <= g.oh,
            "depthwise plane buffers smaller than the window"
        );
        if rows.is_empty() {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if self.fast {
            // Input rows the output rows read.
            let iy0 = (rows.start * g.sh).saturating_sub(g.pt).min(g.ih);
            let iy1 = ((rows.end - 1) * g.sh + (g.kh - 1) * g.dh + 1)
                .saturating_sub(g.pt)
                .min(g.ih);
            let src = if self.pairs {
                &inp[..g.ih * g.iw]
            } else {
                split_phases(inp, g, phase, iy0..iy1)
            };
            // SAFETY: the CPU has AVX-512F (checked in `new`); `src` holds the (phase-split)
            // plane the window reads, `out` the output plane (asserted above).
            unsafe {
                macro_rules! by_act {
                    ($nv:literal, $nr:literal) => {
                        match act {
                            Act::None => dw512::plane::<$nv, $nr, 0>(self, src, w, bias, out, rows),
                            Act::Relu => dw512::plane::<$nv, $nr, 1>(self, src, w, bias, out, rows),
                            Act::Sigmoid => {
                                dw512::plane::<$nv, $nr, 2>(self, src, w, bias, out, rows)
                            }
                            Act::Silu => dw512::plane::<$nv, $nr, 3>(self, src, w, bias, out, rows),
                        }
                    };
                }
                match self.nv {
                    1 => by_act!(1, 4),
                    2 => by_act!(2, 2),
                    _ => by_act!(4, 1),
                }
            }
            return;
        }
        depthwise_portable(inp, w, bias, act, g, out, phase, rows.start, rows.end);
    }
}

/// Lanes `lo..hi` (clamped to 0..16) set.
#[inline(always)]
fn range_mask(lo: isize, hi: isize) -> u16 {
    let lo = lo.clamp(0, 16) as u32;
    let hi = hi.clamp(0, 16) as u32;
    if hi <= lo {
        0
    } else {
        (((1u32 << (hi - lo)) - 1) << lo) as u16
    }
}

/// The plane a depthwise tap reads: the input itself for stride 1, otherwise each row split into
/// its `sw` phases (columns p, p+s, ...), `[ih][sw][ceil(iw / sw)]`, so that taps read runs;
/// only input rows `rows` are split (the others are left as they were).
fn split_phases<'a>(
    inp: &'a [f32],
    g: &Window,
    phase: &'a mut Vec<f32>,
    rows: std::ops::Range<usize>,
) -> &'a [f32] {
    let s = g.sw;
    if s == 1 {
        return inp;
    }
    let per = g.iw.div_ceil(s);
    // Every position a tap reads is written below, so old contents need no clearing.
    phase.resize(g.ih * s * per, 0.0);
    let (lo, hi) = (rows.start.min(g.ih), rows.end.min(g.ih));
    #[cfg(target_arch = "x86_64")]
    if s == 2 && std::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F; the rows given are [hi - lo][2][per] values of `phase`.
        unsafe {
            dw512::split2(
                &inp[lo * g.iw..hi * g.iw],
                g.iw,
                per,
                &mut phase[lo * 2 * per..hi * 2 * per],
            )
        };
        return phase;
    }
    for (iy, row) in inp.chunks_exact(g.iw).enumerate().take(hi).skip(lo) {
        for p in 0..s {
            let dst = &mut phase[(iy * s + p) * per..(iy * s + p + 1) * per];
            for (d, &v) in dst.iter_mut().zip(row.iter().skip(p).step_by(s)) {
                *d = v;
            }
        }
    }
    phase
}

/// The activations on 16-lane AVX-512 vectors, for kernels that apply them in registers.
#[cfg(target_arch = "x86_64")]
pub(crate) mod act512 {
    use std::arch::x86_64::*;

    use super::Act;

    /// `e^x`, as [`super::exp`] (same reduction and polynomial).
    #[inline(always)]
    unsafe fn exp(x: __m512) -> __m512 {
        // SAFETY: AVX-512F, as the caller guarantees.
        unsafe {
            let x = _mm512_min_ps(
                _mm512_max_ps(x, _mm512_set1_ps(-87.0)),
                _mm512_set1_ps(88.0),
            );
            let n = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(
                _mm512_fmadd_ps(
                    x,
                    _mm512_set1_ps(std::f32::consts::LOG2_E),
                    _mm512_set1_ps(0.5),
                ),
            );
            let r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693_359_4), x);
            let r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.121_944_4e-4), r);
            let mut p = _mm512_set1_ps(1.0 / 720.0);
            for c in [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
                p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(c));
            }
            // p * 2^n in one instruction.
            _mm512_scalef_ps(p, n)
        }
    }

    /// `1 / d` from the 14-bit estimate and one Newton step (about 1e-7 relative).
    #[inline(always)]
    unsafe fn recip(d: __m512) -> __m512 {
        // SAFETY: AVX-512F, as the caller guarantees.
        unsafe {
            let e = _mm512_rcp14_ps(d);
            _mm512_mul_ps(e, _mm512_fnmadd_ps(d, e, _mm512_set1_ps(2.0)))
        }
    }

    /// `act(v + bias)` for activation `A`: 0 none, 1 ReLU, 2 sigmoid, 3 SiLU (kernels compiled once
    /// per activation take it as a const parameter).
    ///
    /// # Safety
    /// AVX-512F must be available.
    #[inline(always)]
    pub(crate) unsafe fn apply_c<const A: u8>(v: __m512, bias: __m512) -> __m512 {
        // SAFETY: forwarded.
        unsafe {
            match A {
                0 => apply(v, bias, Act::None),
                1 => apply(v, bias, Act::Relu),
                2 => apply(v, bias, Act::Sigmoid),
                _ => apply(v, bias, Act::Silu),
            }
        }
    }

    /// `act(v + bias)`.
    ///
    /// # Safety
    /// AVX-512F must be available (callers are `#[target_feature(enable = "avx512f")]`).
    #[inline(always)]
    pub(crate) unsafe fn apply(v: __m512, bias: __m512, act: Act) -> __m512 {
        // SAFETY: AVX-512F, as the caller guarantees.
        unsafe {
            let t = _mm512_add_ps(v, bias);
            match act {
                Act::None => t,
                Act::Relu => _mm512_max_ps(t, _mm512_setzero_ps()),
                Act::Sigmoid => recip(_mm512_add_ps(
                    _mm512_set1_ps(1.0),
                    exp(_mm512_sub_ps(_mm512_setzero_ps(), t)),
                )),
                Act::Silu => _mm512_mul_ps(
                    t,
                    recip(_mm512_add_ps(
                        _mm512_set1_ps(1.0),
                        exp(_mm512_sub_ps(_mm512_setzero_ps(), t)),
                    )),
                ),
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod dw512 {
    use std::arch::x86_64::*;

    use super::{act512, range_mask, Depthwise};

    /// `act(bias + conv)` (activation `A`, as for [`act512::apply_c`]) of one plane, in blocks of `NR` rows x `NV` 16-column vectors computed
    /// together (so that the taps' multiply-adds do not wait on each other). Rows outside the
    /// image read `d.zeros`; blocks at the left and right edges use masked loads: lanes whose
    /// input column is padding read nothing and add zero.
    ///
    /// # Safety
    /// AVX-512F must be available; `src` is the plane as [`super::split_phases`] returns it for
    /// `d`'s window, `w` holds its taps, `out` its output plane.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn plane<const NV: usize, const NR: usize, const A: u8>(
        d: &Depthwise,
        src: &[f32],
        w: &[f32],
        bias: f32,
        out: &mut [f32],
        out_rows: std::ops::Range<usize>,
    ) {
        let g = &d.g;
        let bv = _mm512_set1_ps(bias);
        let s = g.sw;
        let row_len = if s == 1 || d.pairs {
            g.iw
        } else {
            s * g.iw.div_ceil(s)
        };
        let kk = g.kh * g.kw;
        let mut wv = [_mm512_setzero_ps(); 25];
        for (v, &x) in wv.iter_mut().zip(&w[..kk]) {
            *v = _mm512_set1_ps(x);
        }
        let (inner_lo, inner_hi) = d.inner;
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let width = 16 * NV;
        let base = src.as_ptr();
        let zeros = d.zeros.as_ptr();
        // Per block row and kernel row: the input row read (or zeros).
        let mut rows = [[zeros; 8]; NR];
        let mut oy = out_rows.start;
        while oy < out_rows.end {
            let nr = NR.min(out_rows.end - oy);
            for (r, rr) in rows.iter_mut().enumerate() {
                for (ky, p) in rr.iter_mut().enumerate().take(g.kh) {
                    *p = match g.row(oy + r, ky) {
                        Some(iy) if r < nr => base.wrapping_add(iy * row_len),
                        _ => zeros,
                    };
                }
            }
            let mut x0 = 0usize;
            while x0 < g.ow {
                let interior = x0 >= inner_lo && x0 + width <= inner_hi;
                let per_block = g.kw * NV * if d.pairs { 2 } else { 1 };
                let bm = &d.masks[(x0 / width) * per_block..(x0 / width + 1) * per_block];
                // SAFETY: inside the interior every lane reads inside the row; at the edges
                // lanes outside the masks (Window::valid; for pairs: columns 0..iw) are never
                // touched. Zero rows are as long as a row plus a block.
                let a = unsafe {
                    if d.pairs {
                        // Stride 2 on unsplit rows: output column x of a tap at column offset
                        // `off` reads input column 2x + off, the even lanes of the 32 columns
                        // from 2 x0 + off; masks `[kx][vector][half]`.
                        block::<NV, NR>(d, &wv, &rows, 2 * x0 as isize, |p, kx, v| {
                            let m = (kx * NV + v) * 2;
                            let lo = _mm512_maskz_loadu_ps(bm[m], p.wrapping_add(32 * v));
                            let hi = _mm512_maskz_loadu_ps(bm[m + 1], p.wrapping_add(32 * v + 16));
                            _mm512_permutex2var_ps(lo, even, hi)
                        })
                    } else if interior {
                        block::<NV, NR>(d, &wv, &rows, x0 as isize, |p, _, v| {
                            _mm512_loadu_ps(p.wrapping_add(16 * v))
                        })
                    } else {
                        block::<NV, NR>(d, &wv, &rows, x0 as isize, |p, kx, v| {
                            _mm512_maskz_loadu_ps(bm[kx * NV + v], p.wrapping_add(16 * v))
                        })
                    }
                };
                for (r, ar) in a.iter().enumerate().take(nr) {
                    let orow = out[(oy + r) * g.ow..(oy + r + 1) * g.ow].as_mut_ptr();
                    for (v, acc) in ar.iter().enumerate() {
                        let xv = x0 + 16 * v;
                        if xv >= g.ow {
                            break;
                        }
                        // SAFETY: AVX-512F, as for the whole function.
                        let y = unsafe { act512::apply_c::<A>(*acc, bv) };
                        // SAFETY: lanes stored are columns inside the output row.
                        unsafe {
                            if xv + 16 <= g.ow {
                                _mm512_storeu_ps(orow.add(xv), y)
                            } else {
                                _mm512_mask_storeu_ps(
                                    orow.add(xv),
                                    range_mask(0, (g.ow - xv) as isize),
                                    y,
                                )
                            }
                        };
                    }
                }
                x0 += width;
            }
            oy += NR;
        }
    }

    /// The accumulations of one block of [`plane`]: `NR` rows x `NV` vectors; the tap at kernel
    /// column `kx` of a block row whose input row is `r` reads `load(r + col0 + start_kx, kx, v)`
    /// for vector `v`.
    ///
    /// # Safety
    /// As for [`plane`]; `load` must read only inside the row (or mask the lanes outside).
    #[inline(always)]
    unsafe fn block<const NV: usize, const NR: usize>(
        d: &Depthwise,
        wv: &[__m512; 25],
        rows: &[[*const f32; 8]; NR],
        col0: isize,
        load: impl Fn(*const f32, usize, usize) -> __m512,
    ) -> [[__m512; NV]; NR] {
        let g = &d.g;
        let mut a = [[_mm512_setzero_ps(); NV]; NR];
        for ky in 0..g.kh {
            for (kx, &(_, _, start)) in d.taps.iter().enumerate() {
                let wk = wv[ky * g.kw + kx];
                for (ar, rr) in a.iter_mut().zip(rows) {
                    let p = rr[ky].wrapping_offset(col0 + start);
                    for (v, acc) in ar.iter_mut().enumerate() {
                        *acc = _mm512_fmadd_ps(wk, load(p, kx, v), *acc);
                    }
                }
            }
        }
        a
    }

    /// A 16x16 block transpose: `dst[i * dst_stride + j] = src[j * src_stride + i]`.
    ///
    /// # Safety
    /// AVX-512F must be available; `src` readable at `j * src_stride + i` and `dst` writable at
    /// `i * dst_stride + j` for `i, j < 16`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn transpose16(
        src: *const f32,
        src_stride: usize,
        dst: *mut f32,
        dst_stride: usize,
    ) {
        // SAFETY (whole body): in range as the caller guarantees.
        unsafe {
            let mut a = [_mm512_setzero_ps(); 16];
            for (j, v) in a.iter_mut().enumerate() {
                *v = _mm512_loadu_ps(src.add(j * src_stride));
            }
            // Pairs of rows interleaved within 128-bit lanes...
            let mut t = [_mm512_setzero_ps(); 16];
            for i in 0..8 {
                t[2 * i] = _mm512_unpacklo_ps(a[2 * i], a[2 * i + 1]);
                t[2 * i + 1] = _mm512_unpackhi_ps(a[2 * i], a[2 * i + 1]);
            }
            // ...then groups of four rows: u[4g + m], lane k = column 4k + m of rows 4g..4g+4...
            let mut u = [_mm512_setzero_ps(); 16];
            for g in 0..4 {
                let pd = |v: __m512| _mm512_castps_pd(v);
                let (t0, t1, t2, t3) = (t[4 * g], t[4 * g + 1], t[4 * g + 2], t[4 * g + 3]);
                u[4 * g] = _mm512_castpd_ps(_mm512_unpacklo_pd(pd(t0), pd(t2)));
                u[4 * g + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(pd(t0), pd(t2)));
                u[4 * g + 2] = _mm512_castpd_ps(_mm512_unpacklo_pd(pd(t1), pd(t3)));
                u[4 * g + 3] = _mm512_castpd_ps(_mm512_unpackhi_pd(pd(t1), pd(t3)));
            }
            // ...then a 4x4 transpose of the 128-bit lanes: output row 4k + m.
            for m in 0..4 {
                let v0 = _mm512_shuffle_f32x4::<0x88>(u[m], u[4 + m]);
                let v1 = _mm512_shuffle_f32x4::<0xdd>(u[m], u[4 + m]);
                let v2 = _mm512_shuffle_f32x4::<0x88>(u[8 + m], u[12 + m]);
                let v3 = _mm512_shuffle_f32x4::<0xdd>(u[8 + m], u[12 + m]);
                _mm512_storeu_ps(
                    dst.add(m * dst_stride),
                    _mm512_shuffle_f32x4::<0x88>(v0, v2),
                );
                _mm512_storeu_ps(
                    dst.add((4 + m) * dst_stride),
                    _mm512_shuffle_f32x4::<0x88>(v1, v3),
                );
                _mm512_storeu_ps(
                    dst.add((8 + m) * dst_stride),
                    _mm512_shuffle_f32x4::<0xdd>(v0, v2),
                );
                _mm512_storeu_ps(
                    dst.add((12 + m) * dst_stride),
                    _mm512_shuffle_f32x4::<0xdd>(v1, v3),
                );
            }
        }
    }

    /// `out[i] = x[2 i]`.
    ///
    /// # Safety
    /// AVX-512F must be available; `x` holds at least `2 * (out.len() - 1) + 1` values.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn every_other(x: &[f32], out: &mut [f32]) {
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let n = out.len();
        let mut j = 0;
        // SAFETY: 32 inputs from 2j are in range while 2j + 32 <= x.len(), 16 outputs while j + 16 <= n.
        unsafe {
            while j + 16 <= n && 2 * j + 32 <= x.len() {
                let a = _mm512_loadu_ps(x.as_ptr().add(2 * j));
                let b = _mm512_loadu_ps(x.as_ptr().add(2 * j + 16));
                _mm512_storeu_ps(out.as_mut_ptr().add(j), _mm512_permutex2var_ps(a, even, b));
                j += 16;
            }
        }
        for i in j..n {
            out[i] = x[2 * i];
        }
    }

    /// Splits each row of `inp` (`ih` rows of `iw`) into even and odd columns, `[ih][2][per]`.
    ///
    /// # Safety
    /// AVX-512F must be available; `out` holds `ih * 2 * per` values, `per = ceil(iw / 2)`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn split2(inp: &[f32], iw: usize, per: usize, out: &mut [f32]) {
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
        for (row, dst) in inp.chunks_exact(iw).zip(out.chunks_exact_mut(2 * per)) {
            let (ev, od) = dst.split_at_mut(per);
            let mut j = 0;
            // SAFETY: 32 inputs from 2j and 16 outputs from j are in range while 2j + 32 <= iw.
            unsafe {
                while 2 * j + 32 <= iw {
                    let a = _mm512_loadu_ps(row.as_ptr().add(2 * j));
                    let b = _mm512_loadu_ps(row.as_ptr().add(2 * j + 16));
                    _mm512_storeu_ps(ev.as_mut_ptr().add(j), _mm512_permutex2var_ps(a, even, b));
                    _mm512_storeu_ps(od.as_mut_ptr().add(j), _mm512_permutex2var_ps(a, odd, b));
                    j += 16;
                }
            }
            for i in 2 * j..iw {
                if i % 2 == 0 {
                    ev[i / 2] = row[i];
                } else {
                    od[i / 2] = row[i];
                }
            }
        }
    }
}

multiversion! {
    /// [`Depthwise::plane`] without AVX-512.
    fn depthwise_portable(inp: &[f32], w: &[f32], bias: f32, act: Act, g: &Window, out: &mut [f32], phase: &mut Vec<f32>, oy0: usize, oy1: usize) {
        out[oy0 * g.ow..oy1 * g.ow].iter_mut().for_each(|v| *v = 0.0);
        let s = g.sw;
        // With a stride, split each input row into its `s` phases (columns p, p+s, p+2s, ...)
        // once, so that every tap reads a contiguous run.
        let per = g.iw.div_ceil(s);
        if s > 1 {
            phase.clear();
            phase.resize(g.ih * s * per, 0.0);
            for (iy, row) in inp.chunks_exact(g.iw).enumerate() {
                for p in 0..s {
                    let dst = &mut phase[(iy * s + p) * per..(iy * s + p + 1) * per];
                    for (d, &v) in dst.iter_mut().zip(row.iter().skip(p).step_by(s)) {
                        *d = v;
                    }
                }
            }
        }
        for oy in oy0..oy1 {
            let orow = &mut out[oy * g.ow..(oy + 1) * g.ow];
            for ky in 0..g.kh {
                let Some(iy) = g.row(oy, ky) else { continue };
                for kx in 0..g.kw {
                    let wv = w[ky * g.kw + kx];
                    let off = (kx * g.dw) as isize - g.pl as isize;
                    let (lo, hi) = Window::valid(off, s, g.iw, g.ow);
                    if lo >= hi {
                        continue;
                    }
                    let src: &[f32] = if s == 1 {
                        let a = iy * g.iw + (lo as isize + off) as usize;
                        &inp[a..a + (hi - lo)]
                    } else {
                        let p = off.rem_euclid(s as isize) as usize;
                        let base = (iy * s + p) * per + (lo as isize + (off - p as isize) / s as isize) as usize;
                        &phase[base..base + (hi - lo)]
                    };
                    orow[lo..hi].iter_mut().zip(src).for_each(|(o, &x)| *o += wv * x);
                }
            }
        }
        act_body(&mut out[oy0 * g.ow..oy1 * g.ow], bias, act);
    }
}

/// Fills `cols` (`[c * kh * kw, (oy1 - oy0) * ow]`, row-major) with the im2col patches of the
/// `c` channels in `inp` for output rows `oy0..oy1`.
pub(crate) fn im2col(inp: &[f32], c: usize, g: &Window, oy0: usize, oy1: usize, cols: &mut [f32]) {
    let rows = oy1 - oy0;
    let width = rows * g.ow;
    for ci in 0..c {
        let plane = &inp[ci * g.ih * g.iw..(ci + 1) * g.ih * g.iw];
        for ky in 0..g.kh {
            for kx in 0..g.kw {
                let r = (ci * g.kh + ky) * g.kw + kx;
                let dst = &mut cols[r * width..(r + 1) * width];
                let off = (kx * g.dw) as isize - g.pl as isize;
                let (lo, hi) = Window::valid(off, g.sw, g.iw, g.ow);
                for (j, oy) in (oy0..oy1).enumerate() {
                    let d = &mut dst[j * g.ow..(j + 1) * g.ow];
                    match g.row(oy, ky) {
                        None => d.iter_mut().for_each(|v| *v = 0.0),
                        Some(iy) => {
                            let irow = &plane[iy * g.iw..(iy + 1) * g.iw];
                            d[..lo].iter_mut().for_each(|v| *v = 0.0);
                            d[hi.max(lo)..].iter_mut().for_each(|v| *v = 0.0);
                            if g.sw == 1 {
                                let a = (lo as isize + off) as usize;
                                d[lo..hi].copy_from_slice(&irow[a..a + (hi - lo)]);
                            } else {
                                for (ox, v) in d[lo..hi].iter_mut().enumerate() {
                                    let ix = ((ox + lo) * g.sw) as isize + off;
                                    *v = irow[ix as usize];
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// `dst[m x n] (row stride dst_rs) = a[m x k] (row-major) * b[k x n] (row stride b_rs)`.
///
/// # Safety
/// `dst` must be valid for writes at `i * dst_rs + j` for `i < m`, `j < n`, and not alias `a`/`b`;
/// `a` must hold `m * k` values and `b` must be valid for reads at `p * b_rs + j`.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: *mut f32,
    dst_rs: usize,
    a: *const f32,
    b: *const f32,
    b_rs: usize,
    threads: usize,
) {
    let parallelism = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: forwarded from the caller; gemm computes dst = 0 * dst + 1 * a * b without reading dst.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            dst_rs as isize,
            false,
            a,
            1,
            k as isize,
            b,
            1,
            b_rs as isize,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// Max pooling of one channel plane, separably: the max over the window's columns, then over
/// its rows (exact: max is associative). Padded positions are ignored.
pub(crate) fn maxpool_plane(inp: &[f32], g: &Window, tmp: &mut Vec<f32>, out: &mut [f32]) {
    tmp.clear();
    tmp.resize(g.ih * g.ow, f32::NEG_INFINITY);
    for iy in 0..g.ih {
        let irow = &inp[iy * g.iw..(iy + 1) * g.iw];
        let trow = &mut tmp[iy * g.ow..(iy + 1) * g.ow];
        for kx in 0..g.kw {
            let off = (kx * g.dw) as isize - g.pl as isize;
            let (lo, hi) = Window::valid(off, g.sw, g.iw, g.ow);
            if lo >= hi {
                continue;
            }
            let first = ((lo * g.sw) as isize + off) as usize;
            if g.sw == 1 {
                // Contiguous: vectorises.
                trow[lo..hi]
                    .iter_mut()
                    .zip(&irow[first..first + (hi - lo)])
                    .for_each(|(t, &v)| *t = t.max(v));
            } else {
                for (t, &v) in trow[lo..hi]
                    .iter_mut()
                    .zip(irow[first..].iter().step_by(g.sw))
                {
                    *t = t.max(v);
                }
            }
        }
    }
    for oy in 0..g.oh {
        let orow = &mut out[oy * g.ow..(oy + 1) * g.ow];
        orow.iter_mut().for_each(|v| *v = f32::NEG_INFINITY);
        for ky in 0..g.kh {
            let Some(iy) = g.row(oy, ky) else { continue };
            let trow = &tmp[iy * g.ow..(iy + 1) * g.ow];
            orow.iter_mut().zip(trow).for_each(|(o, &t)| *o = o.max(t));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_accurate_over_the_range_used() {
        let mut worst = 0.0f64;
        let mut x = -80.0f32;
        while x < 80.0 {
            let rel = ((exp(x) as f64 - (x as f64).exp()) / (x as f64).exp()).abs();
            worst = worst.max(rel);
            x += 0.037;
        }
        assert!(worst < 5e-7, "worst relative error {worst}");
        assert!(exp(-1000.0) >= 0.0 && exp(-1000.0) < 1e-37);
        assert!(exp(1000.0).is_finite());
    }

    #[test]
    fn silu_and_sigmoid_match_the_definition() {
        let x: Vec<f32> = (-200..200).map(|i| i as f32 * 0.1).collect();
        let mut y = vec![0.0; x.len()];
        unary(&x, &mut y, Act::Silu, false);
        for (a, b) in x.iter().zip(&y) {
            let want = *a as f64 / (1.0 + (-*a as f64).exp());
            assert!(
                (*b as f64 - want).abs() < 1e-5,
                "silu({a}) = {b}, want {want}"
            );
        }
        unary(&x, &mut y, Act::Sigmoid, false);
        for (a, b) in x.iter().zip(&y) {
            let want = 1.0 / (1.0 + (-*a as f64).exp());
            assert!((*b as f64 - want).abs() < 1e-6);
        }
    }

    fn naive_conv_plane(inp: &[f32], w: &[f32], g: &Window) -> Vec<f32> {
        let mut out = vec![0.0; g.oh * g.ow];
        for oy in 0..g.oh {
            for ox in 0..g.ow {
                let mut acc = 0.0;
                for ky in 0..g.kh {
                    for kx in 0..g.kw {
                        let iy = (oy * g.sh + ky * g.dh) as isize - g.pt as isize;
                        let ix = (ox * g.sw + kx * g.dw) as isize - g.pl as isize;
                        if iy >= 0 && ix >= 0 && (iy as usize) < g.ih && (ix as usize) < g.iw {
                            acc += w[ky * g.kw + kx] * inp[iy as usize * g.iw + ix as usize];
                        }
                    }
                }
                out[oy * g.ow + ox] = acc;
            }
        }
        out
    }

    fn window(k: usize, s: usize, d: usize, p: usize, ih: usize, iw: usize) -> Window {
        let o = |i: usize| (i + 2 * p - d * (k - 1) - 1) / s + 1;
        Window {
            kh: k,
            kw: k,
            sh: s,
            sw: s,
            dh: d,
            dw: d,
            pt: p,
            pl: p,
            ih,
            iw,
            oh: o(ih),
            ow: o(iw),
        }
    }

    #[test]
    fn depthwise_and_im2col_match_a_naive_convolution() {
        for &(k, s, d, p, ih, iw) in &[
            (3, 1, 1, 1, 7, 9),
            (3, 2, 1, 1, 8, 11),
            (5, 2, 1, 2, 9, 9),
            (3, 3, 2, 2, 10, 13),
            (1, 1, 1, 0, 4, 5),
            (2, 2, 1, 0, 6, 6),
        ] {
            let g = window(k, s, d, p, ih, iw);
            let inp: Vec<f32> = (0..ih * iw).map(|i| ((i * 37) % 17) as f32 - 8.0).collect();
            let w: Vec<f32> = (0..k * k).map(|i| (i as f32 * 0.3) - 1.0).collect();
            let want = naive_conv_plane(&inp, &w, &g);
            let mut out = vec![0.0; g.oh * g.ow];
            let mut phase = Vec::new();
            let dw = Depthwise::new(&g);
            dw.plane(&inp, &w, 0.0, Act::None, &mut out, &mut phase, 0..g.oh);
            // Again in two row ranges, as a team splits it.
            let mut halves = vec![f32::NAN; g.oh * g.ow];
            dw.plane(
                &inp,
                &w,
                0.0,
                Act::None,
                &mut halves,
                &mut phase,
                0..g.oh / 2,
            );
            dw.plane(
                &inp,
                &w,
                0.0,
                Act::None,
                &mut halves,
                &mut phase,
                g.oh / 2..g.oh,
            );
            assert_eq!(out, halves, "depthwise {k}/{s}/{d}/{p} in halves");
            for (a, b) in out.iter().zip(&want) {
                assert!(
                    (a - b).abs() < 1e-4,
                    "depthwise {k}/{s}/{d}/{p}: {a} vs {b}"
                );
            }
            let mut cols = vec![f32::NAN; k * k * g.oh * g.ow];
            im2col(&inp, 1, &g, 0, g.oh, &mut cols);
            for (j, b) in want.iter().enumerate() {
                let a: f32 = (0..k * k).map(|r| w[r] * cols[r * g.oh * g.ow + j]).sum();
                assert!((a - b).abs() < 1e-4, "im2col {k}/{s}/{d}/{p}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn transposes_match_a_naive_gather() {
        // [outer][a][b] read as [outer][b][a] (the last two axes swapped), with sizes that
        // leave partial 16x16 blocks, and a start offset.
        for &(outer, a, b) in &[
            (1usize, 85usize, 3549usize),
            (2, 37, 21),
            (1, 16, 16),
            (1, 3, 40),
        ] {
            let start = 5;
            let x: Vec<f32> = (0..start + outer * a * b).map(|i| i as f32).collect();
            let shape = [outer, b, a];
            let st = [(a * b) as isize, 1, b as isize];
            let mut y = vec![f32::NAN; outer * a * b];
            gather_strided(&x, start, &st, &shape, &mut y);
            for o in 0..outer {
                for i in 0..b {
                    for j in 0..a {
                        assert_eq!(
                            y[(o * b + i) * a + j],
                            x[start + o * a * b + j * b + i],
                            "{outer}x{a}x{b} at {o},{i},{j}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn separable_maxpool_matches_a_naive_one() {
        let g = window(5, 1, 1, 2, 9, 7);
        let inp: Vec<f32> = (0..63).map(|i| ((i * 29) % 31) as f32).collect();
        let mut out = vec![0.0; g.oh * g.ow];
        maxpool_plane(&inp, &g, &mut Vec::new(), &mut out);
        for oy in 0..g.oh {
            for ox in 0..g.ow {
                let mut m = f32::NEG_INFINITY;
                for iy in oy.saturating_sub(2)..(oy + 3).min(9) {
                    for ix in ox.saturating_sub(2)..(ox + 3).min(7) {
                        m = m.max(inp[iy * 7 + ix]);
                    }
                }
                assert_eq!(out[oy * g.ow + ox], m);
            }
        }
    }

    #[test]
    fn broadcasting_binary_ops() {
        // [2,3] + [3] and [2,1] * [1,3]
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let b = [10.0, 20.0, 30.0];
        let out = [2, 3];
        let mut y = [0.0; 6];
        binary(
            BinOp::Add,
            &a,
            &broadcast_strides(&[2, 3], &out),
            &b,
            &broadcast_strides(&[3], &out),
            &out,
            &mut y,
        );
        assert_eq!(y, [11.0, 22.0, 33.0, 14.0, 25.0, 36.0]);
        binary(
            BinOp::Mul,
            &[2.0, 3.0],
            &broadcast_strides(&[2, 1], &out),
            &b,
            &broadcast_strides(&[1, 3], &out),
            &out,
            &mut y,
        );
        assert_eq!(y, [20.0, 40.0, 60.0, 30.0, 60.0, 90.0]);
    }

    #[test]
    fn matmul_computes_a_product() {
        let (m, n, k) = (3, 5, 4);
        let a: Vec<f32> = (0..m * k).map(|i| i as f32).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32) * 0.5 - 2.0).collect();
        let mut c = vec![f32::NAN; m * n];
        // SAFETY: buffers sized for the shapes.
        unsafe { matmul(m, n, k, c.as_mut_ptr(), n, a.as_ptr(), b.as_ptr(), n, 1) };
        for i in 0..m {
            for j in 0..n {
                let want: f32 = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
                assert!((c[i * n + j] - want).abs() < 1e-4);
            }
        }
    }
}

#[cfg(test)]
mod speed {
    use super::*;

    /// Not an assertion: prints the depthwise kernel's speed (`-- --ignored --nocapture`).
    #[test]
    #[ignore]
    fn depthwise_throughput() {
        for &(s, ih) in &[
            (1usize, 52usize),
            (2, 208),
            (1, 104),
            (1, 13),
            (1, 26),
            (2, 26),
        ] {
            let oh = (ih + 2 - 3) / s + 1;
            let g = Window {
                kh: 3,
                kw: 3,
                sh: s,
                sw: s,
                dh: 1,
                dw: 1,
                pt: 1,
                pl: 1,
                ih,
                iw: ih,
                oh,
                ow: oh,
            };
            let inp: Vec<f32> = (0..ih * ih).map(|i| (i % 13) as f32).collect();
            let w = [0.1f32; 9];
            let mut out = vec![0.0; oh * oh];
            let mut phase = Vec::new();
            let dw = Depthwise::new(&g);
            for act in [Act::None, Act::Silu] {
                let mut best = f64::MAX;
                for _ in 0..50 {
                    let t = std::time::Instant::now();
                    dw.plane(&inp, &w, 0.0, act, &mut out, &mut phase, 0..oh);
                    best = best.min(t.elapsed().as_secs_f64());
                }
                eprintln!(
                    "dw s{s} {ih}x{ih} {act:?}: {:.1} us/plane, {:.2} ns/output",
                    best * 1e6,
                    best * 1e9 / (oh * oh) as f64
                );
            }
        }
    }
}
