//! A run as an MCAP file that Foxglove opens: the colour frames (JPEG), the 2D annotations (boxes,
//! ids, points, mask outlines, tails), the 3D target points in the camera frame, the camera's
//! transform and each frame's warp. Messages are JSON with JSON Schemas of the Foxglove message
//! types (`foxglove.CompressedImage`, `foxglove.ImageAnnotations`, `foxglove.SceneUpdate`,
//! `foxglove.FrameTransform`), so no protobuf toolchain is needed to write or read them.
//!
//! | topic | schema | per |
//! |---|---|---|
//! | [`TOPIC_IMAGE`] | `foxglove.CompressedImage` | frame with a colour image |
//! | [`TOPIC_ANNOTATIONS`] | `foxglove.ImageAnnotations` | frame |
//! | [`TOPIC_SCENE`] | `foxglove.SceneUpdate` | frame |
//! | [`TOPIC_WARP`] | `rotrack.Warp` | frame with a warp |
//! | [`TOPIC_TF`] | `foxglove.FrameTransform` | once |
//! | [`TOPIC_CALIBRATION`] | `foxglove.CameraCalibration` | frame with intrinsics |
//!
//! Times are the source's own: a recording's header stamps (nanoseconds since the epoch, so the
//! file overlays the recording in Foxglove), a dataset's absolute times; sources without absolute
//! times (folders, videos) start at 0.

use std::collections::BTreeMap;
use std::path::Path;

use rotrack_core::{
    ColorImage, Error, Intrinsics, PointSource, Result, TrackMask, TrackOutput, Warp,
};
use rotrack_io::recording::{ChunkCompression, McapWriter};
use rotrack_io::FrameSource;
use serde_json::{json, Value};

use crate::annotate::id_color;

/// Topic of the colour frames.
pub const TOPIC_IMAGE: &str = "/camera/color/image/compressed";
/// Topic of the 2D annotations.
pub const TOPIC_ANNOTATIONS: &str = "/rotrack/annotations";
/// Topic of the 3D target points.
pub const TOPIC_SCENE: &str = "/rotrack/scene";
/// Topic of each frame's warp (previous frame's pixels to this frame's).
pub const TOPIC_WARP: &str = "/rotrack/warp";
/// Topic of the camera's transform.
pub const TOPIC_TF: &str = "/tf";
/// Topic of the colour camera's calibration (for the 3D panel to place the image).
pub const TOPIC_CALIBRATION: &str = "/camera/color/camera_info";
/// The frame of the images and 3D points (x right, y down, z forward).
pub const CAMERA_FRAME: &str = "camera_color_optical_frame";
/// The parent of [`CAMERA_FRAME`] in the transform (x forward, y left, z up; REP 103).
pub const BODY_FRAME: &str = "camera_link";

/// The schema name and JSON Schema of each topic.
fn schemas() -> [(&'static str, &'static str, Value); 6] {
    let num = || json!({"type": "number"});
    let time = || {
        json!({"type": "object", "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
    };
    let color = || json!({"type": "object", "properties": {"r": num(), "g": num(), "b": num(), "a": num()}});
    let point2 = || json!({"type": "object", "properties": {"x": num(), "y": num()}});
    let vec3 = || json!({"type": "object", "properties": {"x": num(), "y": num(), "z": num()}});
    let quat = || json!({"type": "object", "properties": {"x": num(), "y": num(), "z": num(), "w": num()}});
    let pose =
        || json!({"type": "object", "properties": {"position": vec3(), "orientation": quat()}});
    let array = |items: Value| json!({"type": "array", "items": items});
    let object = |title: &str, props: Value| {
        json!({"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
               "type": "object", "properties": props})
    };
    let image = object(
        "foxglove.CompressedImage",
        json!({"timestamp": time(), "frame_id": {"type": "string"},
               "data": {"type": "string", "contentEncoding": "base64"},
               "format": {"type": "string"}}),
    );
    let annotations = object(
        "foxglove.ImageAnnotations",
        json!({
            "circles": array(json!({"type": "object", "properties": {
                "timestamp": time(), "position": point2(), "diameter": num(), "thickness": num(),
                "fill_color": color(), "outline_color": color()}})),
            "points": array(json!({"type": "object", "properties": {
                "timestamp": time(),
                "type": {"type": "integer", "description": "0 unknown, 1 points, 2 line loop, 3 line strip, 4 line list"},
                "points": array(point2()), "outline_color": color(),
                "outline_colors": array(color()), "fill_color": color(), "thickness": num()}})),
            "texts": array(json!({"type": "object", "properties": {
                "timestamp": time(), "position": point2(), "text": {"type": "string"},
                "font_size": num(), "text_color": color(), "background_color": color()}}))
        }),
    );
    let scene = object(
        "foxglove.SceneUpdate",
        json!({
            "deletions": array(json!({"type": "object", "properties": {
                "timestamp": time(),
                "type": {"type": "integer", "description": "0 matching id, 1 all"},
                "id": {"type": "string"}}})),
            "entities": array(json!({"type": "object", "properties": {
                "timestamp": time(), "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": time(), "frame_locked": {"type": "boolean"},
                "metadata": array(json!({"type": "object", "properties": {
                    "key": {"type": "string"}, "value": {"type": "string"}}})),
                "spheres": array(json!({"type": "object", "properties": {
                    "pose": pose(), "size": vec3(), "color": color()}})),
                "texts": array(json!({"type": "object", "properties": {
                    "pose": pose(), "billboard": {"type": "boolean"}, "font_size": num(),
                    "scale_invariant": {"type": "boolean"}, "color": color(),
                    "text": {"type": "string"}}}))}}))
        }),
    );
    let warp = object(
        "rotrack.Warp",
        json!({"timestamp": time(), "frame": {"type": "integer"},
               "kind": {"type": "string", "enum": ["affine", "homography"]},
               "matrix": {"type": "array", "items": num(), "minItems": 9, "maxItems": 9,
                          "description": "3x3 row-major: previous frame's pixels to this frame's"}}),
    );
    let tf = object(
        "foxglove.FrameTransform",
        json!({"timestamp": time(), "parent_frame_id": {"type": "string"},
               "child_frame_id": {"type": "string"}, "translation": vec3(), "rotation": quat()}),
    );
    let nums = |n: usize| json!({"type": "array", "items": num(), "minItems": n, "maxItems": n});
    let calibration = object(
        "foxglove.CameraCalibration",
        json!({"timestamp": time(), "frame_id": {"type": "string"},
               "width": {"type": "integer"}, "height": {"type": "integer"},
               "distortion_model": {"type": "string"}, "D": array(num()),
               "K": nums(9), "R": nums(9), "P": nums(12)}),
    );
    [
        (TOPIC_IMAGE, "foxglove.CompressedImage", image),
        (TOPIC_CALIBRATION, "foxglove.CameraCalibration", calibration),
        (TOPIC_ANNOTATIONS, "foxglove.ImageAnnotations", annotations),
        (TOPIC_SCENE, "foxglove.SceneUpdate", scene),
        (TOPIC_WARP, "rotrack.Warp", warp),
        (TOPIC_TF, "foxglove.FrameTransform", tf),
    ]
}

/// What a [`FoxgloveWriter`] wrote: messages per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct VizCounts {
    /// Frames written.
    pub frames: u64,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
}

/// Writes a run's frames as Foxglove messages into an MCAP file (which appears under its name only
/// when [`finish`](Self::finish) succeeds).
pub struct FoxgloveWriter {
    mcap: McapWriter,
    channels: Vec<(&'static str, u16)>,
    counts: VizCounts,
    jpeg_quality: u8,
    origin_ns: i64,
}

impl std::fmt::Debug for FoxgloveWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FoxgloveWriter")
            .field("counts", &self.counts)
            .finish()
    }
}

/// `{sec, nsec}` of a time in nanoseconds.
fn stamp_of(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

/// Nanoseconds of `origin_ns` plus `t` seconds ([`rotrack_io::stamp_ns`]), clamped to 0.
fn ns_of(t: f64, origin_ns: i64) -> u64 {
    rotrack_io::stamp_ns(origin_ns, t).max(0) as u64
}

fn rgba(c: [u8; 3], a: f64) -> Value {
    json!({"r": c[0] as f64 / 255.0, "g": c[1] as f64 / 255.0, "b": c[2] as f64 / 255.0, "a": a})
}

/// Standard base64 (RFC 4648, with padding), what JSON-encoded `bytes` fields carry.
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// At most `max` boundary pixels of `mask` (pixels inside with a 4-neighbour outside), in frame
/// coordinates, evenly subsampled.
fn boundary(mask: &TrackMask, max: usize) -> Vec<(f64, f64)> {
    let mut pts = Vec::new();
    for cy in 0..mask.height as i64 {
        for cx in 0..mask.width as i64 {
            let (x, y) = (mask.x as i64 + cx, mask.y as i64 + cy);
            if mask.contains(x, y)
                && !(mask.contains(x - 1, y)
                    && mask.contains(x + 1, y)
                    && mask.contains(x, y - 1)
                    && mask.contains(x, y + 1))
            {
                pts.push((x as f64 + 0.5, y as f64 + 0.5));
            }
        }
    }
    if pts.len() > max {
        let step = pts.len().div_ceil(max);
        pts = pts.into_iter().step_by(step).collect();
    }
    pts
}

fn source_label(s: PointSource) -> &'static str {
    s.label()
}

impl FoxgloveWriter {
    /// Creates the file with its six topics.
    pub fn create(path: &Path, compression: ChunkCompression) -> Result<Self> {
        let mut mcap = McapWriter::create_with_profile(path, compression, "")?;
        let mut channels = Vec::new();
        for (topic, name, schema) in schemas() {
            let text = serde_json::to_vec(&schema)
                .map_err(|e| Error::parse(path, 0, format!("schema {name}: {e}")))?;
            channels.push((
                topic,
                mcap.add_channel(topic, name, "jsonschema", &text, "json")?,
            ));
        }
        Ok(FoxgloveWriter {
            mcap,
            channels,
            counts: VizCounts::default(),
            jpeg_quality: 85,
            origin_ns: 0,
        })
    }

    /// Makes frame times relative to this absolute time (nanoseconds, the source's clock):
    /// [`rotrack_io::FrameSource::time_origin_ns`]. Without it times are written as given.
    pub fn set_time_origin_ns(&mut self, origin_ns: Option<i64>) {
        self.origin_ns = origin_ns.unwrap_or(0);
    }

    fn send(&mut self, topic: &'static str, time_s: f64, msg: &Value) -> Result<()> {
        let channel = self
            .channels
            .iter()
            .find(|(t, _)| *t == topic)
            .map(|(_, c)| *c)
            .ok_or_else(|| Error::component("viz", format!("internal: no channel for {topic}")))?;
        let bytes = serde_json::to_vec(msg)
            .map_err(|e| Error::component("viz", format!("encoding a {topic} message: {e}")))?;
        self.mcap
            .write(channel, ns_of(time_s, self.origin_ns), &bytes)?;
        *self.counts.messages.entry(topic.to_string()).or_default() += 1;
        Ok(())
    }

    /// Writes one frame at `time_s` (seconds after the time origin): its colour image when given,
    /// with the camera calibration when `intrinsics` are known, the annotations and 3D points of
    /// `tracks` (this frame's), the outlines of `masks` (this frame's) and its warp.
    #[allow(clippy::too_many_arguments)]
    pub fn write_frame(
        &mut self,
        frame: u32,
        time_s: f64,
        color: Option<&ColorImage>,
        intrinsics: Option<&Intrinsics>,
        tracks: &[&TrackOutput],
        masks: &[&TrackMask],
        warp: Option<&Warp>,
    ) -> Result<()> {
        if self.counts.frames == 0 {
            // camera_link -> optical frame: z forward becomes x forward, x right becomes -y.
            let tf = json!({"timestamp": stamp_of(ns_of(time_s, self.origin_ns)), "parent_frame_id": BODY_FRAME,
                "child_frame_id": CAMERA_FRAME, "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                "rotation": {"x": -0.5, "y": 0.5, "z": -0.5, "w": 0.5}});
            self.send(TOPIC_TF, time_s, &tf)?;
        }
        let stamp = stamp_of(ns_of(time_s, self.origin_ns));
        if let (Some(img), Some(k)) = (color, intrinsics) {
            // The source's images are undistorted (or had no distortion): no D.
            let msg = json!({"timestamp": stamp, "frame_id": CAMERA_FRAME,
                "width": img.width, "height": img.height, "distortion_model": "plumb_bob",
                "D": [0.0, 0.0, 0.0, 0.0, 0.0],
                "K": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
                "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "P": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]});
            self.send(TOPIC_CALIBRATION, time_s, &msg)?;
        }
        if let Some(img) = color {
            let mut jpeg = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, self.jpeg_quality)
                .encode(
                    &img.data,
                    img.width,
                    img.height,
                    image::ExtendedColorType::Rgb8,
                )
                .map_err(|e| Error::frame(frame, format!("encoding the JPEG: {e}")))?;
            let msg = json!({"timestamp": stamp, "frame_id": CAMERA_FRAME,
                             "data": base64(&jpeg), "format": "jpeg"});
            self.send(TOPIC_IMAGE, time_s, &msg)?;
        }
        let (mut circles, mut points, mut texts) = (Vec::new(), Vec::new(), Vec::new());
        for t in tracks {
            let c = id_color(t.id);
            let b = &t.bbox;
            points.push(json!({"timestamp": stamp, "type": 2, "thickness": 2.0,
                "points": [{"x": b.x1, "y": b.y1}, {"x": b.x2, "y": b.y1},
                           {"x": b.x2, "y": b.y2}, {"x": b.x1, "y": b.y2}],
                "outline_color": rgba(c, 1.0), "outline_colors": [], "fill_color": rgba(c, 0.0)}));
            texts.push(
                json!({"timestamp": stamp, "position": {"x": b.x1, "y": b.y1 - 2.0},
                "text": format!("#{} {:.2}", t.id, t.score), "font_size": 14.0,
                "text_color": rgba([0, 0, 0], 1.0), "background_color": rgba(c, 1.0)}),
            );
            if let Some(p) = t.point {
                circles.push(json!({"timestamp": stamp,
                    "position": {"x": p.pixel.0, "y": p.pixel.1}, "diameter": 9.0,
                    "thickness": 2.0, "fill_color": rgba(c, 1.0),
                    "outline_color": rgba([20, 20, 20], 1.0)}));
                texts.push(json!({"timestamp": stamp,
                    "position": {"x": b.x1, "y": b.y2 + 14.0},
                    "text": format!("{} {:+.2} {:+.2} {:.2} ±{:.2} m", source_label(p.source),
                                    p.xyz[0], p.xyz[1], p.xyz[2], p.sigma_m),
                    "font_size": 12.0, "text_color": rgba(c, 1.0),
                    "background_color": rgba([0, 0, 0], 0.6)}));
            }
        }
        for m in masks {
            let pts: Vec<Value> = boundary(m, 600)
                .into_iter()
                .map(|(x, y)| json!({"x": x, "y": y}))
                .collect();
            points.push(
                json!({"timestamp": stamp, "type": 1, "thickness": 2.0, "points": pts,
                "outline_color": rgba(id_color(m.id), 1.0), "outline_colors": [],
                "fill_color": rgba(id_color(m.id), 1.0)}),
            );
        }
        let ann = json!({"circles": circles, "points": points, "texts": texts});
        self.send(TOPIC_ANNOTATIONS, time_s, &ann)?;
        let entities: Vec<Value> = tracks
            .iter()
            .filter_map(|t| {
                let p = t.point.filter(|p| p.source != PointSource::NoDepth)?;
                let c = id_color(t.id);
                let at = json!({"position": {"x": p.xyz[0], "y": p.xyz[1], "z": p.xyz[2]},
                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
                let above = json!({"position": {"x": p.xyz[0], "y": p.xyz[1] - 0.25, "z": p.xyz[2]},
                                   "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
                Some(json!({"timestamp": stamp, "frame_id": CAMERA_FRAME,
                    "id": format!("track-{}", t.id), "lifetime": {"sec": 0, "nsec": 0},
                    "frame_locked": false,
                    "metadata": [{"key": "source", "value": source_label(p.source)},
                                 {"key": "sigma_m", "value": format!("{:.3}", p.sigma_m)}],
                    "spheres": [{"pose": at, "size": {"x": 0.15, "y": 0.15, "z": 0.15},
                                 "color": rgba(c, 1.0)}],
                    "texts": [{"pose": above, "billboard": true, "font_size": 14.0,
                               "scale_invariant": true, "color": rgba(c, 1.0),
                               "text": format!("#{}", t.id)}]}))
            })
            .collect();
        let scene = json!({"deletions": [{"timestamp": stamp, "type": 1, "id": ""}],
                           "entities": entities});
        self.send(TOPIC_SCENE, time_s, &scene)?;
        if let Some(w) = warp {
            let (kind, m) = match w {
                Warp::Affine(a) => (
                    "affine",
                    [
                        a.m[0][0], a.m[0][1], a.m[0][2], a.m[1][0], a.m[1][1], a.m[1][2], 0.0, 0.0,
                        1.0,
                    ],
                ),
                Warp::Homography(h) => (
                    "homography",
                    [
                        h[0][0], h[0][1], h[0][2], h[1][0], h[1][1], h[1][2], h[2][0], h[2][1],
                        h[2][2],
                    ],
                ),
            };
            let msg = json!({"timestamp": stamp, "frame": frame, "kind": kind, "matrix": m});
            self.send(TOPIC_WARP, time_s, &msg)?;
        }
        self.counts.frames += 1;
        Ok(())
    }

    /// Writes the summary and moves the file to its name; returns what was written.
    pub fn finish(self) -> Result<VizCounts> {
        self.mcap.finish()?;
        Ok(self.counts)
    }
}

/// Writes a whole run: every frame of `source` (read again, with its colour images) with the
/// `tracks` and `masks` of the run and, when given, one warp per frame (`warps[i]` for frame
/// `i + 1`). Returns what was written.
pub fn write_run(
    path: &Path,
    source: &mut dyn FrameSource,
    tracks: &[TrackOutput],
    masks: &[TrackMask],
    warps: &[Warp],
    compression: ChunkCompression,
) -> Result<VizCounts> {
    let mut by_frame: BTreeMap<u32, Vec<&TrackOutput>> = BTreeMap::new();
    for t in tracks {
        by_frame.entry(t.frame).or_default().push(t);
    }
    let mut masks_by_frame: BTreeMap<u32, Vec<&TrackMask>> = BTreeMap::new();
    for m in masks {
        masks_by_frame.entry(m.frame).or_default().push(m);
    }
    let mut w = FoxgloveWriter::create(path, compression)?;
    w.set_time_origin_ns(source.time_origin_ns());
    while let Some(frame) = source.next_frame(true) {
        let frame = frame?;
        let i = frame.index;
        w.write_frame(
            i,
            frame.timestamp,
            frame.color.as_deref(),
            frame.intrinsics.as_ref(),
            by_frame.get(&i).map(Vec::as_slice).unwrap_or(&[]),
            masks_by_frame.get(&i).map(Vec::as_slice).unwrap_or(&[]),
            warps.get(i as usize - 1),
        )?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o, "{i}");
        }
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn times_split_into_seconds_and_nanoseconds() {
        let time = |t: f64| stamp_of(ns_of(t, 0));
        assert_eq!(time(1.5), json!({"sec": 1, "nsec": 500_000_000}));
        assert_eq!(time(-3.0), json!({"sec": 0, "nsec": 0}));
        assert_eq!(time(f64::NAN), json!({"sec": 0, "nsec": 0}));
        // A recording's origin: 1.7e9 s since the epoch plus 1.5 s, to the nanosecond.
        let origin = 1_700_000_000_123_456_789;
        assert_eq!(ns_of(1.5, origin), 1_700_000_001_623_456_789);
        assert_eq!(
            stamp_of(ns_of(0.25, origin)),
            json!({"sec": 1_700_000_000u64, "nsec": 373_456_789})
        );
    }

    #[test]
    fn mask_boundary_is_subsampled_to_the_limit() {
        let m = TrackMask {
            frame: 1,
            id: 1,
            x: 10,
            y: 20,
            width: 30,
            height: 30,
            data: vec![1; 900],
            background: Vec::new(),
        };
        let all = boundary(&m, 10_000);
        assert_eq!(all.len(), 4 * 30 - 4);
        assert!(all
            .iter()
            .all(|&(x, y)| (10.0..40.0).contains(&x) && (20.0..50.0).contains(&y)));
        assert!(boundary(&m, 20).len() <= 20);
    }
}
