//! The message structs (borrowing their large byte fields from the serialised message), the error
//! of a decode and the trait every message type implements.

use crate::container::Serialization;

/// Why a message did not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MsgError {
    /// The message ends inside a field.
    #[error("message ends inside `{field}` (needs {need} bytes at offset {offset}, has {have})")]
    Short {
        /// The field being read.
        field: &'static str,
        /// Byte offset of the field.
        offset: usize,
        /// Bytes it needs.
        need: usize,
        /// Bytes left.
        have: usize,
    },
    /// Anything else wrong with the bytes (bad encapsulation header, invalid UTF-8, an absurd length).
    #[error("{0}")]
    Invalid(String),
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    /// ROS 1 only (0 in ROS 2).
    pub seq: u32,
    /// The stamp in nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// The coordinate frame.
    pub frame_id: String,
}

/// `sensor_msgs/Image`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image<'a> {
    /// Header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `mono8`, `16UC1`, `32FC1`, ...
    pub encoding: String,
    /// Byte order of multi-byte pixels.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels, `step * height` bytes.
    pub data: &'a [u8],
}

/// `sensor_msgs/CompressedImage`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CompressedImage<'a> {
    /// Header.
    pub header: Header,
    /// `jpeg`, `png`, or the image_transport form `rgb8; jpeg compressed bgr8`.
    pub format: String,
    /// The compressed bytes.
    pub data: &'a [u8],
}

/// `sensor_msgs/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RegionOfInterest {
    /// Left column.
    pub x_offset: u32,
    /// Top row.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether a rectified sub-window is meant.
    pub do_rectify: bool,
}

/// `sensor_msgs/CameraInfo` (ROS 1 field names `D K R P` are `d k r p` here, as in ROS 2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Image rows.
    pub height: u32,
    /// Image columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant`, ...
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Row-major 3x3 intrinsics.
    pub k: [f64; 9],
    /// Rectification rotation.
    pub r: [f64; 9],
    /// Row-major 3x4 projection.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `sensor_msgs/Imu`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Imu {
    /// Header.
    pub header: Header,
    /// Quaternion `x y z w`.
    pub orientation: [f64; 4],
    /// `[0] = -1` means no orientation.
    pub orientation_covariance: [f64; 9],
    /// rad/s.
    pub angular_velocity: [f64; 3],
    /// Covariance of the rate.
    pub angular_velocity_covariance: [f64; 9],
    /// m/s².
    pub linear_acceleration: [f64; 3],
    /// Covariance of the acceleration.
    pub linear_acceleration_covariance: [f64; 9],
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Transform {
    /// Metres.
    pub translation: [f64; 3],
    /// Quaternion `x y z w`.
    pub rotation: [f64; 4],
}

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    /// Header (its frame is the parent).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Child coordinates to parent coordinates.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage` (`tf/tfMessage` in ROS 1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `std_msgs/Float32` (the RealSense Viewer's option values, e.g. depth units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Float32 {
    /// The value.
    pub data: f32,
}

/// A message type this module decodes and encodes.
pub trait RosMessage<'a>: Sized {
    /// The ROS 2 type name, e.g. `sensor_msgs/msg/Image`.
    const ROS2_TYPE: &'static str;
    /// The ROS 1 type name, e.g. `sensor_msgs/Image`; empty for a [`Self::ROS2_ONLY`] type.
    const ROS1_TYPE: &'static str;
    /// The ROS 1 MD5 sum of the definition (what bag connection headers carry); empty for a
    /// [`Self::ROS2_ONLY`] type.
    const ROS1_MD5: &'static str;
    /// The full message definition as ROS 2 tools write it into an MCAP schema (`ros2msg`).
    const ROS2_DEFINITION: &'static str;
    /// The full message definition as ROS 1 bags carry it in connection headers; empty for a
    /// [`Self::ROS2_ONLY`] type.
    const ROS1_DEFINITION: &'static str;
    /// True for a type with no ROS 1 counterpart of the same layout (vision_msgs, the ROS 2
    /// visualization_msgs/Marker): its ROS 1 name, MD5 sum and definition are empty, and
    /// [`Serialization::Ros1`] only applies the ROS 1 wire rules to its ROS 2 fields (a form no
    /// ROS 1 node reads as that message).
    const ROS2_ONLY: bool = false;
    /// Decodes one message.
    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError>;
    /// Encodes one message.
    fn encode(&self, ser: Serialization) -> Vec<u8>;
}
