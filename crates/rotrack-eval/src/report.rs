//! Rendering evaluations as an aligned table, CSV or JSON.

use std::fmt::Write;

use crate::folder::FolderReport;
use crate::metrics::{Scores, SequenceEval};

/// Output format of [`render`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    /// An aligned text table.
    #[default]
    Table,
    /// Comma-separated values with a header row.
    Csv,
    /// Pretty-printed JSON of the whole [`FolderReport`].
    Json,
}

/// A column: its header and how to format a value.
type Column = (&'static str, fn(&Scores) -> String);

fn pct(v: f64) -> String {
    format!("{v:.3}")
}

/// The columns of the table and CSV, in TrackEval's order of families (HOTA, CLEAR, Identity).
const COLUMNS: &[Column] = &[
    ("HOTA", |s| pct(s.hota)),
    ("DetA", |s| pct(s.det_a)),
    ("AssA", |s| pct(s.ass_a)),
    ("DetRe", |s| pct(s.det_re)),
    ("DetPr", |s| pct(s.det_pr)),
    ("AssRe", |s| pct(s.ass_re)),
    ("AssPr", |s| pct(s.ass_pr)),
    ("LocA", |s| pct(s.loc_a)),
    ("MOTA", |s| pct(s.mota)),
    ("MOTP", |s| pct(s.motp)),
    ("MODA", |s| pct(s.moda)),
    ("Rcll", |s| pct(s.recall)),
    ("Prcn", |s| pct(s.precision)),
    ("IDF1", |s| pct(s.idf1)),
    ("IDR", |s| pct(s.idr)),
    ("IDP", |s| pct(s.idp)),
    ("TP", |s| s.tp.to_string()),
    ("FP", |s| s.fp.to_string()),
    ("FN", |s| s.fn_.to_string()),
    ("IDSW", |s| s.idsw.to_string()),
    ("Frag", |s| s.frag.to_string()),
    ("MT", |s| s.mt.to_string()),
    ("PT", |s| s.pt.to_string()),
    ("ML", |s| s.ml.to_string()),
    ("IDTP", |s| s.idtp.to_string()),
    ("IDFN", |s| s.idfn.to_string()),
    ("IDFP", |s| s.idfp.to_string()),
];

fn rows(report: &FolderReport) -> impl Iterator<Item = &SequenceEval> {
    report
        .sequences
        .iter()
        .chain(std::iter::once(&report.combined))
}

/// Renders one row per sequence and a final COMBINED row.
pub fn render(report: &FolderReport, format: Format) -> String {
    match format {
        Format::Json => serde_json::to_string_pretty(report)
            .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")),
        Format::Csv => {
            let mut out = String::from("seq");
            for (h, _) in COLUMNS {
                out.push(',');
                out.push_str(h);
            }
            out.push('\n');
            for r in rows(report) {
                out.push_str(&r.name);
                for (_, f) in COLUMNS {
                    out.push(',');
                    out.push_str(&f(&r.scores));
                }
                out.push('\n');
            }
            out
        }
        Format::Table => {
            let cells: Vec<Vec<String>> = rows(report)
                .map(|r| COLUMNS.iter().map(|(_, f)| f(&r.scores)).collect())
                .collect();
            let name_w = rows(report).map(|r| r.name.len()).max().unwrap_or(0).max(3);
            let widths: Vec<usize> = COLUMNS
                .iter()
                .enumerate()
                .map(|(k, (h, _))| {
                    cells
                        .iter()
                        .map(|c| c[k].len())
                        .max()
                        .unwrap_or(0)
                        .max(h.len())
                })
                .collect();
            let mut out = String::new();
            let _ = write!(out, "{:<name_w$}", "seq");
            for ((h, _), w) in COLUMNS.iter().zip(&widths) {
                let _ = write!(out, "  {h:>w$}");
            }
            out.push('\n');
            for (r, c) in rows(report).zip(&cells) {
                let _ = write!(out, "{:<name_w$}", r.name);
                for (v, w) in c.iter().zip(&widths) {
                    let _ = write!(out, "  {v:>w$}");
                }
                out.push('\n');
            }
            out
        }
    }
}
