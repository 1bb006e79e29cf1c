//! Primitive costs at the working size of the motion compensators: 640x480 downscaled by 2, and the
//! synthetic 1280x720 frame of the benchmark harness downscaled by 2 (640x360).
//! Run: `cargo bench -p rotrack-imgproc --bench bench_imgproc`.

use rotrack_testkit::eval;

use std::sync::Arc;

use rotrack_core::{Frame, MotionInput};
use rotrack_imgproc::{filter, frame_gray, GrayImage};

fn main() {
    divan::main();
}

fn texture() -> GrayImage {
    GrayImage::from_fn(320, 240, |x, y| {
        let (x, y) = (x as f32, y as f32);
        128.0 + 60.0 * (0.21 * x).sin() * (0.17 * y).cos() + 40.0 * (0.05 * x + 0.09 * y).sin()
    })
}

/// The harness's synthetic HD frame as grayscale, downscaled by 2.
fn hd_gray() -> GrayImage {
    GrayImage::from_color_downscaled(&eval::hd_frame((0.0, 0.0)), 2).expect("a valid frame")
}

#[divan::bench]
fn gaussian_blur_5x5(b: divan::Bencher) {
    let img = texture();
    b.bench(|| filter::gaussian_blur(divan::black_box(&img), 5, 0.0));
}

#[divan::bench]
fn pyramid_4_levels(b: divan::Bencher) {
    let img = texture();
    b.bench(|| filter::pyramid(divan::black_box(&img), 4, 8));
}

#[divan::bench]
fn scharr_gradients(b: divan::Bencher) {
    let img = texture();
    b.bench(|| filter::scharr(divan::black_box(&img)));
}

#[divan::bench]
fn frame_gray_1280x720_downscale_2(b: divan::Bencher) {
    let frame = Frame {
        index: 1,
        width: 1280,
        height: 720,
        color: Some(Arc::new(eval::hd_frame((0.0, 0.0)))),
        ..Default::default()
    };
    let input = MotionInput {
        frame: &frame,
        detections: &[],
    };
    b.bench(|| frame_gray(divan::black_box(&input), 2, "bench"));
}

#[divan::bench]
fn gaussian_blur_7x7_640x360(b: divan::Bencher) {
    let img = hd_gray();
    b.bench(|| filter::gaussian_blur(divan::black_box(&img), 7, 2.0));
}

#[divan::bench]
fn pyramid_4_levels_640x360(b: divan::Bencher) {
    let img = hd_gray();
    b.bench(|| filter::pyramid(divan::black_box(&img), 4, 12));
}

#[divan::bench]
fn scharr_gradients_640x360(b: divan::Bencher) {
    let img = hd_gray();
    b.bench(|| filter::scharr(divan::black_box(&img)));
}

#[divan::bench]
fn sobel_gradients_640x360(b: divan::Bencher) {
    let img = hd_gray();
    b.bench(|| filter::sobel(divan::black_box(&img)));
}
