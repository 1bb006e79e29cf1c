//! Shi-Tomasi "good features to track": corners where the smaller eigenvalue of the gradient
//! structure tensor is large (Shi and Tomasi 1994), picked as OpenCV's `goodFeaturesToTrack` does.

use rotrack_imgproc::{filter, FeatureMask, GrayImage};

/// Settings of the corner detector (BoT-SORT's `feature_params`).
#[derive(Debug, Clone, Copy)]
pub struct CornerParams {
    /// Most corners kept, strongest first.
    pub max_corners: usize,
    /// Corners weaker than this fraction of the strongest are dropped.
    pub quality_level: f64,
    /// Smallest distance between kept corners, pixels.
    pub min_distance: f64,
    /// Side of the box over which the structure tensor is summed.
    pub block_size: usize,
}

/// The smaller eigenvalue of the structure tensor summed over `block x block` boxes.
pub fn min_eigenvalues(img: &GrayImage, block: usize) -> GrayImage {
    let (gx, gy) = filter::sobel(img);
    let n = img.width * img.height;
    let mut xx = vec![0.0f32; n];
    let mut xy = vec![0.0f32; n];
    let mut yy = vec![0.0f32; n];
    for i in 0..n {
        let (a, b) = (gx.data[i], gy.data[i]);
        xx[i] = a * a;
        xy[i] = a * b;
        yy[i] = b * b;
    }
    let boxk = vec![1.0f32; block.max(1) | 1];
    let wrap = |d: Vec<f32>| GrayImage {
        width: img.width,
        height: img.height,
        data: d,
    };
    let sxx = filter::separable(&wrap(xx), &boxk, &boxk);
    let sxy = filter::separable(&wrap(xy), &boxk, &boxk);
    let syy = filter::separable(&wrap(yy), &boxk, &boxk);
    let data = (0..n)
        .map(|i| {
            let (a, b, c) = (sxx.data[i] * 0.5, sxy.data[i], syy.data[i] * 0.5);
            (a + c) - ((a - c) * (a - c) + b * b).sqrt()
        })
        .collect();
    wrap(data)
}

/// The corners of `img` (pixel coordinates), strongest first.
pub fn good_features(
    img: &GrayImage,
    params: &CornerParams,
    mask: Option<&FeatureMask>,
) -> Vec<[f32; 2]> {
    let (w, h) = (img.width, img.height);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    let eig = min_eigenvalues(img, params.block_size);
    let allowed = |x: usize, y: usize| mask.is_none_or(|m| m.allows(x, y));
    let max = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| allowed(x, y))
        .map(|(x, y)| eig.get(x, y))
        .fold(0.0f32, f32::max);
    if max <= 0.0 {
        return Vec::new();
    }
    let thresh = (params.quality_level * max as f64) as f32;
    // Local maxima of a 3x3 neighbourhood above the threshold (OpenCV skips the outer pixel ring).
    let mut cands: Vec<(f32, u32)> = Vec::new();
    for y in 1..h - 1 {
        let (up, mid, dn) = (eig.row(y - 1), eig.row(y), eig.row(y + 1));
        for x in 1..w - 1 {
            let v = mid[x];
            if v <= thresh || !allowed(x, y) {
                continue;
            }
            let m = up[x - 1]
                .max(up[x])
                .max(up[x + 1])
                .max(mid[x - 1])
                .max(mid[x + 1]);
            let m = m.max(dn[x - 1]).max(dn[x]).max(dn[x + 1]);
            if v >= m {
                cands.push((v, (y * w + x) as u32));
            }
        }
    }
    // Strongest first; ties by raster order so the result is deterministic.
    cands.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let to_xy = |i: u32| [(i as usize % w) as f32, (i as usize / w) as f32];
    if params.min_distance <= 1.0 {
        // Distinct pixels are at least 1 apart, so only the count limits the result.
        return cands
            .iter()
            .take(params.max_corners)
            .map(|c| to_xy(c.1))
            .collect();
    }
    let md = params.min_distance as f32;
    let cell = md.ceil() as usize;
    let (gw, gh) = (w.div_ceil(cell), h.div_ceil(cell));
    let mut grid: Vec<Vec<[f32; 2]>> = vec![Vec::new(); gw * gh];
    let mut out = Vec::new();
    for &(_, i) in &cands {
        if out.len() >= params.max_corners {
            break;
        }
        let p = to_xy(i);
        let (cx, cy) = (p[0] as usize / cell, p[1] as usize / cell);
        let near = (cy.saturating_sub(1)..(cy + 2).min(gh)).any(|gy| {
            (cx.saturating_sub(1)..(cx + 2).min(gw)).any(|gx| {
                grid[gy * gw + gx]
                    .iter()
                    .any(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < md * md)
            })
        });
        if !near {
            grid[cy * gw + cx].push(p);
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_corners_of_a_square() {
        let img = GrayImage::from_fn(40, 40, |x, y| {
            if (10..30).contains(&x) && (10..30).contains(&y) {
                200.0
            } else {
                0.0
            }
        });
        let params = CornerParams {
            max_corners: 4,
            quality_level: 0.1,
            min_distance: 5.0,
            block_size: 3,
        };
        let pts = good_features(&img, &params, None);
        assert_eq!(pts.len(), 4, "{pts:?}");
        for p in &pts {
            let near_corner = [[10.0, 10.0], [29.0, 10.0], [10.0, 29.0], [29.0, 29.0]]
                .iter()
                .any(|c: &[f32; 2]| (c[0] - p[0]).abs() <= 1.5 && (c[1] - p[1]).abs() <= 1.5);
            assert!(near_corner, "{p:?}");
        }
        let mut mask = FeatureMask::all(40, 40);
        mask.clear_box(0.0, 0.0, 20.0, 40.0);
        assert!(good_features(&img, &params, Some(&mask))
            .iter()
            .all(|p| p[0] >= 20.0));
        let flat = GrayImage::zeros(40, 40);
        assert!(good_features(&flat, &params, None).is_empty());
    }
}
