//! MOTChallenge text: `seqinfo.ini` and `det.txt` (the first byte picks which).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    if which % 2 == 0 {
        let _ = rotrack_io::mot::SeqInfo::parse(text, Path::new("seqinfo.ini"));
    } else {
        let _ = rotrack_io::mot::parse_detections(text, Path::new("det.txt"), Some(1000));
    }
});
