//! `rotrack run`: one config on one sequence.

use std::path::PathBuf;

use anyhow::Context;
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};

/// Arguments of `rotrack run`.
#[derive(clap::Args)]
pub struct Args {
    /// Tracker config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Sequence: a folder (MOTChallenge, RGB-D + IMU, EuRoC, TUM RGB-D) or a recording
    /// (`.mcap`, ROS 2 bag folder, ROS 1 `.bag`).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Results file to write (MOTChallenge format).
    #[arg(long)]
    pub out: PathBuf,
    /// Override the sequence's frame rate (the reference outputs use 30).
    #[arg(long)]
    pub frame_rate: Option<f64>,
    /// Where to write the 3D target points (CSV) when the config locates targets
    /// (default: beside the results, `<out stem>.points.csv`).
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// Where to write the segmentation masks (CSV, for `rotrack draw --masks`) when the run
    /// segmented (default: beside the results, `<out stem>.masks.csv`).
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Also write the run as an MCAP file that Foxglove opens: colour frames, 2D annotations,
    /// 3D target points in the camera frame, and each frame's warp (JSON-encoded Foxglove schemas).
    #[arg(long, value_name = "FILE.mcap")]
    pub viz: Option<PathBuf>,
    #[command(flatten)]
    pub topics: super::TopicArgs,
}

/// Runs the config and writes the results.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut cfg = PipelineConfig::from_file(&args.config)?;
    cfg.input = args.topics.apply(cfg.input);
    let out = run_sequence(
        &cfg,
        &args.sequence,
        &RunOptions {
            frame_rate: args.frame_rate,
            keep_warps: args.viz.is_some(),
        },
    )
    .with_context(|| {
        format!(
            "running {} on {}",
            args.config.display(),
            args.sequence.display()
        )
    })?;
    rotrack::io::write_results(&args.out, &out.tracks)?;
    let points_path = out.locate.map(|_| {
        args.points
            .clone()
            .unwrap_or_else(|| args.out.with_extension("points.csv"))
    });
    if let Some(p) = &points_path {
        rotrack::locate::write_points_csv(p, &out.tracks)?;
    }
    let masks_path = (!out.masks.is_empty()).then(|| {
        args.masks
            .clone()
            .unwrap_or_else(|| args.out.with_extension("masks.csv"))
    });
    if let Some(p) = &masks_path {
        rotrack::locate::write_masks_csv(p, &out.masks)?;
    }
    let viz = match &args.viz {
        None => None,
        Some(v) => {
            // The sequence is read again for its colour images.
            let mut source = rotrack::io::open_sequence_with(&args.sequence, &cfg.input)?;
            let counts = rotrack_viz::write_run(
                v,
                source.as_mut(),
                &out.tracks,
                &out.masks,
                &out.warps,
                rotrack::io::recording::ChunkCompression::Lz4,
            )
            .with_context(|| format!("writing {}", v.display()))?;
            Some((v, counts))
        }
    };
    let t = out.timings;
    let track_s = t.track.as_secs_f64();
    outln!(
        "{}: {} frames, {} track rows -> {}",
        out.sequence,
        out.frames,
        out.tracks.len(),
        args.out.display()
    )?;
    outln!(
        "  detector {:.3} ms/frame, motion {:.3} ms/frame, tracker {:.4} ms/frame ({:.0} frames/s)",
        t.ms_per_frame(t.detect),
        t.ms_per_frame(t.motion),
        t.ms_per_frame(t.track),
        if track_s > 0.0 {
            out.frames as f64 / track_s
        } else {
            f64::INFINITY
        }
    )?;
    if let (Some(p), Some(l)) = (&points_path, &out.locate) {
        outln!(
            "  3D points -> {} ({} triggers, segmenter on {} of {} frames, {:.3} ms/frame)",
            p.display(),
            l.triggers,
            l.segmenter_calls,
            l.frames,
            t.ms_per_frame(t.locate)
        )?;
    }
    if let Some(p) = &masks_path {
        outln!("  {} masks -> {}", out.masks.len(), p.display())?;
    }
    if let Some(s) = &out.segments {
        outln!(
            "  segmentation on its worker: {} requested, {} completed, {} failed, {} superseded, \
             {} dropped; mask applied {:.1} frames after its trigger on average ({} at most)",
            s.requested,
            s.completed,
            s.failed,
            s.superseded,
            s.dropped,
            s.mean_lag_frames(),
            s.lag_frames_max
        )?;
    }
    if let Some((v, counts)) = &viz {
        let n: u64 = counts.messages.values().sum();
        outln!(
            "  Foxglove MCAP -> {} ({} frames, {n} messages)",
            v.display(),
            counts.frames
        )?;
    }
    for c in rotrack::infer::take_choices() {
        outln!(
            "  {}: `{}` backend ({}) for {}",
            c.at,
            c.kind,
            c.why,
            c.model
        )?;
    }
    if out.motion_failures > 0 {
        outln!(
            "  motion compensation fell back to identity on {} frames",
            out.motion_failures
        )?;
    }
    Ok(())
}
