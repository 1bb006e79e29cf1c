//! [`RecordingSource`]: frames assembled from a recording's image, depth, IMU, camera-info and
//! transform topics.
//!
//! Opening reads the recording once (the *index* pass): every header stamp of the image topics
//! (images themselves are not decoded), every IMU sample, the camera infos and `/tf_static`. It
//! checks what a tracker run depends on — stamps that increase on each topic, camera infos that
//! match the images, IMU and camera time spans that overlap, transforms that are rotations — so a
//! bad recording fails before the first frame, naming the file, topic and message index. Frames
//! are then decoded by a thread of their own while the tracker runs (the *frame* pass), in the
//! order of the colour stamps, each paired with the depth image of nearest stamp.
//!
//! Times: frame and IMU times are seconds from the first colour frame's stamp, computed from
//! integer nanoseconds (`(stamp - first) / 1e9`), so they do not lose precision to the epoch and
//! a recording written from a folder sequence reads back the same times.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;

use rotrack_core::rotation::{mat_mul, mat_vec, transpose, Mat3};
use rotrack_core::{
    ColorImage, DepthImage, Error, Frame, ImuExtrinsics, ImuSample, Intrinsics, Result,
};

use super::msgs::{self, CameraInfo, CompressedImage, Image, Imu, RosMessage, TfMessage};
use super::topics::{check_rotation, select_topics, SourceOptions, StampSource, TopicSelection};
use super::{Container, RawMessage, Serialization, TopicInfo};
use crate::align::{CameraModel, DepthAligner, Pose};
use crate::camera_model::Distortion;
use crate::imu_stream::ImuStream;
use crate::mot::SeqInfo;
use crate::source::FrameSource;
use crate::undistort::Undistorter;

/// Seconds between two nanosecond stamps, exact in integers before the one division.
pub fn ns_to_s(ns: i64) -> f64 {
    ns as f64 / 1e9
}

/// What the index pass found; also what `rotrack inspect` reports.
#[derive(Debug, Clone)]
pub struct RecordingIndex {
    /// The file.
    pub path: PathBuf,
    /// `MCAP` or `ROS 1 bag`.
    pub format: &'static str,
    /// All topics of the file.
    pub topics: Vec<TopicInfo>,
    /// The topics chosen.
    pub selection: TopicSelection,
    /// Stamp (ns) of the first colour frame: time 0 of the frames.
    pub t0_ns: i64,
    /// The frames: colour message index, stamp, and the depth message index paired with it.
    pub frames: Vec<PlannedFrame>,
    /// Colour frames dropped because no depth image was near enough.
    pub frames_without_depth: usize,
    /// Colour image size and encoding (from the first colour message).
    pub color_size: (u32, u32),
    /// The colour encoding (`rgb8`, `jpeg`, ...).
    pub color_encoding: String,
    /// Depth image size and encoding, when there is depth.
    pub depth_size: Option<(u32, u32)>,
    /// The depth encoding.
    pub depth_encoding: Option<String>,
    /// Colour intrinsics (from the colour camera info).
    pub intrinsics: Option<Intrinsics>,
    /// Colour lens distortion.
    pub distortion: Distortion,
    /// How depth gets aligned to colour, when it is not already.
    pub depth_alignment: Option<(CameraModel, CameraModel, Pose)>,
    /// The merged IMU samples (IMU clock, seconds from `t0_ns`).
    pub imu: Vec<ImuSample>,
    /// The IMU-to-colour rotation and clock offset, when there is an IMU.
    pub imu_extrinsics: Option<ImuExtrinsics>,
    /// The colour topic's time span, seconds from `t0_ns`.
    pub camera_span: (f64, f64),
    /// The IMU time span, seconds from `t0_ns`.
    pub imu_span: Option<(f64, f64)>,
    /// Static transforms seen (parent, child).
    pub transforms: Vec<(String, String)>,
    /// Metres per raw unit of 16-bit depth.
    pub depth_scale_m: f64,
}

/// One frame to assemble.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedFrame {
    /// Index of the colour message on its topic.
    pub color_index: u64,
    /// Its stamp, ns.
    pub stamp_ns: i64,
    /// Index of the paired depth message, when there is depth.
    pub depth_index: Option<u64>,
}

fn rec_err(c: &dyn Container, topic: usize, index: Option<u64>, msg: impl Into<String>) -> Error {
    Error::recording(c.path(), c.topics()[topic].name.clone(), index, msg)
}

fn ser(c: &dyn Container, topic: usize) -> Serialization {
    c.topics()[topic]
        .serialization
        .unwrap_or(Serialization::Cdr)
}

#[derive(Default)]
struct ImuRows {
    rows: Vec<(i64, [f64; 3], [f64; 3])>,
    frame_id: String,
}

/// Reads the index of a recording (see the module docs).
pub fn index_recording(c: &dyn Container, o: &SourceOptions) -> Result<RecordingIndex> {
    o.check()
        .map_err(|m| Error::recording(c.path(), "", None, format!("[source] {m}")))?;
    let sel = select_topics(c, o)?;
    let mut color: Vec<(u64, i64)> = Vec::new();
    let mut depth: Vec<(u64, i64)> = Vec::new();
    let mut color_first: Option<((u32, u32), String)> = None;
    let mut depth_first: Option<((u32, u32), String)> = None;
    let mut depth_frame = String::new();
    let mut color_frame = String::new();
    let mut infos: HashMap<usize, CameraInfo> = HashMap::new();
    let mut imu = ImuRows::default();
    let mut gyro = ImuRows::default();
    let mut accel = ImuRows::default();
    let mut tf: Vec<msgs::TransformStamped> = Vec::new();
    let mut last_stamp: HashMap<usize, i64> = HashMap::new();
    // The RealSense Viewer states its depth unit as an option value on its own topic.
    let depth_units_topic = c.topics().iter().position(|t| {
        t.name.ends_with("/option/Depth Units/value")
            && t.base_type() == "std_msgs/Float32"
            && t.serialization.is_some()
    });
    let mut depth_units: Option<f64> = None;
    let wanted = |t: usize| {
        t == sel.color
            || Some(t) == sel.depth
            || Some(t) == sel.imu
            || Some(t) == sel.gyro
            || Some(t) == sel.accel
            || Some(t) == sel.color_info
            || Some(t) == sel.depth_info
            || sel.tf.contains(&t)
            || Some(t) == depth_units_topic
    };
    let stamps = o.stamps;
    c.for_each(&wanted, &mut |m: RawMessage<'_>| {
        let s = ser(c, m.topic);
        let err = |msg: String| rec_err(c, m.topic, Some(m.index), msg);
        let decode_err = |e: msgs::MsgError| err(format!("cannot decode: {e}"));
        let stamp_of = |header_ns: i64| match stamps {
            StampSource::Header => header_ns,
            StampSource::Log => m.log_time_ns as i64,
        };
        let mut monotonic = |stamp: i64| -> Result<()> {
            if let Some(prev) = last_stamp.insert(m.topic, stamp) {
                if stamp <= prev {
                    return Err(err(format!(
                        "stamp {} s does not come after the previous message's {} s; stamps must increase on each topic",
                        ns_to_s(stamp),
                        ns_to_s(prev)
                    )));
                }
            }
            Ok(())
        };
        if m.topic == sel.color || Some(m.topic) == sel.depth {
            let is_color = m.topic == sel.color;
            let stamp = stamp_of(msgs::header_stamp_ns(s, m.data).map_err(decode_err)?);
            monotonic(stamp)?;
            let (first, list, frame) = if is_color {
                (&mut color_first, &mut color, &mut color_frame)
            } else {
                (&mut depth_first, &mut depth, &mut depth_frame)
            };
            if first.is_none() {
                let (size, enc, frame_id) = peek_image(c, m.topic, s, m.data).map_err(&err)?;
                *first = Some((size, enc));
                *frame = frame_id;
            }
            list.push((m.index, stamp));
        } else if Some(m.topic) == sel.color_info || Some(m.topic) == sel.depth_info {
            if let std::collections::hash_map::Entry::Vacant(v) = infos.entry(m.topic) {
                v.insert(CameraInfo::decode(s, m.data).map_err(decode_err)?);
            }
        } else if Some(m.topic) == depth_units_topic {
            if depth_units.is_none() {
                // The f32's shortest decimal (0.001, not 0.0010000000474974513).
                let f = msgs::Float32::decode(s, m.data).map_err(decode_err)?.data;
                let v: f64 = f.to_string().parse().unwrap_or(f as f64);
                if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                    return Err(err(format!("depth unit {v} m is not in (0, 1]")));
                }
                depth_units = Some(v);
            }
        } else if sel.tf.contains(&m.topic) {
            let t = TfMessage::decode(s, m.data).map_err(decode_err)?;
            tf.extend(t.transforms);
        } else {
            let x = Imu::decode(s, m.data).map_err(decode_err)?;
            let stamp = stamp_of(x.header.stamp_ns);
            monotonic(stamp)?;
            let v = |a: [f64; 3], what: &str| -> Result<[f64; 3]> {
                if a.iter().all(|v| v.is_finite()) {
                    Ok(a)
                } else {
                    Err(err(format!("{what} {a:?} is not finite")))
                }
            };
            let rows = if Some(m.topic) == sel.imu {
                &mut imu
            } else if Some(m.topic) == sel.gyro {
                &mut gyro
            } else {
                &mut accel
            };
            if rows.rows.is_empty() {
                rows.frame_id = x.header.frame_id.clone();
            }
            rows.rows.push((
                stamp,
                v(x.angular_velocity, "angular_velocity")?,
                v(x.linear_acceleration, "linear_acceleration")?,
            ));
        }
        Ok(true)
    })?;

    let Some(((cw, ch), color_encoding)) = color_first else {
        return Err(rec_err(
            c,
            sel.color,
            None,
            "the colour topic has no messages",
        ));
    };
    let t0_ns = color[0].1;
    let rel = |ns: i64| ns_to_s(ns - t0_ns);

    // Pair each colour frame with the depth image of nearest stamp.
    let mut frames = Vec::with_capacity(color.len());
    let mut frames_without_depth = 0;
    let median_dt = median_interval(&color);
    if let Some(dt) = median_dt {
        if dt <= 0 {
            return Err(rec_err(c, sel.color, None, "colour stamps do not advance"));
        }
    }
    let tol_ns = match (o.depth_tolerance_s, median_dt) {
        (Some(t), _) => (t * 1e9) as i64,
        (None, Some(dt)) => dt / 2,
        (None, None) => 20_000_000,
    };
    if sel.depth.is_some() && depth.is_empty() {
        return Err(rec_err(
            c,
            sel.depth.unwrap_or(sel.color),
            None,
            "the depth topic has no messages",
        ));
    }
    let mut j = 0usize;
    for &(ci, stamp) in &color {
        if sel.depth.is_none() {
            frames.push(PlannedFrame {
                color_index: ci,
                stamp_ns: stamp,
                depth_index: None,
            });
            continue;
        }
        while j + 1 < depth.len() && (depth[j + 1].1 - stamp).abs() <= (depth[j].1 - stamp).abs() {
            j += 1;
        }
        if (depth[j].1 - stamp).abs() <= tol_ns {
            frames.push(PlannedFrame {
                color_index: ci,
                stamp_ns: stamp,
                depth_index: Some(depth[j].0),
            });
        } else {
            frames_without_depth += 1;
        }
    }
    if frames.is_empty() {
        return Err(rec_err(
            c,
            sel.color,
            None,
            format!(
                "no colour frame has a depth image within {} s",
                ns_to_s(tol_ns)
            ),
        ));
    }
    if frames_without_depth > 0 {
        tracing::warn!(
            recording = %c.path().display(),
            dropped = frames_without_depth,
            "colour frames without a depth image within {} s are skipped",
            ns_to_s(tol_ns)
        );
    }

    // Camera infos.
    let color_info = sel.color_info.and_then(|t| infos.get(&t).cloned());
    let (intrinsics, distortion) = match &color_info {
        Some(ci) => {
            check_info_size(
                c,
                sel.color_info.unwrap_or(sel.color),
                ci,
                (cw, ch),
                "colour",
            )?;
            let d = Distortion::from_named(&ci.distortion_model, &ci.d)
                .map_err(|m| rec_err(c, sel.color_info.unwrap_or(sel.color), Some(0), m))?;
            (
                Some(intrinsics_of(c, sel.color_info.unwrap_or(sel.color), ci)?),
                d,
            )
        }
        None => (None, Distortion::None),
    };
    let tree = TfTree::new(&tf);

    // Depth alignment: not needed for an aligned topic or a depth camera identical to colour.
    let mut depth_alignment = None;
    if let (Some(dt), Some(((dw, dh), _))) = (sel.depth, &depth_first) {
        let depth_info = sel.depth_info.and_then(|t| infos.get(&t).cloned());
        let same_camera = match (&depth_info, &color_info) {
            (Some(d), Some(col)) => d.k == col.k && (d.width, d.height) == (col.width, col.height),
            (None, _) => true,
            _ => false,
        };
        if !sel.depth_named_aligned && !same_camera {
            let (Some(di), Some(k)) = (depth_info.as_ref(), intrinsics) else {
                return Err(rec_err(
                    c,
                    dt,
                    None,
                    "depth is not aligned to colour and there is no colour camera_info to align it with",
                ));
            };
            let info_topic = sel.depth_info.unwrap_or(dt);
            check_info_size(c, info_topic, di, (*dw, *dh), "depth")?;
            let dd = Distortion::from_named(&di.distortion_model, &di.d)
                .map_err(|m| rec_err(c, info_topic, Some(0), m))?;
            let pose = match (o.depth_to_color_rotation, o.depth_to_color_translation) {
                (Some(r), t) => Pose {
                    rotation: r,
                    translation: t.unwrap_or([0.0; 3]),
                },
                (None, Some(_)) => {
                    return Err(Error::recording(
                        c.path(),
                        "",
                        None,
                        "[source] depth_to_color_translation needs depth_to_color_rotation too",
                    ))
                }
                (None, None) => tree.pose(&depth_frame, &color_frame).ok_or_else(|| {
                    Error::recording(
                        c.path(),
                        "",
                        None,
                        format!(
                            "depth is not aligned to colour and /tf_static has no transform from `{depth_frame}` to `{color_frame}` (frames seen: {}); record /tf_static or state [source] depth_to_color_rotation and depth_to_color_translation",
                            tree.frames()
                        ),
                    )
                })?,
            };
            depth_alignment = Some((
                CameraModel {
                    intrinsics: intrinsics_of(c, info_topic, di)?,
                    distortion: dd,
                    width: *dw,
                    height: *dh,
                },
                CameraModel {
                    intrinsics: k,
                    distortion,
                    width: cw,
                    height: ch,
                },
                pose,
            ));
        } else if (*dw, *dh) != (cw, ch) {
            return Err(rec_err(
                c,
                dt,
                Some(0),
                format!("aligned depth is {dw}x{dh} but colour is {cw}x{ch}"),
            ));
        }
    }

    // IMU: one combined stream, or gyro with the accelerometer interpolated onto its stamps.
    let (rows, imu_frame) = if !imu.rows.is_empty() {
        (imu.rows, imu.frame_id)
    } else if !gyro.rows.is_empty() {
        let merged = merge_accel(&gyro.rows, &accel.rows);
        (merged, gyro.frame_id)
    } else {
        (Vec::new(), String::new())
    };
    if sel.imu.or(sel.gyro).is_some() && rows.is_empty() {
        return Err(rec_err(
            c,
            sel.imu.or(sel.gyro).unwrap_or(sel.color),
            None,
            "the IMU topic has no messages",
        ));
    }
    let imu_samples: Vec<ImuSample> = rows
        .iter()
        .map(|&(t, g, a)| ImuSample {
            t: rel(t),
            gyro: g,
            accel: a,
        })
        .collect();
    let camera_span = (0.0, rel(color[color.len() - 1].1));
    let imu_span = imu_samples
        .first()
        .zip(imu_samples.last())
        .map(|(a, b)| (a.t, b.t));
    let mut imu_extrinsics = None;
    if let Some((a, b)) = imu_span {
        let (ca, cb) = (
            camera_span.0 + o.time_offset_s,
            camera_span.1 + o.time_offset_s,
        );
        if b < ca || a > cb {
            return Err(Error::recording(
                c.path(),
                "",
                None,
                format!(
                    "the IMU and camera stamps do not overlap: camera {} .. {} s, IMU {} .. {} s (absolute, ns since the epoch: camera from {t0_ns}); a clock or unit mismatch?",
                    camera_span.0 + ns_to_s(t0_ns), camera_span.1 + ns_to_s(t0_ns), a + ns_to_s(t0_ns), b + ns_to_s(t0_ns)
                ),
            ));
        }
        let rotation = match o.imu_rotation {
            Some(r) => r,
            None => tree
                .pose(&imu_frame, &color_frame)
                .map(|p| p.rotation)
                .ok_or_else(|| {
                    Error::recording(
                        c.path(),
                        "",
                        None,
                        format!(
                            "/tf_static has no transform from the IMU frame `{imu_frame}` to the colour frame `{color_frame}` (frames seen: {}); record /tf_static or state [source] imu_rotation",
                            tree.frames()
                        ),
                    )
                })?,
        };
        check_rotation(&rotation).map_err(|m| {
            Error::recording(
                c.path(),
                "/tf_static",
                None,
                format!("IMU-to-colour rotation {m}"),
            )
        })?;
        imu_extrinsics = Some(ImuExtrinsics {
            imu_to_camera: rotation,
            time_offset_s: o.time_offset_s,
            gyro_scale: [1.0; 3],
        });
    }
    Ok(RecordingIndex {
        path: c.path().to_path_buf(),
        format: c.format(),
        topics: c.topics().to_vec(),
        selection: sel,
        t0_ns,
        frames,
        frames_without_depth,
        color_size: (cw, ch),
        color_encoding,
        depth_size: depth_first.as_ref().map(|d| d.0),
        depth_encoding: depth_first.map(|d| d.1),
        intrinsics,
        distortion,
        depth_alignment,
        imu: imu_samples,
        imu_extrinsics,
        camera_span,
        imu_span,
        transforms: tf
            .iter()
            .map(|t| (t.header.frame_id.clone(), t.child_frame_id.clone()))
            .collect(),
        depth_scale_m: o.depth_scale_m.or(depth_units).unwrap_or(0.001),
    })
}

fn median_interval(stamps: &[(u64, i64)]) -> Option<i64> {
    let mut d: Vec<i64> = stamps.windows(2).map(|w| w[1].1 - w[0].1).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_unstable();
    Some(d[d.len() / 2])
}

fn check_info_size(
    c: &dyn Container,
    topic: usize,
    info: &CameraInfo,
    size: (u32, u32),
    what: &str,
) -> Result<()> {
    if (info.width, info.height) != size {
        return Err(rec_err(
            c,
            topic,
            Some(0),
            format!(
                "camera_info is {}x{} but the {what} images are {}x{}",
                info.width, info.height, size.0, size.1
            ),
        ));
    }
    Ok(())
}

fn intrinsics_of(c: &dyn Container, topic: usize, info: &CameraInfo) -> Result<Intrinsics> {
    let k = &info.k;
    let i = Intrinsics {
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
    };
    if !(i.fx.is_finite()
        && i.fy.is_finite()
        && i.fx > 0.0
        && i.fy > 0.0
        && i.cx.is_finite()
        && i.cy.is_finite())
    {
        return Err(rec_err(
            c,
            topic,
            Some(0),
            format!("camera_info K = {k:?} has no positive finite focal lengths"),
        ));
    }
    Ok(i)
}

/// Size, encoding and frame id of the first image on a topic (a compressed one is decoded once).
fn peek_image(
    c: &dyn Container,
    topic: usize,
    s: Serialization,
    data: &[u8],
) -> std::result::Result<((u32, u32), String, String), String> {
    if c.topics()[topic].base_type() == super::topics::COMPRESSED {
        let m = CompressedImage::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        let (w, h) = compressed_size(&m)?;
        Ok(((w, h), m.format.clone(), m.header.frame_id))
    } else {
        let m = Image::decode(s, data).map_err(|e| format!("cannot decode: {e}"))?;
        check_image_layout(&m)?;
        Ok(((m.width, m.height), m.encoding.clone(), m.header.frame_id))
    }
}

fn compressed_payload<'a>(m: &CompressedImage<'a>) -> &'a [u8] {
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

fn check_image_layout(m: &Image<'_>) -> std::result::Result<(), String> {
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

/// Interpolates the accelerometer onto the gyro stamps (held at the ends; zeros without one).
fn merge_accel(
    gyro: &[(i64, [f64; 3], [f64; 3])],
    accel: &[(i64, [f64; 3], [f64; 3])],
) -> Vec<(i64, [f64; 3], [f64; 3])> {
    let mut j = 0usize;
    gyro.iter()
        .map(|&(t, g, _)| {
            let a = if accel.is_empty() {
                [0.0; 3]
            } else {
                while j + 1 < accel.len() && accel[j + 1].0 <= t {
                    j += 1;
                }
                let (t0, a0, _) = (accel[j].0, accel[j].2, ());
                if t <= t0 || j + 1 >= accel.len() {
                    a0
                } else {
                    let (t1, a1) = (accel[j + 1].0, accel[j + 1].2);
                    let w = (t - t0) as f64 / (t1 - t0) as f64;
                    [
                        a0[0] + w * (a1[0] - a0[0]),
                        a0[1] + w * (a1[1] - a0[1]),
                        a0[2] + w * (a1[2] - a0[2]),
                    ]
                }
            };
            (t, g, a)
        })
        .collect()
}

/// Static transforms as a forest: each child's pose in its parent.
struct TfTree {
    parent: BTreeMap<String, (String, Pose)>,
}

fn quat_to_rot(q: [f64; 4]) -> Mat3 {
    let n = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
    let (x, y, z, w) = if n > 0.0 {
        (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
    } else {
        (0.0, 0.0, 0.0, 1.0)
    };
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

impl TfTree {
    fn new(tf: &[msgs::TransformStamped]) -> Self {
        let mut parent = BTreeMap::new();
        for t in tf {
            let q = t.transform.rotation;
            if !q
                .iter()
                .chain(t.transform.translation.iter())
                .all(|v| v.is_finite())
                || q.iter().all(|&v| v == 0.0)
            {
                continue;
            }
            parent.insert(
                strip(&t.child_frame_id).to_string(),
                (
                    strip(&t.header.frame_id).to_string(),
                    Pose {
                        rotation: quat_to_rot(q),
                        translation: t.transform.translation,
                    },
                ),
            );
        }
        TfTree { parent }
    }

    fn frames(&self) -> String {
        if self.parent.is_empty() {
            return "none".into();
        }
        self.parent
            .iter()
            .map(|(c, (p, _))| format!("{p} -> {c}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The pose of `frame` in its tree's root, and the root's name.
    fn to_root(&self, frame: &str) -> (String, Pose) {
        let mut pose = Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: [0.0; 3],
        };
        let mut cur = strip(frame).to_string();
        for _ in 0..64 {
            let Some((p, t)) = self.parent.get(&cur) else {
                break;
            };
            // x_parent = R x_cur + t; composed: x_root = R_p (R x + t) + t_p.
            let rot = mat_mul(&t.rotation, &pose.rotation);
            let tr = mat_vec(&t.rotation, &pose.translation);
            pose = Pose {
                rotation: rot,
                translation: [
                    tr[0] + t.translation[0],
                    tr[1] + t.translation[1],
                    tr[2] + t.translation[2],
                ],
            };
            cur = p.clone();
        }
        (cur, pose)
    }

    /// The transform taking `from` coordinates into `to` coordinates, when both are in one tree.
    fn pose(&self, from: &str, to: &str) -> Option<Pose> {
        if strip(from).is_empty() || strip(to).is_empty() {
            return None;
        }
        if strip(from) == strip(to) {
            return Some(self.to_root("").1);
        }
        let (ra, a) = self.to_root(from);
        let (rb, b) = self.to_root(to);
        if ra != rb {
            return None;
        }
        // x_root = Ra x_from + ta = Rb x_to + tb  ⇒  x_to = Rbᵀ Ra x_from + Rbᵀ (ta - tb).
        let rbt = transpose(&b.rotation);
        let d = [
            a.translation[0] - b.translation[0],
            a.translation[1] - b.translation[1],
            a.translation[2] - b.translation[2],
        ];
        Some(Pose {
            rotation: mat_mul(&rbt, &a.rotation),
            translation: mat_vec(&rbt, &d),
        })
    }
}

fn strip(frame: &str) -> &str {
    frame.trim_start_matches('/')
}

/// Decoded images of one frame, sent by the decoding thread.
struct Decoded {
    frame: usize,
    color: Option<ColorImage>,
    /// Shared when one depth image pairs with two colour frames.
    depth: Option<Arc<DepthImage>>,
}

/// The most decoded frames the decoding thread runs ahead of the tracker.
const AHEAD: usize = 4;
/// The most images held while waiting for their partner on the other topic.
const MAX_PENDING: usize = 256;

/// A recording read as a sequence of frames: an index pass when opened, then frames decoded on a
/// thread of their own (see the [recording module](crate::recording)).
pub struct RecordingSource {
    container: Arc<dyn Container>,
    index: Arc<RecordingIndex>,
    info: SeqInfo,
    dir: PathBuf,
    rx: Option<Receiver<Result<Decoded>>>,
    next: usize,
    imu_fed: usize,
    imu: ImuStream,
    failed: bool,
}

impl std::fmt::Debug for RecordingSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingSource")
            .field("path", &self.index.path)
            .field("frames", &self.index.frames.len())
            .finish()
    }
}

impl RecordingSource {
    /// Opens a recording container with the given topic options (reads the index).
    pub fn new(container: Arc<dyn Container>, o: &SourceOptions) -> Result<Self> {
        let index = index_recording(container.as_ref(), o)?;
        let path = index.path.clone();
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "recording".into());
        let frame_rate = median_interval(
            &index
                .frames
                .iter()
                .map(|f| (0, f.stamp_ns))
                .collect::<Vec<_>>(),
        )
        .filter(|&d| d > 0)
        .map_or(30.0, |d| 1e9 / d as f64);
        let info = SeqInfo {
            name: name.clone(),
            im_dir: String::new(),
            frame_rate,
            seq_length: index.frames.len() as u32,
            im_width: index.color_size.0,
            im_height: index.color_size.1,
            im_ext: String::new(),
        };
        // The companion folder `<stem>/` beside the file holds det/ and gt/ when there are any.
        let dir = path.with_file_name(&name);
        Ok(RecordingSource {
            container,
            index: Arc::new(index),
            info,
            dir,
            rx: None,
            next: 0,
            imu_fed: 0,
            imu: ImuStream::new(),
            failed: false,
        })
    }

    /// What the index pass found.
    pub fn index(&self) -> &RecordingIndex {
        &self.index
    }

    fn start(&mut self, want_color: bool) {
        let (tx, rx) = sync_channel(AHEAD);
        let container = self.container.clone();
        let index = self.index.clone();
        std::thread::Builder::new()
            .name("rotrack-recording".into())
            .spawn(move || {
                let r = decode_frames(container.as_ref(), &index, want_color, &mut |d| {
                    tx.send(Ok(d)).is_ok()
                });
                if let Err(e) = r {
                    let _ = tx.send(Err(e));
                }
            })
            .map(|_| ())
            .unwrap_or_else(|e| tracing::error!("cannot start the recording decoder: {e}"));
        self.rx = Some(rx);
    }

    fn assemble(&mut self, d: Decoded) -> Result<Frame> {
        let plan = self.index.frames[d.frame];
        let index = d.frame as u32 + 1;
        let timestamp = ns_to_s(plan.stamp_ns - self.index.t0_ns);
        let mut imu: Arc<[ImuSample]> = Arc::from(Vec::new());
        if let Some(ext) = self.index.imu_extrinsics {
            let tau = timestamp + ext.time_offset_s;
            while self.imu.wants_more(tau) && self.imu_fed < self.index.imu.len() {
                self.imu.push(self.index.imu[self.imu_fed])?;
                self.imu_fed += 1;
            }
            imu = Arc::from(self.imu.window(tau));
        }
        Ok(Frame {
            index,
            timestamp,
            width: self.index.color_size.0,
            height: self.index.color_size.1,
            color: d.color.map(Arc::new),
            depth: d.depth,
            intrinsics: self.index.intrinsics,
            imu_extrinsics: self.index.imu_extrinsics,
            imu,
        })
    }
}

impl FrameSource for RecordingSource {
    fn info(&self) -> &SeqInfo {
        &self.info
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn all_imu(&mut self) -> Result<Option<Vec<ImuSample>>> {
        Ok((!self.index.imu.is_empty()).then(|| self.index.imu.clone()))
    }

    fn set_imu_lookahead(&mut self, seconds: f64) {
        self.imu.set_lookahead(seconds);
    }

    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>> {
        if self.failed || self.next >= self.index.frames.len() {
            return None;
        }
        let needs_thread = load_color || self.index.selection.depth.is_some();
        let d = if needs_thread {
            if self.rx.is_none() {
                self.start(load_color);
            }
            match self.rx.as_ref().map(|rx| rx.recv()) {
                Some(Ok(Ok(d))) => d,
                Some(Ok(Err(e))) => {
                    self.failed = true;
                    return Some(Err(e));
                }
                _ => {
                    self.failed = true;
                    return Some(Err(Error::recording(
                        &self.index.path,
                        "",
                        None,
                        format!("the decoder stopped before frame {}", self.next + 1),
                    )));
                }
            }
        } else {
            Decoded {
                frame: self.next,
                color: None,
                depth: None,
            }
        };
        self.next += 1;
        let r = self.assemble(d);
        if r.is_err() {
            self.failed = true;
        }
        Some(r)
    }
}

/// The frame pass: decodes the colour (when wanted) and depth images of every planned frame, in
/// frame order, and hands each frame to `emit` (which returns false to stop).
fn decode_frames(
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
        let compressed = c.topics()[m.topic].base_type() == super::topics::COMPRESSED;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::msgs::{Float32, Header, TransformStamped};
    use crate::recording::{McapContainer, McapWriter};

    const T0: i64 = 1_700_000_000_000_000_000;

    fn h(t_ms: i64, frame: &str) -> Header {
        Header {
            seq: 0,
            stamp_ns: T0 + t_ms * 1_000_000,
            frame_id: frame.into(),
        }
    }

    fn info(t_ms: i64, frame: &str, k: [f64; 4], w: u32, hh: u32) -> CameraInfo {
        CameraInfo {
            header: h(t_ms, frame),
            width: w,
            height: hh,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [k[0], 0.0, k[2], 0.0, k[1], k[3], 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }

    /// A RealSense-like recording without aligned depth: JPEG colour 32x24, 32FC1 depth 16x12 on
    /// its own camera 10 mm to the side, gyro at 200 Hz and accel at 100 Hz on separate topics,
    /// `/tf_static` with the chain, the Viewer's depth-unit option, and a colour frame whose depth
    /// is missing.
    fn write(path: &Path) {
        let cdr = Serialization::Cdr;
        let mut w = McapWriter::create(path, crate::recording::ChunkCompression::Zstd).unwrap();
        let tf = w
            .add_topic(
                "/tf_static",
                TfMessage::ROS2_TYPE,
                TfMessage::ROS2_DEFINITION,
            )
            .unwrap();
        let col = w
            .add_topic(
                "/camera/color/image_raw/compressed",
                CompressedImage::ROS2_TYPE,
                CompressedImage::ROS2_DEFINITION,
            )
            .unwrap();
        let ci = w
            .add_topic(
                "/camera/color/camera_info",
                CameraInfo::ROS2_TYPE,
                CameraInfo::ROS2_DEFINITION,
            )
            .unwrap();
        let dep = w
            .add_topic(
                "/camera/depth/image_rect_raw",
                Image::ROS2_TYPE,
                Image::ROS2_DEFINITION,
            )
            .unwrap();
        let di = w
            .add_topic(
                "/camera/depth/camera_info",
                CameraInfo::ROS2_TYPE,
                CameraInfo::ROS2_DEFINITION,
            )
            .unwrap();
        let gy = w
            .add_topic("/camera/gyro/sample", Imu::ROS2_TYPE, Imu::ROS2_DEFINITION)
            .unwrap();
        let ac = w
            .add_topic("/camera/accel/sample", Imu::ROS2_TYPE, Imu::ROS2_DEFINITION)
            .unwrap();
        let du = w
            .add_topic(
                "/device_0/sensor_0/option/Depth Units/value",
                Float32::ROS2_TYPE,
                Float32::ROS2_DEFINITION,
            )
            .unwrap();
        let put = |w: &mut McapWriter, ch: u16, t_ms: i64, data: Vec<u8>| {
            w.write(ch, (T0 + t_ms * 1_000_000) as u64, &data).unwrap()
        };
        put(&mut w, du, 0, Float32 { data: 0.001 }.encode(cdr));
        let q = crate::recording::rotation_to_quaternion(&[
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        ]);
        let tfs = TfMessage {
            transforms: vec![
                TransformStamped {
                    header: h(0, "camera_link"),
                    child_frame_id: "camera_color_optical_frame".into(),
                    transform: msgs::Transform {
                        translation: [0.0; 3],
                        rotation: [-0.5, 0.5, -0.5, 0.5],
                    },
                },
                TransformStamped {
                    header: h(0, "camera_link"),
                    child_frame_id: "camera_depth_optical_frame".into(),
                    // 10 mm along camera_link's -y: +x of the optical frames.
                    transform: msgs::Transform {
                        translation: [0.0, -0.01, 0.0],
                        rotation: [-0.5, 0.5, -0.5, 0.5],
                    },
                },
                TransformStamped {
                    header: h(0, "camera_color_optical_frame"),
                    child_frame_id: "camera_gyro_optical_frame".into(),
                    transform: msgs::Transform {
                        translation: [0.0; 3],
                        rotation: q,
                    },
                },
            ],
        };
        put(&mut w, tf, 0, tfs.encode(cdr));
        for k in 0..6i64 {
            let t = k * 50;
            // Colour: a JPEG of a flat grey image.
            let rgb = vec![120u8; 32 * 24 * 3];
            let mut jpeg = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
                .encode(&rgb, 32, 24, image::ExtendedColorType::Rgb8)
                .unwrap();
            let m = CompressedImage {
                header: h(t, "camera_color_optical_frame"),
                format: "jpeg".into(),
                data: &jpeg,
            };
            put(&mut w, col, t, m.encode(cdr));
            put(
                &mut w,
                ci,
                t,
                info(
                    t,
                    "camera_color_optical_frame",
                    [40.0, 40.0, 16.0, 12.0],
                    32,
                    24,
                )
                .encode(cdr),
            );
            if k != 3 {
                // Depth 2 ms after colour (its own clock tick), a flat wall at 2 m, as 32FC1 metres.
                let z: Vec<u8> = (0..16 * 12).flat_map(|_| 2.0f32.to_le_bytes()).collect();
                let m = Image {
                    header: h(t + 2, "camera_depth_optical_frame"),
                    height: 12,
                    width: 16,
                    encoding: "32FC1".into(),
                    is_bigendian: false,
                    step: 16 * 4,
                    data: &z,
                };
                put(&mut w, dep, t + 2, m.encode(cdr));
                put(
                    &mut w,
                    di,
                    t + 2,
                    info(
                        t + 2,
                        "camera_depth_optical_frame",
                        [20.0, 20.0, 8.0, 6.0],
                        16,
                        12,
                    )
                    .encode(cdr),
                );
            }
        }
        for i in -20..80i64 {
            let t = i * 5;
            let g = Imu {
                header: h(t, "camera_gyro_optical_frame"),
                angular_velocity: [0.1, 0.0, 0.0],
                ..Default::default()
            };
            put(&mut w, gy, t, g.encode(cdr));
            if i % 2 == 0 {
                let a = Imu {
                    header: h(t, "camera_accel_optical_frame"),
                    linear_acceleration: [0.0, t as f64, 0.0],
                    ..Default::default()
                };
                put(&mut w, ac, t, a.encode(cdr));
            }
        }
        w.finish().unwrap();
    }

    #[test]
    fn assembles_frames_from_unaligned_depth_jpeg_and_separate_imu_streams() {
        let dir = std::env::temp_dir().join(format!("rotrack-recsrc-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("rs.mcap");
        write(&p);
        let c: Arc<dyn Container> = Arc::new(McapContainer::open(&p).unwrap());
        let mut src = RecordingSource::new(c, &SourceOptions::default()).unwrap();
        let ix = src.index().clone();
        assert_eq!(
            ix.frames.len(),
            5,
            "the colour frame without depth is skipped"
        );
        assert_eq!(ix.frames_without_depth, 1);
        assert!(
            ix.depth_alignment.is_some(),
            "depth on its own camera is aligned"
        );
        let (_, _, pose) = ix.depth_alignment.unwrap();
        assert!(
            (pose.translation[0] - 0.01).abs() < 1e-12 && pose.translation[1].abs() < 1e-12,
            "{pose:?}"
        );
        assert_eq!(ix.depth_scale_m, 0.001);
        // The IMU frame's rotation comes from /tf_static.
        let r = ix.imu_extrinsics.unwrap().imu_to_camera;
        assert!(
            (r[0][1] + 1.0).abs() < 1e-12 && (r[1][0] - 1.0).abs() < 1e-12,
            "{r:?}"
        );
        // Gyro stamps with the accelerometer interpolated (accel y = t in ms).
        let s = ix.imu.iter().find(|s| (s.t - 0.015).abs() < 1e-9).unwrap();
        assert!((s.accel[1] - 15.0).abs() < 1e-9, "{s:?}");
        let mut n = 0;
        while let Some(f) = src.next_frame(true) {
            let f = f.unwrap();
            n += 1;
            let c = f.color.as_ref().unwrap();
            assert_eq!((c.width, c.height), (32, 24));
            assert!(c.data.iter().all(|&v| (v as i32 - 120).abs() <= 3));
            let d = f.depth.as_ref().unwrap();
            assert_eq!(
                (d.width, d.height),
                (32, 24),
                "depth comes out at colour size"
            );
            // The wall is at 2 m wherever depth landed (most of the image).
            let valid: Vec<_> = d.data.iter().filter(|&&v| v > 0).collect();
            assert!(valid.len() > 32 * 24 * 3 / 4, "{}", valid.len());
            assert!(valid.iter().all(|&&v| v == 2000));
            assert!(!f.imu.is_empty());
        }
        assert_eq!(n, 5);
        // Frames carry the 4th colour frame's time as frame 4 (index 3 skipped).
        let _ = std::fs::remove_dir_all(&dir);
    }
}
