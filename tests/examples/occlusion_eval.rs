//! 3D point error of the tracking point on the simulator's `occlusion` scenario, with the true
//! tracks (ground-truth boxes), with and without occlusion handling.
//!
//! `cargo run --release -p rotrack-tests --example occlusion_eval -- [frames] [seeds...]`
//!
//! Environment: `SCENARIO` (a scenario file instead of the embedded `occlusion`), `ANCHOR_Y` (default 0.5; 0.4 puts the point on the simulated torso), `NOISE=1`
//! (noise-scaled trigger), `AT_PIXEL=1` (deproject at the tracking pixel, not along the anchor ray),
//! `TRACE=1` / `BY_SOURCE=1` (per-record lines on stderr), `RUST_LOG=rotrack_locate=debug`,
//! `MOBILESAM=<dir>` (adds a fourth mode, MobileSAM on ONNX Runtime with the `encoder.onnx` and
//! `decoder.onnx` of that folder; needs `ORT_DYLIB_PATH`, see `scripts/install-ort.sh`).

use std::time::Instant;

use anyhow::Result;
use rotrack::core::{OcclusionDetector, PointSource, Segmenter};
use rotrack::infer::BackendLoader;
use rotrack::locate::{LocateConfig, TargetLocator};
use rotrack::pipeline::PointStages;
use rotrack_occlusion_depth::{DepthJumpConfig, DepthJumpTrigger};
use rotrack_segment_depth::DepthLayerSegmenter;
use rotrack_sim::{embedded, Scenario, Simulator};

#[derive(Default)]
struct Tally {
    occluded: Vec<f64>,
    /// Occluded records whose track was seen unoccluded earlier in this appearance, with at least
    /// 30% of the person visible.
    onset_seen: Vec<f64>,
    /// Occluded records whose track was seen unoccluded earlier in this appearance (any visibility).
    after_seen: Vec<f64>,
    visible: Vec<f64>,
    missing: usize,
    frames_segmented: usize,
    frames: usize,
    seconds: f64,
}

fn pct(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// `[locate]` from the environment: `ANCHOR_Y` (default 0.5), `AT_PIXEL=1` (deproject at the pixel).
fn locate_config() -> LocateConfig {
    let anchor_y = std::env::var("ANCHOR_Y")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.5);
    LocateConfig {
        anchor: [0.5, anchor_y],
        deproject_at_anchor: std::env::var_os("AT_PIXEL").is_none(),
        ..Default::default()
    }
}

/// `[occlusion]` from the environment: `NOISE=1` scales the threshold with the z² depth noise.
fn occlusion_config() -> DepthJumpConfig {
    DepthJumpConfig {
        noise_scaled: std::env::var("NOISE").is_ok_and(|v| v == "1"),
        ..Default::default()
    }
}

/// MobileSAM on ONNX Runtime (2 threads) from `encoder.onnx` and `decoder.onnx` in `dir`.
fn mobilesam_segmenter(dir: &std::path::Path) -> Result<Box<dyn Segmenter>> {
    let loader = rotrack_infer_ort::OrtLoader::new(rotrack_infer_ort::OrtConfig {
        spin_wait: None,
        threads: 2,
        library: None,
        ..Default::default()
    });
    let encoder = loader.load(&dir.join("encoder.onnx"))?;
    let decoder = loader.load(&dir.join("decoder.onnx"))?;
    Ok(Box::new(rotrack_segment_mobilesam::MobileSam::new(
        encoder, decoder, 0.0,
    )?))
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: u32 = args.first().map(|s| s.parse()).transpose()?.unwrap_or(300);
    let seeds: Vec<u64> = if args.len() > 1 {
        args[1..]
            .iter()
            .map(|s| s.parse())
            .collect::<Result<_, _>>()?
    } else {
        vec![1, 2, 3]
    };
    // `SCENARIO=path.toml` evaluates another scenario file (default: the embedded `occlusion`).
    let mut scenario = match std::env::var_os("SCENARIO") {
        Some(path) => {
            let path = std::path::PathBuf::from(path);
            Scenario::parse(&std::fs::read_to_string(&path)?, &path)?
        }
        None => Scenario::parse(
            embedded::OCCLUSION,
            std::path::Path::new("configs/sim/occlusion.toml"),
        )?,
    };
    scenario.frames = frames;
    let mobilesam = std::env::var_os("MOBILESAM").map(std::path::PathBuf::from);
    let mut names = vec![
        "centre only",
        "trigger, no segmenter",
        "trigger + depth segmenter",
    ];
    if mobilesam.is_some() {
        names.push("trigger + MobileSAM (ort)");
    }
    let modes = names.len();
    let mut tallies: Vec<Tally> = (0..modes).map(|_| Tally::default()).collect();
    // Frames on which some target's point becomes hidden: the fewest a trigger-driven segmenter
    // can run on.
    let (mut onset_frames, mut total_frames) = (0usize, 0usize);
    for &seed in &seeds {
        let sim = Simulator::new(scenario.clone(), seed);
        let cam = sim.camera_file();
        let mut locators: Vec<PointStages> = (0..modes)
            .map(|m| {
                let occ: Option<Box<dyn OcclusionDetector>> = (m > 0)
                    .then(|| Box::new(DepthJumpTrigger::new(occlusion_config()).unwrap()) as _);
                let seg: Option<Box<dyn Segmenter>> = match m {
                    0 | 1 => None,
                    2 => Some(Box::new(DepthLayerSegmenter::default())),
                    _ => Some(mobilesam_segmenter(mobilesam.as_deref().unwrap())?),
                };
                Ok(PointStages::new(
                    Box::new(TargetLocator::new(locate_config())?),
                    occ,
                    seg,
                )?)
            })
            .collect::<Result<_>>()?;
        let mut ratio = (0.0, 0usize);
        // Per gt id: whether its target point was hidden on the previous frame.
        let mut was_hidden: std::collections::HashMap<u64, (u32, bool)> = Default::default();
        // Per gt id: last frame seen, and whether its centre was visible since it (re)appeared.
        let mut seen: std::collections::HashMap<u64, (u32, bool)> = Default::default();
        for index in 1..=frames {
            let f = sim.frame(index);
            let w = cam.color.width;
            let frame = f.to_frame(&cam, mobilesam.is_some());
            let mut onset = false;
            for g in &f.gt {
                let hidden = f.point_hidden(g, &cam);
                let prev = was_hidden.insert(g.id, (index, hidden));
                if hidden && g.visibility >= 0.05 {
                    onset |= matches!(prev, Some((i, false)) if i + 1 == index);
                }
            }
            onset_frames += onset as usize;
            total_frames += 1;
            for (m, loc) in locators.iter_mut().enumerate() {
                let mut tracks = f.gt_tracks();
                let t0 = Instant::now();
                let st = loc.locate(&frame, &mut tracks)?;
                let t = &mut tallies[m];
                t.seconds += t0.elapsed().as_secs_f64();
                t.frames += 1;
                t.frames_segmented += (st.segmented > 0) as usize;
                for (g, tr) in f.gt.iter().zip(&tracks) {
                    if g.visibility < 0.05 {
                        continue;
                    }
                    let p = tr.point.unwrap();
                    if m == 0 {
                        ratio.0 += (g.uv.1 - g.bbox.y1) / g.bbox.height();
                        ratio.1 += 1;
                    }
                    let (cx, cy) = g.bbox.center();
                    // Occluded: the true target point is hidden (another surface at its pixel).
                    let occluded = f.point_hidden(g, &cam);
                    if p.source == PointSource::NoDepth {
                        t.missing += 1;
                        continue;
                    }
                    let e = (0..3)
                        .map(|i| (p.xyz[i] - g.point[i]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    let entry = seen.entry(g.id).or_insert((index, false));
                    if entry.0 + 1 < index {
                        *entry = (index, false);
                    }
                    let onset = entry.1;
                    if m + 1 == modes {
                        entry.0 = index;
                        entry.1 |= !occluded;
                    }
                    if occluded {
                        t.occluded.push(e);
                        if m == 2 && std::env::var_os("BY_SOURCE").is_some() {
                            eprintln!(
                                "O {:?} {e:.3} vis {:.2} z {:.2}",
                                p.source, g.visibility, g.point[2]
                            );
                        }
                        if onset {
                            t.after_seen.push(e);
                        }
                        if onset && g.visibility >= 0.3 {
                            t.onset_seen.push(e);
                            if m == 2 && std::env::var_os("BY_SOURCE").is_some() {
                                eprintln!("P {:?} {e:.3}", p.source);
                            }
                        }
                    } else {
                        t.visible.push(e)
                    }
                    if m == 2 && std::env::var_os("TRACE").is_some() {
                        let inst = f.image.instance
                            [p.pixel.1.round() as usize * w as usize + p.pixel.0.round() as usize];
                        eprintln!(
                            "T f{index} id{} {:?} px ({:.0},{:.0}) z {:.2} gt z {:.2} err {e:.2} occ {occluded} vis {:.2} inst@px {inst} box {:.0} {:.0} {:.0} {:.0}",
                            g.id, p.source, p.pixel.0, p.pixel.1, p.depth_m, g.point[2], g.visibility, g.bbox.x1, g.bbox.y1, g.bbox.x2, g.bbox.y2
                        );
                    }
                    if m == 0 && index % 50 == 0 {
                        eprintln!("seed {seed} f {index} id {} centre {:?} gt uv {:?} err {e:.3} occ {occluded}", g.id, (cx, cy), g.uv);
                    }
                }
            }
        }
        eprintln!(
            "seed {seed}: gt point at {:.3} of the box height",
            ratio.0 / ratio.1 as f64
        );
        for l in &locators {
            eprintln!("{:?}", l.totals());
        }
    }
    println!("seeds {seeds:?}, {frames} frames each, true tracks; a target point becomes hidden on {:.1}% of frames", 100.0 * onset_frames as f64 / total_frames as f64);
    println!("| mode | occluded n | occluded median m | occluded p90 m | after seen n | after seen median m | after seen p90 m | partial n | partial median m | partial p90 m | visible median m | missing | frames segmented | locate ms/frame |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, t) in names.iter().zip(tallies.iter_mut()) {
        let n = t.occluded.len();
        let (m, p90) = (pct(&mut t.occluded, 0.5), pct(&mut t.occluded, 0.9));
        let vm = pct(&mut t.visible, 0.5);
        let na = t.after_seen.len();
        let (am, a90) = (pct(&mut t.after_seen, 0.5), pct(&mut t.after_seen, 0.9));
        let no = t.onset_seen.len();
        let (om, o90) = (pct(&mut t.onset_seen, 0.5), pct(&mut t.onset_seen, 0.9));
        println!(
            "| {name} | {n} | {m:.3} | {p90:.3} | {na} | {am:.3} | {a90:.3} | {no} | {om:.3} | {o90:.3} | {vm:.3} | {} | {:.1}% | {:.3} |",
            t.missing,
            100.0 * t.frames_segmented as f64 / t.frames as f64,
            1e3 * t.seconds / t.frames as f64
        );
    }
    Ok(())
}
