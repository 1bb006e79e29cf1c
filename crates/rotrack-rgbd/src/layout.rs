//! Where a frame's image files are: the default names, a list file, or a name pattern
//! (`[images]` of `camera.toml`).

use std::path::{Path, PathBuf};

use rotrack_core::{Error, Result};

use crate::camera::NamePattern;

/// The image file of each frame, resolved once when the sequence opens.
#[derive(Debug, Clone)]
pub(super) enum ImagePaths {
    /// `<dir>/<sub>/<frame:06><ext>`.
    Default {
        dir: PathBuf,
        sub: String,
        ext: String,
    },
    /// Frame k is entry k - 1.
    List(Vec<PathBuf>),
    /// `<dir>/<pattern with start + k - 1>`.
    Pattern {
        dir: PathBuf,
        pattern: NamePattern,
        start: u32,
    },
}

impl ImagePaths {
    /// The file of `frame` (1-based); `None` beyond a list's end.
    pub(super) fn path(&self, frame: u32) -> Option<PathBuf> {
        match self {
            ImagePaths::Default { dir, sub, ext } => {
                Some(dir.join(sub).join(format!("{frame:06}{ext}")))
            }
            ImagePaths::List(paths) => paths.get((frame as usize).checked_sub(1)?).cloned(),
            ImagePaths::Pattern {
                dir,
                pattern,
                start,
            } => Some(dir.join(pattern.name(u64::from(*start) + u64::from(frame) - 1))),
        }
    }

    /// Reads a list file `<dir>/<list>`, which must have exactly `frames` entries.
    pub(super) fn read_list(dir: &Path, list: &str, frames: u32) -> Result<ImagePaths> {
        let path = dir.join(list);
        let text = rotrack_core::fs::read_text_limited(&path, rotrack_core::fs::MAX_TABLE_BYTES)?;
        let entries = parse_list(&text, &path)?;
        if entries.len() != frames as usize {
            return Err(Error::parse(
                &path,
                0,
                format!(
                    "lists {} images but seqinfo.ini seqLength is {frames}",
                    entries.len()
                ),
            ));
        }
        Ok(ImagePaths::List(
            entries.into_iter().map(|e| dir.join(e)).collect(),
        ))
    }
}

/// The entries of a list file's text: one path per line relative to the sequence folder, skipping
/// empty lines and lines that start with `#`; an absolute path is an error naming the line.
pub(super) fn parse_list(text: &str, path: &Path) -> Result<Vec<String>> {
    let text = rotrack_source::strip_bom(text);
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let entry = line.trim();
        if entry.is_empty() || entry.starts_with('#') {
            continue;
        }
        if Path::new(entry).is_absolute() {
            return Err(Error::parse(
                path,
                i + 1,
                format!("`{entry}` must be relative to the sequence folder"),
            ));
        }
        out.push(entry.to_string());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::fixtures::{expect_frame_error, scratch, write_seq};
    use crate::{depth_path, CameraFile, RgbdSequence, CAMERA_FILE};
    use rotrack_mot::images::load_color;
    use rotrack_source::FrameSource;

    fn set_images(dir: &Path, f: impl FnOnce(&mut CameraFile)) {
        let mut cam = CameraFile::read(&dir.join(CAMERA_FILE)).unwrap();
        f(&mut cam);
        cam.write(&dir.join(CAMERA_FILE)).unwrap();
    }

    fn mv(dir: &Path, from: impl AsRef<Path>, to: &str) {
        let to = dir.join(to);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::rename(dir.join(from), to).unwrap();
    }

    /// Reads every frame with colour and checks the fixture's pixel values.
    fn check_frames(dir: &Path) {
        let mut seq = RgbdSequence::open(dir).unwrap();
        let mut n = 0u32;
        while let Some(f) = seq.next_frame(true) {
            let f = f.unwrap();
            n += 1;
            assert_eq!(f.color.as_ref().unwrap().data[5], 5u8.wrapping_mul(n as u8));
            assert_eq!(f.depth.as_ref().unwrap().data[3], 30 + n as u16);
        }
        assert_eq!(n, 4);
    }

    #[test]
    fn a_list_file_names_the_images() {
        let dir = scratch("list");
        write_seq(&dir);
        let mut list = String::from("# colour frames, in order\n\n");
        let mut depth = String::new();
        for f in 1..=4u32 {
            let name = format!("cam/shot {f}.png");
            mv(&dir, format!("img1/{f:06}.png"), &name);
            list.push_str(&format!("  {name}  \n"));
            mv(&dir, depth_path(&dir, f), &format!("d/{f}.png"));
            depth.push_str(&format!("d/{f}.png\n"));
        }
        std::fs::remove_dir_all(dir.join("img1")).unwrap();
        std::fs::remove_dir_all(dir.join("depth")).unwrap();
        std::fs::write(dir.join("rgb.txt"), &list).unwrap();
        std::fs::write(dir.join("depth.txt"), &depth).unwrap();
        set_images(&dir, |c| {
            c.images.list = Some("rgb.txt".into());
            c.images.depth_list = Some("depth.txt".into());
        });
        let seq = RgbdSequence::open(&dir).unwrap();
        assert_eq!(seq.image_path(2).unwrap(), dir.join("cam/shot 2.png"));
        assert_eq!(seq.image_path(5), None);
        check_frames(&dir);

        // A list with the wrong length, an absolute entry, or a missing image is refused.
        std::fs::write(dir.join("rgb.txt"), "cam/shot 1.png\n").unwrap();
        let e = RgbdSequence::open(&dir).unwrap_err().to_string();
        assert!(
            e.contains("rgb.txt") && e.contains("lists 1 images") && e.contains("seqLength is 4"),
            "{e}"
        );
        std::fs::write(dir.join("rgb.txt"), format!("{list}/etc/x.png\n")).unwrap();
        let e = RgbdSequence::open(&dir).unwrap_err().to_string();
        assert!(e.contains("rgb.txt:7") && e.contains("relative"), "{e}");
        std::fs::write(dir.join("rgb.txt"), list.replace("shot 3", "shot 9")).unwrap();
        expect_frame_error(&dir, true, &["shot 9.png"]);
        std::fs::remove_file(dir.join("rgb.txt")).unwrap();
        let e = RgbdSequence::open(&dir).unwrap_err().to_string();
        assert!(e.contains("rgb.txt"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_name_pattern_names_the_images() {
        let dir = scratch("pattern");
        write_seq(&dir);
        for f in 1..=4u32 {
            mv(
                &dir,
                format!("img1/{f:06}.png"),
                &format!("rgb/frame_{:05}.png", f - 1),
            );
            mv(&dir, depth_path(&dir, f), &format!("aligned/{}.png", f - 1));
        }
        std::fs::remove_dir_all(dir.join("img1")).unwrap();
        std::fs::remove_dir_all(dir.join("depth")).unwrap();
        set_images(&dir, |c| {
            c.images.pattern = Some("rgb/frame_{:05}.png".into());
            c.images.depth_pattern = Some("aligned/{}.png".into());
            c.images.start = Some(0);
        });
        let seq = RgbdSequence::open(&dir).unwrap();
        assert_eq!(seq.image_path(1).unwrap(), dir.join("rgb/frame_00000.png"));
        assert_eq!(seq.depth_path(4).unwrap(), dir.join("aligned/3.png"));
        let first = load_color(&seq.image_path(1).unwrap()).unwrap();
        assert_eq!(first.data[5], 5);
        check_frames(&dir);
        // With the default start (1) the last frame's file is missing.
        set_images(&dir, |c| c.images.start = None);
        expect_frame_error(&dir, true, &["frame_00004.png"]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
