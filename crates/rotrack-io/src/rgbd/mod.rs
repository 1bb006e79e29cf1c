//! The RGB-D + IMU sequence format of `docs/FORMAT.md`: the camera file, a streaming reader and a writer.
//!
//! A sequence is a MOTChallenge folder plus `camera.toml`, `times.txt`, `imu.csv`, `depth/` and the
//! simulator's extra ground truth under `gt/`. This module is the only code that knows those files.
//!
//! # Reading
//! [`RgbdSequence::open`] reads `seqinfo.ini` and `camera.toml` and then streams: each call of
//! [`FrameSource::next_frame`](crate::source::FrameSource::next_frame) reads one line of `times.txt`,
//! as many lines of `imu.csv` as the frame needs, one depth PNG and (when asked) one colour image.
//! Nothing is loaded for the whole sequence (except the `[images]` list files). Each
//! [`Frame`](rotrack_core::Frame) carries:
//! - `timestamp`: from `times.txt` (camera clock, converted to seconds), or `(index - 1) / frameRate`
//!   without that file;
//! - `color` (when asked) and `depth`: the depth always, when the sequence has a `depth/` folder or
//!   names its depth images (size checked against the colour frame). When `[color]` states a lens
//!   distortion both are undistorted ([`Undistorter`](crate::undistort::Undistorter), colour bilinear,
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
//!   ([`Distortion::from_named`](crate::camera_model::Distortion::from_named) names the models).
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
//! use rotrack_io::rgbd::{CameraFile, RgbdWriter};
//! # fn main() -> rotrack_core::Result<()> {
//! let camera = CameraFile::default(); // 640x480, f = 615, 200 Hz IMU
//! let mut w = RgbdWriter::create(Path::new("out/SIM-01"), "SIM-01", 30.0, &camera)?;
//! w.write_imu(&ImuSample { t: 0.0, gyro: [0.0; 3], accel: [0.0, -9.81, 0.0] })?;
//! let depth = DepthImage { width: 640, height: 480, data: vec![1000; 640 * 480], scale_m: 0.001 };
//! w.write_frame(1, 0.0, None, Some(&depth))?;
//! w.finish()?;
//! # Ok(()) }
//! ```

// Layout: `camera` (camera.toml), `csv` (the line reader the other readers share), `layout` (where the
// image files are), `streams` (imu.csv and times.txt), `reader` (the `RgbdSequence` frame source),
// `truth` (the ground-truth files under gt/) and `writer` (`RgbdWriter`); `fuzz` tests the parsers.
pub(crate) mod camera;
mod csv;
mod layout;
mod reader;
mod streams;
mod truth;
mod writer;

#[cfg(test)]
mod fixtures;
#[cfg(test)]
mod fuzz;

use std::path::{Path, PathBuf};

pub use camera::{
    CameraFile, ColorCamera, DepthCamera, ImageFiles, ImuMount, TimeUnit, TimesConfig,
    TIME_UNIT_RULE,
};
pub use reader::RgbdSequence;
pub use streams::{parse_imu, parse_times, read_imu, read_imu_with, read_times, read_times_with};
pub use truth::{read_points, read_rotations, read_warps, GtPoint};
pub use writer::RgbdWriter;

/// The camera file name inside a sequence folder; its presence marks an RGB-D + IMU sequence.
pub const CAMERA_FILE: &str = "camera.toml";
/// The frame timestamps file.
pub const TIMES_FILE: &str = "times.txt";
/// The IMU samples file.
pub const IMU_FILE: &str = "imu.csv";
/// The depth folder.
pub const DEPTH_DIR: &str = "depth";
/// The header line of `imu.csv`.
pub const IMU_HEADER: &str = "t,gx,gy,gz,ax,ay,az";
/// The header line of a gyro-only `imu.csv` (its samples get zero acceleration).
pub const IMU_GYRO_HEADER: &str = "t,gx,gy,gz";
/// The header line of `gt/points.csv`.
pub const POINTS_HEADER: &str = "frame,id,x,y,z,u,v,visibility";
/// The header line of `gt/rotation.csv`.
pub const ROTATION_HEADER: &str = "frame,r00,r01,r02,r10,r11,r12,r20,r21,r22";

/// Whether `dir` holds an RGB-D + IMU sequence (it has a `camera.toml`).
pub fn is_rgbd_sequence(dir: &Path) -> bool {
    dir.join(CAMERA_FILE).is_file()
}

/// `<dir>/depth/<frame:06>.png`.
pub fn depth_path(dir: &Path, frame: u32) -> PathBuf {
    dir.join(DEPTH_DIR).join(format!("{frame:06}.png"))
}

/// `<dir>/gt/instances/<frame:06>.png`.
pub fn instances_path(dir: &Path, frame: u32) -> PathBuf {
    dir.join("gt")
        .join("instances")
        .join(format!("{frame:06}.png"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rgbd::fixtures::{scratch, small_camera, write_seq};
    use crate::source::FrameSource;
    use rotrack_core::Affine2;

    #[test]
    fn writes_and_streams_back_a_sequence() {
        let dir = scratch("roundtrip");
        let samples = write_seq(&dir);
        assert!(is_rgbd_sequence(&dir));
        let mut seq = RgbdSequence::open(&dir).unwrap();
        assert_eq!(seq.info().seq_length, 4);
        assert_eq!(seq.camera(), &small_camera());
        let mut prev_tau = None;
        let mut n = 0;
        while let Some(f) = seq.next_frame(true) {
            let f = f.unwrap();
            n += 1;
            assert_eq!(f.index, n);
            assert_eq!(f.timestamp, 0.1 * (n - 1) as f64);
            let c = f.color.as_ref().unwrap();
            assert_eq!(c.data[5], (5u8).wrapping_mul(n as u8));
            let d = f.depth.as_ref().unwrap();
            assert_eq!(d.data[3], 30 + n as u16);
            assert_eq!(f.intrinsics.unwrap().fy, 52.0);
            let tau = f.timestamp + 0.004;
            assert_eq!(f.imu_extrinsics.unwrap().time_offset_s, 0.004);
            // Brackets: first sample at or before the previous τ, last at or after this τ.
            let imu = &f.imu;
            assert!(!imu.is_empty());
            assert!(imu.last().unwrap().t >= tau, "frame {n}: {imu:?}");
            assert!(imu.len() < 2 || imu[imu.len() - 2].t < tau);
            match prev_tau {
                Some(p) => {
                    assert!(imu[0].t <= p && imu[1].t > p, "frame {n}: {imu:?}");
                }
                None => assert_eq!(imu[0], samples[0]),
            }
            // Values survive the text round trip exactly.
            for s in imu.iter() {
                assert!(samples.contains(s));
            }
            prev_tau = Some(tau);
        }
        assert_eq!(n, 4);
        assert_eq!(read_points(&dir.join("gt/points.csv")).unwrap().len(), 4);
        let warps = read_warps(&dir.join("gt/warps.txt")).unwrap();
        assert_eq!(warps[2], Affine2::translation(3.0, 0.0));
        assert_eq!(
            read_rotations(&dir.join("gt/rotation.csv")).unwrap().len(),
            4
        );
        assert_eq!(read_imu(&dir.join(IMU_FILE)).unwrap(), samples);
        assert_eq!(
            read_times(&dir.join(TIMES_FILE)).unwrap()[3],
            (4, 0.30000000000000004)
        );
        let det = crate::mot::read_detections(&dir.join("det/det.txt"), Some(4)).unwrap();
        assert_eq!(det[3][0].score, 0.9);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
