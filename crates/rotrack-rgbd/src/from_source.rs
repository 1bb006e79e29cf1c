//! Any frame source written as an RGB-D + IMU sequence folder (`rotrack convert <in> <folder>`).

use std::path::Path;

use rotrack_core::{Error, Result};
use rotrack_source::FrameSource;

use crate::camera::{CameraFile, ColorCamera, DepthCamera, ImuMount};
use crate::writer::RgbdWriter;

/// What [`write_folder`] wrote.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FolderSummary {
    /// Frames.
    pub frames: u32,
    /// IMU samples.
    pub imu_samples: u64,
}

/// Writes every frame of `source` as an RGB-D + IMU sequence folder (docs/FORMAT.md) at `out`:
/// PNG colour, 16-bit depth PNGs, `times.txt`, `imu.csv`, `camera.toml` from the first frame's
/// intrinsics and IMU extrinsics. The folder is built under `<out>.partial` and renamed when
/// complete, so a failed conversion leaves nothing under `out`; `out` must not exist.
pub fn write_folder(
    source: &mut dyn FrameSource,
    out: &Path,
    progress: &mut dyn FnMut(u32),
) -> Result<FolderSummary> {
    if out.exists() {
        return Err(Error::io(
            out,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "the output folder exists; remove it or choose another",
            ),
        ));
    }
    let name = out
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sequence".into());
    let mut partial = out.as_os_str().to_owned();
    partial.push(".partial");
    let partial = std::path::PathBuf::from(partial);
    let _ = std::fs::remove_dir_all(&partial);
    let frame_rate = source.info().frame_rate;
    let result = (|| -> Result<FolderSummary> {
        let mut writer: Option<RgbdWriter> = None;
        let mut summary = FolderSummary::default();
        let mut last_imu_t = f64::NEG_INFINITY;
        while let Some(frame) = source.next_frame(true) {
            let f = frame?;
            let w = match &mut writer {
                Some(w) => w,
                None => {
                    let k = f.intrinsics.ok_or_else(|| {
                        Error::frame(f.index, "the source has no intrinsics to write camera.toml")
                    })?;
                    let ext = f.imu_extrinsics.unwrap_or_default();
                    let camera = CameraFile {
                        color: ColorCamera {
                            fx: k.fx,
                            fy: k.fy,
                            cx: k.cx,
                            cy: k.cy,
                            width: f.width,
                            height: f.height,
                            // Sources deliver undistorted (pinhole) images.
                            distortion: Default::default(),
                        },
                        depth: DepthCamera {
                            scale_m: f.depth.as_ref().map_or(0.001, |d| d.scale_m),
                            ..Default::default()
                        },
                        imu: ImuMount {
                            rotation: ext.imu_to_camera,
                            time_offset_s: ext.time_offset_s,
                            ..Default::default()
                        },
                        ..Default::default()
                    };
                    writer.insert(RgbdWriter::create(&partial, &name, frame_rate, &camera)?)
                }
            };
            for s in f.imu.iter().filter(|s| s.t > last_imu_t) {
                w.write_imu(s)?;
                summary.imu_samples += 1;
            }
            if let Some(s) = f.imu.last() {
                last_imu_t = last_imu_t.max(s.t);
            }
            w.write_frame(f.index, f.timestamp, f.color.as_deref(), f.depth.as_deref())?;
            summary.frames += 1;
            progress(summary.frames);
        }
        if let (Some(w), Some(all)) = (&mut writer, source.all_imu()?) {
            for s in all.iter().filter(|s| s.t > last_imu_t) {
                w.write_imu(s)?;
                summary.imu_samples += 1;
            }
        }
        let Some(w) = writer else {
            return Err(Error::io(
                out,
                std::io::Error::new(std::io::ErrorKind::InvalidData, "the source has no frames"),
            ));
        };
        w.finish()?;
        Ok(summary)
    })();
    match result {
        Ok(s) => {
            std::fs::rename(&partial, out).map_err(|e| Error::io(out, e))?;
            Ok(s)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&partial);
            Err(e)
        }
    }
}
