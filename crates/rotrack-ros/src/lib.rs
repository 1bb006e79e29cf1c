//! # rotrack-ros
//!
//! Robot recordings: ROS 2 MCAP files and ROS 1 `.bag` files read as frame sources.
//!
//! A recording is a [`Container`] of serialised messages on named topics. [`msgs`] decodes the few
//! message types a tracker needs (images, compressed images, camera infos, IMU samples, transforms)
//! from ROS 2 CDR and ROS 1 serialisation.

pub mod msgs;

mod bag;
mod container;
mod convert;
mod decode;
mod files;
mod images;
mod index;
mod inspect;
mod mcap_chunks;
mod mcap_file;
mod mcap_guard;
mod source;
mod tf_tree;
mod topics;

#[cfg(test)]
mod fuzz_loop;

pub use bag::{BagContainer, BagWriter};
pub use container::{Container, RawMessage, Serialization, TopicInfo};
pub use convert::{
    pinhole_camera_info, rotation_to_quaternion, topic, write_recording, RecordingFormat,
    WriteOptions, WriteSummary, COLOR_FRAME, IMU_FRAME, STAMP_BASE_NS,
};
pub use decode::{decode_color, decode_depth};
pub use files::{companion_dir, open_container, open_recording, recording_file};
pub use index::{index_recording, info_intrinsics, ns_to_s, PlannedFrame, RecordingIndex};
pub use inspect::{topic_stats, TopicStats};
pub use mcap_file::{ChunkCompression, McapContainer, McapWriter};
pub use source::RecordingSource;
pub use tf_tree::TfTree;
pub use topics::{
    select_topics, sibling_info, SourceOptions, StampSource, TopicSelection, ACCEL_DEFAULTS,
    ALIGNED_DEPTH_DEFAULTS, COLOR_DEFAULTS, DEPTH_DEFAULTS, GYRO_DEFAULTS, IMU_DEFAULTS,
    SOURCE_KEYS,
};
