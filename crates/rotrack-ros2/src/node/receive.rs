//! What the node does with each message as it arrives: checks (encoding, size against
//! `camera_info`, stamps that increase, finite IMU values; each failure counted under its topic and
//! kind), and hands images, IMU samples, camera infos, transforms and detections to the state.

use std::time::Instant;

use rotrack_camera::distortion::Distortion;
use rotrack_ros::msgs::{
    CameraInfo, CompressedImage, Detection2DArray, Image, Imu, RosMessage, TfMessage,
};

use super::{Camera, ImuRow, State, CDR, JUMP_BACK_NS, MAX_IMU_QUEUE};
use crate::assemble::{Assembler, ImageMsg};
use crate::dds::Cdr;
use crate::inputs::Role;
use crate::outputs::detections_of;

/// The encodings the node reads for colour and for depth.
const COLOR_ENCODINGS: &[&str] = &["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "8UC1"];
const DEPTH_ENCODINGS: &[&str] = &["16UC1", "mono16", "32FC1"];

impl State<'_> {
    /// An image's encoding is one of `encodings` and its size the camera_info's (once known);
    /// else the malformed kind and why.
    fn check_image(
        &self,
        m: &Image<'_>,
        encodings: &[&str],
        what: &str,
    ) -> Result<(), (&'static str, String)> {
        if !encodings.contains(&m.encoding.as_str()) {
            return Err((
                "encoding",
                format!(
                    "`{}` is not a {what} encoding the node reads ({})",
                    m.encoding,
                    encodings.join(", ")
                ),
            ));
        }
        match &self.camera {
            Some(c) if (m.width, m.height) != (c.width, c.height) => Err((
                "size",
                format!(
                    "{what} is {}x{} but the colour camera_info says {}x{} (depth must be aligned to colour)",
                    m.width, m.height, c.width, c.height
                ),
            )),
            _ => Ok(()),
        }
    }

    pub(super) fn on_message(&mut self, role: Role, topic: &str, bytes: Cdr, now: Instant) {
        match role {
            Role::Color | Role::ColorCompressed => self.on_color(role, topic, bytes, now),
            Role::Depth => self.on_depth(topic, bytes, now),
            Role::Info => self.on_info(topic, &bytes, now),
            Role::Imu | Role::Gyro | Role::Accel => self.on_imu(role, topic, &bytes),
            Role::TfStatic => match TfMessage::decode(CDR, &bytes.0) {
                Ok(t) => self.transforms.extend(t.transforms),
                Err(e) => self.bad(topic, "decode", format!("cannot decode: {e}")),
            },
            Role::Detections => match Detection2DArray::decode(CDR, &bytes.0) {
                Ok(m) => match detections_of(&m) {
                    Ok(d) => self.asm.push_detections(m.header.stamp_ns, d),
                    Err(e) => self.bad(topic, "invalid", e),
                },
                Err(e) => self.bad(topic, "decode", format!("cannot decode: {e}")),
            },
        }
    }

    fn on_color(&mut self, role: Role, topic: &str, bytes: Cdr, now: Instant) {
        let compressed = role == Role::ColorCompressed;
        let header = if compressed {
            CompressedImage::decode(CDR, &bytes.0).map(|m| m.header)
        } else {
            match Image::decode(CDR, &bytes.0) {
                Ok(m) => {
                    if let Err((kind, why)) = self.check_image(&m, COLOR_ENCODINGS, "image") {
                        return self.bad(topic, kind, why);
                    }
                    Ok(m.header)
                }
                Err(e) => Err(e),
            }
        };
        let header = match header {
            Ok(h) => h,
            Err(e) => return self.bad(topic, "decode", format!("cannot decode: {e}")),
        };
        if self.first_stamps.len() < 16 {
            self.first_stamps.push(header.stamp_ns);
        }
        let msg = ImageMsg {
            stamp_ns: header.stamp_ns,
            frame_id: header.frame_id,
            bytes,
            compressed,
            arrived: now,
        };
        self.stats.frames_in += 1;
        let stamp = msg.stamp_ns;
        if let Err(e) = self.asm.push_color(msg.clone()) {
            // A source that restarted (a replay from the start, a camera with a reset clock)
            // jumps back by more than a second: start over, as ROS 2 nodes do on a time jump.
            let back = self.asm.last_color_ns().map_or(0, |l| l - stamp);
            if back > JUMP_BACK_NS {
                tracing::warn!(
                    "{topic}: stamps jumped back {:.1} s: the source restarted; the tracker starts over (new track ids from 1)",
                    back as f64 / 1e9
                );
                self.restart();
                self.stats.frames_in += 1;
                let _ = self.asm.push_color(msg);
            } else {
                self.bad(topic, "stamp_backwards", e);
            }
        }
    }

    /// Forgets the tracker and every held message (after a jump back in time).
    fn restart(&mut self) {
        self.stats.restarts += 1;
        self.stats.dropped += self.asm.dropped();
        self.asm = Assembler::new(self.asm.opts);
        self.tracker = None;
        self.t0_ns = None;
        self.imu_queue.clear();
        self.imu_last.clear();
        self.first_stamps.clear();
    }

    fn on_depth(&mut self, topic: &str, bytes: Cdr, now: Instant) {
        let m = match Image::decode(CDR, &bytes.0) {
            Ok(m) => m,
            Err(e) => return self.bad(topic, "decode", format!("cannot decode: {e}")),
        };
        if let Err((kind, why)) = self.check_image(&m, DEPTH_ENCODINGS, "depth image") {
            return self.bad(topic, kind, why);
        }
        let msg = ImageMsg {
            stamp_ns: m.header.stamp_ns,
            frame_id: m.header.frame_id.clone(),
            bytes,
            compressed: false,
            arrived: now,
        };
        if let Err(e) = self.asm.push_depth(msg) {
            self.bad(topic, "stamp_backwards", e);
        }
    }

    fn on_info(&mut self, topic: &str, bytes: &Cdr, now: Instant) {
        let info = match CameraInfo::decode(CDR, &bytes.0) {
            Ok(i) => i,
            Err(e) => return self.bad(topic, "decode", format!("cannot decode: {e}")),
        };
        if let Some(c) = &self.camera {
            if c.info.k != info.k
                || (c.info.width, c.info.height) != (info.width, info.height)
                || c.info.d != info.d
            {
                self.bad(
                    topic,
                    "changed",
                    "camera_info changed while running; the first one is kept",
                );
            }
            return;
        }
        let k = match rotrack_ros::info_intrinsics(&info) {
            Ok(k) => k,
            Err(e) => return self.bad(topic, "invalid", e),
        };
        let d = match Distortion::from_named(&info.distortion_model, &info.d) {
            Ok(d) => d,
            Err(e) => return self.bad(topic, "invalid", e),
        };
        if info.width == 0 || info.height == 0 {
            return self.bad(topic, "invalid", "camera_info has an empty image size");
        }
        tracing::info!(
            "{topic}: {}x{}, fx {:.1} fy {:.1} cx {:.1} cy {:.1}, distortion `{}`",
            info.width,
            info.height,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            info.distortion_model
        );
        self.camera = Some(Camera {
            width: info.width,
            height: info.height,
            intrinsics: k,
            distortion: d,
            info,
        });
        self.camera_known_at = Some(now);
    }

    fn on_imu(&mut self, role: Role, topic: &str, bytes: &Cdr) {
        let m = match Imu::decode(CDR, &bytes.0) {
            Ok(m) => m,
            Err(e) => return self.bad(topic, "decode", format!("cannot decode: {e}")),
        };
        let finite = |a: &[f64; 3]| a.iter().all(|v| v.is_finite());
        let used = match role {
            Role::Accel => m.linear_acceleration,
            _ => m.angular_velocity,
        };
        if !finite(&used) || (role == Role::Imu && !finite(&m.linear_acceleration)) {
            return self.bad(
                topic,
                "not_finite",
                "IMU sample with a NaN or infinite value",
            );
        }
        let stamp = m.header.stamp_ns;
        if let Some(&prev) = self.imu_last.get(topic) {
            if stamp <= prev {
                return self.bad(
                    topic,
                    "stamp_backwards",
                    format!("IMU stamp {stamp} ns does not come after {prev} ns"),
                );
            }
        }
        self.imu_last.insert(topic.to_string(), stamp);
        if role == Role::Accel {
            self.last_accel = m.linear_acceleration;
            return;
        }
        // One IMU stream: the first that delivers (the combined one over a gyro when both come).
        match self.imu_source {
            None => {
                self.imu_source = Some(role);
                self.imu_frame = Some(m.header.frame_id.clone());
                tracing::info!("IMU from {topic} (frame `{}`)", m.header.frame_id);
            }
            Some(r) if r != role => return,
            _ => {}
        }
        if self.stats.imu_in > 0 && self.imu_frame.as_deref() != Some(&m.header.frame_id) {
            // Same role, another topic (a second camera): ignored.
            if self.imu_frame.is_some() && !m.header.frame_id.is_empty() {
                return;
            }
        }
        self.stats.imu_in += 1;
        let accel = if role == Role::Imu {
            m.linear_acceleration
        } else {
            self.last_accel
        };
        self.imu_queue.push_back(ImuRow {
            stamp_ns: stamp,
            gyro: m.angular_velocity,
            accel,
        });
        while self.imu_queue.len() > MAX_IMU_QUEUE {
            self.imu_queue.pop_front();
        }
        self.asm.imu_seen(stamp);
    }
}
