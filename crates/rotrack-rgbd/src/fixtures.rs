//! Test fixtures shared by the `rgbd` tests: scratch folders, a small camera, IMU samples, a written
//! four-frame sequence, and a check that reading a sequence fails with a given message.

use std::path::Path;

use rotrack_core::{Affine2, BBox, ColorImage, DepthImage, Detection, ImuExtrinsics, ImuSample};

use crate::camera::{CameraFile, ColorCamera, DepthCamera, ImuMount};
use crate::reader::RgbdSequence;
use crate::truth::GtPoint;
use crate::writer::RgbdWriter;
use rotrack_source::FrameSource;

pub(super) use rotrack_testkit::unique_scratch as scratch;

pub(super) fn small_camera() -> CameraFile {
    CameraFile {
        color: ColorCamera {
            fx: 50.0,
            fy: 52.0,
            cx: 4.0,
            cy: 3.0,
            width: 8,
            height: 6,
            ..Default::default()
        },
        depth: DepthCamera::default(),
        imu: ImuMount {
            time_offset_s: 0.004,
            ..Default::default()
        },
        ..Default::default()
    }
}

pub(super) fn sample(t: f64) -> ImuSample {
    ImuSample {
        t,
        gyro: [t, -t, 0.5 * t],
        accel: [0.0, -9.81, 0.1],
    }
}

/// Writes 4 frames at 10 fps and a 40 Hz IMU from -0.05 s to 0.35 s.
pub(super) fn write_seq(dir: &Path) -> Vec<ImuSample> {
    let cam = small_camera();
    let mut w = RgbdWriter::create(dir, "T", 10.0, &cam).unwrap();
    let samples: Vec<_> = (0..17).map(|i| sample(-0.05 + 0.025 * i as f64)).collect();
    for s in &samples {
        w.write_imu(s).unwrap();
    }
    for f in 1..=4u32 {
        let color = ColorImage::new(
            8,
            6,
            (0..144).map(|i| (i as u8).wrapping_mul(f as u8)).collect(),
        )
        .unwrap();
        let depth = DepthImage {
            width: 8,
            height: 6,
            data: (0..48).map(|i| i * 10 + f as u16).collect(),
            scale_m: 0.001,
        };
        w.write_frame(f, 0.1 * (f - 1) as f64, Some(&color), Some(&depth))
            .unwrap();
        w.write_detection(f, &Detection::new(BBox::new(1.0, 1.0, 3.0, 4.0), 0.9))
            .unwrap();
        w.write_gt_box(f, 7, &BBox::new(1.0, 1.0, 3.0, 4.0), 0.5)
            .unwrap();
        w.write_point(&GtPoint {
            frame: f,
            id: 7,
            xyz: [0.1, -0.2, 1.5],
            uv: (2.0, 2.5),
            visibility: 0.5,
        })
        .unwrap();
        w.write_warp(f, &Affine2::translation(f as f64, 0.0))
            .unwrap();
        w.write_rotation(f, &ImuExtrinsics::default().imu_to_camera)
            .unwrap();
        w.write_instances(f, &[7u16; 48]).unwrap();
    }
    w.finish().unwrap();
    samples
}

pub(super) fn expect_frame_error(dir: &Path, want_color: bool, needles: &[&str]) {
    let mut seq = RgbdSequence::open(dir).unwrap();
    let mut err = None;
    while let Some(f) = seq.next_frame(want_color) {
        if let Err(e) = f {
            err = Some(e.to_string());
        }
    }
    let e = err.unwrap_or_else(|| panic!("no error; wanted {needles:?}"));
    for n in needles {
        assert!(e.contains(n), "`{e}` lacks `{n}`");
    }
}
