//! # rotrack-segment-depth
//!
//! A segmenter that needs no model (segmenter kind `depth`), for machines without the MobileSAM
//! weights: it splits the depth readings inside the prompt box into layers and returns the pixels of
//! one layer as the mask. Layers are runs of depths without a gap, where a gap is measured in
//! inverse depth (`1/z`): stereo depth noise grows with z² and is about constant in `1/z`, so a
//! fixed gap there separates surfaces at every range without splitting a noisy far surface, while a
//! fixed gap in metres either merges near surfaces or lets noise bridge far ones. Which layer:
//! - a foreground point picks the layer that holds its depth;
//! - otherwise a background point (the locator puts one on the occluder) rules its own layer out and
//!   picks the nearest layer behind it: the surface behind the occluder, i.e. the target. When nothing
//!   lies behind it (the point fell through to the background), the nearest other layer is taken,
//!   and when the box holds no other layer (nothing occludes), the point's own layer;
//! - with neither, the largest layer.
//!
//! Layers with fewer than `min_fraction` of the box's valid pixels are noise (stray readings, edges)
//! and never chosen. Depth only: colour is not read, so the pipeline need not load images for it.
//!
//! Config keys (`[segmenter]`, `kind = "depth"`) and defaults:
//! - `gap_at_1m_m = 0.03`: the gap that separates two layers, as metres at 1 m (it scales with z²:
//!   0.12 m at 2 m, 0.48 m at 4 m; i.e. 0.03 in inverse depth, about 8σ of D435 noise);
//! - `min_fraction = 0.03`: the smallest layer that counts, as a fraction of the box's valid pixels;
//! - `point_radius = 2`: half-size of the window that reads a prompt point's depth.

use rotrack_core::registry::BuildContext;
use rotrack_core::{BBox, DepthImage, Error, Frame, Mask, Prompt, Result, Segmenter};
use serde::{Deserialize, Serialize};

/// Config of the `depth` segmenter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthSegmenterConfig {
    /// The gap that separates two layers, in metres at 1 m depth (constant in inverse depth, so
    /// `gap_at_1m_m · z²` metres at depth z).
    pub gap_at_1m_m: f64,
    /// The smallest layer that counts, as a fraction of the valid pixels in the box.
    pub min_fraction: f64,
    /// Half-size of the window used to read the depth of a prompt point (zeros ignored).
    pub point_radius: u32,
}

impl Default for DepthSegmenterConfig {
    fn default() -> Self {
        DepthSegmenterConfig {
            gap_at_1m_m: 0.03,
            min_fraction: 0.03,
            point_radius: 2,
        }
    }
}

impl DepthSegmenterConfig {
    /// Checks the numbers, naming the field that is wrong.
    pub fn validate(&self) -> Result<()> {
        if !(self.gap_at_1m_m.is_finite() && self.gap_at_1m_m > 0.0) {
            return Err(config_error(format!(
                "`gap_at_1m_m` must be a positive number, got {}",
                self.gap_at_1m_m
            )));
        }
        if !(self.min_fraction.is_finite() && (0.0..1.0).contains(&self.min_fraction)) {
            return Err(config_error(format!(
                "`min_fraction` must be in [0, 1), got {}",
                self.min_fraction
            )));
        }
        Ok(())
    }
}

fn config_error(message: String) -> Error {
    // Role, kind and file are filled in by the registry's `BuildContext::build`.
    Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message,
    }
}

/// One depth layer of a box: raw depth range and pixel count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layer {
    /// Smallest raw depth in the layer.
    pub lo: u16,
    /// Largest raw depth in the layer.
    pub hi: u16,
    /// Pixels in the layer.
    pub count: u32,
}

impl Layer {
    fn contains(&self, raw: u16) -> bool {
        (self.lo..=self.hi).contains(&raw)
    }
}

/// Segments a box by its depth layers.
#[derive(Debug, Clone, Default)]
pub struct DepthLayerSegmenter {
    config: DepthSegmenterConfig,
}

/// Integer pixel bounds `[x0, x1] x [y0, y1]` of a box inside the image; `None` when it misses it.
fn pixel_bounds(b: &BBox, depth: &DepthImage) -> Option<(usize, usize, usize, usize)> {
    let (w, h) = (depth.width as f64, depth.height as f64);
    if !b.is_valid() || b.x2 < 0.0 || b.y2 < 0.0 || b.x1 > w - 1.0 || b.y1 > h - 1.0 {
        return None;
    }
    let x0 = b.x1.max(0.0).round() as usize;
    let y0 = b.y1.max(0.0).round() as usize;
    let x1 = (b.x2.round() as usize).min(depth.width as usize - 1);
    let y1 = (b.y2.round() as usize).min(depth.height as usize - 1);
    Some((x0, x1, y0, y1))
}

/// The median raw depth of the non-zero readings around `(u, v)`.
fn point_raw(depth: &DepthImage, (u, v): (f64, f64), radius: u32) -> Option<u16> {
    depth.window_median_raw(u, v, radius, 1)
}

impl DepthLayerSegmenter {
    /// A segmenter with a validated config.
    pub fn new(config: DepthSegmenterConfig) -> Result<Self> {
        config.validate()?;
        Ok(DepthLayerSegmenter { config })
    }

    /// The depth layers of the pixels in `[x0, x1] x [y0, y1]`, nearest first, from a histogram of
    /// raw values: exactly the runs of sorted depths whose consecutive gaps in inverse depth are at
    /// most `gap_at_1m_m` (1/m).
    pub fn layers(
        &self,
        depth: &DepthImage,
        (x0, x1, y0, y1): (usize, usize, usize, usize),
    ) -> Vec<Layer> {
        let width = depth.width as usize;
        let (mut lo, mut hi) = (u16::MAX, 0u16);
        for y in y0..=y1 {
            for &raw in &depth.data[y * width + x0..=y * width + x1] {
                if raw != 0 {
                    lo = lo.min(raw);
                    hi = hi.max(raw);
                }
            }
        }
        if lo > hi {
            return Vec::new();
        }
        let mut hist = vec![0u32; (hi - lo) as usize + 1];
        for y in y0..=y1 {
            for &raw in &depth.data[y * width + x0..=y * width + x1] {
                if raw != 0 {
                    hist[(raw - lo) as usize] += 1;
                }
            }
        }
        // Inverse depth in 1/m of a raw value.
        let inv = |raw: u16| 1.0 / (raw as f64 * depth.scale_m);
        let gap = self.config.gap_at_1m_m;
        let mut layers: Vec<Layer> = Vec::new();
        for (i, &n) in hist.iter().enumerate() {
            if n == 0 {
                continue;
            }
            let raw = lo + i as u16;
            match layers.last_mut() {
                Some(l) if inv(l.hi) - inv(raw) <= gap => {
                    l.hi = raw;
                    l.count += n;
                }
                _ => layers.push(Layer {
                    lo: raw,
                    hi: raw,
                    count: n,
                }),
            }
        }
        layers
    }

    /// The layer a prompt asks for, among `layers` (nearest first).
    fn choose(&self, layers: &[Layer], depth: &DepthImage, prompt: &Prompt) -> Option<Layer> {
        let total: u32 = layers.iter().map(|l| l.count).sum();
        let significant = |l: &&Layer| l.count as f64 >= self.config.min_fraction * total as f64;
        let r = self.config.point_radius;
        if let Some(raw) = prompt
            .foreground
            .iter()
            .find_map(|&p| point_raw(depth, p, r))
        {
            if let Some(l) = layers.iter().find(|l| l.contains(raw)) {
                return Some(*l);
            }
        }
        let hints: Vec<u16> = prompt
            .background
            .iter()
            .filter_map(|&p| point_raw(depth, p, r))
            .collect();
        if !hints.is_empty() {
            let excluded = |l: &Layer| hints.iter().any(|&h| l.contains(h));
            let far_hint = hints.iter().copied().max().unwrap_or(0);
            let behind = layers
                .iter()
                .filter(significant)
                .find(|l| !excluded(l) && l.lo > far_hint);
            let other = || layers.iter().filter(significant).find(|l| !excluded(l));
            // Only the hint's own layer is there: nothing occludes, the point is on the target.
            let own = || layers.iter().filter(significant).find(|l| excluded(l));
            return behind.or_else(other).or_else(own).copied();
        }
        layers
            .iter()
            .filter(significant)
            .max_by_key(|l| l.count)
            .copied()
    }

    fn segment_one(&self, depth: &DepthImage, prompt: &Prompt) -> Mask {
        let (w, h) = (depth.width, depth.height);
        let mut data = vec![0u8; w as usize * h as usize];
        let whole = BBox::new(0.0, 0.0, (w - 1) as f64, (h - 1) as f64);
        if let Some(bounds) = pixel_bounds(prompt.bbox.as_ref().unwrap_or(&whole), depth) {
            let layers = self.layers(depth, bounds);
            let chosen = self.choose(&layers, depth, prompt);
            tracing::debug!(?bounds, ?layers, ?chosen, background = ?prompt.background, "depth layers");
            if let Some(layer) = chosen {
                let (x0, x1, y0, y1) = bounds;
                for y in y0..=y1 {
                    let row = y * w as usize;
                    for x in x0..=x1 {
                        data[row + x] = layer.contains(depth.data[row + x]) as u8;
                    }
                }
            }
        }
        Mask {
            width: w,
            height: h,
            data,
            score: 1.0,
        }
    }
}

impl Segmenter for DepthLayerSegmenter {
    fn segment(&mut self, frame: &Frame, prompts: &[Prompt]) -> Result<Vec<Mask>> {
        let depth = frame.depth.as_deref().ok_or_else(|| {
            Error::frame(
                frame.index,
                "the `depth` segmenter needs a depth image; the frame has none",
            )
        })?;
        if depth.width == 0 || depth.height == 0 {
            return Err(Error::frame(frame.index, "the depth image is empty"));
        }
        Ok(prompts.iter().map(|p| self.segment_one(depth, p)).collect())
    }

    fn needs_color(&self) -> bool {
        false
    }
}

fn build_depth(config: DepthSegmenterConfig, _: &BuildContext) -> Result<Box<dyn Segmenter>> {
    Ok(Box::new(DepthLayerSegmenter::new(config)?))
}

/// The stated range of every numeric option of [`DepthSegmenterConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const DEPTH_SEGMENTER_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::real(
        "gap_at_1m_m",
        rotrack_core::options::Interval::open_closed(0.0, 10.0),
    ),
    rotrack_core::options::Rule::real(
        "min_fraction",
        rotrack_core::options::Interval::closed_open(0.0, 1.0),
    ),
    rotrack_core::options::Rule::int("point_radius", 0, 1000),
];

rotrack_core::register_component! {
    role: dyn Segmenter,
    kind: "depth",
    summary: "model-free: the depth layer of the box behind the occluder (no weights needed)",
    config: DepthSegmenterConfig,
    ranges: DEPTH_SEGMENTER_RANGES,
    validate: DepthSegmenterConfig::validate,
    build: build_depth,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registration.
pub fn link() {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    const W: u32 = 100;
    const H: u32 = 80;

    /// Wall at 6 m, a person (3 m) in `[30, 70) x [10, 80)`, an occluder (1.5 m) in `[20, 80) x [35, 55)`.
    fn frame() -> Frame {
        let mut data = vec![6000u16; (W * H) as usize];
        for y in 0..H {
            for x in 0..W {
                let i = (y * W + x) as usize;
                if (30..70).contains(&x) && (10..80).contains(&y) {
                    // A little slope and noise-free texture within the person's layer.
                    data[i] = 3000 + (x % 7) as u16 * 10;
                }
                if (20..80).contains(&x) && (35..55).contains(&y) {
                    data[i] = 1500;
                }
                if x == 50 && y % 9 == 0 {
                    data[i] = 0;
                }
            }
        }
        let depth = DepthImage {
            width: W,
            height: H,
            data,
            scale_m: 0.001,
        };
        Frame {
            index: 3,
            width: W,
            height: H,
            depth: Some(Arc::new(depth)),
            ..Default::default()
        }
    }

    fn count_in(mask: &Mask, pred: impl Fn(u32, u32) -> bool) -> usize {
        (0..H)
            .flat_map(|y| (0..W).map(move |x| (x, y)))
            .filter(|&(x, y)| mask.contains(x as i64, y as i64) && pred(x, y))
            .count()
    }

    #[test]
    fn background_point_on_the_occluder_gives_the_layer_behind_it() {
        let mut s = DepthLayerSegmenter::new(DepthSegmenterConfig::default()).unwrap();
        let f = frame();
        let prompt = Prompt {
            bbox: Some(BBox::new(25.0, 5.0, 75.0, 79.0)),
            background: vec![(50.0, 45.0)],
            ..Default::default()
        };
        let masks = s.segment(&f, &[prompt]).unwrap();
        let m = &masks[0];
        let person = |x: u32, y: u32| {
            (30..70).contains(&x) && (10..80).contains(&y) && !(35..55).contains(&y)
        };
        // Every person pixel (bar the holes) inside, nothing else.
        let inside = count_in(m, person);
        let holes = (10..80)
            .filter(|y| !(35..55).contains(y) && y % 9 == 0)
            .count();
        assert_eq!(inside, 40 * 50 - holes);
        assert_eq!(m.area(), inside);
    }

    #[test]
    fn foreground_point_and_no_hint_choices() {
        let mut s = DepthLayerSegmenter::new(DepthSegmenterConfig::default()).unwrap();
        let f = frame();
        let b = Some(BBox::new(25.0, 5.0, 75.0, 79.0));
        let fg = Prompt {
            bbox: b,
            foreground: vec![(50.0, 45.0)],
            ..Default::default()
        };
        let plain = Prompt {
            bbox: b,
            ..Default::default()
        };
        let masks = s.segment(&f, &[fg, plain]).unwrap();
        // Foreground on the occluder: the occluder's layer.
        assert_eq!(masks[0].area(), 51 * 20 - 3); // three holes in the occluder at x = 50
        assert!(masks[0].contains(52, 45) && !masks[0].contains(52, 20));
        // No hint: the largest layer, the person (2000 px minus holes) over the occluder (1020 px).
        assert!(masks[1].contains(40, 20) && !masks[1].contains(40, 45));
    }

    #[test]
    fn background_point_on_the_only_layer_keeps_that_layer() {
        let mut s = DepthLayerSegmenter::default();
        // Inside the person only (no occluder rows): one layer.
        let p = Prompt {
            bbox: Some(BBox::new(32.0, 10.0, 66.0, 30.0)),
            background: vec![(40.0, 20.0)],
            ..Default::default()
        };
        let masks = s.segment(&frame(), &[p]).unwrap();
        assert!(
            masks[0].contains(40, 20) && masks[0].area() > 30 * 18,
            "area {}",
            masks[0].area()
        );
    }

    #[test]
    fn gaps_scale_with_depth() {
        let s = DepthLayerSegmenter::default();
        // 1.00 m and 1.05 m are two layers (gap 0.05 m > 0.03 m at 1 m); 6.0 m and 6.5 m one layer
        // (0.5 m < 0.03 * 36 = 1.08 m), 6.0 m and 9.0 m two.
        let layers = |a: u16, b: u16| {
            let depth = DepthImage {
                width: 2,
                height: 1,
                data: vec![a, b],
                scale_m: 0.001,
            };
            s.layers(&depth, (0, 1, 0, 0)).len()
        };
        assert_eq!(layers(1000, 1050), 2);
        assert_eq!(layers(1000, 1020), 1);
        assert_eq!(layers(6000, 6500), 1);
        assert_eq!(layers(6000, 9000), 2);
    }

    #[test]
    fn layers_split_at_gaps_only() {
        let s = DepthLayerSegmenter::new(DepthSegmenterConfig::default()).unwrap();
        let f = frame();
        let depth = f.depth.as_deref().unwrap();
        let layers = s.layers(depth, (0, 99, 0, 79));
        let ranges: Vec<(u16, u16)> = layers.iter().map(|l| (l.lo, l.hi)).collect();
        assert_eq!(ranges, [(1500, 1500), (3000, 3060), (6000, 6000)]);
    }

    #[test]
    fn errors_without_depth_and_rejects_bad_config() {
        let mut s = DepthLayerSegmenter::default();
        let f = Frame {
            index: 9,
            width: W,
            height: H,
            ..Default::default()
        };
        let msg = s.segment(&f, &[Prompt::default()]).unwrap_err().to_string();
        assert!(msg.contains("frame 9") && msg.contains("depth"), "{msg}");
        let ctx = BuildContext::new("seg.toml");
        let t: toml::Table = "kind = \"depth\"\ngap_at_1m_m = 0".parse().unwrap();
        let msg = ctx
            .build::<dyn Segmenter>(&t, "segmenter")
            .err()
            .unwrap()
            .to_string();
        assert!(
            msg.contains("gap_at_1m_m") && msg.contains("seg.toml"),
            "{msg}"
        );
        let t: toml::Table = "kind = \"depth\"\nmin_fraction = 0.2".parse().unwrap();
        assert!(ctx.build::<dyn Segmenter>(&t, "segmenter").is_ok());
    }

    #[test]
    fn a_box_outside_the_image_gives_an_empty_mask() {
        let mut s = DepthLayerSegmenter::default();
        let p = Prompt {
            bbox: Some(BBox::new(200.0, 200.0, 300.0, 300.0)),
            ..Default::default()
        };
        let masks = s.segment(&frame(), &[p]).unwrap();
        assert_eq!(masks[0].area(), 0);
        assert_eq!((masks[0].width, masks[0].height), (W, H));
    }
}
