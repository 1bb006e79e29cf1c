//! The container abstraction: a recording file's topics and its serialised messages in file order.

use std::path::Path;

use rotrack_core::Result;

/// How a recording serialises its messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Serialization {
    /// ROS 2 CDR (MCAP `message_encoding = "cdr"`): a 4-byte encapsulation header, then aligned fields.
    Cdr,
    /// ROS 1 serialisation (bags, MCAP `ros1`): little endian, packed.
    Ros1,
}

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// The topic name, e.g. `/camera/color/image_raw`.
    pub name: String,
    /// The message type as the recording states it (`sensor_msgs/msg/Image` or `sensor_msgs/Image`).
    pub msg_type: String,
    /// How its messages are serialised, when it is a ROS serialisation this crate decodes.
    pub serialization: Option<Serialization>,
    /// The message encoding as the file states it (`cdr`, `ros1`, `json`, ...).
    pub encoding: String,
    /// Number of messages (from the file's index or summary).
    pub count: u64,
}

impl TopicInfo {
    /// The type without the ROS 2 `/msg/` part: `sensor_msgs/Image` for both ROS versions.
    pub fn base_type(&self) -> String {
        self.msg_type.replacen("/msg/", "/", 1)
    }
}

/// One serialised message, borrowed from the container while it is visited.
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    /// Index of its topic in [`Container::topics`].
    pub topic: usize,
    /// 0-based index of the message on its topic, in file order.
    pub index: u64,
    /// The time the recorder logged it (receive time), nanoseconds.
    pub log_time_ns: u64,
    /// The serialised message.
    pub data: &'a [u8],
}

/// A recording file: its topics, and its messages in file order.
pub trait Container: Send + Sync {
    /// The file.
    fn path(&self) -> &Path;

    /// What kind of file this is, for messages (`MCAP`, `ROS 1 bag`).
    fn format(&self) -> &'static str;

    /// Its topics, in a stable order.
    fn topics(&self) -> &[TopicInfo];

    /// Visits, in file order, every message whose topic index `wanted` accepts; stops early when
    /// `visit` returns `Ok(false)`. Errors name the file (and topic and message index when one
    /// message is at fault): a truncated file, a CRC mismatch, a record that does not parse.
    fn for_each(
        &self,
        wanted: &dyn Fn(usize) -> bool,
        visit: &mut dyn FnMut(RawMessage<'_>) -> Result<bool>,
    ) -> Result<()>;
}
