//! What the report plots, computed from an [`AblationResult`]: the motion sources' warp error
//! ([`crate::warp_error`]), the 3D target point with and without RMC and per track id
//! ([`crate::points3d`]), the Kalman prediction error and one track's 3D point; and the PNGs.

use std::path::Path;

use rotrack_core::Warp;

use crate::plots::{color, line_panels, panel_grid, Line, LinePanel, GREY};

/// The ground truth's colour where it is drawn over other curves.
const BLACK_ISH: plotters::style::RGBColor = plotters::style::RGBColor(40, 40, 40);
use crate::error::Result;
use crate::points3d::{compare_x, x_per_id, IdSpan, Point, XComparison};
use crate::runner::{AblationResult, JobResult};
use crate::warp_error::{error_series, source_errors, ErrorStats, SourceError};

/// Options of the report.
#[derive(Debug, Clone, Default)]
pub struct ReportOptions {
    /// The variant whose warps the motion sources are compared with instead of the true warps
    /// (default: the true warps when the sequence has them, else the first variant with sparse
    /// optical flow, ORB, ECC, replayed or IMU motion, in that order).
    pub motion_reference: Option<String>,
}

/// What the warps are compared with.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// The sequence's true warps (that file, relative to the sequence).
    Truth(String),
    /// A variant's warps.
    Variant(String),
}

impl Reference {
    /// As the report names it.
    pub fn describe(&self) -> String {
        match self {
            Reference::Truth(f) => format!("the true warps (`{f}`)"),
            Reference::Variant(v) => format!("the warps of `{v}` (no true warps chosen)"),
        }
    }
}

/// The warp error of every motion source on one sequence.
#[derive(Debug, Clone)]
pub struct MotionFigure {
    /// The sequence.
    pub sequence: String,
    /// What the warps are compared with.
    pub reference: Reference,
    /// The reference warps, index `i` is frame `i + 1`.
    pub reference_warps: Vec<Warp>,
    /// Image width and height, px.
    pub image: (f64, f64),
    /// The error without compensation: the reference motion itself.
    pub baseline: Vec<(u32, f64)>,
    /// Its summary.
    pub baseline_stats: ErrorStats,
    /// Each source, best first.
    pub sources: Vec<SourceError>,
}

/// Image width and height of a sequence (640 × 480 when it has no `seqinfo.ini`).
pub fn image_size(seq_dir: &Path) -> (f64, f64) {
    rotrack_io::SeqInfo::read(seq_dir)
        .map(|i| (i.im_width as f64, i.im_height as f64))
        .unwrap_or((640.0, 480.0))
}

/// The true warps of a sequence and their file name.
pub fn true_warps(seq_dir: &Path) -> Option<(String, Vec<Warp>)> {
    ["gt/warps.txt", "gmc_gt.txt"].iter().find_map(|f| {
        let p = seq_dir.join(f);
        let w = rotrack_io::rgbd::read_warps(&p).ok()?;
        Some((f.to_string(), w.into_iter().map(Warp::Affine).collect()))
    })
}

fn motion_kind<'a>(result: &'a AblationResult, config: &str) -> Option<&'a str> {
    let c = result.configs.iter().find(|c| c.name == config)?;
    c.config
        .as_ref()
        .ok()?
        .motion
        .as_ref()?
        .get("kind")?
        .as_str()
}

/// The jobs of `seq` that have run data, in plan order.
fn jobs_on<'a>(result: &'a AblationResult, seq: &'a str) -> impl Iterator<Item = &'a JobResult> {
    result
        .jobs
        .iter()
        .filter(move |j| j.sequence == seq && j.has_run_data())
}

/// The warp error of every variant that compensates motion on `seq`, or `None` when none does or
/// there is nothing to compare with.
pub fn motion_figure(
    result: &AblationResult,
    seq: &str,
    opts: &ReportOptions,
) -> Option<MotionFigure> {
    let jobs: Vec<&JobResult> = jobs_on(result, seq).collect();
    let dir = &jobs.first()?.sequence_dir;
    let moving: Vec<&JobResult> = jobs
        .iter()
        .copied()
        .filter(|j| j.warps.iter().any(|w| !w.is_identity()))
        .collect();
    let chosen = |name: &str| {
        moving
            .iter()
            .find(|j| j.config == name)
            .map(|j| (Reference::Variant(name.to_string()), j.warps.clone()))
    };
    let (reference, reference_warps) = match &opts.motion_reference {
        Some(name) => chosen(name)?,
        None => match true_warps(dir) {
            Some((f, w)) => (Reference::Truth(f), w),
            None => ["sof", "orb", "ecc", "replay", "imu"]
                .iter()
                .find_map(|k| {
                    let j = moving
                        .iter()
                        .find(|j| motion_kind(result, &j.config) == Some(*k))?;
                    chosen(&j.config)
                })?,
        },
    };
    let image = image_size(dir);
    let sources: Vec<(String, &[Warp])> = moving
        .iter()
        .filter(|j| reference != Reference::Variant(j.config.clone()))
        .map(|j| (j.config.clone(), &j.warps[..]))
        .collect();
    if sources.is_empty() {
        return None;
    }
    let identity = vec![Warp::default(); reference_warps.len()];
    let baseline = error_series(&identity, &reference_warps, image.0, image.1);
    Some(MotionFigure {
        sequence: seq.to_string(),
        baseline_stats: ErrorStats::of(baseline.iter().map(|e| e.1)),
        baseline,
        sources: source_errors(&sources, &reference_warps, image.0, image.1),
        reference,
        reference_warps,
        image,
    })
}

/// `warp_error.png`: one panel per source (best first) that is not the reference itself, its error
/// in colour over the error without compensation in grey, all on the same y scale. `false` (no
/// file) when every source equals the reference.
pub fn motion_plot(fig: &MotionFigure, path: &Path) -> Result<bool> {
    if fig.sources.iter().all(|s| s.is_exact()) {
        return Ok(false);
    }
    let p95 = fig.sources.iter().map(|s| s.stats.p95).fold(0.0, f64::max);
    let top = (fig.baseline_stats.p95.max(p95) * 1.15).max(1e-3);
    let clip = |v: &[(u32, f64)]| -> Vec<(f64, f64)> {
        v.iter().map(|&(f, e)| (f as f64, e.min(top))).collect()
    };
    let panels: Vec<LinePanel> = fig
        .sources
        .iter()
        .filter(|s| !s.is_exact())
        .enumerate()
        .map(|(i, s)| {
            let off = s.errors.iter().filter(|e| e.1 > top).count();
            let off = if off > 0 {
                format!(", {off} off scale")
            } else {
                String::new()
            };
            let mut source = Line::new("", clip(&s.errors), color(i));
            source.width = 2;
            let mut base = Line::new("", clip(&fig.baseline), GREY);
            base.width = 1;
            LinePanel {
                title: format!(
                    "{}: mean {:.2} px, p95 {:.2}, max {:.2}{off}",
                    s.label(),
                    s.stats.mean,
                    s.stats.p95,
                    s.stats.max
                ),
                y_desc: "error (px)".into(),
                lines: vec![base, source],
                y_range: Some((0.0, top)),
                ..Default::default()
            }
        })
        .collect();
    let reference = match &fig.reference {
        Reference::Truth(_) => "the true warp".to_string(),
        Reference::Variant(v) => format!("{v}'s warp"),
    };
    panel_grid(
        path,
        &format!(
            "Warp error against {reference} on {} (grey: no compensation, mean {:.2} px)",
            fig.sequence, fig.baseline_stats.mean
        ),
        &panels,
        2,
        230,
    )?;
    Ok(true)
}

/// Fig. 7 and Fig. 8 on one sequence: the target's x with and without RMC, and every track's x.
#[derive(Debug, Clone)]
pub struct PointsFigure {
    /// The sequence.
    pub sequence: String,
    /// One comparison per variant with RMC that has a counterpart without (plan order).
    pub comparisons: Vec<XComparison>,
    /// `(variant, its points, its spans per id)` of the first comparison's two variants.
    pub per_id: Vec<(String, Vec<Point>, Vec<IdSpan>)>,
}

/// The tables that decide where and how a variant's 3D points come from.
fn locate_tables(result: &AblationResult, config: &str) -> Option<[Option<toml::Table>; 3]> {
    let c = result.configs.iter().find(|c| c.name == config)?;
    let c = c.config.as_ref().ok()?;
    Some([c.locate.clone(), c.occlusion.clone(), c.segmenter.clone()])
}

/// Pairs each variant with RMC (motion kind `imu`) that locates targets with the first variant
/// without motion compensation that locates them the same way (the same `[locate]`, `[occlusion]`
/// and `[segmenter]`), on the first sequence where such a pair has points.
pub fn points_figure(result: &AblationResult) -> Option<PointsFigure> {
    result.sequences.iter().find_map(|seq| {
        let located: Vec<(&JobResult, Vec<Point>)> = jobs_on(result, seq)
            .map(|j| (j, crate::points3d::with_depth(&j.points)))
            .filter(|(_, p)| !p.is_empty())
            .collect();
        let jobs: Vec<&JobResult> = located.iter().map(|(j, _)| *j).collect();
        let points_of = |name: &str| {
            located
                .iter()
                .find(|(j, _)| j.config == name)
                .map(|(_, p)| &p[..])
                .unwrap_or_default()
        };
        let gt = jobs.first().and_then(|j| {
            rotrack_io::rgbd::read_points(&j.sequence_dir.join("gt/points.csv")).ok()
        });
        let comparisons: Vec<XComparison> = jobs
            .iter()
            .filter(|j| motion_kind(result, &j.config) == Some("imu"))
            .filter_map(|w| {
                let tables = locate_tables(result, &w.config)?;
                let o = jobs.iter().find(|o| {
                    result.configs.iter().any(|c| {
                        c.name == o.config && c.config.as_ref().is_ok_and(|c| c.motion.is_none())
                    }) && locate_tables(result, &o.config).as_ref() == Some(&tables)
                })?;
                compare_x(
                    (&w.config, points_of(&w.config)),
                    (&o.config, points_of(&o.config)),
                    gt.as_deref(),
                )
            })
            .collect();
        let first = comparisons.first()?;
        let per_id = [&first.with, &first.without]
            .iter()
            .filter_map(|name| jobs.iter().find(|j| &&j.config == name))
            .map(|j| {
                let p = points_of(&j.config).to_vec();
                let spans = x_per_id(&p);
                (j.config.clone(), p, spans)
            })
            .collect();
        Some(PointsFigure {
            sequence: seq.clone(),
            comparisons,
            per_id,
        })
    })
}

fn xs_of(points: &[Point], id: u64) -> Vec<(f64, f64)> {
    crate::points3d::track(points, id)
        .iter()
        .map(|p| (p.0 as f64, p.2[0]))
        .collect()
}

/// `rmc_point_x.png` (Fig. 7): the target's x with and without RMC (and the truth), and their
/// difference with its mean.
pub fn rmc_x_plot(fig: &PointsFigure, path: &Path) -> Result<()> {
    let c = &fig.comparisons[0];
    let (with, without) = fig
        .per_id
        .iter()
        .fold((None, None), |acc, (n, p, _)| match n {
            n if *n == c.with => (Some(p), acc.1),
            n if *n == c.without => (acc.0, Some(p)),
            _ => acc,
        });
    let mut lines = Vec::new();
    for (k, (name, id, pts)) in [
        (&c.with, c.track_with, with),
        (&c.without, c.track_without, without),
    ]
    .into_iter()
    .enumerate()
    {
        let mut l = Line::new(
            format!("{name} (track {id})"),
            pts.map(|p| xs_of(p, id)).unwrap_or_default(),
            color(k),
        );
        l.max_gap = Some(1.5);
        lines.push(l);
    }
    if let Some((id, t)) = &c.truth {
        // Last and thin, so it shows on top of a run that follows it closely.
        let mut l = Line::new(
            format!("ground truth (person {id})"),
            t.iter().map(|&(f, x)| (f as f64, x)).collect(),
            BLACK_ISH,
        );
        l.width = 1;
        l.max_gap = Some(1.5);
        lines.push(l);
    }
    let s = &c.stats;
    let mut diff = Line::new(
        "x with RMC − x without",
        c.frames
            .iter()
            .map(|&(f, a, b)| (f as f64, a - b))
            .collect(),
        color(3),
    );
    diff.max_gap = Some(1.5);
    let x_range =
        crate::plots::frame_range(lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)));
    let panels = [
        LinePanel {
            title: "x of the target's 3D point (camera frame)".into(),
            y_desc: "x (m)".into(),
            lines,
            x_range: Some(x_range),
            ..Default::default()
        },
        LinePanel {
            title: format!(
                "difference on {} common frames: mean {:.4} m, MSE {:.5} m², max |d| {:.4} m",
                s.frames, s.mean, s.mse, s.max_abs
            ),
            y_desc: "difference (m)".into(),
            lines: vec![diff],
            x_range: Some(x_range),
            hlines: vec![(0.0, GREY), (s.mean, color(3))],
            ..Default::default()
        },
    ];
    line_panels(
        path,
        &format!("3D target point with and without RMC on {}", fig.sequence),
        &panels,
    )
}

/// `point_x_per_id.png` (Fig. 8): x over frames of every track (2 points or more), one panel per
/// variant of the first comparison, ids written at their first point.
pub fn x_per_id_plot(fig: &PointsFigure, path: &Path) -> Result<()> {
    let c = &fig.comparisons[0];
    let all = fig.per_id.iter().flat_map(|(_, p, _)| p.iter());
    let x_range = crate::plots::frame_range(all.clone().map(|p| p.0 as f64));
    let y_range = crate::plots::range(all.map(|p| p.2[0]));
    let panels: Vec<LinePanel> = fig
        .per_id
        .iter()
        .map(|(name, pts, spans)| {
            let target = if *name == c.with {
                c.track_with
            } else {
                c.track_without
            };
            let lines = spans
                .iter()
                .filter(|s| s.frames >= 2)
                .map(|s| {
                    // Coloured by id, so an id has the same colour in both panels.
                    let mut l = Line::new("", xs_of(pts, s.id), color(s.id as usize));
                    l.max_gap = Some(1.5);
                    l.tag = Some(s.id.to_string());
                    l.width = if s.id == target { 4 } else { 2 };
                    l
                })
                .collect();
            LinePanel {
                title: format!(
                    "{name}: {} tracks (thick: track {target}, the compared target)",
                    spans.len()
                ),
                y_desc: "x (m)".into(),
                lines,
                x_range: Some(x_range),
                y_range: Some(y_range),
                ..Default::default()
            }
        })
        .collect();
    line_panels(
        path,
        &format!("x of the 3D point per track id on {}", fig.sequence),
        &panels,
    )
}

/// `prediction_error.png`: the Kalman prediction error per variant, one panel each (variants with
/// the same errors share one), lowest mean first, over that of the first variant without motion
/// compensation in grey, all on the same y scale.
pub fn prediction_plot(result: &AblationResult, seq: &str, path: &Path) -> Result<bool> {
    // (variants, their per-frame errors, whether one of them compensates no motion)
    type Group = (Vec<String>, Vec<(f64, f64)>, bool);
    let mut groups: Vec<Group> = Vec::new();
    for j in jobs_on(result, seq) {
        let p: Vec<(f64, f64)> = j
            .frame_stats
            .iter()
            .filter_map(|f| f.prediction_error_px.map(|e| (f.frame as f64, e)))
            .collect();
        if p.is_empty() {
            continue;
        }
        let still = motion_kind(result, &j.config).is_none();
        match groups.iter_mut().find(|g| g.1 == p) {
            Some(g) => {
                g.0.push(j.config.clone());
                g.2 |= still;
            }
            None => groups.push((vec![j.config.clone()], p, still)),
        }
    }
    if groups.is_empty() {
        return Ok(false);
    }
    let mean = |p: &[(f64, f64)]| p.iter().map(|q| q.1).sum::<f64>() / p.len() as f64;
    let baseline = groups
        .iter()
        .find(|g| g.2)
        .map(|g| (g.0[0].clone(), g.1.clone()));
    groups.sort_by(|a, b| mean(&a.1).total_cmp(&mean(&b.1)));
    let top = groups
        .iter()
        .flat_map(|g| g.1.iter().map(|q| q.1))
        .fold(1e-3, f64::max)
        * 1.05;
    let panels: Vec<LinePanel> = groups
        .iter()
        .enumerate()
        .map(|(i, (names, p, _))| {
            let mut lines = Vec::new();
            if let Some((_, b)) = baseline.as_ref().filter(|b| &b.1 != p) {
                let mut l = Line::new("", b.clone(), GREY);
                l.width = 1;
                lines.push(l);
            }
            lines.push(Line::new("", p.clone(), color(i)));
            LinePanel {
                title: format!("{}: mean {:.2} px", names.join(" = "), mean(p)),
                y_desc: "error (px)".into(),
                lines,
                y_range: Some((0.0, top)),
                ..Default::default()
            }
        })
        .collect();
    let grey = baseline
        .map(|(n, _)| format!(" (grey: {n}, no motion compensation)"))
        .unwrap_or_default();
    panel_grid(
        path,
        &format!("Kalman prediction error on {seq}: predicted centre to matched detection{grey}"),
        &panels,
        2,
        230,
    )?;
    Ok(true)
}

/// A labelled, coloured 3D trajectory `(frame, xyz)`.
type PointSeries = (String, Vec<(f64, [f64; 3])>, plotters::style::RGBColor);

/// `points_xyz.png`: x, y, z over frames of the longest track of the first variant that locates
/// targets, for every such variant (same detections and motion give the same track ids), with the
/// nearest true point.
pub fn points_plot(result: &AblationResult, seq: &str, path: &Path) -> Result<bool> {
    let jobs: Vec<&JobResult> = jobs_on(result, seq)
        .filter(|j| !j.points.is_empty())
        .collect();
    let Some(first) = jobs.first() else {
        return Ok(false);
    };
    let Some(track) = crate::points3d::longest_track(&first.points) else {
        return Ok(false);
    };
    let target = crate::points3d::track(&first.points, track);
    let mut series: Vec<PointSeries> = jobs
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let pts = crate::points3d::track(&j.points, track)
                .iter()
                .map(|p| (p.0 as f64, p.2))
                .collect();
            (j.config.clone(), pts, color(i))
        })
        .collect();
    if let Ok(gt) = rotrack_io::rgbd::read_points(&first.sequence_dir.join("gt/points.csv")) {
        if let Some(gid) = crate::points3d::truth_person(&target, &gt) {
            let (f0, f1) = (target[0].0, target[target.len() - 1].0);
            let pts = gt
                .iter()
                .filter(|g| g.id == gid && g.frame >= f0 && g.frame <= f1)
                .map(|g| (g.frame as f64, g.xyz))
                .collect();
            series.insert(0, (format!("ground truth (person {gid})"), pts, GREY));
        }
    }
    let axis = |k: usize, name: &str| LinePanel {
        title: format!("{name} of track {track} (camera frame)"),
        y_desc: format!("{name} (m)"),
        lines: series
            .iter()
            .map(|(n, p, c)| Line::new(n.clone(), p.iter().map(|q| (q.0, q.1[k])).collect(), *c))
            .collect(),
        ..Default::default()
    };
    let panels = [axis(0, "x"), axis(1, "y"), axis(2, "z")];
    line_panels(
        path,
        &format!("3D target point over frames on {seq}"),
        &panels,
    )?;
    Ok(true)
}

/// One signal of a warp's [`MotionSample`](crate::plots::MotionSample).
type Pick = fn(&crate::plots::MotionSample) -> f64;

/// The paper's Fig. 5: each motion source's per-frame signals on `seq` (the image's roll in
/// degrees and the shift of its centre in pixels, as [`motion_sample`](crate::plots::motion_sample)
/// describes a warp), IMU-derived and image-based (CMC) alike, raw (light: the compensator's own
/// warp) and as applied after the smoothing stage, for the variants whose smoother changed it.
/// Variants with the same signals share a line. Writes nothing and returns `false` when no variant compensates motion on `seq`.
pub fn signals_plot(result: &AblationResult, seq: &str, path: &Path) -> Result<bool> {
    let Some(dir) = jobs_on(result, seq).next().map(|j| j.sequence_dir.clone()) else {
        return Ok(false);
    };
    let (w, h) = image_size(&dir);
    let (cx, cy) = (w / 2.0, h / 2.0);
    let series = |warps: &[Warp], pick: Pick| {
        warps
            .iter()
            .enumerate()
            .map(|(i, wp)| {
                (
                    (i + 1) as f64,
                    pick(&crate::plots::motion_sample(wp, cx, cy)),
                )
            })
            .collect::<Vec<_>>()
    };
    // (names, applied warps, raw warps)
    let mut groups: Vec<(Vec<String>, &[Warp], &[Warp])> = Vec::new();
    for j in jobs_on(result, seq).filter(|j| j.warps.iter().any(|w| !w.is_identity())) {
        match groups.iter_mut().find(|g| g.1 == &j.warps[..]) {
            Some(g) => g.0.push(j.config.clone()),
            None => groups.push((vec![j.config.clone()], &j.warps, &j.raw_warps)),
        }
    }
    if groups.is_empty() {
        return Ok(false);
    }
    let picks: [(&str, Pick); 3] = [
        ("roll (deg)", |m| m.roll_deg),
        ("shift x (px)", |m| m.du),
        ("shift y (px)", |m| m.dv),
    ];
    let panels: Vec<LinePanel> = picks
        .iter()
        .map(|(what, pick)| {
            let mut lines = Vec::new();
            for (i, (names, applied, raw)) in groups.iter().enumerate() {
                let (a, r) = (series(applied, *pick), series(raw, *pick));
                // Smoothed: the applied signal differs from the raw one by more than rounding
                // (a `none` smoother's chart round trip moves the last bits).
                let smoothed =
                    r.len() == a.len() && a.iter().zip(&r).any(|(x, y)| (x.1 - y.1).abs() > 1e-6);
                if smoothed {
                    let c = color(i);
                    let light = |v: u8| ((v as u16 + 2 * 255) / 3) as u8;
                    let tint = plotters::style::RGBColor(light(c.0), light(c.1), light(c.2));
                    let mut l = Line::new(format!("{} raw", names.join(", ")), r, tint);
                    l.width = 1;
                    lines.push(l);
                }
                let label = if smoothed {
                    format!("{} smoothed", names.join(", "))
                } else {
                    names.join(", ")
                };
                lines.push(Line::new(label, a, color(i)));
            }
            LinePanel {
                title: format!("{what} per frame on {seq}"),
                y_desc: what.to_string(),
                lines,
                hlines: vec![(0.0, GREY)],
                ..Default::default()
            }
        })
        .collect();
    line_panels(
        path,
        "Motion signals per source: raw (light) and as applied after smoothing",
        &panels,
    )?;
    Ok(true)
}
