//! The seeded generator of the tests and the text mutator of the parser fuzz tests.

/// A fixed-seed 64-bit linear congruential generator (Knuth's MMIX constants): no dependency,
/// the same stream on every platform. Not for anything but tests and synthetic bench data.
#[derive(Debug, Clone)]
pub struct Lcg(pub u64);

impl Lcg {
    /// Advances the state and returns it.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }

    /// A uniform number in `[0, 1)` from the top 53 bits.
    #[inline]
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A uniform number in `[lo, hi)`.
    #[inline]
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A number in `0..n` (`0` when `n` is 0) from the top 31 bits.
    #[inline]
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() >> 33) as usize) % n.max(1)
    }
}

/// The bytes [`mutate`] writes: digits, number and TOML punctuation, and letters of config keys.
pub const MUTATION_ALPHABET: &[u8] = b"0123456789.,-+e=[]{}\"'#\n _abckindstrue";

/// One mutation of `text`: a replaced byte (from [`MUTATION_ALPHABET`]), a deleted byte or a
/// truncation. An empty text stays empty. Invalid UTF-8 left by a cut is replaced lossily.
pub fn mutate(text: &str, rng: &mut Lcg) -> String {
    let mut b = text.as_bytes().to_vec();
    if b.is_empty() {
        return String::new();
    }
    match rng.below(3) {
        0 => {
            let i = rng.below(b.len());
            b[i] = MUTATION_ALPHABET[rng.below(MUTATION_ALPHABET.len())];
        }
        1 => {
            b.remove(rng.below(b.len()));
        }
        _ => b.truncate(rng.below(b.len())),
    }
    String::from_utf8_lossy(&b).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stream_is_fixed_and_in_range() {
        let mut r = Lcg(1);
        assert_eq!(r.next_u64(), 7_806_831_264_735_756_412);
        let mut a = Lcg(42);
        let mut b = Lcg(42);
        for _ in 0..1000 {
            let u = a.unit();
            assert!((0.0..1.0).contains(&u));
            assert_eq!(u, b.unit());
            assert!(a.below(7) < 7);
            b.below(7);
        }
        assert_eq!(Lcg(3).below(0), 0);
    }

    #[test]
    fn mutations_change_one_place() {
        let mut r = Lcg(9);
        let text = "kind = \"ecc\"\nmax_iter = 50\n";
        let mut changed = 0;
        for _ in 0..200 {
            let m = mutate(text, &mut r);
            assert!(m.len() <= text.len());
            changed += usize::from(m != text);
        }
        assert!(changed > 150, "{changed}");
        assert_eq!(mutate("", &mut r), "");
    }
}
