//! Least-squares and RANSAC fits of 2-D warps to point correspondences.
//!
//! The partial affine (4 degrees of freedom: rotation, uniform scale, translation) is what BoT-SORT
//! fits with OpenCV's `estimateAffinePartial2D`; the full affine (6 degrees of freedom) is offered
//! for completeness. RANSAC draws minimal samples from a [`SplitMix64`] with a fixed seed, so a run
//! is deterministic, then refits by least squares on the inliers until the inlier set is stable.

use crate::rng::SplitMix64;
use rotrack_core::Affine2;

/// Which warp family to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WarpModel {
    /// `[a -b tx; b a ty]`: rotation, uniform scale and translation (2-point samples).
    PartialAffine,
    /// Any `[a b tx; c d ty]` (3-point samples).
    Affine,
}

use WarpModel as Model;

/// RANSAC settings; the defaults are OpenCV's for `estimateAffinePartial2D`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacConfig {
    /// Largest reprojection error of an inlier, in pixels.
    pub threshold: f64,
    /// Most hypotheses drawn.
    pub max_iters: usize,
    /// Stop once the best hypothesis has this probability of being outlier-free.
    pub confidence: f64,
    /// Most least-squares refits on the inliers.
    pub refine_iters: usize,
    /// Seed of the sampler.
    pub seed: u64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        RansacConfig {
            threshold: 3.0,
            max_iters: 2000,
            confidence: 0.99,
            refine_iters: 10,
            seed: 0x5EED,
        }
    }
}

/// The outcome of a RANSAC fit.
#[derive(Debug, Clone, PartialEq)]
pub struct RansacFit {
    /// The refined warp taking `src` points to `dst` points.
    pub warp: Affine2,
    /// Which correspondences are inliers of `warp`.
    pub inliers: Vec<bool>,
    /// How many are.
    pub num_inliers: usize,
}

/// Least-squares partial affine `[a -b tx; b a ty]` over the correspondences `src[i] -> dst[i]`
/// for `i` in `idx`; `None` when fewer than 2 distinct points are given.
pub fn fit_partial_affine(src: &[[f32; 2]], dst: &[[f32; 2]], idx: &[usize]) -> Option<Affine2> {
    if idx.len() < 2 {
        return None;
    }
    let n = idx.len() as f64;
    let (mut msx, mut msy, mut mdx, mut mdy) = (0.0, 0.0, 0.0, 0.0);
    for &i in idx {
        msx += src[i][0] as f64;
        msy += src[i][1] as f64;
        mdx += dst[i][0] as f64;
        mdy += dst[i][1] as f64;
    }
    let (msx, msy, mdx, mdy) = (msx / n, msy / n, mdx / n, mdy / n);
    // Centred closed form: a = Σ(s·d) / Σ|s|², b = Σ(s × d) / Σ|s|².
    let (mut ss, mut sa, mut sb) = (0.0, 0.0, 0.0);
    for &i in idx {
        let (sx, sy) = (src[i][0] as f64 - msx, src[i][1] as f64 - msy);
        let (dx, dy) = (dst[i][0] as f64 - mdx, dst[i][1] as f64 - mdy);
        ss += sx * sx + sy * sy;
        sa += sx * dx + sy * dy;
        sb += sx * dy - sy * dx;
    }
    if ss < 1e-9 {
        return None;
    }
    let (a, b) = (sa / ss, sb / ss);
    let tx = mdx - (a * msx - b * msy);
    let ty = mdy - (b * msx + a * msy);
    Some(Affine2::new([a, -b, tx, b, a, ty]))
}

/// Least-squares full affine over the correspondences `i` in `idx`; `None` when fewer than 3
/// points or they are collinear.
pub fn fit_affine(src: &[[f32; 2]], dst: &[[f32; 2]], idx: &[usize]) -> Option<Affine2> {
    if idx.len() < 3 {
        return None;
    }
    let n = idx.len() as f64;
    let (mut msx, mut msy, mut mdx, mut mdy) = (0.0, 0.0, 0.0, 0.0);
    for &i in idx {
        msx += src[i][0] as f64;
        msy += src[i][1] as f64;
        mdx += dst[i][0] as f64;
        mdy += dst[i][1] as f64;
    }
    let (msx, msy, mdx, mdy) = (msx / n, msy / n, mdx / n, mdy / n);
    // Centred normal equations: [Sxx Sxy; Sxy Syy] [a b]^T = [Sxu Syu]^T, same for the second row.
    let (mut sxx, mut sxy, mut syy, mut sxu, mut syu, mut sxv, mut syv) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for &i in idx {
        let (x, y) = (src[i][0] as f64 - msx, src[i][1] as f64 - msy);
        let (u, v) = (dst[i][0] as f64 - mdx, dst[i][1] as f64 - mdy);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        sxu += x * u;
        syu += y * u;
        sxv += x * v;
        syv += y * v;
    }
    let det = sxx * syy - sxy * sxy;
    if det.abs() < 1e-9 * (sxx * syy).max(1e-12) {
        return None;
    }
    let a = (syy * sxu - sxy * syu) / det;
    let b = (sxx * syu - sxy * sxu) / det;
    let c = (syy * sxv - sxy * syv) / det;
    let d = (sxx * syv - sxy * sxv) / det;
    Some(Affine2::new([
        a,
        b,
        mdx - (a * msx + b * msy),
        c,
        d,
        mdy - (c * msx + d * msy),
    ]))
}

fn fit(model: Model, src: &[[f32; 2]], dst: &[[f32; 2]], idx: &[usize]) -> Option<Affine2> {
    match model {
        Model::PartialAffine => fit_partial_affine(src, dst, idx),
        Model::Affine => fit_affine(src, dst, idx),
    }
}

/// Marks inliers of `warp` (squared error below `thr2`) and returns their count.
fn mark_inliers(
    warp: &Affine2,
    src: &[[f32; 2]],
    dst: &[[f32; 2]],
    thr2: f64,
    out: &mut [bool],
) -> usize {
    let mut n = 0;
    for ((s, d), o) in src.iter().zip(dst).zip(out.iter_mut()) {
        let (u, v) = warp.apply(s[0] as f64, s[1] as f64);
        let e = (u - d[0] as f64).powi(2) + (v - d[1] as f64).powi(2);
        *o = e < thr2;
        n += *o as usize;
    }
    n
}

/// Counts inliers without storing them (the inner loop of the hypothesis search).
fn count_inliers(warp: &Affine2, src: &[[f32; 2]], dst: &[[f32; 2]], thr2: f64) -> usize {
    let m = &warp.m;
    let (a, b, tx, c, d, ty) = (m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2]);
    src.iter()
        .zip(dst)
        .filter(|(s, t)| {
            let (x, y) = (s[0] as f64, s[1] as f64);
            let eu = a * x + b * y + tx - t[0] as f64;
            let ev = c * x + d * y + ty - t[1] as f64;
            eu * eu + ev * ev < thr2
        })
        .count()
}

/// RANSAC fit of `model` to `src[i] -> dst[i]`, then least-squares refits on the inliers.
/// `None` when there are too few correspondences or no hypothesis is valid.
pub fn ransac(
    src: &[[f32; 2]],
    dst: &[[f32; 2]],
    model: Model,
    cfg: &RansacConfig,
) -> Option<RansacFit> {
    let n = src.len().min(dst.len());
    let (src, dst) = (&src[..n], &dst[..n]);
    let m = match model {
        Model::PartialAffine => 2,
        Model::Affine => 3,
    };
    if n < m {
        return None;
    }
    let thr2 = cfg.threshold * cfg.threshold;
    let mut rng = SplitMix64::new(cfg.seed);
    let mut best: Option<(Affine2, usize)> = None;
    let mut iters_needed = cfg.max_iters;
    let mut sample = [0usize; 3];
    let mut it = 0;
    while it < iters_needed.min(cfg.max_iters) {
        it += 1;
        for k in 0..m {
            // Distinct indices by redrawing duplicates.
            loop {
                let i = rng.below(n);
                if !sample[..k].contains(&i) {
                    sample[k] = i;
                    break;
                }
            }
        }
        let Some(h) = fit(model, src, dst, &sample[..m]) else {
            continue;
        };
        if !h.is_finite() {
            continue;
        }
        let count = count_inliers(&h, src, dst, thr2);
        if best.is_none_or(|(_, c)| count > c) {
            best = Some((h, count));
            let w = count as f64 / n as f64;
            let p_good = w.powi(m as i32);
            iters_needed = if p_good >= 1.0 - 1e-12 {
                it
            } else if p_good <= 0.0 {
                cfg.max_iters
            } else {
                let k = (1.0 - cfg.confidence).ln() / (1.0 - p_good).ln();
                k.ceil().max(1.0) as usize
            };
        }
    }
    let (mut warp, _) = best?;
    let mut inliers = vec![false; n];
    let mut count = mark_inliers(&warp, src, dst, thr2, &mut inliers);
    let mut idx: Vec<usize> = Vec::with_capacity(n);
    for _ in 0..cfg.refine_iters {
        idx.clear();
        idx.extend((0..n).filter(|&i| inliers[i]));
        let Some(refit) = fit(model, src, dst, &idx) else {
            break;
        };
        let mut next = vec![false; n];
        let next_count = mark_inliers(&refit, src, dst, thr2, &mut next);
        if next_count < m {
            break;
        }
        warp = refit;
        let stable = next == inliers;
        inliers = next;
        count = next_count;
        if stable {
            break;
        }
    }
    (count >= m).then_some(RansacFit {
        warp,
        inliers,
        num_inliers: count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<[f32; 2]> {
        (0..100)
            .map(|i| [(i % 10) as f32 * 30.0 + 5.0, (i / 10) as f32 * 20.0 + 3.0])
            .collect()
    }

    #[test]
    fn least_squares_recovers_exact_warps() {
        let src = grid();
        let idx: Vec<usize> = (0..src.len()).collect();
        let true_partial = Affine2::new([0.99, -0.05, 4.0, 0.05, 0.99, -2.0]);
        let dst: Vec<[f32; 2]> = src
            .iter()
            .map(|p| {
                let (u, v) = true_partial.apply(p[0] as f64, p[1] as f64);
                [u as f32, v as f32]
            })
            .collect();
        let h = fit_partial_affine(&src, &dst, &idx).unwrap();
        assert!(h.corner_distance(&true_partial, 300.0, 200.0) < 1e-3);
        let true_affine = Affine2::new([1.02, 0.03, -1.0, -0.01, 0.97, 2.0]);
        let dst: Vec<[f32; 2]> = src
            .iter()
            .map(|p| {
                let (u, v) = true_affine.apply(p[0] as f64, p[1] as f64);
                [u as f32, v as f32]
            })
            .collect();
        let h = fit_affine(&src, &dst, &idx).unwrap();
        assert!(h.corner_distance(&true_affine, 300.0, 200.0) < 1e-3);
        assert!(fit_partial_affine(&src, &dst, &[3]).is_none());
        assert!(
            fit_affine(&src, &dst, &[0, 1, 2]).is_none(),
            "collinear points"
        );
    }

    #[test]
    fn ransac_ignores_outliers_and_is_deterministic() {
        let src = grid();
        let truth = Affine2::new([1.001, -0.002, 6.0, 0.002, 1.001, -3.0]);
        let mut rng = SplitMix64::new(3);
        let dst: Vec<[f32; 2]> = src
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (u, v) = truth.apply(p[0] as f64, p[1] as f64);
                if i % 3 == 0 {
                    // A third of the matches are gross outliers.
                    [
                        (u + 20.0 + 50.0 * rng.unit()) as f32,
                        (v - 30.0 * rng.unit()) as f32,
                    ]
                } else {
                    [
                        (u + 0.1 * rng.normal()) as f32,
                        (v + 0.1 * rng.normal()) as f32,
                    ]
                }
            })
            .collect();
        let cfg = RansacConfig::default();
        let fit1 = ransac(&src, &dst, WarpModel::PartialAffine, &cfg).unwrap();
        let fit2 = ransac(&src, &dst, WarpModel::PartialAffine, &cfg).unwrap();
        assert_eq!(fit1, fit2);
        assert!(
            fit1.warp.mean_corner_distance(&truth, 300.0, 200.0) < 0.1,
            "{:?}",
            fit1.warp
        );
        assert_eq!(fit1.num_inliers, 66);
        assert!(fit1
            .inliers
            .iter()
            .enumerate()
            .all(|(i, &b)| b == (i % 3 != 0)));
        let fit3 = ransac(&src, &dst, WarpModel::Affine, &cfg).unwrap();
        assert!(fit3.warp.mean_corner_distance(&truth, 300.0, 200.0) < 0.1);
        assert!(ransac(&src[..1], &dst[..1], WarpModel::PartialAffine, &cfg).is_none());
    }
}
