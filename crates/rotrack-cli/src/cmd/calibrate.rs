//! `rotrack calibrate`: IMU-camera time offset, gyro scale and axis signs from a sequence.

use std::path::PathBuf;

use rotrack::io::rgbd::CameraFile;
use rotrack_ablation::calibrate::{calibrate_sequence, CalibrationOptions};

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
    /// motion kinds) and flipped axes into the sequence's camera.toml (folders only).
    #[arg(long)]
    pub write: bool,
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
    let c = calibrate_sequence(&args.sequence, &opts)?;
    outln!(
        "time_offset_s = {:.4}   # IMU time minus camera time",
        c.time_offset_s
    )?;
    outln!(
        "gyro_scale    = [{:.3}, {:.3}, {:.3}]   # per camera axis x, y, z",
        c.gyro_scale[0],
        c.gyro_scale[1],
        c.gyro_scale[2]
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
        if let Err(why) =
            rotrack::core::gyro::check_gyro_scale("the fitted gyro_scale", &c.gyro_scale)
        {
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
        // Rounded as printed, so the file states what the terminal showed.
        cam.imu.gyro_scale = c.gyro_scale.map(|s| (s * 1000.0).round() / 1000.0);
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
