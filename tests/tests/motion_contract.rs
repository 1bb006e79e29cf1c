//! The motion compensator contract, run over every registered `motion` kind:
//! - identical frames give the identity within 1e-3 px;
//! - a pure translation of (5, -3) px of a textured image is recovered within 0.1 px;
//! - results are the same run to run, and the same with the portable kernels forced
//!   (`rotrack_imgproc::simd`, `ROTRACK_IMGPROC_PORTABLE=1`) as with the wide ones the CPU picks;
//! - a frame without the colour image is an error (not a panic) for kinds that read images.
//!
//! Errors are measured with `Affine2::mean_corner_distance` on the 640x480 frame. Kinds that cannot
//! be built from an empty config (e.g. `replay`, which needs a warp file) are skipped with the
//! reason printed; kinds that do not read images (`none`, `imu`) skip the image checks (printed too),
//! and are only checked for identity on the first frame and determinism when image-only frames suffice.

use std::sync::Arc;

use anyhow::Result;
use rotrack::core::registry::{kinds, BuildContext};
use rotrack::core::{Affine2, ColorImage, Frame, MotionCompensator, MotionInput, Warp};

const W: usize = 640;
const H: usize = 480;

/// A deterministic textured canvas (two octaves of bilinear value noise on a 7 px and a 23 px
/// lattice) larger than the frame, so that shifted crops have real content at every border.
fn canvas(cw: usize, ch: usize) -> Vec<f32> {
    let lattice = |step: usize, seed: u64| {
        let (gw, gh) = (cw / step + 2, ch / step + 2);
        let mut s = rotrack_testkit::Lcg(seed);
        let vals: Vec<f32> = (0..gw * gh)
            .map(|_| (s.next_u64() >> 40) as f32 / (1u64 << 24) as f32)
            .collect();
        move |x: usize, y: usize| {
            let (gx, gy) = (x / step, y / step);
            let (fx, fy) = (
                (x % step) as f32 / step as f32,
                (y % step) as f32 / step as f32,
            );
            let v = |i: usize, j: usize| vals[j * gw + i];
            let top = v(gx, gy) * (1.0 - fx) + v(gx + 1, gy) * fx;
            let bot = v(gx, gy + 1) * (1.0 - fx) + v(gx + 1, gy + 1) * fx;
            top * (1.0 - fy) + bot * fy
        }
    };
    let fine = lattice(7, 11);
    let coarse = lattice(23, 5);
    let mut out = Vec::with_capacity(cw * ch);
    for y in 0..ch {
        for x in 0..cw {
            out.push(20.0 + 150.0 * fine(x, y) + 80.0 * coarse(x, y));
        }
    }
    out
}

/// The frame whose pixel `(x, y)` is canvas pixel `(x + ox, y + oy)`, as RGB.
fn crop(canvas: &[f32], cw: usize, ox: usize, oy: usize) -> ColorImage {
    let mut data = Vec::with_capacity(W * H * 3);
    for y in 0..H {
        for x in 0..W {
            let v = canvas[(y + oy) * cw + x + ox].round().clamp(0.0, 255.0) as u8;
            data.extend_from_slice(&[v, v, v]);
        }
    }
    ColorImage {
        width: W as u32,
        height: H as u32,
        data,
    }
}

fn frame(index: u32, img: &ColorImage) -> Frame {
    Frame {
        index,
        timestamp: (index - 1) as f64 / 30.0,
        width: W as u32,
        height: H as u32,
        color: Some(Arc::new(img.clone())),
        ..Default::default()
    }
}

fn affine(w: Warp) -> Affine2 {
    match w {
        Warp::Affine(a) => a,
        Warp::Homography(_) => w.local_affine(W as f64 / 2.0, H as f64 / 2.0),
    }
}

/// Runs a fresh compensator of `kind` over `images` and returns the warps.
fn run(kind: &str, images: &[&ColorImage]) -> Result<Vec<Affine2>> {
    let table: toml::Table = format!("kind = \"{kind}\"").parse()?;
    let mut comp =
        BuildContext::new("<contract>").build::<dyn MotionCompensator>(&table, "motion")?;
    let mut out = Vec::new();
    for (k, img) in images.iter().enumerate() {
        let f = frame(k as u32 + 1, img);
        out.push(affine(comp.estimate(&MotionInput {
            frame: &f,
            detections: &[],
        })?));
    }
    Ok(out)
}

#[test]
fn every_motion_compensator_honours_the_contract() -> Result<()> {
    rotrack::link();
    let registered = kinds("motion");
    assert!(registered.contains(&"none"), "registered: {registered:?}");
    for k in ["ecc", "orb", "sof", "gyroflow"] {
        assert!(
            registered.contains(&k),
            "`{k}` is not registered (is it linked through the facade?): {registered:?}"
        );
    }
    let cw = W + 20;
    let c = canvas(cw, H + 20);
    let a = crop(&c, cw, 10, 10);
    // Content moved by (+5, -3): new(x, y) = old(x - 5, y + 3).
    let b = crop(&c, cw, 5, 13);
    let shift = Affine2::translation(5.0, -3.0);
    let mut checked = 0;
    for kind in registered {
        let table: toml::Table = format!("kind = \"{kind}\"").parse()?;
        let comp = match BuildContext::new("<contract>")
            .build::<dyn MotionCompensator>(&table, "motion")
        {
            Ok(c) => c,
            Err(e) => {
                rotrack::core::skip!(
                    "motion `{kind}` cannot be built without extra config or files: {e}"
                );
                continue;
            }
        };
        if !comp.needs_color() {
            // Such kinds (`none`, `imu`) estimate from other inputs; check what applies.
            match run(kind, &[&a, &a]) {
                Ok(warps) => {
                    assert_eq!(warps[0], Affine2::IDENTITY, "{kind}: the first frame must give the identity");
                    assert_eq!(warps, run(kind, &[&a, &a])?, "{kind}: not deterministic");
                    rotrack::core::skip!("motion `{kind}` does not read images; image-motion checks do not apply");
                }
                Err(e) => rotrack::core::skip!("motion `{kind}` needs inputs that image-only frames do not carry (e.g. IMU data): {e}"
                ),
            }
            continue;
        }
        let first = run(kind, &[&a])?;
        assert_eq!(
            first[0],
            Affine2::IDENTITY,
            "{kind}: the first frame must give the identity"
        );
        let same = run(kind, &[&a, &a])?;
        let e_same = same[1].mean_corner_distance(&Affine2::IDENTITY, W as f64, H as f64);
        eprintln!(
            "{kind}: identical frames -> {:.2e} px from the identity",
            e_same
        );
        assert!(
            e_same <= 1e-3,
            "{kind}: identical frames give {:?} ({e_same} px)",
            same[1]
        );

        let moved = run(kind, &[&a, &b, &a])?;
        let e_shift = moved[1].mean_corner_distance(&shift, W as f64, H as f64);
        let e_back = moved[2].mean_corner_distance(
            &shift.inverse().expect("invertible"),
            W as f64,
            H as f64,
        );
        eprintln!("{kind}: (5, -3) shift -> {e_shift:.4} px, and back -> {e_back:.4} px");
        assert!(
            e_shift <= 0.1,
            "{kind}: shift estimated as {:?} ({e_shift} px off)",
            moved[1]
        );
        assert!(
            e_back <= 0.1,
            "{kind}: shift back estimated as {:?} ({e_back} px off)",
            moved[2]
        );
        assert_eq!(
            moved,
            run(kind, &[&a, &b, &a])?,
            "{kind}: not deterministic run to run"
        );
        // The portable kernels give the same warps as the wide ones this CPU picks (AVX2,
        // POPCNT), so both paths are tested on every machine.
        rotrack_imgproc::simd::force_portable(true);
        let portable = run(kind, &[&a, &b, &a]);
        rotrack_imgproc::simd::force_portable(false);
        assert_eq!(
            moved, portable?,
            "{kind}: the portable kernels give other warps than the wide ones"
        );

        let mut c2 =
            BuildContext::new("<contract>").build::<dyn MotionCompensator>(&table, "motion")?;
        let empty = Frame {
            index: 1,
            width: W as u32,
            height: H as u32,
            ..Default::default()
        };
        let err = c2.estimate(&MotionInput {
            frame: &empty,
            detections: &[],
        });
        assert!(
            err.is_err(),
            "{kind}: a frame without colour must be an error"
        );
        checked += 1;
    }
    assert!(checked >= 3, "the image-based kinds were not all checked");
    Ok(())
}
