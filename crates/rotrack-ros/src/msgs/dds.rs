//! The names ROS 2 gives its message types on DDS (`pkg::msg::dds_::Name_`), both ways.

/// Whether `s` is a ROS 2 package name: lowercase letters, digits and single underscores, starting
/// with a letter and not ending with an underscore (rosidl's rule).
fn is_package_name(s: &str) -> bool {
    let b = s.as_bytes();
    b.first().is_some_and(u8::is_ascii_lowercase)
        && b.iter()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == b'_')
        && !s.contains("__")
        && !s.ends_with('_')
}

/// Whether `s` is a ROS 2 message name: an uppercase letter, then letters and digits (rosidl's
/// rule; so a DDS name's trailing `_` is never part of it).
fn is_message_name(s: &str) -> bool {
    let b = s.as_bytes();
    b.first().is_some_and(u8::is_ascii_uppercase) && b.iter().all(u8::is_ascii_alphanumeric)
}

/// The DDS type name of a ROS 2 message type: `sensor_msgs/msg/Image` →
/// `sensor_msgs::msg::dds_::Image_`. `None` for a name not of the form `pkg/msg/Name` with a
/// valid package and message name (a ROS 1 `pkg/Name`, a service, an empty part, ...).
pub fn dds_type_name(ros2_type: &str) -> Option<String> {
    let mut parts = ros2_type.split('/');
    let (pkg, kind, name) = (parts.next()?, parts.next()?, parts.next()?);
    if parts.next().is_some() || kind != "msg" || !is_package_name(pkg) || !is_message_name(name) {
        return None;
    }
    Some(format!("{pkg}::msg::dds_::{name}_"))
}

/// The ROS 2 message type of a DDS type name, the inverse of [`dds_type_name`]:
/// `sensor_msgs::msg::dds_::Image_` → `sensor_msgs/msg/Image`. `None` for any other form.
pub fn ros2_type_of_dds(dds: &str) -> Option<String> {
    let (pkg, rest) = dds.split_once("::msg::dds_::")?;
    let name = rest.strip_suffix('_')?;
    if !is_package_name(pkg) || !is_message_name(name) {
        return None;
    }
    Some(format!("{pkg}/msg/{name}"))
}
