//! Tests of the ROS 2 only types: vision_msgs detections, their definitions, DDS names (and the
//! helpers `marker_tests` shares).

use super::*;
use crate::container::Serialization;
use crate::msgs::wire::NS_PER_S;
use rotrack_testkit::Lcg as Rng;

// One primitive each, so the fixtures spell the layouts out field by field from the .msg files.
pub(super) fn u32le(v: &mut Vec<u8>, x: u32) {
    v.extend_from_slice(&x.to_le_bytes());
}
pub(super) fn i32le(v: &mut Vec<u8>, x: i32) {
    v.extend_from_slice(&x.to_le_bytes());
}
pub(super) fn f32s(v: &mut Vec<u8>, xs: &[f32]) {
    for &x in xs {
        v.extend_from_slice(&x.to_le_bytes());
    }
}
pub(super) fn f64s(v: &mut Vec<u8>, xs: &[f64]) {
    for &x in xs {
        v.extend_from_slice(&x.to_le_bytes());
    }
}
pub(super) fn pad(v: &mut Vec<u8>, n: usize) {
    v.extend(std::iter::repeat_n(0u8, n));
}
/// The offset of the next byte, counted (as CDR alignment is) from the end of the 4-byte header.
pub(super) fn at(v: &[u8]) -> usize {
    v.len() - 4
}
pub(super) const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

pub(super) fn cov() -> [f64; 36] {
    std::array::from_fn(|i| i as f64 * 0.5)
}

pub(super) fn header(stamp_ns: i64, frame_id: &str) -> Header {
    Header {
        seq: 0,
        stamp_ns,
        frame_id: frame_id.into(),
    }
}

fn sample_det2d() -> Detection2DArray {
    Detection2DArray {
        header: header(NS_PER_S + 2, "cam"),
        detections: vec![
            Detection2D {
                header: header(3 * NS_PER_S + 4, "left"),
                results: vec![ObjectHypothesisWithPose {
                    class_id: "truck".into(),
                    score: 0.875,
                    pose: PoseWithCovariance {
                        pose: Pose {
                            position: [1.0, 2.0, 3.0],
                            orientation: [0.0, 0.0, 0.6, 0.8],
                        },
                        covariance: cov(),
                    },
                }],
                bbox: BoundingBox2D {
                    center: [320.5, 240.25],
                    theta: 0.1,
                    size_x: 64.0,
                    size_y: 48.0,
                },
                id: "42".into(),
            },
            Detection2D {
                header: header(5 * NS_PER_S + 6, ""),
                results: vec![],
                bbox: BoundingBox2D {
                    center: [1.0, 2.0],
                    theta: -0.5,
                    size_x: 3.0,
                    size_y: 4.0,
                },
                id: String::new(),
            },
        ],
    }
}

#[test]
fn detection2d_array_cdr_matches_hand_layout() {
    let mut v = CDR_LE.to_vec(); // encapsulation: CDR little endian, options 0
    i32le(&mut v, 1); // [0..4) header.stamp.sec
    u32le(&mut v, 2); // [4..8) header.stamp.nanosec
    u32le(&mut v, 4); // [8..12) header.frame_id length, "cam" + NUL
    v.extend_from_slice(b"cam\0"); // [12..16)
    u32le(&mut v, 2); // [16..20) detections count

    // detections[0]
    i32le(&mut v, 3); // [20..24) header.stamp.sec
    u32le(&mut v, 4); // [24..28) header.stamp.nanosec
    u32le(&mut v, 5); // [28..32) header.frame_id length, "left" + NUL
    v.extend_from_slice(b"left\0"); // [32..37)
    pad(&mut v, 3); // [37..40) align the results count to 4
    u32le(&mut v, 1); // [40..44) results count
    u32le(&mut v, 6); // [44..48) results[0].hypothesis.class_id length, "truck" + NUL
    v.extend_from_slice(b"truck\0"); // [48..54)
    pad(&mut v, 2); // [54..56) align the float64 score to 8
    f64s(&mut v, &[0.875]); // [56..64) results[0].hypothesis.score
    f64s(&mut v, &[1.0, 2.0, 3.0]); // [64..88) results[0].pose.pose.position x y z
    f64s(&mut v, &[0.0, 0.0, 0.6, 0.8]); // [88..120) results[0].pose.pose.orientation x y z w
    f64s(&mut v, &cov()); // [120..408) results[0].pose.covariance[36]
    f64s(&mut v, &[320.5, 240.25]); // [408..424) bbox.center.position x y
    f64s(&mut v, &[0.1]); // [424..432) bbox.center.theta
    f64s(&mut v, &[64.0, 48.0]); // [432..448) bbox.size_x, size_y
    u32le(&mut v, 3); // [448..452) id length, "42" + NUL
    v.extend_from_slice(b"42\0"); // [452..455)

    // detections[1]: empty strings and an empty sequence
    pad(&mut v, 1); // [455..456) align header.stamp.sec to 4
    i32le(&mut v, 5); // [456..460) header.stamp.sec
    u32le(&mut v, 6); // [460..464) header.stamp.nanosec
    u32le(&mut v, 1); // [464..468) header.frame_id length, "" + NUL
    v.push(0); // [468]
    pad(&mut v, 3); // [469..472)
    u32le(&mut v, 0); // [472..476) results count (no elements, so no alignment after it)
    pad(&mut v, 4); // [476..480) align bbox.center.position.x to 8
    f64s(&mut v, &[1.0, 2.0, -0.5, 3.0, 4.0]); // [480..520) bbox
    u32le(&mut v, 1); // [520..524) id length
    v.push(0); // [524]
    assert_eq!(at(&v), 525);

    let want = sample_det2d();
    assert_eq!(want.encode(Serialization::Cdr), v);
    assert_eq!(
        Detection2DArray::decode(Serialization::Cdr, &v).unwrap(),
        want
    );
    // A writer's trailing pad to 4 bytes is ignored.
    let mut padded = v.clone();
    pad(&mut padded, 3);
    assert_eq!(
        Detection2DArray::decode(Serialization::Cdr, &padded).unwrap(),
        want
    );
    // The stamp helper reads the leading header of these types too.
    assert_eq!(
        header_stamp_ns(Serialization::Cdr, &v).unwrap(),
        NS_PER_S + 2
    );
}

fn sample_det3d() -> Detection3DArray {
    Detection3DArray {
        header: header(-999_999_500, "map"), // -1 s + 500 ns
        detections: vec![Detection3D {
            header: header(7 * NS_PER_S + 8, "x"),
            results: vec![ObjectHypothesisWithPose {
                class_id: "person".into(),
                score: 0.5,
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: [4.0, 5.0, 6.0],
                        orientation: [0.0, 0.0, 0.0, 1.0],
                    },
                    covariance: cov(),
                },
            }],
            bbox: BoundingBox3D {
                center: Pose {
                    position: [4.5, 5.5, 6.5],
                    orientation: [0.5, 0.5, 0.5, 0.5],
                },
                size: [0.6, 0.7, 1.8],
            },
            id: String::new(),
        }],
    }
}

#[test]
fn detection3d_array_cdr_matches_hand_layout() {
    let mut v = CDR_LE.to_vec(); // encapsulation
    i32le(&mut v, -1); // [0..4) header.stamp.sec (a negative stamp: sec = floor)
    u32le(&mut v, 500); // [4..8) header.stamp.nanosec
    u32le(&mut v, 4); // [8..12) header.frame_id length, "map" + NUL
    v.extend_from_slice(b"map\0"); // [12..16)
    u32le(&mut v, 1); // [16..20) detections count
    i32le(&mut v, 7); // [20..24) detections[0].header.stamp.sec
    u32le(&mut v, 8); // [24..28) nanosec
    u32le(&mut v, 2); // [28..32) frame_id length, "x" + NUL
    v.extend_from_slice(b"x\0"); // [32..34)
    pad(&mut v, 2); // [34..36) align the results count to 4
    u32le(&mut v, 1); // [36..40) results count
    u32le(&mut v, 7); // [40..44) class_id length, "person" + NUL
    v.extend_from_slice(b"person\0"); // [44..51)
    pad(&mut v, 5); // [51..56) align the score to 8
    f64s(&mut v, &[0.5]); // [56..64) score
    f64s(&mut v, &[4.0, 5.0, 6.0, 0.0, 0.0, 0.0, 1.0]); // [64..120) pose.pose
    f64s(&mut v, &cov()); // [120..408) pose.covariance[36]
    f64s(&mut v, &[4.5, 5.5, 6.5]); // [408..432) bbox.center.position
    f64s(&mut v, &[0.5, 0.5, 0.5, 0.5]); // [432..464) bbox.center.orientation
    f64s(&mut v, &[0.6, 0.7, 1.8]); // [464..488) bbox.size (geometry_msgs/Vector3)
    u32le(&mut v, 1); // [488..492) id length, "" + NUL
    v.push(0); // [492]
    assert_eq!(at(&v), 493);

    let want = sample_det3d();
    assert_eq!(want.encode(Serialization::Cdr), v);
    assert_eq!(
        Detection3DArray::decode(Serialization::Cdr, &v).unwrap(),
        want
    );
    // (A nested message is not position independent: alone, detections[0] would start at offset
    // 0, not 20, and pad differently. The lone types are checked by the round trips.)
}

// Random messages.

pub(super) fn rand_string(rng: &mut Rng) -> String {
    const PIECES: [&str; 6] = ["a", "Z", "_", "/", "é", "名"];
    (0..rng.below(8))
        .map(|_| PIECES[rng.below(PIECES.len())])
        .collect()
}

/// A random nanosecond count of `[lo_s, hi_s)` seconds, exact to the nanosecond.
pub(super) fn rand_ns(rng: &mut Rng, lo_s: i64, hi_s: i64) -> i64 {
    let span = ((hi_s - lo_s) * NS_PER_S) as u64;
    lo_s * NS_PER_S + (rng.next_u64() % span) as i64
}

pub(super) fn rand_header(rng: &mut Rng, ser: Serialization) -> Header {
    let (seq, stamp_ns) = match ser {
        Serialization::Cdr => (0, rand_ns(rng, -(1 << 31), 1 << 31)),
        Serialization::Ros1 => (rng.next_u64() as u32, rand_ns(rng, 0, 1 << 32)),
    };
    Header {
        seq,
        stamp_ns,
        frame_id: rand_string(rng),
    }
}

pub(super) fn rand_f64s<const N: usize>(rng: &mut Rng) -> [f64; N] {
    std::array::from_fn(|_| rng.range(-1e4, 1e4))
}

pub(super) fn rand_f32s<const N: usize>(rng: &mut Rng) -> [f32; N] {
    std::array::from_fn(|_| rng.range(-2.0, 2.0) as f32)
}

pub(super) fn rand_bytes(rng: &mut Rng) -> Vec<u8> {
    (0..rng.below(12)).map(|_| rng.next_u64() as u8).collect()
}

pub(super) fn rand_pose(rng: &mut Rng) -> Pose {
    Pose {
        position: rand_f64s(rng),
        orientation: rand_f64s(rng),
    }
}

fn rand_results(rng: &mut Rng) -> Vec<ObjectHypothesisWithPose> {
    (0..rng.below(3))
        .map(|_| ObjectHypothesisWithPose {
            class_id: rand_string(rng),
            score: rng.unit(),
            pose: PoseWithCovariance {
                pose: rand_pose(rng),
                covariance: rand_f64s(rng),
            },
        })
        .collect()
}

fn rand_det2d(rng: &mut Rng, ser: Serialization) -> Detection2DArray {
    Detection2DArray {
        header: rand_header(rng, ser),
        detections: (0..rng.below(4))
            .map(|_| Detection2D {
                header: rand_header(rng, ser),
                results: rand_results(rng),
                bbox: BoundingBox2D {
                    center: rand_f64s(rng),
                    theta: rng.range(-3.2, 3.2),
                    size_x: rng.range(0.0, 1e3),
                    size_y: rng.range(0.0, 1e3),
                },
                id: rand_string(rng),
            })
            .collect(),
    }
}

fn rand_det3d(rng: &mut Rng, ser: Serialization) -> Detection3DArray {
    Detection3DArray {
        header: rand_header(rng, ser),
        detections: (0..rng.below(4))
            .map(|_| Detection3D {
                header: rand_header(rng, ser),
                results: rand_results(rng),
                bbox: BoundingBox3D {
                    center: rand_pose(rng),
                    size: rand_f64s(rng),
                },
                id: rand_string(rng),
            })
            .collect(),
    }
}

pub(super) fn round_trip<'a, M: RosMessage<'a> + PartialEq + std::fmt::Debug>(
    m: &M,
    ser: Serialization,
    bytes: &'a mut Vec<u8>,
) {
    *bytes = m.encode(ser);
    let back = M::decode(ser, bytes).unwrap();
    assert_eq!(&back, m, "{ser:?}");
}

#[test]
fn random_detections_round_trip_in_both_serialisations() {
    let mut rng = Rng(0x5EED_0FD3_7EC7);
    for ser in [Serialization::Cdr, Serialization::Ros1] {
        for _ in 0..300 {
            let d2 = rand_det2d(&mut rng, ser);
            round_trip(&d2, ser, &mut Vec::new());
            for d in &d2.detections {
                round_trip(d, ser, &mut Vec::new());
            }
            let d3 = rand_det3d(&mut rng, ser);
            round_trip(&d3, ser, &mut Vec::new());
            for d in &d3.detections {
                round_trip(d, ser, &mut Vec::new());
            }
        }
        round_trip(&Detection2DArray::default(), ser, &mut Vec::new());
        round_trip(&Detection3DArray::default(), ser, &mut Vec::new());
    }
}

#[test]
fn corrupt_counts_are_short_not_allocations() {
    // The detections count of an array with an empty frame id sits at [16..20) (after a pad).
    let mut v = Detection2DArray::default().encode(Serialization::Cdr);
    v[4 + 16..4 + 20].copy_from_slice(&u32::MAX.to_le_bytes());
    match Detection2DArray::decode(Serialization::Cdr, &v) {
        Err(MsgError::Short { field, .. }) => assert_eq!(field, "detections"),
        other => panic!("{other:?}"),
    }
    // A results count of 2^24 in a detection: short by far more than the bytes left.
    let mut v = Detection3D::default().encode(Serialization::Ros1);
    v[16..20].copy_from_slice(&0x0100_0000u32.to_le_bytes());
    match Detection3D::decode(Serialization::Ros1, &v) {
        Err(MsgError::Short { field, need, .. }) => {
            assert_eq!(field, "results");
            assert!(need > 0x0100_0000, "{need}");
        }
        other => panic!("{other:?}"),
    }
    // Invalid UTF-8 in a class id.
    let mut v = sample_det2d().encode(Serialization::Cdr);
    v[4 + 48] = 0xFF;
    match Detection2DArray::decode(Serialization::Cdr, &v) {
        Err(MsgError::Invalid(m)) => assert!(m.contains("class_id"), "{m}"),
        other => panic!("{other:?}"),
    }
}

/// Mutates each seed 2000 times (one to three mutations, splicing from any seed) and cuts it at
/// every length, decoding each with `decode_as`; returns how many decoded and how many were refused.
pub(super) fn mutate_seeds(
    rng: &mut Rng,
    ser: Serialization,
    seeds: &[(&str, Vec<u8>)],
    decode_as: fn(&str, Serialization, &[u8]) -> bool,
) -> (usize, usize) {
    let (mut decoded, mut refused) = (0usize, 0usize);
    for (name, valid) in seeds {
        assert!(decode_as(name, ser, valid), "{name} {ser:?}");
        for _ in 0..2_000 {
            let mut v = valid.clone();
            let other = &seeds[rng.below(seeds.len())].1;
            for _ in 0..1 + rng.below(3) {
                rotrack_testkit::mutate_bytes(&mut v, other, rng);
            }
            if decode_as(name, ser, &v) {
                decoded += 1;
            } else {
                refused += 1;
            }
        }
        // Every truncation is refused or read, never a panic.
        for cut in 0..valid.len() {
            let _ = decode_as(name, ser, &valid[..cut]);
        }
    }
    (decoded, refused)
}

/// Decodes `bytes` as the type `name`; true when it decoded.
fn decode_as(name: &str, ser: Serialization, bytes: &[u8]) -> bool {
    match name {
        "Detection2DArray" => Detection2DArray::decode(ser, bytes).is_ok(),
        "Detection2D" => Detection2D::decode(ser, bytes).is_ok(),
        "Detection3DArray" => Detection3DArray::decode(ser, bytes).is_ok(),
        "Detection3D" => Detection3D::decode(ser, bytes).is_ok(),
        other => panic!("no type {other}"),
    }
}

#[test]
fn mutated_detections_never_panic() {
    let mut rng = Rng(0xC0DE_CAFE_F00D);
    let (mut decoded, mut refused) = (0usize, 0usize);
    for ser in [Serialization::Cdr, Serialization::Ros1] {
        let mut d2 = sample_det2d();
        let mut d3 = sample_det3d();
        d2.detections[1].results = d2.detections[0].results.clone();
        d3.detections.push(d3.detections[0].clone());
        let seeds = [
            ("Detection2DArray", d2.encode(ser)),
            ("Detection2D", d2.detections[0].encode(ser)),
            ("Detection3DArray", d3.encode(ser)),
            ("Detection3D", d3.detections[0].encode(ser)),
        ];
        let (d, r) = mutate_seeds(&mut rng, ser, &seeds, decode_as);
        decoded += d;
        refused += r;
    }
    // Both outcomes happen: the mutations are neither all harmless nor all fatal.
    assert!(decoded > 1_000 && refused > 1_000, "{decoded} {refused}");
}

/// Checks a ROS 2 only type: its name, empty ROS 1 constants and a complete definition.
pub(super) fn assert_ros2_only<'a, M: RosMessage<'a>>(ros2_type: &str) {
    assert_eq!(M::ROS2_TYPE, ros2_type);
    assert!(M::ROS2_ONLY, "{ros2_type}");
    assert!(M::ROS1_TYPE.is_empty() && M::ROS1_MD5.is_empty() && M::ROS1_DEFINITION.is_empty());
    let pkg = ros2_type.split('/').next().unwrap();
    assert_definition_is_complete(M::ROS2_DEFINITION, pkg);
}

#[test]
fn detection_definitions_are_ros2_only_and_complete() {
    const { assert!(!Image::ROS2_ONLY && !TfMessage::ROS2_ONLY) };
    assert_ros2_only::<Detection2DArray>("vision_msgs/msg/Detection2DArray");
    assert_ros2_only::<Detection2D>("vision_msgs/msg/Detection2D");
    assert_ros2_only::<Detection3DArray>("vision_msgs/msg/Detection3DArray");
    assert_ros2_only::<Detection3D>("vision_msgs/msg/Detection3D");
    assert!(Detection2DArray::ROS2_DEFINITION.starts_with(concat!(
        "std_msgs/Header header\n",
        "Detection2D[] detections\n",
        "=====",
    )));
    assert!(Detection3D::ROS2_DEFINITION
        .contains("\nMSG: vision_msgs/ObjectHypothesis\nstring class_id\nfloat64 score\n"));
    assert!(Detection3D::ROS2_DEFINITION.contains("\nMSG: geometry_msgs/Quaternion\nfloat64 x 0\n"));
}

/// Every type a section of a `ros2msg` definition names has exactly one `MSG:` section, and every
/// section is used (names relative to the section's own package, as .msg files write them).
pub(super) fn assert_definition_is_complete(def: &str, top_pkg: &str) {
    const PRIMITIVES: [&str; 17] = [
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
        "uint32", "int64", "uint64", "string", "wstring", "time", "duration",
    ];
    let sep = concat!(sep!(), "MSG: ");
    let mut sections = vec![(
        top_pkg.to_string(),
        String::new(),
        def.split(sep).next().unwrap(),
    )];
    for s in def.split(sep).skip(1) {
        let (name, body) = s.split_once('\n').unwrap();
        let pkg = name.split('/').next().unwrap().to_string();
        sections.push((pkg, name.to_string(), body));
    }
    let declared: Vec<&str> = sections[1..].iter().map(|s| s.1.as_str()).collect();
    let mut used = std::collections::BTreeSet::new();
    for (pkg, _, body) in &sections {
        for line in body.lines() {
            let ty = line.split(' ').next().unwrap();
            let ty = ty.split('[').next().unwrap();
            if line.contains('=') || PRIMITIVES.contains(&ty) {
                continue;
            }
            let full = if ty.contains('/') {
                ty.to_string()
            } else {
                format!("{pkg}/{ty}")
            };
            assert_eq!(
                declared.iter().filter(|d| **d == full).count(),
                1,
                "{full} in {def}"
            );
            used.insert(full);
        }
    }
    assert_eq!(used.len(), declared.len(), "unused sections in {def}");
}

#[test]
fn dds_names_map_both_ways() {
    let cases = [
        ("sensor_msgs/msg/Image", "sensor_msgs::msg::dds_::Image_"),
        (
            "vision_msgs/msg/Detection2DArray",
            "vision_msgs::msg::dds_::Detection2DArray_",
        ),
        ("tf2_msgs/msg/TFMessage", "tf2_msgs::msg::dds_::TFMessage_"),
        ("std_msgs/msg/Float32", "std_msgs::msg::dds_::Float32_"),
    ];
    for (ros, dds) in cases {
        assert_eq!(dds_type_name(ros).as_deref(), Some(dds));
        assert_eq!(ros2_type_of_dds(dds).as_deref(), Some(ros));
    }
    for bad in [
        "sensor_msgs/Image",
        "sensor_msgs/srv/SetCameraInfo",
        "sensor_msgs/msg/Image/x",
        "/msg/Image",
        "sensor_msgs/msg/",
        "Sensor_msgs/msg/Image",
        "sensor__msgs/msg/Image",
        "sensor_msgs_/msg/Image",
        "sensor_msgs/msg/image",
        "sensor_msgs/msg/Image_",
        "sensor_msgs::msg::dds_::Image_",
        "",
    ] {
        assert_eq!(dds_type_name(bad), None, "{bad}");
    }
    for bad in [
        "sensor_msgs/msg/Image",
        "sensor_msgs::msg::dds_::Image",
        "sensor_msgs::msg::dds_::Image__",
        "sensor_msgs::msg::Image_",
        "::msg::dds_::Image_",
        "sensor_msgs::msg::dds_::_",
        "sensor_msgs::srv::dds_::SetCameraInfo_Request_",
        "a::b::msg::dds_::Image_",
        "sensor_msgs::msg::dds_::Ima::ge_",
        "",
    ] {
        assert_eq!(ros2_type_of_dds(bad), None, "{bad}");
    }
}
