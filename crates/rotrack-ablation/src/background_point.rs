//! The paper's Figs. 9-10: the mask MobileSAM returns for the box prompt alone and for the box plus
//! the background point (`[locate] background_point`), on the frames where they differ most.
//!
//! [`background_point_pairs`] finds the variants of a plan whose merged configs differ only in
//! `[locate] background_point`; [`background_point_figure`] pairs their masks (kept by the runner,
//! [`crate::runner::JobResult::masks`]) by sequence, frame and track and picks the pairs with the
//! lowest IoU; [`background_point_plot`] draws them side by side on the colour frame
//! (`background_point.png`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rotrack_core::{BBox, ColorImage, TrackMask};
use rotrack_pipeline::PipelineConfig;
use rotrack_viz::canvas::{Canvas, Marker};
use rotrack_viz::font::Font;

use crate::error::{AblationError, Result};
use crate::runner::{AblationResult, JobResult};

/// How many mask pairs the figure shows at most.
pub const MAX_PICKED: usize = 4;

/// Two variants that differ only in `[locate] background_point`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BackgroundPointPair {
    /// The variant with `background_point = false` (the box prompt alone).
    pub without: String,
    /// The variant with `background_point = true` (the box plus the occluded point).
    pub with: String,
}

/// `[locate] background_point` of a config (the locator's default when the table leaves it out),
/// `None` when the config does not locate targets or the value is not a boolean.
pub fn background_point_of(c: &PipelineConfig) -> Option<bool> {
    let locate = c.locate.as_ref()?;
    match locate.get("background_point") {
        Some(v) => v.as_bool(),
        None => Some(rotrack_locate::LocateConfig::default().background_point),
    }
}

/// Whether two merged configs are the same but for their name, description, file and
/// `[locate] background_point`.
pub fn same_but_background_point(a: &PipelineConfig, b: &PipelineConfig) -> bool {
    let strip = |t: &Option<toml::Table>| {
        t.as_ref().map(|t| {
            let mut t = t.clone();
            t.remove("background_point");
            t
        })
    };
    let tracker = |c: &PipelineConfig| serde_json::to_value(&c.tracker).ok();
    a.detector == b.detector
        && a.motion == b.motion
        && a.associator == b.associator
        && a.occlusion == b.occlusion
        && a.segmenter == b.segmenter
        && a.input == b.input
        && strip(&a.locate) == strip(&b.locate)
        && tracker(a).is_some()
        && tracker(a) == tracker(b)
}

/// The plan's variants that differ only in `[locate] background_point`: each variant without it
/// with the first variant with it that is otherwise the same (plan order).
pub fn background_point_pairs(result: &AblationResult) -> Vec<BackgroundPointPair> {
    let parsed: Vec<(&str, &PipelineConfig, bool)> = result
        .configs
        .iter()
        .filter_map(|c| {
            let cfg = c.config.as_ref().ok()?;
            Some((c.name.as_str(), cfg, background_point_of(cfg)?))
        })
        .collect();
    parsed
        .iter()
        .filter(|(_, _, bp)| !bp)
        .filter_map(|(name, cfg, _)| {
            let (with, _, _) = parsed
                .iter()
                .find(|(_, o, bp)| *bp && same_but_background_point(cfg, o))?;
            Some(BackgroundPointPair {
                without: name.to_string(),
                with: with.to_string(),
            })
        })
        .collect()
}

/// Intersection over union of two masks of the same frame (1 when both are empty).
pub fn mask_iou(a: &TrackMask, b: &TrackMask) -> f64 {
    let (x1, y1) = (a.x.min(b.x) as i64, a.y.min(b.y) as i64);
    let x2 = (a.x + a.width).max(b.x + b.width) as i64;
    let y2 = (a.y + a.height).max(b.y + b.height) as i64;
    let (mut inter, mut union) = (0u64, 0u64);
    for y in y1..y2 {
        for x in x1..x2 {
            let (p, q) = (a.contains(x, y), b.contains(x, y));
            inter += u64::from(p && q);
            union += u64::from(p || q);
        }
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// The two variants' masks of one track on one frame.
#[derive(Debug, Clone)]
pub struct MaskPair {
    /// The sequence.
    pub sequence: String,
    /// Its folder (for the colour frame).
    pub sequence_dir: PathBuf,
    /// The frame.
    pub frame: u32,
    /// The track.
    pub id: u64,
    /// Their IoU.
    pub iou: f64,
    /// The mask without the background point.
    pub without: TrackMask,
    /// The mask with it.
    pub with: TrackMask,
    /// The track's box on that frame (the box prompt), from the results of the variant with the
    /// background point, when found.
    pub bbox: Option<BBox>,
}

/// Figs. 9-10 of one pair of variants.
#[derive(Debug, Clone)]
pub struct BackgroundPointFigure {
    /// The two variants.
    pub pair: BackgroundPointPair,
    /// Masks both variants computed for the same sequence, frame and track.
    pub common: usize,
    /// Of those, how many differ (IoU below 1).
    pub differing: usize,
    /// Mean IoU over the common masks.
    pub mean_iou: f64,
    /// The differing pairs with the lowest IoU, at most [`MAX_PICKED`], lowest first.
    pub picked: Vec<MaskPair>,
}

fn job_of<'a>(result: &'a AblationResult, config: &str, seq: &str) -> Option<&'a JobResult> {
    result
        .jobs
        .iter()
        .find(|j| j.config == config && j.sequence == seq && j.has_run_data())
}

/// The figure of each pair of [`background_point_pairs`] that both produced masks for a common
/// (sequence, frame, track); `picked` is empty when all of those masks are the same.
pub fn background_point_figure(result: &AblationResult) -> Vec<BackgroundPointFigure> {
    background_point_pairs(result)
        .into_iter()
        .filter_map(|pair| {
            let mut all: Vec<MaskPair> = Vec::new();
            for seq in &result.sequences {
                let (Some(a), Some(b)) = (
                    job_of(result, &pair.without, seq),
                    job_of(result, &pair.with, seq),
                ) else {
                    continue;
                };
                let by_key: BTreeMap<(u32, u64), &TrackMask> =
                    b.masks.iter().map(|m| ((m.frame, m.id), m)).collect();
                for m in &a.masks {
                    if let Some(&w) = by_key.get(&(m.frame, m.id)) {
                        all.push(MaskPair {
                            sequence: seq.clone(),
                            sequence_dir: b.sequence_dir.clone(),
                            frame: m.frame,
                            id: m.id,
                            iou: mask_iou(m, w),
                            without: m.clone(),
                            with: w.clone(),
                            bbox: None,
                        });
                    }
                }
            }
            if all.is_empty() {
                return None;
            }
            let common = all.len();
            let mean_iou = all.iter().map(|p| p.iou).sum::<f64>() / common as f64;
            let mut picked: Vec<MaskPair> = all.into_iter().filter(|p| p.iou < 1.0).collect();
            let differing = picked.len();
            picked.sort_by(|p, q| p.iou.total_cmp(&q.iou).then(p.frame.cmp(&q.frame)));
            picked.truncate(MAX_PICKED);
            // The boxes from the results of the variant with the point, each file read once.
            let mut runs: BTreeMap<String, Option<Vec<rotrack_core::TrackOutput>>> =
                BTreeMap::new();
            for p in &mut picked {
                let tracks = runs.entry(p.sequence.clone()).or_insert_with(|| {
                    job_of(result, &pair.with, &p.sequence)
                        .and_then(|j| rotrack_viz::read_run(&j.results_path, None).ok())
                });
                p.bbox = tracks.as_ref().and_then(|tracks| {
                    tracks
                        .iter()
                        .find(|t| t.frame == p.frame && t.id == p.id)
                        .map(|t| t.bbox)
                });
            }
            Some(BackgroundPointFigure {
                pair,
                common,
                differing,
                mean_iou,
                picked,
            })
        })
        .collect()
}

/// The colour image of each of `frames` (sorted, distinct) of a sequence, read in order.
fn colour_frames(
    dir: &Path,
    input: &rotrack_io::recording::SourceOptions,
    frames: &[u32],
) -> Result<BTreeMap<u32, ColorImage>> {
    let mut out = BTreeMap::new();
    let Some(&last) = frames.last() else {
        return Ok(out);
    };
    let mut src = rotrack_io::open_sequence_with(dir, input)?;
    while let Some(frame) = src.next_frame(true) {
        let frame = frame?;
        if frames.contains(&frame.index) {
            if let Some(c) = frame.color {
                out.insert(frame.index, std::sync::Arc::unwrap_or_clone(c));
            }
        }
        if frame.index >= last {
            break;
        }
    }
    Ok(out)
}

/// The mask's colour (its edge opaque, its inside tinted).
pub const MASK_COLOUR: [u8; 3] = [0, 200, 255];
/// The box prompt's colour.
pub const BOX_COLOUR: [u8; 3] = [255, 215, 0];
/// The background points' colour (the one `rotrack draw` marks them with).
pub const POINT_COLOUR: [u8; 3] = rotrack_viz::annotate::BACKGROUND_POINT_COLOR;
const INK: [u8; 3] = [25, 25, 25];
/// Panel height, px (crops are scaled to it, or to the column's width when wider).
const PANEL_H: f64 = 260.0;
/// The narrowest column, px.
const PANEL_MIN_W: i64 = 160;
const MARGIN: i64 = 12;

/// The frame rectangle `[x1, y1, x2, y2)` a row shows: the box, both masks and the points, with a
/// margin, inside the image.
fn crop_of(p: &MaskPair, w: u32, h: u32) -> [i64; 4] {
    let mut r = [i64::MAX, i64::MAX, i64::MIN, i64::MIN];
    let mut add = |x1: f64, y1: f64, x2: f64, y2: f64| {
        r = [
            r[0].min(x1.floor() as i64),
            r[1].min(y1.floor() as i64),
            r[2].max(x2.ceil() as i64),
            r[3].max(y2.ceil() as i64),
        ];
    };
    for m in [&p.without, &p.with] {
        add(
            m.x as f64,
            m.y as f64,
            (m.x + m.width) as f64,
            (m.y + m.height) as f64,
        );
        for &(x, y) in &m.background {
            add(x as f64, y as f64, x as f64 + 1.0, y as f64 + 1.0);
        }
    }
    if let Some(b) = p.bbox {
        add(b.x1, b.y1, b.x2, b.y2);
    }
    let pad = ((r[2] - r[0]).max(r[3] - r[1]) / 6).max(12);
    [
        (r[0] - pad).max(0),
        (r[1] - pad).max(0),
        (r[2] + pad).min(w as i64).max(1),
        (r[3] + pad).min(h as i64).max(1),
    ]
}

/// Draws one panel: the crop `c` of `frame` scaled by `s`, the mask, the box and the mask's
/// background points, at `(ox, oy)` of `out`.
fn panel(
    out: &mut ColorImage,
    frame: &ColorImage,
    mask: &TrackMask,
    bbox: Option<BBox>,
    c: [i64; 4],
    s: f64,
    (ox, oy): (i64, i64),
) {
    let mut shown = frame.clone();
    for (i, px) in shown.data.chunks_exact_mut(3).enumerate() {
        let (x, y) = (
            (i as u32 % frame.width) as i64,
            (i as u32 / frame.width) as i64,
        );
        if !mask.contains(x, y) {
            for v in px {
                *v = (*v as u32 * 2 / 5 + 150) as u8;
            }
        }
    }
    Canvas::new(&mut shown).mask(mask, MASK_COLOUR, 70);
    let (pw, ph) = (
        ((c[2] - c[0]) as f64 * s).round() as i64,
        ((c[3] - c[1]) as f64 * s).round() as i64,
    );
    let mut canvas = Canvas::new(out);
    for v in 0..ph {
        for u in 0..pw {
            let x = (c[0] + ((u as f64 + 0.5) / s) as i64).min(shown.width as i64 - 1);
            let y = (c[1] + ((v as f64 + 0.5) / s) as i64).min(shown.height as i64 - 1);
            let i = (y as usize * shown.width as usize + x as usize) * 3;
            let px = [shown.data[i], shown.data[i + 1], shown.data[i + 2]];
            canvas.blend(ox + u, oy + v, px, 255);
        }
    }
    let to = |x: f64, y: f64| {
        (
            ox as f64 + (x - c[0] as f64) * s,
            oy as f64 + (y - c[1] as f64) * s,
        )
    };
    if let Some(b) = bbox {
        let (x1, y1) = to(b.x1, b.y1);
        let (x2, y2) = to(b.x2, b.y2);
        canvas.rect(
            x1.round() as i64,
            y1.round() as i64,
            x2.round() as i64,
            y2.round() as i64,
            BOX_COLOUR,
            2,
        );
    }
    for &(x, y) in &mask.background {
        let (u, v) = to(x as f64 + 0.5, y as f64 + 0.5);
        canvas.marker(u, v, 7, Marker::Cross, POINT_COLOUR);
    }
    canvas.rect(ox - 1, oy - 1, ox + pw, oy + ph, INK, 1);
}

/// `background_point.png` (Figs. 9-10), drawn by [`background_point_image`]. Returns whether it
/// was written (not when nothing is picked or the picked frames have no colour image).
pub fn background_point_plot(
    fig: &BackgroundPointFigure,
    input: &rotrack_io::recording::SourceOptions,
    path: &Path,
) -> Result<bool> {
    let Some(out) = background_point_image(fig, input)? else {
        return Ok(false);
    };
    // The best compression: the figure is written once and may be kept in a repository.
    let bytes = rotrack_viz::draw::encode_png(&out, true).map_err(|e| AblationError::Report {
        path: path.display().to_string(),
        message: format!("cannot encode PNG: {e}"),
    })?;
    rotrack_io::write_atomic_bytes(path, &bytes)?;
    Ok(true)
}

/// Figs. 9-10 as an image: one row per picked mask pair, the variant without the background point
/// on the left and the one with it on the right, each the colour frame around the box with the
/// mask ([`MASK_COLOUR`]), the box prompt ([`BOX_COLOUR`]) and the prompt's background points
/// ([`POINT_COLOUR`] crosses), titled with the variant, frame, track and mask area. `input` says
/// how to read the sequences (the config's `[source]`). `None` when nothing is picked or the
/// picked frames have no colour image.
pub fn background_point_image(
    fig: &BackgroundPointFigure,
    input: &rotrack_io::recording::SourceOptions,
) -> Result<Option<ColorImage>> {
    let mut images: BTreeMap<(String, u32), ColorImage> = BTreeMap::new();
    let mut by_seq: BTreeMap<&str, (&Path, Vec<u32>)> = BTreeMap::new();
    for p in &fig.picked {
        let e = by_seq
            .entry(&p.sequence)
            .or_insert((&p.sequence_dir, Vec::new()));
        e.1.push(p.frame);
    }
    for (seq, (dir, mut frames)) in by_seq {
        frames.sort_unstable();
        frames.dedup();
        for (f, img) in colour_frames(dir, input, &frames)? {
            images.insert((seq.to_string(), f), img);
        }
    }
    let rows: Vec<(&MaskPair, &ColorImage)> = fig
        .picked
        .iter()
        .filter_map(|p| Some((p, images.get(&(p.sequence.clone(), p.frame))?)))
        .collect();
    if rows.is_empty() {
        return Ok(None);
    }
    let (title, small) = (Font::new(17.0), Font::new(14.0));
    let th = small.line_height() as i64;
    let names = [&fig.pair.without, &fig.pair.with];
    let prompt_of = |m: &TrackMask| match m.background.len() {
        0 => "box only".to_string(),
        n => format!(
            "box + {n} background point{}",
            if n == 1 { "" } else { "s" }
        ),
    };
    let area_line = |m: &TrackMask| format!("{}: {} px", prompt_of(m), m.area());
    // Each column as wide as its widest label, the crops scaled to fit it and PANEL_H.
    let col_w = rows
        .iter()
        .flat_map(|(p, _)| [area_line(&p.without), area_line(&p.with)])
        .chain(names.iter().map(|n| n.to_string()))
        .map(|t| small.width(&t) as i64)
        .max()
        .unwrap_or(1)
        .max(PANEL_MIN_W);
    let layout: Vec<([i64; 4], f64)> = rows
        .iter()
        .map(|(p, img)| {
            let c = crop_of(p, img.width, img.height);
            let (w, h) = ((c[2] - c[0]) as f64, (c[3] - c[1]) as f64);
            (c, (PANEL_H / h).min(col_w as f64 / w))
        })
        .collect();
    let heading = "Figs. 9-10: the mask without and with the background point";
    let sub = format!(
        "{} of {} common masks differ (mean IoU {:.3}); the {} with the lowest IoU:",
        fig.differing,
        fig.common,
        fig.mean_iou,
        rows.len()
    );
    let text_w = [title.width(heading), small.width(&sub), small.width(LEGEND)]
        .into_iter()
        .max()
        .unwrap_or(0) as i64;
    let head = MARGIN + title.line_height() as i64 + 2 * th + 8 + MARGIN;
    let row_h = 3 * th + 10 + PANEL_H as i64 + MARGIN;
    let width = (3 * MARGIN + 2 * col_w).max(2 * MARGIN + text_w);
    let height = head + rows.len() as i64 * row_h;
    let mut out = ColorImage {
        width: width as u32,
        height: height as u32,
        data: vec![255; (width * height * 3) as usize],
    };
    {
        let mut c = Canvas::new(&mut out);
        title.draw(&mut c, MARGIN, MARGIN, heading, INK);
        let y = MARGIN + title.line_height() as i64 + 4;
        small.draw(&mut c, MARGIN, y, &sub, INK);
        small.draw(&mut c, MARGIN, y + th + 2, LEGEND, INK);
    }
    // The two columns centred when the heading is wider than they are.
    let left = (width - 3 * MARGIN - 2 * col_w) / 2 + MARGIN;
    for (k, ((p, img), (crop, s))) in rows.iter().zip(&layout).enumerate() {
        let y0 = head + k as i64 * row_h;
        {
            let mut c = Canvas::new(&mut out);
            c.fill_rect(
                left,
                y0 - MARGIN / 2,
                width - left - 1,
                y0 - MARGIN / 2,
                [200, 200, 200],
                255,
            );
            let row = format!(
                "{}, frame {}, track {}: IoU {:.3}",
                p.sequence, p.frame, p.id, p.iou
            );
            title.draw(&mut c, left, y0, &row, INK);
        }
        for (col, mask) in [&p.without, &p.with].into_iter().enumerate() {
            let x0 = left + col as i64 * (col_w + MARGIN);
            let y1 = y0 + th + 4;
            {
                let mut c = Canvas::new(&mut out);
                small.draw(&mut c, x0, y1, names[col], INK);
                small.draw(&mut c, x0, y1 + th, &area_line(mask), INK);
            }
            panel(
                &mut out,
                img,
                mask,
                p.bbox,
                *crop,
                *s,
                (x0, y1 + 2 * th + 4),
            );
        }
    }
    Ok(Some(out))
}

const LEGEND: &str =
    "cyan: the mask (the rest dimmed); yellow: the box prompt; red x: the prompt's background point";

/// The report's section on Figs. 9-10 (nothing when the plan has no such pair): `png` is the
/// figure's file name when it was drawn, or why it could not be.
pub fn section(
    md: &mut String,
    figs: &[BackgroundPointFigure],
    pairs: usize,
    png: std::result::Result<Option<&str>, String>,
) {
    use std::fmt::Write as _;
    if pairs == 0 {
        return;
    }
    let _ = writeln!(
        md,
        "\n## The mask with and without the background point (the paper's Figs. 9-10)\n"
    );
    if figs.is_empty() {
        let _ = writeln!(
            md,
            "No frame qualifies: the {pairs} pair(s) of variants that differ only in `[locate] \
             background_point` have no mask of the same sequence, frame and track (did they \
             segment?), so `background_point.png` is not written."
        );
        return;
    }
    for (i, f) in figs.iter().enumerate() {
        let _ = writeln!(
            md,
            "`{}` (box prompt) against `{}` (box + background point): {} masks of the same \
             sequence, frame and track, {} differ, mean IoU {:.3}.\n",
            f.pair.without, f.pair.with, f.common, f.differing, f.mean_iou
        );
        if f.picked.is_empty() {
            let _ = writeln!(
                md,
                "No frame qualifies: the masks are the same on every frame, so no figure is drawn \
                 (a segmenter that ignores background points, such as `depth`, gives this).\n"
            );
            continue;
        }
        let _ = writeln!(md, "| sequence | frame | track | IoU | area without (px) | area with (px) |\n|---|---|---|---|---|---|");
        for p in &f.picked {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3} | {} | {} |",
                p.sequence,
                p.frame,
                p.id,
                p.iou,
                p.without.area(),
                p.with.area()
            );
        }
        match &png {
            Ok(Some(file)) if i == 0 => {
                let _ = writeln!(
                    md,
                    "\n![The mask without and with the background point]({file})\n"
                );
            }
            Err(e) if i == 0 => {
                let _ = writeln!(
                    md,
                    "\n`background_point.png` is not written: {}\n",
                    e.replace('\n', " ")
                );
            }
            _ => {}
        }
    }
}
