//! `rotrack convert`: any sequence or recording into the folder format, an MCAP or a ROS 1 bag.

use std::path::PathBuf;

use anyhow::Context;
use rotrack::core::fs::RolePath;
use rotrack::io::open_sequence_with;
use rotrack::io::recording::{
    write_folder, write_recording, RecordingFormat, WriteOptions, WriteSummary,
};

/// Arguments of `rotrack convert`.
#[derive(clap::Args)]
pub struct Args {
    /// The input: a recording (`.mcap`, ROS 2 bag folder, `.bag`) or a sequence folder.
    pub input: PathBuf,
    /// The output: `<name>.mcap`, `<name>.bag`, or a folder (the RGB-D + IMU format) that must not
    /// exist (created with its missing parents; a recording's folder must exist). It may not be
    /// the input or one of its files.
    pub output: PathBuf,
    /// Write colour as JPEG at this quality (MCAP and bag outputs) instead of raw rgb8.
    #[arg(long, value_name = "QUALITY")]
    pub jpeg: Option<u8>,
    /// MCAP chunk compression.
    #[arg(long, default_value = "lz4", value_parser = ["none", "lz4", "zstd"])]
    pub compression: String,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub topics: super::TopicArgs,
}

/// Converts and prints what was written.
pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = args.topics.apply(Default::default());
    crate::guard::check(
        &crate::guard::sequence_inputs(&args.input),
        &[RolePath::new(
            if RecordingFormat::from_path(&args.output).is_some() {
                "the converted recording"
            } else {
                "the converted folder"
            },
            &args.output,
        )],
    )?;
    let mut src = open_sequence_with(&args.input, &opts)
        .with_context(|| format!("opening {}", args.input.display()))?;
    let n = src.info().seq_length as u64;
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(n).with_style(
            indicatif::ProgressStyle::with_template(
                "convert [{bar:40}] {pos}/{len} frames ({per_sec}, eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        )
    };
    let start = std::time::Instant::now();
    let mut progress = |k: u32| bar.set_position(k as u64);
    let s = match RecordingFormat::from_path(&args.output) {
        Some(format) => write_recording(
            src.as_mut(),
            &args.output,
            &WriteOptions {
                format,
                jpeg_quality: args.jpeg,
                compression: super::chunk_compression(&args.compression),
            },
            &mut progress,
        ),
        None => write_folder(src.as_mut(), &args.output, &mut progress).map(|s| WriteSummary {
            frames: s.frames,
            imu_samples: s.imu_samples,
            bytes: 0,
        }),
    }
    .with_context(|| {
        format!(
            "converting {} to {}",
            args.input.display(),
            args.output.display()
        )
    })?;
    bar.finish_and_clear();
    // A folder output also gets the input's detections and ground truth (MOTChallenge det/ and gt/,
    // from a recording's companion folder), so it runs and evaluates as the input does.
    let mut copied = Vec::new();
    if RecordingFormat::from_path(&args.output).is_none() {
        let from = rotrack::io::recording::companion_dir(&args.input);
        for sub in ["det", "gt"] {
            let src_dir = from.join(sub);
            if src_dir.is_dir() && !args.output.join(sub).exists() {
                copy_tree(&src_dir, &args.output.join(sub))?;
                copied.push(sub);
            }
        }
    }
    outln!(
        "wrote {}: {} frames, {} IMU samples in {:.1} s",
        args.output.display(),
        s.frames,
        s.imu_samples,
        start.elapsed().as_secs_f64()
    )?;
    if !copied.is_empty() {
        outln!(
            "  with {} from {}",
            copied.join(" and "),
            rotrack::io::recording::companion_dir(&args.input).display()
        )?;
    }
    Ok(())
}

fn copy_tree(from: &std::path::Path, to: &std::path::Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for e in std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))? {
        let e = e?;
        let dst = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_tree(&e.path(), &dst)?;
        } else {
            std::fs::copy(e.path(), &dst)
                .with_context(|| format!("copying {} to {}", e.path().display(), dst.display()))?;
        }
    }
    Ok(())
}
