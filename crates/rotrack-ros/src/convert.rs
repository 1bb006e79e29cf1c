//! Writing any frame source as a recording with the topics of a RealSense robot: a ROS 2 MCAP
//! (`rotrack convert ... out.mcap`, `rotrack sim --format mcap`) or a ROS 1 bag.
//!
//! Topics (realsense-ros names): `/camera/color/image_raw` (`rgb8`, or
//! `/camera/color/image_raw/compressed` JPEG when asked), `/camera/color/camera_info`,
//! `/camera/aligned_depth_to_color/image_raw` (`16UC1`, millimetres) with its `camera_info`,
//! `/camera/imu` (gyro and accelerometer in one `sensor_msgs/Imu`, no orientation), and
//! `/tf_static` with `camera_link → camera_color_optical_frame → camera_imu_optical_frame`.
//! Stamps are [`STAMP_BASE_NS`] plus the source's times in whole nanoseconds.

use std::path::Path;

use rotrack_core::{Error, Frame, Intrinsics, Result};

use crate::bag::BagWriter;
use crate::container::Serialization;
use crate::mcap_file::McapWriter;
use crate::msgs::{
    CameraInfo, CompressedImage, Header, Image, Imu, RosMessage, TfMessage, Transform,
    TransformStamped,
};
use rotrack_source::FrameSource;

/// The epoch of written stamps: time 0 of a source is 2023-11-14 22:13:20 UTC, so that ROS 1's
/// unsigned times can hold the IMU samples before the first frame.
pub const STAMP_BASE_NS: i64 = 1_700_000_000_000_000_000;

/// The topics written.
pub mod topic {
    /// Colour, raw.
    pub const COLOR: &str = "/camera/color/image_raw";
    /// Colour, JPEG.
    pub const COLOR_JPEG: &str = "/camera/color/image_raw/compressed";
    /// Colour camera info.
    pub const COLOR_INFO: &str = "/camera/color/camera_info";
    /// Aligned depth.
    pub const DEPTH: &str = "/camera/aligned_depth_to_color/image_raw";
    /// Its camera info.
    pub const DEPTH_INFO: &str = "/camera/aligned_depth_to_color/camera_info";
    /// IMU.
    pub const IMU: &str = "/camera/imu";
    /// Static transforms.
    pub const TF_STATIC: &str = "/tf_static";
}

/// The colour optical frame id written.
pub const COLOR_FRAME: &str = "camera_color_optical_frame";
/// The IMU frame id written.
pub const IMU_FRAME: &str = "camera_imu_optical_frame";

/// What to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordingFormat {
    /// ROS 2 MCAP (CDR, zstd chunks).
    Mcap,
    /// ROS 1 bag (uncompressed chunks).
    Bag,
}

impl RecordingFormat {
    /// The format a file name asks for by its extension (`.mcap`, `.bag`).
    pub fn from_path(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()? {
            "mcap" => Some(RecordingFormat::Mcap),
            "bag" => Some(RecordingFormat::Bag),
            _ => None,
        }
    }
}

/// Options of [`write_recording`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WriteOptions {
    /// MCAP or bag.
    pub format: RecordingFormat,
    /// Colour as JPEG `CompressedImage` (at this quality) instead of raw `rgb8`.
    pub jpeg_quality: Option<u8>,
    /// MCAP chunk compression (bags are written uncompressed).
    pub compression: crate::mcap_file::ChunkCompression,
}

/// Counts of what [`write_recording`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WriteSummary {
    /// Frames.
    pub frames: u32,
    /// IMU samples.
    pub imu_samples: u64,
    /// Bytes of the file.
    pub bytes: u64,
}

enum Sink {
    Mcap(Box<McapWriter>),
    Bag(Box<BagWriter>),
}

struct Out {
    sink: Sink,
    ser: Serialization,
    ids: Vec<u32>,
}

impl Out {
    fn add<'a, M: RosMessage<'a>>(&mut self, topic: &str) -> Result<usize> {
        if M::ROS2_ONLY && matches!(self.sink, Sink::Bag(_)) {
            return Err(Error::component(
                "recording",
                format!(
                    "{} has no ROS 1 layout here; it cannot go into a ROS 1 bag",
                    M::ROS2_TYPE
                ),
            ));
        }
        let id = match &mut self.sink {
            Sink::Mcap(w) => w.add_topic(topic, M::ROS2_TYPE, M::ROS2_DEFINITION)? as u32,
            Sink::Bag(w) => w.add_topic(topic, M::ROS1_TYPE, M::ROS1_MD5, M::ROS1_DEFINITION)?,
        };
        self.ids.push(id);
        Ok(self.ids.len() - 1)
    }

    fn write<'a, M: RosMessage<'a>>(&mut self, slot: usize, time_ns: i64, msg: &M) -> Result<()> {
        let data = msg.encode(self.ser);
        let t = time_ns.max(0) as u64;
        match &mut self.sink {
            Sink::Mcap(w) => w.write(self.ids[slot] as u16, t, &data),
            Sink::Bag(w) => w.write(self.ids[slot], t, &data),
        }
    }

    fn finish(self) -> Result<()> {
        match self.sink {
            Sink::Mcap(w) => (*w).finish(),
            Sink::Bag(w) => w.finish(),
        }
    }
}

fn stamp(t: f64) -> i64 {
    STAMP_BASE_NS + (t * 1e9).round() as i64
}

fn header(t: f64, frame: &str) -> Header {
    Header {
        seq: 0,
        stamp_ns: stamp(t),
        frame_id: frame.to_string(),
    }
}

/// A unit quaternion `x y z w` of a rotation matrix.
pub fn rotation_to_quaternion(r: &[[f64; 3]; 3]) -> [f64; 4] {
    let tr = r[0][0] + r[1][1] + r[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
            0.25 * s,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        [
            0.25 * s,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[2][1] - r[1][2]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        [
            (r[0][1] + r[1][0]) / s,
            0.25 * s,
            (r[1][2] + r[2][1]) / s,
            (r[0][2] - r[2][0]) / s,
        ]
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        [
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            0.25 * s,
            (r[1][0] - r[0][1]) / s,
        ]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// One IMU sample as a `sensor_msgs/Imu` without orientation.
fn imu_message(s: &rotrack_core::ImuSample) -> Imu {
    Imu {
        header: header(s.t, IMU_FRAME),
        orientation: [0.0, 0.0, 0.0, 1.0],
        orientation_covariance: [-1.0, 0., 0., 0., 0., 0., 0., 0., 0.],
        angular_velocity: s.gyro,
        linear_acceleration: s.accel,
        ..Default::default()
    }
}

fn camera_info(t: f64, k: &Intrinsics, w: u32, h: u32) -> CameraInfo {
    pinhole_camera_info(header(t, COLOR_FRAME), k, w, h)
}

/// The `camera_info` of an undistorted pinhole camera: `K` and `P` from the intrinsics, `R`
/// identity, `plumb_bob` with zero coefficients.
pub fn pinhole_camera_info(header: Header, k: &Intrinsics, w: u32, h: u32) -> CameraInfo {
    CameraInfo {
        header,
        height: h,
        width: w,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        ..Default::default()
    }
}

/// Writes every frame of `source` (with its colour, depth and IMU samples) as a recording at
/// `out`; the file appears only when it is complete. `progress` is called after each frame.
pub fn write_recording(
    source: &mut dyn FrameSource,
    out: &Path,
    opts: &WriteOptions,
    progress: &mut dyn FnMut(u32),
) -> Result<WriteSummary> {
    let ser = match opts.format {
        RecordingFormat::Mcap => Serialization::Cdr,
        RecordingFormat::Bag => Serialization::Ros1,
    };
    let sink = match opts.format {
        RecordingFormat::Mcap => Sink::Mcap(Box::new(McapWriter::create(out, opts.compression)?)),
        RecordingFormat::Bag => Sink::Bag(Box::new(BagWriter::create(out)?)),
    };
    let mut o = Out {
        sink,
        ser,
        ids: Vec::new(),
    };
    let tf = o.add::<TfMessage>(topic::TF_STATIC)?;
    let color = match opts.jpeg_quality {
        Some(_) => o.add::<CompressedImage<'_>>(topic::COLOR_JPEG)?,
        None => o.add::<Image<'_>>(topic::COLOR)?,
    };
    let color_info = o.add::<CameraInfo>(topic::COLOR_INFO)?;
    let mut depth_slots: Option<(usize, usize)> = None;
    let mut imu_slot: Option<usize> = None;
    let mut last_imu_t = f64::NEG_INFINITY;
    let mut summary = WriteSummary::default();
    let mut wrote_tf = false;
    let mut jpeg = Vec::new();
    while let Some(frame) = source.next_frame(true) {
        let f: Frame = frame?;
        let t = f.timestamp;
        let Some(c) = &f.color else {
            return Err(Error::frame(f.index, "the source gave no colour image"));
        };
        let Some(k) = f.intrinsics else {
            return Err(Error::frame(
                f.index,
                "the source has no intrinsics (a camera.toml or camera_info) to write",
            ));
        };
        if !wrote_tf {
            let ext = f.imu_extrinsics.unwrap_or_default();
            let tfm = TfMessage {
                transforms: vec![
                    TransformStamped {
                        header: header(t, "camera_link"),
                        child_frame_id: COLOR_FRAME.into(),
                        // camera_link (x forward, y left, z up) to the optical frame (REP 103).
                        transform: Transform {
                            translation: [0.0; 3],
                            rotation: [-0.5, 0.5, -0.5, 0.5],
                        },
                    },
                    TransformStamped {
                        header: header(t, COLOR_FRAME),
                        child_frame_id: IMU_FRAME.into(),
                        transform: Transform {
                            translation: [0.0; 3],
                            rotation: rotation_to_quaternion(&ext.imu_to_camera),
                        },
                    },
                ],
            };
            o.write(tf, stamp(t), &tfm)?;
            wrote_tf = true;
        }
        // IMU samples up to this frame's window, each once.
        if !f.imu.is_empty() {
            let slot = match imu_slot {
                Some(s) => s,
                None => {
                    let s = o.add::<Imu>(topic::IMU)?;
                    imu_slot = Some(s);
                    s
                }
            };
            let from = last_imu_t;
            for s in f.imu.iter().filter(|s| s.t > from) {
                o.write(slot, stamp(s.t), &imu_message(s))?;
                last_imu_t = s.t;
                summary.imu_samples += 1;
            }
        }
        let h = header(t, COLOR_FRAME);
        match opts.jpeg_quality {
            Some(q) => {
                jpeg.clear();
                let mut enc =
                    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, q.clamp(1, 100));
                enc.encode(&c.data, c.width, c.height, image::ExtendedColorType::Rgb8)
                    .map_err(|e| Error::frame(f.index, format!("cannot encode JPEG: {e}")))?;
                let m = CompressedImage {
                    header: h.clone(),
                    format: "rgb8; jpeg compressed rgb8".into(),
                    data: &jpeg,
                };
                o.write(color, stamp(t), &m)?;
            }
            None => {
                let m = Image {
                    header: h.clone(),
                    height: c.height,
                    width: c.width,
                    encoding: "rgb8".into(),
                    is_bigendian: false,
                    step: c.width * 3,
                    data: &c.data,
                };
                o.write(color, stamp(t), &m)?;
            }
        }
        o.write(color_info, stamp(t), &camera_info(t, &k, f.width, f.height))?;
        if let Some(d) = &f.depth {
            let (ds, di) = match depth_slots {
                Some(s) => s,
                None => {
                    let s = (
                        o.add::<Image<'_>>(topic::DEPTH)?,
                        o.add::<CameraInfo>(topic::DEPTH_INFO)?,
                    );
                    depth_slots = Some(s);
                    s
                }
            };
            // ROS depth is millimetres: convert other scales (rounding), keep mm as they are.
            let mm: Vec<u16> = if d.scale_m == 0.001 {
                d.data.clone()
            } else {
                d.data
                    .iter()
                    .map(|&v| ((v as f64 * d.scale_m / 0.001).round()).min(u16::MAX as f64) as u16)
                    .collect()
            };
            let bytes: Vec<u8> = mm.iter().flat_map(|v| v.to_le_bytes()).collect();
            let m = Image {
                header: h.clone(),
                height: d.height,
                width: d.width,
                encoding: "16UC1".into(),
                is_bigendian: false,
                step: d.width * 2,
                data: &bytes,
            };
            o.write(ds, stamp(t), &m)?;
            o.write(di, stamp(t), &camera_info(t, &k, f.width, f.height))?;
        }
        summary.frames += 1;
        progress(summary.frames);
    }
    if summary.frames == 0 {
        return Err(Error::recording(out, "", None, "the source has no frames"));
    }
    // The IMU samples after the last frame's window (a calibration searches past the ends).
    if let Some(all) = source.all_imu()? {
        let slot = match imu_slot {
            Some(s) => s,
            None => o.add::<Imu>(topic::IMU)?,
        };
        for s in all.iter().filter(|s| s.t > last_imu_t) {
            o.write(slot, stamp(s.t), &imu_message(s))?;
            summary.imu_samples += 1;
        }
    }
    o.finish()?;
    summary.bytes = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    Ok(summary)
}
