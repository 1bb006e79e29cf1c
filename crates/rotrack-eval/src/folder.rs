//! Evaluating a folder of sequences against a folder of results, as TrackEval's MOTChallenge runner.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{EvalError, Result};
use crate::input::{BenchmarkChoice, SequenceInput};
use crate::metrics::{evaluate_sequence, SequenceEval};

/// A sequence that was not evaluated, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Skipped {
    /// The sequence (gt folder or results file stem).
    pub name: String,
    /// Why it was skipped.
    pub reason: String,
}

/// The evaluation of a folder: one entry per sequence, the combination, and what was skipped.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FolderReport {
    /// Evaluated sequences, sorted by name.
    pub sequences: Vec<SequenceEval>,
    /// All evaluated sequences together.
    pub combined: SequenceEval,
    /// Sequences that were not evaluated.
    pub skipped: Vec<Skipped>,
}

fn list_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| EvalError::io(dir, e))? {
        out.push(entry.map_err(|e| EvalError::io(dir, e))?.path());
    }
    out.sort();
    Ok(out)
}

/// Evaluates every sequence folder of `gt_root` that has `gt/gt.txt` and a results file
/// `<results_root>/<sequence>.txt`. Sequences without one of them, and results files without a
/// sequence, are listed in [`FolderReport::skipped`]. A sequence that has both but cannot be read
/// (e.g. no `seqinfo.ini`, a bad row) is an error.
pub fn evaluate_folder(
    gt_root: &Path,
    results_root: &Path,
    benchmark: BenchmarkChoice,
) -> Result<FolderReport> {
    let mut sequences = Vec::new();
    let mut skipped = Vec::new();
    let mut names = Vec::new();
    for seq_dir in list_dir(gt_root)?.into_iter().filter(|p| p.is_dir()) {
        let name = seq_dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        names.push(name.clone());
        let results = results_root.join(format!("{name}.txt"));
        if !seq_dir.join("gt").join("gt.txt").is_file() {
            skipped.push(Skipped {
                name,
                reason: "no gt/gt.txt".into(),
            });
            continue;
        }
        if !results.is_file() {
            skipped.push(Skipped {
                name,
                reason: format!("no results file {}", results.display()),
            });
            continue;
        }
        let input = SequenceInput::read(&seq_dir, &results)?;
        sequences.push(evaluate_sequence(&input, benchmark)?);
    }
    for file in list_dir(results_root)? {
        if file.extension().is_some_and(|e| e == "txt") && file.is_file() {
            let stem = file
                .file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if !names.contains(&stem) {
                skipped.push(Skipped {
                    name: stem,
                    reason: format!("no sequence folder in {}", gt_root.display()),
                });
            }
        }
    }
    let combined = SequenceEval::combined(&sequences);
    Ok(FolderReport {
        sequences,
        combined,
        skipped,
    })
}

/// Evaluates one sequence folder (with `gt/gt.txt`) against one results file: the report of a
/// folder of one (its COMBINED is that sequence).
pub fn evaluate_one(
    seq_dir: &Path,
    results: &Path,
    benchmark: BenchmarkChoice,
) -> Result<FolderReport> {
    let input = SequenceInput::read(seq_dir, results)?;
    let sequences = vec![evaluate_sequence(&input, benchmark)?];
    let combined = SequenceEval::combined(&sequences);
    Ok(FolderReport {
        sequences,
        combined,
        skipped: Vec::new(),
    })
}
