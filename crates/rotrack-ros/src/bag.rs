//! ROS 1 bags (format 2.0): [`BagContainer`] reads them (with the `rosbag` crate), [`BagWriter`]
//! writes them.
//!
//! A bag is the line `#ROSBAG V2.0\n` and a sequence of records, each a `u32` header length, a
//! header of fields (`u32` length, `name=value`), a `u32` data length and the data. The bag header
//! record (op 3) gives the position of the index section; the chunk section holds chunk records
//! (op 5: connection records, op 7, and message data records, op 2) each followed by index data
//! records (op 4); the index section holds every connection record and one chunk info record
//! (op 6) per chunk with the per-connection message counts. Times are `u32` seconds and `u32`
//! nanoseconds.
//!
//! Reading needs the index: a bag whose recording was interrupted has none (its header says
//! `index_pos = 0`) and is refused, asking for `rosbag reindex`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};
use rotrack_core::{Error, Result};

use crate::container::{Container, RawMessage, Serialization, TopicInfo};
use rotrack_mot::atomic::AtomicWriter;

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
const OP_MSG_DATA: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_INDEX_DATA: u8 = 0x04;
const OP_CHUNK: u8 = 0x05;
const OP_CHUNK_INFO: u8 = 0x06;
const OP_CONNECTION: u8 = 0x07;
/// The bag header record is padded to this many bytes (as `rosbag record` does), so that it can be
/// rewritten in place once the index position is known.
const BAG_HEADER_LEN: usize = 4096;
const NS_PER_S: u64 = 1_000_000_000;
/// Record headers take tens of bytes; more than this is corruption.
const MAX_RECORD_HEADER: u64 = 1 << 16;
/// The largest decompressed size believed for a compressed chunk (recorders close chunks near
/// 768 KiB): `rosbag` allocates a chunk's stated size before decompressing it.
const MAX_COMPRESSED_CHUNK: u64 = 1 << 30;
/// An lz4 block turns each input byte into at most about 255 output bytes, so an lz4 chunk cannot
/// decompress to more than this many times its data (plus a little for the frame).
const LZ4_MAX_RATIO: u64 = 256;

fn file_error(path: &Path, message: impl Into<String>) -> Error {
    Error::recording(path, "", None, message)
}

// ---------------------------------------------------------------------------------------------
// Reading

/// One chunk as the index lists it.
struct ChunkEntry {
    /// Offset of the chunk record in the file.
    pos: u64,
    /// Topic indices of the connections with messages in it.
    topics: Vec<usize>,
}

/// A ROS 1 bag opened for reading.
pub struct BagContainer {
    path: PathBuf,
    topics: Vec<TopicInfo>,
    bag: RosBag,
    /// Connection id to topic index.
    conn_topic: HashMap<u32, usize>,
    /// In file order.
    chunks: Vec<ChunkEntry>,
}

/// What the bag header record says, and where the chunk section starts.
struct BagHeader {
    start_pos: u64,
    index_pos: u64,
    chunk_count: u32,
}

/// One `name=value` header field, split at the first `=`.
type Field<'a> = (&'a [u8], &'a [u8]);

/// Splits a record header into its `name=value` fields.
fn header_fields(mut buf: &[u8]) -> std::result::Result<Vec<Field<'_>>, String> {
    let mut out = Vec::new();
    while !buf.is_empty() {
        let Some((len, rest)) = buf.split_first_chunk::<4>() else {
            return Err("record header ends inside a field length".into());
        };
        let len = u32::from_le_bytes(*len) as usize;
        if len > rest.len() {
            return Err(format!(
                "record header field of {len} bytes runs past the header ({} left)",
                rest.len()
            ));
        }
        let (field, rest) = rest.split_at(len);
        let Some(eq) = field.iter().position(|&b| b == b'=') else {
            return Err("record header field without `=`".into());
        };
        out.push((&field[..eq], &field[eq + 1..]));
        buf = rest;
    }
    Ok(out)
}

/// Reads and checks the bag header record, so that the offsets handed to the `rosbag` crate (which
/// slices its memory map with them unchecked) lie inside the file.
fn read_bag_header(path: &Path) -> Result<BagHeader> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let short = || {
        file_error(
            path,
            "not a ROS 1 bag: the file ends inside its bag header record",
        )
    };
    let mut read = |n: usize| -> Result<Vec<u8>> {
        let mut buf = vec![0u8; n];
        match file.read_exact(&mut buf) {
            Ok(()) => Ok(buf),
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Err(short()),
            Err(e) => Err(Error::io(path, e)),
        }
    };
    let not_a_bag = || {
        file_error(
            path,
            "not a ROS 1 bag 2.0: it does not start with `#ROSBAG V2.0`",
        )
    };
    if file_len < MAGIC.len() as u64 {
        return Err(not_a_bag());
    }
    if read(MAGIC.len())? != MAGIC {
        return Err(not_a_bag());
    }
    let len_of = |b: Vec<u8>| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64;
    let header_len = len_of(read(4)?);
    if header_len > MAX_RECORD_HEADER {
        return Err(file_error(
            path,
            format!("the bag header record claims a {header_len}-byte header; corrupt?"),
        ));
    }
    if MAGIC.len() as u64 + 8 + header_len > file_len {
        return Err(short());
    }
    let header = read(header_len as usize)?;
    let data_len = len_of(read(4)?);
    let start_pos = MAGIC.len() as u64 + 8 + header_len + data_len;
    if start_pos > file_len {
        return Err(short());
    }
    let fields =
        header_fields(&header).map_err(|m| file_error(path, format!("bag header: {m}")))?;
    let (mut op, mut index_pos, mut chunk_count) = (None, None, None);
    for (name, value) in fields {
        match (name, value.len()) {
            (b"op", 1) => op = Some(value[0]),
            (b"index_pos", 8) => {
                index_pos = Some(u64::from_le_bytes(value.try_into().unwrap_or_default()))
            }
            (b"chunk_count", 4) => {
                chunk_count = Some(u32::from_le_bytes(value.try_into().unwrap_or_default()))
            }
            _ => {}
        }
    }
    let (Some(OP_BAG_HEADER), Some(index_pos), Some(chunk_count)) = (op, index_pos, chunk_count)
    else {
        return Err(file_error(
            path,
            "the bag header record lacks op=3, index_pos or chunk_count",
        ));
    };
    if index_pos == 0 {
        return Err(file_error(
            path,
            "the bag has no index (its recording was not closed); reindex it with `rosbag reindex`",
        ));
    }
    if index_pos < start_pos || index_pos > file_len {
        return Err(file_error(
            path,
            format!(
                "the bag header puts the index at byte {index_pos}, outside the {file_len}-byte \
                 file's record section (truncated? try `rosbag reindex`)"
            ),
        ));
    }
    Ok(BagHeader {
        start_pos,
        index_pos,
        chunk_count,
    })
}

/// Checks the chunk record at `pos` before `rosbag` reads it: inside the chunk section, a chunk
/// (op 5), and, when compressed, a believable decompressed size.
fn check_chunk_record(
    file: &mut File,
    pos: u64,
    index_pos: u64,
) -> std::result::Result<(), String> {
    let mut read = |at: u64, n: u64| -> std::result::Result<Vec<u8>, String> {
        if at + n > index_pos {
            return Err("it runs past the chunk section".into());
        }
        let mut buf = vec![0u8; n as usize];
        file.seek(SeekFrom::Start(at))
            .and_then(|_| file.read_exact(&mut buf))
            .map_err(|e| format!("cannot read it ({e})"))?;
        Ok(buf)
    };
    let u32_at = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64;
    let header_len = u32_at(&read(pos, 4)?);
    if header_len > MAX_RECORD_HEADER {
        return Err(format!("its record header claims {header_len} bytes"));
    }
    let header = read(pos + 4, header_len)?;
    let data_len = u32_at(&read(pos + 4 + header_len, 4)?);
    if pos + 8 + header_len + data_len > index_pos {
        return Err("its data runs past the chunk section".into());
    }
    let (mut op, mut compression, mut size) = (None, None, None);
    for (name, value) in header_fields(&header)? {
        match name {
            b"op" => op = value.first().copied(),
            b"compression" => compression = Some(value),
            b"size" if value.len() == 4 => size = Some(u32_at(value)),
            _ => {}
        }
    }
    if op != Some(OP_CHUNK) {
        return Err("no chunk record is there".into());
    }
    match (compression, size) {
        (Some(b"none"), Some(_)) => Ok(()),
        (Some(_), Some(size)) if size > MAX_COMPRESSED_CHUNK => Err(format!(
            "a compressed chunk claiming {size} bytes decompressed; corrupt?"
        )),
        (Some(b"lz4"), Some(size)) if size > data_len.saturating_mul(LZ4_MAX_RATIO) + 64 => {
            Err(format!(
                "a compressed chunk claiming {size} bytes decompressed from {data_len}, more \
                 than lz4 holds; corrupt?"
            ))
        }
        (Some(_), Some(_)) => Ok(()),
        _ => Err("its header lacks compression or size".into()),
    }
}

impl BagContainer {
    /// Opens a bag: reads its connections and per-connection message counts from the index.
    ///
    /// Refuses a bag without an index (an interrupted recording: reindex it with
    /// `rosbag reindex`), a bag whose header or index does not parse, and a topic whose
    /// connections disagree on the message type.
    pub fn open(path: &Path) -> Result<Self> {
        // Panic audit of rosbag 0.6.3: its cursors check every length, its entry iterators only
        // panic on sizes its record readers have already checked, and its times cannot overflow;
        // what is left is `RosBag` slicing its map with the header's `index_pos` unchecked, which
        // `read_bag_header` validates first, and its allocating a compressed chunk's stated size
        // up front, which `check_chunk_record` bounds (1 GiB, and for lz4 the format's ratio of
        // its data). A crafted lz4 chunk may still decompress to more than its `size` field, up
        // to that ratio of its data (memory use bounded by the file; it is then refused for the
        // size mismatch). Lengths, sizes and counts are mutated field by field in the tests.
        let header = read_bag_header(path)?;
        let bag =
            RosBag::new(path).map_err(|e| file_error(path, format!("not a ROS 1 bag: {e}")))?;
        let mut conns = Vec::new();
        let mut chunk_infos = Vec::new();
        for rec in bag.index_records() {
            match rec.map_err(|e| {
                file_error(
                    path,
                    format!("the index section does not parse ({e}); truncated or corrupt?"),
                )
            })? {
                IndexRecord::Connection(c) => {
                    conns.push((c.id, c.topic.to_owned(), c.tp.to_owned()))
                }
                IndexRecord::ChunkInfo(ci) => {
                    let entries: Vec<(u32, u32)> =
                        ci.entries().map(|e| (e.conn_id, e.count)).collect();
                    chunk_infos.push((ci.chunk_pos, entries));
                }
                // Index data in the index section: bag format 1.2 style, not needed.
                IndexRecord::IndexData(_) => {}
            }
        }
        if conns.is_empty() && (header.index_pos > header.start_pos || header.chunk_count > 0) {
            return Err(file_error(
                path,
                "the bag's index lists no connections although it has a chunk section (not \
                 indexed); reindex it with `rosbag reindex`",
            ));
        }
        if chunk_infos.len() != header.chunk_count as usize {
            return Err(file_error(
                path,
                format!(
                    "the bag header counts {} chunks but the index lists {}; reindex it with \
                     `rosbag reindex`",
                    header.chunk_count,
                    chunk_infos.len()
                ),
            ));
        }

        conns.sort_by_key(|c| c.0);
        let mut topics: Vec<TopicInfo> = Vec::new();
        let mut conn_topic = HashMap::new();
        for (id, topic, tp) in conns {
            let t = match topics.iter().position(|t| t.name == topic) {
                Some(t) => {
                    if topics[t].msg_type != tp {
                        return Err(Error::recording(
                            path,
                            topic,
                            None,
                            format!(
                                "connections of two message types, `{}` and `{tp}`",
                                topics[t].msg_type
                            ),
                        ));
                    }
                    t
                }
                None => {
                    topics.push(TopicInfo {
                        name: topic,
                        msg_type: tp,
                        serialization: Some(Serialization::Ros1),
                        encoding: "ros1".into(),
                        count: 0,
                    });
                    topics.len() - 1
                }
            };
            if conn_topic.insert(id, t).is_some() {
                return Err(file_error(
                    path,
                    format!("the index defines connection {id} twice"),
                ));
            }
        }

        let mut chunks = Vec::with_capacity(chunk_infos.len());
        let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
        for (pos, entries) in chunk_infos {
            if pos < header.start_pos || pos >= header.index_pos {
                return Err(file_error(
                    path,
                    format!("the index puts a chunk at byte {pos}, outside the chunk section"),
                ));
            }
            check_chunk_record(&mut file, pos, header.index_pos).map_err(|m| {
                file_error(path, format!("the chunk the index puts at byte {pos}: {m}"))
            })?;
            let mut chunk_topics = Vec::new();
            for (conn, count) in entries {
                let Some(&t) = conn_topic.get(&conn) else {
                    return Err(file_error(
                        path,
                        format!(
                            "the chunk at byte {pos} lists connection {conn}, which the index \
                             does not define"
                        ),
                    ));
                };
                topics[t].count += u64::from(count);
                if !chunk_topics.contains(&t) {
                    chunk_topics.push(t);
                }
            }
            chunks.push(ChunkEntry {
                pos,
                topics: chunk_topics,
            });
        }
        chunks.sort_by_key(|c| c.pos);
        Ok(BagContainer {
            path: path.to_owned(),
            topics,
            bag,
            conn_topic,
            chunks,
        })
    }
}

impl Container for BagContainer {
    fn path(&self) -> &Path {
        &self.path
    }
    fn format(&self) -> &'static str {
        "ROS 1 bag"
    }
    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }
    fn for_each(
        &self,
        wanted: &dyn Fn(usize) -> bool,
        visit: &mut dyn FnMut(RawMessage<'_>) -> Result<bool>,
    ) -> Result<()> {
        let path = &self.path;
        let wanted: Vec<bool> = (0..self.topics.len()).map(wanted).collect();
        let mut next_index = vec![0u64; self.topics.len()];
        let mut records = self.bag.chunk_records();
        for entry in &self.chunks {
            // A chunk without a wanted topic is not read (nor decompressed). The per-topic
            // indices stay right: such a chunk holds no message of a wanted topic.
            if !entry.topics.iter().any(|&t| wanted[t]) {
                continue;
            }
            let pos = entry.pos;
            let chunk_error = |m: String| file_error(path, format!("the chunk at byte {pos}: {m}"));
            records
                .seek(pos)
                .map_err(|e| chunk_error(format!("cannot seek to it ({e})")))?;
            let chunk = match records.next() {
                Some(Ok(ChunkRecord::Chunk(c))) => c,
                Some(Ok(ChunkRecord::IndexData(_))) => {
                    return Err(chunk_error(
                        "an index data record is there, not a chunk".into(),
                    ))
                }
                Some(Err(e)) => {
                    return Err(chunk_error(format!(
                        "does not parse ({e}); truncated or corrupt?"
                    )))
                }
                None => return Err(chunk_error("the file ends there".into())),
            };
            for (n, rec) in chunk.messages().enumerate() {
                let rec = rec.map_err(|e| {
                    chunk_error(format!("its record {n} does not parse ({e}); corrupt?"))
                })?;
                let MessageRecord::MessageData(m) = rec else {
                    continue;
                };
                let Some(&t) = self.conn_topic.get(&m.conn_id) else {
                    return Err(chunk_error(format!(
                        "its record {n} is on connection {}, which the index does not define",
                        m.conn_id
                    )));
                };
                let index = next_index[t];
                next_index[t] += 1;
                if wanted[t] {
                    let go_on = visit(RawMessage {
                        topic: t,
                        index,
                        log_time_ns: m.time,
                        data: m.data,
                    })?;
                    if !go_on {
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Writing

/// One header field `name=value`.
fn field(buf: &mut Vec<u8>, name: &str, value: &[u8]) {
    let len = name.len() + 1 + value.len();
    buf.extend_from_slice(&(len as u32).to_le_bytes());
    buf.extend_from_slice(name.as_bytes());
    buf.push(b'=');
    buf.extend_from_slice(value);
}

/// One record: header length, header, data length, data.
fn record(buf: &mut Vec<u8>, header: &[u8], data: &[u8]) {
    buf.extend_from_slice(&(header.len() as u32).to_le_bytes());
    buf.extend_from_slice(header);
    buf.extend_from_slice(&(data.len() as u32).to_le_bytes());
    buf.extend_from_slice(data);
}

/// ROS 1 time: `u32` seconds, `u32` nanoseconds.
fn time_bytes(secs: u32, nsecs: u32) -> [u8; 8] {
    let mut b = [0u8; 8];
    b[..4].copy_from_slice(&secs.to_le_bytes());
    b[4..].copy_from_slice(&nsecs.to_le_bytes());
    b
}

/// One connection of the bag being written.
struct ConnOut {
    topic: String,
    msg_type: String,
    md5sum: String,
    definition: String,
    /// Whether its connection record is in the chunk section already.
    in_chunks: bool,
}

/// The index of one written chunk.
struct ChunkInfoOut {
    pos: u64,
    start: [u8; 8],
    end: [u8; 8],
    /// `(conn, count)`, by connection id.
    counts: Vec<(u32, u32)>,
}

/// Writes a ROS 1 bag.
///
/// Messages are collected into uncompressed chunks of about
/// [`DEFAULT_CHUNK_THRESHOLD`](Self::DEFAULT_CHUNK_THRESHOLD) bytes
/// (see [`set_chunk_threshold`](Self::set_chunk_threshold)). The file is written under a temporary
/// name in the same folder and renamed into place by [`finish`](Self::finish); a writer dropped
/// without `finish` removes its temporary, so nothing half-written appears under the final name.
pub struct BagWriter {
    path: PathBuf,
    /// The temporary that becomes the file on [`finish`](Self::finish); `None` once finished.
    out: Option<AtomicWriter>,
    /// Bytes written so far.
    pos: u64,
    conns: Vec<ConnOut>,
    /// The open chunk's records.
    chunk: Vec<u8>,
    /// The open chunk's index: connection id to `(secs, nsecs, offset)`.
    chunk_index: BTreeMap<u32, Vec<(u32, u32, u32)>>,
    chunk_start: (u32, u32),
    chunk_end: (u32, u32),
    chunk_infos: Vec<ChunkInfoOut>,
    threshold: usize,
}

impl BagWriter {
    /// The chunk size (uncompressed bytes) at which a chunk is closed unless
    /// [`set_chunk_threshold`](Self::set_chunk_threshold) says otherwise: 1 MiB.
    pub const DEFAULT_CHUNK_THRESHOLD: usize = 1 << 20;

    /// Creates the file (under a temporary name until [`finish`](Self::finish)).
    pub fn create(path: &Path) -> Result<Self> {
        let out = AtomicWriter::create(path)?;
        let mut w = BagWriter {
            path: path.to_owned(),
            out: Some(out),
            pos: 0,
            conns: Vec::new(),
            chunk: Vec::new(),
            chunk_index: BTreeMap::new(),
            chunk_start: (0, 0),
            chunk_end: (0, 0),
            chunk_infos: Vec::new(),
            threshold: Self::DEFAULT_CHUNK_THRESHOLD,
        };
        let mut head = MAGIC.to_vec();
        head.extend_from_slice(&bag_header_record(0, 0, 0));
        w.emit(&head)?;
        Ok(w)
    }

    /// Sets the chunk size (uncompressed bytes) at which a chunk is closed; at least one message
    /// goes into every chunk.
    pub fn set_chunk_threshold(&mut self, bytes: usize) {
        self.threshold = bytes.max(1);
    }

    /// Adds a topic (a bag connection); returns its id for [`write`](Self::write).
    ///
    /// `md5sum` must be the 32 hex digits of the type's ROS 1 MD5 sum (as
    /// [`RosMessage::ROS1_MD5`](super::msgs::RosMessage::ROS1_MD5) gives it).
    pub fn add_topic(
        &mut self,
        topic: &str,
        msg_type: &str,
        md5sum: &str,
        definition: &str,
    ) -> Result<u32> {
        let bad = |m: String| Error::recording(&self.path, topic, None, m);
        if topic.is_empty() || msg_type.is_empty() {
            return Err(bad("a bag connection needs a topic and a type".into()));
        }
        if md5sum.len() != 32 || !md5sum.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad(format!(
                "md5sum `{md5sum}` is not 32 hexadecimal digits"
            )));
        }
        let id = u32::try_from(self.conns.len()).map_err(|_| bad("too many connections".into()))?;
        self.conns.push(ConnOut {
            topic: topic.to_owned(),
            msg_type: msg_type.to_owned(),
            md5sum: md5sum.to_ascii_lowercase(),
            definition: definition.to_owned(),
            in_chunks: false,
        });
        Ok(id)
    }

    /// Writes one serialised message with its record time (nanoseconds).
    pub fn write(&mut self, conn: u32, time_ns: u64, data: &[u8]) -> Result<()> {
        let Some(c) = self.conns.get(conn as usize) else {
            return Err(file_error(
                &self.path,
                format!("write to connection {conn}, which add_topic did not return"),
            ));
        };
        let topic = c.topic.clone();
        let secs = u32::try_from(time_ns / NS_PER_S).map_err(|_| {
            Error::recording(
                &self.path,
                &topic,
                None,
                format!("time {time_ns} ns is past what ROS 1 time holds (2106)"),
            )
        })?;
        let nsecs = (time_ns % NS_PER_S) as u32;
        // A record of 4 GiB or more cannot be described by the u32 lengths (nor fit a chunk).
        if data.len() > (u32::MAX as usize) - (1 << 16) {
            return Err(Error::recording(
                &self.path,
                &topic,
                None,
                format!("a message of {} bytes is too large for a bag", data.len()),
            ));
        }
        if !self.chunk.is_empty() && self.chunk.len() + data.len() > (u32::MAX as usize) - (1 << 16)
        {
            self.close_chunk()?;
        }
        if !self.conns[conn as usize].in_chunks {
            self.conns[conn as usize].in_chunks = true;
            let rec = connection_record(conn, &self.conns[conn as usize]);
            self.chunk.extend_from_slice(&rec);
        }
        let offset = self.chunk.len() as u32;
        let mut header = Vec::with_capacity(40);
        field(&mut header, "op", &[OP_MSG_DATA]);
        field(&mut header, "conn", &conn.to_le_bytes());
        field(&mut header, "time", &time_bytes(secs, nsecs));
        record(&mut self.chunk, &header, data);
        let t = (secs, nsecs);
        if self.chunk_index.is_empty() {
            self.chunk_start = t;
            self.chunk_end = t;
        } else {
            self.chunk_start = self.chunk_start.min(t);
            self.chunk_end = self.chunk_end.max(t);
        }
        self.chunk_index
            .entry(conn)
            .or_default()
            .push((secs, nsecs, offset));
        if self.chunk.len() >= self.threshold {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Writes the index and closes the file.
    pub fn finish(mut self) -> Result<()> {
        self.close_chunk()?;
        let index_pos = self.pos;
        let mut index = Vec::new();
        for (id, c) in self.conns.iter().enumerate() {
            index.extend_from_slice(&connection_record(id as u32, c));
        }
        for ci in &self.chunk_infos {
            let mut header = Vec::with_capacity(96);
            field(&mut header, "op", &[OP_CHUNK_INFO]);
            field(&mut header, "ver", &1u32.to_le_bytes());
            field(&mut header, "chunk_pos", &ci.pos.to_le_bytes());
            field(&mut header, "start_time", &ci.start);
            field(&mut header, "end_time", &ci.end);
            field(
                &mut header,
                "count",
                &(ci.counts.len() as u32).to_le_bytes(),
            );
            let mut data = Vec::with_capacity(8 * ci.counts.len());
            for &(conn, count) in &ci.counts {
                data.extend_from_slice(&conn.to_le_bytes());
                data.extend_from_slice(&count.to_le_bytes());
            }
            record(&mut index, &header, &data);
        }
        self.emit(&index)?;
        let header = bag_header_record(
            index_pos,
            self.conns.len() as u32,
            self.chunk_infos.len() as u32,
        );
        let Some(mut out) = self.out.take() else {
            return Ok(());
        };
        out.write_with(|w| {
            w.seek(SeekFrom::Start(MAGIC.len() as u64))?;
            w.write_all(&header)
        })?;
        out.commit()
    }

    /// Appends bytes to the file.
    fn emit(&mut self, bytes: &[u8]) -> Result<()> {
        let Some(out) = self.out.as_mut() else {
            return Err(file_error(&self.path, "the bag writer is already finished"));
        };
        out.write_with(|w| w.write_all(bytes))?;
        self.pos += bytes.len() as u64;
        Ok(())
    }

    /// Writes the open chunk (if any) and its index data records.
    fn close_chunk(&mut self) -> Result<()> {
        if self.chunk_index.is_empty() {
            return Ok(());
        }
        let chunk = std::mem::take(&mut self.chunk);
        let index = std::mem::take(&mut self.chunk_index);
        let pos = self.pos;
        let mut header = Vec::with_capacity(48);
        field(&mut header, "op", &[OP_CHUNK]);
        field(&mut header, "compression", b"none");
        field(&mut header, "size", &(chunk.len() as u32).to_le_bytes());
        let mut head = Vec::with_capacity(header.len() + 8);
        head.extend_from_slice(&(header.len() as u32).to_le_bytes());
        head.extend_from_slice(&header);
        head.extend_from_slice(&(chunk.len() as u32).to_le_bytes());
        self.emit(&head)?;
        self.emit(&chunk)?;
        let mut tail = Vec::new();
        let mut counts = Vec::with_capacity(index.len());
        for (conn, entries) in &index {
            let mut header = Vec::with_capacity(48);
            field(&mut header, "op", &[OP_INDEX_DATA]);
            field(&mut header, "ver", &1u32.to_le_bytes());
            field(&mut header, "conn", &conn.to_le_bytes());
            field(&mut header, "count", &(entries.len() as u32).to_le_bytes());
            let mut data = Vec::with_capacity(12 * entries.len());
            for &(secs, nsecs, offset) in entries {
                data.extend_from_slice(&time_bytes(secs, nsecs));
                data.extend_from_slice(&offset.to_le_bytes());
            }
            record(&mut tail, &header, &data);
            counts.push((*conn, entries.len() as u32));
        }
        self.emit(&tail)?;
        self.chunk_infos.push(ChunkInfoOut {
            pos,
            start: time_bytes(self.chunk_start.0, self.chunk_start.1),
            end: time_bytes(self.chunk_end.0, self.chunk_end.1),
            counts,
        });
        // Reuse the allocation for the next chunk.
        self.chunk = chunk;
        self.chunk.clear();
        Ok(())
    }
}

/// The bag header record, padded to [`BAG_HEADER_LEN`] bytes.
fn bag_header_record(index_pos: u64, conn_count: u32, chunk_count: u32) -> Vec<u8> {
    let mut header = Vec::with_capacity(80);
    field(&mut header, "op", &[OP_BAG_HEADER]);
    field(&mut header, "index_pos", &index_pos.to_le_bytes());
    field(&mut header, "conn_count", &conn_count.to_le_bytes());
    field(&mut header, "chunk_count", &chunk_count.to_le_bytes());
    let padding = vec![b' '; BAG_HEADER_LEN - 8 - header.len()];
    let mut out = Vec::with_capacity(BAG_HEADER_LEN);
    record(&mut out, &header, &padding);
    out
}

/// A connection record (op 7): `topic` and `conn` in the header, the connection header as data.
fn connection_record(id: u32, c: &ConnOut) -> Vec<u8> {
    let mut header = Vec::with_capacity(32 + c.topic.len());
    field(&mut header, "op", &[OP_CONNECTION]);
    field(&mut header, "topic", c.topic.as_bytes());
    field(&mut header, "conn", &id.to_le_bytes());
    let mut data = Vec::with_capacity(96 + c.definition.len());
    field(&mut data, "topic", c.topic.as_bytes());
    field(&mut data, "type", c.msg_type.as_bytes());
    field(&mut data, "md5sum", c.md5sum.as_bytes());
    field(&mut data, "message_definition", c.definition.as_bytes());
    let mut out = Vec::new();
    record(&mut out, &header, &data);
    out
}

#[cfg(test)]
mod tests;
