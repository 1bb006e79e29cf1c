//! Frames to an H.264 MP4 file (OpenH264's encoder, the `mp4` crate's writer).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use openh264::encoder::{
    BitRate, Encoder, EncoderConfig, FrameRate, FrameType, QpRange, RateControlMode,
};
use openh264::formats::{RgbSliceU8, YUVBuffer};
use rotrack_core::{ColorImage, Error, Result};

use crate::avc::{annex_b_units, nal, nal_type, units_to_sample};

/// The track's time unit: 90 kHz, the video convention (exact for 24, 25, 30, 50 and 60 fps).
const TIMESCALE: u32 = 90_000;

/// Writes RGB frames of one size as an H.264 (constrained baseline) MP4 at a fixed frame rate.
/// Odd widths or heights lose their last column or row (4:2:0 needs even sizes). The file is
/// complete only after [`Mp4Writer::finish`].
pub struct Mp4Writer {
    path: PathBuf,
    encoder: Encoder,
    writer: Option<mp4::Mp4Writer<BufWriter<File>>>,
    width: u32,
    height: u32,
    frame_rate: f64,
    frames: u64,
    yuv: YUVBuffer,
    crop: Vec<u8>,
}

impl std::fmt::Debug for Mp4Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mp4Writer")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

fn err(path: &Path, m: impl std::fmt::Display) -> Error {
    Error::parse(path, 0, format!("cannot write the video: {m}"))
}

impl Mp4Writer {
    /// Starts `path` for frames of `width` x `height` at `frame_rate` frames per second (finite,
    /// in (0, 1000]). Quantisation is fixed within QP 18-30 (no frame is dropped), which keeps
    /// drawn lines and labels sharp.
    pub fn create(path: &Path, width: u32, height: u32, frame_rate: f64) -> Result<Self> {
        if !(frame_rate.is_finite() && frame_rate > 0.0 && frame_rate <= 1000.0) {
            return Err(err(
                path,
                format!("frame rate {frame_rate} (must lie in (0, 1000])"),
            ));
        }
        let (w, h) = (width & !1, height & !1);
        if w < 16 || h < 16 || w > 4096 || h > 4096 {
            return Err(err(
                path,
                format!("size {width}x{height} (16 to 4096 pixels a side)"),
            ));
        }
        let bps = (f64::from(w) * f64::from(h) * frame_rate * 0.2).clamp(2e5, 5e7) as u32;
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(bps))
            .max_frame_rate(FrameRate::from_hz(frame_rate as f32))
            // Every frame is kept (a drawn video must have them all), so the rate is not
            // policed by dropping frames: quantisation alone, bounded to keep quality.
            .rate_control_mode(RateControlMode::Off)
            .qp(QpRange::new(18, 30))
            .skip_frames(false);
        let encoder = Encoder::with_api_config(openh264::OpenH264API::from_source(), config)
            .map_err(|e| err(path, format!("cannot start the H.264 encoder: {e}")))?;
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let config = mp4::Mp4Config {
            major_brand: str::parse("isom").expect("a four-character code"),
            minor_version: 512,
            compatible_brands: ["isom", "iso2", "avc1", "mp41"]
                .iter()
                .map(|b| str::parse(b).expect("a four-character code"))
                .collect(),
            timescale: 1000,
        };
        let writer =
            mp4::Mp4Writer::write_start(BufWriter::new(file), &config).map_err(|e| err(path, e))?;
        Ok(Mp4Writer {
            path: path.to_path_buf(),
            encoder,
            writer: Some(writer),
            width: w,
            height: h,
            frame_rate,
            frames: 0,
            yuv: YUVBuffer::new(w as usize, h as usize),
            crop: Vec::new(),
        })
    }

    /// The encoded size (the frame size rounded down to even).
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Encodes one frame, which must be at least the writer's size (a larger one is an error
    /// unless it is the odd size rounded down).
    pub fn write(&mut self, img: &ColorImage) -> Result<()> {
        if (img.width & !1, img.height & !1) != (self.width, self.height) {
            return Err(err(
                &self.path,
                format!(
                    "frame {} is {}x{}, the video is {}x{}",
                    self.frames + 1,
                    img.width,
                    img.height,
                    self.width,
                    self.height
                ),
            ));
        }
        let (w, h) = (self.width as usize, self.height as usize);
        let rgb: &[u8] = if (img.width, img.height) == (self.width, self.height) {
            &img.data
        } else {
            self.crop.clear();
            for row in img.data.chunks_exact(img.width as usize * 3).take(h) {
                self.crop.extend_from_slice(&row[..w * 3]);
            }
            &self.crop
        };
        self.yuv.read_rgb8(RgbSliceU8::new(rgb, (w, h)));
        let stream = self
            .encoder
            .encode(&self.yuv)
            .map_err(|e| err(&self.path, format!("frame {}: {e}", self.frames + 1)))?;
        let is_idr = matches!(stream.frame_type(), FrameType::IDR | FrameType::I);
        let annex = stream.to_vec();
        let units = annex_b_units(&annex);
        let (start, end) = (self.time_of(self.frames), self.time_of(self.frames + 1));
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| err(&self.path, "already finished"))?;
        if self.frames == 0 {
            let sps = units.iter().find(|u| nal_type(u) == Some(nal::SPS));
            let pps = units.iter().find(|u| nal_type(u) == Some(nal::PPS));
            let (Some(sps), Some(pps)) = (sps, pps) else {
                return Err(err(&self.path, "the encoder's first frame has no SPS/PPS"));
            };
            let track = mp4::TrackConfig {
                track_type: mp4::TrackType::Video,
                timescale: TIMESCALE,
                language: "und".into(),
                media_conf: mp4::MediaConfig::AvcConfig(mp4::AvcConfig {
                    width: self.width as u16,
                    height: self.height as u16,
                    seq_param_set: sps.to_vec(),
                    pic_param_set: pps.to_vec(),
                }),
            };
            writer.add_track(&track).map_err(|e| err(&self.path, e))?;
        }
        let picture: Vec<&[u8]> = units
            .into_iter()
            .filter(|u| !matches!(nal_type(u), Some(nal::SPS | nal::PPS)))
            .collect();
        let sample = mp4::Mp4Sample {
            start_time: start,
            duration: (end - start) as u32,
            rendering_offset: 0,
            is_sync: is_idr || picture.iter().any(|u| nal_type(u) == Some(nal::IDR)),
            bytes: mp4::Bytes::from(units_to_sample(&picture)),
        };
        writer
            .write_sample(1, &sample)
            .map_err(|e| err(&self.path, e))?;
        self.frames += 1;
        Ok(())
    }

    fn time_of(&self, frame: u64) -> u64 {
        (frame as f64 * f64::from(TIMESCALE) / self.frame_rate).round() as u64
    }

    /// Writes the index (`moov`) and closes the file; returns the frames written. A video with no
    /// frame is an error (and the file is removed).
    pub fn finish(mut self) -> Result<u64> {
        let mut writer = self
            .writer
            .take()
            .ok_or_else(|| err(&self.path, "already finished"))?;
        if self.frames == 0 {
            drop(writer);
            let _ = std::fs::remove_file(&self.path);
            return Err(err(&self.path, "no frame was written"));
        }
        writer.write_end().map_err(|e| err(&self.path, e))?;
        use std::io::Write;
        writer
            .into_writer()
            .flush()
            .map_err(|e| Error::io(&self.path, e))?;
        Ok(self.frames)
    }
}
