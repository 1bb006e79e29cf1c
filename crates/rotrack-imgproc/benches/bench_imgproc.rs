//! Primitive costs at the working size of the motion compensators (640x480 downscaled by 2).

use rotrack_imgproc::{filter, GrayImage};

fn main() {
    divan::main();
}

fn texture() -> GrayImage {
    GrayImage::from_fn(320, 240, |x, y| {
        let (x, y) = (x as f32, y as f32);
        128.0 + 60.0 * (0.21 * x).sin() * (0.17 * y).cos() + 40.0 * (0.05 * x + 0.09 * y).sin()
    })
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
