//! The MP4 (ISO/IEC 14496-12) container, read here rather than by a crate: only what an H.264
//! video track needs (the sample description with its `avcC`, the time tables, where each sample
//! is), with every size and count checked against the bytes that hold it. The `mp4` crate, used
//! for writing, hung and panicked on corrupted files in the fuzz test.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

/// The largest `moov` box read into memory (the index of a long, high-rate video is a few MB).
pub const MAX_MOOV_BYTES: u64 = 256 << 20;

/// A box inside a buffer: its four-character type and its body.
#[derive(Debug, Clone, Copy)]
pub struct BoxRef<'a> {
    /// The type (`moov`, `trak`, ...).
    pub kind: [u8; 4],
    /// The bytes after the header.
    pub body: &'a [u8],
}

/// The boxes of `buf` in order; a size that breaks the framing is an error (with the offset).
pub fn boxes(buf: &[u8]) -> Result<Vec<BoxRef<'_>>, String> {
    let mut out = Vec::new();
    let mut at = 0usize;
    while at < buf.len() {
        let rest = &buf[at..];
        if rest.len() < 8 {
            return Err(format!("{} stray bytes at the end of a box", rest.len()));
        }
        let size32 = be_u32(rest, 0)?;
        let kind = [rest[4], rest[5], rest[6], rest[7]];
        let (size, header) = match size32 {
            0 => (rest.len() as u64, 8u64),
            1 => (be_u64(rest, 8)?, 16),
            n => (u64::from(n), 8),
        };
        if size < header || size > rest.len() as u64 {
            return Err(format!(
                "the `{}` box at byte {at} has size {size} ({} bytes are there)",
                String::from_utf8_lossy(&kind),
                rest.len()
            ));
        }
        out.push(BoxRef {
            kind,
            body: &rest[header as usize..size as usize],
        });
        at += size as usize;
    }
    Ok(out)
}

/// The first child of type `kind`.
pub fn child<'a>(buf: &'a [u8], kind: &[u8; 4]) -> Result<Option<&'a [u8]>, String> {
    Ok(boxes(buf)?
        .into_iter()
        .find(|b| &b.kind == kind)
        .map(|b| b.body))
}

fn need<'a>(buf: &'a [u8], kind: &[u8; 4], parent: &str) -> Result<&'a [u8], String> {
    child(buf, kind)?
        .ok_or_else(|| format!("no `{}` box in `{parent}`", String::from_utf8_lossy(kind)))
}

fn be_u16(b: &[u8], at: usize) -> Result<u16, String> {
    b.get(at..at + 2)
        .map(|s| u16::from_be_bytes([s[0], s[1]]))
        .ok_or_else(|| format!("a box is cut off at byte {at}"))
}

fn be_u32(b: &[u8], at: usize) -> Result<u32, String> {
    b.get(at..at + 4)
        .map(|s| u32::from_be_bytes([s[0], s[1], s[2], s[3]]))
        .ok_or_else(|| format!("a box is cut off at byte {at}"))
}

fn be_u64(b: &[u8], at: usize) -> Result<u64, String> {
    b.get(at..at + 8)
        .map(|s| u64::from_be_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]]))
        .ok_or_else(|| format!("a box is cut off at byte {at}"))
}

/// A full box's table: `count` entries of `entry` bytes after the 4-byte version/flags and a
/// 4-byte count (at `count_at`), which must all be there.
fn table<'a>(
    body: &'a [u8],
    count_at: usize,
    entry: usize,
    what: &str,
) -> Result<(u32, &'a [u8]), String> {
    let n = be_u32(body, count_at)?;
    let start = count_at + 4;
    let len = (n as usize)
        .checked_mul(entry)
        .filter(|&l| start + l <= body.len())
        .ok_or_else(|| format!("`{what}` claims {n} entries, more than its box holds"))?;
    Ok((n, &body[start..start + len]))
}

/// What the video track's codec is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Codec {
    /// H.264: the NAL length size and the parameter sets of the `avcC` box.
    Avc {
        /// Bytes of each NAL unit's length prefix (1, 2 or 4).
        length_size: usize,
        /// Sequence parameter sets.
        sps: Vec<Vec<u8>>,
        /// Picture parameter sets.
        pps: Vec<Vec<u8>>,
    },
    /// Another sample entry type (`hvc1`, `hev1`, `vp09`, `av01`, ...).
    Other([u8; 4]),
}

/// A video track's index: where each sample is and when it is shown.
#[derive(Debug, Clone)]
pub struct VideoTrack {
    /// The codec and its configuration.
    pub codec: Codec,
    /// Width and height of the sample entry, pixels.
    pub size: (u32, u32),
    /// Ticks per second.
    pub timescale: u32,
    /// Byte offset and size of each sample, in decode order.
    pub samples: Vec<(u64, u32)>,
    /// Decode time plus composition offset of each sample, ticks, in decode order.
    pub pts: Vec<i64>,
}

/// The file's video tracks (`hdlr` `vide`), and whether the file is fragmented (`mvex`).
#[derive(Debug)]
pub struct Movie {
    /// The video tracks in file order.
    pub tracks: Vec<VideoTrack>,
    /// Whether `moov` has an `mvex` box (samples in `moof` fragments, not in the tables).
    pub fragmented: bool,
}

/// Reads the top-level boxes of `file` (`len` bytes), loads `moov` and indexes its video
/// tracks; every sample must lie inside the file. `max_samples` bounds each track.
pub fn read_movie(file: &mut File, len: u64, max_samples: u32) -> Result<Movie, String> {
    let mut at = 0u64;
    let mut moov: Option<(u64, u64)> = None;
    let mut first = true;
    while at < len {
        if len - at < 8 {
            return Err(format!("{} stray bytes at the end of the file", len - at));
        }
        let mut h = [0u8; 16];
        let n = (len - at).min(16) as usize;
        file.seek(SeekFrom::Start(at))
            .and_then(|_| file.read_exact(&mut h[..n]))
            .map_err(|e| format!("cannot read at byte {at}: {e}"))?;
        let kind = [h[4], h[5], h[6], h[7]];
        if first
            && ![b"ftyp", b"moov", b"mdat", b"free", b"wide", b"skip"]
                .iter()
                .any(|k| **k == kind)
        {
            return Err("not an MP4 file: it does not start with an `ftyp` box".into());
        }
        first = false;
        let (size, header) = match be_u32(&h, 0)? {
            0 => (len - at, 8u64),
            1 if n == 16 => (be_u64(&h, 8)?, 16),
            1 => return Err(format!("a 64-bit box size at byte {at} is cut off")),
            s => (u64::from(s), 8),
        };
        if size < header || size > len - at {
            return Err(format!(
                "the `{}` box at byte {at} of {size} bytes runs past the file ({} bytes left)",
                String::from_utf8_lossy(&kind),
                len - at
            ));
        }
        if &kind == b"moov" && moov.is_none() {
            moov = Some((at + header, size - header));
        }
        at += size;
    }
    let (start, size) = moov
        .ok_or("no `moov` box (the file's index): a recording cut off before it was finished?")?;
    if size > MAX_MOOV_BYTES {
        return Err(format!(
            "the `moov` box is {size} bytes (at most {MAX_MOOV_BYTES} are read)"
        ));
    }
    let mut buf = vec![0u8; size as usize];
    file.seek(SeekFrom::Start(start))
        .and_then(|_| file.read_exact(&mut buf))
        .map_err(|e| format!("cannot read `moov`: {e}"))?;
    let mut movie = Movie {
        tracks: Vec::new(),
        fragmented: false,
    };
    for b in boxes(&buf)? {
        match &b.kind {
            b"mvex" => movie.fragmented = true,
            b"trak" => {
                if let Some(t) = read_track(b.body, len, max_samples)? {
                    movie.tracks.push(t);
                }
            }
            _ => {}
        }
    }
    Ok(movie)
}

/// A `trak` body as a video track; `None` for other media.
fn read_track(trak: &[u8], file_len: u64, max_samples: u32) -> Result<Option<VideoTrack>, String> {
    let mdia = need(trak, b"mdia", "trak")?;
    let hdlr = need(mdia, b"hdlr", "mdia")?;
    if hdlr.get(8..12) != Some(b"vide") {
        return Ok(None);
    }
    let mdhd = need(mdia, b"mdhd", "mdia")?;
    let timescale = match mdhd.first() {
        Some(1) => be_u32(mdhd, 20)?,
        Some(0) => be_u32(mdhd, 12)?,
        v => return Err(format!("`mdhd` version {v:?}")),
    };
    if timescale == 0 {
        return Err("the video track's timescale is 0".into());
    }
    let minf = need(mdia, b"minf", "mdia")?;
    let stbl = need(minf, b"stbl", "minf")?;
    // Sample description: the first entry.
    let stsd = need(stbl, b"stsd", "stbl")?;
    let entries = stsd.get(8..).ok_or("`stsd` is cut off")?;
    let entry = boxes(entries)?
        .into_iter()
        .next()
        .ok_or("`stsd` has no sample entry")?;
    // A visual sample entry: 6 reserved, data reference index, 16 pre-defined/reserved, width,
    // height, ... 78 bytes, then its boxes.
    let size = (
        u32::from(be_u16(entry.body, 24)?),
        u32::from(be_u16(entry.body, 26)?),
    );
    let codec = if &entry.kind == b"avc1" || &entry.kind == b"avc3" {
        let ext = entry
            .body
            .get(78..)
            .ok_or("the `avc1` sample entry is cut off")?;
        let avcc = need(ext, b"avcC", "avc1")?;
        read_avcc(avcc)?
    } else {
        Codec::Other(entry.kind)
    };
    // Sizes.
    let stsz = need(stbl, b"stsz", "stbl")?;
    let uniform = be_u32(stsz, 4)?;
    let count = be_u32(stsz, 8)?;
    if count > max_samples {
        return Err(format!("{count} samples: more than {max_samples}"));
    }
    let sizes: Vec<u32> = if uniform != 0 {
        vec![uniform; count as usize]
    } else {
        let (_, t) = table(stsz, 8, 4, "stsz")?;
        t.chunks_exact(4)
            .map(|c| u32::from_be_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    // Chunk offsets.
    let offsets: Vec<u64> = if let Some(stco) = child(stbl, b"stco")? {
        let (_, t) = table(stco, 4, 4, "stco")?;
        t.chunks_exact(4)
            .map(|c| u64::from(u32::from_be_bytes([c[0], c[1], c[2], c[3]])))
            .collect()
    } else if let Some(co64) = child(stbl, b"co64")? {
        let (_, t) = table(co64, 4, 8, "co64")?;
        t.chunks_exact(8)
            .map(|c| u64::from_be_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect()
    } else {
        return Err("no `stco` or `co64` box in `stbl`".into());
    };
    // Samples per chunk.
    let stsc = need(stbl, b"stsc", "stbl")?;
    let (_, t) = table(stsc, 4, 12, "stsc")?;
    let runs: Vec<(u32, u32)> = t
        .chunks_exact(12)
        .map(|c| {
            (
                u32::from_be_bytes([c[0], c[1], c[2], c[3]]),
                u32::from_be_bytes([c[4], c[5], c[6], c[7]]),
            )
        })
        .collect();
    let mut samples = Vec::with_capacity(sizes.len());
    for (k, &(first_chunk, per_chunk)) in runs.iter().enumerate() {
        let next_first = runs.get(k + 1).map_or(u32::MAX, |r| r.0);
        if first_chunk == 0 || next_first <= first_chunk {
            return Err("the sample-to-chunk table (stsc) is not in increasing chunk order".into());
        }
        let last = (next_first - 1).min(offsets.len() as u32);
        for chunk in first_chunk..=last {
            let mut at = offsets[chunk as usize - 1];
            for _ in 0..per_chunk {
                let Some(&s) = sizes.get(samples.len()) else {
                    break;
                };
                let end = at.checked_add(u64::from(s)).filter(|&e| e <= file_len);
                if end.is_none() {
                    return Err(format!(
                        "sample {} ({s} bytes at byte {at}) lies outside the file",
                        samples.len() + 1
                    ));
                }
                samples.push((at, s));
                at += u64::from(s);
            }
            if samples.len() == sizes.len() {
                break;
            }
        }
        if samples.len() == sizes.len() {
            break;
        }
    }
    if samples.len() != sizes.len() {
        return Err(format!(
            "the chunk tables place {} of {} samples",
            samples.len(),
            sizes.len()
        ));
    }
    // Times.
    let n = samples.len();
    let stts = need(stbl, b"stts", "stbl")?;
    let (_, t) = table(stts, 4, 8, "stts")?;
    let mut pts: Vec<i64> = Vec::with_capacity(n);
    let mut time: i64 = 0;
    'stts: for c in t.chunks_exact(8) {
        let count = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
        let delta = u32::from_be_bytes([c[4], c[5], c[6], c[7]]);
        for _ in 0..count {
            if pts.len() == n {
                break 'stts;
            }
            pts.push(time);
            time = time
                .checked_add(i64::from(delta))
                .ok_or("the decode times (stts) overflow")?;
        }
    }
    if pts.len() < n {
        return Err(format!(
            "the time table (stts) covers {} of {n} samples",
            pts.len()
        ));
    }
    if let Some(ctts) = child(stbl, b"ctts")? {
        // Version 0 offsets are unsigned, version 1 signed; both read as i32 (as players do).
        let (_, t) = table(ctts, 4, 8, "ctts")?;
        let mut i = 0usize;
        'ctts: for c in t.chunks_exact(8) {
            let count = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
            let offset = i32::from_be_bytes([c[4], c[5], c[6], c[7]]);
            for _ in 0..count {
                if i == n {
                    break 'ctts;
                }
                pts[i] += i64::from(offset);
                i += 1;
            }
        }
        if i < n {
            return Err(format!(
                "the composition offsets (ctts) cover {i} of {n} samples"
            ));
        }
    }
    Ok(Some(VideoTrack {
        codec,
        size,
        timescale,
        samples,
        pts,
    }))
}

/// The `avcC` box (ISO/IEC 14496-15 AVCDecoderConfigurationRecord).
pub(crate) fn read_avcc(b: &[u8]) -> Result<Codec, String> {
    let cut = || "the `avcC` box is cut off".to_string();
    if b.len() < 6 {
        return Err(cut());
    }
    let length_size = usize::from(b[4] & 3) + 1;
    if length_size == 3 {
        return Err("`avcC` gives a NAL length size of 3 bytes (must be 1, 2 or 4)".into());
    }
    let mut at = 5;
    let sets = |count: usize, at: &mut usize| -> Result<Vec<Vec<u8>>, String> {
        let mut v = Vec::with_capacity(count);
        for _ in 0..count {
            let len = usize::from(be_u16(b, *at).map_err(|_| cut())?);
            let unit = b.get(*at + 2..*at + 2 + len).ok_or_else(cut)?;
            v.push(unit.to_vec());
            *at += 2 + len;
        }
        Ok(v)
    };
    let n_sps = usize::from(b[at] & 0x1f);
    at += 1;
    let sps = sets(n_sps, &mut at)?;
    let n_pps = usize::from(*b.get(at).ok_or_else(cut)?);
    at += 1;
    let pps = sets(n_pps, &mut at)?;
    if sps.is_empty() || pps.is_empty() {
        return Err("the `avcC` box has no SPS or no PPS".into());
    }
    Ok(Codec::Avc {
        length_size,
        sps,
        pps,
    })
}
