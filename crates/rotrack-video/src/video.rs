//! An H.264 video in an MP4 (ISO base media) or Matroska file as a frame source: [`crate::demux`]
//! or [`crate::mkv`] indexes the container, Cisco's OpenH264 (the `openh264` crate, built from
//! source) decodes the frames.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use openh264::decoder::{DecodedYUV, Decoder, DecoderConfig, Flush};
use openh264::formats::YUVSource;
use rotrack_core::{ColorImage, Error, Frame, ImuSample, Result};
use rotrack_source::{FrameSource, SeqInfo, MAX_IMAGE_SIDE, MAX_SEQ_LENGTH};

use crate::avc::sample_to_annex_b;
use crate::demux::{read_movie, Codec, VideoTrack};
use crate::mkv::{read_mkv, MkvTrack};

/// File extensions read as MP4 video (case-insensitive).
pub const VIDEO_EXTENSIONS: &[&str] = &["mp4", "m4v", "mov", "mkv"];

/// Whether `path` names a video file this crate reads (by extension: `.mp4`, `.m4v`, `.mov`,
/// `.mkv`).
pub fn is_video_file(path: &Path) -> bool {
    path.is_file()
        && path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| VIDEO_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// A video file's frames, in presentation order, each stamped with its presentation time
/// (seconds from the first frame). Colour is BT.601 limited range (what H.264 encoders write by
/// default from RGB). No depth, IMU or intrinsics. `det/` and `gt/` are looked up in the
/// companion folder `<stem>/` beside the file, as for recordings.
pub struct VideoFile {
    path: PathBuf,
    dir: PathBuf,
    info: SeqInfo,
    file: File,
    /// Byte offset and size of each sample, decode order.
    sample_at: Vec<(u64, u32)>,
    samples: u32,
    /// The next sample to decode (1-based).
    next_sample: u32,
    /// SPS and PPS as Annex B, sent before the first sample.
    parameter_sets: Vec<u8>,
    length_size: usize,
    decoder: Option<Decoder>,
    flushed: bool,
    times: Vec<f64>,
    pending: VecDeque<ColorImage>,
    next: u32,
    /// Whether frames are decoded (set by the first `next_frame`).
    decoding: Option<bool>,
    buf: Vec<u8>,
    failed: bool,
    imu_empty: Arc<[ImuSample]>,
}

impl std::fmt::Debug for VideoFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoFile")
            .field("path", &self.path)
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

fn bad(path: &Path, message: impl Into<String>) -> Error {
    Error::parse(path, 0, message)
}

impl VideoFile {
    /// Opens a video (MP4 family by default, Matroska for `.mkv`): its first H.264 track, with
    /// the presentation time of every frame from the container. A file that is not of its
    /// container, a track of another codec (H.265 is named, with the `ffmpeg` line that
    /// converts it), a fragmented MP4 or inconsistent tables are errors naming the file.
    pub fn open(path: &Path) -> Result<Self> {
        let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
        let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let is_mkv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mkv"));
        let track = if is_mkv {
            match read_mkv(&mut file, size, MAX_SEQ_LENGTH).map_err(|m| bad(path, m))? {
                MkvTrack::Video(t) => t,
                MkvTrack::Other(codec) => {
                    return Err(bad(
                        path,
                        format!(
                            "the video is `{codec}`, which is not decoded here, only H.264 (V_MPEG4/ISO/AVC): convert it with `ffmpeg -i in.mkv -c:v libx264 out.mp4`"
                        ),
                    ))
                }
            }
        } else {
            mp4_track(path, &mut file, size)?
        };
        let Codec::Avc {
            length_size,
            sps,
            pps,
        } = &track.codec
        else {
            unreachable!("found as H.264 above")
        };
        let samples = track.samples.len() as u32;
        if samples == 0 {
            return Err(bad(path, "the video track has no frames"));
        }
        let (w, h) = track.size;
        if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
            return Err(bad(path, format!("video size {w}x{h}")));
        }
        let mut parameter_sets = Vec::new();
        for u in sps.iter().chain(pps) {
            parameter_sets.extend_from_slice(&crate::avc::START_CODE);
            parameter_sets.extend_from_slice(u);
        }
        let length_size = *length_size;
        let times = presentation_times(&track.pts, track.timescale);
        let frame_rate = frame_rate_of(&times);
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "video".into());
        let ext = path
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let info = SeqInfo {
            name: name.clone(),
            im_dir: String::new(),
            frame_rate,
            seq_length: samples,
            im_width: w,
            im_height: h,
            im_ext: ext,
        };
        Ok(VideoFile {
            path: path.to_path_buf(),
            dir: path.with_file_name(&name),
            info,
            file,
            sample_at: track.samples,
            samples,
            next_sample: 1,
            parameter_sets,
            length_size,
            decoder: None,
            flushed: false,
            times,
            pending: VecDeque::new(),
            next: 1,
            decoding: None,
            buf: Vec::new(),
            failed: false,
            imu_empty: Arc::from(Vec::new()),
        })
    }

    /// The video file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Each frame's presentation time in seconds from the first frame, in frame order.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    fn frame_err(&mut self, index: u32, message: String) -> Error {
        self.failed = true;
        Error::frame(index, format!("{}: {message}", self.path.display()))
    }

    /// Decodes samples until a picture comes out (or the stream is flushed); the pictures go to
    /// `pending` in the order the decoder gives them (presentation order).
    fn decode_more(&mut self, index: u32) -> Result<()> {
        let (w, h) = (self.info.im_width as usize, self.info.im_height as usize);
        while self.pending.is_empty() && !self.flushed {
            if self.decoder.is_none() {
                let config = DecoderConfig::new().flush_after_decode(Flush::NoFlush);
                let d = Decoder::with_api_config(openh264::OpenH264API::from_source(), config)
                    .map_err(|e| {
                        self.frame_err(index, format!("cannot start the H.264 decoder: {e}"))
                    })?;
                self.decoder = Some(d);
            }
            if self.next_sample > self.samples {
                let decoder = self.decoder.as_mut().expect("made above");
                let rest = decoder.flush_remaining().map_err(|e| e.to_string());
                let rest: Vec<std::result::Result<ColorImage, String>> = match rest {
                    Ok(frames) => frames.iter().map(|y| to_rgb(y, w, h)).collect(),
                    Err(e) => vec![Err(e)],
                };
                self.flushed = true;
                for r in rest {
                    match r {
                        Ok(img) => self.pending.push_back(img),
                        Err(m) => {
                            return Err(
                                self.frame_err(index, format!("decoding the last frames: {m}"))
                            )
                        }
                    }
                }
                break;
            }
            let s = self.next_sample;
            self.next_sample += 1;
            let (at, len) = self.sample_at[s as usize - 1];
            let mut bytes = vec![0u8; len as usize];
            if let Err(e) = self
                .file
                .seek(SeekFrom::Start(at))
                .and_then(|_| self.file.read_exact(&mut bytes))
            {
                return Err(self.frame_err(index, format!("cannot read sample {s}: {e}")));
            }
            self.buf.clear();
            if s == 1 {
                self.buf.extend_from_slice(&self.parameter_sets);
            }
            if let Err(m) = sample_to_annex_b(&bytes, self.length_size, &mut self.buf) {
                return Err(self.frame_err(index, format!("sample {s}: {m}")));
            }
            let decoder = self.decoder.as_mut().expect("made above");
            let got = match decoder.decode(&self.buf) {
                Ok(Some(y)) => Some(to_rgb(&y, w, h)),
                Ok(None) => None,
                Err(e) => Some(Err(format!("cannot decode: {e}"))),
            };
            match got {
                Some(Ok(img)) => self.pending.push_back(img),
                Some(Err(m)) => return Err(self.frame_err(index, format!("sample {s}: {m}"))),
                None => {}
            }
        }
        Ok(())
    }
}

/// The first H.264 track of an MP4 file.
fn mp4_track(path: &Path, file: &mut File, size: u64) -> Result<VideoTrack> {
    let movie = read_movie(file, size, MAX_SEQ_LENGTH).map_err(|m| bad(path, m))?;
    if movie.fragmented {
        return Err(bad(
            path,
            "a fragmented MP4 (moof boxes) is not read; remux it with `ffmpeg -i in.mp4 -c copy -movflags +faststart out.mp4`",
        ));
    }
    let n_tracks = movie.tracks.len();
    let others: Vec<String> = movie
        .tracks
        .iter()
        .filter_map(|t| match t.codec {
            Codec::Other(k) => Some(String::from_utf8_lossy(&k).into_owned()),
            Codec::Avc { .. } => None,
        })
        .collect();
    movie
        .tracks
        .into_iter()
        .find(|t| matches!(t.codec, Codec::Avc { .. }))
        .ok_or_else(|| {
            let hevc = others.iter().any(|k| k == "hvc1" || k == "hev1");
            bad(
                path,
                if hevc {
                    "the video is H.265 (HEVC), which is not decoded here, only H.264: convert it with `ffmpeg -i in.mp4 -c:v libx264 out.mp4`".to_string()
                } else if n_tracks == 0 {
                    "no video track".to_string()
                } else {
                    format!("no H.264 video track (the video is `{}`)", others.join("`, `"))
                },
            )
        })
}

/// The decoded picture as RGB, which must have the container's size.
fn to_rgb(y: &DecodedYUV<'_>, w: usize, h: usize) -> std::result::Result<ColorImage, String> {
    let (dw, dh) = y.dimensions();
    if (dw, dh) != (w, h) {
        return Err(format!(
            "the decoded picture is {dw}x{dh} but the container says {w}x{h}"
        ));
    }
    let mut data = vec![0u8; w * h * 3];
    y.write_rgb8(&mut data);
    Ok(ColorImage {
        width: w as u32,
        height: h as u32,
        data,
    })
}

/// The presentation times (ticks) sorted, in seconds from the first.
fn presentation_times(pts: &[i64], timescale: u32) -> Vec<f64> {
    let mut pts = pts.to_vec();
    pts.sort_unstable();
    let first = pts.first().copied().unwrap_or(0);
    pts.iter()
        .map(|&p| (p - first) as f64 / f64::from(timescale))
        .collect()
}

/// Frames per second from the median interval of sorted times (30 when there is one frame).
fn frame_rate_of(times: &[f64]) -> f64 {
    let mut d: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if d.is_empty() {
        return 30.0;
    }
    d.sort_by(f64::total_cmp);
    1.0 / d[d.len() / 2]
}

impl FrameSource for VideoFile {
    fn info(&self) -> &SeqInfo {
        &self.info
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>> {
        if self.failed || self.next > self.samples {
            return None;
        }
        let index = self.next;
        let decoding = *self.decoding.get_or_insert(load_color);
        if load_color && !decoding {
            return Some(Err(self.frame_err(
                index,
                "colour asked for after earlier frames were read without it (open the video again)"
                    .into(),
            )));
        }
        let color = if decoding {
            if let Err(e) = self.decode_more(index) {
                return Some(Err(e));
            }
            match self.pending.pop_front() {
                Some(img) => Some(Arc::new(img)),
                None => {
                    let m = format!(
                        "the decoder gave {} pictures for {} samples",
                        index - 1,
                        self.samples
                    );
                    return Some(Err(self.frame_err(index, m)));
                }
            }
        } else {
            None
        };
        self.next += 1;
        Some(Ok(Frame::image_only(
            index,
            self.times[index as usize - 1],
            (self.info.im_width, self.info.im_height),
            if load_color { color } else { None },
            self.imu_empty.clone(),
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_from_times() {
        assert!((frame_rate_of(&[0.0, 0.04, 0.08, 0.12]) - 25.0).abs() < 1e-9);
        assert_eq!(frame_rate_of(&[0.0]), 30.0);
    }
}
