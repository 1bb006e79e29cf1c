//! Reading an MCAP file chunk by chunk, for [`McapContainer`](crate::mcap_file::McapContainer)'s
//! fast path over compressed files: each chunk decompressed on its own (so several at once, on
//! every core), its CRC checked, and the message records inside it walked with their bounds
//! checked; the decoded chunks of the first pass kept (up to [`CACHE_BYTES`]) for the next, so
//! that the index pass and the frame pass decompress each chunk once.

use std::collections::HashMap;
use std::io::Read;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::mcap_guard::ChunkSpan;

/// The decompressed bytes the first pass keeps for the next: the index pass of a short recording
/// (a few hundred frames of 640x480 RGB-D) fits; a longer one decompresses the rest twice.
pub(crate) const CACHE_BYTES: usize = 192 << 20;

const OP_MESSAGE: u8 = 0x05;
/// A message record's fixed fields: channel id, sequence, log time, publish time.
const MESSAGE_FIXED: usize = 2 + 4 + 8 + 8;

/// One message of a decoded chunk.
#[derive(Debug, Clone)]
pub(crate) struct ChunkMessage {
    /// Channel id.
    pub channel: u16,
    /// Log time, ns.
    pub log_time: u64,
    /// Its data in [`DecodedChunk::bytes`].
    pub data: Range<usize>,
}

/// A chunk decompressed, with its messages in record order.
#[derive(Debug)]
pub(crate) struct DecodedChunk {
    /// The uncompressed records.
    pub bytes: Vec<u8>,
    /// The message records among them.
    pub messages: Vec<ChunkMessage>,
}

fn le_u64(b: &[u8]) -> u64 {
    u64::from_le_bytes(b[..8].try_into().expect("8 bytes"))
}

/// Decompresses the chunk `c` of `map` (lz4, zstd or none), checks its size and CRC against the
/// header, and walks its records. The error says what is wrong (the caller names the file and
/// the chunk's offset).
pub(crate) fn decode(map: &[u8], c: &ChunkSpan) -> Result<DecodedChunk, String> {
    let src = &map[c.data.clone()];
    let want = usize::try_from(c.uncompressed_size)
        .map_err(|_| format!("claims {} bytes uncompressed", c.uncompressed_size))?;
    let bytes = match c.compression.as_str() {
        "" => src.to_vec(),
        "lz4" => read_limited(
            lz4::Decoder::new(src).map_err(|e| format!("lz4: {e}"))?,
            want,
        )
        .map_err(|e| format!("lz4: {e}"))?,
        "zstd" => read_limited(
            zstd::stream::read::Decoder::with_buffer(src).map_err(|e| format!("zstd: {e}"))?,
            want,
        )
        .map_err(|e| format!("zstd: {e}"))?,
        other => return Err(format!("unsupported chunk compression `{other}`")),
    };
    if bytes.len() != want {
        return Err(format!(
            "decompresses to {} bytes, its header says {want}",
            bytes.len()
        ));
    }
    if c.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&bytes);
        if crc != c.uncompressed_crc {
            return Err(format!(
                "CRC mismatch of its records: {crc:08x}, its header says {:08x}",
                c.uncompressed_crc
            ));
        }
    }
    let mut messages = Vec::new();
    let mut at = 0usize;
    while at < bytes.len() {
        let left = bytes.len() - at;
        if left < 9 {
            return Err(format!("{left} stray bytes after its last record"));
        }
        let op = bytes[at];
        let len = le_u64(&bytes[at + 1..]);
        let body = at + 9;
        if len > (left - 9) as u64 {
            return Err(format!(
                "a record (opcode 0x{op:02x}) of {len} bytes runs past its end ({} bytes left)",
                left - 9
            ));
        }
        let end = body + len as usize;
        if op == OP_MESSAGE {
            if (len as usize) < MESSAGE_FIXED {
                return Err(format!("a message record of {len} bytes is too short"));
            }
            let b = &bytes[body..end];
            messages.push(ChunkMessage {
                channel: u16::from_le_bytes([b[0], b[1]]),
                log_time: le_u64(&b[6..]),
                data: body + MESSAGE_FIXED..end,
            });
        }
        at = end;
    }
    Ok(DecodedChunk { bytes, messages })
}

/// Reads at most `want + 1` bytes from `r` (one more shows a chunk that decompresses past its
/// header's size, without reading all of it).
fn read_limited(r: impl Read, want: usize) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::with_capacity(want);
    r.take(want as u64 + 1).read_to_end(&mut out)?;
    Ok(out)
}

/// The decoded chunks the first pass over a file keeps for the next one.
#[derive(Debug, Default)]
pub(crate) struct ChunkCache {
    /// Passes started so far (only the first one fills the cache).
    passes: AtomicUsize,
    inner: Mutex<CacheInner>,
}

#[derive(Debug, Default)]
struct CacheInner {
    chunks: HashMap<usize, Arc<DecodedChunk>>,
    bytes: usize,
}

impl ChunkCache {
    /// Starts a pass; true for the first one (which fills the cache).
    pub fn begin_pass(&self) -> bool {
        self.passes.fetch_add(1, Ordering::SeqCst) == 0
    }

    /// The kept chunk `i`, taken out of the cache.
    pub fn take(&self, i: usize) -> Option<Arc<DecodedChunk>> {
        let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let c = g.chunks.remove(&i)?;
        g.bytes -= c.bytes.len();
        Some(c)
    }

    /// Keeps chunk `i` while the budget allows.
    pub fn keep(&self, i: usize, c: &Arc<DecodedChunk>) {
        let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        if g.bytes + c.bytes.len() <= CACHE_BYTES {
            g.bytes += c.bytes.len();
            g.chunks.insert(i, Arc::clone(c));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Message records (opcode 0x05) with `n`-byte payloads, one per entry of `sizes`.
    fn records(sizes: &[usize]) -> Vec<u8> {
        let mut out = Vec::new();
        for (i, &n) in sizes.iter().enumerate() {
            out.push(OP_MESSAGE);
            out.extend_from_slice(&((MESSAGE_FIXED + n) as u64).to_le_bytes());
            out.extend_from_slice(&(i as u16).to_le_bytes());
            out.extend_from_slice(&7u32.to_le_bytes());
            out.extend_from_slice(&(1000 + i as u64).to_le_bytes());
            out.extend_from_slice(&0u64.to_le_bytes());
            out.extend((0..n).map(|k| (k + i) as u8));
        }
        out
    }

    fn span(data: std::ops::Range<usize>, compression: &str, size: usize, crc: u32) -> ChunkSpan {
        ChunkSpan {
            offset: 0,
            compression: compression.into(),
            uncompressed_size: size as u64,
            uncompressed_crc: crc,
            data,
        }
    }

    #[test]
    fn a_chunk_decodes_to_its_messages_and_checks_size_and_crc() {
        let raw = records(&[3, 0, 40]);
        let crc = crc32fast::hash(&raw);
        let c = decode(&raw, &span(0..raw.len(), "", raw.len(), crc)).unwrap();
        let got: Vec<(u16, u64, usize)> = c
            .messages
            .iter()
            .map(|m| (m.channel, m.log_time, m.data.len()))
            .collect();
        assert_eq!(got, vec![(0, 1000, 3), (1, 1001, 0), (2, 1002, 40)]);
        assert_eq!(&c.bytes[c.messages[2].data.clone()][..3], &[2, 3, 4]);
        let e = decode(&raw, &span(0..raw.len(), "", raw.len(), crc ^ 1)).unwrap_err();
        assert!(e.contains("CRC"), "{e}");
        let e = decode(&raw, &span(0..raw.len(), "", raw.len() + 1, 0)).unwrap_err();
        assert!(e.contains("header says"), "{e}");
        let e = decode(&raw, &span(0..raw.len(), "brotli", raw.len(), 0)).unwrap_err();
        assert!(e.contains("brotli"), "{e}");
    }

    #[test]
    fn mutated_records_and_compressed_bytes_are_errors_never_a_panic() {
        // Records without a CRC (0: not computed) reach the record walk whatever their bytes;
        // compressed ones reach the decoders. Thousands of mutations: each an Ok or an Err.
        let raw = records(&[5, 17, 0, 64, 9]);
        let mut lz4 = Vec::new();
        {
            let mut enc = lz4::EncoderBuilder::new().build(&mut lz4).unwrap();
            std::io::Write::write_all(&mut enc, &raw).unwrap();
            enc.finish().1.unwrap();
        }
        let zstd = zstd::bulk::compress(&raw, 3).unwrap();
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut errors = 0;
        for round in 0..6000 {
            let (mut bytes, compression) = match round % 3 {
                0 => (raw.clone(), ""),
                1 => (lz4.clone(), "lz4"),
                _ => (zstd.clone(), "zstd"),
            };
            for _ in 0..1 + next() % 3 {
                let at = (next() as usize) % bytes.len();
                match next() % 3 {
                    // A length field (or any 8 bytes) set to an extreme.
                    0 if at + 8 <= bytes.len() => {
                        let v = [0u64, 8, u64::MAX, 1 << 40][(next() % 4) as usize];
                        bytes[at..at + 8].copy_from_slice(&v.to_le_bytes());
                    }
                    1 => bytes.truncate(at.max(1)),
                    _ => bytes[at] ^= 1 << (next() % 8),
                }
            }
            let size = if next() % 4 == 0 {
                (next() % 4096) as usize
            } else {
                raw.len()
            };
            match decode(&bytes, &span(0..bytes.len(), compression, size, 0)) {
                Ok(c) => assert!(c.messages.iter().all(|m| m.data.end <= c.bytes.len())),
                Err(_) => errors += 1,
            }
        }
        assert!(errors > 1000, "{errors} of 6000 refused");
    }
}
