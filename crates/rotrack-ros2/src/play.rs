//! `rotrack ros2 play`: a recording's topics published over DDS with their names and types, at the
//! pace of their log times (as `ros2 bag play` does), optionally with a detections file published
//! as `vision_msgs/Detection2DArray` beside the colour images.
//!
//! MCAP (ROS 2 CDR) messages go out as recorded. ROS 1 bag messages of the types the tracker reads
//! (images, compressed images, camera infos, IMU, transforms) are re-encoded as ROS 2 CDR; other
//! topics of a bag are skipped (counted). `/tf_static` is published transient-local, so a node that
//! starts later still gets it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rotrack_core::Detection;
use rotrack_ros::msgs::{
    BoundingBox2D, CameraInfo, CompressedImage, Detection2D, Detection2DArray, Header, Image, Imu,
    ObjectHypothesisWithPose, RosMessage, TfMessage,
};
use rotrack_ros::{Serialization, SourceOptions, TopicInfo};
use rustdds::{DataWriterStatus, StatusEvented, TopicDescription};

use crate::dds::{domain_from_env, publisher_qos, Cdr, Domain, Writer};
use crate::error::Ros2Error;

/// What to play.
#[derive(Debug, Clone)]
pub struct PlayOptions {
    /// The recording (`.mcap`, `.bag`).
    pub recording: PathBuf,
    /// Speed: 1 is real time, 2 twice as fast; 0 as fast as the writers go.
    pub rate: f64,
    /// A MOTChallenge `det.txt` whose frame `i` is published with the `i`-th colour image.
    pub detections: Option<PathBuf>,
    /// Where the detections go (default `/detections`).
    pub detections_topic: String,
    /// Wait up to this long for every topic to have a subscriber before starting (then two
    /// seconds more, for the subscribers to learn of the writers and for others discovered at the
    /// same time).
    pub wait_subscribers: Duration,
    /// Only these topics (all when empty).
    pub topics: Vec<String>,
}

/// What was published.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlaySummary {
    /// Messages published.
    pub messages: u64,
    /// Colour frames (and detection messages with them).
    pub frames: u64,
    /// Topics published.
    pub topics: Vec<String>,
    /// Topics skipped (type not re-encodable from ROS 1, or not serialised as ROS).
    pub skipped: Vec<String>,
    /// Topics that had no subscriber when publishing began: none subscribes to them, or
    /// `wait_subscribers` ran out (a volatile subscriber that matches later misses what was sent
    /// before).
    pub unmatched: Vec<String>,
    /// Topics whose reliable subscribers had not acknowledged every sample when play ended.
    pub unacknowledged: Vec<String>,
    /// Wall time of the replay.
    pub seconds: f64,
}

fn ros2_type(t: &TopicInfo) -> String {
    if t.msg_type.contains("/msg/") {
        t.msg_type.clone()
    } else {
        match t.msg_type.as_str() {
            "tf/tfMessage" => "tf2_msgs/msg/TFMessage".into(),
            other => other.replacen('/', "/msg/", 1),
        }
    }
}

/// Re-encodes a ROS 1 message of a type the tracker reads as ROS 2 CDR.
fn to_cdr(base_type: &str, data: &[u8]) -> Option<Result<Vec<u8>, String>> {
    let r1 = Serialization::Ros1;
    let cdr = Serialization::Cdr;
    let e = |e: rotrack_ros::msgs::MsgError| e.to_string();
    Some(match base_type {
        "sensor_msgs/Image" => Image::decode(r1, data).map(|m| m.encode(cdr)).map_err(e),
        "sensor_msgs/CompressedImage" => CompressedImage::decode(r1, data)
            .map(|m| m.encode(cdr))
            .map_err(e),
        "sensor_msgs/CameraInfo" => CameraInfo::decode(r1, data)
            .map(|m| m.encode(cdr))
            .map_err(e),
        "sensor_msgs/Imu" => Imu::decode(r1, data).map(|m| m.encode(cdr)).map_err(e),
        "tf2_msgs/TFMessage" | "tf/tfMessage" => TfMessage::decode(r1, data)
            .map(|m| m.encode(cdr))
            .map_err(e),
        _ => return None,
    })
}

fn detections_message(header: &Header, dets: &[Detection]) -> Detection2DArray {
    Detection2DArray {
        header: header.clone(),
        detections: dets
            .iter()
            .map(|d| {
                let b = &d.bbox;
                Detection2D {
                    header: header.clone(),
                    results: vec![ObjectHypothesisWithPose {
                        class_id: d.class_id.to_string(),
                        score: d.score,
                        ..Default::default()
                    }],
                    bbox: BoundingBox2D {
                        center: [(b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0],
                        theta: 0.0,
                        size_x: b.x2 - b.x1,
                        size_y: b.y2 - b.y1,
                    },
                    id: String::new(),
                }
            })
            .collect(),
    }
}

fn rec_err(path: &Path, msg: impl Into<String>) -> Ros2Error {
    Ros2Error::Track(rotrack_core::Error::recording(path, "", None, msg))
}

/// Plays a recording until its end or `stop`.
pub fn play(o: &PlayOptions, stop: &AtomicBool) -> Result<PlaySummary, Ros2Error> {
    if !(o.rate.is_finite() && o.rate >= 0.0) {
        return Err(Ros2Error::Setup(format!(
            "--rate must be 0 or positive, got {}",
            o.rate
        )));
    }
    let c = rotrack_ros::open_container(&o.recording)?;
    let topics = c.topics().to_vec();
    // The colour topic (the detections go with its frames), chosen as a tracker run chooses it.
    let color = rotrack_ros::select_topics(c.as_ref(), &SourceOptions::default())
        .ok()
        .map(|s| s.color);
    let detections: Option<Vec<Vec<Detection>>> = match &o.detections {
        Some(p) => Some(rotrack_mot::read_detections(p, None)?),
        None => None,
    };
    if detections.is_some() && color.is_none() {
        return Err(rec_err(
            &o.recording,
            "--detections needs a colour image topic in the recording",
        ));
    }
    let domain = Domain::join(domain_from_env()?, None)?;
    let mut summary = PlaySummary::default();
    let mut writers: Vec<Option<Writer>> = Vec::with_capacity(topics.len());
    for t in &topics {
        let wanted = o.topics.is_empty() || o.topics.iter().any(|n| n == &t.name);
        let ok_ser = t.serialization == Some(Serialization::Cdr)
            || (t.serialization == Some(Serialization::Ros1)
                && to_cdr(&t.base_type(), &[]).is_some());
        if !wanted || !ok_ser {
            if wanted {
                summary.skipped.push(format!("{} ({})", t.name, t.msg_type));
            }
            writers.push(None);
            continue;
        }
        let latched = t.name == "/tf_static";
        let depth = if t.base_type() == "sensor_msgs/Imu" {
            2000
        } else {
            100
        };
        writers.push(Some(domain.writer(
            &t.name,
            &ros2_type(t),
            publisher_qos(depth, latched),
        )?));
        summary.topics.push(t.name.clone());
    }
    let det_writer = match &detections {
        Some(_) => Some(domain.writer(
            &o.detections_topic,
            Detection2DArray::ROS2_TYPE,
            publisher_qos(100, false),
        )?),
        None => None,
    };
    if summary.topics.is_empty() {
        return Err(rec_err(
            &o.recording,
            "no topic to play (none of a ROS type that can be published)",
        ));
    }
    // Wait for subscribers: until every writer has one, or the limit (a topic nobody reads, such
    // as a camera_info the node ignores, makes that the whole limit; such topics are reported).
    // No shorter rule is safe: participants are discovered at different moments, so the matches
    // that came so far say nothing of a subscriber still to come.
    let wait_start = Instant::now();
    let all: Vec<&Writer> = writers.iter().flatten().chain(det_writer.iter()).collect();
    let mut matched = vec![0i32; all.len()];
    let poll = |matched: &mut [i32]| {
        for (w, n) in all.iter().zip(matched.iter_mut()) {
            while let Some(s) = w.try_recv_status() {
                if let DataWriterStatus::PublicationMatched { current, .. } = s {
                    *n = current.count();
                }
            }
        }
    };
    while wait_start.elapsed() < o.wait_subscribers && !stop.load(Ordering::SeqCst) {
        poll(&mut matched);
        if matched.iter().all(|&n| n > 0) {
            // Discovery is not symmetric in time: a reader may learn of this writer a moment
            // after this writer learnt of it (samples sent before then are lost to a volatile
            // reader), and other participants discovered at the same moment match shortly
            // after: give both two seconds.
            let settle = Instant::now();
            while settle.elapsed() < Duration::from_secs(2) {
                poll(&mut matched);
                std::thread::sleep(Duration::from_millis(50));
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    summary.unmatched = all
        .iter()
        .zip(&matched)
        .filter(|(_, &n)| n == 0)
        .map(|(w, _)| w.topic().name())
        .collect();
    drop(all);
    let start = Instant::now();
    let mut first_log: Option<u64> = None;
    let mut frame = 0usize;
    let path = o.recording.clone();
    let wanted = |i: usize| writers[i].is_some();
    let mut failed: Option<Ros2Error> = None;
    c.for_each(&wanted, &mut |m| {
        if stop.load(Ordering::SeqCst) {
            return Ok(false);
        }
        let t0 = *first_log.get_or_insert(m.log_time_ns);
        if o.rate > 0.0 {
            let due = start
                + Duration::from_secs_f64(m.log_time_ns.saturating_sub(t0) as f64 / 1e9 / o.rate);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
        let info = &topics[m.topic];
        let bytes = if info.serialization == Some(Serialization::Ros1) {
            match to_cdr(&info.base_type(), m.data) {
                Some(Ok(b)) => b,
                Some(Err(e)) => {
                    return Err(rotrack_core::Error::recording(
                        &path,
                        info.name.clone(),
                        Some(m.index),
                        format!("cannot decode: {e}"),
                    ))
                }
                None => return Ok(true),
            }
        } else {
            m.data.to_vec()
        };
        let header = (Some(m.topic) == color).then(|| {
            let ser = Serialization::Cdr;
            if info.base_type() == "sensor_msgs/CompressedImage" {
                CompressedImage::decode(ser, &bytes).map(|i| i.header)
            } else {
                Image::decode(ser, &bytes).map(|i| i.header)
            }
        });
        if let Some(w) = &writers[m.topic] {
            if let Err(e) = w.write(Cdr(bytes), None) {
                failed = Some(Ros2Error::Setup(format!(
                    "cannot publish {}: {e:?}",
                    info.name
                )));
                return Ok(false);
            }
            summary.messages += 1;
        }
        if let Some(h) = header {
            frame += 1;
            summary.frames += 1;
            if let (Some(dets), Some(w), Ok(h)) = (&detections, &det_writer, h) {
                let list = dets.get(frame - 1).map_or(&[][..], |v| &v[..]);
                let msg = detections_message(&h, list);
                if let Err(e) = w.write(Cdr(msg.encode(Serialization::Cdr)), None) {
                    failed = Some(Ros2Error::Setup(format!(
                        "cannot publish {}: {e:?}",
                        o.detections_topic
                    )));
                    return Ok(false);
                }
                summary.messages += 1;
            }
        }
        Ok(true)
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    // Reliable readers get up to 5 s to acknowledge the last samples before the writers go.
    for w in writers.iter().flatten().chain(det_writer.iter()) {
        if !matches!(w.wait_for_acknowledgments(Duration::from_secs(5)), Ok(true)) {
            summary.unacknowledged.push(w.topic().name());
        }
    }
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros1_types_map_to_ros2_names() {
        let t = |ty: &str| TopicInfo {
            name: "/x".into(),
            msg_type: ty.into(),
            serialization: Some(Serialization::Ros1),
            encoding: "ros1".into(),
            count: 1,
        };
        assert_eq!(ros2_type(&t("sensor_msgs/Image")), "sensor_msgs/msg/Image");
        assert_eq!(ros2_type(&t("tf/tfMessage")), "tf2_msgs/msg/TFMessage");
        assert_eq!(ros2_type(&t("sensor_msgs/msg/Imu")), "sensor_msgs/msg/Imu");
        assert!(to_cdr("std_msgs/String", &[]).is_none());
    }

    #[test]
    fn a_ros1_image_re_encodes_as_the_same_cdr_image() {
        let img = Image {
            header: Header {
                seq: 3,
                stamp_ns: 1_700_000_000_123_000_000,
                frame_id: "cam".into(),
            },
            height: 1,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: 6,
            data: &[1, 2, 3, 4, 5, 6],
        };
        let r1 = img.encode(Serialization::Ros1);
        let cdr = to_cdr("sensor_msgs/Image", &r1).unwrap().unwrap();
        let back = Image::decode(Serialization::Cdr, &cdr).unwrap();
        assert_eq!(back.data, img.data);
        assert_eq!(back.header.stamp_ns, img.header.stamp_ns);
        assert_eq!(back.header.frame_id, "cam");
    }
}
