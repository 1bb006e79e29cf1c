//! Window geometry of convolutions and pooling, and the kernels that only need it: im2col and
//! max pooling.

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
    pub(super) fn valid(off: isize, s: usize, w: usize, o: usize) -> (usize, usize) {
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
    pub(super) fn row(&self, oy: usize, ky: usize) -> Option<usize> {
        let iy = (oy * self.sh + ky * self.dh) as isize - self.pt as isize;
        (iy >= 0 && (iy as usize) < self.ih).then_some(iy as usize)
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
