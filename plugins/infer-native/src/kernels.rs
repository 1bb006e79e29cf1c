//! Numeric kernels on plain row-major f32 buffers.
//!
//! Loops are written so that the compiler vectorises them, and the hot ones are compiled several
//! times (AVX-512, AVX2+FMA, baseline), the plan's [`Isa`] choosing one (`multiversion!`). Matrix
//! products go to the `gemm` crate, which carries its own run-time dispatched kernels.
//!
//! Here: element-wise operators and the matrix-product wrapper; by family in the
//! submodules: `act` (the fused activations), `window` (window geometry, im2col, max pooling), `depthwise` (the depthwise
//! convolution kernels), `gather` (strided gathers, transposes), `act512` (activations on
//! AVX-512 vectors).

use crate::isa::Isa;

/// Defines `fn $name(isa: Isa, args)` whose body is compiled for AVX-512, for AVX2+FMA and for
/// the baseline target, and runs the version `isa` names.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])* #[allow(clippy::too_many_arguments)] $vis fn $name(isa: $crate::isa::Isa, $($arg: $ty),*) {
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
                if isa.avx512() {
                    // SAFETY: the CPU has the features `wide` is compiled for (an `Isa` names
                    // only levels the CPU has).
                    return unsafe { wide($($arg),*) };
                }
                if isa.avx2() {
                    // SAFETY: as above, for `mid`.
                    return unsafe { mid($($arg),*) };
                }
            }
            let _ = isa;
            body($($arg),*)
        }
    };
}

// After `multiversion!`, which the submodules use.
pub(crate) mod act;
#[cfg(target_arch = "x86_64")]
pub(crate) mod act512;
mod depthwise;
mod gather;
pub(crate) mod window;

use act::act_body;
pub(crate) use act::{exp, Act};
pub(crate) use depthwise::Depthwise;
pub(crate) use gather::gather_strided;
pub(crate) use window::{im2col, maxpool_plane, Window};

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
#[allow(clippy::too_many_arguments)]
pub(crate) fn binary(
    isa: Isa,
    op: BinOp,
    a: &[f32],
    sa: &[usize],
    b: &[f32],
    sb: &[usize],
    out: &[usize],
    y: &mut [f32],
) {
    if sa.iter().zip(sb).all(|(x, z)| x == z) && a.len() == y.len() && b.len() == y.len() {
        binary_row(isa, op, a, 1, b, 1, y);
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
        binary_row(isa, op, ra, la, rb, lb, &mut y[oy..oy + inner]);
    });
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

#[cfg(test)]
mod speed;
#[cfg(test)]
mod tests;
