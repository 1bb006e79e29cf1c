//! The report folder: Markdown, CSVs and plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rotrack_eval::Scores;

use crate::plots::{line_panels, metric_bars, motion_sample};
use crate::runner::{AblationResult, JobResult, JobStatus};
use crate::{machine_name, AblationError, Result};

/// Writes a report file atomically: on error nothing is left under `path`.
fn write(path: &Path, text: &str) -> Result<()> {
    rotrack_io::write_atomic_bytes(path, text.as_bytes()).map_err(AblationError::Core)
}

const METRIC_HEADER: &str = "config,sequence,status,HOTA,DetA,AssA,DetRe,DetPr,AssRe,AssPr,LocA,MOTA,MOTP,MODA,IDF1,IDR,IDP,IDSW,Frag,FP,FN,MT,PT,ML,Recall,Precision";

fn metric_row(config: &str, sequence: &str, status: &str, s: Option<&Scores>) -> String {
    match s {
        Some(s) => format!(
            "{config},{sequence},{status},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{},{},{:.3},{:.3}",
            s.hota, s.det_a, s.ass_a, s.det_re, s.det_pr, s.ass_re, s.ass_pr, s.loc_a, s.mota, s.motp, s.moda,
            s.idf1, s.idr, s.idp, s.idsw, s.frag, s.fp, s.fn_, s.mt, s.pt, s.ml, s.recall, s.precision
        ),
        None => format!("{config},{sequence},{status}{}", ",".repeat(METRIC_HEADER.split(',').count() - 3)),
    }
}

fn status_word(j: &JobResult) -> &'static str {
    match j.status {
        JobStatus::Done => "ok",
        JobStatus::Reused => "reused",
        JobStatus::Failed(_) => "failed",
    }
}

/// The figures of one config's timing row.
#[derive(Debug, Clone, Copy, Default)]
pub struct TimingRow {
    /// Frames timed.
    pub frames: u64,
    /// Detector ms per frame.
    pub detect_ms: f64,
    /// Motion compensation ms per frame.
    pub motion_ms: f64,
    /// Tracker ms per frame.
    pub track_ms: f64,
    /// 3D target points (depth, occlusion checks, segmentation) ms per frame.
    pub locate_ms: f64,
}

impl TimingRow {
    /// Frames per second of the whole pipeline (I/O excluded).
    pub fn fps(&self) -> f64 {
        let t = self.detect_ms + self.motion_ms + self.track_ms + self.locate_ms;
        if t > 0.0 {
            1e3 / t
        } else {
            f64::INFINITY
        }
    }
}

/// Timing of a config over all its jobs that ran now or were reused (timings from the manifest).
pub fn timing_of(result: &AblationResult, config: &str) -> TimingRow {
    let mut r = TimingRow::default();
    let (mut d, mut m, mut t, mut l) = (0.0, 0.0, 0.0, 0.0);
    for j in result.jobs_of(config).filter(|j| j.has_run_data()) {
        r.frames += j.timings.frames;
        d += j.timings.detect.as_secs_f64();
        m += j.timings.motion.as_secs_f64();
        t += j.timings.track.as_secs_f64();
        l += j.timings.locate.as_secs_f64();
    }
    if r.frames > 0 {
        let n = r.frames as f64;
        r.detect_ms = d * 1e3 / n;
        r.motion_ms = m * 1e3 / n;
        r.track_ms = t * 1e3 / n;
        r.locate_ms = l * 1e3 / n;
    }
    r
}

/// Writes `report.md`, `metrics.csv`, `timing.csv`, `frames.csv` and the plots into `out`.
/// Returns the path of `report.md`.
pub fn write_report(result: &AblationResult, out: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(out).map_err(|e| rotrack_core::Error::io(out, e))?;

    // metrics.csv: deterministic (no timings).
    let mut csv = String::from(METRIC_HEADER);
    csv.push('\n');
    for (ci, c) in result.configs.iter().enumerate() {
        for j in result.jobs_of(&c.name) {
            csv.push_str(&metric_row(
                &c.name,
                &j.sequence,
                status_word(j),
                j.eval.as_ref().map(|e| &e.scores),
            ));
            csv.push('\n');
        }
        let comb = result.combined[ci].as_ref();
        let status = if comb.is_some() { "ok" } else { "no-gt" };
        csv.push_str(&metric_row(
            &c.name,
            rotrack_eval::COMBINED,
            status,
            comb.map(|e| &e.scores),
        ));
        csv.push('\n');
    }
    write(&out.join("metrics.csv"), &csv)?;

    // timing.csv and frames.csv.
    let mut timing = String::from(
        "config,sequence,frames,detect_ms,motion_ms,track_ms,locate_ms,fps,motion_failures\n",
    );
    let mut frames = String::from("config,sequence,frame,detect_ms,motion_ms,track_ms,detections,prediction_error_px,roll_deg,center_du_px,center_dv_px\n");
    for j in &result.jobs {
        if !j.has_run_data() {
            continue;
        }
        let t = &j.timings;
        let row = TimingRow {
            frames: t.frames,
            detect_ms: t.ms_per_frame(t.detect),
            motion_ms: t.ms_per_frame(t.motion),
            track_ms: t.ms_per_frame(t.track),
            locate_ms: t.ms_per_frame(t.locate),
        };
        let _ = writeln!(
            timing,
            "{},{},{},{:.4},{:.4},{:.4},{:.4},{:.1},{}",
            j.config,
            j.sequence,
            t.frames,
            row.detect_ms,
            row.motion_ms,
            row.track_ms,
            row.locate_ms,
            row.fps(),
            j.motion_failures
        );
        let (cx, cy) = image_centre(&j.sequence_dir);
        for (fs, w) in j.frame_stats.iter().zip(&j.warps) {
            let m = motion_sample(w, cx, cy);
            let pe = fs
                .prediction_error_px
                .map(|v| format!("{v:.3}"))
                .unwrap_or_default();
            let _ = writeln!(
                frames,
                "{},{},{},{:.4},{:.4},{:.4},{},{},{:.5},{:.4},{:.4}",
                j.config,
                j.sequence,
                fs.frame,
                fs.detect_ms,
                fs.motion_ms,
                fs.track_ms,
                fs.detections,
                pe,
                m.roll_deg,
                m.du,
                m.dv
            );
        }
    }
    write(&out.join("timing.csv"), &timing)?;
    write(&out.join("frames.csv"), &frames)?;

    // Plots.
    let ok_configs: Vec<usize> = (0..result.configs.len())
        .filter(|&i| result.combined[i].is_some())
        .collect();
    let mut plots: Vec<(&str, &str)> = Vec::new();
    if !ok_configs.is_empty() {
        let names: Vec<String> = ok_configs
            .iter()
            .map(|&i| result.configs[i].name.clone())
            .collect();
        let s = |f: fn(&Scores) -> f64| -> Vec<f64> {
            ok_configs
                .iter()
                .map(|&i| f(&result.combined[i].as_ref().expect("evaluated").scores))
                .collect()
        };
        metric_bars(
            &out.join("metrics.png"),
            &names,
            &s(|x| x.hota),
            &s(|x| x.idf1),
            &s(|x| x.idsw as f64),
        )?;
        plots.push((
            "metrics.png",
            "HOTA, IDF1 and ID switches per variant (COMBINED)",
        ));
    }
    if let Some(seq) = result.sequences.first() {
        if motion_plot(result, seq, &out.join("motion_alignment.png"))? {
            plots.push(("motion_alignment.png", "Per-frame image motion from each motion source (roll and shift of the image centre)"));
        }
        if points_plot(result, seq, &out.join("points_xyz.png"))? {
            plots.push((
                "points_xyz.png",
                "3D target point of one track (x, y, z) per variant that locates targets, with the ground truth",
            ));
        }
        if prediction_plot(result, seq, &out.join("prediction_error.png"))? {
            plots.push((
                "prediction_error.png",
                "Kalman prediction error of track centres per variant",
            ));
        }
    }

    // report.md
    let mut md = String::new();
    let _ = writeln!(md, "# Ablation report\n");
    let _ = writeln!(
        md,
        "Machine: {}. Sequences: {}.\n",
        machine_name(),
        result.sequences.join(", ")
    );
    let _ = writeln!(
        md,
        "## Tracking (COMBINED over sequences with ground truth)\n"
    );
    let _ = writeln!(
        md,
        "| variant | HOTA | IDF1 | MOTA | IDSW | DetA | AssA |\n|---|---|---|---|---|---|---|"
    );
    for (i, c) in result.configs.iter().enumerate() {
        match (&c.config, result.combined[i].as_ref()) {
            (Err(e), _) => {
                let _ = writeln!(
                    md,
                    "| {} | failed: {} | | | | | |",
                    c.name,
                    e.replace('|', "\\|").replace('\n', " ")
                );
            }
            (Ok(_), Some(e)) => {
                let s = &e.scores;
                let _ = writeln!(
                    md,
                    "| {} | {:.2} | {:.2} | {:.2} | {} | {:.2} | {:.2} |",
                    c.name, s.hota, s.idf1, s.mota, s.idsw, s.det_a, s.ass_a
                );
            }
            (Ok(_), None) => {
                let _ = writeln!(md, "| {} | n/a | | | | | |", c.name);
            }
        }
    }
    let failed: Vec<&JobResult> = result
        .jobs
        .iter()
        .filter(|j| matches!(j.status, JobStatus::Failed(_)))
        .collect();
    if !failed.is_empty() {
        let _ = writeln!(md, "\n### Failed jobs\n");
        for j in failed {
            if let JobStatus::Failed(e) = &j.status {
                let _ = writeln!(
                    md,
                    "- `{}` on `{}`: {}",
                    j.config,
                    j.sequence,
                    e.replace('\n', " ")
                );
            }
        }
    }
    let _ = writeln!(md, "\n## Per sequence HOTA\n");
    let _ = write!(md, "| variant |");
    for s in &result.sequences {
        let _ = write!(md, " {s} |");
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(result.sequences.len()));
    for c in &result.configs {
        let _ = write!(md, "| {} |", c.name);
        for s in &result.sequences {
            let cell = result
                .jobs_of(&c.name)
                .find(|j| &j.sequence == s)
                .map(|j| match (&j.status, &j.eval) {
                    (JobStatus::Failed(_), _) => "failed".to_string(),
                    (_, Some(e)) => format!("{:.2}", e.scores.hota),
                    (_, None) => "no gt".to_string(),
                })
                .unwrap_or_default();
            let _ = write!(md, " {cell} |");
        }
        md.push('\n');
    }
    let _ = writeln!(
        md,
        "\n## Speed (ms per frame, I/O excluded; the paper's Table III)\n"
    );
    let _ = writeln!(md, "Measured on {}.\n", machine_name());
    let _ = writeln!(md, "| variant | frames | detector | motion compensation | tracker | 3D points | FPS |\n|---|---|---|---|---|---|---|");
    for c in &result.configs {
        let t = timing_of(result, &c.name);
        if t.frames == 0 {
            let _ = writeln!(md, "| {} | 0 | | | | | |", c.name);
        } else {
            let _ = writeln!(
                md,
                "| {} | {} | {:.3} | {:.3} | {:.4} | {:.3} | {:.1} |",
                c.name,
                t.frames,
                t.detect_ms,
                t.motion_ms,
                t.track_ms,
                t.locate_ms,
                t.fps()
            );
        }
    }
    let _ = writeln!(md, "\n## Plots\n");
    for (file, caption) in &plots {
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({file})\n");
    }
    let _ = writeln!(md, "Files: `metrics.csv` (every metric, deterministic), `timing.csv`, `frames.csv` (per frame), `results/<variant>/<sequence>.txt`.");
    let md_path = out.join("report.md");
    write(&md_path, &md)?;
    Ok(md_path)
}

fn image_centre(seq_dir: &Path) -> (f64, f64) {
    rotrack_io::SeqInfo::read(seq_dir)
        .map(|i| (i.im_width as f64 / 2.0, i.im_height as f64 / 2.0))
        .unwrap_or((320.0, 240.0))
}

fn true_warps(seq_dir: &Path) -> Option<Vec<rotrack_core::Affine2>> {
    [seq_dir.join("gt/warps.txt"), seq_dir.join("gmc_gt.txt")]
        .iter()
        .find(|p| p.is_file())
        .and_then(|p| rotrack_io::rgbd::read_warps(p).ok())
}

/// Roll and centre shift per frame for every variant that compensates motion, plus the true warps.
fn motion_plot(result: &AblationResult, seq: &str, path: &Path) -> Result<bool> {
    let mut series: Vec<(String, Vec<rotrack_core::Warp>)> = Vec::new();
    let mut dir = None;
    for j in result
        .jobs
        .iter()
        .filter(|j| j.sequence == seq && j.has_run_data())
    {
        dir = Some(j.sequence_dir.clone());
        if j.warps.iter().any(|w| !w.is_identity()) {
            series.push((j.config.clone(), j.warps.clone()));
        }
    }
    let Some(dir) = dir else { return Ok(false) };
    if let Some(t) = true_warps(&dir) {
        series.insert(
            0,
            (
                "true warp".into(),
                t.into_iter().map(rotrack_core::Warp::Affine).collect(),
            ),
        );
    }
    if series.is_empty() {
        return Ok(false);
    }
    let (cx, cy) = image_centre(&dir);
    let panel = |title: &str, unit: &str, f: fn(&crate::plots::MotionSample) -> f64| {
        (
            title.to_string(),
            unit.to_string(),
            series
                .iter()
                .map(|(n, ws)| {
                    (
                        n.clone(),
                        ws.iter()
                            .enumerate()
                            .skip(1)
                            .map(|(i, w)| ((i + 1) as f64, f(&motion_sample(w, cx, cy))))
                            .collect(),
                    )
                })
                .collect(),
        )
    };
    let panels = vec![
        panel("roll (rotation of the image)", "roll (deg)", |m| m.roll_deg),
        panel("horizontal shift of the image centre", "du (px)", |m| m.du),
        panel("vertical shift of the image centre", "dv (px)", |m| m.dv),
    ];
    line_panels(path, &format!("Image motion per frame on {seq}"), &panels)?;
    Ok(true)
}

fn prediction_plot(result: &AblationResult, seq: &str, path: &Path) -> Result<bool> {
    let series: Vec<(String, Vec<(f64, f64)>)> = result
        .jobs
        .iter()
        .filter(|j| j.sequence == seq && j.has_run_data())
        .map(|j| {
            (
                j.config.clone(),
                j.frame_stats
                    .iter()
                    .filter_map(|f| f.prediction_error_px.map(|e| (f.frame as f64, e)))
                    .collect::<Vec<_>>(),
            )
        })
        .filter(|(_, p)| !p.is_empty())
        .collect();
    if series.is_empty() {
        return Ok(false);
    }
    let panels = vec![(
        "mean distance between predicted track centre and matched detection (first association stage)".to_string(),
        "error (px)".to_string(),
        series,
    )];
    line_panels(path, &format!("Kalman prediction error on {seq}"), &panels)?;
    Ok(true)
}

/// A labelled 3D trajectory `(frame, xyz)`.
type PointSeries = (String, Vec<(f64, [f64; 3])>);

/// x, y, z over frames of the longest track of the first variant that locates targets, for every
/// such variant (same detections and motion give the same track ids), with the nearest true point.
fn points_plot(result: &AblationResult, seq: &str, path: &Path) -> Result<bool> {
    let jobs: Vec<&JobResult> = result
        .jobs
        .iter()
        .filter(|j| j.sequence == seq && j.has_run_data() && !j.points.is_empty())
        .collect();
    let Some(first) = jobs.first() else {
        return Ok(false);
    };
    let mut counts: std::collections::BTreeMap<u64, usize> = Default::default();
    for p in &first.points {
        *counts.entry(p.1).or_default() += 1;
    }
    let Some((&track, _)) = counts
        .iter()
        .max_by_key(|(id, n)| (**n, std::cmp::Reverse(**id)))
    else {
        return Ok(false);
    };
    let mut series: Vec<PointSeries> = jobs
        .iter()
        .map(|j| {
            let pts = j
                .points
                .iter()
                .filter(|p| p.1 == track)
                .map(|p| (p.0 as f64, p.2))
                .collect();
            (j.config.clone(), pts)
        })
        .collect();
    // The ground-truth person: the one whose true point is nearest to the track's on most frames.
    let gt_path = first.sequence_dir.join("gt/points.csv");
    if let Ok(gt) = rotrack_io::rgbd::read_points(&gt_path) {
        let mut votes: std::collections::BTreeMap<u64, usize> = Default::default();
        for &(f, _, xyz) in first.points.iter().filter(|p| p.1 == track) {
            let nearest = gt.iter().filter(|g| g.frame == f).min_by(|a, b| {
                dist(&a.xyz, &xyz)
                    .partial_cmp(&dist(&b.xyz, &xyz))
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
            if let Some(g) = nearest {
                *votes.entry(g.id).or_default() += 1;
            }
        }
        if let Some((&gid, _)) = votes.iter().max_by_key(|(_, n)| **n) {
            let (f0, f1) = series[0]
                .1
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let pts: Vec<(f64, [f64; 3])> = gt
                .iter()
                .filter(|g| g.id == gid && (g.frame as f64) >= f0 && (g.frame as f64) <= f1)
                .map(|g| (g.frame as f64, g.xyz))
                .collect();
            series.insert(0, (format!("ground truth (person {gid})"), pts));
        }
    }
    let axis = |k: usize, name: &str| {
        (
            format!("{name} of track {track} (camera frame)"),
            format!("{name} (m)"),
            series
                .iter()
                .map(|(n, p)| (n.clone(), p.iter().map(|q| (q.0, q.1[k])).collect()))
                .collect(),
        )
    };
    let panels = vec![axis(0, "x"), axis(1, "y"), axis(2, "z")];
    line_panels(
        path,
        &format!("3D target point over frames on {seq}"),
        &panels,
    )?;
    Ok(true)
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
