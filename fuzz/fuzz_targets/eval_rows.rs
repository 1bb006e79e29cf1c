//! Ground-truth and results rows as `rotrack eval` reads them.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rotrack_eval::input::{parse_rows, FileKind};

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    let kind = if which % 2 == 0 {
        FileKind::GroundTruth
    } else {
        FileKind::Results
    };
    let _ = parse_rows(text, Path::new("gt.txt"), kind, Some(1000));
});
