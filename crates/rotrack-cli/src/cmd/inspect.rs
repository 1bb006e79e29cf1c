//! `rotrack inspect`: what a sequence or recording holds, and what a tracker would use of it.

use std::path::PathBuf;

use rotrack::io::recording::{
    index_recording, ns_to_s, open_container, recording_file, topic_stats, RecordingIndex,
};
use rotrack::io::{open_sequence_with, FrameSource};

/// Arguments of `rotrack inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// A recording (`.mcap`, ROS 2 bag folder, ROS 1 `.bag`) or a sequence folder.
    pub path: PathBuf,
    #[command(flatten)]
    pub topics: super::TopicArgs,
}

fn secs(ns: i64) -> String {
    format!("{:.3}", ns_to_s(ns))
}

/// Prints the report.
pub fn run(args: Args) -> anyhow::Result<()> {
    let Some(file) = recording_file(&args.path) else {
        return inspect_folder(&args);
    };
    let c = open_container(&file)?;
    let stats = topic_stats(c.as_ref())?;
    let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    outln!(
        "File:      {} ({}, {:.1} MB)",
        file.display(),
        c.format(),
        bytes as f64 / 1e6
    )?;
    let span = stats
        .iter()
        .filter_map(|s| s.span_ns)
        .fold(None, |acc: Option<(i64, i64)>, (a, b)| {
            Some(acc.map_or((a, b), |(x, y)| (x.min(a), y.max(b))))
        });
    if let Some((a, b)) = span {
        outln!(
            "Span:      {} s  ({} .. {} s since the epoch)",
            format_args!("{:.3}", ns_to_s(b - a)),
            secs(a),
            secs(b)
        )?;
    }
    outln!(
        "Messages:  {}",
        stats.iter().map(|s| s.messages).sum::<u64>()
    )?;
    outln!("Topics:")?;
    let w = stats.iter().map(|s| s.topic.name.len()).max().unwrap_or(5);
    for s in &stats {
        let rate = s
            .rate_hz()
            .map_or_else(|| "      -".to_string(), |r| format!("{r:7.1}"));
        let mut extra = String::new();
        if let Some((iw, ih, enc)) = &s.image {
            extra = format!("  {iw}x{ih} {enc}");
        }
        if s.topic.serialization.is_none() {
            extra.push_str(&format!("  ({} encoding: not read)", s.topic.encoding));
        }
        if s.non_monotonic > 0 {
            extra.push_str(&format!("  {} stamps out of order", s.non_monotonic));
        }
        outln!(
            "  {:<w$}  {:<28} {:>7} msgs {} Hz{}{}",
            s.topic.name,
            s.topic.msg_type,
            s.messages,
            rate,
            if s.header_stamps { "" } else { " (log time)" },
            extra,
        )?;
    }
    let opts = args.topics.apply(Default::default());
    outln!("Tracker input:")?;
    match index_recording(c.as_ref(), &opts) {
        Ok(ix) => {
            report_index(&ix)?;
            let ready = ix.imu_extrinsics.is_some() && ix.intrinsics.is_some();
            report_detections(
                &rotrack::io::recording::companion_dir(&args.path),
                ready,
                ix.depth_size.is_some(),
            )?;
        }
        Err(e) => outln!("  cannot be tracked as it is: {e}")?,
    }
    Ok(())
}

/// Whether `det/det.txt` is beside the sequence (the configs reading detections from a file need
/// it), and which shipped configs fit.
fn report_detections(seq_dir: &std::path::Path, imu: bool, depth: bool) -> anyhow::Result<()> {
    let det = seq_dir.join("det/det.txt");
    if det.is_file() {
        let rows = std::fs::read_to_string(&det)
            .map(|t| t.lines().filter(|l| !l.trim().is_empty()).count())
            .unwrap_or(0);
        outln!(
            "  detections   {} ({rows} rows): configs with detector kind `motfile` (configs/*.toml) read them",
            det.display()
        )?;
    } else {
        let fits = match (imu, depth) {
            (true, true) => "configs/recording/yolox-imu.toml, yolox-gyroflow.toml, full.toml (or yolox-sof.toml)",
            (true, false) => "configs/recording/yolox-sof.toml (3D points need depth)",
            _ => "configs/recording/yolox-sof.toml",
        };
        outln!(
            "  detections   none ({} not found): use a config with a detector: {fits}",
            det.display()
        )?;
    }
    Ok(())
}

fn report_index(ix: &RecordingIndex) -> anyhow::Result<()> {
    let name = |i: usize| ix.topics[i].name.clone();
    let opt = |i: Option<usize>| i.map_or_else(|| "none".to_string(), name);
    let sel = &ix.selection;
    outln!(
        "  colour       {}  ({}x{} {}), {} frames over {:.2} s ({:.1} frames/s)",
        name(sel.color),
        ix.color_size.0,
        ix.color_size.1,
        ix.color_encoding,
        ix.frames.len(),
        ix.camera_span.1 - ix.camera_span.0,
        if ix.camera_span.1 > 0.0 {
            (ix.frames.len().max(1) - 1) as f64 / (ix.camera_span.1 - ix.camera_span.0)
        } else {
            0.0
        }
    )?;
    let depth_how = match (&sel.depth, &ix.depth_alignment) {
        (None, _) => String::new(),
        (Some(_), Some(_)) => " (not aligned: aligned to colour on reading)".into(),
        (Some(_), None) => " (aligned to colour)".into(),
    };
    outln!(
        "  depth        {}{}{}",
        opt(sel.depth),
        ix.depth_encoding
            .as_ref()
            .map(|e| format!(" {e}"))
            .unwrap_or_default(),
        depth_how
    )?;
    if ix.frames_without_depth > 0 {
        outln!(
            "               {} colour frames have no depth image near them and are skipped",
            ix.frames_without_depth
        )?;
    }
    let imu = match (sel.imu, sel.gyro, sel.accel) {
        (Some(i), _, _) => name(i),
        (None, Some(g), a) => format!("gyro {} + accel {}", name(g), opt(a)),
        _ => "none".into(),
    };
    outln!("  IMU          {imu}  ({} samples)", ix.imu.len())?;
    outln!(
        "  camera_info  {}{}",
        opt(sel.color_info),
        match (&ix.intrinsics, ix.distortion.is_none()) {
            (Some(k), true) => format!(
                "  fx {:.1} fy {:.1} cx {:.1} cy {:.1}, no distortion",
                k.fx, k.fy, k.cx, k.cy
            ),
            (Some(k), false) => format!(
                "  fx {:.1} fy {:.1} cx {:.1} cy {:.1}, {:?} (undistorted on reading)",
                k.fx, k.fy, k.cx, k.cy, ix.distortion
            ),
            (None, _) => String::new(),
        }
    )?;
    if let Some(e) = &ix.imu_extrinsics {
        outln!("  IMU to colour rotation {:?}", e.imu_to_camera)?;
    }
    let mut missing = Vec::new();
    if ix.imu_extrinsics.is_none() {
        missing.push("RMC (motion kind = \"imu\") needs an IMU topic");
    }
    if sel.depth.is_none() {
        missing.push("3D target points ([locate]) need a depth topic");
    }
    if ix.intrinsics.is_none() {
        missing.push("RMC and 3D points need the colour camera_info");
    }
    if missing.is_empty() {
        outln!("  ready for RMC and 3D target points")?;
    }
    for m in missing {
        outln!("  missing: {m}")?;
    }
    Ok(())
}

fn inspect_folder(args: &Args) -> anyhow::Result<()> {
    let opts = args.topics.apply(Default::default());
    let mut src: Box<dyn FrameSource> = open_sequence_with(&args.path, &opts)?;
    let info = src.info().clone();
    outln!(
        "{}    {} ({} frames, {}x{}, {:.2} frames/s)",
        if args.path.is_file() {
            "Video: "
        } else {
            "Folder:"
        },
        args.path.display(),
        info.seq_length,
        info.im_width,
        info.im_height,
        info.frame_rate
    )?;
    if let Some(f) = src.next_frame(false) {
        let f = f?;
        outln!(
            "  depth {}, intrinsics {}, IMU {}",
            if f.depth.is_some() { "yes" } else { "no" },
            if f.intrinsics.is_some() { "yes" } else { "no" },
            if f.imu_extrinsics.is_some() {
                "yes"
            } else {
                "no"
            },
        )?;
        report_detections(
            src.dir(),
            f.imu_extrinsics.is_some() && f.intrinsics.is_some(),
            f.depth.is_some(),
        )?;
    }
    Ok(())
}
