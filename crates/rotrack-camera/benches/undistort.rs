//! Undistortion of one 640x480 frame (colour bilinear, depth nearest) with a RealSense-like
//! plumb_bob lens, and building the map once per camera.
//! Run: `cargo bench -p rotrack-io --bench undistort`.

use rotrack_camera::{Distortion, Undistorter};
use rotrack_core::{ColorImage, DepthImage, Intrinsics};

fn main() {
    divan::main();
}

const W: u32 = 640;
const H: u32 = 480;

fn camera() -> (Intrinsics, Distortion) {
    (
        Intrinsics {
            fx: 615.0,
            fy: 615.0,
            cx: 319.5,
            cy: 239.5,
        },
        Distortion::PlumbBob {
            k1: -0.28,
            k2: 0.07,
            p1: 0.0002,
            p2: 0.00002,
            k3: 0.0,
        },
    )
}

fn color() -> ColorImage {
    let data = (0..W * H * 3)
        .map(|i| ((i / 3 % W) ^ (i / 3 / W)).wrapping_mul(7) as u8)
        .collect();
    ColorImage::new(W, H, data).expect("sized")
}

fn depth() -> DepthImage {
    DepthImage {
        width: W,
        height: H,
        data: (0..W * H).map(|i| 500 + (i % 4000) as u16).collect(),
        scale_m: 0.001,
    }
}

#[divan::bench]
fn build_map_640x480(b: divan::Bencher) {
    let (k, d) = camera();
    b.bench(|| Undistorter::new(divan::black_box(k), d, W, H));
}

#[divan::bench]
fn color_640x480(b: divan::Bencher) {
    let (k, d) = camera();
    let u = Undistorter::new(k, d, W, H);
    let img = color();
    b.bench(|| u.color(divan::black_box(&img)));
}

#[divan::bench]
fn depth_640x480(b: divan::Bencher) {
    let (k, d) = camera();
    let u = Undistorter::new(k, d, W, H);
    let img = depth();
    b.bench(|| u.depth(divan::black_box(&img)));
}
