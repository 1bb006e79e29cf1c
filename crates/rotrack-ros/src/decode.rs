//! The frame pass: colour and depth images decoded in frame order, on a thread of their own.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use rotrack_camera::align::DepthAligner;
use rotrack_camera::undistort::Undistorter;
use rotrack_core::{ColorImage, DepthImage, Error, Result};

use crate::container::{Container, Serialization};
use crate::images::{check_image_layout, compressed_payload};
use crate::index::{rec_err, ser, RecordingIndex};
use crate::msgs::{CompressedImage, Image, RosMessage};

/// The most images held while waiting for their partner on the other topic.
const MAX_PENDING: usize = 256;

/// Decoded images of one frame, sent by the decoding thread.
pub(crate) struct Decoded {
    pub(crate) frame: usize,
    pub(crate) color: Option<ColorImage>,
    /// Shared when one depth image pairs with two colour frames.
    pub(crate) depth: Option<Arc<DepthImage>>,
}

/// The frame pass: decodes the colour (when wanted) and depth images of every planned frame, in
/// frame order, and hands each frame to `emit` (which returns false to stop).
pub(crate) fn decode_frames(
    c: &dyn Container,
    index: &RecordingIndex,
    want_color: bool,
    emit: &mut dyn FnMut(Decoded) -> bool,
) -> Result<()> {
    let sel = &index.selection;
    let color_frames: HashMap<u64, usize> = index
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| (f.color_index, i))
        .collect();
    let mut depth_frames: HashMap<u64, Vec<usize>> = HashMap::new();
    for (i, f) in index.frames.iter().enumerate() {
        if let Some(d) = f.depth_index {
            depth_frames.entry(d).or_default().push(i);
        }
    }
    let aligner =
        match &index.depth_alignment {
            Some((d, col, pose)) => Some(DepthAligner::new(*d, *col, *pose).map_err(|e| {
                Error::recording(c.path(), "", None, format!("depth alignment: {e}"))
            })?),
            None => None,
        };
    let undistort = match (index.intrinsics, index.distortion) {
        (Some(k), d) if !d.is_none() => Some(Undistorter::new(
            k,
            d,
            index.color_size.0,
            index.color_size.1,
        )),
        _ => None,
    };
    let depth_scale = index.depth_scale_m;
    let mut pending: BTreeMap<usize, (Option<ColorImage>, Option<Arc<DepthImage>>)> =
        BTreeMap::new();
    let mut next = 0usize;
    let has_depth = sel.depth.is_some();
    let wanted = |t: usize| (want_color && t == sel.color) || Some(t) == sel.depth;
    let mut stop = false;
    let mut fail: Option<Error> = None;
    c.for_each(&wanted, &mut |m| {
        let s = ser(c, m.topic);
        let compressed = c.topics()[m.topic].base_type() == crate::topics::COMPRESSED;
        let err = |msg: String| rec_err(c, m.topic, Some(m.index), msg);
        if m.topic == sel.color && want_color {
            let Some(&f) = color_frames.get(&m.index) else { return Ok(true) };
            let mut img = decode_color(s, compressed, m.data, index.color_size).map_err(err)?;
            if let Some(u) = &undistort {
                img = u.color(&img);
            }
            pending.entry(f).or_default().0 = Some(img);
        }
        if Some(m.topic) == sel.depth {
            let Some(fs) = depth_frames.get(&m.index) else { return Ok(true) };
            let want = index.depth_size.unwrap_or(index.color_size);
            let mut d = decode_depth(s, compressed, m.data, want, depth_scale).map_err(err)?;
            if let Some(a) = &aligner {
                d = a.align(&d).map_err(|e| err(format!("depth alignment: {e}")))?;
            }
            if let Some(u) = &undistort {
                d = u.depth(&d);
            }
            let d = Arc::new(d);
            for &f in fs {
                pending.entry(f).or_default().1 = Some(d.clone());
            }
        }
        // Emit every complete frame in order.
        while let Some(p) = pending.get(&next) {
            let complete = (!want_color || p.0.is_some()) && (!has_depth || p.1.is_some());
            if !complete {
                break;
            }
            let Some((color, depth)) = pending.remove(&next) else { break };
            if !emit(Decoded { frame: next, color, depth }) {
                stop = true;
                return Ok(false);
            }
            next += 1;
        }
        if pending.len() > MAX_PENDING {
            fail = Some(err(format!(
                "colour and depth messages are more than {MAX_PENDING} frames apart in the file; the recording cannot be streamed"
            )));
            return Ok(false);
        }
        Ok(next < index.frames.len())
    })?;
    if let Some(e) = fail {
        return Err(e);
    }
    if !stop && next < index.frames.len() {
        return Err(Error::recording(
            c.path(),
            "",
            None,
            format!(
                "the file ended before frame {} of {} was complete",
                next + 1,
                index.frames.len()
            ),
        ));
    }
    Ok(())
}

/// Decodes a colour image (raw or compressed) into RGB, checking its size.
pub fn decode_color(
    s: Serialization,
    compressed: bool,
    data: &[u8],
    want: (u32, u32),
) -> std::result::Result<ColorImage, String> {
    let img = if compressed {
        let m = CompressedImage::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        let d = image::load_from_memory(compressed_payload(&m))
            .map_err(|e| format!("cannot decode the {} image: {e}", m.format))?
            .to_rgb8();
        let (w, h) = d.dimensions();
        ColorImage {
            width: w,
            height: h,
            data: d.into_raw(),
        }
    } else {
        let m = Image::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        check_image_layout(&m)?;
        let (w, h) = (m.width as usize, m.height as usize);
        let mut out = Vec::with_capacity(w * h * 3);
        for row in m.data.chunks(m.step as usize).take(h) {
            match m.encoding.as_str() {
                "rgb8" => out.extend_from_slice(&row[..w * 3]),
                "bgr8" => row[..w * 3]
                    .chunks_exact(3)
                    .for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
                "rgba8" => row[..w * 4]
                    .chunks_exact(4)
                    .for_each(|p| out.extend_from_slice(&p[..3])),
                "bgra8" => row[..w * 4]
                    .chunks_exact(4)
                    .for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
                "mono8" | "8UC1" => row[..w]
                    .iter()
                    .for_each(|&v| out.extend_from_slice(&[v, v, v])),
                other => return Err(format!("`{other}` is not a colour encoding")),
            }
        }
        ColorImage {
            width: m.width,
            height: m.height,
            data: out,
        }
    };
    if (img.width, img.height) != want {
        return Err(format!(
            "image is {}x{} but the topic's first image is {}x{}",
            img.width, img.height, want.0, want.1
        ));
    }
    Ok(img)
}

/// Decodes a depth image (16UC1/mono16 raw units, 32FC1 metres, or a 16-bit PNG) into raw units
/// of `scale_m` metres, checking its size. Non-finite or non-positive float depth becomes 0.
pub fn decode_depth(
    s: Serialization,
    compressed: bool,
    data: &[u8],
    want: (u32, u32),
    scale_m: f64,
) -> std::result::Result<DepthImage, String> {
    let img = if compressed {
        let m = CompressedImage::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        let d = image::load_from_memory(compressed_payload(&m))
            .map_err(|e| format!("cannot decode the {} depth image: {e}", m.format))?;
        if !matches!(d.color(), image::ColorType::L16) {
            return Err(format!(
                "compressed depth must be a 16-bit grey PNG, found {:?}",
                d.color()
            ));
        }
        let d = d.to_luma16();
        let (w, h) = d.dimensions();
        DepthImage {
            width: w,
            height: h,
            data: d.into_raw(),
            scale_m,
        }
    } else {
        let m = Image::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        check_image_layout(&m)?;
        let (w, h) = (m.width as usize, m.height as usize);
        let mut out = Vec::with_capacity(w * h);
        for row in m.data.chunks(m.step as usize).take(h) {
            match m.encoding.as_str() {
                "16UC1" | "mono16" => row[..w * 2].chunks_exact(2).for_each(|p| {
                    out.push(if m.is_bigendian {
                        u16::from_be_bytes([p[0], p[1]])
                    } else {
                        u16::from_le_bytes([p[0], p[1]])
                    })
                }),
                "32FC1" => row[..w * 4].chunks_exact(4).for_each(|p| {
                    let b = [p[0], p[1], p[2], p[3]];
                    let z = if m.is_bigendian {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    } as f64;
                    let raw = z / scale_m;
                    out.push(if raw.is_finite() && raw > 0.0 {
                        raw.round().min(u16::MAX as f64) as u16
                    } else {
                        0
                    });
                }),
                other => {
                    return Err(format!(
                        "`{other}` is not a depth encoding (16UC1, mono16, 32FC1)"
                    ))
                }
            }
        }
        DepthImage {
            width: m.width,
            height: m.height,
            data: out,
            scale_m,
        }
    };
    if (img.width, img.height) != want {
        return Err(format!(
            "depth image is {}x{} but the topic's first image is {}x{}",
            img.width, img.height, want.0, want.1
        ));
    }
    Ok(img)
}
