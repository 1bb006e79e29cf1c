//! Opening a path with the reader that fits it, through the [`FORMATS`] table.

use std::path::Path;

use rotrack_core::{Error, Result};
use rotrack_ros::SourceOptions;
use rotrack_source::FrameSource;

use crate::formats::FORMATS;

/// Opens a sequence folder or recording with the reader that fits it (default topic options).
pub fn open_sequence(path: &Path) -> Result<Box<dyn FrameSource>> {
    open_sequence_with(path, &SourceOptions::default())
}

/// Opens a sequence with the first format of [`FORMATS`] that recognises the path:
/// - a `.mcap` or `.bag` file, or a ROS 2 bag folder: a [`rotrack_ros::RecordingSource`] with the
///   topic options `o` (the `[source]` table of a config);
/// - an `.mp4` / `.m4v` / `.mov` / `.mkv` file: an H.264 video ([`rotrack_video::VideoFile`]);
/// - a folder with a `camera.toml`: an RGB-D + IMU sequence ([`rotrack_rgbd::RgbdSequence`]);
/// - a EuRoC/ASL folder ([`rotrack_datasets::EurocSequence`]) or a TUM RGB-D folder
///   ([`rotrack_datasets::TumSequence`]);
/// - a folder of images without a `seqinfo.ini`: [`rotrack_video::ImageFolder`] at
///   `o.frame_rate` (30 when unset, with a warning);
/// - a folder with a `seqinfo.ini`: a plain MOTChallenge sequence ([`rotrack_mot::MotSequence`]).
///
/// Any other file is refused; any other folder is refused naming what each format needs.
pub fn open_sequence_with(path: &Path, o: &SourceOptions) -> Result<Box<dyn FrameSource>> {
    if let Some(format) = FORMATS.iter().find(|f| (f.probe)(path)) {
        return (format.open)(path, o);
    }
    if path.is_file() {
        return Err(Error::parse(
            path,
            0,
            "not a sequence: expected a folder (MOTChallenge, RGB-D + IMU, EuRoC, TUM, images), a .mcap / .bag recording or an .mp4 / .m4v / .mov / .mkv video",
        ));
    }
    if path.is_dir() {
        return Err(Error::parse(
            path.join("seqinfo.ini"),
            0,
            format!("not a sequence folder: no {}", folder_markers()),
        ));
    }
    if !path.exists() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
        ));
    }
    // Something else (a socket, a path we may not read): the plain reader names what failed.
    Ok(Box::new(rotrack_mot::MotSequence::open(path)?))
}

/// The folder markers of [`FORMATS`], the fallback (last) first: `a, b, c or d`.
fn folder_markers() -> String {
    let mut markers: Vec<&str> = FORMATS
        .iter()
        .map(|f| f.marker)
        .filter(|m| !m.is_empty())
        .collect();
    if let Some(last) = markers.pop() {
        markers.insert(0, last);
    }
    match markers.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        Some((last, _)) => last.to_string(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_folder_error_names_every_format_the_fallback_first() {
        assert_eq!(
            folder_markers(),
            "seqinfo.ini (MOTChallenge), camera.toml (RGB-D + IMU), mav0/cam0/data.csv (EuRoC), \
             rgb.txt + depth.txt (TUM RGB-D) or image files (.png, .jpg; --frame-rate)"
        );
    }

    #[test]
    fn a_file_that_is_no_recording_is_refused() {
        let dir = std::env::temp_dir().join(format!("rotrack-io-open-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("notes.txt");
        std::fs::write(&file, "x").unwrap();
        let e = open_sequence(&file).err().unwrap().to_string();
        assert!(e.contains("not a sequence: expected a folder"), "{e}");
        let e = open_sequence(&dir).err().unwrap().to_string();
        assert!(e.contains("not a sequence folder: no seqinfo.ini"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
