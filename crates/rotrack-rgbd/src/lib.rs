//! # rotrack-rgbd
//!
//! The RGB-D + IMU sequence format of `docs/FORMAT.md`: the camera file, a streaming reader and a writer.
//!
//! A sequence is a MOTChallenge folder plus `camera.toml`, `times.txt`, `imu.csv`, `depth/` and the
//! simulator's extra ground truth under `gt/`. This crate is the only code that knows those files.
//!
//! # Reading
//! [`RgbdSequence::open`] reads `seqinfo.ini` and `camera.toml` and then streams: each call of
//! [`FrameSource::next_frame`](rotrack_source::FrameSource::next_frame) reads one line of `times.txt`,
//! as many lines of `imu.csv` as the frame needs, one depth PNG and (when asked) one colour image.
//! Nothing is loaded for the whole sequence (except the `[images]` list files). Each
//! [`Frame`](rotrack_core::Frame) carries:
//! - `timestamp`: from `times.txt` (camera clock, converted to seconds), or `(index - 1) / frameRate`
//!   without that file;
//! - `color` (when asked) and `depth`: the depth always, when the sequence has a `depth/` folder or
//!   names its depth images (size checked against the colour frame). When `[color]` states a lens
//!   distortion both are undistorted ([`Undistorter`](rotrack_camera::undistort::Undistorter), colour bilinear,
//!   depth nearest) to pinhole images with the stated intrinsics;
//! - `intrinsics` and `imu_extrinsics` from `camera.toml` (`imu_extrinsics` only when `imu.csv` exists);
//! - `imu`: the samples of the interval `[τ(k-1), τ(k)]` in IMU time, `τ = t + time_offset_s`,
//!   *including the bracketing samples*: the last sample at or before `τ(k-1)` and the first at or
//!   after `τ(k)` (when the stream has them). Consecutive frames therefore share their boundary
//!   sample(s). Frame 1 gets every sample from the start of `imu.csv` up to its bracket at `τ(1)`.
//!
//! Where the files are and how they state time is up to `camera.toml` (see `docs/FORMAT.md`):
//! - `[images]`: colour and depth images by a list file (`list`, `depth_list`: one path per line,
//!   frame k = the k-th line that is neither empty nor a `#` comment) or a name pattern (`pattern`,
//!   `depth_pattern`, e.g. `rgb/frame_{:05}.png`, numbered from `start`, default 1); by default
//!   `<imDir>/<frame:06><imExt>` and `depth/<frame:06>.png`;
//! - `[times] time_unit`, `[imu] time_unit`: `"s"`, `"ns"` or `"auto"` (the default:
//!   [`TIME_UNIT_RULE`]); `times.txt` rows may also be space-separated (`frame t`);
//! - `imu.csv` may be gyro-only (header [`IMU_GYRO_HEADER`]): its samples get zero acceleration;
//! - `[color] distortion_model` and `distortion = [...]`: a lens distortion
//!   ([`Distortion::from_named`](rotrack_camera::distortion::Distortion::from_named) names the models).
//!
//! Bad input is an error naming the file and line, or the frame: non-finite IMU values, IMU timestamps
//! that do not increase strictly (duplicates included), frame times that do not increase, a frame
//! number out of order in `times.txt`, times whose unit the rule cannot tell, a list file of the wrong
//! length, depth whose size differs from the colour frame, missing files.
//!
//! # Writing
//! [`RgbdWriter::create`] writes `seqinfo.ini` and `camera.toml` and opens the streamed files; then call,
//! in any interleaving, [`RgbdWriter::write_frame`] (times.txt + images, frames in order 1, 2, ...),
//! [`RgbdWriter::write_imu`] (strictly increasing times), and the optional ground-truth writers
//! [`RgbdWriter::write_detection`], [`RgbdWriter::write_gt_box`], [`RgbdWriter::write_point`],
//! [`RgbdWriter::write_warp`], [`RgbdWriter::write_rotation`], [`RgbdWriter::write_instances`]; finish
//! with [`RgbdWriter::finish`], which flushes everything. A file is only created when something is
//! written to it (`imu.csv` and `times.txt` always exist). Numbers are written with Rust's shortest
//! round-trip formatting, so reading back gives the same `f64` values. The writer uses the default
//! image names and seconds; [`CameraFile::write`] writes every key back (distortion, units, names).
//!
//! ```no_run
//! use std::path::Path;
//! use rotrack_core::{ImuSample, DepthImage};
//! use rotrack_rgbd::{CameraFile, RgbdWriter};
//! # fn main() -> rotrack_core::Result<()> {
//! let camera = CameraFile::default(); // 640x480, f = 615, 200 Hz IMU
//! let mut w = RgbdWriter::create(Path::new("out/SIM-01"), "SIM-01", 30.0, &camera)?;
//! w.write_imu(&ImuSample { t: 0.0, gyro: [0.0; 3], accel: [0.0, -9.81, 0.0] })?;
//! let depth = DepthImage { width: 640, height: 480, data: vec![1000; 640 * 480], scale_m: 0.001 };
//! w.write_frame(1, 0.0, None, Some(&depth))?;
//! w.finish()?;
//! # Ok(()) }
//! ```

// Layout: `names` (file names and headers), `camera` (camera.toml), `csv` (the line reader the other readers share), `layout` (where the
// image files are), `streams` (imu.csv and times.txt), `reader` (the `RgbdSequence` frame source),
// `truth` (the ground-truth files under gt/) and `writer` (`RgbdWriter`); `fuzz` tests the parsers.
mod camera;
mod csv;
mod from_source;
mod layout;
pub mod names;
mod reader;
mod streams;
mod truth;
mod writer;

#[cfg(test)]
mod tests;

#[cfg(test)]
mod fixtures;
#[cfg(test)]
mod fuzz;

pub use camera::{
    CameraFile, ColorCamera, DepthCamera, ImageFiles, ImuMount, TimeUnit, TimesConfig,
    TIME_UNIT_RULE,
};
pub use from_source::{write_folder, FolderSummary};
pub use names::{
    depth_path, instances_path, is_rgbd_sequence, CAMERA_FILE, DEPTH_DIR, IMU_FILE,
    IMU_GYRO_HEADER, IMU_HEADER, POINTS_HEADER, ROTATION_HEADER, TIMES_FILE,
};
pub use reader::RgbdSequence;
pub use streams::{parse_imu, parse_times, read_imu, read_imu_with, read_times, read_times_with};
pub use truth::{read_points, read_rotations, read_warps, GtPoint};
pub use writer::RgbdWriter;
