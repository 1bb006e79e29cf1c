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

use super::{Container, RawMessage, Serialization, TopicInfo};
use crate::atomic::AtomicWriter;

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
        // up front, which `check_chunk_record` bounds. Not guarded: a crafted lz4 chunk may
        // decompress to far more than its `size` field (memory use; it is then refused for the
        // size mismatch).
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
mod tests {
    use super::super::msgs::{Header, Image, Imu, RosMessage};
    use super::*;

    fn tmp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rotrack-bag-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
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
        let at = 13 + BAG_HEADER_LEN;
        let hl = u32::from_le_bytes(v[at..at + 4].try_into().unwrap()) as usize;
        let mut header = Vec::new();
        field(&mut header, "op", &[OP_CHUNK]);
        field(&mut header, "compression", b"lz4");
        field(&mut header, "size", &0xFFFF_FFF0u32.to_le_bytes());
        let mut rec = (header.len() as u32).to_le_bytes().to_vec();
        rec.extend_from_slice(&header);
        let shift = (4 + hl) - rec.len();
        v.splice(at..at + 4 + hl, rec);
        let old = find(&v, b"index_pos=").unwrap() + 10;
        let old = u64::from_le_bytes(v[old..old + 8].try_into().unwrap());
        set_index_pos(&mut v, old - shift as u64);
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
        let mut rng = crate::test_rng::Rng(0x2545_F491_4F6C_DD1D);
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
                    2 if at + 4 <= v.len() => {
                        v[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes())
                    }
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
}
