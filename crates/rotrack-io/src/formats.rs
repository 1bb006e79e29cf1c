//! The table of sequence formats the opener knows: each entry says how to recognise a path and how
//! to open it. Adding a format is one entry here (and its reader crate).

use std::path::Path;

use rotrack_core::Result;
use rotrack_ros::SourceOptions;
use rotrack_source::FrameSource;

/// One sequence format: how to recognise a path and how to open it.
pub struct Format {
    /// A short name, for messages (`ROS recording`, `RGB-D + IMU`, ...).
    pub name: &'static str,
    /// What marks a folder of this format, for the error that lists them (`camera.toml (RGB-D +
    /// IMU)`); empty for formats that are files, not folders.
    pub marker: &'static str,
    /// Whether `path` is of this format. Cheap: it looks at names and, at most, file magic.
    pub probe: fn(&Path) -> bool,
    /// Opens `path` (which `probe` accepted) with the topic options of a config's `[source]` table.
    pub open: fn(&Path, &SourceOptions) -> Result<Box<dyn FrameSource>>,
}

impl std::fmt::Debug for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Format").field("name", &self.name).finish()
    }
}

/// The formats, in the order they are tried. The last one is the fallback that the error for an
/// unrecognised folder names first (a plain MOTChallenge folder).
pub const FORMATS: &[Format] = &[
    Format {
        name: "ROS recording",
        marker: "",
        probe: |p| rotrack_ros::recording_file(p).is_some(),
        open: |p, o| {
            // `probe` accepted the path, so it names a recording file.
            let file = rotrack_ros::recording_file(p).unwrap_or_else(|| p.to_path_buf());
            Ok(Box::new(rotrack_ros::open_recording(&file, o)?))
        },
    },
    Format {
        name: "video",
        marker: "",
        probe: rotrack_video::is_video_file,
        open: |p, _| Ok(Box::new(rotrack_video::VideoFile::open(p)?)),
    },
    Format {
        name: "RGB-D + IMU",
        marker: "camera.toml (RGB-D + IMU)",
        probe: rotrack_rgbd::is_rgbd_sequence,
        open: |p, _| Ok(Box::new(rotrack_rgbd::RgbdSequence::open(p)?)),
    },
    Format {
        name: "EuRoC",
        marker: "mav0/cam0/data.csv (EuRoC)",
        probe: rotrack_datasets::is_euroc_folder,
        open: |p, _| Ok(Box::new(rotrack_datasets::EurocSequence::open(p)?)),
    },
    Format {
        name: "TUM RGB-D",
        marker: "rgb.txt + depth.txt (TUM RGB-D)",
        probe: rotrack_datasets::is_tum_folder,
        open: |p, _| Ok(Box::new(rotrack_datasets::TumSequence::open(p)?)),
    },
    Format {
        name: "image folder",
        marker: "image files (.png, .jpg; --frame-rate)",
        probe: rotrack_video::is_image_folder,
        open: |p, o| {
            let rate = o.frame_rate.unwrap_or_else(|| {
                tracing::warn!(
                    "{}: a folder of images has no times; assuming {} frames/s (--frame-rate or [source] frame_rate sets it)",
                    p.display(),
                    rotrack_video::DEFAULT_FRAME_RATE
                );
                rotrack_video::DEFAULT_FRAME_RATE
            });
            Ok(Box::new(rotrack_video::ImageFolder::open(p, rate)?))
        },
    },
    Format {
        name: "MOTChallenge",
        marker: "seqinfo.ini (MOTChallenge)",
        probe: |p| p.join("seqinfo.ini").is_file(),
        open: |p, _| Ok(Box::new(rotrack_mot::MotSequence::open(p)?)),
    },
];
