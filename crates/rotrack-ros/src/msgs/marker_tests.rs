//! Tests of the ROS 2 visualization_msgs Marker and MarkerArray.

use super::vision_tests::{
    assert_ros2_only, at, f32s, f64s, header, i32le, mutate_seeds, pad, rand_bytes, rand_f32s,
    rand_f64s, rand_header, rand_ns, rand_pose, rand_string, round_trip, u32le, CDR_LE,
};
use super::*;
use crate::container::Serialization;
use crate::msgs::wire::NS_PER_S;
use rotrack_testkit::Lcg as Rng;

fn sample_markers() -> MarkerArray {
    MarkerArray {
        markers: vec![
            Marker {
                header: header(10 * NS_PER_S + 11, "map"),
                ns: "ab".into(),
                id: 5,
                kind: Marker::SPHERE,
                action: Marker::ADD,
                pose: Pose {
                    position: [1.0, -2.0, 3.0],
                    orientation: [0.0, 0.0, 0.0, 1.0],
                },
                scale: [0.1, 0.2, 0.3],
                color: [1.0, 0.5, 0.25, 0.75],
                lifetime_ns: -1_500_000_000,
                frame_locked: true,
                points: vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
                colors: vec![[0.0, 1.0, 0.0, 1.0]],
                texture_resource: "embedded://tex".into(),
                texture: MarkerTexture {
                    header: header(12 * NS_PER_S, "cam"),
                    format: "png".into(),
                    data: vec![0x89, b'P', b'N'],
                },
                uv_coordinates: vec![[0.0, 0.5], [1.0, 0.25]],
                text: "hi".into(),
                mesh_resource: String::new(),
                mesh_file: MeshFile {
                    filename: "m.stl".into(),
                    data: vec![7, 8],
                },
                mesh_use_embedded_materials: true,
            },
            Marker {
                id: -1,
                kind: Marker::TEXT_VIEW_FACING,
                action: Marker::DELETEALL,
                ..Marker::default()
            },
        ],
    }
}

#[test]
fn marker_array_cdr_matches_hand_layout() {
    let mut v = CDR_LE.to_vec(); // encapsulation
    u32le(&mut v, 2); // [0..4) markers count

    // markers[0]
    i32le(&mut v, 10); // [4..8) header.stamp.sec
    u32le(&mut v, 11); // [8..12) header.stamp.nanosec
    u32le(&mut v, 4); // [12..16) header.frame_id length, "map" + NUL
    v.extend_from_slice(b"map\0"); // [16..20)
    u32le(&mut v, 3); // [20..24) ns length, "ab" + NUL
    v.extend_from_slice(b"ab\0"); // [24..27)
    pad(&mut v, 1); // [27..28) align id to 4
    i32le(&mut v, 5); // [28..32) id
    i32le(&mut v, 2); // [32..36) type = SPHERE
    i32le(&mut v, 0); // [36..40) action = ADD
    f64s(&mut v, &[1.0, -2.0, 3.0]); // [40..64) pose.position (40 is 8-aligned: no pad)
    f64s(&mut v, &[0.0, 0.0, 0.0, 1.0]); // [64..96) pose.orientation
    f64s(&mut v, &[0.1, 0.2, 0.3]); // [96..120) scale
    f32s(&mut v, &[1.0, 0.5, 0.25, 0.75]); // [120..136) color r g b a (float32)
    i32le(&mut v, -2); // [136..140) lifetime.sec: -1.5 s = -2 s + 0.5 s
    u32le(&mut v, 500_000_000); // [140..144) lifetime.nanosec
    v.push(1); // [144] frame_locked
    pad(&mut v, 3); // [145..148) align the points count to 4
    u32le(&mut v, 2); // [148..152) points count
    assert_eq!(at(&v), 152); // 8-aligned: the first float64 needs no pad
    f64s(&mut v, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]); // [152..200) points
    u32le(&mut v, 1); // [200..204) colors count
    f32s(&mut v, &[0.0, 1.0, 0.0, 1.0]); // [204..220) colors[0]
    u32le(&mut v, 15); // [220..224) texture_resource length, "embedded://tex" + NUL
    v.extend_from_slice(b"embedded://tex\0"); // [224..239)
    pad(&mut v, 1); // [239..240)
    i32le(&mut v, 12); // [240..244) texture.header.stamp.sec
    u32le(&mut v, 0); // [244..248) texture.header.stamp.nanosec
    u32le(&mut v, 4); // [248..252) texture.header.frame_id length
    v.extend_from_slice(b"cam\0"); // [252..256)
    u32le(&mut v, 4); // [256..260) texture.format length, "png" + NUL
    v.extend_from_slice(b"png\0"); // [260..264)
    u32le(&mut v, 3); // [264..268) texture.data count
    v.extend_from_slice(&[0x89, b'P', b'N']); // [268..271)
    pad(&mut v, 1); // [271..272) align the uv_coordinates count
    u32le(&mut v, 2); // [272..276) uv_coordinates count
    f32s(&mut v, &[0.0, 0.5, 1.0, 0.25]); // [276..292) u v, u v (float32)
    u32le(&mut v, 3); // [292..296) text length, "hi" + NUL
    v.extend_from_slice(b"hi\0"); // [296..299)
    pad(&mut v, 1); // [299..300)
    u32le(&mut v, 1); // [300..304) mesh_resource length, "" + NUL
    v.push(0); // [304]
    pad(&mut v, 3); // [305..308)
    u32le(&mut v, 6); // [308..312) mesh_file.filename length, "m.stl" + NUL
    v.extend_from_slice(b"m.stl\0"); // [312..318)
    pad(&mut v, 2); // [318..320)
    u32le(&mut v, 2); // [320..324) mesh_file.data count
    v.extend_from_slice(&[7, 8]); // [324..326)
    v.push(1); // [326] mesh_use_embedded_materials
    assert_eq!(at(&v), 327);

    // markers[1]: the defaults but id, type and action
    pad(&mut v, 1); // [327..328) the bool above is followed by an int32: align to 4
    i32le(&mut v, 0); // [328..332) header.stamp.sec
    u32le(&mut v, 0); // [332..336) header.stamp.nanosec
    u32le(&mut v, 1); // [336..340) header.frame_id length
    v.push(0); // [340]
    pad(&mut v, 3); // [341..344)
    u32le(&mut v, 1); // [344..348) ns length
    v.push(0); // [348]
    pad(&mut v, 3); // [349..352)
    i32le(&mut v, -1); // [352..356) id
    i32le(&mut v, 9); // [356..360) type = TEXT_VIEW_FACING
    i32le(&mut v, 3); // [360..364) action = DELETEALL
    pad(&mut v, 4); // [364..368) align pose.position.x to 8
    f64s(&mut v, &[0.0; 10]); // [368..448) pose (7), scale (3)
    f32s(&mut v, &[0.0; 4]); // [448..464) color
    i32le(&mut v, 0); // [464..468) lifetime.sec
    u32le(&mut v, 0); // [468..472) lifetime.nanosec
    v.push(0); // [472] frame_locked
    pad(&mut v, 3); // [473..476)
    u32le(&mut v, 0); // [476..480) points count
    u32le(&mut v, 0); // [480..484) colors count
    u32le(&mut v, 1); // [484..488) texture_resource length
    v.push(0); // [488]
    pad(&mut v, 3); // [489..492)
    i32le(&mut v, 0); // [492..496) texture.header.stamp.sec
    u32le(&mut v, 0); // [496..500) texture.header.stamp.nanosec
    u32le(&mut v, 1); // [500..504) texture.header.frame_id length
    v.push(0); // [504]
    pad(&mut v, 3); // [505..508)
    u32le(&mut v, 1); // [508..512) texture.format length
    v.push(0); // [512]
    pad(&mut v, 3); // [513..516)
    u32le(&mut v, 0); // [516..520) texture.data count
    u32le(&mut v, 0); // [520..524) uv_coordinates count
    u32le(&mut v, 1); // [524..528) text length
    v.push(0); // [528]
    pad(&mut v, 3); // [529..532)
    u32le(&mut v, 1); // [532..536) mesh_resource length
    v.push(0); // [536]
    pad(&mut v, 3); // [537..540)
    u32le(&mut v, 1); // [540..544) mesh_file.filename length
    v.push(0); // [544]
    pad(&mut v, 3); // [545..548)
    u32le(&mut v, 0); // [548..552) mesh_file.data count
    v.push(0); // [552] mesh_use_embedded_materials
    assert_eq!(at(&v), 553);

    let want = sample_markers();
    assert_eq!(want.encode(Serialization::Cdr), v);
    assert_eq!(MarkerArray::decode(Serialization::Cdr, &v).unwrap(), want);
}

#[test]
fn marker_ros1_rules_are_packed_with_a_seq() {
    // Not a ROS 1 visualization_msgs layout: the ROS 2 fields under ROS 1 rules.
    let m = Marker {
        header: Header {
            seq: 9,
            stamp_ns: 2 * NS_PER_S + 1,
            frame_id: "f".into(),
        },
        ns: "n".into(),
        id: 1,
        kind: Marker::CUBE,
        frame_locked: true,
        points: vec![[1.0, 2.0, 3.0]],
        lifetime_ns: 3 * NS_PER_S + 4,
        ..Marker::default()
    };
    let mut v = Vec::new();
    u32le(&mut v, 9); // header.seq
    u32le(&mut v, 2); // header.stamp.secs
    u32le(&mut v, 1); // header.stamp.nsecs
    u32le(&mut v, 1); // frame_id length, no NUL
    v.push(b'f');
    u32le(&mut v, 1); // ns length
    v.push(b'n');
    i32le(&mut v, 1); // id
    i32le(&mut v, 1); // type
    i32le(&mut v, 0); // action
    f64s(&mut v, &[0.0; 10]); // pose, scale (packed: no padding anywhere)
    f32s(&mut v, &[0.0; 4]); // color
    i32le(&mut v, 3); // lifetime.sec
    u32le(&mut v, 4); // lifetime.nanosec
    v.push(1); // frame_locked
    u32le(&mut v, 1); // points count
    f64s(&mut v, &[1.0, 2.0, 3.0]);
    u32le(&mut v, 0); // colors count
    u32le(&mut v, 0); // texture_resource length
    u32le(&mut v, 0); // texture.header.seq
    u32le(&mut v, 0); // texture.header.stamp.secs
    u32le(&mut v, 0); // texture.header.stamp.nsecs
    u32le(&mut v, 0); // texture.header.frame_id length
    u32le(&mut v, 0); // texture.format length
    u32le(&mut v, 0); // texture.data count
    u32le(&mut v, 0); // uv_coordinates count
    u32le(&mut v, 0); // text length
    u32le(&mut v, 0); // mesh_resource length
    u32le(&mut v, 0); // mesh_file.filename length
    u32le(&mut v, 0); // mesh_file.data count
    v.push(0); // mesh_use_embedded_materials
    assert_eq!(m.encode(Serialization::Ros1), v);
    assert_eq!(Marker::decode(Serialization::Ros1, &v).unwrap(), m);
}

fn rand_markers(rng: &mut Rng, ser: Serialization) -> MarkerArray {
    MarkerArray {
        markers: (0..rng.below(4))
            .map(|_| Marker {
                header: rand_header(rng, ser),
                ns: rand_string(rng),
                id: rng.next_u64() as i32,
                kind: rng.below(13) as i32,
                action: rng.below(4) as i32,
                pose: rand_pose(rng),
                scale: rand_f64s(rng),
                color: rand_f32s(rng),
                // Any duration within ±2^31 s survives, in both serialisations.
                lifetime_ns: rand_ns(rng, -(1 << 31), 1 << 31),
                frame_locked: rng.below(2) == 1,
                points: (0..rng.below(4)).map(|_| rand_f64s(rng)).collect(),
                colors: (0..rng.below(4)).map(|_| rand_f32s(rng)).collect(),
                texture_resource: rand_string(rng),
                texture: MarkerTexture {
                    header: rand_header(rng, ser),
                    format: rand_string(rng),
                    data: rand_bytes(rng),
                },
                uv_coordinates: (0..rng.below(4)).map(|_| rand_f32s(rng)).collect(),
                text: rand_string(rng),
                mesh_resource: rand_string(rng),
                mesh_file: MeshFile {
                    filename: rand_string(rng),
                    data: rand_bytes(rng),
                },
                mesh_use_embedded_materials: rng.below(2) == 1,
            })
            .collect(),
    }
}

#[test]
fn random_markers_round_trip_in_both_serialisations() {
    let mut rng = Rng(0x3A7C_E15E_ED00);
    for ser in [Serialization::Cdr, Serialization::Ros1] {
        for _ in 0..300 {
            let m = rand_markers(&mut rng, ser);
            round_trip(&m, ser, &mut Vec::new());
            for one in &m.markers {
                round_trip(one, ser, &mut Vec::new());
            }
        }
        round_trip(&MarkerArray::default(), ser, &mut Vec::new());
        round_trip(&Marker::default(), ser, &mut Vec::new());
    }
}

#[test]
fn durations_are_exact_in_range_and_saturate_beyond() {
    let lifetime = |ns: i64, ser: Serialization| {
        let m = Marker {
            lifetime_ns: ns,
            ..Marker::default()
        };
        Marker::decode(ser, &m.encode(ser)).unwrap().lifetime_ns
    };
    let max = i64::from(i32::MAX) * NS_PER_S + 999_999_999;
    let min = i64::from(i32::MIN) * NS_PER_S;
    for ser in [Serialization::Cdr, Serialization::Ros1] {
        for ns in [0, 1, -1, NS_PER_S - 1, -NS_PER_S, -NS_PER_S - 1, max, min] {
            assert_eq!(lifetime(ns, ser), ns, "{ns} {ser:?}");
        }
        assert_eq!(lifetime(max + 1, ser), max);
        assert_eq!(lifetime(i64::MAX, ser), max);
        assert_eq!(lifetime(min - 1, ser), min);
        assert_eq!(lifetime(i64::MIN, ser), min);
    }
    // A nanosec past 10^9 (outside the definition's range) is taken as it is.
    let mut v = Marker::default().encode(Serialization::Ros1);
    let at = 16 + 4 + 12 + 80 + 16; // header, ns, id type action, pose scale, color
    v[at..at + 4].copy_from_slice(&1i32.to_le_bytes());
    v[at + 4..at + 8].copy_from_slice(&u32::MAX.to_le_bytes());
    let m = Marker::decode(Serialization::Ros1, &v).unwrap();
    assert_eq!(m.lifetime_ns, NS_PER_S + i64::from(u32::MAX));
}

#[test]
fn a_corrupt_marker_count_is_short_not_an_allocation() {
    let mut v = MarkerArray::default().encode(Serialization::Cdr);
    v[4..8].copy_from_slice(&0x0100_0000u32.to_le_bytes());
    match MarkerArray::decode(Serialization::Cdr, &v) {
        Err(MsgError::Short { field, need, .. }) => {
            assert_eq!(field, "markers");
            assert!(need > 0x0100_0000, "{need}");
        }
        other => panic!("{other:?}"),
    }
}

/// Decodes `bytes` as the type `name`; true when it decoded.
fn decode_as(name: &str, ser: Serialization, bytes: &[u8]) -> bool {
    match name {
        "MarkerArray" => MarkerArray::decode(ser, bytes).is_ok(),
        "Marker" => Marker::decode(ser, bytes).is_ok(),
        other => panic!("no type {other}"),
    }
}

#[test]
fn mutated_markers_never_panic() {
    let mut rng = Rng(0xBADC_0FFE_E0DD);
    let (mut decoded, mut refused) = (0usize, 0usize);
    for ser in [Serialization::Cdr, Serialization::Ros1] {
        let mut m = sample_markers();
        m.markers[1].points = vec![[0.5; 3]; 3];
        m.markers[1].uv_coordinates = vec![[0.5; 2]; 3];
        let seeds = [
            ("MarkerArray", m.encode(ser)),
            ("Marker", m.markers[0].encode(ser)),
            ("Marker", m.markers[1].encode(ser)),
        ];
        let (d, r) = mutate_seeds(&mut rng, ser, &seeds, decode_as);
        decoded += d;
        refused += r;
    }
    assert!(decoded > 1_000 && refused > 1_000, "{decoded} {refused}");
}

#[test]
fn marker_definitions_and_constants() {
    assert_ros2_only::<MarkerArray>("visualization_msgs/msg/MarkerArray");
    assert_ros2_only::<Marker>("visualization_msgs/msg/Marker");
    assert!(Marker::ROS2_DEFINITION.contains("\nint32 DELETEALL=3\nstd_msgs/Header header\n"));
    assert!(MarkerArray::ROS2_DEFINITION.starts_with(concat!(
        "Marker[] markers\n",
        sep!(),
        "MSG: visualization_msgs/Marker\nint32 ARROW=0\n"
    )));
    assert_eq!(
        (
            Marker::SPHERE,
            Marker::TEXT_VIEW_FACING,
            Marker::ADD,
            Marker::DELETE,
            Marker::DELETEALL
        ),
        (2, 9, 0, 2, 3)
    );
    assert_eq!((Marker::MODIFY, Marker::ARROW_STRIP), (Marker::ADD, 12));
}
