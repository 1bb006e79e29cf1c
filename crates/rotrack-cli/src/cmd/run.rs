//! `rotrack run`: one config on one sequence.

use std::path::PathBuf;

use anyhow::Context;
use rotrack::core::fs::RolePath;
use rotrack::io::ResultsWriter;
use rotrack::locate::PointsWriter;
use rotrack::pipeline::{run_sequence_streaming, PipelineConfig, RunOptions};

/// Arguments of `rotrack run`.
#[derive(clap::Args)]
pub struct Args {
    /// Tracker config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Sequence: a folder (MOTChallenge, RGB-D + IMU, EuRoC, TUM RGB-D, or plain images with
    /// `--frame-rate`), a recording (`.mcap`, ROS 2 bag folder, ROS 1 `.bag`) or an H.264 video
    /// (`.mp4`, `.m4v`, `.mov`, `.mkv`).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Results file to write (MOTChallenge format); missing folders are created. It, the points,
    /// masks and viz files may not be any input (the config, its base chain, a sequence file).
    #[arg(long)]
    pub out: PathBuf,
    /// Where to write the 3D target points (CSV) when the config locates targets
    /// (default: beside the results, `<out stem>.points.csv`).
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// Where to write each frame's time (CSV `frame,time_s,stamp_ns`: seconds as the tracker saw
    /// them, and the source's absolute stamp in nanoseconds where it has one, e.g. a recording's
    /// header stamps; default: beside the results, `<out stem>.times.csv`).
    #[arg(long)]
    pub times: Option<PathBuf>,
    /// Where to write the segmentation masks (CSV, for `rotrack draw --masks`) when the run
    /// segmented (default: beside the results, `<out stem>.masks.csv`).
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Also write the run as an MCAP file that Foxglove opens: colour frames, 2D annotations,
    /// 3D target points in the camera frame, and each frame's warp (JSON-encoded Foxglove schemas).
    #[arg(long, value_name = "FILE.mcap")]
    pub viz: Option<PathBuf>,
    /// Keep `[segmenter] run = "async"` (without `lag_frames`) as it runs live: each mask applied
    /// when the worker returns it, which depends on this machine's speed. By default a recorded
    /// sequence is a batch job: the segmenter runs in the step, every request is served and the
    /// run is reproducible.
    #[arg(long)]
    pub live_segmentation: bool,
    /// Print nothing but errors (no progress, no summary).
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub topics: super::TopicArgs,
}

/// Runs the config and writes the results as frames finish (memory flat in the sequence length).
/// The results and points files appear under their names when the run ends; on Ctrl-C the run
/// stops after the frame in progress and both hold the frames done so far; SIGTERM does the same.
/// No output may be one of the run's inputs: that is refused before anything is written.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut cfg = PipelineConfig::from_file(&args.config)?;
    cfg.input = args.topics.apply(cfg.input);
    // What `rotrack check` refuses, refused before anything is written.
    cfg.check()?;
    let points_path = cfg.locates().then(|| {
        args.points
            .clone()
            .unwrap_or_else(|| args.out.with_extension("points.csv"))
    });
    let masks_out = args
        .masks
        .clone()
        .unwrap_or_else(|| args.out.with_extension("masks.csv"));
    let times_out = args
        .times
        .clone()
        .unwrap_or_else(|| args.out.with_extension("times.csv"));
    // No output may be an input (or another output): checked before anything is written.
    let mut inputs = crate::guard::config_inputs(&args.config);
    inputs.extend(crate::guard::sequence_inputs(&args.sequence));
    let mut outputs = vec![RolePath::new("--out results", &args.out)];
    if let Some(p) = points_path.as_ref().or(args.points.as_ref()) {
        outputs.push(RolePath::new("--points", p));
    }
    outputs.push(RolePath::new("--masks", &masks_out));
    outputs.push(RolePath::new("--times", &times_out));
    if let Some(v) = &args.viz {
        outputs.push(RolePath::new("--viz", v));
    }
    crate::guard::check(&inputs, &outputs)?;
    let mut results = ResultsWriter::create(&args.out)?;
    let mut points = points_path
        .as_deref()
        .map(PointsWriter::create)
        .transpose()?;
    // The Foxglove file needs every row at the end (it reads the sequence again for its images);
    // without `--viz` nothing is kept and memory stays flat.
    let mut kept = Vec::new();
    let keep_rows = args.viz.is_some();
    let stop = crate::interrupt::install();
    // Frames done and their rate, on a terminal (indicatif draws nothing into a pipe or file).
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new_spinner().with_style(
            indicatif::ProgressStyle::with_template("run {spinner} {pos} frames ({per_sec})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        )
    };
    let wall = std::time::Instant::now();
    let out = run_sequence_streaming(
        &cfg,
        &args.sequence,
        &RunOptions {
            frame_rate: args.topics.frame_rate,
            keep_warps: args.viz.is_some(),
            live_segmentation: args.live_segmentation,
        },
        Some(stop),
        &mut |rows| {
            bar.inc(1);
            if keep_rows {
                kept.extend_from_slice(rows);
            }
            results.write(rows)?;
            if let Some(p) = points.as_mut() {
                p.write(rows)?;
            }
            Ok(())
        },
    )
    .with_context(|| {
        format!(
            "running {} on {}",
            args.config.display(),
            args.sequence.display()
        )
    })?;
    let wall_s = wall.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let rows = results.rows();
    results.commit()?;
    if let Some(p) = points {
        p.commit()?;
    }
    write_times(&times_out, &out.times, out.time_origin_ns)?;
    let interrupted = stop.load(std::sync::atomic::Ordering::SeqCst);
    let masks_path = (!out.masks.is_empty()).then_some(masks_out);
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
                &kept,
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
    if args.quiet {
        // The summary is what --quiet leaves out; the backend choices went to the log.
        let _ = rotrack::infer::take_choices();
    } else {
        outln!(
            "{}: {} frames, {} track rows -> {}",
            out.sequence,
            out.frames,
            rows,
            args.out.display()
        )?;
        outln!(
        "  end to end {:.1} frames/s ({:.1} ms/frame: reading, decoding and every stage), {} frames in {:.2} s",
        if wall_s > 0.0 { out.frames as f64 / wall_s } else { f64::INFINITY },
        if out.frames > 0 { wall_s * 1e3 / out.frames as f64 } else { 0.0 },
        out.frames,
        wall_s
    )?;
        outln!(
        "  detector {:.3} ms/frame, motion {:.3} ms/frame, tracker (association and Kalman) {:.4} ms/frame ({:.0} frames/s)",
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
        if let Some(s) = &out.motion_summary {
            outln!("  motion: {s}")?;
        }
        if out.motion_failures > 0 {
            outln!(
                "  motion compensation fell back to identity on {} frames",
                out.motion_failures
            )?;
        }
    }
    if interrupted {
        return Err(crate::interrupt::Interrupted(format!(
            "stopped after frame {}; {} holds frames 1 to {0}",
            out.frames,
            args.out.display()
        ))
        .into());
    }
    Ok(())
}

/// Writes `frame,time_s,stamp_ns` for each processed frame (frames are numbered from 1 in order);
/// `stamp_ns` is empty where the source has no absolute times.
fn write_times(
    path: &std::path::Path,
    times: &[f64],
    origin_ns: Option<i64>,
) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let mut text = String::from("frame,time_s,stamp_ns\n");
    for (i, t) in times.iter().enumerate() {
        let stamp = origin_ns
            .map(|o| rotrack::io::stamp_ns(o, *t))
            .map_or(String::new(), |s| s.to_string());
        let _ = writeln!(text, "{},{t:.9},{stamp}", i + 1);
    }
    rotrack::io::write_atomic_bytes(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
