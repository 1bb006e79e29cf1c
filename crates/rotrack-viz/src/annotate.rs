//! Annotated frames: what the tracker reported on each frame, drawn over the colour image.
//!
//! [`scenes`] turns a run's tracks and masks into one [`FrameScene`] per frame (the tracks of the
//! frame, its masks, and each track's recent centres for the trajectory tail); a [`Painter`] draws a
//! scene: boxes coloured by id, an `id score` label, the tracking point marked by its source, the
//! mask outline where segmentation ran, the tail, and the camera-frame XYZ. Scenes are independent,
//! so frames can be painted in parallel.

use std::collections::{BTreeMap, HashMap, VecDeque};

use rotrack_core::{BBox, ColorImage, PointSource, TrackMask, TrackOutput};

use crate::canvas::{Canvas, Marker};
use crate::font::Font;

/// How frames are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    /// Frames of trajectory tail behind each track (0: none).
    pub trail: usize,
    /// Label font size, pixels per em (the XYZ and legend text is 0.8 of it).
    pub font_px: f32,
    /// Box line width, pixels.
    pub thickness: i64,
    /// Draw the camera-frame XYZ below each box that has a 3D point.
    pub xyz: bool,
    /// Draw the frame number and, when tracks have points, the marker legend.
    pub legend: bool,
    /// Opacity (0-255) of the tint inside a mask.
    pub mask_fill: u8,
}

impl Default for Style {
    fn default() -> Self {
        Style {
            trail: 30,
            font_px: 14.0,
            thickness: 2,
            xyz: true,
            legend: true,
            mask_fill: 70,
        }
    }
}

/// Everything drawn on one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameScene {
    /// 1-based frame index.
    pub frame: u32,
    /// The tracks reported on this frame.
    pub tracks: Vec<TrackOutput>,
    /// The masks computed on this frame.
    pub masks: Vec<TrackMask>,
    /// Per track on this frame, its box centres over the last [`Style::trail`] frames (oldest
    /// first, this frame's last).
    pub trails: Vec<(u64, Vec<(f64, f64)>)>,
}

/// The colour of a segmentation prompt's background point.
pub const BACKGROUND_POINT_COLOR: [u8; 3] = [235, 30, 30];

/// One scene per frame `1..=frames`, from a run's `tracks` and `masks` (rows of other frames are
/// left out), with tails of `trail` frames.
pub fn scenes(
    frames: u32,
    tracks: &[TrackOutput],
    masks: &[TrackMask],
    trail: usize,
) -> Vec<FrameScene> {
    let mut by_frame: BTreeMap<u32, Vec<TrackOutput>> = BTreeMap::new();
    for t in tracks.iter().filter(|t| (1..=frames).contains(&t.frame)) {
        by_frame.entry(t.frame).or_default().push(*t);
    }
    let mut masks_by_frame: BTreeMap<u32, Vec<TrackMask>> = BTreeMap::new();
    for m in masks.iter().filter(|m| (1..=frames).contains(&m.frame)) {
        masks_by_frame.entry(m.frame).or_default().push(m.clone());
    }
    // Per track: (frame, box centre) of its recent frames.
    type Tail = VecDeque<(u32, (f64, f64))>;
    let mut history: HashMap<u64, Tail> = HashMap::new();
    let mut out = Vec::with_capacity(frames as usize);
    for frame in 1..=frames {
        let tracks = by_frame.remove(&frame).unwrap_or_default();
        let mut trails = Vec::new();
        for t in &tracks {
            let h = history.entry(t.id).or_default();
            h.push_back((frame, t.bbox.center()));
            while h
                .front()
                .is_some_and(|(f, _)| (frame - f) as usize >= trail.max(1))
            {
                h.pop_front();
            }
            if trail > 0 {
                trails.push((t.id, h.iter().map(|(_, c)| *c).collect()));
            }
        }
        // Forget tracks unseen for longer than a tail.
        history.retain(|_, h| {
            h.back()
                .is_some_and(|(f, _)| ((frame - f) as usize) < trail)
        });
        out.push(FrameScene {
            frame,
            tracks,
            masks: masks_by_frame.remove(&frame).unwrap_or_default(),
            trails,
        });
    }
    out
}

/// A distinct, saturated colour for a track id (golden-ratio steps of hue).
pub fn id_color(id: u64) -> [u8; 3] {
    let h = (id as f64 * 0.618_033_988_749_895).fract() * 6.0;
    rotrack_core::image::hsv_to_rgb(h, 0.8, 1.0).map(|f| (f * 255.0).round() as u8)
}

/// The marker drawn for a point source.
pub fn marker_of(source: PointSource) -> Marker {
    match source {
        PointSource::Center => Marker::Disc,
        PointSource::KeptOffset => Marker::Diamond,
        PointSource::NewMask => Marker::Square,
        PointSource::Held => Marker::Ring,
        PointSource::DepthLayer => Marker::HollowSquare,
        PointSource::Predicted => Marker::HollowDiamond,
        PointSource::NoDepth => Marker::Cross,
    }
}

/// Where a `w` x `h` label of `bbox` goes in a `width` x `height` image: on top of the box's
/// top-left corner, inside the box when there is no room above, always wholly inside the image
/// (left/top aligned when the label is larger than the image).
pub fn label_origin(bbox: &BBox, w: u32, h: u32, width: u32, height: u32) -> (i64, i64) {
    let (w, h) = (w as i64, h as i64);
    let x1 = if bbox.x1.is_finite() { bbox.x1 } else { 0.0 };
    let y1 = if bbox.y1.is_finite() { bbox.y1 } else { 0.0 };
    let x = (x1.round().clamp(-1e9, 1e9) as i64).clamp(0, (width as i64 - w).max(0));
    let above = y1.round().clamp(-1e9, 1e9) as i64 - h;
    let y = if above >= 0 { above } else { above + h };
    (x, y.clamp(0, (height as i64 - h).max(0)))
}

/// Black or white, whichever reads better on `bg`.
fn text_on(bg: [u8; 3]) -> [u8; 3] {
    let luma = 0.299 * bg[0] as f64 + 0.587 * bg[1] as f64 + 0.114 * bg[2] as f64;
    if luma > 140.0 {
        [0, 0, 0]
    } else {
        [255, 255, 255]
    }
}

/// The legend's entries, in order.
const LEGEND: [PointSource; 7] = PointSource::ALL;

/// Draws [`FrameScene`]s in one [`Style`]; shareable between threads.
#[derive(Debug, Clone)]
pub struct Painter {
    style: Style,
    font: Font,
    small: Font,
}

impl Painter {
    /// A painter for `style` (rasterises its fonts once).
    pub fn new(style: Style) -> Self {
        Painter {
            font: Font::new(style.font_px),
            small: Font::new(style.font_px * 0.8),
            style,
        }
    }

    /// The style.
    pub fn style(&self) -> &Style {
        &self.style
    }

    /// Draws `scene` over `img`.
    pub fn paint(&self, img: &mut ColorImage, scene: &FrameScene) {
        let (width, height) = (img.width, img.height);
        let mut c = Canvas::new(img);
        let st = &self.style;
        for m in &scene.masks {
            c.mask(m, id_color(m.id), st.mask_fill);
        }
        // The prompt's background points (`[locate] background_point`): a red cross (with the
        // markers' dark rim, so that it shows on the mask's tint and on the frame).
        for m in &scene.masks {
            for &(x, y) in &m.background {
                c.marker(x as f64, y as f64, 5, Marker::Cross, BACKGROUND_POINT_COLOR);
            }
        }
        for (id, pts) in &scene.trails {
            let n = pts.len();
            for (i, w) in pts.windows(2).enumerate() {
                // Older segments fade out.
                let a = (60 + 195 * (i + 1) / n.max(1)) as u8;
                c.line(w[0], w[1], id_color(*id), 2, a);
            }
        }
        for t in &scene.tracks {
            let b = &t.bbox;
            let (x1, y1, x2, y2) = (
                round(b.x1),
                round(b.y1),
                round(b.x2).max(round(b.x1)),
                round(b.y2).max(round(b.y1)),
            );
            c.rect(x1, y1, x2, y2, id_color(t.id), st.thickness);
        }
        let r = (st.font_px * 0.4).round() as i64;
        for t in &scene.tracks {
            if let Some(p) = t.point {
                c.marker(p.pixel.0, p.pixel.1, r, marker_of(p.source), id_color(t.id));
            }
        }
        let pad = 2i64;
        for t in &scene.tracks {
            let color = id_color(t.id);
            let text = format!("#{} {:.2}", t.id, t.score);
            let (w, h) = (
                self.font.width(&text) + 2 * pad as u32,
                self.font.line_height(),
            );
            let (x, y) = label_origin(&t.bbox, w, h, width, height);
            let h0 = h;
            c.fill_rect(x, y, x + w as i64 - 1, y + h as i64 - 1, color, 255);
            self.font.draw(&mut c, x + pad, y, &text, text_on(color));
            if let (true, Some(p)) = (st.xyz, t.point) {
                let text = if p.source == PointSource::NoDepth {
                    "no depth".to_string()
                } else {
                    format!("{:+.2} {:+.2} {:.2} m", p.xyz[0], p.xyz[1], p.xyz[2])
                };
                let (w, h) = (
                    self.small.width(&text) + 2 * pad as u32,
                    self.small.line_height(),
                );
                // Under the box, inside the image.
                let below = BBox::new(t.bbox.x1, t.bbox.y2 + 2.0 + h as f64, t.bbox.x2, 0.0);
                let (bx, mut by) = label_origin(&below, w, h, width, height);
                // A box below or above the image clamps both labels to the same edge: stack them.
                let (lw, lh) = (self.font.width(&format!("#{} {:.2}", t.id, t.score)), h0);
                let overlaps = bx < x + lw as i64 + 2 * pad
                    && x < bx + w as i64
                    && by < y + lh as i64
                    && y < by + h as i64;
                if overlaps {
                    by = if y + (lh + h) as i64 <= height as i64 {
                        y + lh as i64
                    } else {
                        (y - h as i64).max(0)
                    };
                }
                c.fill_rect(bx, by, bx + w as i64 - 1, by + h as i64 - 1, [0, 0, 0], 170);
                self.small.draw(&mut c, bx + pad, by, &text, color);
            }
        }
        if st.legend {
            self.legend(&mut c, scene);
        }
    }

    /// The frame number (top left) and, when a track has a point, the marker legend (bottom left).
    fn legend(&self, c: &mut Canvas<'_>, scene: &FrameScene) {
        let text = format!("frame {}  {} tracks", scene.frame, scene.tracks.len());
        let h = self.small.line_height() as i64;
        let w = self.small.width(&text) as i64 + 4;
        c.fill_rect(0, 0, w - 1, h - 1, [0, 0, 0], 170);
        self.small.draw(c, 2, 0, &text, [255, 255, 255]);
        if !scene.tracks.iter().any(|t| t.point.is_some()) {
            return;
        }
        let mut used: Vec<(Marker, [u8; 3], &str)> = LEGEND
            .iter()
            .filter(|s| {
                matches!(
                    s,
                    PointSource::Center
                        | PointSource::KeptOffset
                        | PointSource::NewMask
                        | PointSource::Held
                ) || scene
                    .tracks
                    .iter()
                    .any(|t| t.point.is_some_and(|p| p.source == **s))
            })
            .map(|s| (marker_of(*s), [255, 255, 255], s.label()))
            .collect();
        if scene.masks.iter().any(|m| !m.background.is_empty()) {
            used.push((Marker::Cross, BACKGROUND_POINT_COLOR, "background point"));
        }
        let r = (h / 3).max(3);
        let total: i64 = used
            .iter()
            .map(|(_, _, n)| 2 * r + 6 + self.small.width(n) as i64 + 10)
            .sum();
        let y = c.height() as i64 - h;
        c.fill_rect(0, y, total, c.height() as i64 - 1, [0, 0, 0], 170);
        let mut x = 4i64;
        for (marker, color, name) in used {
            c.marker((x + r) as f64, (y + h / 2) as f64, r, marker, color);
            x += 2 * r + 6;
            self.small.draw(c, x, y, name, [255, 255, 255]);
            x += self.small.width(name) as i64 + 10;
        }
    }
}

fn round(v: f64) -> i64 {
    if v.is_finite() {
        v.round().clamp(-1e7, 1e7) as i64
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::TargetPoint;

    fn track(frame: u32, id: u64, bbox: BBox) -> TrackOutput {
        TrackOutput {
            frame,
            id,
            bbox,
            score: 0.87,
            class_id: 0,
            det_index: None,
            point: Some(TargetPoint {
                pixel: bbox.center(),
                depth_m: 2.0,
                xyz: [0.1, -0.2, 2.0],
                source: PointSource::Center,
                sigma_m: 0.0,
            }),
        }
    }

    fn grey(w: u32, h: u32) -> ColorImage {
        ColorImage {
            width: w,
            height: h,
            data: vec![90; (w * h * 3) as usize],
        }
    }

    #[test]
    fn labels_of_boxes_at_every_edge_and_outside_land_inside_the_image() {
        let (w, h) = (160u32, 120u32);
        let painter = Painter::new(Style {
            legend: false,
            ..Style::default()
        });
        let boxes = [
            BBox::new(-40.0, -30.0, 10.0, 20.0), // top-left corner, mostly outside
            BBox::new(140.0, -10.0, 200.0, 40.0), // top-right
            BBox::new(-20.0, 100.0, 15.0, 160.0), // bottom-left
            BBox::new(150.0, 110.0, 170.0, 130.0), // bottom-right
            BBox::new(60.0, 0.0, 90.0, 50.0),    // touching the top
            BBox::new(-500.0, 40.0, -400.0, 80.0), // wholly left of the image
            BBox::new(1000.0, 40.0, 1100.0, 80.0), // wholly right
            BBox::new(40.0, 500.0, 80.0, 600.0), // wholly below
            BBox::new(f64::NAN, 10.0, 20.0, 30.0), // not a number
        ];
        for b in boxes {
            let mut img = grey(w, h);
            let scene = FrameScene {
                frame: 1,
                tracks: vec![track(1, 7, b)],
                ..Default::default()
            };
            painter.paint(&mut img, &scene);
            let text = "#7 0.87";
            let (lw, lh) = (painter.font.width(text) + 4, painter.font.line_height());
            let (x, y) = label_origin(&b, lw, lh, w, h);
            assert!(x >= 0 && y >= 0, "{b:?}");
            assert!(x + lw as i64 <= w as i64, "{b:?}");
            assert!(y + lh as i64 <= h as i64, "{b:?}");
            // The label was drawn there: its background (the id colour) with text on it.
            let color = id_color(7);
            let (mut fill, mut ink) = (0, 0);
            for py in y..y + lh as i64 {
                for px in x..x + lw as i64 {
                    let i = ((py * w as i64 + px) * 3) as usize;
                    if img.data[i..i + 3] == color {
                        fill += 1;
                    } else if img.data[i..i + 3] != [90, 90, 90] {
                        ink += 1;
                    }
                }
            }
            let area = (lw * lh) as usize;
            assert!(fill > area / 2, "{b:?}: {fill} of {area} label pixels");
            assert!(ink > 20, "{b:?}: {ink} text pixels");
        }
    }

    #[test]
    fn the_label_sits_above_the_box_when_there_is_room() {
        let b = BBox::new(50.0, 60.0, 90.0, 110.0);
        assert_eq!(label_origin(&b, 30, 14, 200, 200), (50, 46));
        // No room above: inside, at the top.
        let b = BBox::new(50.0, 5.0, 90.0, 110.0);
        assert_eq!(label_origin(&b, 30, 14, 200, 200), (50, 5));
    }

    #[test]
    fn scenes_carry_tails_of_the_given_length() {
        let tracks: Vec<TrackOutput> = (1..=10)
            .map(|f| {
                track(
                    f,
                    3,
                    BBox::new(f as f64 * 10.0, 0.0, f as f64 * 10.0 + 5.0, 5.0),
                )
            })
            .chain(std::iter::once(track(4, 9, BBox::new(0.0, 0.0, 5.0, 5.0))))
            .collect();
        let s = scenes(12, &tracks, &[], 4);
        assert_eq!(s.len(), 12);
        assert_eq!(s[9].frame, 10);
        let (id, tail) = &s[9].trails[0];
        assert_eq!(*id, 3);
        assert_eq!(tail.len(), 4);
        assert_eq!(tail[3], (102.5, 2.5));
        assert_eq!(tail[0], (72.5, 2.5));
        assert_eq!(s[3].tracks.len(), 2);
        assert!(s[10].tracks.is_empty() && s[10].trails.is_empty());
    }

    #[test]
    fn a_masks_background_points_are_marked() {
        let mask = TrackMask {
            frame: 1,
            id: 4,
            x: 20,
            y: 20,
            width: 30,
            height: 40,
            data: vec![1; 30 * 40],
            background: vec![(35, 30)],
        };
        let painter = Painter::new(Style {
            legend: false,
            ..Style::default()
        });
        let red_at = |img: &ColorImage, x: u32, y: u32| {
            let i = ((y * img.width + x) * 3) as usize;
            img.data[i..i + 3] == BACKGROUND_POINT_COLOR
        };
        let mut img = grey(80, 80);
        let mut scene = FrameScene {
            frame: 1,
            masks: vec![mask.clone()],
            ..Default::default()
        };
        painter.paint(&mut img, &scene);
        assert!(red_at(&img, 35, 30), "no mark on the background point");
        let red = (0..80 * 80)
            .filter(|i| red_at(&img, i % 80, i / 80))
            .count();
        assert!((8..=60).contains(&red), "{red} red pixels");
        // Without background points, nothing red.
        scene.masks[0].background.clear();
        let mut img = grey(80, 80);
        painter.paint(&mut img, &scene);
        assert!((0..80 * 80).all(|i| !red_at(&img, i % 80, i / 80)));
    }

    #[test]
    fn ids_get_distinct_colours() {
        let colours: std::collections::BTreeSet<[u8; 3]> = (1..=12).map(id_color).collect();
        assert_eq!(colours.len(), 12);
    }
}
