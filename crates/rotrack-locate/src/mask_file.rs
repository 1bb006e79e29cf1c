//! The masks file written beside the MOT results when a run segmented (`<out>.masks.csv`), read by
//! `rotrack draw` to outline the masks.
//!
//! CSV with the header `frame,id,x,y,width,height,runs,background`: per mask, the frame it was
//! computed on, the track, the crop rectangle around its pixels (left, top, width, height in
//! pixels), the crop's pixels row by row as run lengths separated by spaces, alternating outside
//! and inside and starting with outside (a leading 0 when the first pixel is inside; the runs add
//! up to `width * height`), and the background points of the prompt as `x:y` frame pixels
//! separated by spaces (empty when it had none). A file with the older header
//! `frame,id,x,y,width,height,runs` (no background column) is read too, its masks without points.

use std::io::Write;
use std::path::Path;

use rotrack_core::{Error, Result, TrackMask};

/// The header line of the masks file.
pub const MASKS_HEADER: &str = "frame,id,x,y,width,height,runs,background";

/// The header of masks files written before the prompt's background points were kept (read too).
pub const MASKS_HEADER_V1: &str = "frame,id,x,y,width,height,runs";

/// The most background points a row may give.
pub const MAX_BACKGROUND_POINTS: usize = 1024;

/// The largest crop side a masks file may give.
pub const MAX_MASK_SIDE: u32 = 1 << 14;

/// The largest crop area (pixels) a masks file may give: a 4K frame is half of it.
pub const MAX_MASK_AREA: u64 = 1 << 24;

/// The run lengths of a mask's crop (alternating outside / inside, starting outside).
pub fn runs_of(mask: &TrackMask) -> Vec<u32> {
    let mut runs = Vec::new();
    let (mut inside, mut n) = (false, 0u32);
    for &v in &mask.data {
        if (v != 0) != inside {
            runs.push(n);
            inside = !inside;
            n = 0;
        }
        n += 1;
    }
    runs.push(n);
    runs
}

/// Writes `masks` to `path` atomically ([`rotrack_mot::write_atomic`]).
pub fn write_masks_csv(path: &Path, masks: &[TrackMask]) -> Result<()> {
    rotrack_mot::write_atomic(path, |w| {
        writeln!(w, "{MASKS_HEADER}")?;
        for m in masks {
            let runs: Vec<String> = runs_of(m).iter().map(u32::to_string).collect();
            let background: Vec<String> = m
                .background
                .iter()
                .map(|(x, y)| format!("{x}:{y}"))
                .collect();
            writeln!(
                w,
                "{},{},{},{},{},{},{},{}",
                m.frame,
                m.id,
                m.x,
                m.y,
                m.width,
                m.height,
                runs.join(" "),
                background.join(" ")
            )?;
        }
        Ok(())
    })
}

/// Reads a masks file (a regular file of at most
/// [`MAX_TABLE_BYTES`](rotrack_core::fs::MAX_TABLE_BYTES)); errors name the file and line.
pub fn read_masks_csv(path: &Path) -> Result<Vec<TrackMask>> {
    let text = rotrack_core::fs::read_text_limited(path, rotrack_core::fs::MAX_TABLE_BYTES)?;
    parse_masks_csv(&text, path)
}

/// The background points of a row's last column (`x:y` tokens separated by spaces).
fn parse_background(col: &str, path: &Path, line: usize) -> Result<Vec<(u32, u32)>> {
    let mut out = Vec::new();
    for tok in col.split_ascii_whitespace() {
        if out.len() == MAX_BACKGROUND_POINTS {
            return Err(Error::parse(
                path,
                line,
                format!("more than {MAX_BACKGROUND_POINTS} background points"),
            ));
        }
        let point = tok.split_once(':').and_then(|(x, y)| {
            let x = x.parse::<u32>().ok().filter(|v| *v <= MAX_MASK_SIDE)?;
            let y = y.parse::<u32>().ok().filter(|v| *v <= MAX_MASK_SIDE)?;
            Some((x, y))
        });
        match point {
            Some(p) => out.push(p),
            None => {
                return Err(Error::parse(
                    path,
                    line,
                    format!(
                        "bad background point `{tok}` (expected `x:y`, whole pixels up to {MAX_MASK_SIDE})"
                    ),
                ))
            }
        }
    }
    Ok(out)
}

/// Parses the text of a masks file (either header, [`MASKS_HEADER`] or [`MASKS_HEADER_V1`]);
/// `path` names it in errors (with the line).
pub fn parse_masks_csv(text: &str, path: &Path) -> Result<Vec<TrackMask>> {
    let mut out = Vec::new();
    crate::points::for_each_record(
        text,
        path,
        &[MASKS_HEADER, MASKS_HEADER_V1],
        |line, cols| {
            let num = |k: usize, name: &str, max: u64| -> Result<u64> {
                cols[k]
                    .parse::<u64>()
                    .ok()
                    .filter(|v| *v <= max)
                    .ok_or_else(|| {
                        Error::parse(
                            path,
                            line,
                            format!(
                                "{name} must be a whole number up to {max}, found `{}`",
                                cols[k]
                            ),
                        )
                    })
            };
            let frame = num(0, "frame", rotrack_source::MAX_SEQ_LENGTH as u64)? as u32;
            if frame == 0 {
                return Err(Error::parse(path, line, "frame must be at least 1"));
            }
            let id = num(1, "id", u64::MAX)?;
            let x = num(2, "x", MAX_MASK_SIDE as u64)? as u32;
            let y = num(3, "y", MAX_MASK_SIDE as u64)? as u32;
            let width = num(4, "width", MAX_MASK_SIDE as u64)? as u32;
            let height = num(5, "height", MAX_MASK_SIDE as u64)? as u32;
            if width == 0 || height == 0 {
                return Err(Error::parse(
                    path,
                    line,
                    "an empty crop (width or height 0)",
                ));
            }
            let area = width as u64 * height as u64;
            if area > MAX_MASK_AREA {
                return Err(Error::parse(
                    path,
                    line,
                    format!("a {width}x{height} crop is larger than {MAX_MASK_AREA} pixels"),
                ));
            }
            let mut data = Vec::new();
            let mut inside = false;
            for tok in cols[6].split_ascii_whitespace() {
                let n: u64 = tok
                    .parse()
                    .map_err(|_| Error::parse(path, line, format!("bad run length `{tok}`")))?;
                if data.len() as u64 + n > area {
                    return Err(Error::parse(
                        path,
                        line,
                        format!("the runs cover more than the crop's {width}x{height} pixels"),
                    ));
                }
                data.resize(data.len() + n as usize, u8::from(inside));
                inside = !inside;
            }
            if data.len() as u64 != area {
                return Err(Error::parse(
                    path,
                    line,
                    format!(
                        "the runs cover {} pixels, the crop has {width}x{height} = {area}",
                        data.len()
                    ),
                ));
            }
            let background = match cols.get(7) {
                Some(col) => parse_background(col, path, line)?,
                None => Vec::new(),
            };
            out.push(TrackMask {
                frame,
                id,
                x,
                y,
                width,
                height,
                data,
                background,
            });
            Ok(())
        },
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask() -> TrackMask {
        TrackMask {
            frame: 4,
            id: 2,
            x: 10,
            y: 3,
            width: 3,
            height: 2,
            data: vec![1, 1, 0, 0, 0, 1],
            background: Vec::new(),
        }
    }

    #[test]
    fn round_trips_and_starts_with_an_outside_run() {
        let m = mask();
        assert_eq!(runs_of(&m), [0, 2, 3, 1]);
        let dir = std::env::temp_dir().join(format!("rotrack-masks-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.csv");
        let with = m.clone().with_background(&[(11.0, 4.0), (600.2, 17.7)]);
        write_masks_csv(&path, &[m.clone(), with.clone()]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "frame,id,x,y,width,height,runs,background\n4,2,10,3,3,2,0 2 3 1,\n4,2,10,3,3,2,0 2 3 1,11:4 600:18\n"
        );
        assert_eq!(read_masks_csv(&path).unwrap(), [m.clone(), with]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn files_without_the_background_column_are_read() {
        let text = "frame,id,x,y,width,height,runs\n4,2,10,3,3,2,0 2 3 1\n";
        assert_eq!(
            parse_masks_csv(text, Path::new("old.csv")).unwrap(),
            [mask()]
        );
        // ... but a row of the old layout under the new header is an error, and vice versa.
        let e = parse_masks_csv(
            &format!("{MASKS_HEADER}\n4,2,10,3,3,2,0 2 3 1\n"),
            Path::new("m.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("m.csv:2:") && e.contains("8 comma"), "{e}");
        let e = parse_masks_csv(
            &format!("{MASKS_HEADER_V1}\n4,2,10,3,3,2,0 2 3 1,1:1\n"),
            Path::new("m.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("m.csv:2:") && e.contains("7 comma"), "{e}");
    }

    #[test]
    fn bad_rows_name_the_line() {
        let p = Path::new("m.csv");
        for (row, want) in [
            ("4,2,10,3,3,2,0 2 3,", "cover 5 pixels"),
            ("4,2,10,3,3,2,0 2 3 9,", "more than"),
            ("0,2,10,3,3,2,6,", "at least 1"),
            ("4,2,10,3,0,2,,", "empty crop"),
            ("4,2,10,3,99999,2,6,", "width"),
            ("4,2,10,3,3,2,0 x,", "run length"),
            ("4,2,10,3,3,2,6", "8 comma"),
            ("4,2,10,3,3,2,6,5", "background point `5`"),
            ("4,2,10,3,3,2,6,5:-1", "background point"),
            ("4,2,10,3,3,2,6,1:99999", "background point"),
        ] {
            let text = format!("{MASKS_HEADER}\n{row}\n");
            let msg = parse_masks_csv(&text, p).unwrap_err().to_string();
            assert!(
                msg.starts_with("m.csv:2:") && msg.contains(want),
                "{row}: {msg}"
            );
        }
        let msg = parse_masks_csv("frame,id\n", p).unwrap_err().to_string();
        assert!(msg.contains("m.csv:1:"), "{msg}");
    }

    #[test]
    fn a_device_is_refused_before_reading() {
        let e = read_masks_csv(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("not a regular file"),
            "{e}"
        );
    }
}
