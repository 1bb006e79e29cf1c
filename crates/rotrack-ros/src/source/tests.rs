use super::*;
use crate::container::Serialization;
use crate::mcap_file::{McapContainer, McapWriter};
use crate::msgs::{self, CameraInfo, CompressedImage, Image, Imu, RosMessage, TfMessage};
use crate::msgs::{Float32, Header, TransformStamped};

const T0: i64 = 1_700_000_000_000_000_000;

fn h(t_ms: i64, frame: &str) -> Header {
    Header {
        seq: 0,
        stamp_ns: T0 + t_ms * 1_000_000,
        frame_id: frame.into(),
    }
}

fn info(t_ms: i64, frame: &str, k: [f64; 4], w: u32, hh: u32) -> CameraInfo {
    CameraInfo {
        header: h(t_ms, frame),
        width: w,
        height: hh,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [k[0], 0.0, k[2], 0.0, k[1], k[3], 0.0, 0.0, 1.0],
        ..Default::default()
    }
}

/// A RealSense-like recording without aligned depth: JPEG colour 32x24, 32FC1 depth 16x12 on
/// its own camera 10 mm to the side, gyro at 200 Hz and accel at 100 Hz on separate topics,
/// `/tf_static` with the chain, the Viewer's depth-unit option, and a colour frame whose depth
/// is missing.
fn write(path: &Path) {
    let cdr = Serialization::Cdr;
    let mut w = McapWriter::create(path, crate::mcap_file::ChunkCompression::Zstd).unwrap();
    let tf = w
        .add_topic(
            "/tf_static",
            TfMessage::ROS2_TYPE,
            TfMessage::ROS2_DEFINITION,
        )
        .unwrap();
    let col = w
        .add_topic(
            "/camera/color/image_raw/compressed",
            CompressedImage::ROS2_TYPE,
            CompressedImage::ROS2_DEFINITION,
        )
        .unwrap();
    let ci = w
        .add_topic(
            "/camera/color/camera_info",
            CameraInfo::ROS2_TYPE,
            CameraInfo::ROS2_DEFINITION,
        )
        .unwrap();
    let dep = w
        .add_topic(
            "/camera/depth/image_rect_raw",
            Image::ROS2_TYPE,
            Image::ROS2_DEFINITION,
        )
        .unwrap();
    let di = w
        .add_topic(
            "/camera/depth/camera_info",
            CameraInfo::ROS2_TYPE,
            CameraInfo::ROS2_DEFINITION,
        )
        .unwrap();
    let gy = w
        .add_topic("/camera/gyro/sample", Imu::ROS2_TYPE, Imu::ROS2_DEFINITION)
        .unwrap();
    let ac = w
        .add_topic("/camera/accel/sample", Imu::ROS2_TYPE, Imu::ROS2_DEFINITION)
        .unwrap();
    let du = w
        .add_topic(
            "/device_0/sensor_0/option/Depth Units/value",
            Float32::ROS2_TYPE,
            Float32::ROS2_DEFINITION,
        )
        .unwrap();
    let put = |w: &mut McapWriter, ch: u16, t_ms: i64, data: Vec<u8>| {
        w.write(ch, (T0 + t_ms * 1_000_000) as u64, &data).unwrap()
    };
    put(&mut w, du, 0, Float32 { data: 0.001 }.encode(cdr));
    let q = crate::convert::rotation_to_quaternion(&[
        [0.0, -1.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
    ]);
    let tfs = TfMessage {
        transforms: vec![
            TransformStamped {
                header: h(0, "camera_link"),
                child_frame_id: "camera_color_optical_frame".into(),
                transform: msgs::Transform {
                    translation: [0.0; 3],
                    rotation: [-0.5, 0.5, -0.5, 0.5],
                },
            },
            TransformStamped {
                header: h(0, "camera_link"),
                child_frame_id: "camera_depth_optical_frame".into(),
                // 10 mm along camera_link's -y: +x of the optical frames.
                transform: msgs::Transform {
                    translation: [0.0, -0.01, 0.0],
                    rotation: [-0.5, 0.5, -0.5, 0.5],
                },
            },
            TransformStamped {
                header: h(0, "camera_color_optical_frame"),
                child_frame_id: "camera_gyro_optical_frame".into(),
                transform: msgs::Transform {
                    translation: [0.0; 3],
                    rotation: q,
                },
            },
        ],
    };
    put(&mut w, tf, 0, tfs.encode(cdr));
    for k in 0..6i64 {
        let t = k * 50;
        // Colour: a JPEG of a flat grey image.
        let rgb = vec![120u8; 32 * 24 * 3];
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode(&rgb, 32, 24, image::ExtendedColorType::Rgb8)
            .unwrap();
        let m = CompressedImage {
            header: h(t, "camera_color_optical_frame"),
            format: "jpeg".into(),
            data: &jpeg,
        };
        put(&mut w, col, t, m.encode(cdr));
        put(
            &mut w,
            ci,
            t,
            info(
                t,
                "camera_color_optical_frame",
                [40.0, 40.0, 16.0, 12.0],
                32,
                24,
            )
            .encode(cdr),
        );
        if k != 3 {
            // Depth 2 ms after colour (its own clock tick), a flat wall at 2 m, as 32FC1 metres.
            let z: Vec<u8> = (0..16 * 12).flat_map(|_| 2.0f32.to_le_bytes()).collect();
            let m = Image {
                header: h(t + 2, "camera_depth_optical_frame"),
                height: 12,
                width: 16,
                encoding: "32FC1".into(),
                is_bigendian: false,
                step: 16 * 4,
                data: &z,
            };
            put(&mut w, dep, t + 2, m.encode(cdr));
            put(
                &mut w,
                di,
                t + 2,
                info(
                    t + 2,
                    "camera_depth_optical_frame",
                    [20.0, 20.0, 8.0, 6.0],
                    16,
                    12,
                )
                .encode(cdr),
            );
        }
    }
    for i in -20..80i64 {
        let t = i * 5;
        let g = Imu {
            header: h(t, "camera_gyro_optical_frame"),
            angular_velocity: [0.1, 0.0, 0.0],
            ..Default::default()
        };
        put(&mut w, gy, t, g.encode(cdr));
        if i % 2 == 0 {
            let a = Imu {
                header: h(t, "camera_accel_optical_frame"),
                linear_acceleration: [0.0, t as f64, 0.0],
                ..Default::default()
            };
            put(&mut w, ac, t, a.encode(cdr));
        }
    }
    w.finish().unwrap();
}

#[test]
fn assembles_frames_from_unaligned_depth_jpeg_and_separate_imu_streams() {
    let dir = std::env::temp_dir().join(format!("rotrack-recsrc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("rs.mcap");
    write(&p);
    let c: Arc<dyn Container> = Arc::new(McapContainer::open(&p).unwrap());
    let mut src = RecordingSource::new(c, &SourceOptions::default()).unwrap();
    let ix = src.index().clone();
    assert_eq!(
        ix.frames.len(),
        5,
        "the colour frame without depth is skipped"
    );
    assert_eq!(ix.frames_without_depth, 1);
    assert!(
        ix.depth_alignment.is_some(),
        "depth on its own camera is aligned"
    );
    let (_, _, pose) = ix.depth_alignment.unwrap();
    assert!(
        (pose.translation[0] - 0.01).abs() < 1e-12 && pose.translation[1].abs() < 1e-12,
        "{pose:?}"
    );
    assert_eq!(ix.depth_scale_m, 0.001);
    // The IMU frame's rotation comes from /tf_static.
    let r = ix.imu_extrinsics.unwrap().imu_to_camera;
    assert!(
        (r[0][1] + 1.0).abs() < 1e-12 && (r[1][0] - 1.0).abs() < 1e-12,
        "{r:?}"
    );
    // Gyro stamps with the accelerometer interpolated (accel y = t in ms).
    let s = ix.imu.iter().find(|s| (s.t - 0.015).abs() < 1e-9).unwrap();
    assert!((s.accel[1] - 15.0).abs() < 1e-9, "{s:?}");
    let mut n = 0;
    while let Some(f) = src.next_frame(true) {
        let f = f.unwrap();
        n += 1;
        let c = f.color.as_ref().unwrap();
        assert_eq!((c.width, c.height), (32, 24));
        assert!(c.data.iter().all(|&v| (v as i32 - 120).abs() <= 3));
        let d = f.depth.as_ref().unwrap();
        assert_eq!(
            (d.width, d.height),
            (32, 24),
            "depth comes out at colour size"
        );
        // The wall is at 2 m wherever depth landed (most of the image).
        let valid: Vec<_> = d.data.iter().filter(|&&v| v > 0).collect();
        assert!(valid.len() > 32 * 24 * 3 / 4, "{}", valid.len());
        assert!(valid.iter().all(|&&v| v == 2000));
        assert!(!f.imu.is_empty());
    }
    assert_eq!(n, 5);
    // Frames carry the 4th colour frame's time as frame 4 (index 3 skipped).
    let _ = std::fs::remove_dir_all(&dir);
}
