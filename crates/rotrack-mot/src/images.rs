//! Image files to and from the core's plain buffers.

use std::path::Path;

use rotrack_core::{ColorImage, DepthImage, Error, Result};

/// Loads a colour image (PNG or JPEG; grey or RGBA are converted to RGB) into a [`ColorImage`].
/// A corrupt or unreadable file is an error naming it.
pub fn load_color(path: &Path) -> Result<ColorImage> {
    let img = image::open(path)
        .map_err(|e| Error::parse(path, 0, format!("cannot decode image: {e}")))?;
    let rgb = img.to_rgb8();
    let (w, h) = rgb.dimensions();
    if w == 0 || h == 0 {
        return Err(Error::parse(path, 0, "image has zero size"));
    }
    Ok(ColorImage {
        width: w,
        height: h,
        data: rgb.into_raw(),
    })
}

/// Saves a [`ColorImage`] (format from the extension).
pub fn save_color(path: &Path, img: &ColorImage) -> Result<()> {
    let buf = image::RgbImage::from_raw(img.width, img.height, img.data.clone())
        .ok_or_else(|| Error::parse(path, 0, "image buffer has the wrong length"))?;
    buf.save(path)
        .map_err(|e| Error::parse(path, 0, format!("cannot write image: {e}")))
}

/// Loads a 16-bit single-channel depth PNG; `scale_m` is metres per unit (0.001 for millimetres).
pub fn load_depth(path: &Path, scale_m: f64) -> Result<DepthImage> {
    let img = image::open(path)
        .map_err(|e| Error::parse(path, 0, format!("cannot decode depth image: {e}")))?;
    let luma = match img {
        image::DynamicImage::ImageLuma16(b) => b,
        other => {
            return Err(Error::parse(
                path,
                0,
                format!(
                    "depth must be a 16-bit single-channel PNG, found {:?}",
                    other.color()
                ),
            ))
        }
    };
    let (w, h) = luma.dimensions();
    Ok(DepthImage {
        width: w,
        height: h,
        data: luma.into_raw(),
        scale_m,
    })
}

/// Saves a [`DepthImage`] as a 16-bit PNG.
pub fn save_depth(path: &Path, depth: &DepthImage) -> Result<()> {
    let buf: image::ImageBuffer<image::Luma<u16>, Vec<u16>> =
        image::ImageBuffer::from_raw(depth.width, depth.height, depth.data.clone())
            .ok_or_else(|| Error::parse(path, 0, "depth buffer has the wrong length"))?;
    buf.save(path)
        .map_err(|e| Error::parse(path, 0, format!("cannot write depth image: {e}")))
}
