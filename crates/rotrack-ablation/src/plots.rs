//! PNG plots of an ablation (plotters, bitmap backend, embedded DejaVu font).

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Once;

use plotters::prelude::*;
use rotrack_core::Warp;

use crate::{AblationError, Result};

static FONT: Once = Once::new();

fn ensure_font() {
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
/// half-written plot is left under its final name.
fn atomic_png(path: &Path, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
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
            .map_err(|e| err(path, e))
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

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// The colour of series `i`.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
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

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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

/// Grouped bars of HOTA and IDF1 per variant, and IDSW per variant beside them.
pub fn metric_bars(
    path: &Path,
    names: &[String],
    hota: &[f64],
    idf1: &[f64],
    idsw: &[f64],
) -> Result<()> {
    atomic_png(path, |tmp| {
        ensure_font();
        let root = BitMapBackend::new(tmp, (1200, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        let (left, right) = root.split_horizontally(760);
        let n = names.len().max(1) as f64;
        let label = |x: &f64| -> String {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].clone()
            } else {
                String::new()
            }
        };
        {
            let mut chart = ChartBuilder::on(&left)
                .caption("HOTA and IDF1 per variant (COMBINED)", ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(60)
                .y_label_area_size(50)
                .build_cartesian_2d(-0.6f64..n - 0.4, 0f64..100f64)
                .map_err(|e| err(path, e))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(names.len().max(1) * 2 + 1)
                .x_label_formatter(&label)
                .y_desc("score (%)")
                .x_desc("variant")
                .draw()
                .map_err(|e| err(path, e))?;
            for (k, (vals, lab)) in [(hota, "HOTA"), (idf1, "IDF1")].into_iter().enumerate() {
                let c = color(k);
                chart
                    .draw_series(vals.iter().enumerate().map(|(i, &v)| {
                        let x0 = i as f64 - 0.38 + k as f64 * 0.38;
                        Rectangle::new([(x0, 0.0), (x0 + 0.36, v)], c.filled())
                    }))
                    .map_err(|e| err(path, e))?
                    .label(lab)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled())
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| err(path, e))?;
        }
        {
            let top = idsw.iter().cloned().fold(1.0, f64::max) * 1.15;
            let mut chart = ChartBuilder::on(&right)
                .caption("ID switches (COMBINED)", ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(60)
                .y_label_area_size(50)
                .build_cartesian_2d(-0.6f64..n - 0.4, 0f64..top)
                .map_err(|e| err(path, e))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(names.len().max(1) * 2 + 1)
                .x_label_formatter(&label)
                .y_desc("IDSW (count)")
                .x_desc("variant")
                .draw()
                .map_err(|e| err(path, e))?;
            chart
                .draw_series(idsw.iter().enumerate().map(|(i, &v)| {
                    Rectangle::new(
                        [(i as f64 - 0.3, 0.0), (i as f64 + 0.3, v)],
                        color(3).filled(),
                    )
                }))
                .map_err(|e| err(path, e))?;
        }
        root.present().map_err(|e| err(path, e))
    })
}

/// One line of a panel: its label and `(x, y)` points.
pub type Series = (String, Vec<(f64, f64)>);

/// One panel: its title, y-axis label and lines.
pub type Panel = (String, String, Vec<Series>);

/// Several per-frame line series in stacked panels sharing the frame axis.
pub fn line_panels(path: &Path, title: &str, panels: &[Panel]) -> Result<()> {
    atomic_png(path, |tmp| {
        ensure_font();
        let h = 60 + 300 * panels.len() as u32;
        let root = BitMapBackend::new(tmp, (1200, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        let root = root
            .titled(title, ("sans-serif", 24))
            .map_err(|e| err(path, e))?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (area, (ptitle, ylabel, series)) in areas.iter().zip(panels) {
            let (x0, x1) = range(series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)));
            let (y0, y1) = range(series.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)));
            let mut chart = ChartBuilder::on(area)
                .caption(ptitle, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| err(path, e))?;
            chart
                .configure_mesh()
                .x_desc("frame")
                .y_desc(ylabel.as_str())
                .draw()
                .map_err(|e| err(path, e))?;
            for (i, (label, pts)) in series.iter().enumerate() {
                let c = color(i);
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                    .map_err(|e| err(path, e))?
                    .label(label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| err(path, e))?;
        }
        root.present().map_err(|e| err(path, e))
    })
}
