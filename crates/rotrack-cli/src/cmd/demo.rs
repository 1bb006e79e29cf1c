//! `rotrack demo`: the main job, with no arguments and no downloads. It generates the embedded
//! `shaky` scenario (a shaking robot camera among walking people and occluders), runs every tracker
//! variant whose components are built into this binary on the same simulated detections, scores
//! each against the ground truth and prints a comparison table. A few frames are drawn with the
//! tracked boxes and ids into `<out>/annotated/`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use rotrack::core::registry::kinds;
use rotrack::core::{ColorImage, TrackOutput};
use rotrack::io::images::{load_color, save_color};
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_eval::{evaluate_sequence, point_metrics, BenchmarkChoice, PointRecord, SequenceInput};
use rotrack_sim::{embedded, generate, Options, Scenario};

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

/// The BoT-SORT (no ReID) tracker shared by every variant; only `[motion]` changes.
const BASE: &str = r#"
[detector]
kind = "motfile"
path = "{sequence_dir}/det/det.txt"

[associator]
kind = "byte"
high_thresh = 0.6
low_thresh = 0.1
match_thresh = 0.8
fuse_score = true

[tracker]
new_track_thresh = 0.7
track_buffer = 30
"#;

/// One tracker variant of the comparison.
struct Variant {
    name: &'static str,
    /// The motion kind it needs (`None`: no motion compensation).
    motion_kind: Option<&'static str>,
    /// The `[motion]` table.
    motion: &'static str,
}

const VARIANTS: &[Variant] = &[
    Variant {
        name: "none",
        motion_kind: None,
        motion: "",
    },
    Variant {
        name: "ecc (CMC)",
        motion_kind: Some("ecc"),
        motion: "[motion]\nkind = \"ecc\"\n",
    },
    Variant {
        name: "orb (CMC)",
        motion_kind: Some("orb"),
        motion: "[motion]\nkind = \"orb\"\n",
    },
    Variant {
        name: "sof (CMC)",
        motion_kind: Some("sof"),
        motion: "[motion]\nkind = \"sof\"\n",
    },
    Variant {
        name: "imu (RMC, paper)",
        motion_kind: Some("imu"),
        motion: "[motion]\nkind = \"imu\"\nmodel = \"paper\"\n[motion.smoother]\nkind = \"savgol\"\nwindow = 7\norder = 2\n",
    },
    Variant {
        name: "imu (RMC, rotation)",
        motion_kind: Some("imu"),
        motion: "[motion]\nkind = \"imu\"\nmodel = \"rotation\"\n",
    },
    Variant {
        name: "imu, 3D centre point",
        motion_kind: Some("imu"),
        motion: "[motion]\nkind = \"imu\"\nmodel = \"rotation\"\n[occlusion]\nkind = \"depth-jump\"\nnoise_scaled = true\n[locate]\nanchor = [0.5, 0.4]\n",
    },
    Variant {
        name: "imu + occlusion handling",
        motion_kind: Some("imu"),
        motion: "[motion]\nkind = \"imu\"\nmodel = \"rotation\"\n[occlusion]\nkind = \"depth-jump\"\nnoise_scaled = true\n[segmenter]\nkind = \"depth\"\n[locate]\nanchor = [0.5, 0.4]\n",
    },
    Variant {
        name: "true warps",
        motion_kind: Some("replay"),
        motion: "[motion]\nkind = \"replay\"\npath = \"{sequence_dir}/gt/warps.txt\"\n",
    },
];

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
    println!(
        "simulating `{}` ({} frames, seed {}) into {}",
        args.scenario,
        args.frames,
        args.seed,
        seq_dir.display()
    );
    let summary = generate(
        &scenario,
        args.seed,
        &seq_dir,
        &Options {
            frames: Some(args.frames),
            progress: true,
        },
    )?;
    println!(
        "  {} frames in {:.1} s, {} gt boxes (mean visibility {:.2}), {} detections",
        summary.frames,
        summary.seconds,
        summary.gt_boxes,
        summary.mean_visibility,
        summary.detections
    );

    let motion_kinds = kinds("motion");
    let results_dir = out.join("results");
    std::fs::create_dir_all(&results_dir).with_context(|| results_dir.display().to_string())?;
    let gt_points = read_gt_points(&seq_dir)?;
    let mut rows = Vec::new();
    let mut drawn: Vec<(String, Vec<TrackOutput>)> = Vec::new();
    for v in VARIANTS {
        if let Some(k) = v.motion_kind {
            if !motion_kinds.contains(&k) {
                rows.push(Row {
                    name: v.name.into(),
                    cells: None,
                    note: format!("not built (no `{k}` motion kind)"),
                });
                continue;
            }
        }
        let text = format!("name = \"{}\"\n{BASE}{}", v.name, v.motion);
        let result = (|| -> anyhow::Result<(Row, Vec<TrackOutput>)> {
            let cfg = PipelineConfig::from_str(&text, &format!("<demo {}>", v.name))?;
            let run = run_sequence(&cfg, &seq_dir, &RunOptions::default())?;
            let slug: String = v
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
                    name: v.name.into(),
                    cells: Some(cells),
                    note,
                },
                run.tracks,
            ))
        })();
        match result {
            Ok((row, tracks)) => {
                drawn.push((v.name.into(), tracks));
                rows.push(row);
            }
            Err(e) => rows.push(Row {
                name: v.name.into(),
                cells: None,
                note: format!("failed: {e:#}"),
            }),
        }
    }

    println!();
    println!("BoT-SORT (no ReID) on the same simulated detections, by motion compensation:");
    println!(
        "{:<26} {:>6} {:>6} {:>6} {:>5} {:>10} {:>9} {:>15}  note",
        "variant", "HOTA", "IDF1", "MOTA", "IDSW", "motion ms", "3D err m", "hidden err m (n)"
    );
    for r in &rows {
        match &r.cells {
            Some(c) => println!(
                "{:<26} {:>6} {:>6} {:>6} {:>5} {:>10} {:>9} {:>15}  {}",
                r.name, c[0], c[1], c[2], c[3], c[4], c[5], c[6], r.note
            ),
            None => println!(
                "{:<26} {:>6} {:>6} {:>6} {:>5} {:>10} {:>9} {:>15}  {}",
                r.name, "-", "-", "-", "-", "-", "-", "-", r.note
            ),
        }
    }
    let annotated = out.join("annotated");
    let written = annotate(&seq_dir, &annotated, summary.frames, &drawn)?;
    println!();
    println!("sequence:  {}", seq_dir.display());
    println!("results:   {}", results_dir.display());
    println!("annotated: {} ({written} frames)", annotated.display());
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

/// Draws each variant's boxes and ids on four frames spread over the sequence.
fn annotate(
    seq_dir: &Path,
    out: &Path,
    frames: u32,
    runs: &[(String, Vec<TrackOutput>)],
) -> anyhow::Result<usize> {
    std::fs::create_dir_all(out).with_context(|| out.display().to_string())?;
    let picks: Vec<u32> = (1..=4).map(|i| (frames * i / 5).max(1)).collect();
    let mut n = 0;
    for &f in &picks {
        let base = load_color(&seq_dir.join("img1").join(format!("{f:06}.png")))?;
        for (name, tracks) in runs {
            let mut img = base.clone();
            for t in tracks.iter().filter(|t| t.frame == f) {
                let color = id_color(t.id);
                draw_rect(&mut img, t.bbox.x1, t.bbox.y1, t.bbox.x2, t.bbox.y2, color);
                draw_number(
                    &mut img,
                    t.bbox.x1 as i64 + 2,
                    t.bbox.y1 as i64 + 2,
                    t.id,
                    color,
                );
            }
            let slug: String = name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            save_color(&out.join(format!("{slug}_{f:06}.png")), &img)?;
            n += 1;
        }
    }
    Ok(n)
}

fn id_color(id: u64) -> [u8; 3] {
    const PALETTE: [[u8; 3]; 8] = [
        [255, 60, 60],
        [60, 220, 60],
        [60, 120, 255],
        [255, 220, 0],
        [255, 0, 255],
        [0, 230, 230],
        [255, 140, 0],
        [255, 255, 255],
    ];
    PALETTE[(id % 8) as usize]
}

fn put(img: &mut ColorImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width && (y as u32) < img.height {
        let i = (y as usize * img.width as usize + x as usize) * 3;
        img.data[i..i + 3].copy_from_slice(&c);
    }
}

fn draw_rect(img: &mut ColorImage, x1: f64, y1: f64, x2: f64, y2: f64, c: [u8; 3]) {
    let (x1, y1, x2, y2) = (
        x1.round() as i64,
        y1.round() as i64,
        x2.round() as i64,
        y2.round() as i64,
    );
    for w in 0..2 {
        for x in x1..=x2 {
            put(img, x, y1 + w, c);
            put(img, x, y2 - w, c);
        }
        for y in y1..=y2 {
            put(img, x1 + w, y, c);
            put(img, x2 - w, y, c);
        }
    }
}

/// A 3x5 pixel font for the digits, scaled 2x.
fn draw_number(img: &mut ColorImage, x: i64, y: i64, n: u64, c: [u8; 3]) {
    const DIGITS: [[u8; 5]; 10] = [
        [7, 5, 5, 5, 7],
        [2, 6, 2, 2, 7],
        [7, 1, 7, 4, 7],
        [7, 1, 7, 1, 7],
        [5, 5, 7, 1, 1],
        [7, 4, 7, 1, 7],
        [7, 4, 7, 5, 7],
        [7, 1, 1, 1, 1],
        [7, 5, 7, 5, 7],
        [7, 5, 7, 1, 7],
    ];
    for (k, ch) in n.to_string().bytes().enumerate() {
        let glyph = DIGITS[(ch - b'0') as usize];
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        put(
                            img,
                            x + k as i64 * 8 + col * 2 + dx,
                            y + row as i64 * 2 + dy,
                            c,
                        );
                    }
                }
            }
        }
    }
}
