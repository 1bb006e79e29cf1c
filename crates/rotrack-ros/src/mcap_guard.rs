//! The record framing of an MCAP file, checked before the `mcap` crate reads it.
//!
//! An MCAP file is the 8 magic bytes, then records (an opcode `u8`, a length `u64`, the body), and
//! the magic again. The `mcap` crate (0.26) trusts the lengths in places: a record length near
//! `u64::MAX` overflows its `opcode + length` arithmetic (a panic: "range start index 9 out of
//! range for slice of length 8"), a record inside an uncompressed chunk that runs past the chunk
//! underflows its count of the chunk's remaining bytes, and a large length is allocated before the
//! bytes are there. [`walk`] reads the framing itself (the top-level records, each chunk's header,
//! and the records of uncompressed chunks) and reports the first record whose length runs past the
//! end of the file or of its chunk, with its byte offset, so that the crate is only handed bytes
//! whose framing holds. The records of compressed chunks are only seen after decompressing them;
//! there the crate's own record length limit, set from [`Framing::record_length_limit`], applies.

#[cfg(test)]
mod tests;

/// Opcode and length before every record body.
const RECORD_PREFIX: usize = 9;
/// The fixed part of a chunk header before its compression string: start and end time,
/// uncompressed size, uncompressed CRC, the string's length.
const CHUNK_HEADER_FIXED: usize = 8 + 8 + 8 + 4 + 4;
const OP_FOOTER: u8 = 0x02;
const OP_CHUNK: u8 = 0x06;
/// Footer record body: summary start, summary offset start, summary CRC.
const FOOTER_BODY: usize = 20;
/// The largest uncompressed size believed for a compressed chunk (writers close chunks at a few
/// MiB); the crate reserves up to this much for one record of such a chunk.
pub(crate) const MAX_CHUNK_UNCOMPRESSED: u64 = 1 << 30;

/// Where the framing of an MCAP file breaks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct FramingError {
    /// Byte offset of the record at fault.
    pub offset: u64,
    /// What is wrong with it.
    pub message: String,
}

impl std::fmt::Display for FramingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the record at byte {}: {}", self.offset, self.message)
    }
}

/// A top-level chunk record as [`walk`] found it (its framing checked).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChunkSpan {
    /// Byte offset of the record.
    pub offset: u64,
    /// The compression string (empty: uncompressed).
    pub compression: String,
    /// The size the header gives for the uncompressed records.
    pub uncompressed_size: u64,
    /// The CRC-32 the header gives for them (0: not computed).
    pub uncompressed_crc: u32,
    /// Where the (compressed) records lie in the file.
    pub data: std::ops::Range<usize>,
}

/// What [`walk`] found.
#[derive(Debug, Default)]
pub(crate) struct Framing {
    /// The first record whose framing breaks, if any; the bytes before it frame correctly.
    pub error: Option<FramingError>,
    /// The largest uncompressed size a compressed chunk claims (0 when there is none).
    pub max_uncompressed: u64,
    /// The top-level chunks before the first framing error, in file order.
    pub chunks: Vec<ChunkSpan>,
    /// Whether a message record lies outside any chunk.
    pub loose_messages: bool,
}

impl Framing {
    /// The record length limit to give the crate's reader: no record is longer than the file, nor
    /// than the uncompressed contents of a compressed chunk.
    pub(crate) fn record_length_limit(&self, file_len: usize) -> usize {
        let chunk = usize::try_from(self.max_uncompressed).unwrap_or(usize::MAX);
        file_len.max(chunk)
    }

    /// How many bytes of the file may be handed to the crate's linear reader: all of them, or
    /// those before the first record whose framing breaks.
    pub(crate) fn readable_len(&self, file_len: usize) -> usize {
        self.error
            .as_ref()
            .map_or(file_len, |e| (e.offset as usize).min(file_len))
    }
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut v = [0u8; 8];
    v.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(v)
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    let mut v = [0u8; 4];
    v.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(v)
}

/// Walks the records of `map` (a whole MCAP file, magic included) from byte 8 to its end, into
/// each chunk's header and the records of uncompressed chunks.
///
/// Fewer than 9 bytes after the last whole record (the end magic, or a file cut there) are left to
/// the crate, which reports a cut as such; so is everything after the footer record.
pub(crate) fn walk(map: &[u8]) -> Framing {
    let mut framing = Framing::default();
    if map.len() > 8 {
        let mut seen = Seen::default();
        framing.error = walk_records(
            map,
            8,
            map.len(),
            &mut framing.max_uncompressed,
            Some(&mut seen),
        )
        .err();
        framing.chunks = seen.chunks;
        framing.loose_messages = seen.loose_messages;
    }
    framing
}

/// Checks the summary section that the footer points at (from its `summary_start` to the footer
/// record), which `mcap::Summary::read` reads on its own: `Ok(false)` when there is no footer or
/// no summary, `Ok(true)` when the summary's framing holds.
pub(crate) fn check_summary(map: &[u8]) -> Result<bool, FramingError> {
    let magic = 8;
    let footer_len = RECORD_PREFIX + FOOTER_BODY;
    if map.len() < magic + footer_len + magic || map[map.len() - magic..] != map[..magic] {
        return Ok(false);
    }
    let footer = map.len() - magic - footer_len;
    if map[footer] != OP_FOOTER || u64_at(map, footer + 1) != FOOTER_BODY as u64 {
        return Ok(false);
    }
    let start = u64_at(map, footer + RECORD_PREFIX);
    if start == 0 {
        return Ok(false);
    }
    if start < magic as u64 || start > footer as u64 {
        return Err(FramingError {
            offset: footer as u64,
            message: format!(
                "the footer puts the summary at byte {start}, outside the file's records \
                 (bytes {magic} to {footer})"
            ),
        });
    }
    let mut max_uncompressed = 0;
    walk_records(map, start as usize, footer, &mut max_uncompressed, None)?;
    Ok(true)
}

/// The chunks and loose messages of the data section, collected by [`walk_records`].
#[derive(Default)]
struct Seen {
    chunks: Vec<ChunkSpan>,
    loose_messages: bool,
}

const OP_MESSAGE: u8 = 0x05;

/// Walks the records in `map[start..end]`, one level (top-level records, or the records of the
/// summary section); chunks are checked inside (and, with `seen`, collected).
fn walk_records(
    map: &[u8],
    start: usize,
    end: usize,
    max_uncompressed: &mut u64,
    mut seen: Option<&mut Seen>,
) -> Result<(), FramingError> {
    let mut pos = start;
    while end - pos >= RECORD_PREFIX {
        let opcode = map[pos];
        let len = u64_at(map, pos + 1);
        let left = (end - pos - RECORD_PREFIX) as u64;
        if len > left {
            return Err(FramingError {
                offset: pos as u64,
                message: format!(
                    "opcode 0x{opcode:02x} with a length of {len} bytes, past the end of the \
                     file ({left} bytes follow its length); truncated or corrupt?"
                ),
            });
        }
        let body = pos + RECORD_PREFIX;
        let next = body + len as usize;
        if opcode == OP_CHUNK {
            let span = check_chunk(map, pos, &map[body..next], max_uncompressed)?;
            if let Some(seen) = seen.as_deref_mut() {
                seen.chunks.push(span);
            }
        }
        if opcode == OP_MESSAGE {
            if let Some(seen) = seen.as_deref_mut() {
                seen.loose_messages = true;
            }
        }
        if opcode == OP_FOOTER {
            break;
        }
        pos = next;
    }
    Ok(())
}

/// Checks the chunk record at `pos` whose body is `body`: its header inside the record, its
/// compressed data inside the record, and, uncompressed, every record inside the data.
fn check_chunk(
    map: &[u8],
    pos: usize,
    body: &[u8],
    max_uncompressed: &mut u64,
) -> Result<ChunkSpan, FramingError> {
    let bad = |message: String| FramingError {
        offset: pos as u64,
        message: format!("a chunk (opcode 0x06) {message}; corrupt?"),
    };
    if body.len() < CHUNK_HEADER_FIXED {
        return Err(bad(format!(
            "of {} bytes, too short for a chunk header",
            body.len()
        )));
    }
    let compression_len = u64::from(u32_at(body, CHUNK_HEADER_FIXED - 4));
    let header_len = CHUNK_HEADER_FIXED as u64 + compression_len + 8;
    if header_len > body.len() as u64 {
        return Err(bad(format!(
            "whose header ({header_len} bytes) runs past its {}-byte record",
            body.len()
        )));
    }
    let header_len = header_len as usize;
    let compressed = u64_at(body, header_len - 8);
    let room = (body.len() - header_len) as u64;
    if compressed > room {
        return Err(bad(format!(
            "claiming {compressed} bytes of records with {room} in its record"
        )));
    }
    let uncompressed = u64_at(body, 16);
    let data_start = pos + RECORD_PREFIX + header_len;
    let span = ChunkSpan {
        offset: pos as u64,
        compression: String::from_utf8_lossy(&body[CHUNK_HEADER_FIXED..header_len - 8])
            .into_owned(),
        uncompressed_size: uncompressed,
        uncompressed_crc: u32_at(body, 24),
        data: data_start..data_start + compressed as usize,
    };
    if compression_len > 0 {
        if uncompressed > MAX_CHUNK_UNCOMPRESSED {
            return Err(bad(format!(
                "claiming {uncompressed} bytes uncompressed (more than {MAX_CHUNK_UNCOMPRESSED})"
            )));
        }
        *max_uncompressed = (*max_uncompressed).max(uncompressed);
        return Ok(span);
    }
    // Uncompressed: the records lie in the file; each must end inside the chunk's data.
    let data = &map[data_start..data_start + compressed as usize];
    let mut at = 0usize;
    while at < data.len() {
        let file_at = (data_start + at) as u64;
        let left = data.len() - at;
        if left < RECORD_PREFIX {
            return Err(FramingError {
                offset: file_at,
                message: format!(
                    "{left} stray bytes at the end of the chunk at byte {pos}, too few for a \
                     record; corrupt?"
                ),
            });
        }
        let opcode = data[at];
        let len = u64_at(data, at + 1);
        let room = (left - RECORD_PREFIX) as u64;
        if len > room {
            return Err(FramingError {
                offset: file_at,
                message: format!(
                    "opcode 0x{opcode:02x} with a length of {len} bytes, past the end of the \
                     chunk at byte {pos} ({room} bytes follow its length); corrupt?"
                ),
            });
        }
        at += RECORD_PREFIX + len as usize;
    }
    Ok(span)
}
