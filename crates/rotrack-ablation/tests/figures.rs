//! The report's comparison figures on a stand-in pipeline (no plugins, a second): the numbers in
//! `report.md` for the warp error and the paper's Figs. 7 and 8 equal a recomputation from the CSVs
//! the report writes beside them, and the plots have the sizes their layout gives.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rotrack_ablation::figures::ReportOptions;
use rotrack_ablation::report::write_report_with;
use rotrack_ablation::runner::run_ablation_with;
use rotrack_ablation::AblationPlan;
use rotrack_core::{Affine2, BBox, PointSource, TargetPoint, TrackOutput, Warp};
use rotrack_pipeline::{sequence_name, FrameStats, PipelineConfig, RunOptions, RunOutput};

const FRAMES: u32 = 40;

fn tmp(name: &str) -> PathBuf {
    rotrack_testkit::scratch(&format!("ablation-figures-{name}"))
}

/// The true shift on frame `f` (from frame `f - 1`).
fn true_shift(f: u32) -> (f64, f64) {
    let t = f as f64;
    (3.0 * (t * 0.4).sin(), 2.0 * (t * 0.3).cos())
}

/// A sequence folder with `seqinfo.ini`, `gt/gt.txt` and, when `truth`, `gt/warps.txt`.
fn sequence(dir: &Path, truth: bool) -> PathBuf {
    let seq = dir.join("seqs").join("fake");
    std::fs::create_dir_all(seq.join("gt")).unwrap();
    std::fs::write(
        seq.join("seqinfo.ini"),
        format!("[Sequence]\nname=fake\nimDir=img1\nframeRate=30\nseqLength={FRAMES}\nimWidth=640\nimHeight=480\nimExt=.jpg\n"),
    )
    .unwrap();
    let gt: String = (1..=FRAMES)
        .map(|f| format!("{f},1,100,100,50,120,1,1,1\n"))
        .collect();
    std::fs::write(seq.join("gt/gt.txt"), gt).unwrap();
    if truth {
        let w: String = (0..FRAMES)
            .map(|i| {
                let (dx, dy) = if i == 0 {
                    (0.0, 0.0)
                } else {
                    true_shift(i + 1)
                };
                format!("{i} 1 0 {dx} 0 1 {dy}\n")
            })
            .collect();
        std::fs::write(seq.join("gt/warps.txt"), w).unwrap();
    }
    seq
}

/// A config file with a name, optional `[motion]` and the 3D point tables (parsed, never built).
fn config(dir: &Path, name: &str, motion: Option<&str>) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    let motion = motion
        .map(|k| format!("[motion]\nkind = \"{k}\"\n\n"))
        .unwrap_or_default();
    let body = format!(
        "name = \"{name}\"\n{motion}[detector]\nkind = \"motfile\"\npath = \"x\"\n\n[associator]\nkind = \"byte\"\n\n[occlusion]\nkind = \"depth-jump\"\n\n[locate]\nanchor = [0.5, 0.4]\n"
    );
    std::fs::write(&p, body).unwrap();
    p
}

/// A stand-in pipeline. Warps: `imu` the true shift plus 0.3 px in x, `sof` plus a growing error,
/// `none` the identity. Points: `imu` follows one target as track 1 on every frame; `none` sees it
/// as track 4 on frames 1..=25 and as track 9 from frame 26 on (an ID switch), 2-6 cm to the right.
fn run(cfg: &PipelineConfig, dir: &Path, _: &RunOptions) -> rotrack_core::Result<RunOutput> {
    let x = |f: u32| 0.5 * (f as f64 * 0.1).sin();
    let warps: Vec<Warp> = (1..=FRAMES)
        .map(|f| {
            if f == 1 || cfg.name == "none" {
                return Warp::default();
            }
            let (dx, dy) = true_shift(f);
            let e = match cfg.name.as_str() {
                "imu" => 0.3,
                _ => 0.05 * f as f64,
            };
            Warp::Affine(Affine2::new([1.0, 0.0, dx + e, 0.0, 1.0, dy]))
        })
        .collect();
    let tracks = (1..=FRAMES)
        .filter_map(|f| {
            let (id, xv) = match cfg.name.as_str() {
                "imu" => (1, x(f)),
                "none" => (if f <= 25 { 4 } else { 9 }, x(f) + 0.02 + 0.001 * f as f64),
                _ => return None,
            };
            Some(TrackOutput {
                frame: f,
                id,
                bbox: BBox::from_tlwh(100.0, 100.0, 50.0, 120.0),
                score: 0.9,
                class_id: 0,
                det_index: None,
                point: Some(TargetPoint {
                    pixel: (125.0, 150.0),
                    depth_m: 3.0,
                    xyz: [xv, -0.2, 3.0],
                    source: PointSource::Center,
                    sigma_m: 0.0,
                }),
            })
        })
        .collect();
    Ok(RunOutput {
        sequence: sequence_name(dir),
        config: cfg.name.clone(),
        frames: FRAMES,
        tracks,
        timings: Default::default(),
        motion_failures: 0,
        motion_summary: None,
        raw_warps: warps.clone(),
        warps,
        frame_stats: (1..=FRAMES)
            .map(|frame| FrameStats {
                frame,
                detections: 1,
                ..Default::default()
            })
            .collect(),
        locate: None,
        segments: None,
        masks: Vec::new(),
        times: Vec::new(),
        time_origin_ns: None,
    })
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// The cells of the table rows of `md` whose first cell is `first`.
fn rows<'a>(md: &'a str, first: &str) -> Vec<Vec<&'a str>> {
    md.lines()
        .filter(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(str::trim)
                .collect::<Vec<_>>()
        })
        .filter(|c| c[0] == first)
        .collect()
}

/// The section of `md` from the heading that contains `heading` to the next `## `.
fn section<'a>(md: &'a str, heading: &str) -> &'a str {
    let start = md
        .find(heading)
        .unwrap_or_else(|| panic!("no section {heading}:\n{md}"));
    let rest = &md[start + heading.len()..];
    &rest[..rest.find("\n## ").unwrap_or(rest.len())]
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s}"))
}

/// `points.csv` as `(config, id) -> frame -> x`.
fn points_csv(path: &Path) -> BTreeMap<(String, u64), BTreeMap<u32, f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("config,sequence,frame,id,x,y,z"));
    let mut out: BTreeMap<(String, u64), BTreeMap<u32, f64>> = BTreeMap::new();
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        out.entry((c[0].to_string(), c[3].parse().unwrap()))
            .or_default()
            .insert(c[2].parse().unwrap(), num(c[4]));
    }
    out
}

fn ablate(dir: &Path, truth: bool, opts: &ReportOptions) -> (PathBuf, String) {
    let seq = sequence(dir, truth);
    let plan = AblationPlan {
        configs: vec![
            config(dir, "none", None),
            config(dir, "sof", Some("sof")),
            config(dir, "imu", Some("imu")),
        ],
        sequences: vec![seq],
        out: dir.join("report"),
        ..Default::default()
    };
    let result = run_ablation_with(&plan, &run).unwrap();
    let md = write_report_with(&result, &plan.out, opts).unwrap();
    (plan.out, std::fs::read_to_string(md).unwrap())
}

#[test]
fn fig7_and_fig8_numbers_are_those_of_points_csv() {
    let dir = tmp("points");
    let (out, md) = ablate(&dir, true, &ReportOptions::default());
    let pts = points_csv(&out.join("points.csv"));

    // Fig. 7: the target is imu's track 1; without RMC it is track 4 on more frames than track 9.
    let fig7 = section(&md, "(the paper's Fig. 7)");
    let r = rows(fig7, "imu");
    assert_eq!(r.len(), 1, "{fig7}");
    let r = &r[0];
    assert_eq!((r[1], r[2], r[3]), ("1", "none", "4"), "{r:?}");
    let with = &pts[&("imu".to_string(), 1)];
    let without = &pts[&("none".to_string(), 4)];
    let d: Vec<f64> = with
        .iter()
        .filter_map(|(f, x)| without.get(f).map(|y| x - y))
        .collect();
    assert_eq!(d.len(), 25);
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let mse = d.iter().map(|v| v * v).sum::<f64>() / n;
    let max = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert_eq!(num(r[4]), n);
    assert!((num(r[5]) - mean).abs() < 6e-5, "mean {} vs {mean}", r[5]);
    assert!((num(r[6]) - mse).abs() < 6e-7, "MSE {} vs {mse}", r[6]);
    assert!((num(r[7]) - max).abs() < 6e-5, "max {} vs {max}", r[7]);
    assert!(
        mean < -0.02 && max > 0.04,
        "the stand-in's offset: {mean} {max}"
    );
    assert_eq!(r[8], "no truth");

    // Fig. 8: one row per id of each variant, spans from points.csv.
    let fig8 = section(&md, "(the paper's Fig. 8)");
    for (cfg, id) in [("imu", 1u64), ("none", 4), ("none", 9)] {
        let xs = &pts[&(cfg.to_string(), id)];
        let row = rows(fig8, &id.to_string());
        assert_eq!(row.len(), 1, "{cfg} {id}: {fig8}");
        let row = &row[0];
        assert_eq!(num(row[1]), xs.len() as f64);
        assert_eq!(row[2], xs.keys().next().unwrap().to_string());
        assert_eq!(row[3], xs.keys().last().unwrap().to_string());
        let m = xs.values().sum::<f64>() / xs.len() as f64;
        assert!((num(row[4]) - m).abs() < 6e-4, "{row:?} vs {m}");
    }
    assert!(
        fig8.contains("`imu`: 1 tracks") && fig8.contains("`none`: 2 tracks"),
        "{fig8}"
    );

    // The plots: two stacked panels each.
    assert_eq!(png_size(&out.join("rmc_point_x.png")), (1200, 650));
    assert_eq!(png_size(&out.join("point_x_per_id.png")), (1200, 650));
    assert!(md.contains("](rmc_point_x.png)") && md.contains("](point_x_per_id.png)"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `frames.csv` warp errors of `config`, in frame order.
fn frame_errors(out: &Path, config: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "warp_error_px").unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c[0] == config && !c[col].is_empty())
        .map(|c| num(c[col]))
        .collect()
}

#[test]
fn warp_errors_against_the_truth_or_a_chosen_variant() {
    let dir = tmp("warps");
    let (out, md) = ablate(&dir, true, &ReportOptions::default());
    let s = section(&md, "## Motion compensation error");
    assert!(s.contains("the true warps (`gt/warps.txt`)"), "{s}");
    // imu is 0.3 px off on every frame; the table's mean is frames.csv's.
    let e = frame_errors(&out, "imu");
    assert_eq!(e.len(), FRAMES as usize - 1);
    assert!(e.iter().all(|v| (v - 0.3).abs() < 1e-4), "{e:?}");
    let r = rows(s, "imu");
    assert!((num(r[0][1]) - 0.3).abs() < 1e-3, "{r:?}");
    let sof = frame_errors(&out, "sof");
    let mean = sof.iter().sum::<f64>() / sof.len() as f64;
    let r = rows(s, "sof");
    assert!((num(r[0][1]) - mean).abs() < 1e-3, "{r:?} vs {mean}");
    assert!((num(r[0][4]) - 0.05 * FRAMES as f64).abs() < 1e-3, "{r:?}");
    // The best source comes first; the identity is the reference motion.
    let imu_at = s.find("| imu |").unwrap();
    assert!(imu_at < s.find("| sof |").unwrap());
    let none = frame_errors(&out, "none");
    let truth_mean = (2..=FRAMES)
        .map(|f| {
            let (dx, dy) = true_shift(f);
            (dx * dx + dy * dy).sqrt()
        })
        .sum::<f64>()
        / (FRAMES - 1) as f64;
    let r = rows(s, "no compensation");
    assert!(
        (num(r[0][1]) - truth_mean).abs() < 1e-3,
        "{r:?} vs {truth_mean}"
    );
    assert!((none.iter().sum::<f64>() / none.len() as f64 - truth_mean).abs() < 1e-3);
    // Two sources, two panels side by side: one row.
    assert_eq!(png_size(&out.join("warp_error.png")), (1200, 50 + 230));
    assert_eq!(png_size(&out.join("metrics.png")), (1200, 300));
    std::fs::remove_dir_all(&dir).unwrap();

    // No true warps: the sparse-flow variant is the reference by default, or the one asked for.
    let dir = tmp("no-truth");
    let (out, md) = ablate(&dir, false, &ReportOptions::default());
    let s = section(&md, "## Motion compensation error");
    assert!(s.contains("the warps of `sof`"), "{s}");
    assert!(
        rows(s, "sof").is_empty() && rows(s, "imu").len() == 1,
        "{s}"
    );
    assert!(frame_errors(&out, "sof").iter().all(|v| *v == 0.0));
    let opts = ReportOptions {
        motion_reference: Some("imu".into()),
    };
    let (_, md) = ablate(&dir, false, &opts);
    let s = section(&md, "## Motion compensation error");
    assert!(
        s.contains("the warps of `imu`") && rows(s, "sof").len() == 1,
        "{s}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
