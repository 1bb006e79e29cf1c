//! MOTChallenge text rows: `det/det.txt`, `gt/gt.txt` and the results format that TrackEval reads.

use std::io::Write;
use std::path::{Path, PathBuf};

use rotrack_core::{BBox, Detection, Error, Result, TrackOutput};
use rotrack_source::{strip_bom, MAX_SEQ_LENGTH};

/// The largest absolute box coordinate or size in a `det.txt`, pixels: far beyond any image, so a
/// larger value is a corrupt row.
pub const MAX_BOX_COORDINATE: f64 = 1e6;

fn field<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    cols: &[&str],
    i: usize,
    what: &str,
) -> Result<T> {
    let raw = cols.get(i).ok_or_else(|| {
        Error::parse(
            path,
            line,
            format!("expected at least {} fields, found {}", i + 1, cols.len()),
        )
    })?;
    raw.trim().parse::<T>().map_err(|_| {
        Error::parse(
            path,
            line,
            format!("field {} ({what}) is not a number: `{}`", i + 1, raw.trim()),
        )
    })
}

/// Reads a MOTChallenge `det.txt` (`frame,-1,left,top,width,height,score,...`) into one detection list
/// per frame (index 0 is frame 1). Frames beyond the last row get empty lists up to `seq_length`.
///
/// Errors name the file and line: too few fields, non-numeric fields, a frame below 1 or above
/// `seq_length` (or [`MAX_SEQ_LENGTH`]), non-finite values, negative sizes, a coordinate or size
/// beyond [`MAX_BOX_COORDINATE`] pixels. A `seq_length` above [`MAX_SEQ_LENGTH`] is an error
/// (line 0). Scores are not bounded: real MOTChallenge detections (MOT15 ACF, MOT16/17 DPM) have
/// scores outside [0, 1].
pub fn read_detections(path: &Path, seq_length: Option<u32>) -> Result<Vec<Vec<Detection>>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_detections(&text, path, seq_length)
}

/// Parses the text of a `det.txt`; see [`read_detections`].
pub fn parse_detections(
    text: &str,
    path: &Path,
    seq_length: Option<u32>,
) -> Result<Vec<Vec<Detection>>> {
    if let Some(n) = seq_length.filter(|&n| n > MAX_SEQ_LENGTH) {
        return Err(Error::parse(
            path,
            0,
            format!("seqLength {n} is out of range: must be at most {MAX_SEQ_LENGTH}"),
        ));
    }
    let rows = parse_rows(text, path, RowFormat::Detections { seq_length })?;
    // At most MAX_SEQ_LENGTH lists: the length is bounded above, and so is every row's frame.
    let mut frames: Vec<Vec<Detection>> = vec![Vec::new(); seq_length.unwrap_or(0) as usize];
    for row in rows {
        let frame = row.frame as usize;
        if frames.len() < frame {
            frames.resize(frame, Vec::new());
        }
        frames[frame - 1].push(Detection::new(row.bbox, row.conf));
    }
    Ok(frames)
}

/// Formats one result row as `frame,id,left,top,width,height,score,-1,-1,-1` with 4 decimals.
pub fn format_result(t: &TrackOutput) -> String {
    let [l, tp, w, h] = t.bbox.tlwh();
    format!(
        "{},{},{:.4},{:.4},{:.4},{:.4},{:.4},-1,-1,-1",
        t.frame, t.id, l, tp, w, h, t.score
    )
}

/// Writes results in the MOTChallenge format, creating parent folders. The file is written
/// atomically ([`crate::atomic::write_atomic`]): on error nothing is left under `path`.
pub fn write_results(path: &Path, tracks: &[TrackOutput]) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    crate::atomic::write_atomic(path, |w| {
        for t in tracks {
            writeln!(w, "{}", format_result(t))?;
        }
        Ok(())
    })
}

/// One row of a MOTChallenge results or ground-truth file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotRow {
    /// 1-based frame.
    pub frame: u32,
    /// Object id.
    pub id: i64,
    /// The box.
    pub bbox: BBox,
    /// Column 7: score (results) or the consider flag (gt).
    pub conf: f64,
    /// Column 8 when present: the class (gt).
    pub class: Option<i64>,
    /// Column 9 when present: visibility (gt).
    pub visibility: Option<f64>,
    /// The 1-based line in the file.
    pub line: usize,
}

/// Reads a results or ground-truth file (`frame,id,left,top,width,height,conf[,class,visibility,...]`).
pub fn read_rows(path: &Path) -> Result<Vec<MotRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_rows(&text, path, RowFormat::Tracks)
}

/// The row layout a reader expects.
#[derive(Debug, Clone, Copy)]
pub(crate) enum RowFormat {
    /// `det.txt`: `frame,-1,left,top,width,height,score,...`. The id column is not read (rows get id
    /// -1), a frame beyond `seq_length` is an error, and sizes must not be negative.
    Detections { seq_length: Option<u32> },
    /// Results and ground truth: `frame,id,left,top,width,height[,conf[,class[,visibility]]],...`;
    /// a missing conf is 1.
    Tracks,
}

/// Parses every non-empty line of `text` (after a UTF-8 byte order mark, if any) as a row of
/// `format`; errors name `path` and the line.
fn parse_rows(text: &str, path: &Path, format: RowFormat) -> Result<Vec<MotRow>> {
    let mut rows = Vec::new();
    for (i, raw) in strip_bom(text).lines().enumerate() {
        let raw = raw.trim();
        if !raw.is_empty() {
            rows.push(parse_row(path, i + 1, raw, format)?);
        }
    }
    Ok(rows)
}

/// Parses one row: `raw` is the trimmed, non-empty text of the 1-based line `line` of `path`.
pub(crate) fn parse_row(path: &Path, line: usize, raw: &str, format: RowFormat) -> Result<MotRow> {
    let min_fields = match format {
        RowFormat::Detections { .. } => 7,
        RowFormat::Tracks => 6,
    };
    let cols: Vec<&str> = raw.split(',').collect();
    if cols.len() < min_fields {
        return Err(Error::parse(
            path,
            line,
            format!(
                "expected at least {min_fields} comma-separated fields, found {}",
                cols.len()
            ),
        ));
    }
    let frame_f: f64 = field(path, line, &cols, 0, "frame")?;
    if frame_f.fract() != 0.0 || !(1.0..=MAX_SEQ_LENGTH as f64).contains(&frame_f) {
        return Err(Error::parse(
            path,
            line,
            format!(
                "frame must be a whole number in [1, {MAX_SEQ_LENGTH}], found `{}`",
                cols[0].trim()
            ),
        ));
    }
    let frame = frame_f as u32;
    let id = match format {
        RowFormat::Detections { seq_length } => {
            if let Some(n) = seq_length.filter(|&n| frame > n) {
                return Err(Error::parse(
                    path,
                    line,
                    format!("frame {frame} is beyond seqLength {n}"),
                ));
            }
            -1
        }
        RowFormat::Tracks => field::<f64>(path, line, &cols, 1, "id")? as i64,
    };
    let left: f64 = field(path, line, &cols, 2, "left")?;
    let top: f64 = field(path, line, &cols, 3, "top")?;
    let width: f64 = field(path, line, &cols, 4, "width")?;
    let height: f64 = field(path, line, &cols, 5, "height")?;
    let (conf, class, visibility) = match format {
        RowFormat::Detections { .. } => {
            let score: f64 = field(path, line, &cols, 6, "score")?;
            if ![left, top, width, height, score]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(Error::parse(path, line, "non-finite value"));
            }
            if width < 0.0 || height < 0.0 {
                return Err(Error::parse(
                    path,
                    line,
                    format!("negative box size {width}x{height}"),
                ));
            }
            if [left, top, width, height]
                .iter()
                .any(|v| v.abs() > MAX_BOX_COORDINATE)
            {
                return Err(Error::parse(
                    path,
                    line,
                    format!(
                        "box {left},{top},{width},{height} has a coordinate or size beyond \
                         ±{MAX_BOX_COORDINATE} pixels"
                    ),
                ));
            }
            (score, None, None)
        }
        RowFormat::Tracks => {
            if ![left, top, width, height].iter().all(|v| v.is_finite()) {
                return Err(Error::parse(path, line, "non-finite box"));
            }
            let conf = if cols.len() > 6 {
                field(path, line, &cols, 6, "conf")?
            } else {
                1.0
            };
            let class = if cols.len() > 7 {
                Some(field::<f64>(path, line, &cols, 7, "class")? as i64)
            } else {
                None
            };
            let visibility = if cols.len() > 8 {
                Some(field(path, line, &cols, 8, "visibility")?)
            } else {
                None
            };
            (conf, class, visibility)
        }
    };
    Ok(MotRow {
        frame,
        id,
        bbox: BBox::from_tlwh(left, top, width, height),
        conf,
        class,
        visibility,
        line,
    })
}

/// `<dir>/det/det.txt`.
pub fn det_path(dir: &Path) -> PathBuf {
    dir.join("det").join("det.txt")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_source::SeqInfo;
    use rotrack_testkit::Lcg;

    #[test]
    fn parses_det_rows_and_names_bad_lines() {
        let p = Path::new("det.txt");
        let ok = parse_detections(
            "1,-1,10,20,30,40,0.9,-1,-1,-1\n3,-1,1,2,3,4,0.5\n",
            p,
            Some(4),
        )
        .unwrap();
        assert_eq!(ok.len(), 4);
        assert_eq!(ok[0].len(), 1);
        assert_eq!(ok[0][0].bbox, BBox::new(10.0, 20.0, 40.0, 60.0));
        assert!(ok[1].is_empty() && ok[2].len() == 1);

        let e = parse_detections("1,-1,10,20,30,40,0.9\n1,-1,x,20,30,40,0.9\n", p, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("det.txt:2") && e.contains("left"), "{e}");
        let e = parse_detections("1,-1,10,20\n", p, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("det.txt:1") && e.contains("7"), "{e}");
        let e = parse_detections("9,-1,10,20,30,40,0.9\n", p, Some(4))
            .unwrap_err()
            .to_string();
        assert!(e.contains("beyond seqLength"), "{e}");
        let e = parse_detections("1,-1,10,20,-30,40,0.9\n", p, Some(4))
            .unwrap_err()
            .to_string();
        assert!(e.contains("negative"), "{e}");
    }

    #[test]
    fn parses_track_rows_and_names_bad_lines() {
        let p = Path::new("gt.txt");
        let rows = parse_rows(
            "1,2,10,20,30,40\n\n2,3,1,2,3,4,0.5,1,0.25\n",
            p,
            RowFormat::Tracks,
        )
        .unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].frame, rows[0].id, rows[0].conf), (1, 2, 1.0));
        assert_eq!(rows[0].bbox, BBox::new(10.0, 20.0, 40.0, 60.0));
        assert_eq!((rows[1].class, rows[1].visibility), (Some(1), Some(0.25)));
        assert_eq!(rows[1].line, 3);

        let e = parse_rows("1,2,10,20,30,40\n1,x,10,20,30,40\n", p, RowFormat::Tracks)
            .unwrap_err()
            .to_string();
        assert!(e.contains("gt.txt:2") && e.contains("id"), "{e}");
        let e = parse_rows("1,2,10\n", p, RowFormat::Tracks)
            .unwrap_err()
            .to_string();
        assert!(e.contains("gt.txt:1") && e.contains("6"), "{e}");
        let e = parse_rows("0,2,10,20,30,40\n", p, RowFormat::Tracks)
            .unwrap_err()
            .to_string();
        assert!(e.contains("whole number"), "{e}");
    }

    const SEQINFO: &str = "[Sequence]\nname=x\nimDir=img1\nframeRate=25\nseqLength=3\n\
                           imWidth=640\nimHeight=480\nimExt=.jpg\n";

    #[test]
    fn a_byte_order_mark_is_skipped() {
        let s = SeqInfo::parse(&format!("\u{feff}{SEQINFO}"), Path::new("seqinfo.ini")).unwrap();
        assert_eq!(s.seq_length, 3);
        // Without the section header the first key follows the mark directly.
        let bare = SEQINFO.replace("[Sequence]\n", "");
        let s = SeqInfo::parse(&format!("\u{feff}{bare}"), Path::new("seqinfo.ini")).unwrap();
        assert_eq!(s.name, "x");
        let d = parse_detections(
            "\u{feff}1,-1,10,20,30,40,0.9,-1,-1,-1\n",
            Path::new("det.txt"),
            Some(2),
        )
        .unwrap();
        assert_eq!(d[0].len(), 1);
        let rows = parse_rows(
            "\u{feff}1,2,10,20,30,40\n",
            Path::new("gt.txt"),
            RowFormat::Tracks,
        )
        .unwrap();
        assert_eq!(rows[0].frame, 1);
    }

    #[test]
    fn det_rows_with_absurd_values_are_refused_naming_file_and_line() {
        let p = Path::new("det/det.txt");
        let good = "1,-1,10,20,30,40,0.9,-1,-1,-1\n";
        for bad in [
            "1,-1,nan,20,30,40,0.9",
            "1,-1,10,inf,30,40,0.9",
            "1,-1,10,20,30,40,nan",
            "1,-1,10,20,30,40,-inf",
            "1,-1,1e7,20,30,40,0.9",
            "1,-1,10,-2000000,30,40,0.9",
            "1,-1,10,20,1e300,40,0.9",
            "1,-1,10,20,30,1000001,0.9",
            "1000000000,-1,10,20,30,40,0.9",
            "1e300,-1,10,20,30,40,0.9",
        ] {
            let e = parse_detections(&format!("{good}{bad}\n"), p, None)
                .unwrap_err()
                .to_string();
            assert!(e.contains("det/det.txt:2"), "`{bad}`: {e}");
        }
        // Scores are not bounded: MOT15 and MOT16/17 (DPM) detections have scores beyond [0, 1].
        let d = parse_detections(
            "1,-1,1359.1,413.27,120.26,362.77,2.3092,-1,-1,-1\n1,-1,10,20,30,40,-100\n\
             1,-1,10,20,30,40,1e300\n1,-1,-1e6,-5,1e6,40,5\n",
            p,
            None,
        )
        .unwrap();
        assert_eq!(d[0].len(), 4);
        // A sequence length beyond the bound is refused before anything is allocated.
        let e = parse_detections(good, p, Some(1_000_000_000))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("det/det.txt") && e.contains("seqLength 1000000000"),
            "{e}"
        );
    }

    /// `text` with one value replaced: the text after the `k`-th separator up to the next one.
    fn replace_value(text: &str, seps: &[char], k: usize, value: &str) -> String {
        let starts: Vec<usize> = text
            .char_indices()
            .filter(|(_, c)| seps.contains(c))
            .map(|(i, c)| i + c.len_utf8())
            .collect();
        let Some(&start) = starts.get(k % starts.len().max(1)) else {
            return text.to_string();
        };
        let end = text[start..]
            .find(|c: char| seps.contains(&c) || c == '\n')
            .map_or(text.len(), |e| start + e);
        format!("{}{value}{}", &text[..start], &text[end..])
    }

    #[test]
    fn mutated_seqinfo_and_det_files_never_panic() {
        // Values replaced by edge and random values, lines duplicated, a mark prepended; every
        // outcome is a value or an error naming the file, and nothing is pre-allocated beyond
        // the bound (the det.txt reader gets the parsed seqLength).
        const VALUES: &[&str] = &[
            "0",
            "1",
            "-1",
            "2",
            "25",
            "1e6",
            "1000001",
            "10000001",
            "1000000000",
            "4294967295",
            "4294967296",
            "18446744073709551616",
            "nan",
            "inf",
            "-inf",
            "1e300",
            "-1e300",
            "0.5",
            "1.5",
            "5",
            "-100",
            "",
            " ",
            "x",
            "=",
            ",",
        ];
        let det = "1,-1,10.5,20,30,60,0.9,-1,-1,-1\n1,-1,100,20,30,60,0.4,-1,-1,-1\n\
                   2,-1,11,21,30,60,0.85,-1,-1,-1\n3,-1,12,22,31,61,0.8,-1,-1,-1\n";
        let mut rng = Lcg(11);
        let (mut ok, mut refused) = (0usize, 0usize);
        for _ in 0..3000 {
            let mut ini = SEQINFO.to_string();
            let mut txt = det.to_string();
            for _ in 0..1 + rng.below(2) {
                let v = VALUES[rng.below(VALUES.len())];
                ini = replace_value(&ini, &['='], rng.below(8), v);
                txt = replace_value(&txt, &[','], rng.below(40), v);
            }
            if rng.below(8) == 0 {
                let lines: Vec<&str> = ini.lines().collect();
                let dup = lines[rng.below(lines.len())];
                ini = format!("{ini}{dup}\n");
            }
            if rng.below(8) == 0 {
                ini = format!("\u{feff}{ini}");
                txt = format!("\u{feff}{txt}");
            }
            let outcome = std::panic::catch_unwind(|| {
                let info = SeqInfo::parse(&ini, Path::new("seqinfo.ini"))?;
                assert!(info.seq_length <= MAX_SEQ_LENGTH);
                let frames = parse_detections(&txt, Path::new("det.txt"), Some(info.seq_length))?;
                assert!(frames.len() <= MAX_SEQ_LENGTH as usize);
                assert!(frames.iter().flatten().all(|d| d.bbox.is_valid()));
                Ok::<_, Error>(())
            });
            match outcome {
                Ok(Ok(())) => ok += 1,
                Ok(Err(e)) => {
                    let e = e.to_string();
                    assert!(e.contains("seqinfo.ini") || e.contains("det.txt"), "{e}");
                    refused += 1;
                }
                Err(_) => panic!("seqinfo.ini\n{ini}\ndet.txt\n{txt}\npanicked"),
            }
        }
        eprintln!("seqinfo.ini + det.txt: {ok} mutations parsed, {refused} refused");
        assert!(ok > 300 && refused > 300, "{ok} parsed, {refused} refused");
    }

    #[test]
    fn write_results_is_atomic_and_leaves_no_temporary_on_error() {
        let dir = std::env::temp_dir().join(format!("rotrack-mot-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let track = TrackOutput {
            frame: 1,
            id: 2,
            bbox: BBox::new(0.0, 0.0, 10.0, 20.0),
            score: 0.5,
            class_id: 0,
            det_index: None,
            point: None,
        };
        let ok = dir.join("sub").join("seq.txt");
        write_results(&ok, &[track]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&ok).unwrap(),
            "1,2,0.0000,0.0000,10.0000,20.0000,0.5000,-1,-1,-1\n"
        );
        // The final name is taken by a non-empty folder: the rename fails after the data was written.
        let bad = dir.join("sub").join("busy.txt");
        std::fs::create_dir_all(bad.join("x")).unwrap();
        let err = write_results(&bad, &[track]).unwrap_err().to_string();
        assert!(err.contains("busy.txt"), "{err}");
        assert!(bad.is_dir());
        let mut names: Vec<String> = std::fs::read_dir(dir.join("sub"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["busy.txt", "seq.txt"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
