//! A run drawn over its sequence: annotated PNG frames and an animated GIF ([`draw_sequence`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use rotrack_core::{ColorImage, Error, Result, TrackMask, TrackOutput};
use rotrack_io::{FrameSource, MotSequence, SeqInfo};

use crate::anim::GifWriter;
use crate::annotate::{scenes, FrameScene, Painter, Style};

/// Which frames are written as PNG files.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum PngFrames {
    /// Every frame.
    #[default]
    All,
    /// None (only the animation).
    None,
    /// These frames (1-based; others are skipped).
    Only(Vec<u32>),
}

/// What [`draw_sequence`] writes and how.
#[derive(Debug, Clone)]
pub struct DrawOptions {
    /// How frames are drawn.
    pub style: Style,
    /// Which frames go to `<out>/<png_prefix><frame:06>.png`.
    pub png: PngFrames,
    /// The PNG file names' prefix.
    pub png_prefix: String,
    /// Where to write the animation of every frame (`None`: no animation).
    pub gif: Option<PathBuf>,
    /// The animation's frames are the drawn frames shrunk by this factor (1: full size).
    pub gif_scale: u32,
    /// The animation's frame rate (`None`: the sequence's).
    pub gif_fps: Option<f64>,
    /// Where to write every drawn frame as an H.264 MP4 at full size and the sequence's frame
    /// rate (`None`: no video).
    pub mp4: Option<PathBuf>,
}

impl Default for DrawOptions {
    fn default() -> Self {
        DrawOptions {
            style: Style::default(),
            png: PngFrames::All,
            png_prefix: String::new(),
            gif: None,
            gif_scale: 2,
            gif_fps: None,
            mp4: None,
        }
    }
}

/// What [`draw_sequence`] wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DrawSummary {
    /// Frames drawn.
    pub frames: usize,
    /// PNG files written.
    pub png: usize,
    /// Frames in the animation.
    pub gif_frames: usize,
    /// Frames in the MP4.
    pub mp4_frames: usize,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Frames in flight at once: painted in parallel, then appended to the animation in order.
const BATCH: usize = 32;

/// Draws `tracks` (and `masks`) over the colour frames of the sequence `seq` (any source
/// [`rotrack_io::open_sequence`] opens: folders are read in parallel, recordings in order) into
/// `out` as `opts` says. A track on a frame the sequence does not have is an error naming it.
pub fn draw_sequence(
    seq: &Path,
    tracks: &[TrackOutput],
    masks: &[TrackMask],
    out: &Path,
    opts: &DrawOptions,
) -> Result<DrawSummary> {
    draw_sequence_with_progress(seq, tracks, masks, out, opts, &mut |_, _| {})
}

/// [`draw_sequence`], calling `progress(done, total)` after each batch of frames (for a progress
/// bar; `total` is the number of frames to draw).
pub fn draw_sequence_with_progress(
    seq: &Path,
    tracks: &[TrackOutput],
    masks: &[TrackMask],
    out: &Path,
    opts: &DrawOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<DrawSummary> {
    let start = Instant::now();
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    // Folders with a seqinfo.ini and images: each frame's file is read on its own thread.
    let folder = SeqInfo::read(seq)
        .ok()
        .filter(|i| seq.join(&i.im_dir).is_dir())
        .map(|_| MotSequence::open(seq))
        .transpose()?;
    let mut source: Option<Box<dyn FrameSource>> = match folder {
        Some(_) => None,
        None => Some(rotrack_io::open_sequence(seq)?),
    };
    let info = match (&folder, &source) {
        (Some(f), _) => f.info().clone(),
        (None, Some(s)) => s.info().clone(),
        (None, None) => unreachable!("one of the two is opened"),
    };
    let frames = info.seq_length;
    if let Some(t) = tracks.iter().find(|t| t.frame == 0 || t.frame > frames) {
        return Err(Error::frame(
            t.frame,
            format!(
                "track {} is on frame {} but {} has frames 1..={frames}",
                t.id,
                t.frame,
                seq.display()
            ),
        ));
    }
    let all = scenes(frames, tracks, masks, opts.style.trail);
    let wanted = |f: u32| match &opts.png {
        PngFrames::All => true,
        PngFrames::None => false,
        PngFrames::Only(list) => list.contains(&f),
    };
    let painter = Painter::new(opts.style.clone());
    let mut gif: Option<GifWriter> = None;
    let mut mp4: Option<rotrack_io::Mp4Writer> = None;
    let mut summary = DrawSummary::default();
    let needed: Vec<&FrameScene> = all
        .iter()
        .filter(|s| opts.gif.is_some() || opts.mp4.is_some() || wanted(s.frame))
        .collect();
    for batch in needed.chunks(BATCH) {
        // Load the batch's images: in parallel from files, in order from a recording.
        let images: Vec<Result<ColorImage>> = match (&folder, source.as_mut()) {
            (Some(f), _) => batch
                .par_iter()
                .map(|s| rotrack_io::images::load_color(&f.image_path(s.frame)))
                .collect(),
            (None, Some(src)) => batch
                .iter()
                .map(|s| next_color(src.as_mut(), s.frame, seq))
                .collect(),
            (None, None) => unreachable!("one of the two is opened"),
        };
        let painted: Vec<Result<ColorImage>> = batch
            .par_iter()
            .zip(images)
            .map(|(scene, img)| {
                let mut img = img?;
                painter.paint(&mut img, scene);
                if wanted(scene.frame) {
                    let path = out.join(format!("{}{:06}.png", opts.png_prefix, scene.frame));
                    save_png(&path, &img)?;
                }
                Ok(img)
            })
            .collect();
        for (scene, img) in batch.iter().zip(painted) {
            let img = img?;
            summary.frames += 1;
            summary.png += usize::from(wanted(scene.frame));
            if let Some(path) = &opts.gif {
                if gif.is_none() {
                    let fps = opts.gif_fps.unwrap_or(info.frame_rate);
                    gif = Some(GifWriter::create(
                        path,
                        img.width,
                        img.height,
                        opts.gif_scale,
                        fps,
                    )?);
                }
                if let Some(g) = gif.as_mut() {
                    g.push(&img)?;
                }
            }
            if let Some(path) = &opts.mp4 {
                if mp4.is_none() {
                    mp4 = Some(rotrack_io::Mp4Writer::create(
                        path,
                        img.width,
                        img.height,
                        info.frame_rate,
                    )?);
                }
                if let Some(v) = mp4.as_mut() {
                    v.write(&img)?;
                }
            }
        }
        progress(summary.frames, needed.len());
    }
    if let Some(g) = gif {
        summary.gif_frames = g.finish()?;
    }
    if let Some(v) = mp4 {
        summary.mp4_frames = v.finish()? as usize;
    }
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// The colour image of frame `want` from a source read in order (frames before it are skipped).
fn next_color(src: &mut dyn FrameSource, want: u32, seq: &Path) -> Result<ColorImage> {
    loop {
        let Some(frame) = src.next_frame(true) else {
            return Err(Error::frame(
                want,
                format!("{} ended before this frame", seq.display()),
            ));
        };
        let frame = frame?;
        if frame.index < want {
            continue;
        }
        return match frame.color {
            Some(c) if frame.index == want => Ok(std::sync::Arc::unwrap_or_clone(c)),
            _ => Err(Error::frame(
                want,
                format!("{} has no colour image for this frame", seq.display()),
            )),
        };
    }
}

/// Writes `img` as a PNG with fast compression (a drawn frame is written once and looked at).
pub fn save_png(path: &Path, img: &ColorImage) -> Result<()> {
    let bytes = encode_png(img, false)
        .map_err(|e| Error::parse(path, 0, format!("cannot encode PNG: {e}")))?;
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// `img` as RGB PNG bytes: with the best compression when `best` (a figure written once and kept,
/// perhaps in a repository), else fast (frames written once and looked at).
pub fn encode_png(img: &ColorImage, best: bool) -> std::result::Result<Vec<u8>, image::ImageError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder as _;
    let (compression, filter) = if best {
        (CompressionType::Best, FilterType::Adaptive)
    } else {
        (CompressionType::Fast, FilterType::Sub)
    };
    let mut bytes = Vec::with_capacity(img.data.len() / 2);
    PngEncoder::new_with_quality(&mut bytes, compression, filter).write_image(
        &img.data,
        img.width,
        img.height,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(bytes)
}

/// The tracks of a results file (MOTChallenge format), with the points of a points file
/// (`<out>.points.csv`) attached to their rows; errors name the file and line (a negative id, a
/// second row of a track on one frame, a point without a result row).
pub fn read_run(results: &Path, points: Option<&Path>) -> Result<Vec<TrackOutput>> {
    let rows = rotrack_io::mot::read_rows(results)?;
    let mut tracks = Vec::with_capacity(rows.len());
    let mut at: HashMap<(u32, u64), usize> = HashMap::new();
    for r in rows {
        if r.id < 0 {
            return Err(Error::parse(
                results,
                r.line,
                format!("track id {} is negative", r.id),
            ));
        }
        if at.insert((r.frame, r.id as u64), tracks.len()).is_some() {
            return Err(Error::parse(
                results,
                r.line,
                format!("a second row for track {} on frame {}", r.id, r.frame),
            ));
        }
        tracks.push(TrackOutput {
            frame: r.frame,
            id: r.id as u64,
            bbox: r.bbox,
            score: r.conf,
            class_id: 0,
            det_index: None,
            point: None,
        });
    }
    if let Some(p) = points {
        for row in rotrack_locate::read_points_csv(p)? {
            let Some(&i) = at.get(&(row.frame, row.id)) else {
                return Err(Error::parse(
                    p,
                    row.line,
                    format!(
                        "track {} on frame {} is not in {}",
                        row.id,
                        row.frame,
                        results.display()
                    ),
                ));
            };
            tracks[i].point = Some(row.point);
        }
    }
    Ok(tracks)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_are_read_through_the_strict_row_parser() {
        let dir = std::env::temp_dir().join(format!("rotrack-viz-read-run-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = "1,1,10,20,30,40,0.9,-1,-1,-1\n";
        for (bad, word) in [
            ("1,2,10,20,30,40", "found 6"),
            ("1,2,10,20,30,-5,0.9,-1,-1,-1", "negative"),
            ("1,2,10,20,30,-1e300,0.9,-1,-1,-1", "negative"),
            ("1,2,10,20,30,1e300,0.9,-1,-1,-1", "beyond"),
            ("1,2,10,20,30,0,0.9,-1,-1,-1", "zero"),
            ("1,2,10,20,30,40,inf,-1,-1,-1", "not finite"),
            ("1,2,10,20,30,40,0.9,-1,-1,AAAA", "field 10"),
        ] {
            let p = dir.join("run.txt");
            std::fs::write(&p, format!("{good}{bad}\n")).unwrap();
            let e = read_run(&p, None).unwrap_err().to_string();
            assert!(e.contains("run.txt:2") && e.contains(word), "`{bad}`: {e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
