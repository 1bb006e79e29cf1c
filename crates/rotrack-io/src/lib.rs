//! # rotrack-io
//!
//! Opening any sequence the tracker reads, by what the path is: [`open_sequence_with`] tries the
//! [`formats::FORMATS`] table (a probe and a constructor per format) and returns a
//! [`FrameSource`]. The readers live in one crate per input family, which this crate re-exports
//! under their former module names for the tools that use them all:
//!
//! | module | crate | what |
//! |---|---|---|
//! | [`mot`], [`streaming`], [`images`], [`atomic`] | `rotrack-mot` | MOTChallenge text, results, image files, atomic writes |
//! | [`rgbd`] | `rotrack-rgbd` | the RGB-D + IMU folder format |
//! | [`euroc`], [`tum`] | `rotrack-datasets` | EuRoC MAV / ASL and TUM RGB-D folders |
//! | [`recording`] | `rotrack-ros` | ROS 2 MCAP and ROS 1 bags: containers, messages, topics |
//! | [`align`], [`camera_model`], [`undistort`] | `rotrack-camera` | distortion, undistortion, depth alignment |
//! | [`FrameSource`], [`SeqInfo`], [`ImuStream`] | `rotrack-source` | the trait, the sequence description, IMU windows |
//!
//! A plugin or library that needs only one family depends on that crate, not on this one, so it
//! does not link the recording formats.
//!
//! Errors are [`rotrack_core::Error`] values that name the file and line.

pub mod formats;
pub mod open;

pub use open::{open_sequence, open_sequence_with};

pub use rotrack_camera::{align, undistort, DepthAligner, Distortion, Undistorter};
pub use rotrack_datasets::{
    euroc, is_euroc_folder, is_tum_folder, tum, EurocSequence, TumSequence,
};
pub use rotrack_mot::{
    atomic, images, read_detections, streaming, write_atomic, write_atomic_bytes, write_results,
    AtomicWriter, DetectionStream, MotSequence, ResultsWriter,
};
pub use rotrack_rgbd::{self as rgbd, CameraFile, GtPoint, RgbdSequence, RgbdWriter};
pub use rotrack_source::{imu_stream, stamp_ns, FrameSource, ImuStream, SeqInfo};
pub use rotrack_video::{self as video, ImageFolder, Mp4Writer, VideoFile};

/// Lens distortion models (`rotrack_camera::distortion`).
pub mod camera_model {
    pub use rotrack_camera::distortion::*;
}

/// MOTChallenge text: the sequence description (`rotrack_source::seqinfo`) and the det / gt /
/// results rows (`rotrack_mot::rows`).
pub mod mot {
    pub use rotrack_mot::rows::*;
    pub use rotrack_source::seqinfo::*;
}

/// ROS recordings (`rotrack_ros`), and [`write_folder`](rotrack_rgbd::write_folder) beside the
/// recording writer, since `rotrack convert` writes either.
pub mod recording {
    pub use rotrack_rgbd::{write_folder, FolderSummary};
    pub use rotrack_ros::*;
}
