//! # rotrack-imgproc
//!
//! The image primitives that the image-based camera motion compensators (`motion-ecc`,
//! `motion-orb`, `motion-sof`, and the gyro-aided `motion-gyroflow`) share, so that no plugin depends on another:
//!
//! - [`GrayImage`]: a row-major `f32` grayscale image (BT.601 luma, as OpenCV's `COLOR_RGB2GRAY`),
//!   built from the core's [`ColorImage`](rotrack_core::ColorImage) with an integer box
//!   [`downscale`](GrayImage::from_color_downscaled) (for a factor of 2 this equals OpenCV's
//!   `resize(.., INTER_LINEAR)` and `INTER_AREA`), bilinear sampling with replicated borders;
//! - [`filter`]: separable Gaussian blur (OpenCV's kernel and `BORDER_REFLECT_101`), Gaussian
//!   pyramids (`pyrDown`'s 5-tap kernel), Sobel and Scharr gradients normalised to intensity per pixel;
//! - [`corners`]: Shi-Tomasi corners (OpenCV's `goodFeaturesToTrack`) and a cheap grid selection
//!   of a few well-spread corners;
//! - [`lk`]: pyramidal Lucas-Kanade tracking (OpenCV's `calcOpticalFlowPyrLK`), optionally seeded
//!   at predicted positions;
//! - [`sparse`]: grid-spread corners and a Lucas-Kanade search seeded at predicted positions that
//!   builds no whole-image gradients or pyramid (cost per point, not per pixel);
//! - [`fit`]: least-squares and RANSAC fits of a partial affine (rotation, uniform scale,
//!   translation: OpenCV's `estimateAffinePartial2D`) and of a full affine, with a fixed seed so runs
//!   are deterministic;
//! - [`mask`]: the feature mask of BoT-SORT's `gmc.py` (image border and detection boxes masked out);
//! - [`frame_gray`]: the current frame's colour image as downscaled grayscale;
//! - [`rescale_warp`]: a warp estimated on a downscaled image expressed at full resolution;
//! - [`cmc`]: the driver every image-based compensator shares ([`ImageCmc`]: grayscale and
//!   downscale, feature mask, the previous frame's state, the fallback to the identity counted as a
//!   failure), around the method's own [`AlignStep`];
//! - [`options`]: the range checks the plugins apply to their numeric config options (the error
//!   names the key, the value and the range).
//!
//! The harness that loads a sequence with true warps (`gmc_gt.txt`) and scores a motion compensator
//! on it, for the accuracy tests and benches of the plugins, is not part of the library: it is
//! `rotrack_testkit::eval` of the dev-only test kit.
//!
//! This crate has no config keys; the plugins own theirs (and state their ranges).

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod cmc;
pub mod corners;
pub mod filter;
pub mod fit;
mod frame;
mod gray;
pub mod lk;
pub mod mask;
pub mod options;
mod rng;
pub mod simd;
pub mod sparse;

pub use cmc::{AlignStep, FrameView, ImageCmc, MaskSpec};
pub use frame::{frame_gray, rescale_warp};
pub use gray::{GrayImage, ImageError};
pub use mask::FeatureMask;
pub use rng::SplitMix64;

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::Affine2;

    #[test]
    fn rescaled_warp_maps_full_resolution_pixels() {
        let small = Affine2::new([1.01, -0.02, 2.5, 0.02, 1.01, -1.5]);
        let full = rescale_warp(&small, 2.0);
        // A full-res point, through the small image and back, must land where `full` sends it.
        let (px, py) = (123.0, 77.0);
        let (qx, qy) = (px / 2.0 - 0.25, py / 2.0 - 0.25);
        let (qx2, qy2) = small.apply(qx, qy);
        let (ex, ey) = ((qx2 + 0.25) * 2.0, (qy2 + 0.25) * 2.0);
        let (fx, fy) = full.apply(px, py);
        assert!(
            (ex - fx).abs() < 1e-9 && (ey - fy).abs() < 1e-9,
            "{ex},{ey} vs {fx},{fy}"
        );
        assert_eq!(
            rescale_warp(&Affine2::translation(2.5, -1.5), 2.0),
            Affine2::translation(5.0, -3.0)
        );
    }
}
