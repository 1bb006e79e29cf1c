//! One trial: a config run on the study's sequences and scored, as a pure function of its
//! [`TrialSpec`] (the merged config text, the sequence folders, the pruning thresholds), so that
//! any machine that sees the sequences runs it the same way (the Ray driver of the Python package
//! sends specs as JSON and gets [`TrialResult`]s back).

use std::path::Path;

use rotrack_eval::{
    evaluate_sequence, input::parse_rows, read_rows, BenchmarkChoice, FileKind, SequenceEval,
    SequenceInput,
};
use rotrack_pipeline::{run_sequence, sequence_name, PipelineConfig, RunOptions};
use serde::{Deserialize, Serialize};

/// What a study maximises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Objective {
    /// HOTA (TrackEval's), over all sequences combined.
    #[serde(rename = "HOTA")]
    Hota,
    /// IDF1.
    #[serde(rename = "IDF1")]
    Idf1,
    /// MOTA.
    #[serde(rename = "MOTA")]
    Mota,
    /// The mean of HOTA, IDF1 and MOTA.
    #[serde(rename = "weighted")]
    Weighted,
}

impl Objective {
    /// The name (`HOTA`, `IDF1`, `MOTA`, `weighted`).
    pub fn name(self) -> &'static str {
        match self {
            Objective::Hota => "HOTA",
            Objective::Idf1 => "IDF1",
            Objective::Mota => "MOTA",
            Objective::Weighted => "weighted",
        }
    }

    /// The objective of a set of scores.
    pub fn of(self, s: &Score) -> f64 {
        match self {
            Objective::Hota => s.hota,
            Objective::Idf1 => s.idf1,
            Objective::Mota => s.mota,
            Objective::Weighted => (s.hota + s.idf1 + s.mota) / 3.0,
        }
    }
}

impl std::str::FromStr for Objective {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "hota" => Ok(Objective::Hota),
            "idf1" => Ok(Objective::Idf1),
            "mota" => Ok(Objective::Mota),
            "weighted" => Ok(Objective::Weighted),
            _ => Err(format!(
                "unknown objective `{s}`: HOTA, IDF1, MOTA or weighted (their mean)"
            )),
        }
    }
}

/// HOTA, IDF1 and MOTA in percent, as TrackEval prints them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// HOTA.
    pub hota: f64,
    /// IDF1.
    pub idf1: f64,
    /// MOTA.
    pub mota: f64,
}

impl Score {
    fn of(e: &SequenceEval) -> Score {
        Score {
            hota: e.scores.hota,
            idf1: e.scores.idf1,
            mota: e.scores.mota,
        }
    }
}

/// A rung of successive halving: after the first `sequences` sequences, a trial whose objective
/// is below `threshold` stops there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rung {
    /// Sequences run when the rung is judged.
    pub sequences: usize,
    /// The objective a trial needs to go on (`None`: every trial goes on).
    pub threshold: Option<f64>,
}

/// Everything a trial needs: a pure description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialSpec {
    /// The trial number (from 0).
    pub id: usize,
    /// Its batch.
    pub batch: usize,
    /// The tuned keys and their values, in the space's order.
    pub params: Vec<(String, toml::Value)>,
    /// The whole config (the base chain merged, the tuned values set): self-contained TOML.
    pub config: String,
    /// The sequence folders, in the study's order.
    pub sequences: Vec<String>,
    /// What is maximised.
    pub objective: Objective,
    /// The rungs (the last one is all sequences, with no threshold).
    pub rungs: Vec<Rung>,
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrialStatus {
    /// Ran on every sequence.
    Complete,
    /// Stopped at a rung by successive halving.
    Pruned,
    /// Failed (its error is recorded).
    Failed,
}

impl TrialStatus {
    /// `complete`, `pruned` or `failed`.
    pub fn name(self) -> &'static str {
        match self {
            TrialStatus::Complete => "complete",
            TrialStatus::Pruned => "pruned",
            TrialStatus::Failed => "failed",
        }
    }
}

/// The score of one sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SequenceScore {
    /// The sequence name.
    pub sequence: String,
    /// Its scores.
    pub score: Score,
}

/// What a trial gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// The trial number.
    pub id: usize,
    /// How it ended.
    pub status: TrialStatus,
    /// Why it failed.
    pub error: Option<String>,
    /// Over the sequences it ran (all for a complete trial), combined as TrackEval's COMBINED.
    pub score: Option<Score>,
    /// The objective of `score`.
    pub objective: Option<f64>,
    /// The objective after each rung it reached.
    pub rung_objectives: Vec<f64>,
    /// Each sequence it ran.
    pub sequences: Vec<SequenceScore>,
    /// Wall time, seconds (not in `trials.csv`, which stays reproducible).
    pub seconds: f64,
}

impl TrialResult {
    fn failed(id: usize, error: String, seconds: f64) -> TrialResult {
        TrialResult {
            id,
            status: TrialStatus::Failed,
            error: Some(error),
            score: None,
            objective: None,
            rung_objectives: Vec::new(),
            sequences: Vec::new(),
            seconds,
        }
    }
}

/// Runs a config on one sequence and evaluates it exactly as `rotrack run` + `rotrack eval` do
/// (the results formatted as the results file would be, and parsed back).
pub fn evaluate_config(cfg: &PipelineConfig, dir: &Path) -> Result<SequenceEval, String> {
    let truth = rotrack_io::recording::companion_dir(dir);
    let gt_path = truth.join("gt").join("gt.txt");
    if !gt_path.is_file() {
        return Err(format!(
            "{}: no ground truth ({} is missing)",
            dir.display(),
            gt_path.display()
        ));
    }
    let out = run_sequence(cfg, dir, &RunOptions::default()).map_err(|e| e.to_string())?;
    let mut text = String::new();
    for t in &out.tracks {
        text.push_str(&rotrack_io::mot::format_result(t));
        text.push('\n');
    }
    let info = rotrack_io::SeqInfo::read(&truth).map_err(|e| e.to_string())?;
    let results_path = Path::new("<results>");
    let results = parse_rows(
        &text,
        results_path,
        FileKind::Results,
        Some(info.seq_length),
    )
    .map_err(|e| e.to_string())?;
    let gt = read_rows(&gt_path, FileKind::GroundTruth, Some(info.seq_length))
        .map_err(|e| e.to_string())?;
    let name = truth
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| sequence_name(dir));
    let input =
        SequenceInput::new(name, info.seq_length, gt, results).map_err(|e| e.to_string())?;
    evaluate_sequence(&input, BenchmarkChoice::Auto).map_err(|e| e.to_string())
}

/// This machine's name, for errors from a worker (`/proc/sys/kernel/hostname`, `$HOSTNAME`).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "this machine".into())
}

/// Runs a trial: rung by rung over the sequences, stopping at a rung whose threshold it misses.
/// A sequence that this machine cannot see fails the trial with an error naming it and the
/// machine.
pub fn run_trial(spec: &TrialSpec) -> TrialResult {
    let start = std::time::Instant::now();
    if let Some(missing) = spec.sequences.iter().find(|s| !Path::new(s).exists()) {
        return TrialResult::failed(
            spec.id,
            format!(
                "sequence {missing} does not exist on {} (every worker must see the sequence folders at the same paths)",
                host_name()
            ),
            start.elapsed().as_secs_f64(),
        );
    }
    let cfg = match PipelineConfig::from_str(&spec.config, &format!("trial {}", spec.id))
        .map_err(|e| e.to_string())
        .and_then(|c| c.check().map(|_| c).map_err(|e| e.to_string()))
    {
        Ok(c) => c,
        Err(e) => return TrialResult::failed(spec.id, e, start.elapsed().as_secs_f64()),
    };
    let mut evals: Vec<SequenceEval> = Vec::new();
    let mut rung_objectives = Vec::new();
    let mut status = TrialStatus::Complete;
    for (r, rung) in spec.rungs.iter().enumerate() {
        while evals.len() < rung.sequences.min(spec.sequences.len()) {
            let dir = Path::new(&spec.sequences[evals.len()]);
            match evaluate_config(&cfg, dir) {
                Ok(e) => evals.push(e),
                Err(e) => {
                    return TrialResult::failed(
                        spec.id,
                        format!("on {}: {e}", dir.display()),
                        start.elapsed().as_secs_f64(),
                    )
                }
            }
        }
        let combined = SequenceEval::combined(&evals);
        let obj = spec.objective.of(&Score::of(&combined));
        rung_objectives.push(obj);
        let last = r + 1 == spec.rungs.len();
        if !last && rung.threshold.is_some_and(|t| obj < t) {
            status = TrialStatus::Pruned;
            break;
        }
    }
    let combined = SequenceEval::combined(&evals);
    let score = Score::of(&combined);
    TrialResult {
        id: spec.id,
        status,
        error: None,
        objective: Some(spec.objective.of(&score)),
        score: Some(score),
        rung_objectives,
        sequences: evals
            .iter()
            .map(|e| SequenceScore {
                sequence: e.name.clone(),
                score: Score::of(e),
            })
            .collect(),
        seconds: start.elapsed().as_secs_f64(),
    }
}
