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

/// The characters of the dataset texts (CSV, YAML, numbers) that the mutations insert.
const TOKENS: &[&str] = &[
    "0", "1", "2", "5", "9", ",", ".", "-", ":", "[", "]", "#", " ", "\n", "\t", "\r", "e", "+",
    "x", "a", "\"", "'", "\u{ff}", "nan", "1e400", "-1",
];

/// `text` after one to four random edits with the dataset texts' characters.
pub(crate) fn mutate(rng: &mut Rng, text: &str) -> String {
    rotrack_testkit::mutate_tokens(text, rng, TOKENS)
}
