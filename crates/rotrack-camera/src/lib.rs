//! # rotrack-camera
//!
//! Camera models shared by every reader of real sensor data:
//! - [`distortion`]: the lens distortion models ([`Distortion`]: plumb-bob / radial-tangential,
//!   equidistant / fisheye, ...) with their projection and its inverse;
//! - [`undistort`]: the [`Undistorter`] remap from a distorted camera to its pinhole image (colour
//!   bilinear, depth nearest);
//! - [`align`]: the [`DepthAligner`] that reprojects a depth image into the colour camera (an RGB-D
//!   camera whose depth is not registered to colour).
//!
//! Nothing here reads files: the folder, dataset and recording readers parse the calibration and
//! build these models.

pub mod align;
pub mod distortion;
pub mod undistort;

pub use align::DepthAligner;
pub use distortion::Distortion;
pub use undistort::Undistorter;
