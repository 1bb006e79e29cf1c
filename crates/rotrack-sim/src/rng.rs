//! A small seeded PRNG (xoshiro256++ seeded through SplitMix64) and a stateless per-pixel hash.
//!
//! Written here rather than pulled from `rand` so that the byte stream can never change under a
//! dependency upgrade: the simulator promises the same bytes for the same seed.

/// One SplitMix64 step: a strong 64-bit mixer, also used to derive independent streams.
#[inline]
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A stateless hash of three words, for per-pixel noise that does not depend on evaluation order.
#[inline]
pub fn hash3(a: u64, b: u64, c: u64) -> u64 {
    splitmix64(splitmix64(splitmix64(a) ^ b) ^ c)
}

/// Uniform in `[0, 1)` from the top 53 bits of a hash.
#[inline]
pub fn unit_f64(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A xoshiro256++ generator.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator for `seed` and a named stream, so that each part of the world draws from its own
    /// sequence (adding people does not change the IMU noise, and so on).
    pub fn new(seed: u64, stream: &str) -> Self {
        let mut h = splitmix64(seed);
        for b in stream.bytes() {
            h = splitmix64(h ^ b as u64);
        }
        let mut s = [0u64; 4];
        for (i, v) in s.iter_mut().enumerate() {
            h = splitmix64(h.wrapping_add(i as u64));
            *v = h;
        }
        if s.iter().all(|&v| v == 0) {
            s[0] = 1;
        }
        Rng { s }
    }

    /// A generator for `seed`, a stream and an index (e.g. the frame).
    pub fn indexed(seed: u64, stream: &str, index: u64) -> Self {
        Rng::new(
            splitmix64(seed) ^ splitmix64(index.wrapping_add(0x5151)),
            stream,
        )
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)`.
    #[inline]
    pub fn unit(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }

    /// Uniform in `[lo, hi)`.
    #[inline]
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: i64, hi: i64) -> i64 {
        if hi <= lo {
            return lo;
        }
        lo + (self.next_u64() % (hi - lo + 1) as u64) as i64
    }

    /// A standard normal sample (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit(); // in (0, 1], so the log is finite
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// `true` with probability `p`.
    #[inline]
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// A Poisson sample with mean `lambda` (Knuth's method; fine for the small means used here).
    pub fn poisson(&mut self, lambda: f64) -> u32 {
        if lambda <= 0.0 {
            return 0;
        }
        let l = (-lambda).exp();
        let mut k = 0;
        let mut p = 1.0;
        loop {
            p *= self.unit();
            if p <= l || k > 1000 {
                return k;
            }
            k += 1;
        }
    }
}

/// A table of standard normal samples indexed by a hash: per-pixel Gaussian noise at the cost of a
/// lookup instead of a logarithm and a cosine.
#[derive(Debug, Clone)]
pub struct NormalTable {
    values: Vec<f32>,
}

impl NormalTable {
    const BITS: u32 = 16;

    /// Fills the table from a fixed stream (the same for every seed; the hash picks the entries).
    pub fn new() -> Self {
        let mut rng = Rng::new(0x00DD_BA11, "normal-table");
        let values = (0..1usize << Self::BITS)
            .map(|_| rng.normal() as f32)
            .collect();
        NormalTable { values }
    }

    /// The sample picked by hash `h`.
    #[inline]
    pub fn get(&self, h: u64) -> f32 {
        self.values[(h >> (64 - Self::BITS)) as usize]
    }
}

impl Default for NormalTable {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let mut a = Rng::new(7, "people");
        let mut b = Rng::new(7, "people");
        let mut c = Rng::new(7, "imu");
        let xa: Vec<u64> = (0..4).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..4).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..4).map(|_| c.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn normal_has_unit_variance() {
        let mut r = Rng::new(1, "n");
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
        let t = NormalTable::new();
        let m2: f64 = (0..20000u64)
            .map(|i| (t.get(hash3(1, 2, i)) as f64).powi(2))
            .sum::<f64>()
            / 20000.0;
        assert!((m2 - 1.0).abs() < 0.05, "{m2}");
    }
}
