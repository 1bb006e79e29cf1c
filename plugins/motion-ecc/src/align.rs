//! Enhanced correlation coefficient (ECC) image alignment (Evangelidis and Psarakis, "Parametric
//! Image Alignment Using Enhanced Correlation Coefficient Maximization", TPAMI 2008), in its
//! inverse-compositional form: the Jacobian and Hessian come from the template's gradients and are
//! built once per pyramid level, so each Gauss-Newton step only warps the input image once.
//!
//! The warp `W` maps template coordinates to input coordinates, `input(W(x)) ≈ template(x)`.
//! Increments are parametrised about the template's centre (better conditioned than the origin);
//! the update is `W <- W ∘ ΔW⁻¹`.

use rotrack_core::Affine2;
use rotrack_imgproc::{filter, FeatureMask, GrayImage};
use serde::{Deserialize, Serialize};

/// The warp family ECC searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionModel {
    /// Translation only (2 parameters).
    Translation,
    /// Rotation and translation (3 parameters), OpenCV's `MOTION_EUCLIDEAN`.
    Euclidean,
    /// Full affine (6 parameters).
    Affine,
}

impl MotionModel {
    fn params(self) -> usize {
        match self {
            MotionModel::Translation => 2,
            MotionModel::Euclidean => 3,
            MotionModel::Affine => 6,
        }
    }

    /// The increment warp for parameters `p`, about the centre `(cx, cy)`.
    fn increment(self, p: &[f64], cx: f64, cy: f64) -> Affine2 {
        let (a, b, c, d, tx, ty) = match self {
            MotionModel::Translation => (1.0, 0.0, 0.0, 1.0, p[0], p[1]),
            MotionModel::Euclidean => {
                let (s, co) = p[0].sin_cos();
                (co, -s, s, co, p[1], p[2])
            }
            MotionModel::Affine => (1.0 + p[0], p[1], p[3], 1.0 + p[4], p[2], p[5]),
        };
        // x' = A (x - c) + c + t
        Affine2::new([
            a,
            b,
            cx + tx - (a * cx + b * cy),
            c,
            d,
            cy + ty - (c * cx + d * cy),
        ])
    }
}

/// Stopping rules of one alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EccParams {
    /// The warp family.
    pub model: MotionModel,
    /// Most Gauss-Newton steps per pyramid level.
    pub max_iters: usize,
    /// Stop a level once the parameter step is shorter than this.
    pub epsilon: f64,
}

/// Why an alignment failed.
#[derive(Debug, Clone, PartialEq)]
pub enum EccFailure {
    /// Too few usable template pixels.
    TooFewPixels(usize),
    /// The template is flat or its Jacobian is rank deficient.
    Degenerate,
    /// The correlation would be minimised (ECC's λ denominator not positive), or values blew up.
    Diverged {
        /// The pyramid level (0 = finest).
        level: usize,
        /// The step.
        iteration: usize,
    },
}

impl std::fmt::Display for EccFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EccFailure::TooFewPixels(n) => write!(f, "only {n} usable template pixels"),
            EccFailure::Degenerate => {
                write!(f, "template without enough texture (singular Hessian)")
            }
            EccFailure::Diverged { level, iteration } => {
                write!(f, "ECC diverged at pyramid level {level}, step {iteration}")
            }
        }
    }
}

/// The result of an alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EccResult {
    /// Template-to-input warp at the finest level.
    pub warp: Affine2,
    /// The correlation coefficient reached at the finest level (1 = perfect).
    pub correlation: f64,
    /// Gauss-Newton steps over all levels.
    pub iterations: usize,
}

/// The per-level template data of the inverse-compositional scheme.
struct Template {
    /// Pixel coordinates of the usable template pixels.
    xs: Vec<f32>,
    ys: Vec<f32>,
    /// Zero-mean template values.
    t: Vec<f32>,
    /// Zero-mean Jacobian columns, `p` of them, each one value per pixel.
    g: Vec<Vec<f32>>,
    /// Inverse Hessian `(Gᵀ G)⁻¹`, row-major `p x p`.
    hinv: Vec<f64>,
    /// `Gᵀ t`.
    gt: Vec<f64>,
    /// `‖t‖²`.
    tt: f64,
    cx: f64,
    cy: f64,
}

/// Inverts a small symmetric positive definite matrix by Gauss-Jordan; `None` when singular.
fn invert(m: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut a = m.to_vec();
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    let scale = (0..n)
        .map(|i| m[i * n + i].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    for col in 0..n {
        let piv =
            (col..n).max_by(|&r, &s| a[r * n + col].abs().total_cmp(&a[s * n + col].abs()))?;
        if a[piv * n + col].abs() < 1e-12 * scale {
            return None;
        }
        for k in 0..n {
            a.swap(col * n + k, piv * n + k);
            inv.swap(col * n + k, piv * n + k);
        }
        let d = a[col * n + col];
        for k in 0..n {
            a[col * n + k] /= d;
            inv[col * n + k] /= d;
        }
        for r in 0..n {
            if r != col {
                let f = a[r * n + col];
                if f != 0.0 {
                    for k in 0..n {
                        a[r * n + k] -= f * a[col * n + k];
                        inv[r * n + k] -= f * inv[col * n + k];
                    }
                }
            }
        }
    }
    Some(inv)
}

impl Template {
    fn new(
        img: &GrayImage,
        mask: Option<&FeatureMask>,
        margin: usize,
        model: MotionModel,
    ) -> Result<Self, EccFailure> {
        let (w, h) = (img.width, img.height);
        let (gx, gy) = filter::sobel(img);
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let p = model.params();
        let (mut xs, mut ys, mut t) = (Vec::new(), Vec::new(), Vec::new());
        let mut g: Vec<Vec<f32>> = vec![Vec::new(); p];
        for y in margin..h.saturating_sub(margin) {
            for x in margin..w.saturating_sub(margin) {
                if mask.is_some_and(|m| !m.allows(x, y)) {
                    continue;
                }
                let (dx, dy) = (gx.get(x, y), gy.get(x, y));
                let (rx, ry) = ((x as f64 - cx) as f32, (y as f64 - cy) as f32);
                xs.push(x as f32);
                ys.push(y as f32);
                t.push(img.get(x, y));
                match model {
                    MotionModel::Translation => {
                        g[0].push(dx);
                        g[1].push(dy);
                    }
                    MotionModel::Euclidean => {
                        g[0].push(-ry * dx + rx * dy);
                        g[1].push(dx);
                        g[2].push(dy);
                    }
                    MotionModel::Affine => {
                        g[0].push(rx * dx);
                        g[1].push(ry * dx);
                        g[2].push(dx);
                        g[3].push(rx * dy);
                        g[4].push(ry * dy);
                        g[5].push(dy);
                    }
                }
            }
        }
        let n = t.len();
        if n < 16 * p {
            return Err(EccFailure::TooFewPixels(n));
        }
        let zero_mean = |v: &mut Vec<f32>| {
            let m = (v.iter().map(|&a| a as f64).sum::<f64>() / n as f64) as f32;
            v.iter_mut().for_each(|a| *a -= m);
        };
        zero_mean(&mut t);
        g.iter_mut().for_each(zero_mean);
        let mut hess = vec![0.0f64; p * p];
        for i in 0..p {
            for j in i..p {
                let s: f64 = g[i]
                    .iter()
                    .zip(&g[j])
                    .map(|(&a, &b)| a as f64 * b as f64)
                    .sum();
                hess[i * p + j] = s;
                hess[j * p + i] = s;
            }
        }
        let hinv = invert(&hess, p).ok_or(EccFailure::Degenerate)?;
        let gt: Vec<f64> = g
            .iter()
            .map(|col| col.iter().zip(&t).map(|(&a, &b)| a as f64 * b as f64).sum())
            .collect();
        let tt: f64 = t.iter().map(|&a| a as f64 * a as f64).sum();
        if tt <= 0.0 {
            return Err(EccFailure::Degenerate);
        }
        Ok(Template {
            xs,
            ys,
            t,
            g,
            hinv,
            gt,
            tt,
            cx,
            cy,
        })
    }
}

fn quad(hinv: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let p = a.len();
    let mut s = 0.0;
    for i in 0..p {
        for j in 0..p {
            s += a[i] * hinv[i * p + j] * b[j];
        }
    }
    s
}

/// Aligns `input` to `template` (pyramids, finest first, same number of levels), starting from
/// `init` (a finest-level warp). `masks[l]` limits the template pixels used at level `l`; `margin`
/// pixels at each level's border are left out, so warped samples rarely leave the input.
pub fn align(
    template: &[GrayImage],
    input: &[GrayImage],
    masks: &[Option<FeatureMask>],
    margin_frac: f64,
    init: Affine2,
    params: &EccParams,
) -> Result<EccResult, EccFailure> {
    let levels = template.len().min(input.len());
    let p = params.model.params();
    let down = 0.5f64.powi(levels as i32 - 1);
    // Express the initial warp at the coarsest level (pyrDown keeps pixel 2i of level l at i of l+1).
    let mut warp = Affine2 {
        m: [
            [init.m[0][0], init.m[0][1], init.m[0][2] * down],
            [init.m[1][0], init.m[1][1], init.m[1][2] * down],
        ],
    };
    let mut iterations = 0;
    let mut correlation = 0.0;
    let mut ji = vec![0.0f64; p];
    for level in (0..levels).rev() {
        let (tpl, img) = (&template[level], &input[level]);
        let margin = ((margin_frac * tpl.width.min(tpl.height) as f64).round() as usize).max(1);
        let tm = Template::new(
            tpl,
            masks.get(level).and_then(|m| m.as_ref()),
            margin,
            params.model,
        )?;
        let n = tm.t.len() as f64;
        let lambda_n = tm.tt - quad(&tm.hinv, &tm.gt, &tm.gt);
        for it in 0..params.max_iters {
            iterations += 1;
            let m = warp.m;
            let (a, b, tx, c, d, ty) = (
                m[0][0] as f32,
                m[0][1] as f32,
                m[0][2] as f32,
                m[1][0] as f32,
                m[1][1] as f32,
                m[1][2] as f32,
            );
            let (mut s_i, mut s_ii, mut s_ti) = (0.0f64, 0.0f64, 0.0f64);
            ji.iter_mut().for_each(|v| *v = 0.0);
            // Chunked partial sums in f32, gathered in f64: fast, and accurate over 10^5 pixels.
            const CHUNK: usize = 256;
            let count = tm.t.len();
            let mut start = 0;
            while start < count {
                let end = (start + CHUNK).min(count);
                let (mut ci, mut cii, mut cti) = (0.0f32, 0.0f32, 0.0f32);
                let mut cj = [0.0f32; 6];
                for k in start..end {
                    let (x, y) = (tm.xs[k], tm.ys[k]);
                    let v = img.sample(a * x + b * y + tx, c * x + d * y + ty);
                    ci += v;
                    cii += v * v;
                    cti += tm.t[k] * v;
                    for (j, col) in tm.g.iter().enumerate() {
                        cj[j] += col[k] * v;
                    }
                }
                s_i += ci as f64;
                s_ii += cii as f64;
                s_ti += cti as f64;
                for j in 0..p {
                    ji[j] += cj[j] as f64;
                }
                start = end;
            }
            // Zero-mean image statistics (the columns of G and t are already zero-mean).
            let ii = s_ii - s_i * s_i / n;
            let ti = s_ti;
            correlation = ti / (ii.max(1e-300).sqrt() * tm.tt.sqrt());
            let lambda_d = ti - quad(&tm.hinv, &ji, &tm.gt);
            if lambda_d.is_nan() || lambda_d <= 0.0 || !ii.is_finite() {
                return Err(EccFailure::Diverged {
                    level,
                    iteration: it,
                });
            }
            let lambda = lambda_n / lambda_d;
            // Δp = H⁻¹ (λ Gᵀ i - Gᵀ t)
            let rhs: Vec<f64> = (0..p).map(|j| lambda * ji[j] - tm.gt[j]).collect();
            let dp: Vec<f64> = (0..p)
                .map(|i| (0..p).map(|j| tm.hinv[i * p + j] * rhs[j]).sum())
                .collect();
            let inc = params.model.increment(&dp, tm.cx, tm.cy);
            let Some(inv) = inc.inverse() else {
                return Err(EccFailure::Diverged {
                    level,
                    iteration: it,
                });
            };
            warp = warp.compose(&inv);
            if !warp.is_finite() {
                return Err(EccFailure::Diverged {
                    level,
                    iteration: it,
                });
            }
            let step = dp.iter().map(|v| v * v).sum::<f64>().sqrt();
            if step < params.epsilon {
                break;
            }
        }
        if level > 0 {
            warp.m[0][2] *= 2.0;
            warp.m[1][2] *= 2.0;
        }
    }
    Ok(EccResult {
        warp,
        correlation,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(w: Affine2) -> GrayImage {
        // The image content at x is the reference texture at w⁻¹(x).
        let inv = w.inverse().unwrap();
        GrayImage::from_fn(160, 120, |x, y| {
            let (u, v) = inv.apply(x as f64, y as f64);
            let (u, v) = (u as f32, v as f32);
            128.0 + 50.0 * (0.21 * u).sin() * (0.17 * v).cos() + 30.0 * (0.07 * u + 0.11 * v).sin()
        })
    }

    #[test]
    fn recovers_euclidean_affine_and_translation_warps() {
        let truth = {
            let (s, c) = 0.01f64.sin_cos();
            Affine2::new([c, -s, 3.2, s, c, -1.7])
        };
        let t = filter::pyramid(&texture(Affine2::IDENTITY), 3, 8);
        let i = filter::pyramid(&texture(truth), 3, 8);
        for model in [MotionModel::Euclidean, MotionModel::Affine] {
            let params = EccParams {
                model,
                max_iters: 100,
                epsilon: 1e-5,
            };
            let r = align(&t, &i, &[], 0.05, Affine2::IDENTITY, &params).unwrap();
            assert!(
                r.warp.mean_corner_distance(&truth, 160.0, 120.0) < 0.02,
                "{model:?}: {:?}",
                r.warp
            );
            assert!(r.correlation > 0.99);
        }
        let shift = Affine2::translation(2.6, 1.3);
        let i = filter::pyramid(&texture(shift), 3, 8);
        let params = EccParams {
            model: MotionModel::Translation,
            max_iters: 100,
            epsilon: 1e-5,
        };
        let r = align(&t, &i, &[], 0.05, Affine2::IDENTITY, &params).unwrap();
        assert!(
            r.warp.mean_corner_distance(&shift, 160.0, 120.0) < 0.02,
            "{:?}",
            r.warp
        );
        let flat = vec![GrayImage::zeros(160, 120)];
        assert_eq!(
            align(&flat, &flat, &[], 0.05, Affine2::IDENTITY, &params).err(),
            Some(EccFailure::Degenerate)
        );
    }

    #[test]
    fn small_matrix_inverse() {
        let m = [4.0, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0, 2.0];
        let inv = invert(&m, 3).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| m[i * 3 + k] * inv[k * 3 + j]).sum();
                assert!((s - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        assert!(invert(&[1.0, 2.0, 2.0, 4.0], 2).is_none());
    }
}
