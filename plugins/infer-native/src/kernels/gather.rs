//! Strided gathers: the copies behind Slice and Transpose, with AVX-512 tiles and permutes.

use crate::isa::Isa;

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
/// the general gather behind Slice and Transpose (AVX-512 tiles and permutes where `isa` allows).
pub(crate) fn gather_strided(
    isa: Isa,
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
            let wide = isa.avx512();
            for r0 in (0..rows).step_by(T) {
                for c0 in (0..inner).step_by(T) {
                    let c1 = (c0 + T).min(inner);
                    #[cfg(target_arch = "x86_64")]
                    if wide && r0 + T <= rows && c1 - c0 == T {
                        // SAFETY: AVX-512F is available (`isa`); the 16 source rows base + r0 + c*step
                        // (c in c0..c0+16) hold 16 values each, in range by the assertion above,
                        // and the 16 output rows r0.. hold 16 values from column c0.
                        unsafe {
                            avx512::transpose16(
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
        } else if !(step == 2 && every_other(isa, &x[off as usize..], out)) {
            for (i, v) in out.iter_mut().enumerate() {
                *v = x[(off + i as isize * step) as usize];
            }
        }
        advance(&mut idx, &mut off, &shape[..rank - 1], st);
    }
}

/// `out[i] = x[2 i]` with AVX-512 permutes; false (nothing done) where `isa` has no AVX-512.
fn every_other(isa: Isa, x: &[f32], out: &mut [f32]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if isa.avx512() {
        assert!(
            x.len() > 2 * (out.len().max(1) - 1),
            "strided gather past its input"
        );
        // SAFETY: the CPU has AVX-512F; lengths checked above.
        unsafe { avx512::every_other(x, out) };
        return true;
    }
    let _ = (isa, x, out);
    false
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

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
        // SAFETY: (whole body) in range as the caller guarantees.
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
}
