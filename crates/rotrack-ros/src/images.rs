//! Checks of image messages: the first image's size and encoding, compressed payloads, raw layouts.

use crate::container::{Container, Serialization};
use crate::msgs::{CompressedImage, Image, RosMessage};

/// Size, encoding and frame id of the first image on a topic (a compressed one is decoded once).
pub(crate) fn peek_image(
    c: &dyn Container,
    topic: usize,
    s: Serialization,
    data: &[u8],
) -> std::result::Result<((u32, u32), String, String), String> {
    if c.topics()[topic].base_type() == crate::topics::COMPRESSED {
        let m = CompressedImage::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        let (w, h) = compressed_size(&m)?;
        Ok(((w, h), m.format.clone(), m.header.frame_id))
    } else {
        let m = Image::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        check_image_layout(&m)?;
        Ok(((m.width, m.height), m.encoding.clone(), m.header.frame_id))
    }
}

pub(crate) fn compressed_payload<'a>(m: &CompressedImage<'a>) -> &'a [u8] {
    // image_transport's compressedDepth PNGs start with a 12-byte config header.
    if m.format.contains("compressedDepth") && m.data.len() > 12 {
        &m.data[12..]
    } else {
        m.data
    }
}

pub(crate) fn compressed_size(m: &CompressedImage<'_>) -> std::result::Result<(u32, u32), String> {
    let r = image::ImageReader::new(std::io::Cursor::new(compressed_payload(m)))
        .with_guessed_format()
        .map_err(|e| format!("cannot read the compressed image: {e}"))?;
    r.into_dimensions()
        .map_err(|e| format!("cannot read the compressed image ({}): {e}", m.format))
}

pub(crate) fn check_image_layout(m: &Image<'_>) -> std::result::Result<(), String> {
    let bpp = match m.encoding.as_str() {
        "rgb8" | "bgr8" => 3,
        "rgba8" | "bgra8" => 4,
        "mono8" | "8UC1" => 1,
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        other => {
            return Err(format!(
                "image encoding `{other}` is not supported (rgb8, bgr8, rgba8, bgra8, mono8, 16UC1, mono16, 32FC1)"
            ))
        }
    };
    if m.width == 0 || m.height == 0 {
        return Err(format!("image is {}x{}", m.width, m.height));
    }
    let row = m.width as u64 * bpp;
    if (m.step as u64) < row || (m.step as u64) * (m.height as u64) > m.data.len() as u64 {
        return Err(format!(
            "image {}x{} {} with step {} needs {} bytes but has {}",
            m.width,
            m.height,
            m.encoding,
            m.step,
            m.step as u64 * m.height as u64,
            m.data.len()
        ));
    }
    Ok(())
}
