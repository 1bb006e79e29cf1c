//! MOTChallenge text rows: `det/det.txt`, `gt/gt.txt` and the results format that TrackEval reads.

use std::io::Write;
use std::path::{Path, PathBuf};

use rotrack_core::fs::{read_text_limited, MAX_TABLE_BYTES};
use rotrack_core::{BBox, Detection, Error, Result, TrackOutput};
use rotrack_source::{strip_bom, MAX_SEQ_LENGTH};

/// The largest absolute box coordinate or size in a `det.txt`, pixels: far beyond any image, so a
/// larger value is a corrupt row.
pub const MAX_BOX_COORDINATE: f64 = 1e6;

/// Reads a MOTChallenge `det.txt` (`frame,-1,left,top,width,height,score,...`) into one detection list
/// per frame (index 0 is frame 1). Frames beyond the last row get empty lists up to `seq_length`.
///
/// Every row is parsed strictly ([`parse_row`], [`RowFormat::Detections`]); errors name the file
/// and line, and a frame beyond `seq_length` is one of them. A `seq_length` above
/// [`MAX_SEQ_LENGTH`] is an error (line 0). Scores are not bounded: real MOTChallenge detections
/// (MOT15 ACF, MOT16/17 DPM) have scores outside [0, 1]. The file must be a regular file of at
/// most [`MAX_TABLE_BYTES`].
pub fn read_detections(path: &Path, seq_length: Option<u32>) -> Result<Vec<Vec<Detection>>> {
    let text = read_text_limited(path, MAX_TABLE_BYTES)?;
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
    /// The box as read: `[left, top, width, height]` (exact, where `bbox` is computed from it).
    pub tlwh: [f64; 4],
    /// Column 7: score (results) or the consider flag (gt).
    pub conf: f64,
    /// Column 8 when present, truncated toward zero: the class (gt).
    pub class: Option<i64>,
    /// Column 9 when present: visibility (gt).
    pub visibility: Option<f64>,
    /// Columns 8-10 as read, when present: the class and visibility of MOT16/17/20 gt, world
    /// coordinates or `-1` in MOT15 files.
    pub extra: [Option<f64>; 3],
    /// The 1-based line in the file.
    pub line: usize,
}

/// Reads a results or ground-truth file (`frame,id,left,top,width,height,conf[,class,visibility,...]`)
/// strictly; see [`parse_row`] and [`RowFormat::Tracks`].
/// The file must be a regular file of at most [`MAX_TABLE_BYTES`].
pub fn read_rows(path: &Path) -> Result<Vec<MotRow>> {
    let text = read_text_limited(path, MAX_TABLE_BYTES)?;
    parse_rows(&text, path, RowFormat::Tracks)
}

/// The most fields a row may have: `frame,id,left,top,width,height,conf,x/class,y/visibility,z`.
pub const MAX_FIELDS: usize = 10;

/// The largest absolute object or track id: ids are integers, read through an `f64` (`1.0` and
/// `1` are both whole numbers), which is exact up to 2^53.
pub const MAX_ID: f64 = 9.0e15;

/// The row layout a reader expects: the rules of the strict row parser ([`parse_row`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowFormat {
    /// `det.txt`: `frame,id,left,top,width,height,score` and optionally `x,y,z` (MOT15/16/17 write
    /// 10 fields, `-1,-1,-1` for the last three; some files have 7). Comma separated. The id is
    /// a whole number `>= -1` (MOTChallenge writes `-1`); rows get id -1 whatever it is. A frame
    /// beyond `seq_length` is an error. Scores are finite but not bounded (MOT15 ACF and MOT16/17
    /// DPM scores lie outside [0, 1]).
    Detections {
        /// The sequence length, when known: frames beyond it are refused.
        seq_length: Option<u32>,
    },
    /// Results and ground truth: `frame,id,left,top,width,height,conf` and optionally up to three
    /// more (`class,visibility` in MOT16/17/20 gt, `x,y,z` or `-1` in MOT15 gt and in results):
    /// 7 to 10 fields, comma separated or, when a line has no comma, separated by spaces or tabs
    /// (TrackEval reads both). The id is a whole number `>= 0`.
    Tracks,
}

impl RowFormat {
    fn names(self) -> [&'static str; MAX_FIELDS] {
        match self {
            RowFormat::Detections { .. } => [
                "frame", "id", "left", "top", "width", "height", "score", "x", "y", "z",
            ],
            RowFormat::Tracks => [
                "frame",
                "id",
                "left",
                "top",
                "width",
                "height",
                "conf",
                "class",
                "visibility",
                "column 10",
            ],
        }
    }

    fn field_counts_ok(self, n: usize) -> bool {
        match self {
            RowFormat::Detections { .. } => n == 7 || n == 10,
            RowFormat::Tracks => (7..=MAX_FIELDS).contains(&n),
        }
    }

    fn field_counts(self) -> &'static str {
        match self {
            RowFormat::Detections { .. } => "7 or 10 comma-separated fields",
            RowFormat::Tracks => "at least 7 and at most 10 fields",
        }
    }
}

/// Parses every non-empty line of `text` (after a UTF-8 byte order mark, if any) as a row of
/// `format` with [`parse_row`]; errors name `path` and the line. Lines of only spaces and tabs are
/// skipped.
pub fn parse_rows(text: &str, path: &Path, format: RowFormat) -> Result<Vec<MotRow>> {
    let mut rows = Vec::new();
    for (i, raw) in strip_bom(text).lines().enumerate() {
        let raw = raw.trim_ascii();
        if !raw.is_empty() {
            rows.push(parse_row(path, i + 1, raw, format)?);
        }
    }
    Ok(rows)
}

/// Powers of ten exact in `f64`.
const POW10: [f64; 16] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];

/// The value of a plain decimal field (`-?digits(.digits)?`, at most 15 digits in all), the
/// common case of these files, without the general parser: its digits as an exact integer divided
/// by an exact power of ten, one correctly rounded division, so the same `f64` that `str::parse`
/// gives. `None` for anything else (the caller parses it the general way, and refuses it there).
#[inline]
pub fn plain_decimal(s: &str) -> Option<f64> {
    let b = s.as_bytes();
    let (neg, digits) = match b.first()? {
        b'-' => (true, &b[1..]),
        _ => (false, b),
    };
    let mut m: u64 = 0;
    let mut n = 0usize;
    let mut frac: Option<usize> = None;
    for (i, &c) in digits.iter().enumerate() {
        match c {
            b'0'..=b'9' => {
                n += 1;
                if n > 15 {
                    return None;
                }
                m = m * 10 + u64::from(c - b'0');
            }
            // One point, with digits on both sides.
            b'.' if frac.is_none() && i > 0 && i + 1 < digits.len() => frac = Some(i),
            _ => return None,
        }
    }
    if n == 0 {
        return None;
    }
    let scale = frac.map_or(0, |i| digits.len() - i - 1);
    let v = m as f64 / POW10[scale];
    Some(if neg { -v } else { v })
}

/// A non-empty field that is not a number, with a hint when it holds a non-ASCII character (a
/// no-break space beside a number looks like a space).
fn not_a_number(k: usize, name: &str, raw: &str) -> String {
    let mut msg = format!("field {} ({name}) is not a number: `{raw}`", k + 1);
    if let Some(c) = raw.chars().find(|c| !c.is_ascii()) {
        msg.push_str(&format!(
            " (it holds the non-ASCII character U+{:04X})",
            c as u32
        ));
    }
    msg
}

/// Parses one row strictly: `raw` is the text of the 1-based line `line` of `path` (surrounding
/// ASCII spaces are ignored). This is the one row parser of every reader of these files (the
/// tracker's detections, `eval`, `draw`).
///
/// Refused, naming the file, the line and the field: a field count other than the format's
/// ([`RowFormat`]), an empty field, a field that is not a decimal number (`0x10`, `AAAA`, a
/// number with a no-break space), a non-finite number (`nan`, `inf`, or beyond the `f64` range)
/// in any field, a frame that is not a whole number in `1..=`[`MAX_SEQ_LENGTH`], an id that is not
/// a whole number (`>= -1` in `det.txt`, `>= 0` otherwise, at most [`MAX_ID`]), a width or height
/// that is zero or negative, and a coordinate or size beyond [`MAX_BOX_COORDINATE`] pixels.
pub fn parse_row(path: &Path, line: usize, raw: &str, format: RowFormat) -> Result<MotRow> {
    let raw = raw.trim_ascii();
    // The fields in a fixed array (no allocation per row); `n` counts them all, so that a row with
    // too many is refused with its count.
    let mut fields: [&str; MAX_FIELDS] = [""; MAX_FIELDS];
    let mut n = 0;
    let split: &mut dyn Iterator<Item = &str> =
        if raw.contains(',') || matches!(format, RowFormat::Detections { .. }) {
            &mut raw.split(',').map(str::trim_ascii)
        } else {
            &mut raw.split_ascii_whitespace()
        };
    for f in split {
        if n < MAX_FIELDS {
            fields[n] = f;
        }
        n += 1;
    }
    if !format.field_counts_ok(n) {
        return Err(Error::parse(
            path,
            line,
            format!("expected {}, found {n}", format.field_counts()),
        ));
    }
    let cols = &fields[..n];
    let names = format.names();
    let mut vals = [0.0f64; MAX_FIELDS];
    for (k, col) in cols.iter().enumerate() {
        if col.is_empty() {
            return Err(Error::parse(
                path,
                line,
                format!("field {} ({}) is empty", k + 1, names[k]),
            ));
        }
        let v: f64 = match plain_decimal(col) {
            Some(v) => v,
            None => col
                .parse()
                .map_err(|_| Error::parse(path, line, not_a_number(k, names[k], col)))?,
        };
        if !v.is_finite() {
            return Err(Error::parse(
                path,
                line,
                format!("field {} ({}) is not finite: `{col}`", k + 1, names[k]),
            ));
        }
        vals[k] = v;
    }
    let frame_f = vals[0];
    if frame_f.fract() != 0.0 || !(1.0..=MAX_SEQ_LENGTH as f64).contains(&frame_f) {
        return Err(Error::parse(
            path,
            line,
            format!(
                "frame must be a whole number in [1, {MAX_SEQ_LENGTH}], found `{}`",
                cols[0]
            ),
        ));
    }
    let frame = frame_f as u32;
    let min_id = match format {
        RowFormat::Detections { .. } => -1.0,
        RowFormat::Tracks => 0.0,
    };
    if vals[1].fract() != 0.0 || !(min_id..=MAX_ID).contains(&vals[1]) {
        return Err(Error::parse(
            path,
            line,
            format!(
                "id must be a whole number >= {min_id} (at most {MAX_ID}), found `{}`",
                cols[1]
            ),
        ));
    }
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
        RowFormat::Tracks => vals[1] as i64,
    };
    let [left, top, width, height] = [vals[2], vals[3], vals[4], vals[5]];
    if width <= 0.0 || height <= 0.0 {
        let what = if width < 0.0 || height < 0.0 {
            "negative"
        } else {
            "zero"
        };
        return Err(Error::parse(
            path,
            line,
            format!(
                "{what} box size: width {width} height {height} (width and height must be \
                 positive)"
            ),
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
    let extra = |k: usize| (cols.len() > k).then_some(vals[k]);
    let extra = [extra(7), extra(8), extra(9)];
    Ok(MotRow {
        frame,
        id,
        bbox: BBox::from_tlwh(left, top, width, height),
        tlwh: [left, top, width, height],
        conf: vals[6],
        class: extra[0].map(|c| c as i64),
        visibility: extra[1],
        extra,
        line,
    })
}

/// `<dir>/det/det.txt`.
pub fn det_path(dir: &Path) -> PathBuf {
    dir.join("det").join("det.txt")
}

#[cfg(test)]
mod tests {
    #[test]
    fn plain_decimals_parse_to_the_bits_str_parse_gives() {
        // Random plain decimals of every length and point position, and the forms the fast path
        // leaves to the general parser: each gives exactly what `str::parse::<f64>` gives.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..200_000 {
            let digits = 1 + (next() % 18) as usize;
            let mut t: String = (0..digits)
                .map(|_| char::from(b'0' + (next() % 10) as u8))
                .collect();
            if digits > 1 && next() % 3 > 0 {
                t.insert(1 + (next() as usize % (digits - 1)), '.');
            }
            if next() % 2 == 0 {
                t.insert(0, '-');
            }
            let fast = plain_decimal(&t);
            let std: f64 = t.parse().unwrap();
            if let Some(v) = fast {
                assert_eq!(v.to_bits(), std.to_bits(), "{t}");
            } else {
                assert!(
                    t.trim_start_matches('-')
                        .chars()
                        .filter(char::is_ascii_digit)
                        .count()
                        > 15,
                    "{t}"
                );
            }
        }
        for odd in [
            "", "-", ".5", "5.", "1e3", "+1", "1.2.3", "0x10", " 1", "1 ", "1_0", "-.5", "١",
        ] {
            assert_eq!(plain_decimal(odd), None, "{odd:?}");
        }
        assert_eq!(
            plain_decimal("-0").map(f64::to_bits),
            Some((-0.0f64).to_bits())
        );
        assert_eq!(plain_decimal("123456789012345"), Some(123456789012345.0));
        assert_eq!(plain_decimal("1234567890123456"), None);
    }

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
            "1,2,10,20,30,40,1\n\n2,3,1,2,3,4,0.5,1,0.25\n",
            p,
            RowFormat::Tracks,
        )
        .unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].frame, rows[0].id, rows[0].conf), (1, 2, 1.0));
        assert_eq!(rows[0].bbox, BBox::new(10.0, 20.0, 40.0, 60.0));
        assert_eq!((rows[1].class, rows[1].visibility), (Some(1), Some(0.25)));
        assert_eq!(rows[1].line, 3);

        let e = parse_rows(
            "1,2,10,20,30,40,1\n1,x,10,20,30,40,1\n",
            p,
            RowFormat::Tracks,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("gt.txt:2") && e.contains("id"), "{e}");
        let e = parse_rows("1,2,10\n", p, RowFormat::Tracks)
            .unwrap_err()
            .to_string();
        assert!(e.contains("gt.txt:1") && e.contains("7"), "{e}");
        let e = parse_rows("0,2,10,20,30,40,1\n", p, RowFormat::Tracks)
            .unwrap_err()
            .to_string();
        assert!(e.contains("whole number"), "{e}");
    }

    #[test]
    fn strict_rows_refuse_what_real_files_never_hold_naming_file_line_and_field() {
        let det = Path::new("det/det.txt");
        let good = "1,-1,477.417,133.575,60.972,206.672,0.985314,-1,-1,-1\n";
        for (bad, words) in [
            // A zero-wide box with a NaN id (the reproducer).
            ("1,NaN,10,10,0,50,0.99,-1,-1,-1", &["id"][..]),
            ("1,-1,10,10,0,50,0.99,-1,-1,-1", &["zero", "positive"]),
            ("1,-1,10,10,50,0,0.99", &["zero"]),
            ("1,-1,10,10,50,-3,0.99", &["negative"]),
            // Column 2 and columns 8-10 are parsed.
            ("1,inf,10,20,30,40,0.9,-1,-1,-1", &["field 2 (id)"]),
            (
                "1,AAAA,10,20,30,40,0.9,-1,-1,-1",
                &["field 2 (id)", "not a number"],
            ),
            ("1,0x10,10,20,30,40,0.9,-1,-1,-1", &["field 2 (id)"]),
            ("1,2.5,10,20,30,40,0.9,-1,-1,-1", &["id", "whole"]),
            ("1,-2,10,20,30,40,0.9,-1,-1,-1", &["id"]),
            ("1,-1,10,20,30,40,0.9,NaN,-1,-1", &["field 8", "finite"]),
            ("1,-1,10,20,30,40,0.9,-1,inf,-1", &["field 9"]),
            (
                "1,-1,10,20,30,40,0.9,-1,-1,AAAA",
                &["field 10", "not a number"],
            ),
            ("1,-1,10,20,30,40,0.9,-1,-1,0x10", &["field 10"]),
            // An 11-field row with an empty field: every column would shift.
            (
                "1,-1,,477.4,133.5,60.9,206.7,0.98,-1,-1,-1",
                &["7 or 10", "found 11"],
            ),
            (
                "1,-1,,133.5,60.9,206.7,0.98,-1,-1,-1",
                &["field 3 (left) is empty"],
            ),
            ("1,-1,10,20,30,40,0.9,-1,-1,", &["field 10", "empty"]),
            // Two fields merged by a stray character.
            ("1,-1,10,20,30,40,0.9,-1;-1,-1", &["found 9"]),
            (
                "1,-1,10,20,30,40,0.9,-1,-1;-1,5",
                &["field 9 (y)", "not a number"],
            ),
            ("1,-1,10,20,30,40,0.9,-1,-1 -1", &["found 9"]),
            (
                "1,-1,10,20,30,40 5,0.9,-1,-1,-1",
                &["field 6 (height)", "not a number"],
            ),
            ("1,-1,10,20,30,40,0.9,-1,-1", &["found 9"]),
            ("1,-1,10,20,30,40,0.9,-1", &["found 8"]),
            // A no-break space beside a number is not a space.
            (
                "1,-1,10,20,30,\u{a0}40,0.9,-1,-1,-1",
                &["field 6", "U+00A0"],
            ),
            (
                "1,-1,10,20,30,40,0.9\u{a0},-1,-1,-1",
                &["field 7", "U+00A0"],
            ),
        ] {
            let e = parse_detections(&format!("{good}{bad}\n"), det, Some(5))
                .expect_err(bad)
                .to_string();
            assert!(e.contains("det/det.txt:2"), "`{bad}`: {e}");
            for w in words {
                assert!(e.contains(w), "`{bad}`: `{w}` missing in {e}");
            }
        }
        // What real files hold still reads: 10 or 7 fields, spaces beside commas, a CRLF end, any
        // whole id (gt used as detections), scores beyond [0, 1].
        let d = parse_detections(
            "1,-1,10,20,30,40,0.9,-1,-1,-1\r\n1, -1, 10, 20, 30, 40, 2.5\n1,7,1,2,3,4,-3,4.5,5.5,0\n",
            det,
            Some(1),
        )
        .unwrap();
        assert_eq!(d[0].len(), 3);

        let gt = Path::new("gt/gt.txt");
        for (bad, words) in [
            ("1,2,10,20,30,40", &["at least 7", "found 6"][..]),
            ("1,2,10,20,30,40,1,1,1,1,1", &["at most 10", "found 11"]),
            ("1,-1,10,20,30,40,1,1,1", &["id"]),
            ("1,2,10,20,0,40,1,1,1", &["zero"]),
            ("1,2,10,20,30,-1e300,1,1,1", &["negative"]),
            ("1,2,10,20,30,1e300,1,1,1", &["beyond"]),
            (
                "1,2,10,20,30,40,inf,-1,-1,-1",
                &["field 7 (conf)", "finite"],
            ),
            ("1,2,10,20,30,40,1,,1", &["field 8 (class) is empty"]),
            ("1 2 10 20 30 40", &["found 6"]),
            ("1,2,10,20,30,40\u{a0},1", &["U+00A0"]),
        ] {
            let e = parse_rows(
                &format!("1,1,1,2,3,4,1,1,1\n{bad}\n"),
                gt,
                RowFormat::Tracks,
            )
            .expect_err(bad)
            .to_string();
            assert!(e.contains("gt/gt.txt:2"), "`{bad}`: {e}");
            for w in words {
                assert!(e.contains(w), "`{bad}`: `{w}` missing in {e}");
            }
        }
        let rows = parse_rows(
            "1,1,1,2,3,4,1,1,1\n2 3 1 2 3 4 0.5\n3,4,1,2,3,4,-1,10.05,5.43,0\n",
            gt,
            RowFormat::Tracks,
        )
        .unwrap();
        assert_eq!(rows[1].conf, 0.5);
        assert_eq!(rows[2].extra, [Some(10.05), Some(5.43), Some(0.0)]);
        assert_eq!(rows[2].class, Some(10));
    }

    const SEQINFO: &str = "[Sequence]\nname=x\nimDir=img1\nframeRate=25\nseqLength=3\n\
                           imWidth=640\nimHeight=480\nimExt=.jpg\n";

    #[test]
    fn a_byte_order_mark_is_skipped() {
        let s = SeqInfo::parse(&format!("\u{feff}{SEQINFO}"), Path::new("seqinfo.ini")).unwrap();
        assert_eq!(s.seq_length, 3);
        // The section header must follow the mark directly, and is required.
        let bare = SEQINFO.replace("[Sequence]\n", "");
        assert!(SeqInfo::parse(&format!("\u{feff}{bare}"), Path::new("seqinfo.ini")).is_err());
        let d = parse_detections(
            "\u{feff}1,-1,10,20,30,40,0.9,-1,-1,-1\n",
            Path::new("det.txt"),
            Some(2),
        )
        .unwrap();
        assert_eq!(d[0].len(), 1);
        let rows = parse_rows(
            "\u{feff}1,2,10,20,30,40,1\n",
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
            if rng.below(4) == 0 {
                // Shifted columns, an empty field, a zero size: one line of the det.txt.
                let mut lines: Vec<String> = txt.lines().map(str::to_string).collect();
                let li = rng.below(lines.len());
                let mut cols: Vec<String> = lines[li].split(',').map(str::to_string).collect();
                match rng.below(4) {
                    0 => {
                        cols.remove(rng.below(cols.len()));
                    }
                    1 => {
                        let at = rng.below(cols.len() + 1);
                        cols.insert(at, String::new());
                    }
                    2 => cols[4 + rng.below(2)] = "0".into(),
                    _ => {
                        let at = rng.below(cols.len());
                        cols[at].push('\u{a0}');
                    }
                }
                lines[li] = cols.join(",");
                txt = lines.join("\n") + "\n";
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
                assert!(frames.iter().flatten().all(|d| d.bbox.is_valid()
                    && d.bbox.width() > 0.0
                    && d.bbox.height() > 0.0
                    && d.score.is_finite()));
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
