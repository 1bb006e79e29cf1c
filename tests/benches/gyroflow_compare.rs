//! Warp error and cost of every motion compensator on simulated RGB-D + IMU sequences with true
//! warps, in one run: none, imu (paper, rotation), gyroflow (paper, rotation; with and without
//! online estimation), ecc, orb, sof.
//!
//! Run: `cargo bench -p rotrack-tests --bench gyroflow_compare` (environment: `GF_FRAMES`, default
//! 150; `GF_SEEDS`, default 3; `GF_SCENARIOS`, default `walk,shaky,crowd`; `GF_OUT`, the folder
//! for the generated sequences, default a temporary one). Each sequence is generated with
//! `rotrack-sim` (configs/sim/<scenario>.toml, seeds 1..=GF_SEEDS), read back through
//! `rotrack-io` as the pipeline reads it, and held in memory. Error: per frame, the mean distance
//! between the estimated and the true warp (`gt/warps.txt`) on the 4 corners and the centre, full
//! resolution (the statistic of the CMC plugins' `synth640` tests); a homography is evaluated
//! at those points. Cost: the calling thread's CPU time per frame (`/proc/thread-self/schedstat`),
//! one rayon thread, frames already decoded.
//!
//! `GF_METHODS` (comma-separated names from the table) runs only those; `GF_TRACE=1` prints each
//! frame whose gyroflow correction was applied (tracked corners, inliers, residuals).
//!
//! A second table: the `shaky` sequences with a deliberately wrong `time_offset_s` (+-40 ms) in
//! `camera.toml` and `[imu] gyro_scale = [0.8, 0.8, 0.8]` there too, gyroflow with and without online estimation,
//! and the final online estimates (truth: offset 0, scale 1).

use rotrack_testkit::eval;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rotrack_core::registry::BuildContext;
use rotrack_core::{Affine2, Detection, Frame, MotionCompensator, MotionInput, Warp};
use rotrack_motion_gyroflow::{GyroflowConfig, GyroflowMotion};

struct Seq {
    name: String,
    frames: Vec<Frame>,
    dets: Vec<Vec<Detection>>,
    truth: Vec<Affine2>,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn generate(out: &Path, scenario: &str, seed: u64, frames: u32) -> Result<PathBuf> {
    let sc = rotrack_sim::Scenario::load(&root().join(format!("configs/sim/{scenario}.toml")))?;
    let dir = out.join(format!("{scenario}-{seed}"));
    if !dir.join("gt/warps.txt").is_file() {
        rotrack_sim::generate(
            &sc,
            seed,
            &dir,
            &rotrack_sim::Options {
                frames: Some(frames),
                progress: false,
            },
        )?;
    }
    Ok(dir)
}

fn load(dir: &Path, name: String) -> Result<Seq> {
    let mut src = rotrack_io::open_sequence(dir)?;
    // What a pipeline with online offset estimation asks the source for; the other kinds
    // integrate over their own frame interval from their sample history, so the later-cut
    // windows do not change them.
    let mut online = GyroflowConfig::default();
    online.online.enabled = true;
    src.set_imu_lookahead(GyroflowMotion::new(online)?.imu_lookahead_s());
    let mut frames = Vec::new();
    while let Some(f) = src.next_frame(true) {
        let mut f = f?;
        f.depth = None;
        frames.push(f);
    }
    let truth = eval::read_gmc(&dir.join("gt/warps.txt"))?;
    let dets =
        rotrack_io::mot::read_detections(&dir.join("det/det.txt"), Some(frames.len() as u32))?;
    Ok(Seq {
        name,
        frames,
        dets,
        truth,
    })
}

fn error(w: &Warp, truth: &Affine2, width: f64, height: f64) -> f64 {
    w.mean_corner_distance(&Warp::Affine(*truth), width, height)
}

/// Mean error, CPU ms per frame, failures; `after` sees the compensator after each frame.
fn score<C: MotionCompensator + ?Sized>(
    seq: &Seq,
    comp: &mut C,
    mut after: impl FnMut(&C),
) -> Result<(f64, f64, u64)> {
    let mut errs = Vec::new();
    let mut cpu = 0u64;
    for (k, f) in seq.frames.iter().enumerate() {
        let t0 = eval::thread_cpu_ns().unwrap_or(0);
        let w = comp.estimate(&MotionInput {
            frame: f,
            detections: &seq.dets[k],
        })?;
        let t1 = eval::thread_cpu_ns().unwrap_or(0);
        after(comp);
        if k > 0 {
            cpu += t1 - t0;
            errs.push(error(&w, &seq.truth[k], f.width as f64, f.height as f64));
        }
    }
    let n = errs.len().max(1) as f64;
    Ok((
        errs.iter().sum::<f64>() / n,
        cpu as f64 / 1e6 / n,
        comp.failures(),
    ))
}

/// [`score`] for a gyroflow compensator: the mean error, the mean error over the second half of
/// the frames (after the online estimate has settled), the frames its gate kept on the gyro and
/// the median over frames of the gyro-only residual at the corners (px).
/// One frame of a run: frame number, time offset in use (ms), gyro scale in use, warp error (px).
type TraceRow = (f64, f64, [f64; 3], f64);
/// A run's frames.
type Trace = Vec<TraceRow>;

fn score_gf(
    seq: &Seq,
    comp: &mut GyroflowMotion,
    trace: &mut Trace,
) -> Result<(f64, f64, u64, f64)> {
    let mut errs = Vec::new();
    let mut r0 = Vec::new();
    for (k, f) in seq.frames.iter().enumerate() {
        let w = comp.estimate(&MotionInput {
            frame: f,
            detections: &seq.dets[k],
        })?;
        if k > 0 {
            let e = error(&w, &seq.truth[k], f.width as f64, f.height as f64);
            errs.push(e);
            r0.push(comp.report().gyro_residual_px);
            let r = comp.report();
            trace.push((f.index as f64, r.time_offset_s * 1e3, r.gyro_scale, e));
        }
    }
    r0.sort_by(f64::total_cmp);
    let n = errs.len().max(1) as f64;
    let late = &errs[errs.len() / 2..];
    Ok((
        errs.iter().sum::<f64>() / n,
        late.iter().sum::<f64>() / late.len().max(1) as f64,
        comp.gated_frames(),
        r0.get(r0.len() / 2).copied().unwrap_or(0.0),
    ))
}

const METHODS: &[(&str, &str)] = &[
    ("none", "kind = \"none\""),
    ("imu paper", "kind = \"imu\"\nmodel = \"paper\""),
    ("imu rotation", "kind = \"imu\"\nmodel = \"rotation\""),
    ("gyroflow paper", "kind = \"gyroflow\"\nmodel = \"paper\""),
    (
        "gyroflow rotation",
        "kind = \"gyroflow\"\nmodel = \"rotation\"",
    ),
    (
        "gyroflow rotation + online",
        "kind = \"gyroflow\"\nmodel = \"rotation\"\n[online]\nenabled = true",
    ),
    (
        "gyroflow rotation, similarity",
        "kind = \"gyroflow\"\nmodel = \"rotation\"\nresidual = \"similarity\"",
    ),
    ("ecc", "kind = \"ecc\""),
    ("orb", "kind = \"orb\""),
    ("sof", "kind = \"sof\""),
];

fn build(spec: &str) -> Result<Box<dyn MotionCompensator>> {
    let t: toml::Table = spec.parse()?;
    Ok(BuildContext::new("<compare>").build::<dyn MotionCompensator>(&t, "motion")?)
}

fn main() -> Result<()> {
    rotrack::link();
    let frames: u32 = std::env::var("GF_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(150);
    let seeds: u64 = std::env::var("GF_SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let scenarios = std::env::var("GF_SCENARIOS").unwrap_or_else(|_| "walk,shaky,crowd".into());
    let out = std::env::var_os("GF_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("gyroflow-compare"));
    let only = std::env::var("GF_METHODS").ok();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    println!(
        "| scenario | method | error px (mean over seeds) | CPU ms/frame (1 thread) | fallbacks | corrected frames |"
    );
    println!("|---|---|---|---|---|---|");
    for scenario in scenarios.split(',') {
        let mut seqs = Vec::new();
        for s in 1..=seeds {
            let dir = generate(&out, scenario, s, frames).context("simulate")?;
            seqs.push(load(&dir, format!("{scenario}-{s}"))?);
        }
        for (name, spec) in METHODS {
            if only
                .as_deref()
                .is_some_and(|o| !o.split(',').any(|m| m == *name))
            {
                continue;
            }
            let (mut e, mut ms, mut fails, mut applied) = (0.0, f64::INFINITY, 0, 0);
            let mut per = Vec::new();
            for seq in &seqs {
                let (se, sms, sf) = if name.starts_with("gyroflow") {
                    // Built directly, to count the frames whose correction was applied.
                    let mut t: toml::Table = spec.parse()?;
                    t.remove("kind");
                    let mut comp = GyroflowMotion::new(t.try_into()?)?;
                    let (err, cpu, identity) = pool.install(|| {
                        score(seq, &mut comp, |c| {
                            let r = c.report();
                            let a = r.fallback.is_none() && !r.gated && r.inliers > 0;
                            applied += a as u64;
                            if a && std::env::var_os("GF_TRACE").is_some() {
                                eprintln!(
                                    "{} {name} {} tr {} inl {} g {:.2} f {:.2} res {:?}",
                                    seq.name,
                                    r.frame,
                                    r.tracked,
                                    r.inliers,
                                    r.gyro_residual_px,
                                    r.fit_residual_px,
                                    r.residual.m
                                );
                            }
                        })
                    })?;
                    // Falling back to the gyro warp counts here, beside any identity frames.
                    (err, cpu, identity + comp.fallbacks())
                } else {
                    let mut comp = build(spec)?;
                    pool.install(|| score(seq, comp.as_mut(), |_| ()))?
                };
                per.push(format!("{}: {se:.3}", seq.name));
                e += se / seqs.len() as f64;
                ms = ms.min(sms);
                fails += sf;
            }
            let applied = if name.starts_with("gyroflow") {
                applied.to_string()
            } else {
                "-".into()
            };
            println!(
                "| {scenario} | {name} | {e:.3} ({}) | {ms:.3} | {fails} | {applied} |",
                per.join(", ")
            );
        }
        if scenario == "shaky" {
            wrong_calibration(&out, &seqs, &pool)?;
        }
    }
    Ok(())
}

/// Gyroflow on the shaky sequences with a wrong offset in camera.toml and a wrong gyro scale.
fn wrong_calibration(out: &Path, clean: &[Seq], pool: &rayon::ThreadPool) -> Result<()> {
    println!();
    println!("| camera.toml offset | camera.toml gyro_scale | online | error px | error px, second half | gated frames | median gyro residual px | final offset ms | final scale x, y, z |");
    println!("|---|---|---|---|---|---|---|---|---|");
    // The first seed's per-frame traces, for the figure.
    let mut traces: Vec<(String, Trace)> = Vec::new();
    for (offset, scale) in [
        (0.0, 1.0),
        (0.04, 0.8),
        (-0.04, 0.8),
        (0.0, 0.8),
        (0.04, 1.0),
    ] {
        for online in [false, true] {
            let (mut e, mut late, mut offs, mut scales) = (0.0, 0.0, Vec::new(), Vec::new());
            let (mut gated, mut med) = (Vec::new(), Vec::new());
            for base in clean {
                let owned = if offset == 0.0 && scale == 1.0 {
                    None
                } else {
                    let src = out.join(&base.name);
                    let dst = out.join(format!(
                        "{}-off{}-s{}",
                        base.name,
                        (offset * 1000.0) as i64,
                        (scale * 100.0) as i64
                    ));
                    copy_dir(&src, &dst)?;
                    let path = dst.join("camera.toml");
                    let mut cam = rotrack_io::rgbd::CameraFile::read(&path)?;
                    cam.imu.time_offset_s = offset;
                    cam.imu.gyro_scale = [scale; 3];
                    cam.write(&path)?;
                    Some(load(&dst, base.name.clone())?)
                };
                let seq = owned.as_ref().unwrap_or(base);
                let mut cfg = GyroflowConfig {
                    gyro: rotrack_core::gyro::GyroModelConfig {
                        model: rotrack_core::gyro::WarpModel::Rotation,
                        ..Default::default()
                    },
                    ..Default::default()
                };
                cfg.online.enabled = online;
                let mut comp = GyroflowMotion::new(cfg)?;
                let mut trace = Trace::new();
                let (se, sl, g, m) = pool.install(|| score_gf(seq, &mut comp, &mut trace))?;
                if traces.len() < 6 && std::ptr::eq(base, &clean[0]) {
                    let tag = if offset == 0.0 {
                        "calibrated".to_string()
                    } else {
                        format!("{:+.0} ms, scale {scale}", offset * 1e3)
                    };
                    let mode = if online { "online" } else { "fixed" };
                    traces.push((format!("{tag}, {mode}"), trace));
                }
                e += se / clean.len() as f64;
                late += sl / clean.len() as f64;
                gated.push(g.to_string());
                med.push(format!("{m:.2}"));
                offs.push(format!("{:.1}", comp.report().time_offset_s * 1000.0));
                let s = comp.gyro_scale();
                scales.push(format!("{:.3}/{:.3}/{:.3}", s[0], s[1], s[2]));
            }
            println!(
                "| {:+.0} ms | {scale} | {online} | {e:.3} | {late:.3} | {} | {} | {} | {} |",
                offset * 1000.0,
                gated.join(", "),
                med.join(", "),
                offs.join(", "),
                scales.join(", ")
            );
        }
    }
    println!();
    let png = out.join("online_estimates.png");
    plot_traces(&png, &clean[0].name, &traces)?;
    println!("figure: {}", png.display());
    Ok(())
}

/// Offset, scale and warp error over the frames of the online runs (and the error of the fixed
/// ones), one panel each.
fn plot_traces(png: &Path, seq: &str, traces: &[(String, Trace)]) -> Result<()> {
    use rotrack_ablation::plots::{color, line_panels, Line, LinePanel};
    let online: Vec<(usize, &(String, Trace))> = traces
        .iter()
        .enumerate()
        .filter(|(_, (n, _))| n.ends_with("online") && !n.starts_with("calibrated"))
        .collect();
    let series =
        |t: &Trace, f: &dyn Fn(&TraceRow) -> f64| t.iter().map(|p| (p.0, f(p))).collect::<Vec<_>>();
    let offset = LinePanel {
        title: "time offset in use (truth 0 ms)".into(),
        y_desc: "offset, ms".into(),
        lines: online
            .iter()
            .map(|(i, (n, t))| Line::new(n.clone(), series(t, &|p| p.1), color(*i)))
            .collect(),
        hlines: vec![(0.0, color(7))],
        ..Default::default()
    };
    // One colour per axis; the -40 ms run thick, the +40 ms one thin.
    let axes = ["x", "y", "z"];
    let scale = LinePanel {
        title: "gyro scale in use per camera axis (truth 1)".into(),
        y_desc: "scale".into(),
        lines: online
            .iter()
            .enumerate()
            .flat_map(|(run, (_, (n, t)))| {
                let tag = n.split(',').next().unwrap_or("").to_string();
                (0..3).map(move |a| {
                    let mut l = Line::new(
                        format!("{} ({tag} run)", axes[a]),
                        series(t, &|p| p.2[a]),
                        color(a),
                    );
                    l.width = if run == 0 { 1 } else { 3 };
                    l
                })
            })
            .collect(),
        hlines: vec![(1.0, color(7))],
        ..Default::default()
    };
    // The per-frame error swings with the shake; a 10-frame running mean shows the level.
    let running = |t: &Trace| {
        (0..t.len())
            .map(|k| {
                let w = &t[k.saturating_sub(9)..=k];
                (t[k].0, w.iter().map(|p| p.3).sum::<f64>() / w.len() as f64)
            })
            .collect::<Vec<_>>()
    };
    let error = LinePanel {
        title: "warp error against the true warps (10-frame running mean)".into(),
        y_desc: "error, px".into(),
        lines: traces
            .iter()
            .enumerate()
            .map(|(i, (n, t))| {
                let mut l = Line::new(n.clone(), running(t), color(i + 3));
                l.width = if n.ends_with("online") { 3 } else { 1 };
                l
            })
            .collect(),
        ..Default::default()
    };
    line_panels(
        png,
        &format!("gyroflow online estimation from a wrong camera.toml ({seq}, rotation model)"),
        &[offset, scale, error],
    )?;
    Ok(())
}

fn copy_dir(src: &Path, dst: &Path) -> Result<()> {
    std::fs::create_dir_all(dst)?;
    for e in std::fs::read_dir(src)? {
        let e = e?;
        let to = dst.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &to)?;
        } else if e.file_name() == "camera.toml" {
            // Copied, never linked: it is rewritten.
            let _ = std::fs::remove_file(&to);
            std::fs::copy(e.path(), &to)?;
        } else if !to.exists() {
            std::fs::hard_link(e.path(), &to)
                .or_else(|_| std::fs::copy(e.path(), &to).map(|_| ()))?;
        }
    }
    Ok(())
}
