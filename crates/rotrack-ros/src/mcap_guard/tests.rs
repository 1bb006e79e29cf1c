use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use super::*;
use crate::container::Container;
use crate::files::open_recording;
use crate::mcap_file::{ChunkCompression, McapContainer, McapWriter};
use crate::topics::SourceOptions;
use rotrack_source::FrameSource;

fn scratch(name: &str) -> PathBuf {
    rotrack_testkit::scratch(&format!("guard-{name}"))
}

/// The bytes of a small MCAP written by [`McapWriter`]: two topics, a few messages in one chunk.
fn small_mcap(dir: &Path, compression: ChunkCompression) -> Vec<u8> {
    let p = dir.join(format!("seed-{compression:?}.mcap"));
    let mut w = McapWriter::create(&p, compression).unwrap();
    let a = w
        .add_topic("/a", "std_msgs/msg/String", "string data")
        .unwrap();
    let b = w
        .add_topic("/b", "std_msgs/msg/String", "string data")
        .unwrap();
    for i in 0..6u64 {
        w.write(if i % 2 == 0 { a } else { b }, 100 + i, &[i as u8; 24])
            .unwrap();
    }
    w.finish().unwrap();
    std::fs::read(&p).unwrap()
}

/// Opens `bytes` as an MCAP and reads every message: the error text, if any.
fn open_and_read(path: &Path, bytes: &[u8]) -> Option<String> {
    std::fs::write(path, bytes).unwrap();
    let r = McapContainer::open(path).and_then(|c| c.for_each(&|_| true, &mut |_| Ok(true)));
    r.err().map(|e| e.to_string())
}

/// The offsets of the length fields of every record (top level and inside uncompressed chunks).
fn length_fields(bytes: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push(pos + 1);
        if bytes[pos] == 0x06 {
            // A chunk: its records follow its header (compression "" only).
            let body = pos + 9;
            let clen = u32::from_le_bytes(bytes[body + 28..body + 32].try_into().unwrap());
            let records = body + 32 + clen as usize + 8;
            if clen == 0 {
                let end = pos + 9 + len;
                let mut q = records;
                while q + 9 <= end {
                    out.push(q + 1);
                    q += 9 + u64::from_le_bytes(bytes[q + 1..q + 9].try_into().unwrap()) as usize;
                }
            }
        }
        if bytes[pos] == 0x02 {
            break;
        }
        pos += 9 + len;
    }
    out
}

#[test]
fn the_17_byte_file_is_an_error_naming_the_offset() {
    let dir = scratch("17");
    let p = dir.join("tiny.mcap");
    let mut bytes = b"\x89MCAP0\r\n\x01".to_vec();
    bytes.extend_from_slice(&u64::MAX.to_le_bytes());
    assert_eq!(bytes.len(), 17);
    let e = catch_unwind(|| open_and_read(&p, &bytes))
        .expect("the 17-byte file panicked")
        .expect("the 17-byte file was read");
    assert!(e.contains("tiny.mcap") && e.contains("byte 8"), "{e}");
    let e = open_recording(&p, &SourceOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("tiny.mcap") && e.contains("byte 8"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_length_field_mutated_is_ok_or_an_error_never_a_panic() {
    let dir = scratch("lengths");
    let p = dir.join("m.mcap");
    let mut checked = 0;
    let mut panicked = Vec::new();
    for compression in [ChunkCompression::None, ChunkCompression::Lz4] {
        let bytes = small_mcap(&dir, compression);
        let fields = length_fields(&bytes);
        assert!(
            fields.len() > 8,
            "{compression:?}: {} records",
            fields.len()
        );
        let size = bytes.len() as u64;
        for &at in &fields {
            for value in [0, 3, size + 1, u64::MAX] {
                let mut v = bytes.clone();
                v[at..at + 8].copy_from_slice(&value.to_le_bytes());
                checked += 1;
                match catch_unwind(AssertUnwindSafe(|| open_and_read(&p, &v))) {
                    Ok(Some(e)) => assert!(e.contains("m.mcap"), "{e}"),
                    Ok(None) => {}
                    Err(_) => panicked.push(format!("{compression:?} field at {at} = {value}")),
                }
            }
        }
    }
    assert!(panicked.is_empty(), "panicked: {panicked:?}");
    assert!(checked > 60, "{checked}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_length_past_the_end_is_refused_with_its_offset_before_the_crate_reads_it() {
    let dir = scratch("past");
    let bytes = small_mcap(&dir, ChunkCompression::None);
    let p = dir.join("past.mcap");
    let fields = length_fields(&bytes);
    // The header record's length (the first record, at byte 8), and a record inside the chunk.
    let chunk = fields[1..]
        .iter()
        .position(|&f| bytes[f - 1] == 0x06)
        .map(|i| fields[i + 1])
        .unwrap();
    for at in [fields[0], chunk + 8 + 40 + 1] {
        assert!(fields.contains(&at), "{at} is a length field");
        let mut v = bytes.clone();
        v[at..at + 8].copy_from_slice(&(bytes.len() as u64 + 1).to_le_bytes());
        let e = open_and_read(&p, &v).expect("refused");
        let offset = format!("byte {}", at - 1);
        assert!(
            e.contains("past.mcap") && e.contains(&offset),
            "{offset}: {e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mutated_lengths_through_open_recording_are_errors() {
    let dir = scratch("source");
    let bytes = small_mcap(&dir, ChunkCompression::Lz4);
    let p = dir.join("src.mcap");
    for (k, &at) in length_fields(&bytes).iter().enumerate().step_by(3) {
        for value in [u64::MAX, bytes.len() as u64 + 1] {
            let mut v = bytes.clone();
            v[at..at + 8].copy_from_slice(&value.to_le_bytes());
            std::fs::write(&p, &v).unwrap();
            let r = catch_unwind(AssertUnwindSafe(|| {
                match open_recording(&p, &SourceOptions::default()) {
                    Ok(mut s) => {
                        while let Some(f) = s.next_frame(true) {
                            if let Err(e) = f {
                                return Some(e.to_string());
                            }
                        }
                        None
                    }
                    Err(e) => Some(e.to_string()),
                }
            }));
            let e = r.unwrap_or_else(|_| panic!("field {k} at {at} = {value} panicked"));
            // The seed has no camera topics, so even the intact parts are refused.
            let e = e.expect("refused");
            assert!(e.contains("src.mcap"), "{e}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_walk_reports_the_first_bad_record() {
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    // A record of 2 bytes, then one claiming 100 with 1 left.
    bytes.extend_from_slice(&[0x0a, 2, 0, 0, 0, 0, 0, 0, 0, 7, 7]);
    bytes.extend_from_slice(&[0x0a, 100, 0, 0, 0, 0, 0, 0, 0, 1]);
    let f = walk(&bytes);
    let e = f.error.expect("a bad record");
    assert_eq!(e.offset, 19);
    assert!(e.message.contains("100"), "{}", e.message);
    assert!(walk(&bytes[..19]).error.is_none());
}
