//! Depthwise convolutions: one filter per channel, on AVX-512 a register kernel with the
//! per-window set-up shared by all planes, elsewhere a loop compiled per instruction set.

use crate::isa::Isa;
use crate::kernels::act::{act_body, Act};
use crate::kernels::window::Window;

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
    /// The kernels of the plan (for the portable loop when `fast` is false).
    isa: Isa,
    /// Stride 2 read straight from the input: each tap loads 32 consecutive columns and keeps the
    /// even ones (a permute), instead of splitting the rows into phases first.
    pairs: bool,
}

impl Depthwise {
    /// The shared set-up of a depthwise convolution over windows `g` with the kernels of `isa`.
    pub(crate) fn new(g: &Window, isa: Isa) -> Depthwise {
        let s = g.sw;
        let per = g.iw.div_ceil(s);
        let fast = cfg!(target_arch = "x86_64") && isa.avx512() && g.kh * g.kw <= 25 && g.kh <= 8;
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
            isa,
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
                split_phases(inp, g, phase, iy0..iy1, true)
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
        depthwise_portable(
            self.isa, inp, w, bias, act, g, out, phase, rows.start, rows.end,
        );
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
/// only input rows `rows` are split (the others are left as they were); `avx512`: with the
/// AVX-512 permutes (the caller checked that its `Isa` has them).
fn split_phases<'a>(
    inp: &'a [f32],
    g: &Window,
    phase: &'a mut Vec<f32>,
    rows: std::ops::Range<usize>,
    avx512: bool,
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
    if s == 2 && avx512 {
        // SAFETY: the CPU has AVX-512F (caller); the rows given are [hi - lo][2][per] values of `phase`.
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

#[cfg(target_arch = "x86_64")]
mod dw512 {
    use std::arch::x86_64::*;

    use super::{range_mask, Depthwise};
    use crate::kernels::act512;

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
        // SAFETY: (whole body) AVX-512F is available, as [`plane`]'s caller guarantees; the loads
        // go through `load`, which reads only inside the row.
        unsafe {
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
