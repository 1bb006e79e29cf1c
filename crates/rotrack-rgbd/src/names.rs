//! The names of the files and folders of an RGB-D + IMU sequence, and the header lines they start with.

use std::path::{Path, PathBuf};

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
