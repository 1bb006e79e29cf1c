//! Helpers the dataset readers' tests share.

use rotrack_core::Result;

pub(crate) use rotrack_testkit::Lcg as Rng;

pub(crate) use rotrack_testkit::unique_scratch as scratch;

pub(crate) fn err_of<T: std::fmt::Debug>(r: Result<T>) -> String {
    r.unwrap_err().to_string()
}

pub(crate) fn assert_has(e: &str, needles: &[&str]) {
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}

/// One random mutation: byte edits, a truncation, a deleted or duplicated line, or several.
pub(crate) fn mutate(rng: &mut Rng, text: &str) -> String {
    const BYTES: &[u8] = b"0123456789,.-:[]# \n\t\re+xa\"'\xff";
    let mut b = text.as_bytes().to_vec();
    for _ in 0..1 + rng.below(3) {
        match rng.below(6) {
            0 if !b.is_empty() => {
                let i = rng.below(b.len());
                b[i] = BYTES[rng.below(BYTES.len())];
            }
            1 => {
                let i = rng.below(b.len() + 1);
                b.insert(i, BYTES[rng.below(BYTES.len())]);
            }
            2 if !b.is_empty() => {
                let i = rng.below(b.len());
                b.remove(i);
            }
            3 => {
                let i = rng.below(b.len() + 1);
                b.truncate(i);
            }
            _ => {
                let s = String::from_utf8_lossy(&b).into_owned();
                let mut lines: Vec<&str> = s.split('\n').collect();
                let i = rng.below(lines.len());
                if rng.below(2) == 0 {
                    lines.remove(i);
                } else {
                    let l = lines[i];
                    lines.insert(i, l);
                }
                b = lines.join("\n").into_bytes();
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}
