//! PNG plots of an ablation (plotters, bitmap backend, embedded DejaVu font): the drawing
//! primitives. What is plotted is prepared in [`crate::figures`].
//!
//! Every chart keeps its legend outside the data (a strip on the right), prints frame numbers and
//! counts as integers ([`int_tick`]) and other values without a trailing `.0` ([`tick_label`]).

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use rotrack_core::Warp;

use crate::error::{AblationError, Result};

static FONT: Once = Once::new();

/// Registers the embedded DejaVu Sans as `sans-serif` (once per process); every chart of the
/// bitmap backend needs it.
pub fn ensure_font() {
    FONT.call_once(|| {
        // The bitmap backend has no system fonts; register one that ships with the binary.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Draws a PNG into a temporary beside `path` (`.<name>.tmp-<pid>-<n>.png`: plotters picks the
/// format from the extension) and renames it over `path`; on error the temporary is removed, so no
/// half-written plot is left under its final name. Generic in the error so that other reports
/// (`rotrack tune`'s) draw through it with their own.
pub fn atomic_png<E: From<AblationError>>(
    path: &Path,
    draw: impl FnOnce(&Path) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = path.with_file_name(format!(".{stem}.tmp-{}-{n}.png", std::process::id()));
    let result = draw(&tmp).and_then(|()| {
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .and_then(|()| std::fs::rename(&tmp, path))
            .map_err(|e| E::from(err(path, e)))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn err(path: &Path, e: impl std::fmt::Display) -> AblationError {
    AblationError::Report {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(31, 31, 31),
];

/// The colour of series `i`.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The light grey of reference curves (the motion without compensation, the ground truth).
pub const GREY: RGBColor = RGBColor(150, 150, 150);

/// A tick label for an integer axis (frames, counts): the integer, or nothing between integers
/// (plotters may put ticks at halves on short ranges).
pub fn int_tick(x: &f64) -> String {
    let r = x.round();
    if (x - r).abs() < 1e-6 {
        format!("{}", r as i64)
    } else {
        String::new()
    }
}

/// A tick label for a continuous axis: at most 3 decimals, no trailing zeros (`0.5`, `20`, `-1.25`).
pub fn tick_label(x: &f64) -> String {
    let s = format!("{:.3}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// Motion of one frame as plotted: roll in degrees and the shift of the image centre in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSample {
    /// Rotation of the image, degrees.
    pub roll_deg: f64,
    /// Horizontal shift of the image centre, px.
    pub du: f64,
    /// Vertical shift of the image centre, px.
    pub dv: f64,
}

/// Describes a warp by its rotation and the displacement of `(cx, cy)`; this is comparable between
/// warps about the top-left origin (ECC, ORB) and about the principal point (IMU).
pub fn motion_sample(w: &Warp, cx: f64, cy: f64) -> MotionSample {
    let a = w.local_affine(cx, cy);
    let (u, v) = w.apply(cx, cy);
    MotionSample {
        roll_deg: a.m[1][0].atan2(a.m[0][0]).to_degrees(),
        du: u - cx,
        dv: v - cy,
    }
}

/// `(lo, hi)` of the finite values, padded by 8% (`(0, 1)` when there are none).
pub fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

/// `(first − 0.5, last + 0.5)` of the finite frame numbers (`(0, 1)` when there are none): a frame
/// axis without padding before frame 1.
pub fn frame_range(frames: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in frames.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo.is_finite() {
        (lo - 0.5, hi + 0.5)
    } else {
        (0.0, 1.0)
    }
}

/// One curve of a [`LinePanel`].
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// `(x, y)` points in x order.
    pub points: Vec<(f64, f64)>,
    /// Its colour.
    pub color: RGBColor,
    /// Stroke width, px.
    pub width: u32,
    /// Break the curve where x jumps by more than this (frames a track was lost), instead of
    /// bridging the gap with a straight segment.
    pub max_gap: Option<f64>,
    /// Text drawn at the curve's first point (a track id).
    pub tag: Option<String>,
}

impl Line {
    /// A 2 px curve in `color` that bridges gaps.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Line {
            label: label.into(),
            points,
            color,
            width: 2,
            max_gap: None,
            tag: None,
        }
    }

    /// The curve split at its gaps.
    fn runs(&self) -> Vec<&[(f64, f64)]> {
        let Some(gap) = self.max_gap else {
            return vec![&self.points[..]];
        };
        let mut out = Vec::new();
        let mut start = 0;
        for i in 1..self.points.len() {
            if self.points[i].0 - self.points[i - 1].0 > gap {
                out.push(&self.points[start..i]);
                start = i;
            }
        }
        out.push(&self.points[start..]);
        out
    }
}

/// One chart: a title, axis descriptions and curves over frames.
#[derive(Debug, Clone, Default)]
pub struct LinePanel {
    /// Caption above the chart.
    pub title: String,
    /// y-axis description.
    pub y_desc: String,
    /// The curves; the legend lists those with a label.
    pub lines: Vec<Line>,
    /// The y range (default: that of the data).
    pub y_range: Option<(f64, f64)>,
    /// The x range (default: that of the data).
    pub x_range: Option<(f64, f64)>,
    /// Horizontal reference lines `(y, colour)`, dashed.
    pub hlines: Vec<(f64, RGBColor)>,
    /// The x-axis description of a continuous x axis (ticks as [`tick_label`]); `None`: frames
    /// (`frame`, integer ticks).
    pub x_desc: Option<String>,
}

/// Legend width of a set of labels, px (0 when none has a label).
fn legend_width(lines: &[&Line]) -> u32 {
    let chars = lines
        .iter()
        .map(|l| l.label.chars().count())
        .max()
        .unwrap_or(0);
    if chars == 0 {
        0
    } else {
        (chars as u32 * 8 + 50).clamp(120, 380)
    }
}

/// Draws a legend (a short line and the label per entry) into `area`, top-aligned.
fn draw_legend(
    area: &DrawingArea<BitMapBackend, Shift>,
    lines: &[&Line],
    path: &Path,
) -> Result<()> {
    let style = ("sans-serif", 15).into_font().color(&BLACK);
    let mut y = 42;
    for l in lines.iter().filter(|l| !l.label.is_empty()) {
        area.draw(&PathElement::new(
            vec![(6, y), (30, y)],
            l.color.stroke_width(l.width.max(2) + 1),
        ))
        .map_err(|e| err(path, e))?;
        area.draw(&Text::new(l.label.clone(), (36, y - 8), style.clone()))
            .map_err(|e| err(path, e))?;
        y += 22;
    }
    Ok(())
}

/// Draws one panel into `area`, with its legend in a strip `legend_w` px wide on the right.
fn draw_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    p: &LinePanel,
    legend_w: u32,
    path: &Path,
) -> Result<()> {
    let (w, _) = area.dim_in_pixel();
    let (plot, legend) = if legend_w > 0 {
        area.split_horizontally(w.saturating_sub(legend_w))
    } else {
        area.split_horizontally(w)
    };
    let (x0, x1) = p
        .x_range
        .unwrap_or_else(|| frame_range(p.lines.iter().flat_map(|l| l.points.iter().map(|q| q.0))));
    let (y0, y1) = p.y_range.unwrap_or_else(|| {
        range(
            p.lines
                .iter()
                .flat_map(|l| l.points.iter().map(|q| q.1))
                .chain(p.hlines.iter().map(|h| h.0)),
        )
    });
    let mut chart = ChartBuilder::on(&plot)
        .caption(&p.title, ("sans-serif", 17))
        .margin(8)
        .margin_right(16)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .max_light_lines(1)
        .x_labels(12)
        .y_labels(8)
        .x_label_formatter(if p.x_desc.is_some() {
            &tick_label
        } else {
            &int_tick
        })
        .y_label_formatter(&tick_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .x_desc(p.x_desc.as_deref().unwrap_or("frame"))
        .y_desc(p.y_desc.as_str())
        .draw()
        .map_err(|e| err(path, e))?;
    for &(y, c) in &p.hlines {
        chart
            .draw_series(DashedLineSeries::new(
                [(x0, y), (x1, y)],
                8,
                5,
                c.stroke_width(1),
            ))
            .map_err(|e| err(path, e))?;
    }
    for l in &p.lines {
        for run in l.runs() {
            if run.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        run[0],
                        l.width + 1,
                        l.color.filled(),
                    )))
                    .map_err(|e| err(path, e))?;
            } else {
                chart
                    .draw_series(LineSeries::new(
                        run.iter().copied(),
                        l.color.stroke_width(l.width),
                    ))
                    .map_err(|e| err(path, e))?;
            }
        }
    }
    for l in &p.lines {
        if let (Some(tag), Some(&first)) = (&l.tag, l.points.first()) {
            let style = ("sans-serif", 14).into_font().color(&l.color);
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(first) + Text::new(tag.clone(), (-4, -18), style),
                ))
                .map_err(|e| err(path, e))?;
        }
    }
    if legend_w > 0 {
        let lines: Vec<&Line> = p.lines.iter().collect();
        draw_legend(&legend, &lines, path)?;
    }
    Ok(())
}

/// Panels in a grid of `cols` columns (rows of `row_h` px, 1200 px wide), under a title. Each
/// panel has its legend on its right when any of its lines has a label.
pub fn panel_grid(
    path: &Path,
    title: &str,
    panels: &[LinePanel],
    cols: usize,
    row_h: u32,
) -> Result<()> {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    atomic_png(path, |tmp| {
        ensure_font();
        let h = 50 + row_h * rows as u32;
        let root = BitMapBackend::new(tmp, (1200, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| err(path, e))?;
        let areas = root.split_evenly((rows, cols));
        for (area, p) in areas.iter().zip(panels) {
            let lines: Vec<&Line> = p.lines.iter().collect();
            draw_panel(area, p, legend_width(&lines), path)?;
        }
        root.present().map_err(|e| err(path, e))
    })
}

/// Stacked panels sharing the frame axis (one column, 300 px a panel), legends on the right, all
/// as wide as the widest.
pub fn line_panels(path: &Path, title: &str, panels: &[LinePanel]) -> Result<()> {
    atomic_png(path, |tmp| {
        ensure_font();
        let h = 50 + 300 * panels.len().max(1) as u32;
        let root = BitMapBackend::new(tmp, (1200, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| err(path, e))?;
        let all: Vec<&Line> = panels.iter().flat_map(|p| p.lines.iter()).collect();
        let legend_w = legend_width(&all);
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (area, p) in areas.iter().zip(panels) {
            draw_panel(area, p, legend_w, path)?;
        }
        root.present().map_err(|e| err(path, e))
    })
}

/// Horizontal bars of HOTA and IDF1 per variant, and of IDSW beside them, one row per variant
/// (names on the left, values at the bar ends).
pub fn metric_bars(
    path: &Path,
    names: &[String],
    hota: &[f64],
    idf1: &[f64],
    idsw: &[f64],
) -> Result<()> {
    atomic_png(path, |tmp| {
        ensure_font();
        let n = names.len().max(1);
        let h = (110 + 46 * n as u32).max(300);
        let root = BitMapBackend::new(tmp, (1200, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        let name_w = names.iter().map(|s| s.chars().count()).max().unwrap_or(4) as u32 * 9 + 16;
        let (header, body) = root.split_vertically(40);
        let (left, right) = body.split_horizontally(800);
        let title = ("sans-serif", 20).into_font().color(&BLACK);
        header
            .draw(&Text::new(
                "HOTA and IDF1 per variant (COMBINED)",
                (name_w as i32 + 20, 12),
                title.clone(),
            ))
            .map_err(|e| err(path, e))?;
        header
            .draw(&Text::new("ID switches (COMBINED)", (830, 12), title))
            .map_err(|e| err(path, e))?;
        for (k, lab) in ["HOTA", "IDF1"].into_iter().enumerate() {
            let x = 600 + 90 * k as i32;
            header
                .draw(&Rectangle::new([(x, 15), (x + 18, 29)], color(k).filled()))
                .map_err(|e| err(path, e))?;
            header
                .draw(&Text::new(
                    lab,
                    (x + 24, 13),
                    ("sans-serif", 16).into_font().color(&BLACK),
                ))
                .map_err(|e| err(path, e))?;
        }
        // Variant i is row n-1-i, so the first variant is on top.
        let row = |i: usize| (n - 1 - i) as f64;
        let label = |y: &f64| -> String {
            let r = y.round();
            if (y - r).abs() < 1e-6
                && r >= 0.0
                && (r as usize) < n
                && n - 1 - (r as usize) < names.len()
            {
                names[n - 1 - r as usize].clone()
            } else {
                String::new()
            }
        };
        let text = ("sans-serif", 13).into_font().color(&BLACK);
        {
            let mut chart = ChartBuilder::on(&left)
                .margin(12)
                .margin_right(30)
                .x_label_area_size(44)
                .y_label_area_size(name_w)
                .build_cartesian_2d(0f64..100f64, -0.6f64..n as f64 - 0.4)
                .map_err(|e| err(path, e))?;
            chart
                .configure_mesh()
                .disable_y_mesh()
                .light_line_style(RGBColor(238, 238, 238))
                .max_light_lines(1)
                .y_labels(n * 2 + 3)
                .y_label_formatter(&label)
                .x_label_formatter(&int_tick)
                .label_style(("sans-serif", 15))
                .x_desc("score (%)")
                .draw()
                .map_err(|e| err(path, e))?;
            for (k, vals) in [hota, idf1].into_iter().enumerate() {
                let c = color(k);
                let offset = if k == 0 { 0.02 } else { -0.38 };
                chart
                    .draw_series(vals.iter().enumerate().map(|(i, &v)| {
                        let y0 = row(i) + offset;
                        Rectangle::new([(0.0, y0), (v, y0 + 0.36)], c.filled())
                    }))
                    .map_err(|e| err(path, e))?;
                chart
                    .draw_series(vals.iter().enumerate().map(|(i, &v)| {
                        EmptyElement::at((v, row(i) + offset + 0.18))
                            + Text::new(format!("{v:.1}"), (4, -7), text.clone())
                    }))
                    .map_err(|e| err(path, e))?;
            }
        }
        {
            let top = (idsw.iter().cloned().fold(1.0, f64::max) * 1.2).ceil();
            let mut chart = ChartBuilder::on(&right)
                .margin(12)
                .margin_right(30)
                .x_label_area_size(44)
                .y_label_area_size(8)
                .build_cartesian_2d(0f64..top, -0.6f64..n as f64 - 0.4)
                .map_err(|e| err(path, e))?;
            chart
                .configure_mesh()
                .disable_y_mesh()
                .light_line_style(RGBColor(238, 238, 238))
                .max_light_lines(1)
                .y_labels(0)
                .x_labels(6)
                .x_label_formatter(&int_tick)
                .label_style(("sans-serif", 15))
                .x_desc("IDSW (count)")
                .draw()
                .map_err(|e| err(path, e))?;
            chart
                .draw_series(idsw.iter().enumerate().map(|(i, &v)| {
                    Rectangle::new([(0.0, row(i) - 0.3), (v, row(i) + 0.3)], color(3).filled())
                }))
                .map_err(|e| err(path, e))?;
            chart
                .draw_series(idsw.iter().enumerate().map(|(i, &v)| {
                    EmptyElement::at((v, row(i)))
                        + Text::new(format!("{}", v.round() as i64), (4, -7), text.clone())
                }))
                .map_err(|e| err(path, e))?;
        }
        root.present().map_err(|e| err(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_integers_or_short_decimals() {
        assert_eq!(int_tick(&20.0), "20");
        assert_eq!(int_tick(&-3.0000000001), "-3");
        assert_eq!(int_tick(&2.5), "");
        assert_eq!(tick_label(&20.0), "20");
        assert_eq!(tick_label(&0.5), "0.5");
        assert_eq!(tick_label(&-1.25), "-1.25");
        assert_eq!(tick_label(&-0.0001), "0");
        assert_eq!(tick_label(&0.123456), "0.123");
    }

    #[test]
    fn lines_break_at_gaps() {
        let mut l = Line::new(
            "a",
            vec![(1.0, 0.0), (2.0, 0.0), (9.0, 0.0), (10.0, 1.0)],
            BLACK,
        );
        assert_eq!(l.runs().len(), 1);
        l.max_gap = Some(1.5);
        let runs = l.runs();
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0].len(), 2);
        assert_eq!(runs[1], &[(9.0, 0.0), (10.0, 1.0)]);
    }

    #[test]
    fn plots_have_the_expected_size() {
        let dir = std::env::temp_dir().join(format!("rotrack-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let names: Vec<String> = ["a", "bb", "ccc"].map(String::from).to_vec();
        let bars = dir.join("bars.png");
        metric_bars(
            &bars,
            &names,
            &[50.0, 60.0, 70.0],
            &[55.0, 65.0, 75.0],
            &[3.0, 2.0, 1.0],
        )
        .unwrap();
        assert_eq!(png_size(&bars), (1200, 300));
        let panel = LinePanel {
            title: "t".into(),
            y_desc: "y".into(),
            lines: vec![Line::new("l", vec![(1.0, 1.0), (2.0, 3.0)], color(0))],
            ..Default::default()
        };
        let grid = dir.join("grid.png");
        panel_grid(
            &grid,
            "grid",
            &[panel.clone(), panel.clone(), panel.clone()],
            2,
            200,
        )
        .unwrap();
        assert_eq!(png_size(&grid), (1200, 50 + 2 * 200));
        let stacked = dir.join("stacked.png");
        line_panels(&stacked, "stacked", &[panel.clone(), panel]).unwrap();
        assert_eq!(png_size(&stacked), (1200, 50 + 2 * 300));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Width and height from a PNG's IHDR chunk.
    pub(crate) fn png_size(path: &Path) -> (u32, u32) {
        let b = std::fs::read(path).unwrap();
        assert_eq!(
            &b[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is not a PNG",
            path.display()
        );
        assert_eq!(&b[12..16], b"IHDR");
        let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        (be(16), be(20))
    }
}
