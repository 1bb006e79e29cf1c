//! Undistortion of whole images: a per-pixel remap from a distorted camera to the pinhole camera with
//! the same intrinsics and size, built once per camera and applied to every frame.
//!
//! For each pixel `(u, v)` of the undistorted (output) image the map holds where that pixel's ray lands
//! in the distorted (input) image: `x = (u - cx) / fx`, `y = (v - cy) / fy`, `(xd, yd) =
//! distort(x, y)`, source `(fx·xd + cx, fy·yd + cy)`. Integer pixel coordinates are pixel centres.
//! Colour is sampled bilinearly (8-bit channels, Q14 fixed-point weights); depth by the nearest
//! pixel, so a depth edge is never blended into a value that no pixel measured. A source outside the
//! input image gives black (colour) or 0 = no depth.

use rotrack_core::{ColorImage, DepthImage, Intrinsics};

use crate::distortion::Distortion;

/// Fixed-point scale of the bilinear weights (they sum to this).
const ONE: u32 = 1 << 14;

/// A precomputed undistortion remap for one camera; see the [module docs](self).
#[derive(Debug, Clone)]
pub struct Undistorter {
    width: u32,
    height: u32,
    identity: bool,
    /// Per output pixel: index of the top-left source pixel of the bilinear cell, or -1 (black).
    cell: Vec<i32>,
    /// Per output pixel: bilinear weights of the cell's pixels (top-left, top-right, bottom-left,
    /// bottom-right), summing to [`ONE`].
    weights: Vec<[u16; 4]>,
    /// Per output pixel: index of the nearest source pixel, or -1 (no depth).
    nearest: Vec<i32>,
    /// Offset from a cell's left to its right pixel (1, or 0 in a one-pixel-wide image).
    step_x: usize,
    /// Offset from a cell's top to its bottom pixel (the width, or 0 in a one-pixel-high image).
    step_y: usize,
}

impl Undistorter {
    /// Builds the map of a camera with intrinsics `k`, lens distortion `d` and image size
    /// `width x height`. Output images have the same size and intrinsics, without distortion.
    ///
    /// With [`Distortion::None`] the undistorter is the identity ([`Self::is_identity`]) and returns
    /// copies of its input. A non-positive or non-finite focal length (which `camera.toml` refuses)
    /// also gives the identity rather than a map of garbage.
    pub fn new(k: Intrinsics, d: Distortion, width: u32, height: u32) -> Self {
        let (w, h) = (width as usize, height as usize);
        let n = w * h;
        let sane =
            [k.fx, k.fy, k.cx, k.cy].iter().all(|v| v.is_finite()) && k.fx > 0.0 && k.fy > 0.0;
        // An index must fit an i32; larger images (beyond any camera) are left undistorted.
        let fits = n > 0 && n < i32::MAX as usize;
        let identity = d.is_none() || !sane || !fits;
        let mut cell = Vec::with_capacity(if fits { n } else { 0 });
        let mut weights = Vec::with_capacity(if fits { n } else { 0 });
        let mut nearest = Vec::with_capacity(if fits { n } else { 0 });
        let d = if sane { d } else { Distortion::None };
        if fits {
            let (wm, hm) = ((w - 1) as f64, (h - 1) as f64);
            for v in 0..h {
                let y = (v as f64 - k.cy) / k.fy;
                for u in 0..w {
                    let x = (u as f64 - k.cx) / k.fx;
                    let (xd, yd) = d.distort(x, y);
                    let (su, sv) = (k.fx * xd + k.cx, k.fy * yd + k.cy);
                    // Nearest neighbour: the pixel whose centre is closest.
                    let (nu, nv) = (su.round(), sv.round());
                    nearest.push(if (0.0..=wm).contains(&nu) && (0.0..=hm).contains(&nv) {
                        (nv as usize * w + nu as usize) as i32
                    } else {
                        -1
                    });
                    // Bilinear: inside the hull of the pixel centres only.
                    if !((0.0..=wm).contains(&su) && (0.0..=hm).contains(&sv)) {
                        cell.push(-1);
                        weights.push([0; 4]);
                        continue;
                    }
                    // The cell's left column, kept one short of the last so its right one exists.
                    let x0 = if w > 1 {
                        (su.floor() as usize).min(w - 2)
                    } else {
                        0
                    };
                    let y0 = if h > 1 {
                        (sv.floor() as usize).min(h - 2)
                    } else {
                        0
                    };
                    let fx = if w > 1 { su - x0 as f64 } else { 0.0 };
                    let fy = if h > 1 { sv - y0 as f64 } else { 0.0 };
                    cell.push((y0 * w + x0) as i32);
                    weights.push(q14_weights(fx, fy));
                }
            }
        }
        Undistorter {
            width,
            height,
            identity,
            cell,
            weights,
            nearest,
            step_x: usize::from(w > 1),
            step_y: if h > 1 { w } else { 0 },
        }
    }

    /// Whether the map changes nothing (no distortion): [`Self::color`] and [`Self::depth`] then
    /// return exact copies.
    pub fn is_identity(&self) -> bool {
        self.identity
    }

    /// The image size the map was built for.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The undistorted colour image: bilinear samples of `img`, black where the source lies outside
    /// it. An image of another size than [`Self::size`] is returned unchanged (a copy): callers check
    /// sizes first, as the RGB-D folder reader does.
    pub fn color(&self, img: &ColorImage) -> ColorImage {
        if self.identity
            || (img.width, img.height) != (self.width, self.height)
            || img.data.len() != self.cell.len() * 3
        {
            return img.clone();
        }
        let src = &img.data;
        let mut out = vec![0u8; src.len()];
        let pixels = out.chunks_exact_mut(3).zip(&self.cell).zip(&self.weights);
        if self.step_x == 1 && self.step_y > 0 {
            // The usual case: each cell is two 6-byte runs, one per row, read as fixed-size arrays
            // (one bounds check each).
            let row = self.step_y * 3;
            for ((o, &c), w) in pixels {
                if c < 0 {
                    continue;
                }
                let a = c as usize * 3;
                let (Some(top), Some(bot)) = (src.get(a..a + 6), src.get(a + row..a + row + 6))
                else {
                    continue;
                };
                let (top, bot): (&[u8; 6], &[u8; 6]) = match (top.try_into(), bot.try_into()) {
                    (Ok(t), Ok(b)) => (t, b),
                    _ => continue,
                };
                let [w0, w1, w2, w3] = w.map(u32::from);
                let ch = |k: usize| {
                    let v = w0 * u32::from(top[k])
                        + w1 * u32::from(top[k + 3])
                        + w2 * u32::from(bot[k])
                        + w3 * u32::from(bot[k + 3]);
                    ((v + ONE / 2) >> 14) as u8
                };
                o.copy_from_slice(&[ch(0), ch(1), ch(2)]);
            }
        } else {
            // A one-pixel-wide or -high image: the cell's neighbours may coincide.
            let (sx, sy) = (self.step_x * 3, self.step_y * 3);
            for ((o, &c), w) in pixels {
                if c < 0 {
                    continue;
                }
                let a = c as usize * 3;
                blend(o, w, |k| {
                    [
                        src[a + k],
                        src[a + sx + k],
                        src[a + sy + k],
                        src[a + sy + sx + k],
                    ]
                });
            }
        }
        ColorImage {
            width: img.width,
            height: img.height,
            data: out,
        }
    }

    /// The undistorted depth image: each pixel takes the nearest source pixel's raw value (never a
    /// blend), 0 = no depth where the source lies outside. An image of another size than
    /// [`Self::size`] is returned unchanged (a copy).
    pub fn depth(&self, img: &DepthImage) -> DepthImage {
        if self.identity
            || (img.width, img.height) != (self.width, self.height)
            || img.data.len() != self.nearest.len()
        {
            return img.clone();
        }
        let src = &img.data;
        let data = self
            .nearest
            .iter()
            .map(|&i| if i < 0 { 0 } else { src[i as usize] })
            .collect();
        DepthImage {
            width: img.width,
            height: img.height,
            data,
            scale_m: img.scale_m,
        }
    }
}

/// Writes the three channels of one output pixel: `px(k)` gives channel `k` of the cell's four
/// pixels, weighted by `w` (Q14) and rounded.
#[inline(always)]
fn blend(out: &mut [u8], w: &[u16; 4], px: impl Fn(usize) -> [u8; 4]) {
    let [w0, w1, w2, w3] = w.map(u32::from);
    for (k, o) in out.iter_mut().enumerate().take(3) {
        let [p0, p1, p2, p3] = px(k).map(u32::from);
        let v = w0 * p0 + w1 * p1 + w2 * p2 + w3 * p3;
        *o = ((v + ONE / 2) >> 14) as u8;
    }
}

/// Bilinear weights for fractions `fx, fy` in [0, 1], in Q14, summing exactly to [`ONE`].
fn q14_weights(fx: f64, fy: f64) -> [u16; 4] {
    let (fx, fy) = (fx.clamp(0.0, 1.0), fy.clamp(0.0, 1.0));
    let one = ONE as f64;
    let q = |v: f64| (v * one).round() as u32;
    let w1 = q(fx * (1.0 - fy));
    let w2 = q((1.0 - fx) * fy);
    let w3 = q(fx * fy);
    let w0 = ONE.saturating_sub(w1 + w2 + w3);
    // Rounding can overshoot by one unit; take it from the largest of the others.
    let excess = (w0 + w1 + w2 + w3).saturating_sub(ONE);
    let mut w = [w0, w1, w2, w3];
    if excess > 0 {
        if let Some(m) = w.iter_mut().max_by_key(|v| **v) {
            *m -= excess;
        }
    }
    w.map(|v| v as u16)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k() -> Intrinsics {
        Intrinsics {
            fx: 150.0,
            fy: 150.0,
            cx: 79.5,
            cy: 59.5,
        }
    }

    fn plumb_bob() -> Distortion {
        Distortion::PlumbBob {
            k1: -0.25,
            k2: 0.08,
            p1: 0.001,
            p2: -0.0005,
            k3: 0.0,
        }
    }

    /// The test kit's deterministic generator as a closure.
    fn rng(seed: u64) -> impl FnMut() -> u64 {
        let mut l = rotrack_testkit::Lcg(seed);
        move || l.next_u64()
    }

    /// A checkerboard of 16-pixel squares with soft (about 7-pixel) edges, sampled at `(u, v)`.
    fn board(u: f64, v: f64) -> u8 {
        let s = |t: f64| (1.5 * (std::f64::consts::PI * t / 16.0).sin()).clamp(-1.0, 1.0);
        (127.5 + 127.0 * s(u) * s(v)).round() as u8
    }

    #[test]
    fn none_is_the_exact_identity() {
        let (w, h) = (160u32, 120u32);
        let mut r = rng(7);
        let img = ColorImage::new(w, h, (0..w * h * 3).map(|_| r() as u8).collect()).unwrap();
        let depth = DepthImage {
            width: w,
            height: h,
            data: (0..w * h).map(|_| r() as u16).collect(),
            scale_m: 0.001,
        };
        let u = Undistorter::new(k(), Distortion::None, w, h);
        assert!(u.is_identity());
        assert_eq!(u.color(&img), img);
        assert_eq!(u.depth(&depth), depth);
        // The map itself is exact for no distortion, too (it is only bypassed for speed).
        let mapped = Undistorter {
            identity: false,
            ..u.clone()
        };
        assert_eq!(mapped.color(&img), img);
        assert_eq!(mapped.depth(&depth), depth);
        assert!(!Undistorter::new(k(), plumb_bob(), w, h).is_identity());
    }

    #[test]
    fn undistorts_a_distorted_checkerboard() {
        // Render what the distorted camera sees: each distorted pixel looks along the ray that
        // `undistort` finds, and that ray's pinhole pixel holds the board.
        let (w, h) = (160u32, 120u32);
        let (k, d) = (k(), plumb_bob());
        let mut seen = Vec::with_capacity((w * h * 3) as usize);
        for v in 0..h {
            for u in 0..w {
                let (xd, yd) = ((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy);
                let (x, y) = d.undistort(xd, yd).expect("converges in the field of view");
                let g = board(k.fx * x + k.cx, k.fy * y + k.cy);
                seen.extend([g, g, g]);
            }
        }
        let seen = ColorImage::new(w, h, seen).unwrap();
        let und = Undistorter::new(k, d, w, h);
        let out = und.color(&seen);
        // Where the source lies inside the input, the result matches the board within 1 grey level
        // on average, 99% of pixels within 6 and all within 12 (of 255): the misses are bilinear
        // interpolation across the board's soft edges and their kinks, and the rounding of the
        // rendered input.
        let (mut worst, mut sum, mut n, mut black) = (0i32, 0i64, 0i64, 0);
        let mut errors = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let i = (v * w + u) as usize;
                if und.cell[i] < 0 {
                    black += 1;
                    assert_eq!(out.pixel(u, v), [0; 3]);
                    continue;
                }
                let e = (i32::from(out.data[i * 3]) - i32::from(board(u as f64, v as f64))).abs();
                worst = worst.max(e);
                errors.push(e);
                sum += i64::from(e);
                n += 1;
            }
        }
        let mean = sum as f64 / n as f64;
        errors.sort_unstable();
        let p99 = errors[errors.len() * 99 / 100];
        assert!(
            worst <= 12 && p99 <= 6 && mean < 1.0,
            "worst {worst}, p99 {p99}, mean {mean}"
        );
        // Barrel distortion pulls every pinhole ray inwards, so each one has a source pixel; with
        // pincushion distortion the pinhole image's corners fall outside and turn black.
        assert_eq!(black, 0);
        let pincushion = Distortion::PlumbBob {
            k1: 0.3,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        };
        let corners = Undistorter::new(k, pincushion, w, h).color(&seen);
        assert_eq!(corners.pixel(0, 0), [0; 3]);
        assert_eq!(corners.pixel(w - 1, h - 1), [0; 3]);
        assert_ne!(corners.pixel(w / 2, h / 2), [0; 3]);
        // Without undistortion the board is far off (the test would catch a no-op).
        let raw: i64 = (0..h)
            .flat_map(|v| (0..w).map(move |u| (u, v)))
            .map(|(u, v)| {
                let i = ((v * w + u) * 3) as usize;
                i64::from((i32::from(seen.data[i]) - i32::from(board(u as f64, v as f64))).abs())
            })
            .sum();
        let raw_mean = raw as f64 / (w * h) as f64;
        assert!(raw_mean > 5.0 * mean, "raw {raw_mean}, undistorted {mean}");
    }

    #[test]
    fn depth_takes_only_measured_values() {
        let (w, h) = (64u32, 48u32);
        let k = Intrinsics {
            fx: 60.0,
            fy: 60.0,
            cx: 31.5,
            cy: 23.5,
        };
        let mut r = rng(11);
        // Blocks of a few depths with hard edges, and holes (0).
        let levels = [0u16, 800, 1500, 4000, 65535];
        let data: Vec<u16> = (0..w * h)
            .map(|i| {
                let (u, v) = (i % w, i / w);
                if r().is_multiple_of(17) {
                    0
                } else {
                    levels[((u / 7 + v / 5) % 5) as usize]
                }
            })
            .collect();
        let depth = DepthImage {
            width: w,
            height: h,
            data,
            scale_m: 0.001,
        };
        for d in [
            plumb_bob(),
            Distortion::Equidistant {
                k1: -0.05,
                k2: 0.02,
                k3: 0.0,
                k4: 0.0,
            },
        ] {
            let out = Undistorter::new(k, d, w, h).depth(&depth);
            assert_eq!(out.scale_m, depth.scale_m);
            assert_ne!(out.data, depth.data, "{d:?} should move pixels");
            for (i, z) in out.data.iter().enumerate() {
                assert!(levels.contains(z), "{d:?}: pixel {i} = {z} is invented");
            }
        }
    }

    #[test]
    fn odd_sizes_do_not_panic() {
        for (w, h) in [(1, 1), (1, 5), (5, 1), (2, 2)] {
            let k = Intrinsics {
                fx: 2.0,
                fy: 2.0,
                cx: (w as f64 - 1.0) / 2.0,
                cy: (h as f64 - 1.0) / 2.0,
            };
            let u = Undistorter::new(k, plumb_bob(), w, h);
            let img = ColorImage::new(w, h, vec![200; (w * h * 3) as usize]).unwrap();
            assert_eq!(u.color(&img).data.len(), img.data.len());
            // A wrong size is returned unchanged.
            let other = ColorImage::zeros(w + 1, h);
            assert_eq!(u.color(&other), other);
        }
        let bad = Intrinsics {
            fx: f64::NAN,
            ..k()
        };
        assert!(Undistorter::new(bad, plumb_bob(), 4, 4).is_identity());
        assert!(Undistorter::new(k(), plumb_bob(), 0, 4).is_identity());
    }
}
