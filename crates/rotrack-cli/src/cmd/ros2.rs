//! `rotrack ros2`: the tracker as a ROS 2 node (RustDDS; no ROS installation), and
//! `rotrack ros2 play`, which publishes a recording's topics for it.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use rotrack::pipeline::PipelineConfig;
use rotrack_ros2::{NodeOptions, PlayOptions, StopReason, TopicNames};

/// The node, or `play`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
    #[command(flatten)]
    node: NodeArgs,
}

#[derive(clap::Subcommand, Debug)]
enum Sub {
    /// Publish a recording's topics (names and types as recorded, at their pace), as `ros2 bag
    /// play` does; a sequence folder is converted to MCAP first.
    Play(PlayArgs),
}

/// The node's flags.
#[derive(clap::Args, Debug)]
struct NodeArgs {
    /// The tracker config (e.g. `configs/rotrack-full.toml`); its `[source]` table may name topics,
    /// `imu_rotation` and `time_offset_s` as for recordings.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The node's name: outputs are `~/tracks`, `~/points`, `~/markers`.
    #[arg(long, default_value = "rotrack")]
    node_name: String,
    /// The node's namespace.
    #[arg(long, default_value = "/")]
    namespace: String,
    /// Colour `sensor_msgs/Image` topic (its `/compressed` sibling is read too) [default: the
    /// realsense-ros names, `/camera/color/image_raw` and `/camera/camera/color/image_raw`].
    #[arg(long, value_name = "TOPIC")]
    color_topic: Option<String>,
    /// Depth aligned to colour (16UC1 mm or 32FC1 m) [default:
    /// `/camera/aligned_depth_to_color/image_raw` and the `/camera/camera` form].
    #[arg(long, value_name = "TOPIC")]
    depth_topic: Option<String>,
    /// Colour `sensor_msgs/CameraInfo` [default: the colour topic's sibling `camera_info`].
    #[arg(long, value_name = "TOPIC")]
    camera_info_topic: Option<String>,
    /// `sensor_msgs/Imu` with gyro and accelerometer [default: `/camera/imu`].
    #[arg(long, value_name = "TOPIC")]
    imu_topic: Option<String>,
    /// Gyro-only `sensor_msgs/Imu` [default: `/camera/gyro/sample`].
    #[arg(long, value_name = "TOPIC")]
    gyro_topic: Option<String>,
    /// Accelerometer-only `sensor_msgs/Imu` [default: `/camera/accel/sample`].
    #[arg(long, value_name = "TOPIC")]
    accel_topic: Option<String>,
    /// Static transforms (the IMU-to-camera rotation).
    #[arg(long, value_name = "TOPIC", default_value = "/tf_static")]
    tf_topic: String,
    /// Take detections from another node's `vision_msgs/Detection2DArray` (matched to frames by
    /// stamp) instead of running the config's detector; use with `[detector] kind = "external"`.
    #[arg(long, value_name = "TOPIC")]
    detections_topic: Option<String>,
    /// ROS-style remapping of a resolved name, `from:=to` (repeatable).
    #[arg(long = "remap", short = 'r', value_name = "FROM:=TO")]
    remaps: Vec<String>,
    /// The camera's frame rate [default: measured from the first stamps].
    #[arg(long)]
    frame_rate: Option<f64>,
    /// Reliable subscriptions and every frame tracked in order (tests, batch replays); without it
    /// subscriptions are best effort and a late tracker takes the newest frame.
    #[arg(long)]
    no_drop: bool,
    /// Exit after this many frames.
    #[arg(long)]
    max_frames: Option<u64>,
    /// Exit when no colour frame came for this many seconds (after the first).
    #[arg(long, value_name = "SECS")]
    idle_exit: Option<f64>,
    /// Longest a frame waits for its depth, IMU window and detections, in seconds [default: 0.2,
    /// 2 with --no-drop].
    #[arg(long, value_name = "SECS")]
    wait: Option<f64>,
    /// Log the counts every this many seconds.
    #[arg(long, value_name = "SECS", default_value_t = 10.0)]
    stats_every: f64,
    /// Also publish `~/image_annotated` (`sensor_msgs/Image` rgb8: boxes, ids, scores, points and
    /// tails as `rotrack draw` draws them); off by default (it costs a copy and a drawing per
    /// frame).
    #[arg(long)]
    annotated: bool,
    /// Write the counts (frames in, processed, dropped, malformed by topic and kind, latency) as
    /// JSON here at exit.
    #[arg(long, value_name = "PATH")]
    stats: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
struct PlayArgs {
    /// The recording (`.mcap`, `.bag`) or a sequence folder.
    input: PathBuf,
    /// Speed: 1 real time, 2 twice as fast, 0 as fast as possible.
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// A MOTChallenge detections file published with the colour frames as
    /// `vision_msgs/Detection2DArray` (frame i with the i-th colour image) [default: the
    /// sequence's `det/det.txt` is not used unless named].
    #[arg(long, value_name = "DET_TXT")]
    detections: Option<PathBuf>,
    /// Where the detections go.
    #[arg(long, value_name = "TOPIC", default_value = "/detections")]
    detections_topic: String,
    /// Wait up to this many seconds for every topic to have a subscriber before starting (topics
    /// still without one are named).
    #[arg(long, value_name = "SECS", default_value_t = 2.0)]
    wait_subscribers: f64,
    /// Only these topics (repeatable; all when absent).
    #[arg(long = "topic", value_name = "TOPIC")]
    topics: Vec<String>,
}

fn secs(flag: &str, v: f64) -> anyhow::Result<Duration> {
    if !(v.is_finite() && (0.0..1e6).contains(&v)) {
        anyhow::bail!("{flag} must be a number of seconds >= 0, got {v}");
    }
    Ok(Duration::from_secs_f64(v))
}

/// Runs the node or the player.
pub fn run(args: Args) -> anyhow::Result<()> {
    let stop = crate::interrupt::install();
    match args.command {
        Some(Sub::Play(p)) => play(p, stop),
        None => node(args.node, stop),
    }
}

fn node(a: NodeArgs, stop: &'static std::sync::atomic::AtomicBool) -> anyhow::Result<()> {
    let Some(config) = &a.config else {
        anyhow::bail!(
            "`rotrack ros2` needs --config <tracker.toml> (or `rotrack ros2 play <recording>`)"
        );
    };
    let cfg = PipelineConfig::from_file(config)
        .with_context(|| format!("reading {}", config.display()))?;
    // The counts file may not be the config or a file of its base chain.
    if let Some(p) = &a.stats {
        crate::guard::check(
            &crate::guard::config_inputs(config),
            &[rotrack::core::fs::RolePath::new("--stats", p)],
        )?;
    }
    if let Some(r) = a.frame_rate {
        if !(r.is_finite() && r > 0.0 && r <= 1000.0) {
            anyhow::bail!("--frame-rate must be in (0, 1000], got {r}");
        }
    }
    let mut o = NodeOptions::new(cfg);
    o.node_name = a.node_name;
    o.namespace = a.namespace;
    o.topics = TopicNames {
        color: a.color_topic,
        depth: a.depth_topic,
        camera_info: a.camera_info_topic,
        imu: a.imu_topic,
        gyro: a.gyro_topic,
        accel: a.accel_topic,
        tf_static: Some(a.tf_topic),
        detections: a.detections_topic,
    };
    o.remaps = a.remaps;
    o.frame_rate = a.frame_rate;
    o.no_drop = a.no_drop;
    o.annotated = a.annotated;
    o.max_frames = a.max_frames;
    o.idle_exit = a.idle_exit.map(|s| secs("--idle-exit", s)).transpose()?;
    o.wait = a.wait.map(|s| secs("--wait", s)).transpose()?;
    o.stats_every = secs("--stats-every", a.stats_every)?.max(Duration::from_millis(100));
    let (stats, reason) = rotrack_ros2::run_node(&o, stop)
        .with_context(|| format!("node with {}", config.display()))?;
    eprintln!("rotrack ros2: {}", stats.line());
    if let Some(p) = &a.stats {
        let text = serde_json::to_string_pretty(&stats)?;
        std::fs::write(p, text + "\n").with_context(|| format!("writing {}", p.display()))?;
    }
    if reason == StopReason::Stopped {
        return Err(crate::interrupt::Interrupted(format!(
            "the node stopped after {} frames",
            stats.processed
        ))
        .into());
    }
    Ok(())
}

fn play(p: PlayArgs, stop: &'static std::sync::atomic::AtomicBool) -> anyhow::Result<()> {
    if !(p.rate.is_finite() && p.rate >= 0.0) {
        anyhow::bail!("--rate must be 0 or positive, got {}", p.rate);
    }
    // A sequence folder (or anything else `run` reads) becomes an MCAP in a temporary folder.
    let mut _tmp = None;
    let recording = if rotrack::io::recording::recording_file(&p.input).is_some() {
        p.input.clone()
    } else {
        let dir = tempfile::tempdir().context("creating a temporary folder")?;
        let out = dir.path().join("play.mcap");
        let mut src = rotrack::io::open_sequence(&p.input)
            .with_context(|| format!("opening {}", p.input.display()))?;
        let opts = rotrack::io::recording::WriteOptions {
            format: rotrack::io::recording::RecordingFormat::Mcap,
            jpeg_quality: None,
            compression: rotrack::io::recording::ChunkCompression::None,
        };
        rotrack::io::recording::write_recording(src.as_mut(), &out, &opts, &mut |_| {})
            .with_context(|| format!("converting {} to MCAP", p.input.display()))?;
        _tmp = Some(dir);
        out
    };
    let o = PlayOptions {
        recording,
        rate: p.rate,
        detections: p.detections,
        detections_topic: p.detections_topic,
        wait_subscribers: secs("--wait-subscribers", p.wait_subscribers)?,
        topics: p.topics,
    };
    let s =
        rotrack_ros2::play(&o, stop).with_context(|| format!("playing {}", p.input.display()))?;
    eprintln!(
        "rotrack ros2 play: {} messages ({} frames) on {} topics in {:.1} s{}",
        s.messages,
        s.frames,
        s.topics.len(),
        s.seconds,
        if s.skipped.is_empty() {
            String::new()
        } else {
            format!("; skipped {}", s.skipped.join(", "))
        }
    );
    if !s.unmatched.is_empty() {
        tracing::warn!(
            "no subscriber on {} when publishing began (waited up to --wait-subscribers {} s; one that matched later missed the first messages)",
            s.unmatched.join(", "),
            p.wait_subscribers
        );
    }
    if !s.unacknowledged.is_empty() {
        tracing::warn!(
            "reliable subscribers had not acknowledged every message within 5 s on {}",
            s.unacknowledged.join(", ")
        );
    }
    if stop.load(std::sync::atomic::Ordering::SeqCst) {
        return Err(crate::interrupt::Interrupted("play stopped".into()).into());
    }
    Ok(())
}
