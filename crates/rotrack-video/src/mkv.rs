//! Matroska (`.mkv`, and WebM's container) for an H.264 video track (`V_MPEG4/ISO/AVC`): the
//! file is walked element by element (EBML), reading only headers, the track description and
//! the few bytes before each block's frame, so an index of every frame (where it is, when it is
//! shown) costs one pass over the headers, not a read of the file. Every size is checked against
//! its parent; unknown-size segments and clusters (live recordings) are read to where the next
//! top-level element starts.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

use crate::demux::VideoTrack;

const EBML: u32 = 0x1A45_DFA3;
const DOC_TYPE: u32 = 0x4282;
const SEGMENT: u32 = 0x1853_8067;
const INFO: u32 = 0x1549_A966;
const TIMESTAMP_SCALE: u32 = 0x2A_D7B1;
const TRACKS: u32 = 0x1654_AE6B;
const TRACK_ENTRY: u32 = 0xAE;
const TRACK_NUMBER: u32 = 0xD7;
const TRACK_TYPE: u32 = 0x83;
const CODEC_ID: u32 = 0x86;
const CODEC_PRIVATE: u32 = 0x63A2;
const CONTENT_ENCODINGS: u32 = 0x6D80;
const VIDEO: u32 = 0xE0;
const PIXEL_WIDTH: u32 = 0xB0;
const PIXEL_HEIGHT: u32 = 0xBA;
const CLUSTER: u32 = 0x1F43_B675;
const CLUSTER_TIMESTAMP: u32 = 0xE7;
const SIMPLE_BLOCK: u32 = 0xA3;
const BLOCK_GROUP: u32 = 0xA0;
const BLOCK: u32 = 0xA1;
/// Segment children: an unknown-size cluster ends where one of these starts.
const LEVEL1: &[u32] = &[
    CLUSTER,
    INFO,
    TRACKS,
    0x1C53_BB6B, // Cues
    0x1254_C367, // Tags
    0x1941_A469, // Attachments
    0x1043_A770, // Chapters
    0x114D_9B74, // SeekHead
];
/// The most bytes of a track description element read into memory (CodecPrivate is ~100).
const MAX_SMALL: u64 = 1 << 20;

/// A file read with a position, for element headers.
struct Cursor<'a> {
    f: &'a mut File,
    len: u64,
}

impl Cursor<'_> {
    fn read_at(&mut self, at: u64, buf: &mut [u8]) -> Result<(), String> {
        self.f
            .seek(SeekFrom::Start(at))
            .and_then(|_| self.f.read_exact(buf))
            .map_err(|e| format!("cannot read at byte {at}: {e}"))
    }

    /// The element header at `at`: its ID, the body's start and size (`None`: unknown size).
    fn header(&mut self, at: u64, end: u64) -> Result<(u32, u64, Option<u64>), String> {
        let mut b = [0u8; 12];
        let n = (end.min(self.len) - at).min(12) as usize;
        self.read_at(at, &mut b[..n])?;
        let b = &b[..n];
        let id_len = vint_len(*b.first().ok_or("an element header is cut off")?)
            .filter(|&l| l <= 4)
            .ok_or_else(|| format!("a bad element ID at byte {at}"))?;
        let id = b
            .get(..id_len)
            .ok_or("an element ID is cut off")?
            .iter()
            .fold(0u32, |v, &x| (v << 8) | u32::from(x));
        let (v, size_len, all_ones) = vint(&b[id_len..])
            .ok_or_else(|| format!("a bad or cut-off element size at byte {at}"))?;
        let start = at + (id_len + size_len) as u64;
        let size = if all_ones { None } else { Some(v) };
        if let Some(s) = size {
            if start.checked_add(s).is_none_or(|e| e > end) {
                return Err(format!(
                    "the element {id:#x} at byte {at} of {s} bytes runs past its parent"
                ));
            }
        }
        Ok((id, start, size))
    }

    fn small(&mut self, start: u64, size: u64) -> Result<Vec<u8>, String> {
        if size > MAX_SMALL {
            return Err(format!(
                "an element of {size} bytes where a small one belongs"
            ));
        }
        let mut v = vec![0u8; size as usize];
        self.read_at(start, &mut v)?;
        Ok(v)
    }

    fn uint(&mut self, start: u64, size: u64) -> Result<u64, String> {
        if size > 8 {
            return Err(format!("an unsigned integer of {size} bytes"));
        }
        Ok(self
            .small(start, size)?
            .iter()
            .fold(0u64, |v, &x| (v << 8) | u64::from(x)))
    }
}

/// The length of an EBML variable-size integer from its first byte (1 to 8).
fn vint_len(first: u8) -> Option<usize> {
    (first != 0).then(|| first.leading_zeros() as usize + 1)
}

/// The EBML variable-size integer at the start of `b`: its value (marker bit removed), its
/// length in bytes and whether every value bit is set (an element size's "unknown"); `None` for
/// a zero first byte or fewer bytes than it announces.
fn vint(b: &[u8]) -> Option<(u64, usize, bool)> {
    let len = vint_len(*b.first()?)?;
    let raw = b.get(..len)?;
    let mask = if len == 8 { 0 } else { 0xffu8 >> len };
    let mut v = u64::from(raw[0] & mask);
    let mut all_ones = raw[0] & mask == mask;
    for &x in &raw[1..] {
        v = (v << 8) | u64::from(x);
        all_ones &= x == 0xff;
    }
    Some((v, len, all_ones))
}

/// One track's description.
#[derive(Default)]
struct Entry {
    number: u64,
    kind: u64,
    codec: String,
    private: Vec<u8>,
    encoded: bool,
    width: u64,
    height: u64,
}

/// Indexes the first video track of a Matroska file of `len` bytes; `max_samples` bounds the
/// frames. A track of another codec than H.264 comes back as [`MkvTrack::Other`] with its codec ID.
pub fn read_mkv(file: &mut File, len: u64, max_samples: u32) -> Result<MkvTrack, String> {
    let mut c = Cursor { f: file, len };
    let (id, start, size) = c.header(0, len)?;
    if id != EBML {
        return Err("not a Matroska file: it does not start with an EBML header".into());
    }
    let ebml_end = start + size.ok_or("the EBML header has an unknown size")?;
    let mut at = start;
    while at < ebml_end {
        let (id, s, n) = c.header(at, ebml_end)?;
        let n = n.ok_or("an EBML header element has an unknown size")?;
        if id == DOC_TYPE {
            let t = c.small(s, n)?;
            let t = String::from_utf8_lossy(&t)
                .trim_end_matches('\0')
                .to_string();
            if t != "matroska" && t != "webm" {
                return Err(format!("not a Matroska file: its document type is `{t}`"));
            }
        }
        at = s + n;
    }
    // The segment.
    let (id, seg_start, seg_size) = c.header(ebml_end, len)?;
    if id != SEGMENT {
        return Err(format!(
            "the element after the EBML header is {id:#x}, not a Segment"
        ));
    }
    let seg_end = seg_size.map_or(len, |s| seg_start + s);
    let mut scale_ns: u64 = 1_000_000;
    let mut entries: Vec<Entry> = Vec::new();
    let mut blocks: Vec<Block> = Vec::new();
    let mut block_at: Vec<(u64, u32)> = Vec::new();
    let mut video: Option<u64> = None;
    let mut at = seg_start;
    while at < seg_end {
        let (id, s, n) = c.header(at, seg_end)?;
        match id {
            INFO => {
                let n = n.ok_or("Info has an unknown size")?;
                let mut p = s;
                while p < s + n {
                    let (cid, cs, cn) = c.header(p, s + n)?;
                    let cn = cn.ok_or("an Info element has an unknown size")?;
                    if cid == TIMESTAMP_SCALE {
                        scale_ns = c.uint(cs, cn)?;
                        if scale_ns == 0 {
                            return Err("TimestampScale is 0".into());
                        }
                    }
                    p = cs + cn;
                }
                at = s + n;
            }
            TRACKS => {
                let n = n.ok_or("Tracks has an unknown size")?;
                let mut p = s;
                while p < s + n {
                    let (cid, cs, cn) = c.header(p, s + n)?;
                    let cn = cn.ok_or("a TrackEntry has an unknown size")?;
                    if cid == TRACK_ENTRY {
                        entries.push(read_entry(&mut c, cs, cn)?);
                    }
                    p = cs + cn;
                }
                video = entries.iter().find(|e| e.kind == 1).map(|e| e.number);
                at = s + n;
            }
            CLUSTER => {
                let end = n.map_or(seg_end, |n| s + n);
                let mut cluster_ts: u64 = 0;
                let mut p = s;
                while p < end {
                    let (cid, cs, cn) = c.header(p, end)?;
                    if n.is_none() && LEVEL1.contains(&cid) {
                        break; // an unknown-size cluster ends at the next top-level element
                    }
                    let cn = cn.ok_or("a cluster element has an unknown size")?;
                    match cid {
                        CLUSTER_TIMESTAMP => cluster_ts = c.uint(cs, cn)?,
                        SIMPLE_BLOCK => {
                            blocks.push(read_block(&mut c, cs, cn, cluster_ts)?);
                        }
                        BLOCK_GROUP => {
                            let mut q = cs;
                            while q < cs + cn {
                                let (gid, gs, gn) = c.header(q, cs + cn)?;
                                let gn = gn.ok_or("a BlockGroup element has an unknown size")?;
                                if gid == BLOCK {
                                    blocks.push(read_block(&mut c, gs, gn, cluster_ts)?);
                                }
                                q = gs + gn;
                            }
                        }
                        _ => {}
                    }
                    if blocks.len() > max_samples as usize * 4 + 1024 {
                        return Err(format!("more than {max_samples} frames"));
                    }
                    p = cs + cn;
                }
                at = p;
            }
            _ => {
                at = s + n.ok_or_else(|| format!("the element {id:#x} has an unknown size"))?;
            }
        }
    }
    let number = video.ok_or("no video track")?;
    let entry = entries
        .iter()
        .find(|e| e.number == number)
        .expect("found above");
    if entry.encoded {
        return Err("the video track's frames are compressed or encrypted (ContentEncodings); remux with `ffmpeg -i in.mkv -c copy out.mp4`".into());
    }
    let mut pts = Vec::new();
    for b in blocks.iter().filter(|b| b.track == number) {
        block_at.push((b.offset, b.size));
        pts.push(b.time);
    }
    if block_at.len() > max_samples as usize {
        return Err(format!(
            "{} frames: more than {max_samples}",
            block_at.len()
        ));
    }
    // Ticks of the returned track are nanoseconds / 1000 (microseconds), to fit `u32` timescale.
    let pts: Vec<i64> = pts
        .iter()
        .map(|&t| {
            i64::try_from(i128::from(t) * i128::from(scale_ns) / 1000)
                .map_err(|_| "a block time overflows".to_string())
        })
        .collect::<Result<_, _>>()?;
    let codec = if entry.codec == "V_MPEG4/ISO/AVC" {
        crate::demux::read_avcc(&entry.private)?
    } else {
        return Ok(MkvTrack::Other(entry.codec.clone()));
    };
    Ok(MkvTrack::Video(VideoTrack {
        codec,
        size: (
            u32::try_from(entry.width).unwrap_or(0),
            u32::try_from(entry.height).unwrap_or(0),
        ),
        timescale: 1_000_000,
        samples: block_at,
        pts,
    }))
}

/// What [`read_mkv`] found.
#[derive(Debug)]
pub enum MkvTrack {
    /// The first video track, H.264.
    Video(VideoTrack),
    /// The first video track has this other codec ID (`V_MPEGH/ISO/HEVC`, `V_VP9`, ...).
    Other(String),
}

fn read_entry(c: &mut Cursor<'_>, s: u64, n: u64) -> Result<Entry, String> {
    let mut e = Entry::default();
    let mut p = s;
    while p < s + n {
        let (id, cs, cn) = c.header(p, s + n)?;
        let cn = cn.ok_or("a TrackEntry element has an unknown size")?;
        match id {
            TRACK_NUMBER => e.number = c.uint(cs, cn)?,
            TRACK_TYPE => e.kind = c.uint(cs, cn)?,
            CODEC_ID => {
                e.codec = String::from_utf8_lossy(&c.small(cs, cn)?)
                    .trim_end_matches('\0')
                    .to_string()
            }
            CODEC_PRIVATE => e.private = c.small(cs, cn)?,
            CONTENT_ENCODINGS => e.encoded = true,
            VIDEO => {
                let mut q = cs;
                while q < cs + cn {
                    let (vid, vs, vn) = c.header(q, cs + cn)?;
                    let vn = vn.ok_or("a Video element has an unknown size")?;
                    match vid {
                        PIXEL_WIDTH => e.width = c.uint(vs, vn)?,
                        PIXEL_HEIGHT => e.height = c.uint(vs, vn)?,
                        _ => {}
                    }
                    q = vs + vn;
                }
            }
            _ => {}
        }
        p = cs + cn;
    }
    Ok(e)
}

/// A (Simple)Block's frame.
struct Block {
    track: u64,
    offset: u64,
    size: u32,
    /// TimestampScale units.
    time: i64,
}

/// A (Simple)Block: its track, where its frame is and its time. Laced blocks (several frames in
/// one) are refused: video is not laced.
fn read_block(c: &mut Cursor<'_>, s: u64, n: u64, cluster_ts: u64) -> Result<Block, String> {
    let mut h = [0u8; 12];
    let k = n.min(12) as usize;
    c.read_at(s, &mut h[..k])?;
    let h = &h[..k];
    let (track, tl, _) = vint(h).ok_or("a bad or cut-off block track number")?;
    let rel = h.get(tl..tl + 2).ok_or("a block header is cut off")?;
    let rel = i16::from_be_bytes([rel[0], rel[1]]);
    let flags = *h.get(tl + 2).ok_or("a block header is cut off")?;
    if flags & 0x06 != 0 {
        return Err("a laced block (several frames in one), which video does not use".into());
    }
    let header = tl as u64 + 3;
    let size = n
        .checked_sub(header)
        .and_then(|z| u32::try_from(z).ok())
        .ok_or("a block shorter than its header, or over 4 GiB")?;
    let time = i64::try_from(cluster_ts)
        .ok()
        .and_then(|t| t.checked_add(i64::from(rel)))
        .ok_or("a block time overflows")?;
    Ok(Block {
        track,
        offset: s + header,
        size,
        time,
    })
}
