//! Video files and plain image folders as sequences, for a user's own footage: a phone or action
//! camera clip (H.264 in MP4 or Matroska, [`VideoFile`]) or a folder of numbered JPEG/PNG frames
//! ([`ImageFolder`]), both [`rotrack_source::FrameSource`]s that the opener's format table
//! (`rotrack-io`) picks by what the path is. Neither has depth or an IMU: they feed the 2D
//! trackers (and image-based camera motion compensation). [`Mp4Writer`] writes frames (drawn
//! tracks, say) as an H.264 MP4 that any player opens.
//!
//! Decoding and encoding use Cisco's OpenH264 through the `openh264` crate, compiled from its
//! bundled source: no system library, the same code on every machine. Containers are read by
//! [`demux`] (MP4) and [`mkv`] (Matroska), every size and count checked (the `mp4` crate hung and
//! panicked on corrupted files); MP4 is written by the `mp4` crate.

pub mod avc;
pub mod demux;
pub mod folder;
pub mod mkv;
pub mod video;
pub mod writer;

pub use folder::{image_files, is_image_folder, natural_cmp, ImageFolder, DEFAULT_FRAME_RATE};
pub use video::{is_video_file, VideoFile, VIDEO_EXTENSIONS};
pub use writer::Mp4Writer;
