//! Running every config on every sequence.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use rotrack_core::Warp;
use rotrack_eval::{
    evaluate_sequence, BenchmarkChoice, SequenceCounts, SequenceEval, SequenceInput, COMBINED,
};
use rotrack_pipeline::{
    run_sequence, sequence_name, FrameStats, PipelineConfig, RunOptions, StageTimings,
};

use crate::Result;

/// What to run.
#[derive(Debug, Clone, Default)]
pub struct AblationPlan {
    /// Tracker configs (TOML files).
    pub configs: Vec<PathBuf>,
    /// Sequence folders.
    pub sequences: Vec<PathBuf>,
    /// The report folder.
    pub out: PathBuf,
    /// Override every sequence's frame rate.
    pub frame_rate: Option<f64>,
    /// Reuse results files already in `out/results` instead of running those jobs again.
    pub resume: bool,
    /// Show a progress bar.
    pub progress: bool,
}

/// One config of the plan.
#[derive(Debug, Clone)]
pub struct ConfigEntry {
    /// Its name (the config's `name`, else the file stem; made unique).
    pub name: String,
    /// The file.
    pub path: PathBuf,
    /// The parsed config, or why it failed to parse.
    pub config: std::result::Result<PipelineConfig, String>,
}

/// How a job ended.
#[derive(Debug, Clone, PartialEq)]
pub enum JobStatus {
    /// Ran now.
    Done,
    /// Results reused from an earlier run (`resume`); no timings.
    Reused,
    /// Failed, with the error.
    Failed(String),
}

/// One (config, sequence) run.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// Config name.
    pub config: String,
    /// Sequence name.
    pub sequence: String,
    /// The sequence folder.
    pub sequence_dir: PathBuf,
    /// How it ended.
    pub status: JobStatus,
    /// Evaluation against `gt/gt.txt`, when the sequence has ground truth.
    pub eval: Option<SequenceEval>,
    /// Frames processed.
    pub frames: u32,
    /// Stage timings.
    pub timings: StageTimings,
    /// Per-frame statistics.
    pub frame_stats: Vec<FrameStats>,
    /// The warp applied on each frame.
    pub warps: Vec<Warp>,
    /// Frames on which motion compensation fell back to the identity.
    pub motion_failures: u64,
    /// The results file.
    pub results_path: PathBuf,
    /// 3D target points `(frame, track id, xyz)`, when the config locates targets.
    pub points: Vec<(u32, u64, [f64; 3])>,
}

/// Everything an ablation produced.
#[derive(Debug, Clone)]
pub struct AblationResult {
    /// The configs in plan order.
    pub configs: Vec<ConfigEntry>,
    /// Sequence names in plan order.
    pub sequences: Vec<String>,
    /// Jobs, config-major in plan order.
    pub jobs: Vec<JobResult>,
    /// COMBINED evaluation per config (over its evaluated sequences), in config order.
    pub combined: Vec<Option<SequenceEval>>,
}

impl AblationResult {
    /// The jobs of one config.
    pub fn jobs_of<'a>(&'a self, config: &'a str) -> impl Iterator<Item = &'a JobResult> + 'a {
        self.jobs.iter().filter(move |j| j.config == config)
    }
}

fn unique_names(paths: &[PathBuf]) -> Vec<ConfigEntry> {
    let mut out: Vec<ConfigEntry> = Vec::new();
    for p in paths {
        let config = PipelineConfig::from_file(p).map_err(|e| e.to_string());
        let base = match &config {
            Ok(c) => c.name.clone(),
            Err(_) => p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "config".into()),
        };
        let mut name = base.clone();
        let mut k = 2;
        while out.iter().any(|e| e.name == name) {
            name = format!("{base}-{k}");
            k += 1;
        }
        out.push(ConfigEntry {
            name,
            path: p.clone(),
            config,
        });
    }
    out
}

/// Results file of a job.
pub fn results_path(out: &Path, config: &str, sequence: &str) -> PathBuf {
    out.join("results")
        .join(config)
        .join(format!("{sequence}.txt"))
}

fn run_job(plan: &AblationPlan, entry: &ConfigEntry, seq_dir: &Path) -> JobResult {
    let sequence = sequence_name(seq_dir);
    let results = results_path(&plan.out, &entry.name, &sequence);
    let mut job = JobResult {
        config: entry.name.clone(),
        sequence: sequence.clone(),
        sequence_dir: seq_dir.to_path_buf(),
        status: JobStatus::Done,
        eval: None,
        frames: 0,
        timings: StageTimings::default(),
        frame_stats: Vec::new(),
        warps: Vec::new(),
        motion_failures: 0,
        results_path: results.clone(),
        points: Vec::new(),
    };
    let cfg = match &entry.config {
        Ok(c) => c,
        Err(e) => {
            job.status = JobStatus::Failed(e.clone());
            return job;
        }
    };
    if plan.resume && results.is_file() {
        job.status = JobStatus::Reused;
    } else {
        let opts = RunOptions {
            frame_rate: plan.frame_rate,
            keep_warps: true,
        };
        match run_sequence(cfg, seq_dir, &opts) {
            Ok(out) => {
                if let Err(e) = rotrack_io::write_results(&results, &out.tracks) {
                    job.status = JobStatus::Failed(e.to_string());
                    return job;
                }
                job.frames = out.frames;
                job.timings = out.timings;
                job.frame_stats = out.frame_stats;
                job.warps = out.warps;
                job.motion_failures = out.motion_failures;
                job.points = out
                    .tracks
                    .iter()
                    .filter_map(|t| t.point.map(|p| (t.frame, t.id, p.xyz)))
                    .collect();
            }
            Err(e) => {
                tracing::warn!(config = %entry.name, sequence = %sequence, error = %e, "job failed");
                job.status = JobStatus::Failed(e.to_string());
                return job;
            }
        }
    }
    if seq_dir.join("gt").join("gt.txt").is_file() {
        match SequenceInput::read(seq_dir, &results)
            .and_then(|i| evaluate_sequence(&i, BenchmarkChoice::Auto))
        {
            Ok(e) => job.eval = Some(e),
            Err(e) => job.status = JobStatus::Failed(format!("evaluation: {e}")),
        }
    }
    job
}

/// Runs the plan: every config on every sequence, in parallel across jobs. Results files are written
/// as jobs finish; the report is written by [`crate::report::write_report`].
pub fn run_ablation(plan: &AblationPlan) -> Result<AblationResult> {
    std::fs::create_dir_all(&plan.out).map_err(|e| rotrack_core::Error::io(&plan.out, e))?;
    let configs = unique_names(&plan.configs);
    let pairs: Vec<(usize, &PathBuf)> = (0..configs.len())
        .flat_map(|c| plan.sequences.iter().map(move |s| (c, s)))
        .collect();
    let bar = if plan.progress {
        ProgressBar::new(pairs.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} jobs {elapsed_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let jobs: Vec<JobResult> = pairs
        .par_iter()
        .map(|&(c, s)| {
            let j = run_job(plan, &configs[c], s);
            bar.set_message(format!("{} on {}", j.config, j.sequence));
            bar.inc(1);
            j
        })
        .collect();
    bar.finish_and_clear();
    let combined = configs
        .iter()
        .map(|c| {
            let evals: Vec<&SequenceCounts> = jobs
                .iter()
                .filter(|j| j.config == c.name)
                .filter_map(|j| j.eval.as_ref().map(|e| &e.counts))
                .collect();
            (!evals.is_empty()).then(|| SequenceEval::new(COMBINED, SequenceCounts::combine(evals)))
        })
        .collect();
    Ok(AblationResult {
        configs,
        sequences: plan.sequences.iter().map(|s| sequence_name(s)).collect(),
        jobs,
        combined,
    })
}
