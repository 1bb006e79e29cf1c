//! The report folder: Markdown, CSVs and plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rotrack_eval::Scores;

use crate::error::{AblationError, Result};
use crate::figures::{
    motion_figure, motion_plot, points_figure, points_plot, prediction_plot, rmc_x_plot,
    signals_plot, x_per_id_plot, MotionFigure, PointsFigure, ReportOptions,
};
use crate::machine::machine_name;
use crate::plots::{metric_bars, motion_sample};
use crate::runner::{AblationResult, JobResult, JobStatus};
use crate::warp_error::warp_error;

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

/// Writes `report.md`, `metrics.csv`, `timing.csv`, `frames.csv`, `points.csv` and the plots into
/// `out`, with the default [`ReportOptions`]. Returns the path of `report.md`.
pub fn write_report(result: &AblationResult, out: &Path) -> Result<PathBuf> {
    write_report_with(result, out, &ReportOptions::default())
}

/// [`write_report`] with options.
pub fn write_report_with(
    result: &AblationResult,
    out: &Path,
    opts: &ReportOptions,
) -> Result<PathBuf> {
    std::fs::create_dir_all(out).map_err(|e| rotrack_core::Error::io(out, e))?;
    let motion: Vec<MotionFigure> = result
        .sequences
        .iter()
        .filter_map(|s| motion_figure(result, s, opts))
        .collect();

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
    let mut frames = String::from("config,sequence,frame,detect_ms,motion_ms,track_ms,detections,prediction_error_px,roll_deg,center_du_px,center_dv_px,warp_error_px\n");
    let mut points = String::from("config,sequence,frame,id,x,y,z\n");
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
        let (w, h) = crate::figures::image_size(&j.sequence_dir);
        let (cx, cy) = (w / 2.0, h / 2.0);
        let reference = motion
            .iter()
            .find(|m| m.sequence == j.sequence)
            .map(|m| &m.reference_warps);
        for (i, (fs, warp)) in j.frame_stats.iter().zip(&j.warps).enumerate() {
            let m = motion_sample(warp, cx, cy);
            // Against the reference of the sequence (frame 1 has no motion).
            let we = reference
                .and_then(|r| r.get(i))
                .filter(|_| i > 0)
                .map(|r| format!("{:.4}", warp_error(warp, r, w, h)))
                .unwrap_or_default();
            let pe = fs
                .prediction_error_px
                .map(|v| format!("{v:.3}"))
                .unwrap_or_default();
            let _ = writeln!(
                frames,
                "{},{},{},{:.4},{:.4},{:.4},{},{},{:.5},{:.4},{:.4},{}",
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
                m.dv,
                we
            );
        }
        for (f, id, xyz) in crate::points3d::with_depth(&j.points) {
            let _ = writeln!(
                points,
                "{},{},{f},{id},{:.6},{:.6},{:.6}",
                j.config, j.sequence, xyz[0], xyz[1], xyz[2]
            );
        }
    }
    write(&out.join("timing.csv"), &timing)?;
    write(&out.join("frames.csv"), &frames)?;
    write(&out.join("points.csv"), &points)?;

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
    let motion_fig = motion.first();
    let motion_png = match motion_fig {
        Some(m) => motion_plot(m, &out.join("warp_error.png"))?,
        None => false,
    };
    let points_fig = points_figure(result);
    if let Some(p) = &points_fig {
        rmc_x_plot(p, &out.join("rmc_point_x.png"))?;
        x_per_id_plot(p, &out.join("point_x_per_id.png"))?;
    }
    if let Some(seq) = result.sequences.first() {
        if points_plot(result, seq, &out.join("points_xyz.png"))? {
            plots.push((
                "points_xyz.png",
                "3D target point of one track (x, y, z) per variant that locates targets, with the ground truth",
            ));
        }
        if signals_plot(result, seq, &out.join("motion_signals.png"))? {
            plots.push((
                "motion_signals.png",
                "The paper's Fig. 5: each motion source's roll and image shift per frame, IMU-derived and image-based, raw and smoothed",
            ));
        }
        if prediction_plot(result, seq, &out.join("prediction_error.png"))? {
            plots.push((
                "prediction_error.png",
                "Kalman prediction error of track centres per variant",
            ));
        }
    }

    // Figs. 9-10: the masks with and without the background point.
    let bp_pairs = crate::background_point::background_point_pairs(result).len();
    let bp_figs = crate::background_point::background_point_figure(result);
    let mut bp_png: std::result::Result<Option<&str>, String> = Ok(None);
    if let Some(f) = bp_figs.iter().find(|f| !f.picked.is_empty()) {
        let input = result
            .configs
            .iter()
            .find(|c| c.name == f.pair.with)
            .and_then(|c| c.config.as_ref().ok())
            .map(|c| c.input.clone())
            .unwrap_or_default();
        let file = "background_point.png";
        // A sequence whose frames cannot be read again costs the figure, not the report.
        match crate::background_point::background_point_plot(f, &input, &out.join(file)) {
            Ok(true) => bp_png = Ok(Some(file)),
            Ok(false) => bp_png = Err("the picked frames have no colour image".to_string()),
            Err(e) => {
                tracing::warn!(error = %e, "drawing background_point.png failed");
                bp_png = Err(e.to_string());
            }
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
    if let Some(m) = motion_fig {
        motion_section(&mut md, m, motion_png);
    }
    if let Some(p) = &points_fig {
        points_section(&mut md, p);
    }
    point_error_section(&mut md, result);
    crate::background_point::section(&mut md, &bp_figs, bp_pairs, bp_png);
    let _ = writeln!(md, "\n## Plots\n");
    for (file, caption) in &plots {
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({file})\n");
    }
    let _ = writeln!(md, "Files: `metrics.csv` (every metric, deterministic), `timing.csv`, `frames.csv` (per frame, with the warp error against the reference), `points.csv` (every 3D target point), `results/<variant>/<sequence>.txt` (with `.masks.csv` beside it when the variant segmented).");
    let md_path = out.join("report.md");
    write(&md_path, &md)?;
    Ok(md_path)
}

/// The 3D point's error against the true points by variant, split by whether the true point was
/// hidden and by the point's source, pooled over the variant's sequences that have true points.
fn point_error_section(md: &mut String, result: &AblationResult) {
    let rows: Vec<_> = result
        .configs
        .iter()
        .filter_map(|c| {
            let records: Vec<_> = result
                .jobs
                .iter()
                .filter(|j| j.config == c.name)
                .flat_map(|j| j.point_records.iter().copied())
                .collect();
            let m = rotrack_eval::point_metrics(&records).ok()?;
            (m.all.count > 0).then_some((c.name.clone(), m))
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "\n## 3D point error by source\n\nEach track's point against the true point of the gt box it \
         overlaps most (IoU >= {}), pooled over the sequences with `gt/points.csv`; \"hidden\": \
         the true point is behind another surface. The tails (p90, share over {} m) are what a \
         robot following a person feels; \"dz within 2σ\" is the share of depth errors within \
         twice the point's stated `sigma_m` (about 95% when it is calibrated).\n",
        rotrack_eval::gt_points::PAIR_IOU,
        rotrack_eval::GROSS_ERROR_M
    );
    let _ = writeln!(
        md,
        "| variant | truth | source | n | median m | p90 m | > {} m | dz within 2σ |\n|---|---|---|---|---|---|---|---|",
        rotrack_eval::GROSS_ERROR_M
    );
    for (name, m) in &rows {
        for (truth, s) in [
            ("all", m.all),
            ("hidden", m.occluded),
            ("visible", m.visible),
        ] {
            let _ = writeln!(
                md,
                "| {name} | {truth} | all | {} | {:.3} | {:.3} | {:.1}% | {} |",
                s.count,
                s.median_m,
                s.p90_m,
                100.0 * s.frac_gross,
                coverage(s.within_2sigma)
            );
        }
        for g in m.by_source.iter().filter(|g| g.stats.count > 0) {
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {:.3} | {:.3} | {:.1}% | {} |",
                if g.occluded { "hidden" } else { "visible" },
                g.source.map_or("?", |s| s.name()),
                g.stats.count,
                g.stats.median_m,
                g.stats.p90_m,
                100.0 * g.stats.frac_gross,
                coverage(g.stats.within_2sigma)
            );
        }
    }
}

/// A share of depth errors within 2σ as a percentage, or `-` when no point stated a sigma.
fn coverage(c: Option<f64>) -> String {
    c.map_or_else(|| "-".to_string(), |c| format!("{:.0}%", 100.0 * c))
}

/// The warp error table and plot.
fn motion_section(md: &mut String, m: &MotionFigure, png: bool) {
    let _ = writeln!(
        md,
        "\n## Motion compensation error on {} (the paper's Fig. 5, as errors)\n",
        m.sequence
    );
    let _ = writeln!(
        md,
        "Per frame, the mean distance (px) over a 3×3 grid of image points between where each \
         source's warp and {} move them; \"no compensation\" is the reference motion itself. \
         Variants with the same warps are one row.\n",
        m.reference.describe()
    );
    let _ = writeln!(
        md,
        "| motion source | mean (px) | median | p95 | max | frames |\n|---|---|---|---|---|---|"
    );
    let row = |md: &mut String, name: &str, s: &crate::warp_error::ErrorStats| {
        let _ = writeln!(
            md,
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {} |",
            s.mean, s.median, s.p95, s.max, s.frames
        );
    };
    for s in &m.sources {
        row(md, &s.label(), &s.stats);
    }
    row(md, "no compensation", &m.baseline_stats);
    let exact: Vec<String> = m
        .sources
        .iter()
        .filter(|s| s.is_exact())
        .map(|s| format!("`{}`", s.label()))
        .collect();
    if !exact.is_empty() {
        let _ = writeln!(
            md,
            "\n{} equal the reference on every frame and are not drawn.",
            exact.join(", ")
        );
    }
    if png {
        let _ = writeln!(
            md,
            "\n![Warp error per motion source against the reference](warp_error.png)"
        );
    }
}

/// Fig. 7 and Fig. 8: tables and plots.
fn points_section(md: &mut String, p: &PointsFigure) {
    let _ = writeln!(
        md,
        "\n## 3D target point with and without RMC on {} (the paper's Fig. 7)\n",
        p.sequence
    );
    let _ = writeln!(
        md,
        "The target is the longest track of the variant with RMC; its counterpart without RMC is \
         the track nearest to it (within {} m) on most frames. d = x with RMC − x without, on the \
         frames both have a point (`points.csv`).\n",
        crate::points3d::MATCH_DIST_M
    );
    let _ = writeln!(
        md,
        "| with RMC | track | without RMC | track | frames | mean d (m) | MSE (m²) | max abs d (m) | mean abs x error vs truth, with / without (m) |\n|---|---|---|---|---|---|---|---|---|"
    );
    for c in &p.comparisons {
        let truth = c
            .truth_errors()
            .map(|(a, b)| format!("{a:.4} / {b:.4}"))
            .unwrap_or_else(|| "no truth".into());
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.4} | {:.6} | {:.4} | {truth} |",
            c.with,
            c.track_with,
            c.without,
            c.track_without,
            c.stats.frames,
            c.stats.mean,
            c.stats.mse,
            c.stats.max_abs
        );
    }
    let _ = writeln!(
        md,
        "\n![x of the target's 3D point with and without RMC](rmc_point_x.png)"
    );
    let _ = writeln!(
        md,
        "\n## x of the 3D point per track id on {} (the paper's Fig. 8)\n",
        p.sequence
    );
    for (name, _, spans) in &p.per_id {
        let _ = writeln!(
            md,
            "`{name}`: {} tracks (points with a depth).\n\n| id | frames | first | last | mean x (m) | min x | max x |\n|---|---|---|---|---|---|---|",
            spans.len()
        );
        for s in spans {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} |",
                s.id, s.frames, s.first, s.last, s.x_mean, s.x_min, s.x_max
            );
        }
        md.push('\n');
    }
    let _ = writeln!(md, "![x of the 3D point per track id](point_x_per_id.png)");
}
