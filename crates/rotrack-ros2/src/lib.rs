//! # rotrack-ros2
//!
//! The tracker as a ROS 2 node, in pure Rust: no ROS installation is needed to build or run it.
//! DDS is RustDDS, the node's place in the ROS 2 graph comes from `ros2-client`, and every message
//! is encoded and decoded by the same codecs as the MCAP and bag readers (`rotrack_ros::msgs`), so
//! a layout is defined once.
//!
//! [`run_node`] subscribes to a camera and IMU (the realsense-ros topics by default: colour
//! `Image` or `CompressedImage`, aligned depth, the colour `camera_info`, `Imu` combined or gyro and
//! accelerometer apart, `/tf_static` for the IMU-to-camera rotation, optionally another node's
//! `vision_msgs/Detection2DArray`), pairs colour and depth by stamp within half a frame, holds each
//! frame until its IMU window is complete, and publishes, stamped with the colour image's header:
//! `~/tracks` (`vision_msgs/Detection2DArray`), `~/points` (`vision_msgs/Detection3DArray`) and
//! `~/markers` (`visualization_msgs/MarkerArray`). [`play`] publishes a recording's topics as
//! `ros2 bag play` would. Topic names, types and QoS are listed in `docs/FORMAT.md`.

pub mod assemble;
pub mod dds;
pub mod error;
pub mod inputs;
pub mod names;
pub mod node;
pub mod outputs;
pub mod play;
pub mod stats;

pub use error::Ros2Error;
pub use inputs::TopicNames;
pub use node::{output_topics, run_node, NodeOptions, OutputTopics, StopReason};
pub use play::{play, PlayOptions, PlaySummary};
pub use stats::NodeStats;
