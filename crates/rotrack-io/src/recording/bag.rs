//! ROS 1 bags (format 2.0): [`BagContainer`] reads them (with the `rosbag` crate), [`BagWriter`]
//! writes them.
//!
//! PLACEHOLDER: being written.

use std::path::{Path, PathBuf};

use rotrack_core::Result;

use super::{Container, RawMessage, TopicInfo};

/// A ROS 1 bag opened for reading.
pub struct BagContainer {
    path: PathBuf,
    topics: Vec<TopicInfo>,
}

impl BagContainer {
    /// Opens a bag: reads its connections and per-connection message counts from the index.
    pub fn open(path: &Path) -> Result<Self> {
        let _ = path;
        todo!("placeholder")
    }
}

impl Container for BagContainer {
    fn path(&self) -> &Path {
        &self.path
    }
    fn format(&self) -> &'static str {
        "ROS 1 bag"
    }
    fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }
    fn for_each(
        &self,
        wanted: &dyn Fn(usize) -> bool,
        visit: &mut dyn FnMut(RawMessage<'_>) -> Result<bool>,
    ) -> Result<()> {
        let _ = (wanted, visit);
        todo!("placeholder")
    }
}

/// Writes a ROS 1 bag.
pub struct BagWriter {}

impl BagWriter {
    /// Creates the file.
    pub fn create(path: &Path) -> Result<Self> {
        let _ = path;
        todo!("placeholder")
    }

    /// Adds a topic (a bag connection); returns its id for [`write`](Self::write).
    pub fn add_topic(
        &mut self,
        topic: &str,
        msg_type: &str,
        md5sum: &str,
        definition: &str,
    ) -> Result<u32> {
        let _ = (topic, msg_type, md5sum, definition);
        todo!("placeholder")
    }

    /// Writes one serialised message with its record time (nanoseconds).
    pub fn write(&mut self, conn: u32, time_ns: u64, data: &[u8]) -> Result<()> {
        let _ = (conn, time_ns, data);
        todo!("placeholder")
    }

    /// Writes the index and closes the file.
    pub fn finish(self) -> Result<()> {
        todo!("placeholder")
    }
}
