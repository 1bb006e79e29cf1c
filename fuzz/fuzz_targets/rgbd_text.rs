//! The RGB-D folder's text files: `camera.toml`, `times.txt` and `imu.csv` (the first byte picks
//! which and the time unit).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rotrack_io::rgbd::{parse_imu, parse_times, CameraFile, TimeUnit};

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    let unit = match which / 3 % 3 {
        0 => TimeUnit::Auto,
        1 => TimeUnit::S,
        _ => TimeUnit::Ns,
    };
    match which % 3 {
        0 => {
            let _ = CameraFile::parse(text, Path::new("camera.toml"));
        }
        1 => {
            let _ = parse_times(text, Path::new("times.txt"), unit);
        }
        _ => {
            let _ = parse_imu(text, Path::new("imu.csv"), unit);
        }
    }
});
