//! `rotrack calibrate`: IMU-camera time offset, gyro scale and axis signs from a sequence.

use std::path::PathBuf;

use rotrack::io::rgbd::CameraFile;
use rotrack_ablation::calibrate::{calibrate_sequence_with_progress, CalibrationOptions};

/// Arguments of `rotrack calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// A sequence with an IMU: an RGB-D + IMU folder (docs/FORMAT.md), EuRoC folder, or a
    /// recording (`.mcap`, `.bag`).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Image-based motion compensation used as the reference (`sof`, `orb`, `ecc`).
    #[arg(long, default_value = "sof")]
    pub method: String,
    /// Largest |offset| searched, seconds.
    #[arg(long, default_value_t = 0.1)]
    pub max_offset: f64,
    /// Write the offset, the gyro scale (`[imu] gyro_scale`, read by the `imu` and `gyroflow`
    /// motion kinds) and flipped axes into the sequence's camera.toml (folders only). The gyro
    /// scale only with `--write-scale`.
    #[arg(long)]
    pub write: bool,
    /// With `--write`, also write the fitted gyro scale; an axis whose 95% interval contains 1 is
    /// written as 1. Not by default: camera translation (parallax) biases the fitted slope, and
    /// the interval, which measures frame-to-frame noise, does not show that bias.
    #[arg(long, requires = "write")]
    pub write_scale: bool,
    #[command(flatten)]
    pub topics: super::TopicArgs,
}

/// Estimates and prints (or writes) the calibration.
pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = CalibrationOptions {
        method: args.method.clone(),
        max_offset_s: args.max_offset,
        topics: args.topics.apply(Default::default()),
        ..Default::default()
    };
    // Frames measured, on a terminal (indicatif draws nothing into a pipe or file).
    let bar = indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template(
            "calibrate [{bar:30}] {pos}/{len} frames ({per_sec}, {eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let c = calibrate_sequence_with_progress(&args.sequence, &opts, &mut |done, total| {
        bar.set_length(u64::from(total));
        bar.set_position(u64::from(done));
    });
    bar.finish_and_clear();
    let c = c?;
    outln!(
        "time_offset_s = {:.4}   # IMU time minus camera time; 95% interval [{:.4}, {:.4}]",
        c.time_offset_s,
        c.offset_ci.0,
        c.offset_ci.1
    )?;
    outln!(
        "gyro_scale    = [{:.3}, {:.3}, {:.3}]   # per camera axis x, y, z",
        c.gyro_scale[0],
        c.gyro_scale[1],
        c.gyro_scale[2]
    )?;
    let axes = ["x", "y", "z"];
    outln!(
        "  95% intervals: {}",
        (0..3)
            .map(|i| format!(
                "{} [{:.3}, {:.3}]{}",
                axes[i],
                c.scale_ci[i].0,
                c.scale_ci[i].1,
                if c.scale_is_one(i) {
                    " (contains 1)"
                } else {
                    ""
                }
            ))
            .collect::<Vec<_>>()
            .join(", ")
    )?;
    outln!(
        "  (block bootstrap of the frames, {} resamples)",
        rotrack_ablation::calibrate::BOOTSTRAP_RUNS
    )?;
    outln!(
        "axis_signs    = [{}, {}, {}]",
        c.axis_signs[0],
        c.axis_signs[1],
        c.axis_signs[2]
    )?;
    outln!(
        "fit residual  = {:.4} deg per frame over {} frames ({})",
        c.residual_deg,
        c.frames,
        args.method
    )?;
    if args.write {
        let path = args.sequence.join("camera.toml");
        if !path.is_file() {
            anyhow::bail!(
                "--write updates a folder's camera.toml and {} has none; for a recording put \
                 `time_offset_s = {:.4}` in the config's [source] table",
                args.sequence.display(),
                c.time_offset_s
            );
        }
        let checked = if args.write_scale {
            rotrack::core::gyro::check_gyro_scale("the fitted gyro_scale", &c.gyro_scale)
        } else {
            Ok(())
        };
        if let Err(why) = checked {
            anyhow::bail!(
                "not writing {}: {why} (is the sequence moving enough, and is --method {} \
                 tracking its background?)",
                path.display(),
                args.method
            );
        }
        // camera.toml is meant to be replaced; no other input of the sequence may be it.
        let inputs: Vec<_> = crate::guard::sequence_inputs(&args.sequence)
            .into_iter()
            .filter(|r| r.path != path && r.path != args.sequence)
            .collect();
        crate::guard::check(
            &inputs,
            &[rotrack::core::fs::RolePath::new("--write", &path)],
        )?;
        let mut cam = CameraFile::read(&path)?;
        cam.imu.time_offset_s = c.time_offset_s;
        if !args.write_scale {
            outln!(
                "gyro_scale not written (kept {:?}): a fitted scale carries the bias of camera \
                 translation, which its interval does not show; --write-scale writes it",
                cam.imu.gyro_scale
            )?;
        }
        // Rounded as printed, so the file states what the terminal showed; an axis whose scale
        // cannot be told from 1 (its interval contains 1) gets 1: a scale fitted from noise
        // would make a correct gyro wrong.
        for i in (0..3).filter(|_| args.write_scale) {
            let one = c.scale_is_one(i);
            outln!(
                "gyro_scale {}: {:.3} {} (95% interval [{:.3}, {:.3}]): writing {}",
                axes[i],
                c.gyro_scale[i],
                if one {
                    "is not distinguishable from 1"
                } else {
                    "differs from 1 beyond frame noise"
                },
                c.scale_ci[i].0,
                c.scale_ci[i].1,
                if one { "1" } else { "it" }
            )?;
            cam.imu.gyro_scale[i] = if one {
                1.0
            } else {
                (c.gyro_scale[i] * 1000.0).round() / 1000.0
            };
        }
        for (row, &s) in cam.imu.rotation.iter_mut().zip(&c.axis_signs) {
            if s < 0 {
                row.iter_mut().for_each(|v| *v = -*v);
            }
        }
        cam.write(&path)?;
        outln!("wrote {}", path.display())?;
    }
    Ok(())
}
