//! Which recording a path names, opening it as a container or a frame source, and where its
//! companion `det/` and `gt/` folders are.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Error, Result};

use crate::bag::BagContainer;
use crate::container::Container;
use crate::mcap_file::McapContainer;
use crate::source::RecordingSource;
use crate::topics::SourceOptions;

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
