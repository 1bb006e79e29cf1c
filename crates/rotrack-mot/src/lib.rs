//! # rotrack-mot
//!
//! The MOTChallenge files and the small file utilities every tool shares, without any recording
//! format:
//! - [`rows`]: `det/det.txt`, `gt/gt.txt` and the results format that TrackEval reads
//!   (`frame,id,left,top,width,height,score,-1,-1,-1`);
//! - [`streaming`]: the same files read and written frame by frame ([`DetectionStream`],
//!   [`ResultsWriter`]), so memory stays flat on long sequences;
//! - [`sequence`]: the plain MOTChallenge sequence folder as a frame source ([`MotSequence`]);
//! - [`images`]: colour images into [`rotrack_core::ColorImage`], 16-bit depth PNGs into
//!   [`rotrack_core::DepthImage`];
//! - [`atomic`]: files that appear under their name complete or not at all ([`AtomicWriter`],
//!   [`write_atomic`]).
//!
//! Errors are [`rotrack_core::Error`] values that name the file and line.

pub mod atomic;
pub mod images;
pub mod rows;
pub mod sequence;
pub mod streaming;

pub use atomic::{write_atomic, write_atomic_bytes, AtomicWriter};
pub use rows::{read_detections, write_results, MotRow};
pub use sequence::MotSequence;
pub use streaming::{DetectionStream, ResultsWriter};
