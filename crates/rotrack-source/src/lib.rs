//! # rotrack-source
//!
//! What a pipeline pulls frames from, and nothing else, so that every reader (and every consumer)
//! can depend on it without linking any file format:
//! - [`frame_source`]: the [`FrameSource`] trait: a sequence that yields
//!   [`Frame`](rotrack_core::Frame)s in order, with their IMU windows;
//! - [`seqinfo`]: the sequence description every source gives ([`SeqInfo`], the `[Sequence]` keys of a
//!   MOTChallenge `seqinfo.ini`) and the limits every reader applies ([`MAX_SEQ_LENGTH`],
//!   [`MAX_IMAGE_SIDE`]);
//! - [`imu_stream`]: the [`ImuStream`] that cuts IMU samples into per-frame windows, for readers and
//!   for a robot program that pushes samples as its driver delivers them.
//!
//! The readers live in their own crates (`rotrack-mot`, `rotrack-rgbd`, `rotrack-datasets`,
//! `rotrack-ros`); `rotrack-io` opens a path with the reader that fits it.

pub mod frame_source;
pub mod imu_stream;
pub mod seqinfo;

pub use frame_source::{stamp_ns, FrameSource};
pub use imu_stream::ImuStream;
pub use seqinfo::{strip_bom, SeqInfo, MAX_IMAGE_SIDE, MAX_SEQ_LENGTH};
