//! A tileable multi-scale grey texture with a mip pyramid, so ECC, ORB and optical flow find
//! structure at every scale: blotches (value noise at several octaves), tile grout lines (corners
//! for ORB) and speckles.

use crate::rng::{hash3, unit_f64};

const SIZE: usize = 512;
const LEVELS: usize = 6;

/// The texture and its mip levels (each half the size of the one before).
#[derive(Debug, Clone)]
pub struct Texture {
    levels: Vec<Vec<f32>>,
}

fn lattice(seed: u64, cell: usize, x: usize, y: usize) -> f32 {
    let n = SIZE / cell;
    unit_f64(hash3(seed ^ cell as u64, (x % n) as u64, (y % n) as u64)) as f32
}

fn value_noise(seed: u64, cell: usize, x: usize, y: usize) -> f32 {
    let (gx, gy) = (x / cell, y / cell);
    let fx = (x % cell) as f32 / cell as f32;
    let fy = (y % cell) as f32 / cell as f32;
    // Smoothstep weights avoid visible lattice creases.
    let sx = fx * fx * (3.0 - 2.0 * fx);
    let sy = fy * fy * (3.0 - 2.0 * fy);
    let a = lattice(seed, cell, gx, gy);
    let b = lattice(seed, cell, gx + 1, gy);
    let c = lattice(seed, cell, gx, gy + 1);
    let d = lattice(seed, cell, gx + 1, gy + 1);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

impl Texture {
    /// Builds the texture for `seed`.
    pub fn new(seed: u64) -> Self {
        let mut base = vec![0f32; SIZE * SIZE];
        for y in 0..SIZE {
            for x in 0..SIZE {
                let mut v = 0.35 * value_noise(seed, 128, x, y)
                    + 0.3 * value_noise(seed, 32, x, y)
                    + 0.2 * value_noise(seed, 8, x, y)
                    + 0.15 * value_noise(seed, 2, x, y);
                // Grout lines every 64 texels.
                if x % 64 < 2 || y % 64 < 2 {
                    v *= 0.45;
                }
                let h = hash3(seed, 0x5eed, (y * SIZE + x) as u64);
                if unit_f64(h) < 0.004 {
                    v = if h & 1 == 0 { 0.1 } else { 0.95 };
                }
                base[y * SIZE + x] = v;
            }
        }
        let mut levels = vec![base];
        for l in 1..LEVELS {
            let prev = &levels[l - 1];
            let n = SIZE >> l;
            let pn = n * 2;
            let mut next = vec![0f32; n * n];
            for y in 0..n {
                for x in 0..n {
                    let i = 2 * y * pn + 2 * x;
                    next[y * n + x] =
                        0.25 * (prev[i] + prev[i + 1] + prev[i + pn] + prev[i + pn + 1]);
                }
            }
            levels.push(next);
        }
        Texture { levels }
    }

    /// The texture value at texel coordinates `(u, v)` (wrapping), for a pixel that covers
    /// `footprint` texels: nearest sampling in the mip level whose texels match the footprint.
    #[inline]
    pub fn sample(&self, u: f64, v: f64, footprint: f64) -> f32 {
        let level = if footprint <= 1.0 {
            0
        } else {
            (footprint.log2() as usize).min(LEVELS - 1)
        };
        let n = SIZE >> level;
        let s = 1.0 / (1u32 << level) as f64;
        let x = ((u * s).floor() as i64).rem_euclid(n as i64) as usize;
        let y = ((v * s).floor() as i64).rem_euclid(n as i64) as usize;
        self.levels[level][y * n + x]
    }
}
