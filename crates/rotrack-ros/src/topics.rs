//! Which topics of a recording a tracker reads: the `[source]` options, the RealSense defaults and
//! auto-detection by message type.

use serde::{Deserialize, Serialize};

use rotrack_core::{Error, Result};

use crate::container::{Container, TopicInfo};

/// Message types (without the ROS 2 `/msg/` part).
pub(crate) const IMAGE: &str = "sensor_msgs/Image";
pub(crate) const COMPRESSED: &str = "sensor_msgs/CompressedImage";
pub(crate) const CAMERA_INFO: &str = "sensor_msgs/CameraInfo";
pub(crate) const IMU: &str = "sensor_msgs/Imu";
pub(crate) const TF: &[&str] = &["tf2_msgs/TFMessage", "tf/tfMessage"];

/// How frames get their time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StampSource {
    /// The message header's stamp: when the sensor captured it (the default; what RMC needs).
    #[default]
    Header,
    /// The time the recorder logged the message (receive time; milliseconds late and jittery).
    Log,
}

/// The `[source]` table of a config (and the `--*-topic` flags): which topics of a recording to
/// read and how. Every key is optional; see [`select_topics`] for the defaults.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SourceOptions {
    /// The colour image topic (`sensor_msgs/Image` or `CompressedImage`).
    pub color: Option<String>,
    /// The depth image topic (aligned to colour, or not: then it is aligned with both camera
    /// infos and the depth-to-colour transform on `/tf_static`).
    pub depth: Option<String>,
    /// One `sensor_msgs/Imu` topic with both gyro and accelerometer (`unite_imu_method`).
    pub imu: Option<String>,
    /// The gyro topic, when gyro and accelerometer are separate streams.
    pub gyro: Option<String>,
    /// The accelerometer topic, when separate.
    pub accel: Option<String>,
    /// The colour `CameraInfo` topic (default: the colour topic's sibling `camera_info`).
    pub color_info: Option<String>,
    /// The depth `CameraInfo` topic (default: the depth topic's sibling `camera_info`).
    pub depth_info: Option<String>,
    /// `header` (default) or `log`.
    pub stamps: StampSource,
    /// Metres per raw unit of 16-bit depth (default: the RealSense Viewer's `Depth Units` option when
    /// the bag has one, else 0.001, the RealSense and ROS convention).
    pub depth_scale_m: Option<f64>,
    /// Depth images farther than this from a colour frame's stamp do not pair with it (default:
    /// half the median colour frame interval).
    pub depth_tolerance_s: Option<f64>,
    /// Added to the camera stamps to get IMU time (default 0: one clock).
    pub time_offset_s: f64,
    /// The IMU-to-colour rotation, row-major (`v_cam = R v_imu`), when `/tf_static` lacks it.
    pub imu_rotation: Option<[[f64; 3]; 3]>,
    /// The depth-to-colour extrinsic when `/tf_static` lacks it: rotation (row-major)...
    pub depth_to_color_rotation: Option<[[f64; 3]; 3]>,
    /// ... and translation in metres.
    pub depth_to_color_translation: Option<[f64; 3]>,
    /// Frames per second of a plain image folder, which has no times of its own (default 30;
    /// `--frame-rate` on the command line). Other sources keep their own times.
    pub frame_rate: Option<f64>,
}

/// The `[source]` keys, for config checks.
pub const SOURCE_KEYS: &[&str] = &[
    "color",
    "depth",
    "imu",
    "gyro",
    "accel",
    "color_info",
    "depth_info",
    "stamps",
    "depth_scale_m",
    "depth_tolerance_s",
    "time_offset_s",
    "imu_rotation",
    "depth_to_color_rotation",
    "depth_to_color_translation",
    "frame_rate",
];

impl SourceOptions {
    /// Parses a `[source]` table; errors name the key.
    pub fn from_table(table: &toml::Table) -> std::result::Result<Self, String> {
        let o: SourceOptions = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| e.message().trim().to_string())?;
        o.check()?;
        Ok(o)
    }

    /// Checks the numbers serde cannot.
    pub fn check(&self) -> std::result::Result<(), String> {
        if let Some(s) = self.depth_scale_m {
            if !(s.is_finite() && s > 0.0 && s <= 1.0) {
                return Err(format!("depth_scale_m = {s}: needs 0 < depth_scale_m <= 1"));
            }
        }
        if let Some(t) = self.depth_tolerance_s {
            if !(t.is_finite() && t > 0.0 && t <= 1.0) {
                return Err(format!(
                    "depth_tolerance_s = {t}: needs 0 < depth_tolerance_s <= 1"
                ));
            }
        }
        if !(self.time_offset_s.is_finite() && self.time_offset_s.abs() <= 10.0) {
            return Err(format!(
                "time_offset_s = {}: needs |time_offset_s| <= 10",
                self.time_offset_s
            ));
        }
        for (key, r) in [
            ("imu_rotation", self.imu_rotation),
            ("depth_to_color_rotation", self.depth_to_color_rotation),
        ] {
            if let Some(r) = r {
                check_rotation(&r).map_err(|m| format!("{key}: {m}"))?;
            }
        }
        if let Some(t) = self.depth_to_color_translation {
            if !t.iter().all(|v| v.is_finite() && v.abs() < 10.0) {
                return Err("depth_to_color_translation: needs finite metres below 10".into());
            }
        }
        if let Some(r) = self.frame_rate {
            if !(r.is_finite() && r > 0.0 && r <= 1000.0) {
                return Err(format!("frame_rate = {r}: needs 0 < frame_rate <= 1000"));
            }
        }
        Ok(())
    }
}

/// Checks that `r` is a rotation ([`rotrack_core::rotation::check_rotation`], within
/// [`rotrack_core::rotation::ROTATION_TOLERANCE`]).
pub(crate) fn check_rotation(r: &[[f64; 3]; 3]) -> std::result::Result<(), String> {
    rotrack_core::rotation::check_rotation(r, rotrack_core::rotation::ROTATION_TOLERANCE)
        .map_err(|e| format!("is not a rotation: {e}"))
}

/// The topics a tracker reads from one recording.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSelection {
    /// Colour images.
    pub color: usize,
    /// Depth images, when there are any.
    pub depth: Option<usize>,
    /// Whether the depth topic is known to be aligned to colour (by its name); otherwise the
    /// camera infos decide.
    pub depth_named_aligned: bool,
    /// A combined IMU topic.
    pub imu: Option<usize>,
    /// Separate gyro topic.
    pub gyro: Option<usize>,
    /// Separate accelerometer topic.
    pub accel: Option<usize>,
    /// Colour camera info.
    pub color_info: Option<usize>,
    /// Depth camera info.
    pub depth_info: Option<usize>,
    /// `/tf_static` (and `/tf`) topics.
    pub tf: Vec<usize>,
}

/// The realsense-ros colour topics (ROS 1, ROS 2 before 4.54, newer ROS 2 with the doubled
/// namespace, the compressed transport), then the RealSense Viewer's own layout.
pub const COLOR_DEFAULTS: &[&str] = &[
    "/camera/color/image_raw",
    "/camera/camera/color/image_raw",
    "/camera/color/image_raw/compressed",
    "/camera/camera/color/image_raw/compressed",
    "/device_0/sensor_1/Color_0/image/data",
];
/// The realsense-ros depth topics aligned to colour (`align_depth.enable:=true`).
pub const ALIGNED_DEPTH_DEFAULTS: &[&str] = &[
    "/camera/aligned_depth_to_color/image_raw",
    "/camera/camera/aligned_depth_to_color/image_raw",
];
/// The depth topics not aligned to colour (realsense-ros, then the RealSense Viewer).
pub const DEPTH_DEFAULTS: &[&str] = &[
    "/camera/depth/image_rect_raw",
    "/camera/camera/depth/image_rect_raw",
    "/device_0/sensor_0/Depth_0/image/data",
];
/// One IMU topic with gyro and accelerometer (`unite_imu_method`).
pub const IMU_DEFAULTS: &[&str] = &["/camera/imu", "/camera/camera/imu"];
/// Separate gyro streams.
pub const GYRO_DEFAULTS: &[&str] = &[
    "/camera/gyro/sample",
    "/camera/camera/gyro/sample",
    "/device_0/sensor_2/Gyro_0/imu/data",
];
/// Separate accelerometer streams.
pub const ACCEL_DEFAULTS: &[&str] = &[
    "/camera/accel/sample",
    "/camera/camera/accel/sample",
    "/device_0/sensor_2/Accel_0/imu/data",
];

fn is_image(t: &TopicInfo) -> bool {
    let b = t.base_type();
    b == IMAGE || b == COMPRESSED
}

fn looks_depth(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("depth") && !n.contains("camera_info")
}

/// The `camera_info` topic beside an image topic: `/a/b/image_raw[/compressed]` → `/a/b/camera_info`,
/// and the RealSense Viewer's `.../image/data` → `.../info/camera_info`.
/// The `camera_info` topics that belong to an image topic, most specific first.
pub fn sibling_info(image_topic: &str) -> Vec<String> {
    let mut out = Vec::new();
    let base = image_topic
        .strip_suffix("/compressed")
        .unwrap_or(image_topic)
        .trim_end_matches('/');
    if let Some(stem) = base.strip_suffix("/image/data") {
        out.push(format!("{stem}/info/camera_info"));
    }
    if let Some((parent, _)) = base.rsplit_once('/') {
        out.push(format!("{parent}/camera_info"));
    }
    out
}

/// Picks the topics: a `[source]` name when given (it must exist and have the right type), else
/// the first RealSense default present, else the one topic of the right type (an error lists the
/// candidates when several fit); topics without messages are only taken when named. Colour is required; depth, IMU and camera infos are optional
/// here (the tracker config decides what it needs).
pub fn select_topics(c: &dyn Container, o: &SourceOptions) -> Result<TopicSelection> {
    let topics = c.topics();
    let path = c.path();
    // The indices of the topics that `pred` accepts.
    let list = |pred: &dyn Fn(&TopicInfo) -> bool| -> Vec<usize> {
        (0..topics.len()).filter(|&i| pred(&topics[i])).collect()
    };
    let names_of = |many: &[usize]| -> String {
        many.iter()
            .map(|&i| topics[i].name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let named = |key: &str, name: &str, want: &[&str]| -> Result<usize> {
        let Some(i) = topics.iter().position(|t| t.name == name) else {
            return Err(Error::recording(
                path,
                name,
                None,
                format!(
                    "[source] {key} names a topic the recording does not have; it has: {}",
                    names(topics)
                ),
            ));
        };
        let b = topics[i].base_type();
        if !want.iter().any(|w| *w == b) {
            return Err(Error::recording(
                path,
                name,
                None,
                format!(
                    "[source] {key}: the topic is {} but {} is needed",
                    topics[i].msg_type,
                    want.join(" or ")
                ),
            ));
        }
        if topics[i].serialization.is_none() {
            return Err(Error::recording(
                path,
                name,
                None,
                format!(
                    "messages are `{}`-encoded; only ROS 2 CDR and ROS 1 messages are read",
                    topics[i].encoding
                ),
            ));
        }
        Ok(i)
    };
    let default = |cands: &[&str], want: &[&str]| -> Option<usize> {
        cands.iter().find_map(|n| {
            topics.iter().position(|t| {
                t.name == *n
                    && t.count > 0
                    && t.serialization.is_some()
                    && want.iter().any(|w| *w == t.base_type())
            })
        })
    };
    let images = [IMAGE, COMPRESSED];
    // Colour.
    let color = match &o.color {
        Some(n) => named("color", n, &images)?,
        None => match default(COLOR_DEFAULTS, &images) {
            Some(i) => i,
            None => {
                let cands = list(&|t| {
                    is_image(t) && !looks_depth(&t.name) && t.serialization.is_some() && t.count > 0
                });
                match cands.as_slice() {
                    [one] => *one,
                    [] => {
                        return Err(Error::recording(
                            path,
                            "",
                            None,
                            format!(
                                "no colour images: no sensor_msgs/Image or CompressedImage topic (whose name does not say depth) has messages; topics: {}",
                                names(topics)
                            ),
                        ))
                    }
                    many => {
                        return Err(Error::recording(
                            path,
                            "",
                            None,
                            format!(
                                "several colour image topics could be meant: {}; choose one with [source] color = \"...\" or --color-topic",
                                names_of(many)
                            ),
                        ))
                    }
                }
            }
        },
    };
    // Depth: aligned first.
    let (depth, depth_named_aligned) = match &o.depth {
        Some(n) => {
            let i = named("depth", n, &images)?;
            (Some(i), n.contains("aligned"))
        }
        None => match default(ALIGNED_DEPTH_DEFAULTS, &images) {
            Some(i) => (Some(i), true),
            None => match default(DEPTH_DEFAULTS, &images) {
                Some(i) => (Some(i), false),
                None => {
                    let cands = list(&|t| {
                        is_image(t)
                            && looks_depth(&t.name)
                            && t.serialization.is_some()
                            && t.count > 0
                    });
                    let aligned: Vec<usize> = cands
                        .iter()
                        .copied()
                        .filter(|&i| topics[i].name.contains("aligned"))
                        .collect();
                    match (aligned.as_slice(), cands.as_slice()) {
                        ([one], _) => (Some(*one), true),
                        (_, [one]) => (Some(*one), false),
                        (_, []) => (None, false),
                        (_, many) => {
                            return Err(Error::recording(
                                path,
                                "",
                                None,
                                format!(
                                    "several depth image topics could be meant: {}; choose one with [source] depth = \"...\" or --depth-topic",
                                    names_of(many)
                                ),
                            ))
                        }
                    }
                }
            },
        },
    };
    // IMU: a combined topic, or gyro (+ accel).
    let mut imu = match &o.imu {
        Some(n) => Some(named("imu", n, &[IMU])?),
        None => None,
    };
    let mut gyro = match &o.gyro {
        Some(n) => Some(named("gyro", n, &[IMU])?),
        None => None,
    };
    let mut accel = match &o.accel {
        Some(n) => Some(named("accel", n, &[IMU])?),
        None => None,
    };
    if imu.is_none() && gyro.is_none() {
        imu = default(IMU_DEFAULTS, &[IMU]);
        if imu.is_none() {
            gyro = default(GYRO_DEFAULTS, &[IMU]);
        }
        if imu.is_none() && gyro.is_none() {
            let cands = list(&|t| t.base_type() == IMU && t.serialization.is_some() && t.count > 0);
            let gyros: Vec<usize> = cands
                .iter()
                .copied()
                .filter(|&i| topics[i].name.contains("gyro"))
                .collect();
            match (cands.as_slice(), gyros.as_slice()) {
                ([one], _) => imu = Some(*one),
                (_, [g]) => gyro = Some(*g),
                ([], _) => {}
                (many, _) => {
                    return Err(Error::recording(
                        path,
                        "",
                        None,
                        format!(
                            "several IMU topics could be meant: {}; choose with [source] imu = \"...\" (or gyro = / accel =) or --imu-topic",
                            names_of(many)
                        ),
                    ))
                }
            }
        }
    }
    if gyro.is_some() && accel.is_none() && o.accel.is_none() {
        accel = default(ACCEL_DEFAULTS, &[IMU]);
    }
    if imu.is_some() && (gyro.is_some() || accel.is_some()) {
        return Err(Error::recording(
            path,
            "",
            None,
            "[source] names both a combined imu topic and separate gyro/accel topics; give one or the other",
        ));
    }
    // Camera infos: named, else the image topics' siblings.
    let info = |key: &str, given: &Option<String>, image: Option<usize>| -> Result<Option<usize>> {
        if let Some(n) = given {
            return named(key, n, &[CAMERA_INFO]).map(Some);
        }
        let Some(img) = image else { return Ok(None) };
        Ok(sibling_info(&topics[img].name).iter().find_map(|s| {
            topics.iter().position(|t| {
                &t.name == s && t.base_type() == CAMERA_INFO && t.serialization.is_some()
            })
        }))
    };
    let color_info = info("color_info", &o.color_info, Some(color))?;
    let depth_info = info("depth_info", &o.depth_info, depth)?;
    let tf = topics
        .iter()
        .enumerate()
        .filter(|(_, t)| {
            (t.name == "/tf_static" || t.name == "/tf")
                && TF.contains(&t.base_type().as_str())
                && t.serialization.is_some()
        })
        .map(|(i, _)| i)
        .collect();
    Ok(TopicSelection {
        color,
        depth,
        depth_named_aligned,
        imu,
        gyro,
        accel,
        color_info,
        depth_info,
        tf,
    })
}

fn names(topics: &[TopicInfo]) -> String {
    if topics.is_empty() {
        return "(none)".into();
    }
    topics
        .iter()
        .map(|t| format!("{} [{}, {} messages]", t.name, t.msg_type, t.count))
        .collect::<Vec<_>>()
        .join(", ")
}
