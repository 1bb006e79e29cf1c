//! The index pass of a recording: what `RecordingSource` reads once when it opens (see the
//! `source` module): stamps, IMU samples, camera infos, transforms, all checked.

use std::collections::HashMap;
use std::path::PathBuf;

use rotrack_camera::align::{CameraModel, Pose};
use rotrack_camera::distortion::Distortion;
use rotrack_core::{Error, ImuExtrinsics, ImuSample, Intrinsics, Result};

use crate::container::{Container, RawMessage, Serialization, TopicInfo};
use crate::images::peek_image;
use crate::msgs::{self, CameraInfo, Imu, RosMessage, TfMessage};
use crate::tf_tree::TfTree;
use crate::topics::{check_rotation, select_topics, SourceOptions, StampSource, TopicSelection};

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

pub(crate) fn rec_err(
    c: &dyn Container,
    topic: usize,
    index: Option<u64>,
    msg: impl Into<String>,
) -> Error {
    Error::recording(c.path(), c.topics()[topic].name.clone(), index, msg)
}

pub(crate) fn ser(c: &dyn Container, topic: usize) -> Serialization {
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

pub(crate) fn median_interval(stamps: &[(u64, i64)]) -> Option<i64> {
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
    info_intrinsics(info).map_err(|m| rec_err(c, topic, Some(0), m))
}

/// The pinhole intrinsics of a `camera_info` (`K` row-major: `fx 0 cx / 0 fy cy / 0 0 1`), refused
/// when the focal lengths are not positive and finite or the centre is not finite.
pub fn info_intrinsics(info: &CameraInfo) -> std::result::Result<Intrinsics, String> {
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
        return Err(format!(
            "camera_info K = {k:?} has no positive finite focal lengths"
        ));
    }
    Ok(i)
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
