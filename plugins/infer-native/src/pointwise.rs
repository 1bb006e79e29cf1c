//! The matrix product behind 1x1 convolutions (and im2col blocks), `Y[co][p] = sum_ci W[co][ci] *
//! X[ci][p]`, on NCHW data as it lies: X's rows are contiguous runs of pixels. The weights are
//! packed once, at plan time, in tiles of [`ROWS`] output channels; per 64-pixel column block the
//! K rows of X are copied into one contiguous panel when several channel tiles will read them.
//! [`direct`] runs stride-1 convolutions on the same register tile from a padded input.
//!
//! On AVX-512 CPUs a register-blocked kernel computes [`ROWS`] channels x 64 pixels per step (24
//! accumulators) and applies the bias and activation while the tile is in cache; elsewhere (or
//! with the portable kernels forced, see [`Isa`]) the `gemm` crate does the product and a second
//! pass the epilogue.

use crate::isa::Isa;
use crate::kernels::{self, Act};
use crate::team::{split, Team};

/// Output channels per weight tile.
pub(crate) const ROWS: usize = 6;
/// Pixels per register tile (four 16-lane vectors).
const COLS: usize = 64;

/// Weights `[cout][k]` in tiles of [`ROWS`] channels, each tile laid out `[k][rows]`.
#[derive(Debug, Clone)]
pub(crate) struct PackedWeights {
    pub cout: usize,
    pub k: usize,
    /// Row-major `[cout][k]`, for the fallback path.
    plain: Vec<f32>,
    packed: Vec<f32>,
}

impl PackedWeights {
    pub(crate) fn new(w: &[f32], cout: usize, k: usize) -> Self {
        let mut packed = Vec::with_capacity(cout * k);
        for t in (0..cout).step_by(ROWS) {
            let rows = ROWS.min(cout - t);
            for ci in 0..k {
                for r in 0..rows {
                    packed.push(w[(t + r) * k + ci]);
                }
            }
        }
        PackedWeights {
            cout,
            k,
            plain: w.to_vec(),
            packed,
        }
    }
}

thread_local! {
    /// Per thread: the packed input panel of the 1x1 kernel.
    static PANEL: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A pointer to an output buffer, shared by workers that write disjoint parts of it.
#[derive(Clone, Copy)]
pub(crate) struct SharedOut(pub(crate) *mut f32);
// SAFETY: workers write disjoint regions; the caller joins them before touching the buffer.
unsafe impl Send for SharedOut {}
// SAFETY: as above.
unsafe impl Sync for SharedOut {}

impl SharedOut {
    /// The pointer (a method, so that closures capture the whole `Send` wrapper).
    pub(crate) fn ptr(self) -> *mut f32 {
        self.0
    }
}

/// `y[co * ldy + p] = act(bias[co] + sum_ci w[co][ci] * x[ci * ldx + p])` for `p < n`, split
/// over `team` if given: by pixels (so each thread reads what it wrote in earlier steps) when
/// there are enough, by output channels otherwise. The AVX-512 kernel runs where `isa` has it,
/// the `gemm` crate (on the rayon pool installed by the caller) elsewhere.
///
/// # Safety
/// `x` must be readable at `ci * ldx + p` for `ci < w.k`, `p < n`; `y` writable at `co * ldy + p`
/// for `co < w.cout`, `p < n`, not aliasing `x`.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn product(
    isa: Isa,
    w: &PackedWeights,
    bias: &[f32],
    act: Act,
    x: *const f32,
    ldx: usize,
    n: usize,
    y: *mut f32,
    ldy: usize,
    residual: Option<*const f32>,
    team: Option<&Team>,
) {
    if !isa.avx512() {
        // SAFETY: forwarded.
        unsafe {
            kernels::matmul(
                w.cout,
                n,
                w.k,
                y,
                ldy,
                w.plain.as_ptr(),
                x,
                ldx,
                if team.is_some() {
                    rayon::current_num_threads()
                } else {
                    1
                },
            )
        };
        for (co, &b) in bias.iter().enumerate().take(w.cout) {
            // SAFETY: row co of y, n values, as the caller guarantees.
            let row = unsafe { std::slice::from_raw_parts_mut(y.add(co * ldy), n) };
            kernels::bias_act(isa, row, b, act);
            if let Some(r) = residual {
                // SAFETY: the residual has y's layout (caller's guarantee).
                let r = unsafe { std::slice::from_raw_parts(r.add(co * ldy), n) };
                row.iter_mut().zip(r).for_each(|(v, &r)| *v += r);
            }
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let parts = team.map_or(1, Team::parts);
        let tiles = w.cout.div_ceil(ROWS);
        let by_pixels = n.div_ceil(COLS) >= 2 * parts;
        let out = SharedOut(y);
        let xin = x as usize;
        let res = residual.map_or(0, |r| r as usize);
        let run = |part: usize| {
            let (px, tl) = if by_pixels {
                (split(n, parts, part, COLS), 0..tiles)
            } else {
                (0..n, split(tiles, parts, part, 1))
            };
            PANEL.with(|panel| {
                let mut panel = panel.borrow_mut();
                for p in px.clone().step_by(COLS) {
                    let cols = COLS.min(px.end - p);
                    // With several channel tiles, the K rows of this column block are copied
                    // into one contiguous panel first: the tiles then read one stream instead
                    // of K strided ones.
                    let (xp, ld) = if tl.len() > 1 {
                        panel.resize(w.k * COLS, 0.0);
                        for ci in 0..w.k {
                            // SAFETY: row ci, columns p..p+cols of x (caller's guarantee).
                            let src = unsafe {
                                std::slice::from_raw_parts(
                                    (xin as *const f32).add(ci * ldx + p),
                                    cols,
                                )
                            };
                            panel[ci * COLS..ci * COLS + cols].copy_from_slice(src);
                        }
                        (panel.as_ptr(), COLS)
                    } else {
                        // SAFETY: column p of x.
                        (unsafe { (xin as *const f32).add(p) }, ldx)
                    };
                    for t in tl.clone().map(|t| t * ROWS) {
                        let rows = ROWS.min(w.cout - t);
                        // SAFETY: tile (t.., p..p+cols) is inside the ranges the caller
                        // guarantees (or the panel), and distinct parts write distinct tiles.
                        unsafe {
                            let wp = w.packed.as_ptr().add(t * w.k);
                            let yp = out.ptr().add(t * ldy + p);
                            let rp = if res == 0 {
                                std::ptr::null()
                            } else {
                                (res as *const f32).add(t * ldy + p)
                            };
                            avx512::tile(
                                rows,
                                w.k,
                                wp,
                                xp,
                                ld,
                                yp,
                                ldy,
                                rp,
                                cols,
                                &bias[t..t + rows],
                                act,
                            );
                        }
                    }
                }
            })
        };
        match team {
            Some(t) if parts > 1 && w.cout * n >= 16 * 1024 => t.run(&run),
            _ => (0..parts).for_each(run),
        }
    }
}

/// A stride-1 convolution straight from a zero-padded input, without im2col: output row `oy`,
/// columns `ox..ox+64` are one register tile whose `k`-th input row starts at
/// `xpad + oy * pitch + ox + offs[k]` (`offs[k]` locates channel and tap of the `k`-th weight
/// column). `y[co * ldy + oy * ow + ox] = act(bias[co] + ...)`; rows are split over `team`.
///
/// # Safety
/// AVX-512F must be available (an [`Isa`] with it); every `xpad + oy * pitch + ox + offs[k]` for `oy < oh`,
/// `ox < ow` must be readable, and `y` writable at `co * ldy + oy * ow + ox` for `co < w.cout`.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn direct(
    w: &PackedWeights,
    bias: &[f32],
    act: Act,
    xpad: *const f32,
    offs: &[isize],
    pitch: usize,
    (oh, ow): (usize, usize),
    y: *mut f32,
    ldy: usize,
    team: Option<&Team>,
) {
    debug_assert_eq!(offs.len(), w.k);
    #[cfg(target_arch = "x86_64")]
    {
        let parts = team.map_or(1, Team::parts);
        let out = SharedOut(y);
        let xin = xpad as usize;
        let run = |part: usize| {
            for oy in split(oh, parts, part, 1) {
                for ox in (0..ow).step_by(COLS) {
                    let cols = COLS.min(ow - ox);
                    for t in (0..w.cout).step_by(ROWS) {
                        let rows = ROWS.min(w.cout - t);
                        // SAFETY: as the caller guarantees; parts write disjoint rows.
                        unsafe {
                            avx512::tile_offs(
                                rows,
                                w.packed.as_ptr().add(t * w.k),
                                (xin as *const f32).add(oy * pitch + ox),
                                offs,
                                out.ptr().add(t * ldy + oy * ow + ox),
                                ldy,
                                cols,
                                &bias[t..t + rows],
                                act,
                            )
                        };
                    }
                }
            }
        };
        match team {
            Some(t) if parts > 1 => t.run(&run),
            _ => (0..parts).for_each(run),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (w, bias, act, xpad, offs, pitch, oh, ow, y, ldy, team);
        unreachable!("direct convolution without AVX-512");
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    use super::ROWS;
    use crate::kernels::{act512, Act};

    /// Lane masks for the four vectors of a tile holding `cols` valid pixels.
    #[inline(always)]
    fn masks(cols: usize) -> [__mmask16; 4] {
        let m = |v: usize| -> __mmask16 {
            let valid = cols.saturating_sub(v * 16).min(16);
            ((1u32 << valid) - 1) as __mmask16
        };
        [m(0), m(1), m(2), m(3)]
    }

    /// The register tile: `R` channels x `cols` (<= 64) pixels, activation `A`; the `ci`-th input
    /// row starts at `row(ci)` for `ci < k`; `res` (or null) is added after the activation.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn tile_r<const R: usize, const A: u8>(
        k: usize,
        w: *const f32,
        row: impl Fn(usize) -> *const f32,
        y: *mut f32,
        ldy: usize,
        res: *const f32,
        cols: usize,
        bias: &[f32],
    ) {
        let m = masks(cols);
        // SAFETY: (whole body) the caller guarantees the ranges; masked lanes are not touched.
        unsafe {
            let mut acc = [[_mm512_setzero_ps(); 4]; R];
            for ci in 0..k {
                let xp = row(ci);
                let x0 = _mm512_maskz_loadu_ps(m[0], xp);
                let x1 = _mm512_maskz_loadu_ps(m[1], xp.add(16));
                let x2 = _mm512_maskz_loadu_ps(m[2], xp.add(32));
                let x3 = _mm512_maskz_loadu_ps(m[3], xp.add(48));
                let wp = w.add(ci * R);
                for (r, a) in acc.iter_mut().enumerate() {
                    let wv = _mm512_set1_ps(*wp.add(r));
                    a[0] = _mm512_fmadd_ps(wv, x0, a[0]);
                    a[1] = _mm512_fmadd_ps(wv, x1, a[1]);
                    a[2] = _mm512_fmadd_ps(wv, x2, a[2]);
                    a[3] = _mm512_fmadd_ps(wv, x3, a[3]);
                }
            }
            for (r, a) in acc.iter().enumerate() {
                let yp = y.add(r * ldy);
                let b = _mm512_set1_ps(bias[r]);
                let mut v = [
                    act512::apply_c::<A>(a[0], b),
                    act512::apply_c::<A>(a[1], b),
                    act512::apply_c::<A>(a[2], b),
                    act512::apply_c::<A>(a[3], b),
                ];
                if !res.is_null() {
                    let rp = res.add(r * ldy);
                    for (q, v) in v.iter_mut().enumerate() {
                        *v = _mm512_add_ps(*v, _mm512_maskz_loadu_ps(m[q], rp.add(16 * q)));
                    }
                }
                _mm512_mask_storeu_ps(yp, m[0], v[0]);
                _mm512_mask_storeu_ps(yp.add(16), m[1], v[1]);
                _mm512_mask_storeu_ps(yp.add(32), m[2], v[2]);
                _mm512_mask_storeu_ps(yp.add(48), m[3], v[3]);
            }
        }
    }

    /// [`tile_r`] for `rows` (<= ROWS) channels and a run-time activation.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn dispatch(
        rows: usize,
        k: usize,
        w: *const f32,
        row: impl Fn(usize) -> *const f32 + Copy,
        y: *mut f32,
        ldy: usize,
        res: *const f32,
        cols: usize,
        bias: &[f32],
        act: Act,
    ) {
        debug_assert!(rows <= ROWS);
        // SAFETY: forwarded.
        unsafe {
            macro_rules! by_rows {
                ($a:literal) => {
                    match rows {
                        6 => tile_r::<6, $a>(k, w, row, y, ldy, res, cols, bias),
                        5 => tile_r::<5, $a>(k, w, row, y, ldy, res, cols, bias),
                        4 => tile_r::<4, $a>(k, w, row, y, ldy, res, cols, bias),
                        3 => tile_r::<3, $a>(k, w, row, y, ldy, res, cols, bias),
                        2 => tile_r::<2, $a>(k, w, row, y, ldy, res, cols, bias),
                        _ => tile_r::<1, $a>(k, w, row, y, ldy, res, cols, bias),
                    }
                };
            }
            match act {
                Act::None => by_rows!(0),
                Act::Relu => by_rows!(1),
                Act::Sigmoid => by_rows!(2),
                Act::Silu => by_rows!(3),
            }
        }
    }

    /// One register tile of [`super::direct`]: `rows` (<= ROWS) channels x `cols` (<= 64)
    /// pixels, the `k`-th input row at `x + offs[k]`.
    ///
    /// # Safety
    /// AVX-512F must be available; pointers as for [`super::direct`].
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn tile_offs(
        rows: usize,
        w: *const f32,
        x: *const f32,
        offs: &[isize],
        y: *mut f32,
        ldy: usize,
        cols: usize,
        bias: &[f32],
        act: Act,
    ) {
        let row = |ci: usize| x.wrapping_offset(offs[ci]);
        // SAFETY: forwarded (no residual).
        unsafe {
            dispatch(
                rows,
                offs.len(),
                w,
                row,
                y,
                ldy,
                std::ptr::null(),
                cols,
                bias,
                act,
            )
        }
    }

    /// One register tile: `rows` (<= ROWS) channels x `cols` (<= 64) pixels, input row `ci` at
    /// `x + ci * ldx`, `res` (or null) added after the activation.
    ///
    /// # Safety
    /// AVX-512F must be available; pointers as for [`super::product`].
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn tile(
        rows: usize,
        k: usize,
        w: *const f32,
        x: *const f32,
        ldx: usize,
        y: *mut f32,
        ldy: usize,
        res: *const f32,
        cols: usize,
        bias: &[f32],
        act: Act,
    ) {
        let row = |ci: usize| x.wrapping_add(ci * ldx);
        // SAFETY: forwarded.
        unsafe { dispatch(rows, k, w, row, y, ldy, res, cols, bias, act) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn product_matches_a_naive_one_for_ragged_sizes() {
        for &(cout, k, n) in &[
            (1, 1, 1),
            (7, 3, 70),
            (16, 12, 130),
            (13, 5, 64),
            (6, 9, 15),
        ] {
            let w: Vec<f32> = (0..cout * k).map(|i| ((i * 13) % 7) as f32 - 3.0).collect();
            let x: Vec<f32> = (0..k * n).map(|i| ((i * 5) % 11) as f32 * 0.25).collect();
            let bias: Vec<f32> = (0..cout).map(|i| i as f32).collect();
            let pw = PackedWeights::new(&w, cout, k);
            // Output with a wider row stride than n, to check strides.
            let ldy = n + 3;
            for isa in [Isa::detect(), Isa::PORTABLE] {
                let mut y = vec![f32::NAN; cout * ldy];
                // SAFETY: sizes match.
                unsafe {
                    product(
                        isa,
                        &pw,
                        &bias,
                        Act::None,
                        x.as_ptr(),
                        n,
                        n,
                        y.as_mut_ptr(),
                        ldy,
                        None,
                        None,
                    )
                };
                for co in 0..cout {
                    for p in 0..n {
                        let want: f32 =
                            bias[co] + (0..k).map(|ci| w[co * k + ci] * x[ci * n + p]).sum::<f32>();
                        assert!(
                            (y[co * ldy + p] - want).abs() < 1e-3,
                            "{cout}/{k}/{n} at {co},{p} ({})",
                            isa.name()
                        );
                    }
                    assert!(
                        y[co * ldy + n..co * ldy + ldy].iter().all(|v| v.is_nan()),
                        "wrote past n"
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod speed {
    use super::*;

    /// Not an assertion: prints the kernel's throughput (`cargo test --release ... -- --ignored --nocapture`).
    #[test]
    #[ignore]
    fn throughput() {
        for &(cout, k, n) in &[
            (64usize, 64usize, 2704usize),
            (32, 16, 10816),
            (256, 512, 169),
            (128, 64, 676),
        ] {
            let w: Vec<f32> = (0..cout * k).map(|i| (i % 7) as f32 * 0.01).collect();
            let x: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
            let pw = PackedWeights::new(&w, cout, k);
            let bias = vec![0.0; cout];
            let mut y = vec![0.0; cout * n];
            let mut junk = vec![1.0f32; 8 << 20];
            for (act, cold) in [(Act::None, false), (Act::Silu, false), (Act::Silu, true)] {
                let mut best = f64::MAX;
                for _ in 0..30 {
                    if cold {
                        // Evict x, y and the weights from the caches first.
                        junk.iter_mut().for_each(|v| *v += 1.0);
                        std::hint::black_box(&junk);
                    }
                    let t = std::time::Instant::now();
                    // SAFETY: `x` holds `k x n` and `y` `cout x n` values (both with stride `n`), distinct.
                    unsafe {
                        product(
                            Isa::detect(),
                            &pw,
                            &bias,
                            act,
                            x.as_ptr(),
                            n,
                            n,
                            y.as_mut_ptr(),
                            n,
                            None,
                            None,
                        )
                    };
                    best = best.min(t.elapsed().as_secs_f64());
                }
                eprintln!(
                    "{cout}x{k}x{n} {act:?}{}: {:.3} ms, {:.1} GMAC/s",
                    if cold { " (cold caches)" } else { "" },
                    best * 1e3,
                    (cout * k * n) as f64 / best / 1e9
                );
            }
        }
    }
}
