//! Plain image buffers shared by readers, motion compensators, detectors and segmenters.
//!
//! These are deliberately simple row-major buffers (no dependency on an image crate) so that every
//! plugin can read them; `rotrack-io` converts from and to files.

/// The RGB colour (each in [0, 1]) of hue `hue6` (in sextants: [0, 6) covers the circle, red at
/// 0), saturation `s` and value `v`, each in [0, 1]: the usual hexcone conversion.
pub fn hsv_to_rgb(hue6: f64, s: f64, v: f64) -> [f64; 3] {
    let c = v * s;
    let x = c * (1.0 - ((hue6 % 2.0) - 1.0).abs());
    let (r, g, b) = match hue6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, R, G, B.
    pub data: Vec<u8>,
}

impl ColorImage {
    /// Wraps a buffer, checking its length.
    pub fn new(width: u32, height: u32, data: Vec<u8>) -> Option<Self> {
        (data.len() == width as usize * height as usize * 3).then_some(ColorImage {
            width,
            height,
            data,
        })
    }

    /// A black image.
    pub fn zeros(width: u32, height: u32) -> Self {
        ColorImage {
            width,
            height,
            data: vec![0; width as usize * height as usize * 3],
        }
    }

    /// The RGB triple at `(x, y)`.
    #[inline]
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Luma (BT.601, as OpenCV's `COLOR_RGB2GRAY`) as `f32` in 0..255, row-major.
    pub fn to_gray_f32(&self) -> Vec<f32> {
        self.data
            .chunks_exact(3)
            .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
            .collect()
    }
}

/// An aligned 16-bit depth image: raw units times `scale_m` gives metres; 0 means no depth.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Raw depth values, row-major.
    pub data: Vec<u16>,
    /// Metres per raw unit (0.001 for millimetre PNGs).
    pub scale_m: f64,
}

impl DepthImage {
    /// Depth in metres at `(x, y)`, `None` where the pixel has no depth (0) or lies outside.
    #[inline]
    pub fn depth_m(&self, x: i64, y: i64) -> Option<f64> {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return None;
        }
        let raw = self.data[y as usize * self.width as usize + x as usize];
        (raw != 0).then_some(raw as f64 * self.scale_m)
    }
}

/// A binary mask in image coordinates, from a segmenter.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    /// Width in pixels (the frame's width).
    pub width: u32,
    /// Height in pixels (the frame's height).
    pub height: u32,
    /// One byte per pixel: 1 inside, 0 outside.
    pub data: Vec<u8>,
    /// The segmenter's own quality estimate (MobileSAM's predicted IoU), 1 when it has none.
    pub score: f32,
}

impl Mask {
    /// Whether `(x, y)` is inside the mask (false outside the image).
    #[inline]
    pub fn contains(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && x < self.width as i64
            && y < self.height as i64
            && self.data[y as usize * self.width as usize + x as usize] != 0
    }

    /// Number of pixels inside.
    pub fn area(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }

    /// The bounding box of the mask pixels `[x1, y1, x2, y2]` (inclusive pixel indices), if any.
    pub fn bounding_box(&self) -> Option<[u32; 4]> {
        let (mut x1, mut y1, mut x2, mut y2) = (u32::MAX, u32::MAX, 0, 0);
        let mut any = false;
        for y in 0..self.height {
            let row = &self.data[(y * self.width) as usize..((y + 1) * self.width) as usize];
            for (x, &v) in row.iter().enumerate() {
                if v != 0 {
                    any = true;
                    x1 = x1.min(x as u32);
                    x2 = x2.max(x as u32);
                    y1 = y1.min(y);
                    y2 = y2.max(y);
                }
            }
        }
        any.then_some([x1, y1, x2, y2])
    }
}

/// The mask a segmenter returned for one track on one frame, cropped to the rectangle around its
/// pixels (what a run keeps of its masks, for pictures: see `RunOutput::masks` in rotrack-pipeline).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrackMask {
    /// 1-based frame the mask was computed on.
    pub frame: u32,
    /// The track.
    pub id: u64,
    /// Left column of the crop in the frame.
    pub x: u32,
    /// Top row of the crop in the frame.
    pub y: u32,
    /// Crop width in pixels (at least 1).
    pub width: u32,
    /// Crop height in pixels (at least 1).
    pub height: u32,
    /// `width * height` bytes, row-major: 1 inside, 0 outside.
    pub data: Vec<u8>,
    /// The background points of the prompt the mask answered (e.g. `[locate] background_point`'s
    /// occluded pixel), rounded to frame pixels; empty when the prompt had none, or when the mask
    /// was read from a masks file written before they were kept.
    pub background: Vec<(u32, u32)>,
}

impl TrackMask {
    /// The mask with the prompt's background `points` (frame pixels; rounded, and those left of
    /// or above the frame dropped) as [`TrackMask::background`].
    pub fn with_background(mut self, points: &[(f64, f64)]) -> Self {
        self.background = points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|p| (p.0.round(), p.1.round()))
            .filter(|p| {
                p.0 >= 0.0 && p.1 >= 0.0 && p.0 <= u32::MAX as f64 && p.1 <= u32::MAX as f64
            })
            .map(|p| (p.0 as u32, p.1 as u32))
            .collect();
        self
    }

    /// `mask` cropped to its bounding box, `None` when it has no pixel.
    pub fn crop(frame: u32, id: u64, mask: &Mask) -> Option<Self> {
        let [x1, y1, x2, y2] = mask.bounding_box()?;
        let (w, h) = (x2 - x1 + 1, y2 - y1 + 1);
        let mut data = Vec::with_capacity(w as usize * h as usize);
        for y in y1..=y2 {
            let row = (y * mask.width) as usize;
            data.extend(
                mask.data[row + x1 as usize..=row + x2 as usize]
                    .iter()
                    .map(|&v| u8::from(v != 0)),
            );
        }
        Some(TrackMask {
            frame,
            id,
            x: x1,
            y: y1,
            width: w,
            height: h,
            data,
            background: Vec::new(),
        })
    }

    /// Whether the frame pixel `(x, y)` is inside the mask (false outside the crop).
    #[inline]
    pub fn contains(&self, x: i64, y: i64) -> bool {
        let (cx, cy) = (x - self.x as i64, y - self.y as i64);
        cx >= 0
            && cy >= 0
            && cx < self.width as i64
            && cy < self.height as i64
            && self.data[cy as usize * self.width as usize + cx as usize] != 0
    }

    /// Number of pixels inside.
    pub fn area(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }
}

#[cfg(test)]
mod track_mask_tests {
    use super::*;

    #[test]
    fn crop_keeps_the_pixels_and_their_frame_position() {
        let (w, h) = (8u32, 6u32);
        let mut data = vec![0u8; (w * h) as usize];
        for (x, y) in [(2, 1), (5, 1), (3, 4)] {
            data[y * w as usize + x] = 1;
        }
        let mask = Mask {
            width: w,
            height: h,
            data,
            score: 1.0,
        };
        let c = TrackMask::crop(7, 3, &mask).unwrap();
        assert_eq!((c.x, c.y, c.width, c.height), (2, 1, 4, 4));
        for y in -1..h as i64 + 1 {
            for x in -1..w as i64 + 1 {
                assert_eq!(c.contains(x, y), mask.contains(x, y), "({x}, {y})");
            }
        }
        let empty = Mask {
            width: w,
            height: h,
            data: vec![0; (w * h) as usize],
            score: 1.0,
        };
        assert_eq!(TrackMask::crop(1, 1, &empty), None);
        let b = c.with_background(&[(3.4, 1.6), (-2.0, 1.0), (f64::NAN, 0.0), (0.0, 0.0)]);
        assert_eq!(b.background, [(3, 2), (0, 0)]);
    }
}
