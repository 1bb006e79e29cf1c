//! # rotrack-io
//!
//! Reading and writing sequences and results:
//! - [`mot`]: MOTChallenge `seqinfo.ini`, `det/det.txt`, `gt/gt.txt`, and the results format that
//!   TrackEval reads (`frame,id,left,top,width,height,score,-1,-1,-1`);
//! - [`images`]: colour images into [`rotrack_core::ColorImage`], 16-bit depth PNGs into
//!   [`rotrack_core::DepthImage`];
//! - [`rgbd`]: the RGB-D + IMU sequence format of `docs/FORMAT.md` (`camera.toml`, `times.txt`,
//!   `imu.csv`, `depth/`, the simulator's `gt/` files): the streaming [`RgbdSequence`] reader and the
//!   [`RgbdWriter`];
//! - [`euroc`]: EuRoC MAV / ASL folders (`mav0/cam0`, `mav0/imu0`): the [`EurocSequence`] reader;
//! - [`tum`]: TUM RGB-D benchmark folders (`rgb.txt`, `depth.txt`): the [`TumSequence`] reader;
//! - [`undistort`]: the [`Undistorter`] remap from a distorted camera to its pinhole image;
//! - [`source`]: the [`FrameSource`] trait that pipelines pull frames from, and [`open_sequence`], which
//!   picks the reader for a sequence folder.
//!
//! Errors are [`rotrack_core::Error`] values that name the file and line.

pub mod align;
pub mod atomic;
pub mod camera_model;
pub mod euroc;
pub mod images;
pub mod imu_stream;
pub mod mot;
pub mod recording;
pub mod rgbd;
pub mod source;
pub mod streaming;
#[cfg(test)]
mod test_rng;
pub mod tum;
pub mod undistort;

pub use align::DepthAligner;
pub use atomic::{write_atomic, write_atomic_bytes, AtomicWriter};
pub use camera_model::Distortion;
pub use euroc::{is_euroc_folder, EurocSequence};
pub use imu_stream::ImuStream;
pub use mot::{read_detections, write_results, SeqInfo};
pub use rgbd::{CameraFile, GtPoint, RgbdSequence, RgbdWriter};
pub use source::{open_sequence, open_sequence_with, FrameSource, MotSequence};
pub use streaming::{DetectionStream, ResultsWriter};
pub use tum::{is_tum_folder, TumSequence};
pub use undistort::Undistorter;
