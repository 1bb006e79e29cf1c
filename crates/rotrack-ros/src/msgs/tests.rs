use super::*;
use crate::container::Serialization;
use crate::msgs::wire::NS_PER_S;

// Little helpers that write ONE primitive each, so the fixtures below spell out the layout
// field by field from the .msg definitions (not through the encoder under test).
fn u32le(v: &mut Vec<u8>, x: u32) {
    v.extend_from_slice(&x.to_le_bytes());
}
fn i32le(v: &mut Vec<u8>, x: i32) {
    v.extend_from_slice(&x.to_le_bytes());
}
fn f64le(v: &mut Vec<u8>, x: f64) {
    v.extend_from_slice(&x.to_le_bytes());
}
fn f64s(v: &mut Vec<u8>, xs: &[f64]) {
    for &x in xs {
        f64le(v, x);
    }
}
fn pad(v: &mut Vec<u8>, n: usize) {
    v.extend(std::iter::repeat_n(0u8, n));
}
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

fn seq(n: usize, start: f64) -> Vec<f64> {
    (0..n).map(|i| start + i as f64).collect()
}

fn sample_imu() -> Imu {
    Imu {
        header: Header {
            seq: 7,
            stamp_ns: 1_700_000_000_123_456_789,
            frame_id: "imu_link".into(),
        },
        orientation: [0.0, 0.0, 0.0, 1.0],
        orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        angular_velocity: [0.1, -0.2, 0.3],
        angular_velocity_covariance: seq(9, 10.0).try_into().unwrap(),
        linear_acceleration: [0.0, -9.81, 0.5],
        linear_acceleration_covariance: seq(9, 20.0).try_into().unwrap(),
    }
}

fn imu_tail(v: &mut Vec<u8>) {
    f64s(v, &[0.0, 0.0, 0.0, 1.0]); // orientation x y z w
    f64s(v, &[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]); // orientation_covariance[9]
    f64s(v, &[0.1, -0.2, 0.3]); // angular_velocity x y z
    f64s(v, &seq(9, 10.0)); // angular_velocity_covariance[9]
    f64s(v, &[0.0, -9.81, 0.5]); // linear_acceleration x y z
    f64s(v, &seq(9, 20.0)); // linear_acceleration_covariance[9]
}

#[test]
fn imu_cdr_matches_hand_layout() {
    let mut v = CDR_LE.to_vec(); // encapsulation: CDR little endian, options 0
    i32le(&mut v, 1_700_000_000); // [0..4) header.stamp.sec
    u32le(&mut v, 123_456_789); // [4..8) header.stamp.nanosec
    u32le(&mut v, 9); // [8..12) frame_id length, "imu_link" + NUL
    v.extend_from_slice(b"imu_link\0"); // [12..21)
    pad(&mut v, 3); // [21..24) padding: the next f64 is aligned to 8
    imu_tail(&mut v); // [24..320) 37 f64
    assert_eq!(v.len(), 4 + 24 + 37 * 8);
    let imu = Imu::decode(Serialization::Cdr, &v).unwrap();
    let mut want = sample_imu();
    want.header.seq = 0; // ROS 2 has no seq
    assert_eq!(imu, want);
    assert_eq!(want.encode(Serialization::Cdr), v);
    assert_eq!(
        header_stamp_ns(Serialization::Cdr, &v).unwrap(),
        1_700_000_000_123_456_789
    );
}

#[test]
fn imu_ros1_matches_hand_layout() {
    let mut v = Vec::new();
    u32le(&mut v, 7); // header.seq
    u32le(&mut v, 1_700_000_000); // header.stamp.secs
    u32le(&mut v, 123_456_789); // header.stamp.nsecs
    u32le(&mut v, 8); // frame_id length, no NUL
    v.extend_from_slice(b"imu_link");
    imu_tail(&mut v); // 37 f64, packed
    assert_eq!(v.len(), 12 + 4 + 8 + 37 * 8);
    let imu = Imu::decode(Serialization::Ros1, &v).unwrap();
    assert_eq!(imu, sample_imu());
    assert_eq!(sample_imu().encode(Serialization::Ros1), v);
    assert_eq!(
        header_stamp_ns(Serialization::Ros1, &v).unwrap(),
        1_700_000_000_123_456_789
    );
}

const PIXELS: [u8; 6] = [1, 2, 3, 4, 5, 6];

fn sample_image() -> Image<'static> {
    Image {
        header: Header {
            seq: 3,
            stamp_ns: 10 * NS_PER_S + 20,
            frame_id: "cam".into(),
        },
        height: 1,
        width: 2,
        encoding: "rgb8".into(),
        is_bigendian: false,
        step: 6,
        data: &PIXELS,
    }
}

#[test]
fn image_cdr_matches_hand_layout() {
    let mut v = CDR_LE.to_vec(); // encapsulation
    i32le(&mut v, 10); // [0..4) stamp.sec
    u32le(&mut v, 20); // [4..8) stamp.nanosec
    u32le(&mut v, 4); // [8..12) frame_id length "cam" + NUL
    v.extend_from_slice(b"cam\0"); // [12..16)
    u32le(&mut v, 1); // [16..20) height
    u32le(&mut v, 2); // [20..24) width
    u32le(&mut v, 5); // [24..28) encoding length "rgb8" + NUL
    v.extend_from_slice(b"rgb8\0"); // [28..33)
    v.push(0); // [33] is_bigendian
    pad(&mut v, 2); // [34..36) align step to 4
    u32le(&mut v, 6); // [36..40) step
    u32le(&mut v, 6); // [40..44) data count
    v.extend_from_slice(&PIXELS); // [44..50) data
    let img = Image::decode(Serialization::Cdr, &v).unwrap();
    let mut want = sample_image();
    want.header.seq = 0;
    assert_eq!(img, want);
    assert_eq!(want.encode(Serialization::Cdr), v);
    // A trailing pad to 4 bytes (as CDR writers do) is ignored.
    let mut padded = v.clone();
    pad(&mut padded, 2);
    assert_eq!(Image::decode(Serialization::Cdr, &padded).unwrap(), want);
}

#[test]
fn image_cdr_big_endian_is_read() {
    let mut v = vec![0x00, 0x00, 0x00, 0x00]; // encapsulation: CDR big endian
    v.extend_from_slice(&10i32.to_be_bytes()); // sec
    v.extend_from_slice(&20u32.to_be_bytes()); // nanosec
    v.extend_from_slice(&4u32.to_be_bytes()); // frame_id length
    v.extend_from_slice(b"cam\0");
    v.extend_from_slice(&1u32.to_be_bytes()); // height
    v.extend_from_slice(&2u32.to_be_bytes()); // width
    v.extend_from_slice(&5u32.to_be_bytes()); // encoding length
    v.extend_from_slice(b"rgb8\0");
    v.push(0); // is_bigendian
    pad(&mut v, 2);
    v.extend_from_slice(&6u32.to_be_bytes()); // step
    v.extend_from_slice(&6u32.to_be_bytes()); // data count
    v.extend_from_slice(&PIXELS);
    let img = Image::decode(Serialization::Cdr, &v).unwrap();
    assert_eq!(img.header.stamp_ns, 10 * NS_PER_S + 20);
    assert_eq!((img.width, img.step, img.data), (2, 6, &PIXELS[..]));
}

#[test]
fn image_ros1_matches_hand_layout() {
    let mut v = Vec::new();
    u32le(&mut v, 3); // header.seq
    u32le(&mut v, 10); // stamp.secs
    u32le(&mut v, 20); // stamp.nsecs
    u32le(&mut v, 3); // frame_id length
    v.extend_from_slice(b"cam");
    u32le(&mut v, 1); // height
    u32le(&mut v, 2); // width
    u32le(&mut v, 4); // encoding length
    v.extend_from_slice(b"rgb8");
    v.push(0); // is_bigendian
    u32le(&mut v, 6); // step (no padding in ROS 1)
    u32le(&mut v, 6); // data count
    v.extend_from_slice(&PIXELS);
    assert_eq!(
        Image::decode(Serialization::Ros1, &v).unwrap(),
        sample_image()
    );
    assert_eq!(sample_image().encode(Serialization::Ros1), v);
    assert_eq!(
        header_stamp_ns(Serialization::Ros1, &v).unwrap(),
        10 * NS_PER_S + 20
    );
}

fn sample_camera_info() -> CameraInfo {
    CameraInfo {
        header: Header {
            seq: 11,
            stamp_ns: 5 * NS_PER_S + 6,
            frame_id: "cam".into(),
        },
        height: 480,
        width: 640,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.2, 0.001, 0.002, 0.05],
        k: [600.0, 0.0, 320.0, 0.0, 601.0, 240.0, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: seq(12, 100.0).try_into().unwrap(),
        binning_x: 1,
        binning_y: 2,
        roi: RegionOfInterest {
            x_offset: 3,
            y_offset: 4,
            height: 5,
            width: 6,
            do_rectify: true,
        },
    }
}

#[test]
fn camera_info_cdr_matches_hand_layout() {
    let c = sample_camera_info();
    let mut v = CDR_LE.to_vec(); // encapsulation
    i32le(&mut v, 5); // [0..4) stamp.sec
    u32le(&mut v, 6); // [4..8) stamp.nanosec
    u32le(&mut v, 4); // [8..12) frame_id length
    v.extend_from_slice(b"cam\0"); // [12..16)
    u32le(&mut v, 480); // [16..20) height
    u32le(&mut v, 640); // [20..24) width
    u32le(&mut v, 10); // [24..28) distortion_model length "plumb_bob" + NUL
    v.extend_from_slice(b"plumb_bob\0"); // [28..38)
    pad(&mut v, 2); // [38..40) align the d count to 4
    u32le(&mut v, 5); // [40..44) d count
    pad(&mut v, 4); // [44..48) align the first f64 to 8
    f64s(&mut v, &c.d); // [48..88) d
    f64s(&mut v, &c.k); // [88..160) k[9]
    f64s(&mut v, &c.r); // [160..232) r[9]
    f64s(&mut v, &c.p); // [232..328) p[12]
    u32le(&mut v, 1); // [328..332) binning_x
    u32le(&mut v, 2); // [332..336) binning_y
    u32le(&mut v, 3); // [336..340) roi.x_offset
    u32le(&mut v, 4); // [340..344) roi.y_offset
    u32le(&mut v, 5); // [344..348) roi.height
    u32le(&mut v, 6); // [348..352) roi.width
    v.push(1); // [352] roi.do_rectify
    assert_eq!(v.len(), 4 + 353);
    let mut want = c;
    want.header.seq = 0;
    assert_eq!(CameraInfo::decode(Serialization::Cdr, &v).unwrap(), want);
    assert_eq!(want.encode(Serialization::Cdr), v);
}

fn sample_tf() -> TfMessage {
    TfMessage {
        transforms: vec![
            TransformStamped {
                header: Header {
                    seq: 1,
                    stamp_ns: 2 * NS_PER_S + 3,
                    frame_id: "world".into(),
                },
                child_frame_id: "cam".into(),
                transform: Transform {
                    translation: [1.0, 2.0, 3.0],
                    rotation: [0.0, 0.0, 0.0, 1.0],
                },
            },
            TransformStamped {
                header: Header {
                    seq: 2,
                    stamp_ns: 4 * NS_PER_S + 5,
                    frame_id: "a".into(),
                },
                child_frame_id: "bc".into(),
                transform: Transform {
                    translation: [-1.0, -2.0, -3.0],
                    rotation: [0.5, 0.5, 0.5, 0.5],
                },
            },
        ],
    }
}

#[test]
fn tf_message_cdr_matches_hand_layout() {
    let mut v = CDR_LE.to_vec(); // encapsulation
    u32le(&mut v, 2); // [0..4) transforms count

    // transforms[0]
    i32le(&mut v, 2); // [4..8) stamp.sec
    u32le(&mut v, 3); // [8..12) stamp.nanosec
    u32le(&mut v, 6); // [12..16) frame_id length "world" + NUL
    v.extend_from_slice(b"world\0"); // [16..22)
    pad(&mut v, 2); // [22..24) align the child_frame_id length
    u32le(&mut v, 4); // [24..28) child_frame_id length "cam" + NUL
    v.extend_from_slice(b"cam\0"); // [28..32)
    f64s(&mut v, &[1.0, 2.0, 3.0]); // [32..56) translation (already aligned to 8)
    f64s(&mut v, &[0.0, 0.0, 0.0, 1.0]); // [56..88) rotation

    // transforms[1]
    i32le(&mut v, 4); // [88..92) stamp.sec
    u32le(&mut v, 5); // [92..96) stamp.nanosec
    u32le(&mut v, 2); // [96..100) frame_id length "a" + NUL
    v.extend_from_slice(b"a\0"); // [100..102)
    pad(&mut v, 2); // [102..104)
    u32le(&mut v, 3); // [104..108) child_frame_id length "bc" + NUL
    v.extend_from_slice(b"bc\0"); // [108..111)
    pad(&mut v, 1); // [111..112) align translation to 8
    f64s(&mut v, &[-1.0, -2.0, -3.0]); // [112..136)
    f64s(&mut v, &[0.5, 0.5, 0.5, 0.5]); // [136..168)
    assert_eq!(v.len(), 4 + 168);
    let mut want = sample_tf();
    for t in &mut want.transforms {
        t.header.seq = 0;
    }
    assert_eq!(TfMessage::decode(Serialization::Cdr, &v).unwrap(), want);
    assert_eq!(want.encode(Serialization::Cdr), v);
}

#[test]
fn transform_and_float32_hand_layouts() {
    // geometry_msgs/Transform in ROS 1: 7 packed f64.
    let mut v = Vec::new();
    f64s(&mut v, &[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0]);
    let t = Transform::decode(Serialization::Ros1, &v).unwrap();
    assert_eq!(t.translation, [1.0, 2.0, 3.0]);
    assert_eq!(t.rotation, [0.0, 0.0, 0.0, 1.0]);
    // std_msgs/Float32 in CDR: encapsulation then one f32.
    let mut v = CDR_LE.to_vec();
    v.extend_from_slice(&0.001f32.to_le_bytes());
    assert_eq!(Float32::decode(Serialization::Cdr, &v).unwrap().data, 0.001);
}

/// One valid encoding of every type in `ser`.
fn encodings(ser: Serialization) -> Vec<(&'static str, Vec<u8>)> {
    let ci = sample_camera_info();
    vec![
        ("Image", sample_image().encode(ser)),
        (
            "CompressedImage",
            CompressedImage {
                header: sample_image().header,
                format: "jpeg".into(),
                data: &PIXELS,
            }
            .encode(ser),
        ),
        ("CameraInfo", ci.encode(ser)),
        ("Imu", sample_imu().encode(ser)),
        ("TransformStamped", sample_tf().transforms[1].encode(ser)),
        ("TfMessage", sample_tf().encode(ser)),
        ("Transform", sample_tf().transforms[0].transform.encode(ser)),
        ("Float32", Float32 { data: -2.5 }.encode(ser)),
    ]
}

/// Decodes `bytes` as the type `name`; true when it decoded.
fn decode_as(name: &str, ser: Serialization, bytes: &[u8]) -> bool {
    match name {
        "Image" => Image::decode(ser, bytes).is_ok(),
        "CompressedImage" => CompressedImage::decode(ser, bytes).is_ok(),
        "CameraInfo" => CameraInfo::decode(ser, bytes).is_ok(),
        "Imu" => Imu::decode(ser, bytes).is_ok(),
        "TransformStamped" => TransformStamped::decode(ser, bytes).is_ok(),
        "TfMessage" => TfMessage::decode(ser, bytes).is_ok(),
        "Transform" => Transform::decode(ser, bytes).is_ok(),
        "Float32" => Float32::decode(ser, bytes).is_ok(),
        other => panic!("no type {other}"),
    }
}

fn round_trip<'a, M: RosMessage<'a> + PartialEq + std::fmt::Debug>(
    m: &M,
    ser: Serialization,
    bytes: &'a mut Vec<u8>,
) {
    *bytes = m.encode(ser);
    let back = M::decode(ser, bytes).unwrap();
    assert_eq!(&back, m, "{ser:?}");
}

#[test]
fn every_type_round_trips_in_both_serialisations() {
    for ser in [Serialization::Cdr, Serialization::Ros1] {
        let seq = |mut h: Header| {
            if ser == Serialization::Cdr {
                h.seq = 0;
            }
            h
        };
        let mut buf = Vec::new();
        let mut img = sample_image();
        img.header = seq(img.header);
        round_trip(&img, ser, &mut buf);
        let mut buf = Vec::new();
        let cimg = CompressedImage {
            header: seq(sample_image().header),
            format: "rgb8; jpeg compressed bgr8".into(),
            data: &PIXELS,
        };
        round_trip(&cimg, ser, &mut buf);
        let mut ci = sample_camera_info();
        ci.header = seq(ci.header);
        round_trip(&ci, ser, &mut Vec::new());
        ci.d.clear(); // an empty sequence
        ci.distortion_model.clear(); // an empty string
        round_trip(&ci, ser, &mut Vec::new());
        let mut imu = sample_imu();
        imu.header = seq(imu.header);
        round_trip(&imu, ser, &mut Vec::new());
        let mut tf = sample_tf();
        for t in &mut tf.transforms {
            t.header = seq(t.header.clone());
        }
        round_trip(&tf, ser, &mut Vec::new());
        round_trip(&tf.transforms[0], ser, &mut Vec::new());
        round_trip(&tf.transforms[1].transform, ser, &mut Vec::new());
        round_trip(&TfMessage::default(), ser, &mut Vec::new());
        round_trip(&Float32 { data: 1.5e-3 }, ser, &mut Vec::new());
        // A negative ROS 2 stamp survives CDR; ROS 1 time is unsigned.
        if ser == Serialization::Cdr {
            let mut h = imu.clone();
            h.header.stamp_ns = -1_500_000_000;
            round_trip(&h, ser, &mut Vec::new());
        }
    }
}

#[test]
fn short_and_invalid_fields_are_named() {
    let v = sample_imu().encode(Serialization::Ros1);
    match Imu::decode(Serialization::Ros1, &v[..v.len() - 1]) {
        Err(MsgError::Short { field, .. }) => {
            assert_eq!(field, "linear_acceleration_covariance")
        }
        other => panic!("{other:?}"),
    }
    // A data count of 0xFFFFFFFF is short, not an allocation.
    let mut v = sample_image().encode(Serialization::Ros1);
    let n = v.len();
    v[n - 10..n - 6].copy_from_slice(&u32::MAX.to_le_bytes());
    match Image::decode(Serialization::Ros1, &v) {
        Err(MsgError::Short { field, need, .. }) => {
            assert_eq!((field, need), ("data", u32::MAX as usize))
        }
        other => panic!("{other:?}"),
    }
    // Invalid UTF-8 in the frame id.
    let mut v = sample_image().encode(Serialization::Ros1);
    v[16] = 0xFF;
    match Image::decode(Serialization::Ros1, &v) {
        Err(MsgError::Invalid(m)) => assert!(m.contains("header.frame_id"), "{m}"),
        other => panic!("{other:?}"),
    }
    // A CDR string without its NUL.
    let mut v = sample_image().encode(Serialization::Cdr);
    v[4 + 15] = b'x';
    match Image::decode(Serialization::Cdr, &v) {
        Err(MsgError::Invalid(m)) => assert!(m.contains("NUL"), "{m}"),
        other => panic!("{other:?}"),
    }
    // An XCDR2 / parameter-list encapsulation is refused clearly.
    let mut v = sample_image().encode(Serialization::Cdr);
    v[1] = 0x07;
    match Image::decode(Serialization::Cdr, &v) {
        Err(MsgError::Invalid(m)) => assert!(m.contains("0x0007"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        Float32::decode(Serialization::Cdr, &[0, 1]),
        Err(MsgError::Short { .. })
    ));
    assert!(matches!(
        header_stamp_ns(Serialization::Ros1, &[0; 11]),
        Err(MsgError::Short {
            field: "header.stamp",
            ..
        })
    ));
}

#[test]
fn definitions_and_md5_sums_look_right() {
    assert_eq!(sep!().len(), 81);
    assert!(Image::ROS2_DEFINITION.starts_with("std_msgs/Header header\nuint32 height\n"));
    assert!(Image::ROS2_DEFINITION.contains("\nMSG: builtin_interfaces/Time\nint32 sec\n"));
    assert!(Imu::ROS1_DEFINITION.contains("\nMSG: std_msgs/Header\nuint32 seq\n"));
    assert!(TfMessage::ROS1_DEFINITION.contains("MSG: geometry_msgs/Quaternion\n"));
    for md5 in [
        Image::ROS1_MD5,
        CompressedImage::ROS1_MD5,
        CameraInfo::ROS1_MD5,
        Imu::ROS1_MD5,
        TransformStamped::ROS1_MD5,
        TfMessage::ROS1_MD5,
        Transform::ROS1_MD5,
        Float32::ROS1_MD5,
    ] {
        assert!(md5.len() == 32 && md5.bytes().all(|b| b.is_ascii_hexdigit()));
    }
}

use rotrack_testkit::Lcg as Rng;

/// Applies one to three random mutations (splicing from the message itself).
fn mutate(rng: &mut Rng, v: &mut Vec<u8>) {
    let original = v.clone();
    for _ in 0..1 + rng.below(3) {
        rotrack_testkit::mutate_bytes(v, &original, rng);
    }
}

#[test]
fn mutated_messages_never_panic() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut decoded = 0usize;
    let mut refused = 0usize;
    for ser in [Serialization::Cdr, Serialization::Ros1] {
        for (name, valid) in encodings(ser) {
            assert!(decode_as(name, ser, &valid), "{name} {ser:?}");
            for _ in 0..2_000 {
                let mut v = valid.clone();
                mutate(&mut rng, &mut v);
                if decode_as(name, ser, &v) {
                    decoded += 1;
                } else {
                    refused += 1;
                }
                let _ = header_stamp_ns(ser, &v);
            }
        }
    }
    // Both outcomes happen: the mutations are neither all harmless nor all fatal.
    assert!(decoded > 1_000 && refused > 1_000, "{decoded} {refused}");
}
