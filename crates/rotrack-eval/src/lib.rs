//! # rotrack-eval
//!
//! Tracking metrics whose numbers agree with TrackEval (Luiten and Hoffhues, the MOTChallenge
//! evaluation code; `trackeval/metrics/{clear,identity,hota}.py` and
//! `trackeval/datasets/mot_challenge_2d_box.py`), re-implemented from its documented behaviour:
//! - CLEAR MOT ([`clear`]): MOTA, MOTP, MODA, FP, FN, IDSW, Frag, MT/PT/ML, recall, precision;
//! - Identity ([`identity`]): IDF1, IDP, IDR and IDTP/IDFN/IDFP;
//! - HOTA ([`hota`]): HOTA, DetA, AssA, DetRe, DetPr, AssRe, AssPr, LocA over the 19 alphas;
//! - 3D tracking-point error ([`points`]): median, p90, RMSE, fraction under 0.1 m and over 0.5 m,
//!   split by occluded and visible frames and by the point's source, for RGB-D sequences, with tracks paired to the simulator's ground truth by
//!   [`gt_points`];
//!
//! per sequence and COMBINED (counts summed, ratios recomputed, as TrackEval). Input is checked
//! strictly ([`input`]): frames beyond `seqLength`, negative sizes, non-numeric fields and duplicate
//! (frame, id) rows are errors naming the file and line. MOTChallenge preprocessing ([`mod@prepare`]):
//! gt rows whose conf truncates to 0 are ignored; under MOT16/17/20 rules tracker boxes matched to
//! distractor gt are removed and only pedestrian gt is kept; MOT15 gt (class column -1 or world
//! coordinates) has no classes, so nothing else is removed. [`input::BenchmarkChoice::Auto`] picks the
//! rules from the data. Boxes are compared by continuous IoU (no +1 pixel), threshold 0.5 for CLEAR
//! and Identity.
//!
//! Where py-motmetrics differs: it reports MOTP as the mean distance `1 - IoU`, and its matching of
//! a frame keeps previous pairs only while they stay under the distance threshold and then solves the
//! rest, which can count ID switches differently (23 instead of TrackEval's 25 on the BoT-SORT TUD
//! reference output). TrackEval's convention, the MOTChallenge standard, is the only one here.
//!
//! No config keys: the evaluation has no knobs beyond the benchmark rules
//! (`auto` | `mot15` | `mot17` | `mot20`, default `auto`).
//!
//! ```no_run
//! use rotrack_eval::{evaluate_folder, render, BenchmarkChoice, Format};
//! let report = evaluate_folder("gt".as_ref(), "results".as_ref(), BenchmarkChoice::Auto)?;
//! print!("{}", render(&report, Format::Table));
//! # Ok::<(), rotrack_eval::EvalError>(())
//! ```

pub mod clear;
pub mod error;
pub mod folder;
pub mod gt_points;
pub mod hota;
pub mod identity;
pub mod input;
mod matching;
pub mod metrics;
pub mod points;
pub mod prepare;
pub mod report;

pub use error::{EvalError, Result};
pub use folder::{evaluate_folder, evaluate_one, FolderReport, Skipped};
pub use gt_points::{pair_points, read_gt_targets, GtTarget, GtTargets};
pub use input::{read_rows, Benchmark, BenchmarkChoice, BoxRow, FileKind, SequenceInput};
pub use metrics::{evaluate_sequence, Scores, SequenceCounts, SequenceEval, COMBINED};
pub use points::{
    point_distance, point_metrics, point_metrics_with, PointMetrics, PointRecord, PointStats,
    SourceStats, GROSS_ERROR_M,
};
pub use prepare::{prepare, PreparedSequence};
pub use report::{render, Format};
