//! Robot recordings: ROS 2 MCAP files and ROS 1 `.bag` files read as frame sources.
//!
//! A recording is a [`Container`] of serialised messages on named topics. [`msgs`] decodes the few
//! message types a tracker needs (images, compressed images, camera infos, IMU samples, transforms)
//! from ROS 2 CDR and ROS 1 serialisation.

pub mod msgs;

mod bag;
mod convert;
mod inspect;
mod mcap_file;
mod source;
mod topics;

pub use bag::{BagContainer, BagWriter};
pub use convert::{
    rotation_to_quaternion, topic, write_folder, write_recording, RecordingFormat, WriteOptions,
    WriteSummary, COLOR_FRAME, IMU_FRAME, STAMP_BASE_NS,
};
pub use inspect::{topic_stats, TopicStats};
pub use mcap_file::{ChunkCompression, McapContainer, McapWriter};
pub use source::{
    decode_color, decode_depth, index_recording, ns_to_s, PlannedFrame, RecordingIndex,
    RecordingSource,
};
pub use topics::{select_topics, SourceOptions, StampSource, TopicSelection, SOURCE_KEYS};

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Error, Result};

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

/// Which recording a path names, if any: an `.mcap` or `.bag` file, or a ROS 2 bag folder
/// (`metadata.yaml` beside its `.mcap` files).
pub fn recording_file(path: &Path) -> Option<PathBuf> {
    if path.is_file() {
        let ext = path.extension()?.to_str()?;
        return matches!(ext, "mcap" | "bag" | "db3").then(|| path.to_path_buf());
    }
    if path.is_dir() && path.join("metadata.yaml").is_file() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3")))
            .collect();
        files.sort();
        return files.into_iter().next();
    }
    None
}

/// Opens a recording file as a container (MCAP or ROS 1 bag, by extension and magic bytes).
pub fn open_container(path: &Path) -> Result<Arc<dyn Container>> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    match ext {
        "mcap" => Ok(Arc::new(McapContainer::open(path)?)),
        "bag" => Ok(Arc::new(BagContainer::open(path)?)),
        "db3" => Err(Error::recording(
            path,
            "",
            None,
            "ROS 2 sqlite3 (.db3) bags are not read; convert it to MCAP with `ros2 bag convert` (storage_id: mcap) and pass the .mcap",
        )),
        _ => Err(Error::recording(
            path,
            "",
            None,
            "not a recording: expected a .mcap or .bag file",
        )),
    }
}

/// Opens a recording as a frame source with the given topic options.
pub fn open_recording(path: &Path, o: &SourceOptions) -> Result<RecordingSource> {
    RecordingSource::new(open_container(path)?, o)
}

/// The folder that holds a sequence's `det/` and `gt/`: for a recording file `<dir>/<name>.mcap`
/// (or `.bag`) its companion folder `<dir>/<name>`, for a ROS 2 bag folder or a sequence folder the
/// folder itself.
pub fn companion_dir(path: &Path) -> PathBuf {
    if path.is_file() && recording_file(path).is_some() {
        path.with_extension("")
    } else {
        path.to_path_buf()
    }
}
