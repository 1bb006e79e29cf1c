//! The first and last steps of the image-based motion compensators: the frame as downscaled
//! grayscale, and a warp estimated at that scale expressed at full resolution.

use rotrack_core::{Affine2, Error, MotionInput};

use crate::gray::GrayImage;

/// The current frame of `input` as grayscale, downscaled by `factor`: the common first step of the
/// image-based motion compensators. A missing colour image or a bad buffer is an error naming the
/// frame and `component`.
pub fn frame_gray(
    input: &MotionInput<'_>,
    factor: usize,
    component: &str,
) -> rotrack_core::Result<GrayImage> {
    let frame = input.frame;
    let color = frame.color.as_ref().ok_or_else(|| {
        Error::frame(
            frame.index,
            format!("{component} needs the colour image, but the frame has none"),
        )
    })?;
    GrayImage::from_color_downscaled(color, factor)
        .map_err(|e| Error::frame(frame.index, format!("{component}: {e}")))
}

/// Expresses a warp estimated between images downscaled by `factor` as the warp between the
/// full-resolution images.
///
/// A full-resolution pixel centre `p` lies at `q = p / factor + c` in the downscaled image, with
/// `c = 0.5 / factor - 0.5` (pixel centres at integer coordinates). So `q' = M q + t` becomes
/// `p' = M p + factor * (t + (M - I) c)`: the linear part is unchanged and the translation is scaled
/// back (BoT-SORT multiplies the translation by the factor, dropping the tiny `(M - I) c` term).
pub fn rescale_warp(warp: &Affine2, factor: f64) -> Affine2 {
    let m = &warp.m;
    let c = 0.5 / factor - 0.5;
    let tx = factor * (m[0][2] + (m[0][0] - 1.0) * c + m[0][1] * c);
    let ty = factor * (m[1][2] + m[1][0] * c + (m[1][1] - 1.0) * c);
    Affine2 {
        m: [[m[0][0], m[0][1], tx], [m[1][0], m[1][1], ty]],
    }
}
