//! `rotrack demo`: the main job, with no arguments and no downloads. It generates the embedded
//! `shaky` scenario (a shaking robot camera among walking people and occluders), runs every tracker
//! variant of `configs/ablation` (the same files `rotrack ablate --configs configs/ablation` runs,
//! embedded in the binary with the configs their `base` chains name) whose components are built into
//! this binary on the same simulated detections with the ablation runner
//! ([`rotrack_ablation::run_ablation_with`]), scores each against the ground truth (3D points paired
//! by [`rotrack_eval::pair_points`]) and prints a comparison table. Four frames of each variant are drawn (`rotrack_viz`: boxes, ids, scores, 3D
//! points, tails) into `<out>/annotated/`, with an animation of the first variant that has 3D points.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use rotrack::core::registry::kinds;
use rotrack::core::{TrackMask, TrackOutput};
use rotrack::pipeline::embedded::{ablation_variants, CONFIGS};
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_ablation::{run_ablation_with, AblationPlan, JobResult, JobStatus};
use rotrack_eval::{pair_points, point_metrics, read_gt_targets, GtTargets};
use rotrack_sim::{embedded, generate, Options, Scenario};
use rotrack_viz::{draw_sequence, DrawOptions, PngFrames};

/// Arguments of `rotrack demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder (default: `rotrack-demo` in the system temp folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of frames to simulate.
    #[arg(long, default_value_t = 300)]
    pub frames: u32,
    /// Simulator seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Built-in scenario (`walk`, `shaky`, `occlusion`, `crowd`).
    #[arg(long, default_value = "shaky")]
    pub scenario: String,
    /// Print only the comparison table (no progress, no paths).
    #[arg(long)]
    pub quiet: bool,
}

/// The variants of the comparison, in table order: the embedded files of `configs/ablation/`
/// ([`rotrack::pipeline::embedded`]), so the demo runs exactly what
/// `rotrack ablate --configs configs/ablation` runs.
fn variants() -> impl Iterator<Item = &'static str> {
    ablation_variants()
}

/// The first component kind of `cfg` that no plugin in this binary registered, as `(role, kind)`.
fn missing_kind(cfg: &PipelineConfig) -> Option<(&'static str, String)> {
    let tables = [
        ("detector", Some(&cfg.detector)),
        ("motion", cfg.motion.as_ref()),
        ("associator", Some(&cfg.associator)),
        ("occlusion", cfg.occlusion.as_ref()),
        ("segmenter", cfg.segmenter.as_ref()),
    ];
    tables.into_iter().find_map(|(role, t)| {
        let kind = t?.get("kind")?.as_str()?;
        (!kinds(role).contains(&kind)).then(|| (role, kind.to_string()))
    })
}

/// A variant's tracks and masks, kept from its run for the point pairing and the drawing.
type Kept = (Vec<TrackOutput>, Vec<TrackMask>);

struct Row {
    name: String,
    cells: Option<[String; 7]>,
    note: String,
}

/// Runs the demo.
pub fn run(args: Args) -> anyhow::Result<()> {
    let text = embedded::get(&args.scenario).with_context(|| {
        let names: Vec<&str> = embedded::ALL.iter().map(|(n, _)| *n).collect();
        format!(
            "unknown scenario `{}`; built in: {}",
            args.scenario,
            names.join(", ")
        )
    })?;
    let scenario = Scenario::parse(text, Path::new(&format!("<built-in {}>", args.scenario)))?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join("rotrack-demo"));
    let seq_dir = out.join(&scenario.name);
    let quiet = args.quiet;
    if !quiet {
        outln!(
            "simulating `{}` ({} frames, seed {}) into {}",
            args.scenario,
            args.frames,
            args.seed,
            seq_dir.display()
        )?;
    }
    let summary = generate(
        &scenario,
        args.seed,
        &seq_dir,
        &Options {
            frames: Some(args.frames),
            progress: !quiet,
        },
    )?;
    if !quiet {
        outln!(
            "  {} frames in {:.1} s, {} gt boxes (mean visibility {:.2}), {} detections",
            summary.frames,
            summary.seconds,
            summary.gt_boxes,
            summary.mean_visibility,
            summary.detections
        )?;
    }

    let results_dir = out.join("results");
    std::fs::create_dir_all(&results_dir).with_context(|| results_dir.display().to_string())?;
    let gt_points = read_gt_targets(&seq_dir)?;
    // Each variant parses, and names only kinds built into this binary, or has its row now; the
    // others go to the ablation runner together, in table order.
    let mut rows: Vec<Option<Row>> = Vec::new();
    let mut legend = Vec::new();
    let mut runnable = Vec::new();
    for path in variants() {
        let cfg = match PipelineConfig::from_embedded(CONFIGS, path) {
            Ok(c) => c,
            Err(e) => {
                rows.push(Some(Row {
                    name: path.into(),
                    cells: None,
                    note: format!("failed: {e}"),
                }));
                continue;
            }
        };
        legend.push((cfg.name.clone(), path, cfg.description.clone()));
        if let Some((role, kind)) = missing_kind(&cfg) {
            rows.push(Some(Row {
                name: cfg.name.clone(),
                cells: None,
                note: format!("not built (no `{kind}` {role} kind)"),
            }));
            continue;
        }
        if let Err(e) = cfg.check() {
            rows.push(Some(Row {
                name: cfg.name.clone(),
                cells: None,
                note: format!("failed: {e}"),
            }));
            continue;
        }
        rows.push(None);
        runnable.push((
            rows.len() - 1,
            cfg.name.clone(),
            PathBuf::from(path),
            cfg.source,
        ));
    }
    let plan = AblationPlan {
        configs: runnable.iter().map(|(_, _, p, _)| p.clone()).collect(),
        sequences: vec![seq_dir.clone()],
        out: out.clone(),
        embedded: Some(CONFIGS),
        ..Default::default()
    };
    // The runner keeps no tracks; the drawing and the 3D point pairing need them (by config source,
    // which is unique per embedded file).
    let kept: Mutex<BTreeMap<String, Kept>> = Mutex::default();
    let runner = |cfg: &PipelineConfig, dir: &Path, opts: &RunOptions| {
        let run = run_sequence(cfg, dir, opts)?;
        if let Ok(mut k) = kept.lock() {
            k.insert(cfg.source.clone(), (run.tracks.clone(), run.masks.clone()));
        }
        Ok(run)
    };
    let result = run_ablation_with(&plan, &runner)?;
    let mut kept = kept
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a variant's run panicked"))?;
    let mut drawn: Vec<(String, Vec<TrackOutput>, Vec<TrackMask>)> = Vec::new();
    for ((slot, name, _, source), job) in runnable.iter().zip(&result.jobs) {
        let (tracks, masks) = kept.remove(source).unwrap_or_default();
        let row = match variant_row(name, job, &tracks, &gt_points) {
            Ok(row) => {
                drawn.push((name.clone(), tracks, masks));
                row
            }
            Err(e) => Row {
                name: name.clone(),
                cells: None,
                note: format!("failed: {e}"),
            },
        };
        rows[*slot] = Some(row);
    }
    let rows: Vec<Row> = rows.into_iter().flatten().collect();

    outln!()?;
    outln!("The configs/ablation variants on the same simulated detections:")?;
    outln!(
        "{:<26} {:>6} {:>6} {:>6} {:>5} {:>10} {:>9} {:>15}  note",
        "variant",
        "HOTA",
        "IDF1",
        "MOTA",
        "IDSW",
        "motion ms",
        "3D err m",
        "hidden err m (n)"
    )?;
    for r in &rows {
        match &r.cells {
            Some(c) => outln!(
                "{:<26} {:>6} {:>6} {:>6} {:>5} {:>10} {:>9} {:>15}  {}",
                r.name,
                c[0],
                c[1],
                c[2],
                c[3],
                c[4],
                c[5],
                c[6],
                r.note
            )?,
            None => outln!(
                "{:<26} {:>6} {:>6} {:>6} {:>5} {:>10} {:>9} {:>15}  {}",
                r.name,
                "-",
                "-",
                "-",
                "-",
                "-",
                "-",
                "-",
                r.note
            )?,
        }
    }
    outln!()?;
    for (name, path, description) in &legend {
        outln!("{name:<26} configs/{path}: {description}")?;
    }
    let annotated = out.join("annotated");
    let (written, gif) = annotate(&seq_dir, &annotated, summary.frames, &drawn)?;
    if quiet {
        return Ok(());
    }
    outln!()?;
    outln!("sequence:  {}", seq_dir.display())?;
    outln!("results:   {}", results_dir.display())?;
    outln!("annotated: {} ({written} frames)", annotated.display())?;
    if let Some(g) = gif {
        outln!("animation: {}", g.display())?;
    }
    Ok(())
}

/// The table row of a variant from its ablation job and its tracks, or why it has none.
fn variant_row(
    name: &str,
    job: &JobResult,
    tracks: &[TrackOutput],
    gt: &GtTargets,
) -> Result<Row, String> {
    if let JobStatus::Failed(e) = &job.status {
        return Err(e.clone());
    }
    let s = job
        .eval
        .as_ref()
        .ok_or_else(|| format!("no ground truth for {}", job.sequence))?
        .scores;
    let ms = job.timings.ms_per_frame(job.timings.motion);
    let point = point_error(tracks, gt);
    let note = if job.motion_failures > 0 {
        format!("{} identity fallbacks", job.motion_failures)
    } else {
        String::new()
    };
    let cells = [
        format!("{:.1}", s.hota),
        format!("{:.1}", s.idf1),
        format!("{:.1}", s.mota),
        format!("{}", s.idsw),
        format!("{ms:.2}"),
        point.map_or("n/a".into(), |(m, _)| format!("{m:.3}")),
        point
            .and_then(|(_, o)| o)
            .map_or("n/a".into(), |(m, n)| format!("{m:.3} ({n})")),
    ];
    Ok(Row {
        name: name.to_string(),
        cells: Some(cells),
        note,
    })
}

/// Median 3D point error of tracks that carry a point, each paired with the gt box it overlaps most
/// ([`pair_points`]): over all records, and over those whose true point is hidden (with their
/// count); `None` when no track has a point.
fn point_error(tracks: &[TrackOutput], gt: &GtTargets) -> Option<(f64, Option<(f64, usize)>)> {
    let records = pair_points(tracks, gt);
    if records.is_empty() {
        return None;
    }
    let m = point_metrics(&records).ok()?;
    let occluded = (m.occluded.count > 0).then_some((m.occluded.median_m, m.occluded.count));
    Some((m.all.median_m, occluded))
}

/// Draws each variant's tracks on four frames spread over the sequence (`<variant>_<frame>.png`),
/// and the whole run of the first variant with 3D points as an animation (`<variant>.gif`).
/// Returns the PNG files and the animation written.
fn annotate(
    seq_dir: &Path,
    out: &Path,
    frames: u32,
    runs: &[(String, Vec<TrackOutput>, Vec<TrackMask>)],
) -> anyhow::Result<(usize, Option<PathBuf>)> {
    let picks: Vec<u32> = (1..=4).map(|i| (frames * i / 5).max(1)).collect();
    let animated = runs
        .iter()
        .position(|(_, tracks, _)| tracks.iter().any(|t| t.point.is_some()));
    let mut n = 0;
    let mut gif = None;
    for (i, (name, tracks, masks)) in runs.iter().enumerate() {
        let slug: String = name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let opts = DrawOptions {
            png: PngFrames::Only(picks.clone()),
            png_prefix: format!("{slug}_"),
            gif: (animated == Some(i)).then(|| out.join(format!("{slug}.gif"))),
            ..DrawOptions::default()
        };
        let s = draw_sequence(seq_dir, tracks, masks, out, &opts)
            .with_context(|| format!("drawing {name}"))?;
        n += s.png;
        if s.gif_frames > 0 {
            gif = opts.gif;
        }
    }
    Ok((n, gif))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use rotrack::pipeline::embedded::CONFIGS;
    use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
    use rotrack_sim::{embedded, generate, Options, Scenario};

    use super::variants;

    #[test]
    fn every_variant_builds_and_runs_on_a_short_simulated_sequence() {
        rotrack::link();
        let dir = std::env::temp_dir().join(format!("rotrack-demo-test-{}", std::process::id()));
        let seq = dir.join("sim-shaky");
        let s = Scenario::parse(embedded::SHAKY, Path::new("shaky")).unwrap();
        let options = Options {
            frames: Some(4),
            progress: false,
        };
        generate(&s, 1, &seq, &options).unwrap();
        for v in variants() {
            let cfg = PipelineConfig::from_embedded(CONFIGS, v).unwrap();
            assert_eq!(super::missing_kind(&cfg), None, "{v}");
            let run = run_sequence(&cfg, &seq, &RunOptions::default())
                .unwrap_or_else(|e| panic!("{v}: {e}"));
            assert_eq!(run.frames, 4, "{v}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
