//! # rotrack-example-ball-detector
//!
//! An example of extending ROTrack to a non-human target with a detector plugin crate and nothing
//! else: a colour-blob detector for a ball. Pixels whose HSV colour lies in a hue band (with enough
//! saturation and brightness) are grouped into 4-connected blobs; each blob large enough becomes a
//! detection whose score is its roundness (blob area over the area of the ellipse inscribed in its
//! box, capped at 1), so a ball scores near 1 and a square patch of the same colour lower.
//!
//! It is registered as detector kind `color-blob` with [`rotrack_core::register_component!`] and
//! selected in a tracker config:
//! ```toml
//! [detector]
//! kind = "color-blob"
//! hue_min = 10.0        # degrees, 0..360; hue_min > hue_max wraps through red
//! hue_max = 40.0
//! sat_min = 0.5         # 0..1
//! val_min = 0.3         # 0..1
//! min_area = 30         # pixels
//! ```
//! Defaults: the values above (an orange ball). See the README for the three steps.

use rotrack_core::registry::BuildContext;
use rotrack_core::{BBox, ColorImage, Detection, Detector, Error, Frame, Result};
use serde::{Deserialize, Serialize};

/// Config of the `color-blob` detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ColorBlobConfig {
    /// Lower end of the hue band, degrees.
    pub hue_min: f32,
    /// Upper end of the hue band, degrees (below `hue_min` to wrap through 0).
    pub hue_max: f32,
    /// Minimum saturation, 0..1.
    pub sat_min: f32,
    /// Minimum value (brightness), 0..1.
    pub val_min: f32,
    /// Minimum blob area in pixels.
    pub min_area: usize,
}

impl Default for ColorBlobConfig {
    fn default() -> Self {
        ColorBlobConfig {
            hue_min: 10.0,
            hue_max: 40.0,
            sat_min: 0.5,
            val_min: 0.3,
            min_area: 30,
        }
    }
}

/// The colour-blob detector.
#[derive(Debug, Clone)]
pub struct ColorBlobDetector {
    config: ColorBlobConfig,
}

impl ColorBlobDetector {
    /// A detector with this config (validated).
    pub fn new(config: ColorBlobConfig) -> std::result::Result<Self, String> {
        let in_unit = |v: f32| (0.0..=1.0).contains(&v);
        if !(0.0..=360.0).contains(&config.hue_min) || !(0.0..=360.0).contains(&config.hue_max) {
            return Err(format!(
                "hue_min ({}) and hue_max ({}) must lie in 0..360",
                config.hue_min, config.hue_max
            ));
        }
        if !in_unit(config.sat_min) || !in_unit(config.val_min) {
            return Err(format!(
                "sat_min ({}) and val_min ({}) must lie in 0..1",
                config.sat_min, config.val_min
            ));
        }
        Ok(ColorBlobDetector { config })
    }

    /// Whether an RGB pixel has the target colour.
    fn matches(&self, p: &[u8]) -> bool {
        let (h, s, v) = hsv(p[0], p[1], p[2]);
        let c = &self.config;
        let in_band = if c.hue_min <= c.hue_max {
            h >= c.hue_min && h <= c.hue_max
        } else {
            h >= c.hue_min || h <= c.hue_max
        };
        in_band && s >= c.sat_min && v >= c.val_min
    }

    /// Detects blobs on an RGB image, largest score first.
    pub fn detect_image(&self, img: &ColorImage) -> Vec<Detection> {
        let (w, h) = (img.width as usize, img.height as usize);
        let mask: Vec<bool> = img.data.chunks_exact(3).map(|p| self.matches(p)).collect();
        let mut seen = vec![false; mask.len()];
        let mut dets = Vec::new();
        let mut stack = Vec::new();
        for start in 0..mask.len() {
            if !mask[start] || seen[start] {
                continue;
            }
            // Flood fill one 4-connected blob.
            let (mut area, mut x1, mut y1, mut x2, mut y2) = (0usize, usize::MAX, usize::MAX, 0, 0);
            seen[start] = true;
            stack.push(start);
            while let Some(i) = stack.pop() {
                let (x, y) = (i % w, i / w);
                area += 1;
                (x1, y1, x2, y2) = (x1.min(x), y1.min(y), x2.max(x), y2.max(y));
                let mut visit = |j: usize| {
                    if mask[j] && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                };
                if x > 0 {
                    visit(i - 1);
                }
                if x + 1 < w {
                    visit(i + 1);
                }
                if y > 0 {
                    visit(i - w);
                }
                if y + 1 < h {
                    visit(i + w);
                }
            }
            if area < self.config.min_area {
                continue;
            }
            let (bw, bh) = ((x2 - x1 + 1) as f64, (y2 - y1 + 1) as f64);
            let roundness = (area as f64 / (std::f64::consts::FRAC_PI_4 * bw * bh)).min(1.0);
            let bbox = BBox::new(x1 as f64, y1 as f64, (x2 + 1) as f64, (y2 + 1) as f64);
            dets.push(Detection {
                bbox,
                score: roundness,
                class_id: 0,
            });
        }
        dets.sort_by(|a, b| b.score.total_cmp(&a.score));
        dets
    }
}

/// RGB to HSV: hue in degrees 0..360, saturation and value in 0..1.
fn hsv(r: u8, g: u8, b: u8) -> (f32, f32, f32) {
    let (r, g, b) = (r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let h = if d == 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    let s = if max == 0.0 { 0.0 } else { d / max };
    (h, s, max)
}

impl Detector for ColorBlobDetector {
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>> {
        let img = frame
            .color
            .as_ref()
            .ok_or_else(|| Error::frame(frame.index, "color-blob needs the colour image"))?;
        if img.data.len() != img.width as usize * img.height as usize * 3 {
            return Err(Error::frame(
                frame.index,
                "colour image buffer does not match its size",
            ));
        }
        Ok(self.detect_image(img))
    }

    fn needs_color(&self) -> bool {
        true
    }
}

fn build(config: ColorBlobConfig, _: &BuildContext) -> Result<Box<dyn Detector>> {
    let det = ColorBlobDetector::new(config).map_err(|message| Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message,
    })?;
    Ok(Box::new(det))
}

rotrack_core::register_component! {
    role: dyn Detector,
    kind: "color-blob",
    summary: "example: coloured blobs (a ball) by HSV threshold and connected components",
    config: ColorBlobConfig,
    build: build,
}

/// Call once (e.g. at the start of `main`) so the linker keeps this crate's registration.
pub fn link() {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_of_primary_colours() {
        assert_eq!(hsv(255, 0, 0), (0.0, 1.0, 1.0));
        assert_eq!(hsv(0, 255, 0).0, 120.0);
        assert_eq!(hsv(0, 0, 255).0, 240.0);
        assert_eq!(hsv(128, 128, 128).1, 0.0);
        let (h, _, _) = hsv(255, 128, 0);
        assert!((h - 30.1).abs() < 0.2, "{h}");
    }

    #[test]
    fn rejects_out_of_range_config() {
        assert!(ColorBlobDetector::new(ColorBlobConfig {
            sat_min: 1.5,
            ..Default::default()
        })
        .is_err());
        assert!(ColorBlobDetector::new(ColorBlobConfig {
            hue_max: 400.0,
            ..Default::default()
        })
        .is_err());
        // A wrapping band through red is valid.
        let red = ColorBlobDetector::new(ColorBlobConfig {
            hue_min: 340.0,
            hue_max: 20.0,
            ..Default::default()
        })
        .unwrap();
        assert!(red.matches(&[250, 10, 20]) && !red.matches(&[20, 250, 10]));
    }
}
