//! `rotrack draw`: a run's results drawn over its sequence: annotated PNG frames and an animated
//! GIF (boxes coloured by id, `id score` labels, the tracking point by its source, mask outlines,
//! trajectory tails, camera-frame XYZ).

use std::path::PathBuf;

use anyhow::Context;
use rotrack::core::fs::RolePath;
use rotrack::core::TrackMask;
use rotrack_viz::{DrawOptions, PngFrames, Style};

/// Arguments of `rotrack draw`.
#[derive(clap::Args)]
pub struct Args {
    /// The sequence the results are of (a folder or a recording).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Results file (MOTChallenge format, as `rotrack run --out` writes).
    #[arg(long)]
    pub results: PathBuf,
    /// The 3D points file of the run (`<out>.points.csv`), to mark each tracking point and its XYZ.
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// The masks file of the run (`<out>.masks.csv`), to outline the masks where segmentation ran.
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Output folder for the frames (`<frame:06>.png`) and the animation (created when missing).
    /// No frame or animation written may be an input (the results, points, masks, a sequence file).
    #[arg(long)]
    pub out: PathBuf,
    /// The animation's file (default: `<out>/<sequence name>.gif`).
    #[arg(long, conflicts_with = "no_gif")]
    pub gif: Option<PathBuf>,
    /// Write no animation.
    #[arg(long)]
    pub no_gif: bool,
    /// Also write every drawn frame as an H.264 MP4 at full size and the sequence's frame rate
    /// (plays anywhere; much smaller than the GIF).
    #[arg(long, value_name = "FILE.mp4")]
    pub mp4: Option<PathBuf>,
    /// Shrink the animation's frames by this factor (1: full size).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub gif_scale: u32,
    /// Only these frames as PNG files (comma-separated, 1-based); the animation has every frame.
    #[arg(long, value_delimiter = ',', conflicts_with = "no_png")]
    pub frames: Option<Vec<u32>>,
    /// Write no PNG frames (only the animation).
    #[arg(long)]
    pub no_png: bool,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Frames of trajectory tail behind each track (0: none).
    #[arg(long, default_value_t = 30)]
    pub trail: usize,
    /// Label font size in pixels.
    #[arg(long, default_value_t = 14.0)]
    pub font_size: f32,
}

/// Runs the command.
pub fn run(mut args: Args) -> anyhow::Result<()> {
    // `rotrack run` writes its side files beside the results: take them unless told otherwise.
    for (slot, ext, what) in [
        (&mut args.points, "points.csv", "3D points"),
        (&mut args.masks, "masks.csv", "masks"),
    ] {
        let beside = args.results.with_extension(ext);
        if slot.is_none() && beside.is_file() {
            if !args.quiet {
                outln!("{what}: {} (found beside the results)", beside.display())?;
            }
            *slot = Some(beside);
        }
    }
    if let Some(frames) = &args.frames {
        let n = rotrack::io::open_sequence(&args.sequence)
            .with_context(|| format!("opening {}", args.sequence.display()))?
            .info()
            .seq_length;
        let outside: Vec<String> = frames
            .iter()
            .filter(|&&f| f == 0 || f > n)
            .map(|f| f.to_string())
            .collect();
        if !outside.is_empty() {
            anyhow::bail!(
                "--frames {}: not in {} (frames 1 to {n})",
                outside.join(","),
                args.sequence.display()
            );
        }
    }
    let tracks = rotrack_viz::read_run(&args.results, args.points.as_deref())?;
    let masks: Vec<TrackMask> = match &args.masks {
        Some(m) => rotrack::locate::read_masks_csv(m)?,
        None => Vec::new(),
    };
    let gif = if args.no_gif {
        None
    } else {
        Some(args.gif.clone().unwrap_or_else(|| {
            let name = rotrack::pipeline::sequence_name(&args.sequence);
            args.out.join(format!("{name}.gif"))
        }))
    };
    // No frame or animation may replace an input: the PNG files that would be written are those
    // `<frame:06>.png` in --out (an input is an existing file, so only existing names can clash).
    let mut inputs = vec![RolePath::new("the results", &args.results)];
    inputs.extend(args.points.iter().map(|p| RolePath::new("the points", p)));
    inputs.extend(args.masks.iter().map(|p| RolePath::new("the masks", p)));
    inputs.extend(crate::guard::sequence_inputs(&args.sequence));
    let mut outputs: Vec<RolePath> = gif
        .iter()
        .map(|g| RolePath::new("the animation", g))
        .collect();
    outputs.extend(args.mp4.iter().map(|m| RolePath::new("the MP4", m)));
    if !args.no_png {
        let only = args.frames.clone();
        let frame_png = |name: &str| {
            name.strip_suffix(".png")
                .filter(|n| n.len() == 6)
                .and_then(|n| n.parse::<u32>().ok())
                .is_some_and(|f| only.as_ref().is_none_or(|o| o.contains(&f)))
        };
        for p in crate::guard::existing_in(&args.out, frame_png) {
            outputs.push(RolePath::new("--out frame", p));
        }
    }
    crate::guard::check(&inputs, &outputs)?;
    let png = match (&args.frames, args.no_png) {
        (_, true) => PngFrames::None,
        (Some(f), false) => PngFrames::Only(f.clone()),
        (None, false) => PngFrames::All,
    };
    let opts = DrawOptions {
        style: Style {
            trail: args.trail,
            font_px: args.font_size,
            ..Style::default()
        },
        png,
        gif: gif.clone(),
        gif_scale: args.gif_scale,
        mp4: args.mp4.clone(),
        ..DrawOptions::default()
    };
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0).with_style(
            indicatif::ProgressStyle::with_template(
                "draw [{bar:30}] {pos}/{len} frames ({per_sec}, {eta} left)",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        )
    };
    let s = rotrack_viz::draw_sequence_with_progress(
        &args.sequence,
        &tracks,
        &masks,
        &args.out,
        &opts,
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    );
    bar.finish_and_clear();
    let s = s.with_context(|| {
        format!(
            "drawing {} over {}",
            args.results.display(),
            args.sequence.display()
        )
    })?;
    if args.quiet {
        return Ok(());
    }
    outln!(
        "{} frames drawn in {:.2} s ({:.0} frames/s): {} PNG files in {}",
        s.frames,
        s.seconds,
        s.frames as f64 / s.seconds.max(1e-9),
        s.png,
        args.out.display()
    )?;
    if let Some(g) = gif {
        outln!("animation: {} ({} frames)", g.display(), s.gif_frames)?;
    }
    if let Some(m) = &args.mp4 {
        outln!("video: {} ({} frames)", m.display(), s.mp4_frames)?;
    }
    Ok(())
}
