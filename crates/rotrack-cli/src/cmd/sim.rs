//! `rotrack sim`: generate a synthetic RGB-D + IMU sequence with ground truth.

use std::path::PathBuf;

use anyhow::Context;
use rotrack::core::fs::RolePath;
use rotrack_sim::{generate, Options};

/// Arguments of `rotrack sim`.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (e.g. `configs/sim/shaky.toml`), or the name of a built-in scenario
    /// (`walk`, `shaky`, `occlusion`, `crowd`).
    #[arg(long)]
    pub scenario: String,
    /// Random seed: the same scenario, seed and frame count give the same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output sequence folder (created with its missing parents); a scenario file may not lie in
    /// it, nor be `<out>.mcap` / `<out>.bag`.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of frames (overrides the scenario's `frames`).
    #[arg(long)]
    pub frames: Option<u32>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write the sensor streams as a recording beside the folder: `mcap` (ROS 2, the topics
    /// of a RealSense robot; opens in Foxglove) or `bag` (ROS 1) at `<out>.mcap` / `<out>.bag`.
    /// The folder keeps det/ and gt/, which `run` finds for the recording by its name.
    #[arg(long, default_value = "folder", value_parser = ["folder", "mcap", "bag"])]
    pub format: String,
    /// With `--format mcap|bag`: colour as JPEG at this quality instead of raw rgb8.
    #[arg(long, value_name = "QUALITY")]
    pub jpeg: Option<u8>,
    /// With `--format mcap`: chunk compression.
    #[arg(long, default_value = "lz4", value_parser = ["none", "lz4", "zstd"])]
    pub compression: String,
}

/// Generates the sequence and prints a summary.
pub fn run(args: Args) -> anyhow::Result<()> {
    // The scenario file (when a path) may not be a file the sequence replaces.
    let scenario_path = std::path::Path::new(&args.scenario);
    if scenario_path.is_file() {
        let mut outputs: Vec<RolePath> = rotrack::core::fs::files_under(&args.out, 6, &|rel| {
            format!("--out file {}", rel.display())
        });
        for ext in [".mcap", ".bag"] {
            let mut rec = args.out.clone().into_os_string();
            rec.push(ext);
            outputs.push(RolePath::new("the recording", PathBuf::from(rec)));
        }
        crate::guard::check(&[RolePath::new("the scenario", scenario_path)], &outputs)?;
    }
    let scenario = rotrack_sim::load_scenario(&args.scenario)?;
    let opts = Options {
        frames: args.frames,
        progress: !args.quiet,
    };
    let s = generate(&scenario, args.seed, &args.out, &opts)
        .with_context(|| format!("generating {} into {}", args.scenario, args.out.display()))?;
    outln!(
        "wrote {} frames to {} in {:.1} s ({:.0} frames/s): {} gt boxes (mean visibility {:.2}), {} detections, {} IMU samples",
        s.frames,
        s.dir.display(),
        s.seconds,
        s.frames as f64 / s.seconds.max(1e-9),
        s.gt_boxes,
        s.mean_visibility,
        s.detections,
        s.imu_samples
    )?;
    let format = match args.format.as_str() {
        "mcap" => rotrack::io::recording::RecordingFormat::Mcap,
        "bag" => rotrack::io::recording::RecordingFormat::Bag,
        _ => return Ok(()),
    };
    let mut rec = args.out.clone().into_os_string();
    rec.push(if args.format == "mcap" {
        ".mcap"
    } else {
        ".bag"
    });
    let rec = PathBuf::from(rec);
    let mut src = rotrack::io::open_sequence(&args.out)?;
    let w = rotrack::io::recording::write_recording(
        src.as_mut(),
        &rec,
        &rotrack::io::recording::WriteOptions {
            format,
            jpeg_quality: args.jpeg,
            compression: super::chunk_compression(&args.compression),
        },
        &mut |_| {},
    )
    .with_context(|| format!("writing {}", rec.display()))?;
    outln!(
        "wrote {} ({} frames, {} IMU samples, {:.1} MB)",
        rec.display(),
        w.frames,
        w.imu_samples,
        w.bytes as f64 / 1e6
    )?;
    Ok(())
}
