//! Bounded fuzzing of the text parsers: mutated `camera.toml`, `times.txt`, `imu.csv` and image list
//! texts are parsed or refused, never a panic. A tiny deterministic generator, no dependency.

use std::path::Path;

use crate::camera::NamePattern;
use crate::camera::{CameraFile, TimeUnit};
use crate::layout::parse_list;
use crate::streams::{parse_imu, parse_times};
use rotrack_camera::undistort::Undistorter;

use rotrack_testkit::Lcg as Rng;

/// `base` after one to four random edits with the folder format's tokens.
fn mutate(base: &str, r: &mut Rng) -> String {
    rotrack_testkit::mutate_tokens(base, r, TOKENS)
}

/// Pieces that parsers care about: structure, numbers at the edges, units, placeholders.
const TOKENS: &[&str] = &[
    "[",
    "]",
    "=",
    "\"",
    "{",
    "}",
    "{:05}",
    "{:0",
    ",",
    ".",
    "-",
    "e",
    "e400",
    "0",
    "1",
    "9",
    "1e11",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "1700000000000000000",
    "18446744073709551616",
    "4294967296",
    "\n",
    " ",
    "\t",
    "#",
    "\u{feff}",
    "é",
    "/",
    "..",
    "ns",
    "s",
    "auto",
    "ms",
    "plumb_bob",
    "equidistant",
    "rational_polynomial",
    "double_sphere",
    "none",
    "[images]",
    "[times]",
    "[imu]",
    "[color]",
    "list",
    "pattern",
    "start",
    "time_unit",
    "distortion",
    "distortion_model",
    "t,gx,gy,gz",
    "t,gx,gy,gz,ax,ay,az",
];

const CAMERA: &str = "[color]\nfx = 615.0\nfy = 615.0\ncx = 320.0\ncy = 240.0\nwidth = 64\nheight = 48\ndistortion_model = \"plumb_bob\"\ndistortion = [-0.28, 0.07, 0.0002, 0.00002, 0.0]\n\n[depth]\nscale_m = 0.001\nmin_m = 0.2\nmax_m = 10.0\n\n[imu]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\ntime_offset_s = 0.0\nrate_hz = 200.0\ntime_unit = \"ns\"\n\n[times]\ntime_unit = \"auto\"\n\n[images]\npattern = \"rgb/frame_{:05}.png\"\ndepth_list = \"depth.txt\"\nstart = 0\n";

#[test]
fn mutated_camera_files_parse_or_fail_cleanly() {
    let p = Path::new("fuzz/camera.toml");
    assert!(CameraFile::parse(CAMERA, p).is_ok());
    let mut r = Rng(0x5eed_cafe);
    let mut ok = 0;
    for _ in 0..3000 {
        let text = mutate(CAMERA, &mut r);
        let Ok(cam) = CameraFile::parse(&text, p) else {
            continue;
        };
        ok += 1;
        // What parses writes back to the same value, and its pieces are usable.
        let back = toml::to_string(&cam).expect("a parsed camera serialises");
        match CameraFile::parse(&back, p) {
            Ok(again) => assert_eq!(again, cam, "{text}"),
            Err(e) => panic!("{e}: written back as\n{back}\nfrom\n{text}"),
        }
        let (w, h) = (cam.color.width.min(16), cam.color.height.min(16));
        let u = Undistorter::new(cam.intrinsics(), cam.color.distortion, w, h);
        let _ = u.color(&rotrack_core::ColorImage::zeros(w, h));
        for p in [&cam.images.pattern, &cam.images.depth_pattern]
            .into_iter()
            .flatten()
        {
            let pat = NamePattern::parse(p).expect("checked when parsed");
            let _ = pat.name(u64::from(cam.images.start.unwrap_or(1)) + u64::from(u32::MAX));
        }
    }
    // The mutations keep a fair share valid, so the checks after parsing run too.
    assert!(ok > 100, "only {ok} of 3000 parsed");
}

#[test]
fn mutated_streams_parse_or_fail_cleanly() {
    let times = "1,0\n2,0.0333\n3,0.0667\n4,0.1\n";
    let times_ns = "1 1700000000000000000\n2 1700000000033333333\n3 1700000000066666667\n";
    let imu = "t,gx,gy,gz,ax,ay,az\n-0.01,0.1,0.2,0.3,0,-9.81,0\n0,0.1,0.2,0.3,0,-9.81,0\n0.005,0.1,0.2,0.3,0,-9.81,0\n";
    let gyro = "t,gx,gy,gz\n1700000000000000000,0.1,0.2,0.3\n1700000000005000000,0.1,0.2,0.3\n";
    let list = "# frames\nrgb/a.png\nrgb/b.png\n\nrgb/c d.png\n";
    let (tp, ip, lp) = (
        Path::new("fuzz/times.txt"),
        Path::new("fuzz/imu.csv"),
        Path::new("fuzz/rgb.txt"),
    );
    let units = [TimeUnit::Auto, TimeUnit::S, TimeUnit::Ns];
    let mut r = Rng(0xfeed_beef);
    let mut ok = 0;
    for i in 0..2000 {
        let unit = units[i % 3];
        let parsed = match i % 5 {
            0 => parse_times(&mutate(times, &mut r), tp, unit).is_ok(),
            1 => parse_times(&mutate(times_ns, &mut r), tp, unit).is_ok(),
            2 => parse_imu(&mutate(imu, &mut r), ip, unit)
                .map(|s| {
                    assert!(s
                        .iter()
                        .all(|s| s.t.is_finite() && s.accel.iter().all(|a| a.is_finite())))
                })
                .is_ok(),
            3 => parse_imu(&mutate(gyro, &mut r), ip, unit).is_ok(),
            _ => parse_list(&mutate(list, &mut r), lp).is_ok(),
        };
        ok += usize::from(parsed);
    }
    assert!(ok > 200, "only {ok} of 2000 parsed");
}
