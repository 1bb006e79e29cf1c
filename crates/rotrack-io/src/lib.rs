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
//! - [`undistort`]: the [`Undistorter`] remap from a distorted camera to its pinhole image;
//! - [`source`]: the [`FrameSource`] trait that pipelines pull frames from, and [`open_sequence`], which
//!   picks the reader for a sequence folder.
//!
//! Errors are [`rotrack_core::Error`] values that name the file and line.

pub mod atomic;
pub mod camera_model;
pub mod images;
pub mod imu_stream;
pub mod mot;
pub mod recording;
pub mod rgbd;
pub mod source;
pub mod undistort;

pub use atomic::{write_atomic, write_atomic_bytes};
pub use camera_model::Distortion;
pub use imu_stream::ImuStream;
pub use mot::{read_detections, write_results, SeqInfo};
pub use rgbd::{CameraFile, GtPoint, RgbdSequence, RgbdWriter};
pub use source::{open_sequence, FrameSource, MotSequence};
pub use undistort::Undistorter;
