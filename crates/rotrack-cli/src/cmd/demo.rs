//! `rotrack demo`: the main job, with no arguments and no downloads. It generates the embedded
//! `shaky` scenario (a shaking robot camera among walking people and occluders), runs every tracker
//! variant of `configs/ablation` (the same files `rotrack ablate --configs configs/ablation` runs,
//! embedded in the binary with the configs their `base` chains name) whose components are built into
//! this binary on the same simulated detections, scores each against the ground truth and prints a
//! comparison table. Four frames of each variant are drawn (`rotrack_viz`: boxes, ids, scores, 3D
//! points, tails) into `<out>/annotated/`, with an animation of the first variant that has 3D points.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use rotrack::core::registry::kinds;
use rotrack::core::{TrackMask, TrackOutput};
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_eval::{evaluate_sequence, point_metrics, BenchmarkChoice, PointRecord, SequenceInput};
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
}

/// `configs/<path>` of each listed path as `(path, text)`, read at build time.
macro_rules! embed_configs {
    ($($path:literal),* $(,)?) => {
        &[$(($path, include_str!(concat!("../../../../configs/", $path)))),*]
    };
}

/// The config files the demo runs, relative to `configs/`, embedded at build time so the demo needs
/// no files on disk: the variants (the `ablation/` files, [`variants`]) and every file their `base`
/// chains name.
const CONFIGS: &[(&str, &str)] = embed_configs![
    "ablation/bytetrack.toml",
    "ablation/botsort.toml",
    "ablation/botsort-ecc.toml",
    "ablation/botsort-orb.toml",
    "ablation/botsort-sof.toml",
    "ablation/rotrack-imu.toml",
    "ablation/rotrack-imu-centre.toml",
    "ablation/rotrack-imu-rotation.toml",
    "ablation/rotrack-no-rmc.toml",
    "ablation/rotrack-gyroflow.toml",
    "ablation/rotrack-gyroflow-online.toml",
    "ablation/botsort-true-warps.toml",
    "bytetrack.toml",
    "botsort.toml",
    "botsort-ecc.toml",
    "botsort-orb.toml",
    "botsort-sof.toml",
    "botsort-replay.toml",
    "rotrack.toml",
    "rotrack-rotation.toml",
    "rotrack-gyroflow.toml",
];

/// The variants of the comparison, in table order: the embedded files of `configs/ablation/`, so
/// the demo runs exactly what `rotrack ablate --configs configs/ablation` runs.
fn variants() -> impl Iterator<Item = &'static str> {
    CONFIGS
        .iter()
        .map(|(path, _)| *path)
        .filter(|path| path.starts_with("ablation/"))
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
    outln!(
        "simulating `{}` ({} frames, seed {}) into {}",
        args.scenario,
        args.frames,
        args.seed,
        seq_dir.display()
    )?;
    let summary = generate(
        &scenario,
        args.seed,
        &seq_dir,
        &Options {
            frames: Some(args.frames),
            progress: true,
        },
    )?;
    outln!(
        "  {} frames in {:.1} s, {} gt boxes (mean visibility {:.2}), {} detections",
        summary.frames,
        summary.seconds,
        summary.gt_boxes,
        summary.mean_visibility,
        summary.detections
    )?;

    let results_dir = out.join("results");
    std::fs::create_dir_all(&results_dir).with_context(|| results_dir.display().to_string())?;
    let gt_points = read_gt_points(&seq_dir)?;
    let mut rows = Vec::new();
    let mut drawn: Vec<(String, Vec<TrackOutput>, Vec<TrackMask>)> = Vec::new();
    let mut legend = Vec::new();
    for path in variants() {
        let cfg = match PipelineConfig::from_embedded(CONFIGS, path) {
            Ok(c) => c,
            Err(e) => {
                rows.push(Row {
                    name: path.into(),
                    cells: None,
                    note: format!("failed: {e}"),
                });
                continue;
            }
        };
        legend.push((cfg.name.clone(), path, cfg.description.clone()));
        if let Some((role, kind)) = missing_kind(&cfg) {
            rows.push(Row {
                name: cfg.name.clone(),
                cells: None,
                note: format!("not built (no `{kind}` {role} kind)"),
            });
            continue;
        }
        let result = (|| -> anyhow::Result<(Row, Vec<TrackOutput>, Vec<TrackMask>)> {
            let run = run_sequence(&cfg, &seq_dir, &RunOptions::default())?;
            let slug: String = cfg
                .name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
                .collect();
            let file = results_dir.join(format!("{slug}.txt"));
            rotrack::io::write_results(&file, &run.tracks)?;
            let input = SequenceInput::read(&seq_dir, &file)?;
            let eval = evaluate_sequence(&input, BenchmarkChoice::Auto)?;
            let s = eval.scores;
            let ms = run.timings.ms_per_frame(run.timings.motion);
            let point = point_error(&run.tracks, &gt_points);
            let note = if run.motion_failures > 0 {
                format!("{} identity fallbacks", run.motion_failures)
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
            Ok((
                Row {
                    name: cfg.name.clone(),
                    cells: Some(cells),
                    note,
                },
                run.tracks,
                run.masks,
            ))
        })();
        match result {
            Ok((row, tracks, masks)) => {
                drawn.push((cfg.name.clone(), tracks, masks));
                rows.push(row);
            }
            Err(e) => rows.push(Row {
                name: cfg.name.clone(),
                cells: None,
                note: format!("failed: {e:#}"),
            }),
        }
    }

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
    outln!()?;
    outln!("sequence:  {}", seq_dir.display())?;
    outln!("results:   {}", results_dir.display())?;
    outln!("annotated: {} ({written} frames)", annotated.display())?;
    if let Some(g) = gif {
        outln!("animation: {}", g.display())?;
    }
    Ok(())
}

/// Per frame: each gt box with its camera-frame target point and whether that point is hidden
/// (another surface at its pixel in `gt/instances`).
type GtPoints = BTreeMap<u32, Vec<(rotrack::core::BBox, [f64; 3], bool)>>;

/// `frame -> (gt box, camera-frame point, hidden)` from `gt/gt.txt`, `gt/points.csv` and the
/// instance maps `gt/instances/<frame>.png` (a point counts as visible when a map is missing; an
/// unreadable map is an error naming the file).
fn read_gt_points(seq_dir: &Path) -> anyhow::Result<GtPoints> {
    let points = rotrack::io::rgbd::read_points(&seq_dir.join("gt/points.csv"))?;
    let rows = rotrack::io::mot::read_rows(&seq_dir.join("gt/gt.txt"))?;
    let mut instances: BTreeMap<u32, Option<rotrack::core::DepthImage>> = BTreeMap::new();
    let mut out: BTreeMap<u32, Vec<_>> = BTreeMap::new();
    for (p, r) in points.iter().zip(&rows) {
        let map = match instances.entry(p.frame) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => {
                // A missing map counts as visible; one that cannot be read is an error.
                let path = seq_dir.join(format!("gt/instances/{:06}.png", p.frame));
                let map = if path.is_file() {
                    Some(rotrack::io::images::load_depth(&path, 1.0)?)
                } else {
                    None
                };
                e.insert(map)
            }
        };
        let hidden = map.as_ref().is_some_and(|m| {
            let u = p.uv.0.round().clamp(0.0, (m.width - 1) as f64) as usize;
            let v = p.uv.1.round().clamp(0.0, (m.height - 1) as f64) as usize;
            m.data[v * m.width as usize + u] as u64 != p.id
        });
        out.entry(p.frame)
            .or_default()
            .push((r.bbox, p.xyz, hidden));
    }
    Ok(out)
}

/// Median 3D point error of tracks that carry a point, each paired with the gt box it overlaps most
/// (IoU >= 0.5): over all records, and over those whose true point is hidden (with their count);
/// `None` when no track has a point.
fn point_error(tracks: &[TrackOutput], gt: &GtPoints) -> Option<(f64, Option<(f64, usize)>)> {
    let mut records = Vec::new();
    for t in tracks {
        let Some(p) = t.point else { continue };
        let Some(rows) = gt.get(&t.frame) else {
            continue;
        };
        let best = rows
            .iter()
            .map(|(b, xyz, hidden)| {
                (
                    b.iou(&t.bbox, rotrack::core::IouConvention::Continuous),
                    xyz,
                    *hidden,
                )
            })
            .filter(|(iou, _, _)| *iou >= 0.5)
            .max_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, xyz, hidden)) = best {
            records.push(PointRecord {
                frame: t.frame,
                id: t.id,
                estimate: p.xyz,
                truth: *xyz,
                occluded: hidden,
            });
        }
    }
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
    use std::collections::BTreeSet;
    use std::path::{Path, PathBuf};

    use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
    use rotrack_sim::{embedded, generate, Options, Scenario};

    use super::{variants, CONFIGS};

    fn configs_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
    }

    /// The embedded path a `base` in the embedded file `from` refers to.
    fn base_of(from: &str, base: &str) -> String {
        let mut parts: Vec<&str> = from.split('/').collect();
        parts.pop();
        for p in base.split('/') {
            match p {
                "." => {}
                ".." => {
                    parts.pop();
                }
                p => parts.push(p),
            }
        }
        parts.join("/")
    }

    fn text(path: &str) -> &'static str {
        CONFIGS
            .iter()
            .find(|(p, _)| *p == path)
            .unwrap_or_else(|| panic!("`{path}` is not embedded"))
            .1
    }

    #[test]
    fn the_variants_are_every_ablation_config() {
        let on_disk: BTreeSet<String> = std::fs::read_dir(configs_dir().join("ablation"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".toml"))
            .map(|n| format!("ablation/{n}"))
            .collect();
        let shown: BTreeSet<String> = variants().map(|p| p.to_string()).collect();
        assert_eq!(shown.len(), variants().count(), "a variant is listed twice");
        assert_eq!(
            shown, on_disk,
            "the demo shows every file of configs/ablation"
        );
    }

    #[test]
    fn the_embedded_list_is_the_variants_and_their_base_chains() {
        let mut needed = BTreeSet::new();
        for v in variants() {
            let mut path = v.to_string();
            while needed.insert(path.clone()) {
                let table: toml::Table = text(&path).parse().unwrap();
                match table.get("base").and_then(|b| b.as_str()) {
                    Some(b) => path = base_of(&path, b),
                    None => break,
                }
            }
        }
        let embedded: BTreeSet<String> = CONFIGS.iter().map(|(p, _)| p.to_string()).collect();
        assert_eq!(embedded.len(), CONFIGS.len(), "a file is embedded twice");
        assert_eq!(
            embedded, needed,
            "embed exactly the variants and their bases"
        );
        for (path, text) in CONFIGS {
            let disk = std::fs::read_to_string(configs_dir().join(path)).unwrap();
            assert_eq!(*text, disk, "configs/{path}");
        }
    }

    #[test]
    fn embedded_variants_resolve_as_their_files_do() {
        for v in variants() {
            let e = PipelineConfig::from_embedded(CONFIGS, v).unwrap();
            let f = PipelineConfig::from_file(&configs_dir().join(v)).unwrap();
            assert_eq!(e.name, f.name, "{v}");
            assert_eq!(e.description, f.description, "{v}");
            assert_eq!(e.detector, f.detector, "{v}");
            assert_eq!(e.motion, f.motion, "{v}");
            assert_eq!(e.associator, f.associator, "{v}");
            assert_eq!(
                format!("{:?}", e.tracker),
                format!("{:?}", f.tracker),
                "{v}"
            );
            assert_eq!(e.locate, f.locate, "{v}");
            assert_eq!(e.occlusion, f.occlusion, "{v}");
            assert_eq!(e.segmenter, f.segmenter, "{v}");
        }
    }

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
