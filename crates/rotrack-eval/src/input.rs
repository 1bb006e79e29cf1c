//! Ground-truth and results rows, their strict parsing, and the MOTChallenge benchmark rules.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{EvalError, Result};

/// One box row of a MOTChallenge ground-truth or results file:
/// `frame,id,left,top,width,height,conf[,class,visibility,...]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxRow {
    /// 1-based frame.
    pub frame: u32,
    /// Object or track id (>= 0).
    pub id: u64,
    /// `[left, top, width, height]` in pixels.
    pub tlwh: [f64; 4],
    /// Column 7: the tracker's score, or the ground truth's "consider" flag (0 = ignore).
    pub conf: f64,
    /// Column 8 when present: the class (MOT16/17/20 gt) or, in MOT15 gt, a world coordinate.
    pub class: Option<f64>,
    /// Column 9 when present: the visibility (MOT16/17/20 gt).
    pub visibility: Option<f64>,
    /// 1-based line in the file it came from (0 when built in memory).
    pub line: usize,
}

impl BoxRow {
    /// A row with `conf = 1` and no class, e.g. for results built in memory.
    pub fn new(frame: u32, id: u64, tlwh: [f64; 4]) -> Self {
        BoxRow {
            frame,
            id,
            tlwh,
            conf: 1.0,
            class: None,
            visibility: None,
            line: 0,
        }
    }
}

/// Whether a file holds ground truth or tracker output (they are checked slightly differently).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// `gt/gt.txt`.
    GroundTruth,
    /// A tracker's `<seq>.txt`.
    Results,
}

/// Which MOTChallenge preprocessing applies (TrackEval's `BENCHMARK` option).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Benchmark {
    /// MOT15: no classes (columns 8-10 of its gt are world coordinates or -1); only gt rows whose
    /// conf truncates to 0 are dropped, and no tracker boxes are removed.
    Mot15,
    /// MOT16/MOT17: gt classes; tracker boxes matched (IoU >= 0.5) to a distractor (person on
    /// vehicle, static person, distractor, reflection) are removed, then only pedestrian gt with
    /// non-zero conf is kept.
    Mot17,
    /// MOT20: as MOT17, with non-MOT vehicles also distractors.
    Mot20,
}

/// The MOTChallenge class ids TrackEval knows (1 = pedestrian ... 13 = crowd).
const VALID_CLASSES: std::ops::RangeInclusive<i64> = 1..=13;
const PEDESTRIAN: i64 = 1;

impl Benchmark {
    /// Picks the rules from the data, as far as the data tells: `MOT20-*` sequences get MOT20 rules;
    /// ground truth whose every row has an integer class in 1..=13 and a visibility in [0, 1] gets
    /// MOT17 rules; anything else (e.g. MOT15's `-1` or world coordinates in column 8) gets MOT15
    /// rules. TrackEval itself takes the benchmark from its configuration, not from the data.
    pub fn detect(sequence: &str, gt: &[BoxRow]) -> Benchmark {
        let classed = !gt.is_empty()
            && gt.iter().all(|r| {
                let class_ok = r
                    .class
                    .is_some_and(|c| c.fract() == 0.0 && VALID_CLASSES.contains(&(c as i64)));
                let vis_ok = r.visibility.is_some_and(|v| (0.0..=1.0).contains(&v));
                class_ok && vis_ok
            });
        if !classed {
            Benchmark::Mot15
        } else if sequence.starts_with("MOT20") {
            Benchmark::Mot20
        } else {
            Benchmark::Mot17
        }
    }

    /// Whether gt of class `class` (truncated to an integer as TrackEval does) is a distractor.
    pub(crate) fn is_distractor(self, class: i64) -> bool {
        match self {
            Benchmark::Mot15 => false,
            // person_on_vehicle, static_person, distractor, reflection
            Benchmark::Mot17 => matches!(class, 2 | 7 | 8 | 12),
            // ... plus non_mot_vehicle
            Benchmark::Mot20 => matches!(class, 2 | 6 | 7 | 8 | 12),
        }
    }

    /// Whether a gt row takes part in the evaluation after preprocessing.
    pub(crate) fn keeps_gt(self, row: &BoxRow) -> bool {
        // TrackEval reads the flag with `astype(int)`: 0.5 truncates to 0 and is dropped.
        let marked = row.conf.trunc() != 0.0;
        match self {
            Benchmark::Mot15 => marked,
            Benchmark::Mot17 | Benchmark::Mot20 => marked && class_of(row) == Some(PEDESTRIAN),
        }
    }
}

/// The class column truncated toward zero, as TrackEval's `astype(int)` reads it.
pub(crate) fn class_of(row: &BoxRow) -> Option<i64> {
    row.class.map(|c| c.trunc() as i64)
}

/// How to pick the [`Benchmark`] rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BenchmarkChoice {
    /// [`Benchmark::detect`] per sequence.
    #[default]
    Auto,
    /// These rules for every sequence.
    Fixed(Benchmark),
}

impl BenchmarkChoice {
    /// The rules for one sequence.
    pub fn resolve(self, sequence: &str, gt: &[BoxRow]) -> Benchmark {
        match self {
            BenchmarkChoice::Auto => Benchmark::detect(sequence, gt),
            BenchmarkChoice::Fixed(b) => b,
        }
    }
}

/// Reads and checks a ground-truth or results file (a regular file of at most
/// [`MAX_TABLE_BYTES`](rotrack_core::fs::MAX_TABLE_BYTES)); see [`parse_rows`].
pub fn read_rows(path: &Path, kind: FileKind, seq_length: Option<u32>) -> Result<Vec<BoxRow>> {
    let text = rotrack_core::fs::read_text_limited(path, rotrack_core::fs::MAX_TABLE_BYTES)
        .map_err(into_eval)?;
    parse_rows(&text, path, kind, seq_length)
}

/// A reader's error as the evaluation's: parse and I/O errors keep their variant.
fn into_eval(e: rotrack_core::Error) -> EvalError {
    match e {
        rotrack_core::Error::Parse {
            path,
            line,
            message,
        } => EvalError::Parse {
            path,
            line,
            message,
        },
        rotrack_core::Error::Io { path, source } => EvalError::Io { path, source },
        other => EvalError::Read(other),
    }
}

/// Parses the text of a MOTChallenge ground-truth or results file (comma separated, or whitespace
/// separated when a line has no comma) and checks it with [`check_rows`]; `path` names it in errors.
///
/// Each row goes through the strict row parser every reader shares
/// ([`rotrack_mot::rows::parse_row`] with [`RowFormat::Tracks`](rotrack_mot::rows::RowFormat)): 7 to
/// 10 fields (TrackEval reads the confidence from column 7, so a 6-field row is refused), no empty
/// field, every field a finite decimal number (a no-break space beside a number is refused), a
/// frame that is a whole number in `1..=seq_length`, an id that is a whole number >= 0, a positive
/// width and height, coordinates and sizes within ±1e6 px. A leading UTF-8 byte order mark is
/// skipped. Then [`check_rows`]: a second row with the same (frame, id), and in results a class
/// above 1 (TrackEval evaluates pedestrians only), are refused, with the file and line named.
pub fn parse_rows(
    text: &str,
    path: &Path,
    kind: FileKind,
    seq_length: Option<u32>,
) -> Result<Vec<BoxRow>> {
    let rows = rotrack_mot::rows::parse_rows(text, path, rotrack_mot::rows::RowFormat::Tracks)
        .map_err(into_eval)?;
    let rows: Vec<BoxRow> = rows
        .into_iter()
        .map(|r| BoxRow {
            frame: r.frame,
            // The strict parser refuses negative ids.
            id: r.id as u64,
            tlwh: r.tlwh,
            conf: r.conf,
            class: r.extra[0],
            visibility: r.extra[1],
            line: r.line,
        })
        .collect();
    check_rows(&rows, path, kind, seq_length)?;
    Ok(rows)
}

/// A multiplicative hash of the (frame, id) keys of [`check_rows`] (the keys come from the
/// user's file, but a slow bucket only slows that file's check; std's SipHash cost a tenth of a
/// MOT17-sized evaluation).
#[derive(Clone, Copy, Default)]
struct BuildPairHasher;

#[derive(Default)]
struct PairHasher(u64);

impl std::hash::Hasher for PairHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(u64::from(v));
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

impl std::hash::BuildHasher for BuildPairHasher {
    type Hasher = PairHasher;
    fn build_hasher(&self) -> PairHasher {
        PairHasher::default()
    }
}

/// Checks rows (parsed or built in memory): frames within `1..=seq_length`, finite boxes with
/// non-negative sizes (rows read from a file have positive sizes: [`parse_rows`]; rows built in
/// memory may be degenerate, and count as matching nothing), unique (frame, id) pairs, and in results no class above 1. Errors name
/// `path` and the row's line (for rows built in memory, `line` is whatever the caller set).
pub fn check_rows(
    rows: &[BoxRow],
    path: &Path,
    kind: FileKind,
    seq_length: Option<u32>,
) -> Result<()> {
    let mut seen: HashMap<(u32, u64), usize, BuildPairHasher> =
        HashMap::with_capacity_and_hasher(rows.len(), BuildPairHasher);
    for r in rows {
        if r.frame == 0 {
            return Err(EvalError::parse(path, r.line, "frame must be >= 1"));
        }
        if let Some(n) = seq_length {
            if r.frame > n {
                return Err(EvalError::parse(
                    path,
                    r.line,
                    format!("frame {} is beyond seqLength {n} of the sequence", r.frame),
                ));
            }
        }
        if !r.tlwh.iter().all(|v| v.is_finite()) {
            return Err(EvalError::parse(path, r.line, "box is not finite"));
        }
        if r.tlwh[2] < 0.0 || r.tlwh[3] < 0.0 {
            return Err(EvalError::parse(
                path,
                r.line,
                format!(
                    "negative box size: width {} height {}",
                    r.tlwh[2], r.tlwh[3]
                ),
            ));
        }
        if let Some(first) = seen.insert((r.frame, r.id), r.line) {
            return Err(EvalError::parse(
                path,
                r.line,
                format!(
                    "id {} appears twice in frame {} (first on line {first})",
                    r.id, r.frame
                ),
            ));
        }
        if kind == FileKind::Results {
            if let Some(c) = class_of(r).filter(|&c| c > PEDESTRIAN) {
                return Err(EvalError::parse(
                    path,
                    r.line,
                    format!("class {c} in results: only pedestrians (class 1, or -1 for none) are evaluated"),
                ));
            }
        }
    }
    Ok(())
}

/// One sequence to evaluate: its ground truth and a tracker's results.
#[derive(Debug, Clone)]
pub struct SequenceInput {
    /// The sequence name (e.g. `TUD-Campus`).
    pub name: String,
    /// The number of frames (`seqLength` of `seqinfo.ini`).
    pub seq_length: u32,
    /// Ground-truth rows.
    pub gt: Vec<BoxRow>,
    /// Results rows.
    pub results: Vec<BoxRow>,
    /// The gt file, for messages.
    pub gt_path: PathBuf,
    /// The results file, for messages.
    pub results_path: PathBuf,
}

impl SequenceInput {
    /// Builds an input from rows in memory, checking them with [`check_rows`].
    pub fn new(
        name: impl Into<String>,
        seq_length: u32,
        gt: Vec<BoxRow>,
        results: Vec<BoxRow>,
    ) -> Result<Self> {
        let gt_path = PathBuf::from("<gt>");
        let results_path = PathBuf::from("<results>");
        check_rows(&gt, &gt_path, FileKind::GroundTruth, Some(seq_length))?;
        check_rows(&results, &results_path, FileKind::Results, Some(seq_length))?;
        Ok(SequenceInput {
            name: name.into(),
            seq_length,
            gt,
            results,
            gt_path,
            results_path,
        })
    }

    /// Reads `<seq_dir>/seqinfo.ini`, `<seq_dir>/gt/gt.txt` and `results`.
    pub fn read(seq_dir: &Path, results: &Path) -> Result<Self> {
        let name = seq_dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let info = rotrack_source::SeqInfo::read(seq_dir).map_err(|e| EvalError::Sequence {
            sequence: name.clone(),
            message: e.to_string(),
        })?;
        let gt_path = seq_dir.join("gt").join("gt.txt");
        // Both files at once; the ground truth's error first when both fail.
        let (gt, res) = rayon::join(
            || read_rows(&gt_path, FileKind::GroundTruth, Some(info.seq_length)),
            || read_rows(results, FileKind::Results, Some(info.seq_length)),
        );
        let (gt, res) = (gt?, res?);
        Ok(SequenceInput {
            name,
            seq_length: info.seq_length,
            gt,
            results: res,
            gt_path,
            results_path: results.to_path_buf(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str, kind: FileKind) -> Result<Vec<BoxRow>> {
        parse_rows(text, Path::new("r.txt"), kind, Some(10))
    }

    #[test]
    fn parses_comma_and_space_rows() {
        let rows = parse(
            "1,3,10,20,30,40,0.9,-1,-1,-1\n\n2 4 1 2 3 4 1\n",
            FileKind::Results,
        )
        .unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].id, 3);
        assert_eq!(rows[0].tlwh, [10.0, 20.0, 30.0, 40.0]);
        assert_eq!(rows[0].class, Some(-1.0));
        assert_eq!(rows[1].line, 3);
        assert_eq!(rows[1].class, None);
    }

    #[test]
    fn a_byte_order_mark_is_skipped_and_non_finite_scores_refused() {
        let rows = parse("\u{feff}1,3,10,20,30,40,0.9\n", FileKind::Results).unwrap();
        assert_eq!((rows[0].frame, rows[0].id, rows[0].conf), (1, 3, 0.9));
        for conf in ["nan", "inf", "-inf", "1e400"] {
            let e = parse(&format!("1,3,10,20,30,40,{conf}\n"), FileKind::GroundTruth)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("r.txt:1:") && e.contains("conf"),
                "{conf}: {e}"
            );
        }
    }

    #[test]
    fn bad_rows_name_file_line_and_field() {
        let e = parse("1,1,1,1,1,1,1\n2,1,x,1,1,1,1\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("r.txt:2:") && e.contains("left"), "{e}");
        let e = parse("11,1,1,1,1,1,1\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("r.txt:1:") && e.contains("beyond seqLength 10"),
            "{e}"
        );
        let e = parse("1,1,1,1,-1,1,1\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("r.txt:1:") && e.contains("negative"), "{e}");
        let e = parse(
            "1,1,1,1,1,1,1\n1,2,1,1,1,1,1\n1,1,5,5,1,1,1\n",
            FileKind::Results,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("r.txt:3:") && e.contains("twice") && e.contains("line 1"),
            "{e}"
        );
        let e = parse("1,1,1,1\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 7"), "{e}");
        let e = parse("1,1,1,1,1,1,1,3\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(e.contains("class 3"), "{e}");
        // A gt class column is not refused at parse time (MOT15 keeps world coordinates there).
        assert!(parse("1,1,1,1,1,1,1,4.48,5.5,0\n", FileKind::GroundTruth).is_ok());
        let e = parse("0,1,1,1,1,1,1\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame"), "{e}");
        let e = parse("1,-2,1,1,1,1,1\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(e.contains("id"), "{e}");
        let e = parse("1,1,1,1,inf,1,1\n", FileKind::Results)
            .unwrap_err()
            .to_string();
        assert!(e.contains("width") && e.contains("finite"), "{e}");
    }

    #[test]
    fn rows_go_through_the_strict_row_parser() {
        for (bad, words) in [
            // TrackEval reads the confidence from column 7: a 6-field row is not a results row.
            ("1,3,10,20,30,40", &["at least 7", "found 6"][..]),
            ("1 3 10 20 30 40", &["found 6"]),
            ("1,3,10,20,0,40,0.9,-1,-1,-1", &["zero", "width 0"]),
            ("1,3,10,20,30,0,0.9,-1,-1,-1", &["zero"]),
            ("1,3,10,20,30,\u{a0}40,0.9,-1,-1,-1", &["field 6", "U+00A0"]),
            ("1,3,10,20,30,40\u{a0},0.9", &["U+00A0"]),
            ("1,3,10,20,30,40,0.9,-1,-1,AAAA", &["field 10"]),
            ("1,3,,10,20,30,40,0.9,-1,-1,-1", &["found 11"]),
            ("1,3,10,20,30,40,,-1,-1,-1", &["field 7 (conf) is empty"]),
        ] {
            let e = parse(&format!("1,1,1,1,1,1,1\n{bad}\n"), FileKind::Results)
                .expect_err(bad)
                .to_string();
            assert!(e.starts_with("r.txt:2:"), "`{bad}`: {e}");
            for w in words {
                assert!(e.contains(w), "`{bad}`: `{w}` missing in {e}");
            }
        }
        // Boxes keep their values exactly as written.
        let rows = parse(
            "1,3,477.417,133.575,60.972,206.672,0.9\n",
            FileKind::Results,
        )
        .unwrap();
        assert_eq!(rows[0].tlwh, [477.417, 133.575, 60.972, 206.672]);
        let e = read_rows(Path::new("/dev/zero"), FileKind::Results, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }

    #[test]
    fn detects_benchmark_rules() {
        let mot15 = parse("1,1,1,1,1,1,1,-1,-1,-1\n", FileKind::GroundTruth).unwrap();
        assert_eq!(Benchmark::detect("TUD-Campus", &mot15), Benchmark::Mot15);
        let world = parse("1,1,1,1,1,1,1,4.4852,5.5016,0\n", FileKind::GroundTruth).unwrap();
        assert_eq!(
            Benchmark::detect("TUD-Stadtmitte", &world),
            Benchmark::Mot15
        );
        let mot17 = parse(
            "1,1,1,1,1,1,0,7,0.25\n2,1,1,1,1,1,1,1,1\n",
            FileKind::GroundTruth,
        )
        .unwrap();
        assert_eq!(Benchmark::detect("MOT17-02", &mot17), Benchmark::Mot17);
        assert_eq!(Benchmark::detect("MOT20-01", &mot17), Benchmark::Mot20);
        assert!(Benchmark::Mot17.is_distractor(7) && !Benchmark::Mot17.is_distractor(6));
        assert!(Benchmark::Mot20.is_distractor(6));
        assert!(!Benchmark::Mot17.keeps_gt(&mot17[0]) && Benchmark::Mot17.keeps_gt(&mot17[1]));
        // conf 0.5 truncates to 0 as in TrackEval.
        let half = BoxRow {
            conf: 0.5,
            ..BoxRow::new(1, 1, [0.0, 0.0, 1.0, 1.0])
        };
        assert!(!Benchmark::Mot15.keeps_gt(&half));
    }
}
