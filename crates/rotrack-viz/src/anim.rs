//! Animated GIFs of a run, written frame by frame.
//!
//! Frames are scaled down by an integer factor (box filter) and mapped onto one fixed 252-colour
//! palette (6 x 7 x 6 levels of red, green and blue) with 4x4 ordered dithering: no per-frame
//! palette search, so a frame costs about as much as copying it, and the file plays everywhere.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use rotrack_core::{ColorImage, Error, Result};

const LEVELS: [u32; 3] = [6, 7, 6];

/// 4x4 Bayer matrix, values 0..16.
const BAYER: [[i32; 4]; 4] = [[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]];

fn palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(256 * 3);
    for r in 0..LEVELS[0] {
        for g in 0..LEVELS[1] {
            for b in 0..LEVELS[2] {
                for (v, n) in [(r, LEVELS[0]), (g, LEVELS[1]), (b, LEVELS[2])] {
                    p.push((v * 255 / (n - 1)) as u8);
                }
            }
        }
    }
    p.resize(256 * 3, 0);
    p
}

/// Writes an animated GIF (looping forever), one [`push`](Self::push) per frame. The file appears
/// under its name only when [`finish`](Self::finish) succeeds.
pub struct GifWriter {
    path: PathBuf,
    tmp: PathBuf,
    encoder: Option<gif::Encoder<BufWriter<File>>>,
    scale: u32,
    width: u16,
    height: u16,
    delay_cs: u16,
    frames: usize,
}

impl std::fmt::Debug for GifWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GifWriter")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish()
    }
}

fn gif_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::parse(path, 0, format!("cannot write GIF: {e}"))
}

impl GifWriter {
    /// A GIF of `width` x `height` frames shrunk by `scale` (1: full size), shown at `fps`.
    pub fn create(path: &Path, width: u32, height: u32, scale: u32, fps: f64) -> Result<Self> {
        let scale = scale.max(1);
        let (w, h) = (width / scale, height / scale);
        if w == 0 || h == 0 || w > u16::MAX as u32 || h > u16::MAX as u32 {
            return Err(gif_err(
                path,
                format!("a {width}x{height} frame shrunk by {scale} does not fit a GIF"),
            ));
        }
        let tmp = rotrack_io::atomic::temporary_path(path);
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut encoder = gif::Encoder::new(BufWriter::new(file), w as u16, h as u16, &palette())
            .map_err(|e| gif_err(path, e))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| gif_err(path, e))?;
        let fps = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            10.0
        };
        Ok(GifWriter {
            path: path.to_path_buf(),
            tmp,
            encoder: Some(encoder),
            scale,
            width: w as u16,
            height: h as u16,
            delay_cs: (100.0 / fps).round().clamp(2.0, 6000.0) as u16,
            frames: 0,
        })
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends a frame; it must have the size given to [`create`](Self::create).
    pub fn push(&mut self, img: &ColorImage) -> Result<()> {
        let indexed = self.quantise(img)?;
        let frame = gif::Frame {
            width: self.width,
            height: self.height,
            delay: self.delay_cs,
            buffer: std::borrow::Cow::Owned(indexed),
            ..gif::Frame::default()
        };
        let path = self.path.clone();
        self.encoder
            .as_mut()
            .ok_or_else(|| gif_err(&path, "writer already finished"))?
            .write_frame(&frame)
            .map_err(|e| gif_err(&path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// `img` shrunk and mapped onto the palette.
    fn quantise(&self, img: &ColorImage) -> Result<Vec<u8>> {
        let s = self.scale;
        let (w, h) = (self.width as u32, self.height as u32);
        if img.width / s != w || img.height / s != h {
            return Err(gif_err(
                &self.path,
                format!(
                    "frame {} is {}x{}, the animation's frames are {}x{} (before shrinking by {s})",
                    self.frames + 1,
                    img.width,
                    img.height,
                    w * s,
                    h * s
                ),
            ));
        }
        let mut out = Vec::with_capacity((w * h) as usize);
        let n = s * s;
        for y in 0..h {
            for x in 0..w {
                let mut sum = [0u32; 3];
                for dy in 0..s {
                    let row = ((y * s + dy) * img.width + x * s) as usize * 3;
                    for px in img.data[row..row + 3 * s as usize].chunks_exact(3) {
                        sum[0] += px[0] as u32;
                        sum[1] += px[1] as u32;
                        sum[2] += px[2] as u32;
                    }
                }
                let d = BAYER[(y & 3) as usize][(x & 3) as usize];
                let mut idx = 0u32;
                for (c, levels) in sum.iter().zip(LEVELS) {
                    let v = (c / n) as i32;
                    // In 1/32 steps of one quantisation level, offset by the dither threshold.
                    let scaled = v * (levels as i32 - 1) * 32 / 255;
                    let q = ((scaled + 2 * d + 1) / 32).min(levels as i32 - 1);
                    idx = idx * levels + q as u32;
                }
                out.push(idx as u8);
            }
        }
        Ok(out)
    }

    /// Ends the animation and moves the file to its name.
    pub fn finish(mut self) -> Result<usize> {
        let encoder = self
            .encoder
            .take()
            .ok_or_else(|| gif_err(&self.path, "writer already finished"))?;
        let buf = encoder.into_inner().map_err(|e| Error::io(&self.tmp, e))?;
        let file = buf
            .into_inner()
            .map_err(|e| Error::io(&self.tmp, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(&self.tmp, e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::io(&self.path, e))?;
        Ok(self.frames)
    }
}

impl Drop for GifWriter {
    fn drop(&mut self) {
        // Not finished: leave nothing behind.
        if self.encoder.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_decode_with_their_count_size_and_colours() {
        let dir = std::env::temp_dir().join(format!("rotrack-gif-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.gif");
        let mut w = GifWriter::create(&path, 64, 48, 2, 30.0).unwrap();
        for i in 0..5u8 {
            let mut data = vec![0u8; 64 * 48 * 3];
            // Left half red, right half a grey that changes per frame.
            for (p, px) in data.chunks_exact_mut(3).enumerate() {
                if p % 64 < 32 {
                    px.copy_from_slice(&[255, 0, 0]);
                } else {
                    px.fill(i * 50);
                }
            }
            w.push(&ColorImage::new(64, 48, data).unwrap()).unwrap();
        }
        assert!(!path.exists(), "only finish() gives the file its name");
        assert_eq!(w.finish().unwrap(), 5);
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut d = opts.read_info(File::open(&path).unwrap()).unwrap();
        let mut n = 0;
        while let Some(f) = d.read_next_frame().unwrap() {
            assert_eq!((f.width, f.height), (32, 24));
            assert_eq!(f.delay, 3);
            assert_eq!(&f.buffer[..4], &[255, 0, 0, 255]);
            n += 1;
        }
        assert_eq!(n, 5);
        let mut bad = GifWriter::create(&dir.join("b.gif"), 64, 48, 1, 30.0).unwrap();
        let msg = bad
            .push(&ColorImage::new(2, 2, vec![0; 12]).unwrap())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("b.gif") && msg.contains("2x2"), "{msg}");
        drop(bad);
        assert!(!dir.join("b.gif").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
