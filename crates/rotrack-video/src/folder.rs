//! A plain folder of images (no `seqinfo.ini`): the frames in natural name order.

use std::cmp::Ordering;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{Error, Frame, ImuSample, Result};
use rotrack_source::{FrameSource, SeqInfo, MAX_IMAGE_SIDE, MAX_SEQ_LENGTH};

/// The image file extensions a folder's frames may have (case-insensitive), those the `image`
/// build of the workspace decodes.
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg"];

/// The frame rate a folder is given when none is named (`--frame-rate`, `[source] frame_rate`).
pub const DEFAULT_FRAME_RATE: f64 = 30.0;

fn is_image_name(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// Whether `dir` is a folder of images with no `seqinfo.ini` (a MOTChallenge folder is not this).
/// Cheap: it reads the folder's names only.
pub fn is_image_folder(dir: &Path) -> bool {
    if !dir.is_dir() || dir.join("seqinfo.ini").exists() {
        return false;
    }
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries
            .map_while(|e| e.ok())
            .any(|e| is_image_name(&e.path()) && e.path().is_file())
    })
}

/// Compares names the way people number files: runs of digits by value (`frame2` before
/// `frame10`), the rest byte by byte; equal values with more leading zeros after fewer, and the
/// plain byte order last, so that the order is total.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (ab, bb) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < ab.len() && j < bb.len() {
        if ab[i].is_ascii_digit() && bb[j].is_ascii_digit() {
            let si = i;
            while i < ab.len() && ab[i].is_ascii_digit() {
                i += 1;
            }
            let sj = j;
            while j < bb.len() && bb[j].is_ascii_digit() {
                j += 1;
            }
            let (da, db) = (&a[si..i], &b[sj..j]);
            let (ta, tb) = (da.trim_start_matches('0'), db.trim_start_matches('0'));
            let o = ta
                .len()
                .cmp(&tb.len())
                .then_with(|| ta.cmp(tb))
                .then_with(|| da.len().cmp(&db.len()));
            if o != Ordering::Equal {
                return o;
            }
        } else {
            let o = ab[i].cmp(&bb[j]);
            if o != Ordering::Equal {
                return o;
            }
            i += 1;
            j += 1;
        }
    }
    (ab.len() - i).cmp(&(bb.len() - j)).then_with(|| a.cmp(b))
}

/// The image files of `dir` (regular files with an [`IMAGE_EXTENSIONS`] extension), in natural
/// name order. Sub-folders and other files are ignored; a name that is not UTF-8 is an error
/// naming it (its place in the order would be a guess).
pub fn image_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut named = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let path = e.path();
        if !is_image_name(&path) || !path.is_file() {
            continue;
        }
        let name = e
            .file_name()
            .into_string()
            .map_err(|n| Error::parse(dir.join(&n), 0, "image file name is not UTF-8"))?;
        named.push((name, path));
    }
    named.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    Ok(named.into_iter().map(|(_, p)| p).collect())
}

/// A folder of images as a sequence: frame k is the k-th image in natural name order, at
/// `(k - 1) / frame_rate` seconds. Every image must have the first one's size. No depth, IMU or
/// intrinsics (2D trackers; `det/det.txt` beside the images is found as in any sequence folder).
#[derive(Debug)]
pub struct ImageFolder {
    dir: PathBuf,
    files: Vec<PathBuf>,
    info: SeqInfo,
    next: u32,
    imu_empty: Arc<[ImuSample]>,
}

impl ImageFolder {
    /// Opens `dir` with `frame_rate` frames per second (finite, > 0); the first image's header
    /// gives the size. An empty folder, a corrupt first image or a bad rate is an error naming it.
    pub fn open(dir: &Path, frame_rate: f64) -> Result<Self> {
        if !(frame_rate.is_finite() && frame_rate > 0.0 && frame_rate <= 10_000.0) {
            return Err(Error::parse(
                dir,
                0,
                format!("frame rate must lie in (0, 10000] frames per second, got {frame_rate}"),
            ));
        }
        let files = image_files(dir)?;
        let Some(first) = files.first() else {
            return Err(Error::parse(
                dir,
                0,
                format!("no images ({}) in the folder", IMAGE_EXTENSIONS.join(", ")),
            ));
        };
        if files.len() > MAX_SEQ_LENGTH as usize {
            return Err(Error::parse(
                dir,
                0,
                format!("{} images: more than {MAX_SEQ_LENGTH} frames", files.len()),
            ));
        }
        let (w, h) = image::image_dimensions(first)
            .map_err(|e| Error::parse(first, 0, format!("cannot read the image's size: {e}")))?;
        if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
            return Err(Error::parse(first, 0, format!("image size {w}x{h}")));
        }
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "images".into());
        let ext = first
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let info = SeqInfo {
            name,
            im_dir: ".".into(),
            frame_rate,
            seq_length: files.len() as u32,
            im_width: w,
            im_height: h,
            im_ext: ext,
        };
        Ok(ImageFolder {
            dir: dir.to_path_buf(),
            files,
            info,
            next: 1,
            imu_empty: Arc::from(Vec::new()),
        })
    }

    /// The image file of a frame (1-based), `None` beyond the last.
    pub fn image_path(&self, frame: u32) -> Option<&Path> {
        self.files
            .get((frame as usize).checked_sub(1)?)
            .map(|p| p.as_path())
    }
}

impl FrameSource for ImageFolder {
    fn info(&self) -> &SeqInfo {
        &self.info
    }

    fn dir(&self) -> &Path {
        &self.dir
    }

    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>> {
        let index = self.next;
        let path = self.files.get(index as usize - 1)?.clone();
        self.next += 1;
        let color = if load_color {
            match rotrack_mot::images::load_color(&path) {
                Ok(img) if (img.width, img.height) != (self.info.im_width, self.info.im_height) => {
                    return Some(Err(Error::parse(
                        &path,
                        0,
                        format!(
                            "frame {index} is {}x{} but the folder's first image is {}x{}",
                            img.width, img.height, self.info.im_width, self.info.im_height
                        ),
                    )))
                }
                Ok(img) => Some(Arc::new(img)),
                Err(e) => return Some(Err(e)),
            }
        } else {
            None
        };
        Some(Ok(Frame::image_only(
            index,
            f64::from(index - 1) / self.info.frame_rate,
            (self.info.im_width, self.info.im_height),
            color,
            self.imu_empty.clone(),
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_sort_by_value() {
        let mut v = vec![
            "frame10.png",
            "frame2.png",
            "frame1.png",
            "frame02.png",
            "a.png",
            "frame1b.png",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "a.png",
                "frame1.png",
                "frame1b.png",
                "frame2.png",
                "frame02.png",
                "frame10.png"
            ]
        );
    }

    #[test]
    fn the_order_is_total_and_consistent() {
        let mut r = rotrack_testkit::Lcg(7);
        let alphabet = b"a0109_.";
        let names: Vec<String> = (0..300)
            .map(|_| {
                let n = 1 + r.below(6);
                (0..n)
                    .map(|_| alphabet[r.below(alphabet.len())] as char)
                    .collect()
            })
            .collect();
        for a in &names {
            assert_eq!(natural_cmp(a, a), Ordering::Equal);
            for b in &names {
                assert_eq!(natural_cmp(a, b), natural_cmp(b, a).reverse(), "{a} {b}");
                if natural_cmp(a, b) == Ordering::Equal {
                    assert_eq!(a, b);
                }
            }
        }
        let mut sorted = names.clone();
        sorted.sort_by(|a, b| natural_cmp(a, b));
        for w in sorted.windows(2) {
            assert_ne!(natural_cmp(&w[0], &w[1]), Ordering::Greater);
        }
    }
}
