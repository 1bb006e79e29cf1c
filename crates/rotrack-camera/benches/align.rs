//! Depth-to-colour alignment of one RealSense-like frame: 640x480 depth (fx ≈ 383) into 640x480
//! colour (fx ≈ 616), 15 mm baseline along x and a rotation of about 0.1°; a sloped floor-to-wall
//! scene with a near object and 5 % holes.
//!
//! Run: `cargo bench -p rotrack-io --bench align`.

use std::sync::LazyLock;

use rotrack_camera::align::{CameraModel, DepthAligner, Pose};
use rotrack_camera::Distortion;
use rotrack_core::{DepthImage, Intrinsics};

fn main() {
    let out = SETUP.0.align(&SETUP.1).expect("aligns");
    let filled = out.data.iter().filter(|&&z| z != 0).count();
    eprintln!(
        "aligned {}x{} -> {}x{}, {:.1} % of colour pixels filled",
        SETUP.1.width,
        SETUP.1.height,
        out.width,
        out.height,
        100.0 * filled as f64 / out.data.len() as f64
    );
    divan::main();
}

fn camera(fx: f64, fy: f64, cx: f64, cy: f64, distortion: Distortion) -> CameraModel {
    CameraModel {
        intrinsics: Intrinsics { fx, fy, cx, cy },
        distortion,
        width: 640,
        height: 480,
    }
}

fn pose() -> Pose {
    // About 0.1° about a skew axis (small-angle rotation, re-orthonormalised exactly by Rodrigues).
    let (axis, angle) = ([0.3f64, 0.9, 0.2], 0.1f64.to_radians());
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let [x, y, z] = [axis[0] / n, axis[1] / n, axis[2] / n];
    let (s, c) = angle.sin_cos();
    let k = 1.0 - c;
    Pose {
        rotation: [
            [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
            [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
            [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
        ],
        translation: [0.015, 0.00005, 0.0003],
    }
}

fn depth_frame() -> DepthImage {
    let mut rng = rotrack_testkit::Lcg(0x1234_5678);
    let data = (0..480u32)
        .flat_map(|v| (0..640u32).map(move |u| (u, v)))
        .map(|(u, v)| {
            if (rng.next_u64() >> 33).is_multiple_of(20) {
                return 0;
            }
            let (du, dv) = (u as f64 - 400.0, v as f64 - 220.0);
            if du * du + dv * dv < 90.0 * 90.0 {
                // A near object.
                return 800 + ((du + dv) * 0.5) as u16;
            }
            // A wall at 3 m that the floor slopes up to.
            (3000.0 - 4.0 * v as f64) as u16
        })
        .collect();
    DepthImage {
        width: 640,
        height: 480,
        data,
        scale_m: 0.001,
    }
}

static SETUP: LazyLock<(DepthAligner, DepthImage)> = LazyLock::new(|| {
    let depth = camera(383.4, 383.4, 319.6, 239.4, Distortion::None);
    let color = camera(615.9, 616.1, 326.3, 240.1, Distortion::None);
    (
        DepthAligner::new(depth, color, pose()).expect("valid set-up"),
        depth_frame(),
    )
});

static SETUP_DISTORTED: LazyLock<DepthAligner> = LazyLock::new(|| {
    let depth = camera(383.4, 383.4, 319.6, 239.4, Distortion::None);
    let color = camera(
        615.9,
        616.1,
        326.3,
        240.1,
        Distortion::PlumbBob {
            k1: 0.12,
            k2: -0.25,
            p1: 0.0004,
            p2: -0.0002,
            k3: 0.1,
        },
    );
    DepthAligner::new(depth, color, pose()).expect("valid set-up")
});

/// One frame, allocating the output.
#[divan::bench]
fn align(bencher: divan::Bencher) {
    let (aligner, frame) = &*SETUP;
    bencher.bench(|| aligner.align(divan::black_box(frame)).expect("aligns"));
}

/// One frame into a reused output buffer.
#[divan::bench]
fn align_into(bencher: divan::Bencher) {
    let (aligner, frame) = &*SETUP;
    let mut out = aligner.align(frame).expect("aligns");
    bencher.bench_local(|| {
        aligner
            .align_into(divan::black_box(frame), &mut out)
            .expect("aligns");
    });
}

/// One frame into a reused buffer, with a plumb_bob colour lens.
#[divan::bench]
fn align_into_distorted_colour(bencher: divan::Bencher) {
    let (_, frame) = &*SETUP;
    let aligner = &*SETUP_DISTORTED;
    let mut out = aligner.align(frame).expect("aligns");
    bencher.bench_local(|| {
        aligner
            .align_into(divan::black_box(frame), &mut out)
            .expect("aligns");
    });
}

/// Building the aligner (the per-pixel ray tables), once per camera pair.
#[divan::bench]
fn new_aligner() -> DepthAligner {
    let depth = camera(383.4, 383.4, 319.6, 239.4, Distortion::None);
    let color = camera(615.9, 616.1, 326.3, 240.1, Distortion::None);
    DepthAligner::new(divan::black_box(depth), color, pose()).expect("valid set-up")
}
