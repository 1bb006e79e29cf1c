//! # rotrack-datasets
//!
//! Public dataset folders read as frame sources, so the tracker runs on them as on its own folder
//! format:
//! - [`euroc`]: EuRoC MAV / ASL folders (`mav0/cam0`, `mav0/imu0`): the [`EurocSequence`] reader
//!   (a monocular camera and an IMU, no depth);
//! - [`tum`]: TUM RGB-D benchmark folders (`rgb.txt`, `depth.txt`): the [`TumSequence`] reader (no
//!   gyro).
//!
//! Both share the row checks of `text` (strictly increasing stamps, bounded lengths, file names
//! inside the folder); EuRoC's `sensor.yaml` files are read by the small parser in `yaml`.

pub mod euroc;
mod text;
pub mod tum;
mod yaml;

#[cfg(test)]
mod test_support;

pub use euroc::{is_euroc_folder, EurocSequence};
pub use tum::{is_tum_folder, TumSequence};
