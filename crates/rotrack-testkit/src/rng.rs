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

/// One to four random edits of `base`: delete a span, insert one of `tokens`, replace a span with
/// one, or duplicate or drop a line (the text mutator of the file-format fuzz tests; `tokens` are the
/// format's own words and punctuation, single characters included). Edits work on characters, so the text stays UTF-8.
pub fn mutate_tokens(base: &str, r: &mut Lcg, tokens: &[&str]) -> String {
    let mut s: Vec<char> = base.chars().collect();
    for _ in 0..1 + r.below(4) {
        let at = r.below(s.len() + 1);
        let tok: Vec<char> = tokens[r.below(tokens.len())].chars().collect();
        match r.below(5) {
            0 if !s.is_empty() => {
                let end = (at + 1 + r.below(6)).min(s.len());
                s.drain(at.min(end)..end);
            }
            1 => {
                s.splice(at..at, tok);
            }
            2 => {
                let end = (at + 1 + r.below(4)).min(s.len());
                s.splice(at.min(end)..end, tok);
            }
            _ => {
                let text: String = s.iter().collect();
                let mut lines: Vec<&str> = text.lines().collect();
                if lines.is_empty() {
                    continue;
                }
                let i = r.below(lines.len());
                if r.below(2) == 0 {
                    let l = lines[i];
                    lines.insert(r.below(lines.len() + 1), l);
                } else {
                    lines.remove(i);
                }
                s = lines.join("\n").chars().collect();
            }
        }
    }
    s.into_iter().collect()
}

/// One mutation of the binary `v` (a copy of a seed), `other` a seed to splice from: a bit flip,
/// a byte set, a 4- or 8-byte little-endian length field set to an edge value (0, small, one past
/// the size, the bytes left, the type's maximum), a cut, random bytes inserted, a range deleted, a range
/// of `other` spliced in, or a range duplicated (the recording and message fuzz tests).
pub fn mutate_bytes(v: &mut Vec<u8>, other: &[u8], rng: &mut Lcg) {
    let n = v.len().max(1);
    let at = rng.below(n);
    match rng.below(9) {
        0 => {
            if at < v.len() {
                v[at] ^= 1 << rng.below(8);
            }
        }
        1 => {
            if at < v.len() {
                v[at] = rng.next_u64() as u8;
            }
        }
        2 | 3 => {
            // A length field: 4 bytes (bags) or 8 (MCAP), set to an edge value.
            let size = v.len() as u64;
            let wide = rng.below(2) == 0;
            let value = match rng.below(6) {
                0 => 0,
                1 => rng.below(16) as u64,
                2 => size + 1,
                3 => size.saturating_sub(at as u64),
                4 if wide => u64::MAX,
                4 => u64::from(u32::MAX),
                _ => rng.next_u64() >> rng.below(64),
            };
            if wide && at + 8 <= v.len() {
                v[at..at + 8].copy_from_slice(&value.to_le_bytes());
            } else if at + 4 <= v.len() {
                v[at..at + 4].copy_from_slice(&(value as u32).to_le_bytes());
            }
        }
        4 => v.truncate(at),
        5 => {
            let k = 1 + rng.below(16);
            let bytes: Vec<u8> = (0..k).map(|_| rng.next_u64() as u8).collect();
            v.splice(at..at, bytes);
        }
        6 => {
            let end = (at + 1 + rng.below(64)).min(v.len());
            if at < end {
                v.drain(at..end);
            }
        }
        7 => {
            // A range of another seed (or this one) over this one.
            let from = rng.below(other.len().max(1));
            let k = (1 + rng.below(128)).min(other.len() - from.min(other.len()));
            let end = (at + k).min(v.len());
            if at < end {
                v.splice(at..end, other[from..from + k].iter().copied());
            }
        }
        _ => {
            // Duplicate a range in place.
            let end = (at + 1 + rng.below(256)).min(v.len());
            if at < end {
                let copy = v[at..end].to_vec();
                v.splice(end..end, copy);
            }
        }
    }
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
