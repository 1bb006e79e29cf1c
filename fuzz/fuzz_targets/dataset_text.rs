//! EuRoC/ASL and TUM RGB-D text: `data.csv`, IMU rows, `sensor.yaml` and the TUM lists.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rotrack_io::{euroc, tum};

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    let p = Path::new("fuzz.txt");
    match which % 5 {
        0 => drop(euroc::parse_cam_csv(text, p)),
        1 => drop(euroc::parse_imu_row(text, p, 1)),
        2 => drop(euroc::parse_camera_yaml(text, p)),
        3 => drop(euroc::parse_t_bs_yaml(text, p)),
        _ => drop(tum::parse_tum_list(text, p)),
    }
});
