//! The ROS messages a tracker reads and publishes, decoded from ROS 2 CDR and ROS 1 serialisation
//! (and encoded, for writers, ROS 2 nodes and tests).
//!
//! The types: `sensor_msgs` `Image`, `CompressedImage`, `CameraInfo` and `Imu`,
//! `geometry_msgs` `Transform` and `TransformStamped`, `tf2_msgs/TFMessage` and `std_msgs/Float32`
//! in both serialisations; and, ROS 2 only ([`RosMessage::ROS2_ONLY`]), the `vision_msgs` 4.x
//! detections ([`Detection2D`], [`Detection2DArray`], [`Detection3D`], [`Detection3DArray`]) and
//! the `visualization_msgs` [`Marker`] and [`MarkerArray`] of Humble and Jazzy, byte for byte the
//! layouts a ROS 2 node puts on DDS. [`dds_type_name`] and [`ros2_type_of_dds`] map ROS 2 type
//! names to DDS ones and back.
//!
//! One small reader and one writer do both serialisations. ROS 2 CDR starts with a 4-byte
//! encapsulation header (`00 01` little endian, `00 00` big endian, then two option bytes) and
//! aligns every primitive to its own size, counted from the end of that header; strings are a `u32`
//! length that includes the terminating NUL, the bytes, and the NUL. ROS 1 serialisation is little
//! endian and packed, and its strings carry no NUL. Sequences are a `u32` count and the elements,
//! fixed-size arrays just the elements. Decoding never panics: a field that runs past the end is
//! [`MsgError::Short`], invalid UTF-8 or an unknown encapsulation is [`MsgError::Invalid`], and
//! sequence counts are checked against the bytes left before anything is allocated. Bytes after the
//! last field (CDR writers often pad the message to 4 bytes) are ignored.

#[macro_use]
mod definitions;
mod codecs;
mod dds;
mod markers;
mod types;
mod vision;
mod wire;

#[cfg(test)]
mod marker_tests;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod vision_tests;

pub use codecs::header_stamp_ns;
pub use dds::{dds_type_name, ros2_type_of_dds};
pub use markers::{Marker, MarkerArray, MarkerTexture, MeshFile};
pub use types::{
    CameraInfo, CompressedImage, Float32, Header, Image, Imu, MsgError, RegionOfInterest,
    RosMessage, TfMessage, Transform, TransformStamped,
};
pub use vision::{
    BoundingBox2D, BoundingBox3D, Detection2D, Detection2DArray, Detection3D, Detection3DArray,
    ObjectHypothesisWithPose, Pose, PoseWithCovariance,
};
