//! `live-loop`: what a robot program does with the streaming API, on a recorded sequence replayed at
//! its real pace.
//!
//! The sequence's frames are decoded into memory first (a camera driver hands over decoded
//! images), then delivered at their recorded times: before each frame, the IMU samples stamped up to
//! it are pushed (as an IMU driver would have delivered them by then), then the frame is pushed and
//! its tracks printed as a robot would consume them (id, box, 3D point and its source, latency).
//! When the tracker falls behind, the frames that a camera's latest-frame queue would have replaced
//! are dropped (counted), as on a robot.
//!
//! ```text
//! cargo run --release -p rotrack-live-loop -- --config configs/rotrack-full.toml --sequence <dir>
//! ```

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use rotrack::core::{Detection, Frame, ImuSample};
use rotrack::io::rgbd::{read_imu, IMU_FILE};
use rotrack::io::{open_sequence, read_detections};
use rotrack::pipeline::{CameraSetup, LiveFrame, LiveTracker, PipelineConfig};

#[derive(Parser, Debug)]
#[command(about = "Replay a sequence through the streaming API at its real pace")]
struct Args {
    /// Tracker config (TOML).
    #[arg(long)]
    config: PathBuf,
    /// Sequence folder (docs/FORMAT.md; an RGB-D + IMU folder for IMU motion and 3D points).
    #[arg(long)]
    sequence: PathBuf,
    /// Pass these detections (a MOT det.txt) with each frame instead of the config's detector
    /// (detector kind `external`, or any other kind to bypass it).
    #[arg(long)]
    detections: Option<PathBuf>,
    /// Playback speed: 1 is the recorded pace, 0 as fast as the tracker goes (no frame dropped).
    #[arg(long, default_value_t = 1.0)]
    pace: f64,
    /// Process every frame even when behind (by default a late tracker skips to the newest frame).
    #[arg(long)]
    no_drop: bool,
    /// Frames to replay (default: all).
    #[arg(long)]
    frames: Option<u32>,
    /// Print only the summary.
    #[arg(long)]
    quiet: bool,
    /// Also write the summary as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// A recorded frame ready to deliver.
struct Recorded {
    index: u32,
    timestamp: f64,
    frame: LiveFrame,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

fn main() -> Result<()> {
    let args = Args::parse();
    rotrack::link();
    if !(args.pace.is_finite() && args.pace >= 0.0) {
        bail!("--pace must be 0 or positive, got {}", args.pace);
    }
    let cfg = PipelineConfig::from_file(&args.config)?;
    let mut source = open_sequence(&args.sequence)?;
    let info = source.info().clone();
    let name = rotrack::pipeline::sequence_name(&args.sequence);
    let ctx = cfg.context(
        &args.sequence,
        &name,
        Some(info.seq_length),
        Some(info.frame_rate),
    );

    // Decode the frames first: the camera driver's job, not the tracker's.
    let limit = args.frames.unwrap_or(u32::MAX);
    let mut recorded = Vec::new();
    let mut first: Option<Frame> = None;
    let load_start = Instant::now();
    while let Some(frame) = source.next_frame(true) {
        let frame = frame?;
        if frame.index > limit {
            break;
        }
        recorded.push(Recorded {
            index: frame.index,
            timestamp: frame.timestamp,
            frame: LiveFrame {
                timestamp: frame.timestamp,
                color: frame.color.clone(),
                depth: frame.depth.clone(),
            },
        });
        first.get_or_insert(frame);
    }
    let Some(first) = first else {
        bail!("{} has no frames", args.sequence.display());
    };
    eprintln!(
        "decoded {} frames of {} in {:.1} s",
        recorded.len(),
        args.sequence.display(),
        load_start.elapsed().as_secs_f64()
    );
    let camera = CameraSetup::of_frame(&first);
    let imu: Vec<ImuSample> = match camera.imu_extrinsics {
        Some(_) => read_imu(&args.sequence.join(IMU_FILE))?,
        None => Vec::new(),
    };
    let offset = camera.imu_extrinsics.map_or(0.0, |e| e.time_offset_s);
    let detections: Option<Vec<Vec<Detection>>> = match &args.detections {
        Some(p) => Some(read_detections(p, Some(info.seq_length))?),
        None => None,
    };

    let mut tracker = LiveTracker::with_context(&cfg, &ctx, camera, info.frame_rate)
        .with_context(|| format!("building {}", args.config.display()))?;
    for c in rotrack::infer::take_choices() {
        eprintln!("{}: backend `{}` for {} ({})", c.at, c.kind, c.model, c.why);
    }

    // Replay: frame i is due at t0 + (t_i - t_1) / pace.
    let t_first = recorded[0].timestamp;
    let due = |r: &Recorded, t0: Instant| -> Instant {
        if args.pace == 0.0 {
            t0
        } else {
            t0 + Duration::from_secs_f64((r.timestamp - t_first) / args.pace)
        }
    };
    let (mut compute_ms, mut e2e_ms, mut trigger_ms) = (Vec::new(), Vec::new(), Vec::new());
    let (mut dropped, mut next_imu) = (0usize, 0usize);
    let t0 = Instant::now();
    let mut i = 0;
    while i < recorded.len() {
        // Skip to the newest frame already due (a camera's latest-frame queue).
        if args.pace > 0.0 && !args.no_drop {
            let now = Instant::now();
            while i + 1 < recorded.len() && due(&recorded[i + 1], t0) <= now {
                i += 1;
                dropped += 1;
            }
        }
        let r = &recorded[i];
        let at = due(r, t0);
        if let Some(wait) = at.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        // The IMU samples that have arrived by this frame (its time in the IMU clock).
        while next_imu < imu.len() && imu[next_imu].t <= r.timestamp + offset {
            tracker.push_imu(imu[next_imu])?;
            next_imu += 1;
        }
        let dets = detections
            .as_ref()
            .map(|d| d.get(r.index as usize - 1).cloned().unwrap_or_default());
        let out = tracker
            .push_frame(r.frame.clone(), dets)
            .with_context(|| format!("frame {}", r.index))?;
        let latency = out.latency.as_secs_f64() * 1e3;
        compute_ms.push(latency);
        if out.stats.segmented {
            trigger_ms.push(latency);
        }
        e2e_ms.push(Instant::now().saturating_duration_since(at).as_secs_f64() * 1e3);
        if !args.quiet {
            let mut line = format!(
                "frame {:>4} t={:.3} {:>6.1} ms{}",
                r.index,
                r.timestamp,
                latency,
                if out.stats.segmented {
                    " [segment]"
                } else {
                    ""
                }
            );
            for t in &out.tracks {
                let b = &t.bbox;
                line += &format!(
                    " | id {} [{:.0},{:.0},{:.0},{:.0}]",
                    t.id, b.x1, b.y1, b.x2, b.y2
                );
                if let Some(p) = t.point {
                    line += &format!(
                        " xyz ({:.2},{:.2},{:.2}) {}",
                        p.xyz[0],
                        p.xyz[1],
                        p.xyz[2],
                        serde_json::to_value(p.source)?.as_str().unwrap_or("?")
                    );
                }
            }
            println!("{line}");
        }
        i += 1;
    }
    let wall = t0.elapsed().as_secs_f64();
    let processed = compute_ms.len();
    let mut c = compute_ms.clone();
    c.sort_by(f64::total_cmp);
    let mut e = e2e_ms.clone();
    e.sort_by(f64::total_cmp);
    let seg = tracker.segment_stats();
    let loc = tracker.locate_stats();
    let summary = serde_json::json!({
        "config": cfg.name,
        "sequence": name,
        "frames": recorded.len(),
        "processed": processed,
        "dropped": dropped,
        "wall_s": wall,
        "processed_per_s": processed as f64 / wall,
        "latency_ms": { "p50": percentile(&c, 0.5), "p99": percentile(&c, 0.99), "max": c.last().copied().unwrap_or(0.0) },
        "trigger_frames": trigger_ms.len(),
        "trigger_latency_max_ms": trigger_ms.iter().copied().fold(0.0, f64::max),
        "end_to_end_ms": { "p50": percentile(&e, 0.5), "p99": percentile(&e, 0.99), "max": e.last().copied().unwrap_or(0.0) },
        "segmentation": seg.map(|s| serde_json::json!({
            "requested": s.requested, "completed": s.completed, "failed": s.failed,
            "superseded": s.superseded, "dropped": s.dropped, "calls": s.calls,
            "lag_frames_mean": s.mean_lag_frames(), "lag_frames_max": s.lag_frames_max,
        })),
        "locate": loc.map(|l| serde_json::json!({
            "triggers": l.triggers, "new_mask": l.new_mask, "held": l.held,
            "segment_failures": l.segment_failures, "segment_errors": l.segment_errors,
        })),
        "motion_failures": tracker.motion_failures(),
    });
    eprintln!(
        "{}: {processed} of {} frames in {wall:.1} s ({:.1} processed/s, {dropped} dropped); \
         latency p50 {:.1} / p99 {:.1} / max {:.1} ms (end to end p99 {:.1} ms; {} frames \
         sent requests to the segmenter, the slowest in {:.1} ms)",
        name,
        recorded.len(),
        processed as f64 / wall,
        percentile(&c, 0.5),
        percentile(&c, 0.99),
        c.last().copied().unwrap_or(0.0),
        percentile(&e, 0.99),
        trigger_ms.len(),
        trigger_ms.iter().copied().fold(0.0, f64::max),
    );
    if let Some(s) = seg {
        eprintln!(
            "segmentation: {} requested, {} completed, {} failed, {} superseded, {} dropped; \
             {} worker calls; lag from trigger to applied mask {:.1} frames mean, {} max",
            s.requested,
            s.completed,
            s.failed,
            s.superseded,
            s.dropped,
            s.calls,
            s.mean_lag_frames(),
            s.lag_frames_max
        );
    }
    if let Some(p) = &args.json {
        std::fs::write(p, serde_json::to_string_pretty(&summary)? + "\n")
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
