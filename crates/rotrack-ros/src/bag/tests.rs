use super::*;
use crate::msgs::{Header, Image, Imu, RosMessage};

fn tmp_dir(name: &str) -> PathBuf {
    rotrack_testkit::scratch(&format!("bag-{name}"))
}

/// `(conn, time, bytes)` of every message written, in order.
type Written = Vec<(u32, u64, Vec<u8>)>;

/// A bag with an IMU topic and an image topic interleaved (5 IMU samples per image).
fn write_bag(path: &Path, images: usize, side: u32, threshold: Option<usize>) -> Written {
    let mut w = BagWriter::create(path).unwrap();
    if let Some(t) = threshold {
        w.set_chunk_threshold(t);
    }
    let imu = w
        .add_topic(
            "/camera/imu",
            Imu::ROS1_TYPE,
            Imu::ROS1_MD5,
            Imu::ROS1_DEFINITION,
        )
        .unwrap();
    let cam = w
        .add_topic(
            "/camera/color/image_raw",
            Image::ROS1_TYPE,
            Image::ROS1_MD5,
            Image::ROS1_DEFINITION,
        )
        .unwrap();
    let mut written = Vec::new();
    let t0 = 1_700_000_000 * NS_PER_S;
    let pixels: Vec<u8> = (0..side * side * 3).map(|i| (i % 251) as u8).collect();
    for i in 0..images {
        for k in 0..5u64 {
            let t = t0 + (i as u64 * 5 + k) * 6_666_667;
            let m = Imu {
                header: Header {
                    seq: (i * 5) as u32 + k as u32,
                    stamp_ns: t as i64 - 1_000,
                    frame_id: "imu".into(),
                },
                linear_acceleration: [0.0, -9.81, i as f64],
                ..Imu::default()
            };
            let bytes = m.encode(Serialization::Ros1);
            w.write(imu, t, &bytes).unwrap();
            written.push((imu, t, bytes));
        }
        let t = t0 + (i as u64 * 5 + 4) * 6_666_667 + 1;
        let mut data = pixels.clone();
        data[0] = i as u8;
        let m = Image {
            header: Header {
                seq: i as u32,
                stamp_ns: t as i64 - 5_000_000,
                frame_id: "cam".into(),
            },
            height: side,
            width: side,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: side * 3,
            data: &data,
        };
        let bytes = m.encode(Serialization::Ros1);
        w.write(cam, t, &bytes).unwrap();
        written.push((cam, t, bytes));
    }
    w.finish().unwrap();
    written
}

/// `(topic, index, log time, bytes)` of every message read.
type Read = Vec<(usize, u64, u64, Vec<u8>)>;

fn read_all(bag: &BagContainer) -> Result<Read> {
    let mut got = Vec::new();
    bag.for_each(&|_| true, &mut |m| {
        got.push((m.topic, m.index, m.log_time_ns, m.data.to_vec()));
        Ok(true)
    })?;
    Ok(got)
}

#[test]
fn written_bag_reads_back_identically() {
    let dir = tmp_dir("roundtrip");
    let path = dir.join("two.bag");
    // 277x277 rgb8 images (230 kB): the 1 MiB default threshold gives several chunks.
    let written = write_bag(&path, 14, 277, None);
    assert!(
        std::fs::read_dir(&dir).unwrap().count() == 1,
        "no temporary left"
    );
    let chunks = RosBag::new(&path).unwrap().get_chunk_count();
    assert!(chunks >= 3, "{chunks} chunks");

    let bag = BagContainer::open(&path).unwrap();
    assert_eq!(bag.format(), "ROS 1 bag");
    assert_eq!(bag.path(), path);
    let topics = bag.topics();
    assert_eq!(topics.len(), 2);
    assert_eq!(topics[0].name, "/camera/imu");
    assert_eq!(topics[0].msg_type, "sensor_msgs/Imu");
    assert_eq!(topics[0].count, 70);
    assert_eq!(topics[0].serialization, Some(Serialization::Ros1));
    assert_eq!(topics[1].name, "/camera/color/image_raw");
    assert_eq!(topics[1].base_type(), "sensor_msgs/Image");
    assert_eq!(topics[1].count, 14);

    let got = read_all(&bag).unwrap();
    assert_eq!(got.len(), written.len());
    let mut per_topic = [0u64; 2];
    for ((topic, index, time, data), (conn, wtime, wdata)) in got.iter().zip(&written) {
        assert_eq!(*topic, *conn as usize);
        assert_eq!(*index, per_topic[*topic]);
        per_topic[*topic] += 1;
        assert_eq!(time, wtime);
        assert_eq!(data, wdata);
    }
    // The payloads decode.
    let img = Image::decode(Serialization::Ros1, &got[5].3).unwrap();
    assert_eq!((img.width, img.data.len()), (277, 277 * 277 * 3));

    // Only the images, and stopping early.
    let mut seen = Vec::new();
    bag.for_each(&|t| t == 1, &mut |m| {
        seen.push((m.topic, m.index));
        Ok(m.index < 6)
    })
    .unwrap();
    assert_eq!(seen, (0..7).map(|i| (1, i)).collect::<Vec<_>>());
    // A visitor's error comes through.
    let err = bag
        .for_each(&|_| true, &mut |_| Err(Error::component("test", "stop")))
        .unwrap_err();
    assert!(err.to_string().contains("stop"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn small_threshold_and_empty_bags() {
    let dir = tmp_dir("small");
    let path = dir.join("small.bag");
    let written = write_bag(&path, 9, 4, Some(300));
    let bag = BagContainer::open(&path).unwrap();
    assert!(RosBag::new(&path).unwrap().get_chunk_count() >= 9);
    let got = read_all(&bag).unwrap();
    let flat: Vec<_> = got.iter().map(|g| (g.0 as u32, g.2, g.3.clone())).collect();
    assert_eq!(flat, written);
    // The IMU only: every chunk holds IMU samples, indices are 0..45.
    let mut idx = Vec::new();
    bag.for_each(&|t| t == 0, &mut |m| {
        idx.push(m.index);
        Ok(true)
    })
    .unwrap();
    assert_eq!(idx, (0..45).collect::<Vec<_>>());

    // No messages: a valid, empty bag, whose added topic is listed with count 0.
    let empty = dir.join("empty.bag");
    let mut w = BagWriter::create(&empty).unwrap();
    w.add_topic(
        "/t",
        "std_msgs/Float32",
        "73fcbf46b49191e672908e50842a83d4",
        "float32 data\n",
    )
    .unwrap();
    w.finish().unwrap();
    let bag = BagContainer::open(&empty).unwrap();
    assert_eq!(bag.topics().len(), 1);
    assert_eq!(bag.topics()[0].count, 0);
    assert!(read_all(&bag).unwrap().is_empty());

    // A writer dropped unfinished leaves nothing behind; bad inputs are refused.
    let gone = dir.join("gone.bag");
    let mut w = BagWriter::create(&gone).unwrap();
    assert!(w.add_topic("/t", "std_msgs/Float32", "xyz", "").is_err());
    let c = w.add_topic("/t", "a/B", &"0".repeat(32), "").unwrap();
    assert!(w.write(c + 1, 0, b"").is_err());
    assert!(w.write(c, u64::MAX, b"").is_err());
    w.write(c, 5, b"abc").unwrap();
    drop(w);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn written_layout_matches_the_format() {
    use rosbag::record_types::Compression;
    let dir = tmp_dir("layout");
    let path = dir.join("layout.bag");
    let written = write_bag(&path, 4, 5, Some(400));
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.starts_with(MAGIC));
    // The bag header record fills exactly 4096 bytes: the first chunk starts at 13 + 4096.
    let hl = u32::from_le_bytes(bytes[13..17].try_into().unwrap()) as usize;
    let dl = u32::from_le_bytes(bytes[17 + hl..21 + hl].try_into().unwrap()) as usize;
    assert_eq!(8 + hl + dl, BAG_HEADER_LEN);
    let bag = RosBag::new(&path).unwrap();
    assert_eq!(bag.get_conn_count(), 2);
    let mut first_chunk = None;
    for rec in bag.index_records() {
        if let IndexRecord::ChunkInfo(ci) = rec.unwrap() {
            first_chunk.get_or_insert(ci.chunk_pos);
            assert!(ci.start_time <= ci.end_time);
        }
    }
    assert_eq!(first_chunk, Some(13 + BAG_HEADER_LEN as u64));
    // Every index data record after a chunk points at a message record of its connection
    // with the same time; together they cover every message once.
    let mut indexed = 0;
    let mut last_chunk = None;
    for rec in bag.chunk_records() {
        match rec.unwrap() {
            ChunkRecord::Chunk(c) => {
                assert!(matches!(c.compression, Compression::None));
                last_chunk = Some(c);
            }
            ChunkRecord::IndexData(ix) => {
                let chunk = last_chunk.as_ref().unwrap();
                for e in ix.entries() {
                    let mut it = chunk.messages();
                    it.seek(e.offset).unwrap();
                    match it.next().unwrap().unwrap() {
                        MessageRecord::MessageData(m) => {
                            assert_eq!((m.conn_id, m.time), (ix.conn_id, e.time));
                            indexed += 1;
                        }
                        MessageRecord::Connection(_) => panic!("offset at a connection"),
                    }
                }
            }
        }
    }
    assert_eq!(indexed, written.len());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Sets the bag header's `index_pos` (at a fixed offset in what BagWriter writes).
fn set_index_pos(bytes: &mut [u8], value: u64) {
    let at = find(bytes, b"index_pos=").unwrap() + 10;
    bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Opens and reads `bytes` as a bag at `path`; the error text, if any.
fn try_bag(path: &Path, bytes: &[u8]) -> Option<String> {
    std::fs::write(path, bytes).unwrap();
    match BagContainer::open(path).and_then(|b| read_all(&b)) {
        Ok(_) => None,
        Err(e) => Some(e.to_string()),
    }
}

#[test]
fn truncated_and_corrupt_bags_are_refused_naming_the_file() {
    let dir = tmp_dir("broken");
    let good = dir.join("good.bag");
    write_bag(&good, 4, 4, Some(200));
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.join("bad.bag");
    let name = bad.display().to_string();
    let mut cuts = vec![0, 5, 13, 20, 100, 4108, 4109, 4150, bytes.len() - 1];
    cuts.extend((1..8).map(|k| bytes.len() * k / 8));
    for cut in cuts {
        let err = try_bag(&bad, &bytes[..cut]).unwrap_or_else(|| panic!("cut at {cut} read"));
        assert!(err.contains(&name), "cut at {cut}: {err}");
    }

    // An unindexed bag (as an interrupted `rosbag record` leaves it).
    let mut v = bytes.clone();
    set_index_pos(&mut v, 0);
    let err = try_bag(&bad, &v).unwrap();
    assert!(
        err.contains("rosbag reindex") && err.contains(&name),
        "{err}"
    );
    // An index position past the end.
    set_index_pos(&mut v, bytes.len() as u64 + 10);
    assert!(try_bag(&bad, &v).unwrap().contains("outside"));

    // A flipped byte in a chunk record header, in a message data record header, and in a
    // connection record header: `open` or `for_each` refuses it.
    for needle in [&b"compression=none"[..], b"op=\x02", b"op=\x07", b"size="] {
        let at = find(&bytes, needle).unwrap();
        let mut v = bytes.clone();
        v[at + 1] ^= 0x20;
        let err = try_bag(&bad, &v)
            .unwrap_or_else(|| panic!("flip in {:?} read", String::from_utf8_lossy(needle)));
        assert!(err.contains(&name), "{err}");
    }
    // A length in a record header set to 0xFFFFFFFF.
    let at = find(&bytes, b"compression=none").unwrap() - 4;
    let mut v = bytes.clone();
    v[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(try_bag(&bad, &v).unwrap().contains(&name));
    // A chunk rewritten as lz4 claiming ~4 GiB decompressed is refused before rosbag
    // allocates that much (a one-chunk bag, so only the index position moves).
    let one = dir.join("one.bag");
    write_bag(&one, 1, 2, None);
    let mut v = std::fs::read(&one).unwrap();
    claim_lz4_chunk(&mut v, 0xFFFF_FFF0);
    let err = try_bag(&bad, &v).unwrap();
    assert!(err.contains("compressed chunk claiming"), "{err}");
    // Not a bag at all.
    assert!(try_bag(&bad, b"hello").unwrap().contains("ROSBAG"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mutated_bags_never_panic() {
    let dir = tmp_dir("mutated");
    let good = dir.join("good.bag");
    write_bag(&good, 3, 3, Some(150));
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.join("m.bag");
    let mut rng = rotrack_testkit::Lcg(0x2545_F491_4F6C_DD1D);
    let mut rnd = |n: usize| rng.below(n);
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..300 {
        let mut v = bytes.clone();
        for _ in 0..1 + rnd(3) {
            // Mostly outside the bag header's padding, where the structure is.
            let at = if rnd(4) == 0 {
                rnd(v.len())
            } else {
                let lo = (13 + BAG_HEADER_LEN).min(v.len());
                lo + rnd(v.len() - lo)
            };
            match rnd(5) {
                0 => v.truncate(at),
                1 => v.insert(at, rnd(256) as u8),
                2 if at + 4 <= v.len() => v[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes()),
                3 => {
                    if at < v.len() {
                        v[at] = rnd(256) as u8
                    }
                }
                _ => {
                    if at < v.len() {
                        v[at] ^= 1 << rnd(8)
                    }
                }
            }
        }
        match try_bag(&bad, &v) {
            None => ok += 1,
            Some(e) => {
                assert!(e.contains(&bad.display().to_string()), "{e}");
                refused += 1
            }
        }
    }
    eprintln!("mutated bags: {ok} read, {refused} refused");
    assert!(refused > 100, "{ok} read, {refused} refused");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The offsets of every `u32` length a bag's reader trusts: each record's header and data lengths
/// and its header fields' lengths (top level and inside uncompressed chunks), and the `size` and
/// `count` fields (a chunk's size, index counts).
fn bag_length_fields(bytes: &[u8]) -> Vec<usize> {
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let mut out = Vec::new();
    let walk =
        |start: usize, end: usize, out: &mut Vec<usize>, chunks: &mut Vec<(usize, usize)>| {
            let mut pos = start;
            while pos + 8 <= end {
                let hl = u32_at(pos);
                out.push(pos);
                let mut f = pos + 4;
                let mut op = 0;
                while f + 4 <= pos + 4 + hl {
                    let fl = u32_at(f);
                    out.push(f);
                    let field = &bytes[f + 4..f + 4 + fl];
                    if field.starts_with(b"op=") {
                        op = field[3];
                    }
                    if field.starts_with(b"size=") || field.starts_with(b"count=") {
                        let eq = field.iter().position(|&b| b == b'=').unwrap();
                        out.push(f + 4 + eq + 1);
                    }
                    f += 4 + fl;
                }
                let dl_at = pos + 4 + hl;
                out.push(dl_at);
                let dl = u32_at(dl_at);
                if op == OP_CHUNK {
                    chunks.push((dl_at + 4, dl_at + 4 + dl));
                }
                pos = dl_at + 4 + dl;
            }
        };
    let mut chunks = Vec::new();
    walk(MAGIC.len(), bytes.len(), &mut out, &mut chunks);
    let mut inner = Vec::new();
    for (s, e) in chunks {
        walk(s, e, &mut out, &mut inner);
    }
    out.sort_unstable();
    out.dedup();
    out
}

#[test]
fn every_length_field_mutated_is_ok_or_an_error_never_a_panic() {
    use std::panic::{catch_unwind, AssertUnwindSafe};
    let dir = tmp_dir("lengths");
    let good = dir.join("good.bag");
    write_bag(&good, 1, 2, Some(150));
    let bytes = std::fs::read(&good).unwrap();
    let fields = bag_length_fields(&bytes);
    eprintln!("{} length fields", fields.len());
    assert!(fields.len() > 100, "{} length fields", fields.len());
    let bad = dir.join("m.bag");
    let name = bad.display().to_string();
    let size = bytes.len() as u32;
    let (mut panicked, mut refused) = (Vec::new(), 0);
    for &at in &fields {
        for value in [0, 3, size + 1, u32::MAX] {
            let mut v = bytes.clone();
            v[at..at + 4].copy_from_slice(&value.to_le_bytes());
            match catch_unwind(AssertUnwindSafe(|| try_bag(&bad, &v))) {
                Ok(Some(e)) => {
                    assert!(e.contains(&name), "{e}");
                    refused += 1;
                }
                Ok(None) => {}
                Err(_) => panicked.push(format!("field at {at} = {value}")),
            }
        }
    }
    assert!(panicked.is_empty(), "panicked: {panicked:?}");
    assert!(refused > fields.len(), "{refused} refused");
    // A few through the frame source.
    for &at in fields.iter().step_by(7) {
        let mut v = bytes.clone();
        v[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        std::fs::write(&bad, &v).unwrap();
        let r = catch_unwind(AssertUnwindSafe(|| {
            crate::files::open_recording(&bad, &crate::topics::SourceOptions::default())
                .map(|_| ())
                .map_err(|e| e.to_string())
        }));
        match r {
            Ok(Err(e)) => assert!(e.contains(&name), "{e}"),
            Ok(Ok(())) => {}
            Err(_) => panic!("field at {at} = u32::MAX panicked in open_recording"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Rewrites the chunk header of a one-chunk bag (`v`) as an lz4 chunk claiming `size` bytes
/// decompressed (only the index position moves); returns the chunk's data length.
fn claim_lz4_chunk(v: &mut Vec<u8>, size: u32) -> u32 {
    let at = 13 + BAG_HEADER_LEN;
    let hl = u32::from_le_bytes(v[at..at + 4].try_into().unwrap()) as usize;
    let data_len = u32::from_le_bytes(v[at + 4 + hl..at + 8 + hl].try_into().unwrap());
    let mut header = Vec::new();
    field(&mut header, "op", &[OP_CHUNK]);
    field(&mut header, "compression", b"lz4");
    field(&mut header, "size", &size.to_le_bytes());
    let mut rec = (header.len() as u32).to_le_bytes().to_vec();
    rec.extend_from_slice(&header);
    let shift = (4 + hl) - rec.len();
    v.splice(at..at + 4 + hl, rec);
    let old = find(v, b"index_pos=").unwrap() + 10;
    let old = u64::from_le_bytes(v[old..old + 8].try_into().unwrap());
    set_index_pos(v, old - shift as u64);
    data_len
}

#[test]
fn an_lz4_chunk_claiming_more_than_lz4_can_hold_is_refused_before_allocating() {
    let dir = tmp_dir("lz4-ratio");
    let one = dir.join("one.bag");
    write_bag(&one, 1, 2, None);
    let mut v = std::fs::read(&one).unwrap();
    // 100 MB from a few hundred bytes: under the 1 GiB cap, but past lz4's ratio of 255.
    let data_len = claim_lz4_chunk(&mut v, 100_000_000);
    let bad = dir.join("ratio.bag");
    let err = try_bag(&bad, &v).unwrap();
    assert!(
        err.contains("compressed chunk claiming 100000000 bytes")
            && err.contains(&format!("{data_len}"))
            && err.contains("ratio.bag"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
