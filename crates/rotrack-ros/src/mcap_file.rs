//! MCAP files (the ROS 2 default since Iron, Foxglove's format): [`McapContainer`] reads them with
//! the `mcap` crate over a memory map, [`McapWriter`] writes ROS 2 (CDR) topics.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use std::panic::{catch_unwind, AssertUnwindSafe};

use mcap::read::Summary;
use mcap::sans_io::LinearReaderOptions;
use rotrack_core::{Error, Result};

use crate::container::{Container, RawMessage, Serialization, TopicInfo};
use crate::mcap_chunks::{decode, ChunkCache, DecodedChunk};
use crate::mcap_guard::{self, Framing};
use rayon::prelude::*;

/// An MCAP file opened for reading.
pub struct McapContainer {
    path: PathBuf,
    map: memmap2::Mmap,
    topics: Vec<TopicInfo>,
    /// Channel id to topic index.
    channel_topic: HashMap<u16, usize>,
    /// The record framing as [`mcap_guard::walk`] found it when the file was opened.
    framing: Framing,
    /// Decoded chunks of the first pass, for the next ([`mcap_chunks`](crate::mcap_chunks)).
    cache: ChunkCache,
}

impl std::fmt::Debug for McapContainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapContainer")
            .field("path", &self.path)
            .field("topics", &self.topics)
            .finish()
    }
}

fn mcap_err(path: &Path, what: &str, e: mcap::McapError) -> Error {
    Error::recording(path, "", None, format!("{what}: {e}"))
}

fn framing_err(path: &Path, e: &mcap_guard::FramingError) -> Error {
    Error::recording(path, "", None, format!("cannot read: {e}"))
}

/// Runs `f`, a call into the `mcap` crate, turning a panic into an error naming the file.
///
/// The crate parses untrusted bytes, and [`mcap_guard`] checks only the framing that is known to
/// trip it (record lengths). Whatever panic is left in its parsing must not end the process that
/// reads a recording (`rotrack inspect`, a tracker on a robot, the Python module): it becomes an
/// error for this file, and the reader that panicked is not used again. The panic message is
/// still printed by the panic hook.
fn guarded<T>(path: &Path, f: impl FnOnce() -> T) -> Result<T> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        Error::recording(
            path,
            "",
            None,
            format!("cannot read: the MCAP reader failed on this file ({what}); corrupt?"),
        )
    })
}

/// The messages of an MCAP file in file order, from the crate's streaming reader: handed only the
/// bytes before the first record whose framing breaks, with a record length limit, every call
/// [`guarded`]; after those bytes, the framing error. Ends after the first error.
struct Messages<'a> {
    reader: mcap::io::MessageReader<std::io::Cursor<&'a [u8]>>,
    path: &'a Path,
    framing: &'a Framing,
    done: bool,
}

impl<'a> Messages<'a> {
    /// Reads `map` (the whole file); `to_end_magic` requires the end magic, otherwise reading
    /// ends at the data end record.
    fn new(map: &'a [u8], path: &'a Path, framing: &'a Framing, to_end_magic: bool) -> Self {
        let options = LinearReaderOptions::default()
            .with_record_length_limit(framing.record_length_limit(map.len()))
            .with_skip_end_magic(!to_end_magic)
            .with_validate_chunk_crcs(true);
        let bytes = &map[..framing.readable_len(map.len())];
        Messages {
            reader: mcap::io::MessageReader::new_with_options(std::io::Cursor::new(bytes), options),
            path,
            framing,
            done: false,
        }
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<mcap::Message<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let next = match guarded(self.path, || self.reader.next()) {
            Ok(Some(Ok(m))) => Some(Ok(m)),
            // The bytes end before the record at fault: that record is the reason.
            Ok(Some(Err(mcap::McapError::UnexpectedEof))) | Ok(None)
                if self.framing.error.is_some() =>
            {
                self.framing
                    .error
                    .as_ref()
                    .map(|f| Err(framing_err(self.path, f)))
            }
            Ok(Some(Err(e))) => Some(Err(mcap_err(self.path, "cannot read", e))),
            Ok(None) => None,
            Err(e) => Some(Err(e)),
        };
        if !matches!(next, Some(Ok(_))) {
            self.done = true;
        }
        next
    }
}

/// The serialisation of an MCAP message encoding, when it is one this crate decodes.
fn serialization_of(message_encoding: &str) -> Option<Serialization> {
    match message_encoding {
        "cdr" => Some(Serialization::Cdr),
        "ros1" => Some(Serialization::Ros1),
        _ => None,
    }
}

impl McapContainer {
    /// Opens an MCAP file: its channels and message counts come from the summary section when
    /// the file has one, otherwise from one pass over the messages.
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        // SAFETY: the map is read-only and private to this reader; a file truncated by another
        // process while mapped is outside what a recording reader can defend against.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| Error::io(path, e))?;
        if map.len() < 8 || &map[..8] != mcap::MAGIC {
            return Err(Error::recording(
                path,
                "",
                None,
                "not an MCAP file (it does not start with the MCAP magic bytes)",
            ));
        }
        let framing = mcap_guard::walk(&map);
        let mut c = McapContainer {
            path: path.to_path_buf(),
            map,
            topics: Vec::new(),
            channel_topic: HashMap::new(),
            framing,
            cache: ChunkCache::default(),
        };
        // A summary that does not parse (a truncated file) is not fatal: the scan below reads
        // the data section and reports where it breaks. Nor is one whose framing breaks: the
        // crate does not read it then.
        let summary = match mcap_guard::check_summary(&c.map) {
            Ok(true) => guarded(path, || Summary::read(&c.map))
                .ok()
                .and_then(|r| r.ok())
                .flatten(),
            Ok(false) | Err(_) => None,
        };
        match summary {
            Some(s) if s.stats.is_some() => {
                let counts = s.stats.as_ref().map(|st| &st.channel_message_counts);
                let mut ids: Vec<_> = s.channels.keys().copied().collect();
                ids.sort_unstable();
                for id in ids {
                    let ch = &s.channels[&id];
                    let n = counts.and_then(|m| m.get(&id)).copied().unwrap_or(0);
                    c.add_channel(id, &ch.topic, schema_name(ch), &ch.message_encoding, n);
                }
            }
            _ => c.scan_channels()?,
        }
        Ok(c)
    }

    fn add_channel(&mut self, id: u16, topic: &str, msg_type: &str, encoding: &str, n: u64) {
        let found = self.topics.iter().position(|t| t.name == topic);
        let idx = match found {
            Some(i) => {
                self.topics[i].count += n;
                i
            }
            None => {
                self.topics.push(TopicInfo {
                    name: topic.to_string(),
                    msg_type: msg_type.to_string(),
                    serialization: serialization_of(encoding),
                    encoding: encoding.to_string(),
                    count: n,
                });
                self.topics.len() - 1
            }
        };
        self.channel_topic.insert(id, idx);
    }

    /// Whether [`Container::for_each`] takes the chunked path: compressed chunks hold every
    /// message, the framing holds to the end and the file ends with its magic (otherwise the
    /// crate's linear reader runs, and reports a cut or corrupt file as before).
    fn chunked(&self) -> bool {
        let m = &self.map;
        self.framing.error.is_none()
            && !self.framing.loose_messages
            && self
                .framing
                .chunks
                .iter()
                .any(|c| !c.compression.is_empty())
            && m.len() >= 16
            && m[m.len() - 8..] == *mcap::MAGIC
    }

    /// One message of either reading path: its topic (an error when the summary does not list
    /// its channel: a damaged or inconsistent file) and index on the topic counted, then handed to
    /// `visit` when the topic is `wanted`. Whether to go on.
    fn deliver(
        &self,
        next_index: &mut [u64],
        channel: u16,
        log_time_ns: u64,
        data: &[u8],
        wanted: &dyn Fn(usize) -> bool,
        visit: &mut dyn FnMut(RawMessage<'_>) -> Result<bool>,
    ) -> Result<bool> {
        let Some(&topic) = self.channel_topic.get(&channel) else {
            return Err(Error::recording(
                &self.path,
                "",
                None,
                format!("message on channel {channel} that the summary does not list"),
            ));
        };
        let index = next_index[topic];
        next_index[topic] += 1;
        if !wanted(topic) {
            return Ok(true);
        }
        visit(RawMessage {
            topic,
            index,
            log_time_ns,
            data,
        })
    }

    /// The messages chunk by chunk, in file order: a few chunks decompressed at once on the
    /// rayon pool, the first pass's chunks kept for the next ([`mcap_chunks`](crate::mcap_chunks)).
    fn for_each_chunked(
        &self,
        wanted: &dyn Fn(usize) -> bool,
        visit: &mut dyn FnMut(RawMessage<'_>) -> Result<bool>,
    ) -> Result<()> {
        let fill = self.cache.begin_pass();
        let chunks = &self.framing.chunks;
        let batch = (2 * rayon::current_num_threads()).max(2);
        let mut next_index = vec![0u64; self.topics.len()];
        let mut first = 0;
        while first < chunks.len() {
            let end = (first + batch).min(chunks.len());
            let decoded: Vec<std::result::Result<std::sync::Arc<DecodedChunk>, String>> = (first
                ..end)
                .into_par_iter()
                .map(|k| {
                    if let Some(c) = self.cache.take(k) {
                        return Ok(c);
                    }
                    let c = std::sync::Arc::new(decode(&self.map, &chunks[k])?);
                    if fill {
                        self.cache.keep(k, &c);
                    }
                    Ok(c)
                })
                .collect();
            for (k, chunk) in (first..end).zip(decoded) {
                let chunk = chunk.map_err(|e| {
                    Error::recording(
                        &self.path,
                        "",
                        None,
                        format!(
                            "cannot read: the chunk at byte {}: {e}; corrupt?",
                            chunks[k].offset
                        ),
                    )
                })?;
                for m in &chunk.messages {
                    let data = &chunk.bytes[m.data.clone()];
                    let go_on =
                        self.deliver(&mut next_index, m.channel, m.log_time, data, wanted, visit)?;
                    if !go_on {
                        return Ok(());
                    }
                }
            }
            first = end;
        }
        Ok(())
    }

    fn scan_channels(&mut self) -> Result<()> {
        let (counts, channels) = scan(&self.map, &self.path, &self.framing)?;
        for (id, (topic, ty, enc)) in channels {
            let n = counts.get(&id).copied().unwrap_or(0);
            self.add_channel(id, &topic, &ty, &enc, n);
        }
        Ok(())
    }
}

type ChannelRow = (String, String, String);

/// One pass over the messages: per-channel counts, and each channel's topic, schema name and
/// message encoding.
fn scan(
    map: &[u8],
    path: &Path,
    framing: &Framing,
) -> Result<(BTreeMap<u16, u64>, BTreeMap<u16, ChannelRow>)> {
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut channels = BTreeMap::new();
    for m in Messages::new(map, path, framing, false) {
        let m = m?;
        let ch = &m.channel;
        *counts.entry(ch.id).or_default() += 1;
        channels.entry(ch.id).or_insert_with(|| {
            (
                ch.topic.clone(),
                schema_name(ch).to_string(),
                ch.message_encoding.clone(),
            )
        });
    }
    Ok((counts, channels))
}

fn schema_name<'a>(ch: &'a mcap::Channel<'_>) -> &'a str {
    ch.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("")
}

impl Container for McapContainer {
    fn path(&self) -> &Path {
        &self.path
    }

    fn format(&self) -> &'static str {
        "MCAP"
    }

    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    fn for_each(
        &self,
        wanted: &dyn Fn(usize) -> bool,
        visit: &mut dyn FnMut(RawMessage<'_>) -> Result<bool>,
    ) -> Result<()> {
        if self.chunked() {
            return self.for_each_chunked(wanted, visit);
        }
        // Read to the end magic: a recording cut short (a crash, a partial copy) yields its
        // complete chunks and then an error naming the file, never a silent short read.
        let mut next_index = vec![0u64; self.topics.len()];
        for m in Messages::new(&self.map, &self.path, &self.framing, true) {
            let m = m?;
            let go_on = self.deliver(
                &mut next_index,
                m.channel.id,
                m.log_time,
                &m.data,
                wanted,
                visit,
            )?;
            if !go_on {
                break;
            }
        }
        Ok(())
    }
}

/// How an MCAP writer compresses its chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChunkCompression {
    /// Uncompressed chunks: the fastest to read (rosbag2's default).
    None,
    /// LZ4: about half the size of raw images, read several times faster than zstd (the default
    /// of `rotrack convert` and `rotrack sim`).
    #[default]
    Lz4,
    /// Zstandard: the smallest files, the slowest to read.
    Zstd,
}

impl ChunkCompression {
    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            ChunkCompression::None => None,
            ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
            ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
        }
    }
}

/// Writes an MCAP file with ROS 2 topics (CDR messages with `ros2msg` schemas), chunks (compressed
/// or not) and a summary, as `ros2 bag record -s mcap` does. The file appears under its name only
/// when [`finish`](Self::finish) succeeds.
pub struct McapWriter {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    sequence: u32,
}

impl McapWriter {
    /// Creates the file (written to a temporary name beside it until [`finish`](Self::finish));
    /// `compression` chooses how chunks are compressed.
    pub fn create(path: &Path, compression: ChunkCompression) -> Result<Self> {
        Self::create_with_profile(path, compression, "ros2")
    }

    /// Like [`create`](Self::create), with the file's `profile` (`ros2`, or `""` for a file of
    /// JSON-encoded Foxglove messages written with [`add_channel`](Self::add_channel)).
    pub fn create_with_profile(
        path: &Path,
        compression: ChunkCompression,
        profile: &str,
    ) -> Result<Self> {
        let tmp = rotrack_mot::atomic::temporary_path(path);
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let opts = mcap::WriteOptions::new()
            .profile(profile)
            .library(concat!("rotrack-io ", env!("CARGO_PKG_VERSION")))
            .compression(compression.mcap())
            .chunk_size(Some(4 << 20));
        let writer = opts
            .create(BufWriter::new(file))
            .map_err(|e| mcap_err(path, "cannot write", e))?;
        Ok(McapWriter {
            path: path.to_path_buf(),
            tmp,
            writer: Some(writer),
            sequence: 0,
        })
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>> {
        let path = self.path.clone();
        self.writer
            .as_mut()
            .ok_or_else(|| Error::recording(path, "", None, "writer already finished"))
    }

    /// Adds a topic with its ROS 2 type name and `ros2msg` definition; returns its channel id.
    pub fn add_topic(&mut self, topic: &str, ros2_type: &str, definition: &str) -> Result<u16> {
        let path = self.path.clone();
        let w = self.writer()?;
        let schema = w
            .add_schema(ros2_type, "ros2msg", definition.as_bytes())
            .map_err(|e| mcap_err(&path, "cannot write", e))?;
        w.add_channel(schema, topic, "cdr", &BTreeMap::new())
            .map_err(|e| mcap_err(&path, "cannot write", e))
    }

    /// Adds a topic whose schema `schema_name` is `schema` in `schema_encoding` (e.g. a JSON Schema,
    /// `jsonschema`) and whose messages are in `message_encoding` (e.g. `json`); returns its
    /// channel id.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> Result<u16> {
        let path = self.path.clone();
        let w = self.writer()?;
        let id = w
            .add_schema(schema_name, schema_encoding, schema)
            .map_err(|e| mcap_err(&path, "cannot write", e))?;
        w.add_channel(id, topic, message_encoding, &BTreeMap::new())
            .map_err(|e| mcap_err(&path, "cannot write", e))
    }

    /// Writes one message (CDR for [`add_topic`](Self::add_topic) channels); `log_time_ns` is the
    /// record (receive) time.
    pub fn write(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) -> Result<()> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let path = self.path.clone();
        self.writer()?
            .write_to_known_channel(&header, data)
            .map_err(|e| mcap_err(&path, "cannot write", e))
    }

    /// Writes the summary, closes the file and moves it to its name.
    pub fn finish(mut self) -> Result<()> {
        let path = self.path.clone();
        let mut w = self
            .writer
            .take()
            .ok_or_else(|| Error::recording(&path, "", None, "writer already finished"))?;
        w.finish().map_err(|e| mcap_err(&path, "cannot write", e))?;
        let buf = w.into_inner();
        let file = buf
            .into_inner()
            .map_err(|e| Error::io(&self.tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&self.tmp, e))?;
        drop(file);
        std::fs::rename(&self.tmp, &path).map_err(|e| Error::io(&path, e))
    }
}

impl Drop for McapWriter {
    fn drop(&mut self) {
        // Not finished: leave nothing behind under either name.
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use rotrack_testkit::unique_scratch as scratch;

    /// An MCAP at `path` with topics `/a` and `/b`: `n` messages logged at 1000 + i, message i on
    /// `/b` when `i % every_b == 0`, with `payload(i)` as its data.
    fn two_topics(
        path: &Path,
        compression: ChunkCompression,
        n: u64,
        every_b: u64,
        payload: impl Fn(u64) -> Vec<u8>,
    ) {
        let mut w = McapWriter::create(path, compression).unwrap();
        let a = w
            .add_topic("/a", "std_msgs/msg/String", "string data")
            .unwrap();
        let b = w
            .add_topic("/b", "std_msgs/msg/String", "string data")
            .unwrap();
        for i in 0..n {
            w.write(if i % every_b == 0 { b } else { a }, 1000 + i, &payload(i))
                .unwrap();
        }
        w.finish().unwrap();
    }

    fn sample(path: &Path, compression: ChunkCompression) {
        two_topics(path, compression, 50, 3, |i| {
            (0..200).map(|k| (k as u64 * 7 + i) as u8).collect()
        });
    }

    #[test]
    fn writes_and_reads_back_topics_counts_and_messages() {
        let dir = scratch("roundtrip");
        for compression in [
            ChunkCompression::None,
            ChunkCompression::Lz4,
            ChunkCompression::Zstd,
        ] {
            let p = dir.join(format!("r{compression:?}.mcap"));
            sample(&p, compression);
            let c = McapContainer::open(&p).unwrap();
            let names: Vec<_> = c
                .topics()
                .iter()
                .map(|t| (t.name.as_str(), t.count))
                .collect();
            assert_eq!(names, vec![("/a", 33), ("/b", 17)]);
            assert_eq!(c.topics()[0].serialization, Some(Serialization::Cdr));
            let mut seen = Vec::new();
            c.for_each(&|t| t == 1, &mut |m| {
                seen.push((m.index, m.log_time_ns, m.data[0]));
                Ok(true)
            })
            .unwrap();
            assert_eq!(seen.len(), 17);
            assert_eq!(seen[1], (1, 1003, 3));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Every message of `c` as the crate's linear reader gives it: (topic, index, log time, data).
    fn linear(c: &McapContainer) -> Vec<(usize, u64, u64, Vec<u8>)> {
        let mut next = vec![0u64; c.topics.len()];
        Messages::new(&c.map, &c.path, &c.framing, true)
            .map(|m| {
                let m = m.unwrap();
                let t = c.channel_topic[&m.channel.id];
                next[t] += 1;
                (t, next[t] - 1, m.log_time, m.data.to_vec())
            })
            .collect()
    }

    #[test]
    fn compressed_chunks_read_chunk_by_chunk_give_the_linear_readers_messages_once_decompressed() {
        let dir = scratch("chunked");
        for compression in [ChunkCompression::Lz4, ChunkCompression::Zstd] {
            let p = dir.join(format!("c{compression:?}.mcap"));
            // Several chunks: messages large enough to fill a few.
            two_topics(&p, compression, 24, 4, |i| {
                (0..600_000u64)
                    .map(|k| ((k * 31 + i * 7) % 251) as u8)
                    .collect()
            });
            let c = McapContainer::open(&p).unwrap();
            assert!(
                c.chunked() && c.framing.chunks.len() >= 3,
                "{:?}",
                c.framing.chunks.len()
            );
            let want = linear(&c);
            for pass in 0..2 {
                let mut got = Vec::new();
                c.for_each(&|_| true, &mut |m| {
                    got.push((m.topic, m.index, m.log_time_ns, m.data.to_vec()));
                    Ok(true)
                })
                .unwrap();
                assert_eq!(got, want, "{compression:?} pass {pass}");
                // The first pass kept its chunks (chunk 0 taken out here, so the second pass
                // decodes it again); the second pass took the others.
                if pass == 0 {
                    assert!(c.cache.take(0).is_some(), "chunk 0 kept by the first pass");
                } else {
                    assert!(
                        c.cache.take(1).is_none(),
                        "chunk 1 taken by the second pass"
                    );
                }
            }
            // A flipped byte inside a compressed chunk: an error naming the file and the chunk.
            let mut bytes = std::fs::read(&p).unwrap();
            let mid = c.framing.chunks[1].data.start + 40;
            bytes[mid] ^= 0x5a;
            let q = dir.join(format!("bad{compression:?}.mcap"));
            std::fs::write(&q, &bytes).unwrap();
            let e = McapContainer::open(&q)
                .and_then(|c| c.for_each(&|_| true, &mut |_| Ok(true)))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("bad{compression:?}.mcap")) && e.contains("chunk at byte"),
                "{e}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_flipped_byte_in_a_chunk_and_a_cut_file_are_errors_naming_the_file() {
        let dir = scratch("crc");
        let p = dir.join("good.mcap");
        sample(&p, ChunkCompression::None);
        let bytes = std::fs::read(&p).unwrap();
        // A payload byte (message 10 of /a starts with 10... find a run of the sample bytes).
        let needle: Vec<u8> = (0..20).map(|k| (k as u64 * 7 + 10) as u8).collect();
        let at = bytes
            .windows(needle.len())
            .position(|w| w == needle.as_slice())
            .expect("payload is stored uncompressed");
        let mut bad = bytes.clone();
        bad[at + 5] ^= 0x10;
        let q = dir.join("flipped.mcap");
        std::fs::write(&q, &bad).unwrap();
        let e = McapContainer::open(&q)
            .and_then(|c| c.for_each(&|_| true, &mut |_| Ok(true)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("flipped.mcap") && e.contains("CRC"), "{e}");
        let q = dir.join("cut.mcap");
        std::fs::write(&q, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let e = McapContainer::open(&q)
            .and_then(|c| c.for_each(&|_| true, &mut |_| Ok(true)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cut.mcap"), "{e}");
        std::fs::write(&q, b"not an mcap at all").unwrap();
        let e = McapContainer::open(&q).unwrap_err().to_string();
        assert!(e.contains("cut.mcap") && e.contains("magic"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
