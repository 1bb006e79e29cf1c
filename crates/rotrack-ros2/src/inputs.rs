//! The topics the node subscribes to: the realsense-ros names by default (the same lists
//! `rotrack inspect` and the recording readers use, ROS 2 layouts only), the config's `[source]`
//! names, or flags; each with its message type and QoS.

use rotrack_ros::msgs::{
    CameraInfo, CompressedImage, Detection2DArray, Image, Imu, RosMessage, TfMessage,
};

use crate::dds::{subscription_qos, Domain, Reader};
use crate::error::Ros2Error;

/// What a subscription carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// `sensor_msgs/Image` colour.
    Color,
    /// `sensor_msgs/CompressedImage` colour.
    ColorCompressed,
    /// `sensor_msgs/Image` depth aligned to colour (16UC1 / mono16 raw units, 32FC1 metres).
    Depth,
    /// The colour `sensor_msgs/CameraInfo`.
    Info,
    /// `sensor_msgs/Imu` with gyro and accelerometer.
    Imu,
    /// `sensor_msgs/Imu` gyro only.
    Gyro,
    /// `sensor_msgs/Imu` accelerometer only.
    Accel,
    /// `tf2_msgs/TFMessage` on `/tf_static`.
    TfStatic,
    /// `vision_msgs/Detection2DArray` from another node.
    Detections,
}

impl Role {
    fn ros2_type(self) -> &'static str {
        match self {
            Role::Color | Role::Depth => Image::ROS2_TYPE,
            Role::ColorCompressed => CompressedImage::ROS2_TYPE,
            Role::Info => CameraInfo::ROS2_TYPE,
            Role::Imu | Role::Gyro | Role::Accel => Imu::ROS2_TYPE,
            Role::TfStatic => TfMessage::ROS2_TYPE,
            Role::Detections => Detection2DArray::ROS2_TYPE,
        }
    }
}

/// Topic names chosen by flags or `[source]` (`None`: the realsense-ros defaults).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicNames {
    /// Colour (`Image`; its `/compressed` sibling is subscribed too).
    pub color: Option<String>,
    /// Aligned depth.
    pub depth: Option<String>,
    /// Colour camera info.
    pub camera_info: Option<String>,
    /// Combined IMU.
    pub imu: Option<String>,
    /// Gyro.
    pub gyro: Option<String>,
    /// Accelerometer.
    pub accel: Option<String>,
    /// Static transforms (default `/tf_static`).
    pub tf_static: Option<String>,
    /// Detections (none by default: the config's detector runs).
    pub detections: Option<String>,
}

fn live(list: &[&str]) -> Vec<String> {
    list.iter()
        .filter(|t| !t.starts_with("/device_0"))
        .map(|t| t.to_string())
        .collect()
}

/// One subscription.
pub struct Input {
    /// Its role.
    pub role: Role,
    /// The ROS 2 topic name.
    pub topic: String,
    /// The reader.
    pub reader: Reader,
}

/// The subscription plan: `(role, topic)` pairs, before any DDS entity exists.
pub fn plan(names: &TopicNames, remap: &dyn Fn(&str) -> String) -> Vec<(Role, String)> {
    let mut out: Vec<(Role, String)> = Vec::new();
    let mut add = |role: Role, topics: Vec<String>| {
        for t in topics {
            let t = remap(&t);
            if !out.iter().any(|(r, n)| *r == role && *n == t) {
                out.push((role, t));
            }
        }
    };
    let colors: Vec<String> = match &names.color {
        Some(c) => vec![c.clone()],
        None => live(rotrack_ros::COLOR_DEFAULTS)
            .into_iter()
            .filter(|t| !t.ends_with("/compressed"))
            .collect(),
    };
    add(
        Role::ColorCompressed,
        colors.iter().map(|c| format!("{c}/compressed")).collect(),
    );
    let infos: Vec<String> = match &names.camera_info {
        Some(i) => vec![i.clone()],
        None => colors
            .iter()
            .flat_map(|c| rotrack_ros::sibling_info(c))
            .collect(),
    };
    add(Role::Color, colors);
    add(Role::Info, infos);
    add(
        Role::Depth,
        match &names.depth {
            Some(d) => vec![d.clone()],
            None => live(rotrack_ros::ALIGNED_DEPTH_DEFAULTS),
        },
    );
    let explicit_imu = names.imu.is_some() || names.gyro.is_some();
    if let Some(i) = &names.imu {
        add(Role::Imu, vec![i.clone()]);
    } else if !explicit_imu {
        add(Role::Imu, live(rotrack_ros::IMU_DEFAULTS));
    }
    if let Some(g) = &names.gyro {
        add(Role::Gyro, vec![g.clone()]);
    } else if !explicit_imu {
        add(Role::Gyro, live(rotrack_ros::GYRO_DEFAULTS));
    }
    match &names.accel {
        Some(a) => add(Role::Accel, vec![a.clone()]),
        None if names.gyro.is_none() && names.imu.is_none() => {
            add(Role::Accel, live(rotrack_ros::ACCEL_DEFAULTS))
        }
        None => {}
    }
    add(
        Role::TfStatic,
        vec![names
            .tf_static
            .clone()
            .unwrap_or_else(|| "/tf_static".into())],
    );
    if let Some(d) = &names.detections {
        add(Role::Detections, vec![d.clone()]);
    }
    out
}

/// Subscribes to every topic of the plan. Images and IMU keep a history deep enough that samples
/// are not lost while the tracker works on a frame (IMU at 400 Hz for a 100 ms frame is 40).
pub fn subscribe(
    domain: &Domain,
    plan: &[(Role, String)],
    no_drop: bool,
) -> Result<Vec<Input>, Ros2Error> {
    plan.iter()
        .map(|(role, topic)| {
            let mut qos = subscription_qos(no_drop, *role == Role::TfStatic);
            if !no_drop {
                let depth = match role {
                    Role::Imu | Role::Gyro | Role::Accel => 1000,
                    Role::Color | Role::ColorCompressed | Role::Depth | Role::Detections => 30,
                    Role::Info | Role::TfStatic => 10,
                };
                qos = qos.modify_by(
                    &rustdds::QosPolicyBuilder::new()
                        .history(rustdds::policy::History::KeepLast { depth })
                        .build(),
                );
            }
            Ok(Input {
                role: *role,
                topic: topic.clone(),
                reader: domain.reader(topic, role.ros2_type(), qos)?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_plan_follows_realsense_ros() {
        let p = plan(&TopicNames::default(), &|s| s.to_string());
        let has = |r: Role, t: &str| p.iter().any(|(rr, tt)| *rr == r && tt == t);
        assert!(has(Role::Color, "/camera/color/image_raw"));
        assert!(has(Role::Color, "/camera/camera/color/image_raw"));
        assert!(has(
            Role::ColorCompressed,
            "/camera/color/image_raw/compressed"
        ));
        assert!(has(Role::Info, "/camera/color/camera_info"));
        assert!(has(Role::Depth, "/camera/aligned_depth_to_color/image_raw"));
        assert!(has(Role::Imu, "/camera/imu"));
        assert!(has(Role::Gyro, "/camera/gyro/sample"));
        assert!(has(Role::Accel, "/camera/accel/sample"));
        assert!(has(Role::TfStatic, "/tf_static"));
        assert!(!p.iter().any(|(r, _)| *r == Role::Detections));
        assert!(!p.iter().any(|(_, t)| t.starts_with("/device_0")));
    }

    #[test]
    fn named_topics_replace_defaults_and_remaps_apply() {
        let names = TopicNames {
            color: Some("/cam/rgb".into()),
            imu: Some("/imu/data".into()),
            detections: Some("/detector/out".into()),
            ..Default::default()
        };
        let p = plan(&names, &|s: &str| s.replace("/imu/data", "/imu/remapped"));
        let topics: Vec<_> = p.iter().map(|(_, t)| t.as_str()).collect();
        assert!(topics.contains(&"/cam/rgb"));
        assert!(topics.contains(&"/cam/rgb/compressed"));
        assert!(topics.contains(&"/cam/camera_info"));
        assert!(topics.contains(&"/imu/remapped"));
        assert!(topics.contains(&"/detector/out"));
        assert!(!topics.contains(&"/camera/gyro/sample"));
        assert!(!topics.contains(&"/camera/color/image_raw"));
    }
}
