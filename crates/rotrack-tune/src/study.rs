//! A study: trials proposed in batches, their results recorded one file each, the outputs written
//! at the end.
//!
//! The same [`Study`] drives a local run ([`tune`]: a batch's trials on a rayon pool) and the
//! Python package's Ray driver (its batches' trials as Ray tasks): it proposes batch `b` only
//! after every trial of batch `b - 1` has its result, from those results alone (trial order), so
//! the trials and `trials.csv` do not depend on what ran them or in which order they finished.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Result, TuneError};
use crate::sampler::{propose, Observation, SamplerKind};
use crate::space::{set_key, Space};
use crate::trial::{run_trial, Objective, Rung, TrialResult, TrialSpec, TrialStatus};

/// The version of the trial record format.
pub const RECORD_VERSION: u32 = 1;

/// What to tune.
#[derive(Debug, Clone)]
pub struct TunePlan {
    /// The base config (a TOML file; its `base` chain is resolved).
    pub base: PathBuf,
    /// The search space file ([`crate::space`]).
    pub space: PathBuf,
    /// Sequence folders with ground truth, in the order successive halving adds them.
    pub sequences: Vec<PathBuf>,
    /// Trials to run.
    pub trials: usize,
    /// The output folder.
    pub out: PathBuf,
    /// What is maximised.
    pub objective: Objective,
    /// How trials are proposed.
    pub sampler: SamplerKind,
    /// The seed of every draw.
    pub seed: u64,
    /// Trials proposed together (from the results of earlier batches only).
    pub batch: usize,
    /// TPE: the trials drawn at random before TPE starts (default: 10, at least one batch, at most
    /// half the trials).
    pub startup: Option<usize>,
    /// Successive halving over sequences with this reduction factor (≥ 2): a trial goes on to
    /// more sequences only when it is in the top 1/η of the earlier trials at its rung.
    pub halving: Option<usize>,
    /// Trial 0 is the base config's own values when every one lies in the space (so the best
    /// trial is never worse than the base on the tuning sequences); else it is drawn like the
    /// others.
    pub base_trial: bool,
    /// Reuse the records in `out/trials` that match this study; run the others.
    pub resume: bool,
    /// Trials run at once by [`tune`] (0: one per core).
    pub jobs: usize,
    /// Show a progress bar.
    pub progress: bool,
}

impl TunePlan {
    /// A plan with the defaults: 20 trials, HOTA, TPE, seed 0, batches of 4, no halving.
    pub fn new(base: PathBuf, space: PathBuf, sequences: Vec<PathBuf>, out: PathBuf) -> Self {
        TunePlan {
            base,
            space,
            sequences,
            trials: 20,
            out,
            objective: Objective::Hota,
            sampler: SamplerKind::Tpe,
            seed: 0,
            batch: 4,
            startup: None,
            halving: None,
            base_trial: true,
            resume: false,
            jobs: 0,
            progress: false,
        }
    }
}

/// What a record must match to be reused: everything that decides a trial's values and score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyKey {
    /// SHA-256 of the base config's merged TOML.
    pub base_digest: String,
    /// SHA-256 of the space's canonical text.
    pub space_digest: String,
    /// The sequence folders (canonical) and frame counts.
    pub sequences: Vec<(String, Option<u32>)>,
    /// The objective.
    pub objective: Objective,
    /// The sampler.
    pub sampler: SamplerKind,
    /// The seed.
    pub seed: u64,
    /// The batch size.
    pub batch: usize,
    /// TPE's random start.
    pub startup: usize,
    /// The halving factor.
    pub halving: Option<usize>,
    /// Whether trial 0 is the base config's values.
    pub base_trial: bool,
}

/// One trial's file, `out/trials/<id>.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrialRecord {
    /// [`RECORD_VERSION`].
    pub version: u32,
    /// The study it belongs to.
    pub key: StudyKey,
    /// Its batch.
    pub batch: usize,
    /// Its values.
    pub params: Vec<(String, toml::Value)>,
    /// Its result.
    pub result: TrialResult,
}

/// A running study.
#[derive(Debug)]
pub struct Study {
    /// The plan.
    pub plan: TunePlan,
    /// The space.
    pub space: Space,
    /// The base config, merged.
    pub base_table: toml::Table,
    /// The key records are checked against.
    pub key: StudyKey,
    /// Sequences at each rung (the last is all of them).
    pub rungs: Vec<usize>,
    /// Trial records by id.
    pub records: Vec<Option<TrialRecord>>,
    /// Trials reused from an earlier run.
    pub resumed: usize,
    pending: Vec<TrialSpec>,
    next_batch: usize,
    _lock: rotrack_ablation::lock::OutLock,
}

fn hex_digest(text: &str) -> String {
    rotrack_ablation::manifest::sha256(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The sequences at each rung of successive halving by `eta` over `n` sequences: `n`,
/// `ceil(n / eta)`, ... down to 1, ascending.
pub fn rungs(n: usize, eta: Option<usize>) -> Vec<usize> {
    let mut out = vec![n];
    if let Some(eta) = eta.filter(|&e| e >= 2) {
        let mut c = n;
        while c > 1 {
            c = c.div_ceil(eta);
            out.push(c);
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

impl Study {
    /// Opens a study: reads and checks the base config, the space (against the registry) and the
    /// sequences, locks the output folder, and (without `resume`) removes earlier trial records.
    pub fn open(plan: TunePlan) -> Result<Study> {
        if plan.trials == 0 {
            return Err(TuneError::Study("--trials must be at least 1".into()));
        }
        if plan.batch == 0 {
            return Err(TuneError::Study("--batch must be at least 1".into()));
        }
        if plan.halving.is_some_and(|e| e < 2) {
            return Err(TuneError::Study(
                "--halving is the reduction factor η: at least 2".into(),
            ));
        }
        if plan.sequences.is_empty() {
            return Err(TuneError::Study("no sequences to tune on".into()));
        }
        for s in &plan.sequences {
            let truth = rotrack_io::recording::companion_dir(s);
            if !truth.join("gt").join("gt.txt").is_file() {
                return Err(TuneError::Study(format!(
                    "sequence {}: no ground truth ({} is missing); a study scores every trial against it",
                    s.display(),
                    truth.join("gt").join("gt.txt").display()
                )));
            }
        }
        let base_table = rotrack_pipeline::read_config_table(&plan.base)?;
        let mut space = Space::from_file(&plan.space)?;
        space.check_against(&base_table)?;
        let base_text = toml::to_string(&base_table)
            .map_err(|e| TuneError::Study(format!("{}: {e}", plan.base.display())))?;
        let startup = plan
            .startup
            .unwrap_or_else(|| 10.min(plan.trials / 2).max(plan.batch));
        let key = StudyKey {
            base_digest: hex_digest(&base_text),
            space_digest: hex_digest(&space.canonical()),
            sequences: plan
                .sequences
                .iter()
                .map(|s| {
                    (
                        rotrack_ablation::manifest::sequence_key(s),
                        rotrack_ablation::manifest::sequence_frames(s),
                    )
                })
                .collect(),
            objective: plan.objective,
            sampler: plan.sampler,
            seed: plan.seed,
            batch: plan.batch,
            startup,
            halving: plan.halving,
            base_trial: plan.base_trial,
        };
        let trials_dir = plan.out.join("trials");
        std::fs::create_dir_all(&trials_dir)
            .map_err(|e| rotrack_core::Error::io(&trials_dir, e))?;
        let lock = rotrack_ablation::lock::OutLock::acquire(&plan.out)
            .map_err(|e| TuneError::Study(e.to_string()))?;
        if !plan.resume {
            for e in std::fs::read_dir(&trials_dir)
                .map_err(|e| rotrack_core::Error::io(&trials_dir, e))?
                .flatten()
            {
                let p = e.path();
                if p.extension().is_some_and(|x| x == "json") {
                    std::fs::remove_file(&p).map_err(|e| rotrack_core::Error::io(&p, e))?;
                }
            }
        }
        let rungs = rungs(plan.sequences.len(), plan.halving);
        Ok(Study {
            records: vec![None; plan.trials],
            plan,
            space,
            base_table,
            key,
            rungs,
            resumed: 0,
            pending: Vec::new(),
            next_batch: 0,
            _lock: lock,
        })
    }

    /// The record file of trial `id`.
    pub fn record_path(&self, id: usize) -> PathBuf {
        self.plan.out.join("trials").join(format!("{id:05}.json"))
    }

    /// The whole config of a trial with these values: the merged base with them set, named
    /// `<base name>-trial-<id>`.
    pub fn config_text(&self, name: &str, params: &[(String, toml::Value)]) -> Result<String> {
        let mut t = self.base_table.clone();
        t.remove("description");
        t.insert("name".into(), toml::Value::String(name.into()));
        for (k, v) in params {
            set_key(&mut t, k, v.clone());
        }
        toml::to_string(&t).map_err(|e| TuneError::Study(format!("config of {name}: {e}")))
    }

    /// The sequence folders as a trial spec carries them.
    fn sequence_paths(&self) -> Vec<String> {
        self.plan
            .sequences
            .iter()
            .map(|s| s.display().to_string())
            .collect()
    }

    /// The base config's name.
    pub fn base_name(&self) -> String {
        self.base_table
            .get("name")
            .and_then(|n| n.as_str())
            .map(str::to_string)
            .unwrap_or_else(|| {
                self.plan
                    .base
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "config".into())
            })
    }

    /// The loss a sampler learns from: `-objective` for a complete trial; a pruned one ranks
    /// below every complete one, deeper rungs above shallower ones.
    fn loss(&self, r: &TrialResult) -> Option<f64> {
        match r.status {
            TrialStatus::Complete => r.objective.map(|o| -o),
            TrialStatus::Pruned => r
                .rung_objectives
                .last()
                .map(|o| 1e3 * (self.rungs.len() - r.rung_objectives.len()) as f64 - o),
            TrialStatus::Failed => None,
        }
    }

    /// The thresholds of each rung from the trials before `first` (the top 1/η at each rung go
    /// on; with fewer than η trials there, every trial goes on).
    fn thresholds(&self, first: usize) -> Vec<Rung> {
        let last = self.rungs.len() - 1;
        self.rungs
            .iter()
            .enumerate()
            .map(|(k, &n)| {
                let threshold = match self.plan.halving {
                    Some(eta) if k < last => {
                        let mut at: Vec<f64> = self.records[..first]
                            .iter()
                            .flatten()
                            .filter_map(|r| r.result.rung_objectives.get(k).copied())
                            .collect();
                        if at.len() >= eta {
                            at.sort_by(|a, b| b.total_cmp(a));
                            Some(at[at.len().div_ceil(eta) - 1])
                        } else {
                            None
                        }
                    }
                    _ => None,
                };
                Rung {
                    sequences: n,
                    threshold,
                }
            })
            .collect()
    }

    /// The next batch's trials that have no reusable record, or an empty list when the study is
    /// done. Every trial of the previous batch must have been [told](Self::tell) first.
    pub fn next_batch(&mut self) -> Result<Vec<TrialSpec>> {
        if let Some(p) = self.pending.first() {
            return Err(TuneError::Study(format!(
                "trial {} of batch {} has no result yet: tell every trial of a batch before asking for the next",
                p.id, p.batch
            )));
        }
        loop {
            let b = self.next_batch;
            let first = b * self.plan.batch;
            if first >= self.plan.trials {
                return Ok(Vec::new());
            }
            let end = (first + self.plan.batch).min(self.plan.trials);
            let history: Vec<Observation> = self.records[..first]
                .iter()
                .flatten()
                .filter_map(|r| {
                    self.loss(&r.result).map(|loss| Observation {
                        values: r.params.iter().map(|(_, v)| v.clone()).collect(),
                        loss,
                    })
                })
                .collect();
            let rungs = self.thresholds(first);
            let base = self.base_name();
            let mut specs = Vec::new();
            for id in first..end {
                let base_values: Option<Vec<toml::Value>> = (id == 0 && self.plan.base_trial)
                    .then(|| {
                        self.space
                            .params
                            .iter()
                            .map(|p| p.base.clone().filter(|v| p.admits(v)))
                            .collect()
                    })
                    .flatten();
                let values = match base_values {
                    Some(v) => v,
                    None => propose(
                        &self.space,
                        self.plan.sampler,
                        self.plan.seed,
                        id,
                        self.key.startup,
                        &history,
                    )
                    .map_err(TuneError::Study)?,
                };
                let params: Vec<(String, toml::Value)> = self
                    .space
                    .params
                    .iter()
                    .map(|p| p.key.clone())
                    .zip(values)
                    .collect();
                let spec = TrialSpec {
                    id,
                    batch: b,
                    config: self.config_text(&format!("{base}-trial-{id}"), &params)?,
                    params,
                    sequences: self.sequence_paths(),
                    objective: self.plan.objective,
                    rungs: rungs.clone(),
                };
                if self.plan.resume {
                    if let Some(r) = self.reusable(&spec) {
                        self.records[id] = Some(r);
                        self.resumed += 1;
                        continue;
                    }
                }
                specs.push(spec);
            }
            self.next_batch += 1;
            if !specs.is_empty() {
                self.pending = specs.clone();
                return Ok(specs);
            }
        }
    }

    /// The earlier record of `spec`'s trial, when it is of this study, has the same values and
    /// finished (complete or pruned; a failed trial runs again).
    fn reusable(&self, spec: &TrialSpec) -> Option<TrialRecord> {
        let path = self.record_path(spec.id);
        let text = std::fs::read_to_string(&path).ok()?;
        let r: TrialRecord = match serde_json::from_str(&text) {
            Ok(r) => r,
            Err(e) => {
                tracing::info!(trial = spec.id, error = %e, "trial record unreadable: running it again");
                return None;
            }
        };
        let ok = r.version == RECORD_VERSION
            && r.key == self.key
            && r.params == spec.params
            && r.batch == spec.batch
            && r.result.id == spec.id
            && r.result.status != TrialStatus::Failed;
        if !ok {
            tracing::info!(
                trial = spec.id,
                "trial record of another study: running it again"
            );
        }
        ok.then_some(r)
    }

    /// Records a trial's result (its file written atomically).
    pub fn tell(&mut self, result: TrialResult) -> Result<()> {
        let Some(i) = self.pending.iter().position(|s| s.id == result.id) else {
            return Err(TuneError::Study(format!(
                "trial {} is not awaiting a result",
                result.id
            )));
        };
        let spec = self.pending.remove(i);
        let record = TrialRecord {
            version: RECORD_VERSION,
            key: self.key.clone(),
            batch: spec.batch,
            params: spec.params,
            result,
        };
        let path = self.record_path(spec.id);
        let text = serde_json::to_vec_pretty(&record).map_err(|e| TuneError::Write {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        rotrack_io::write_atomic_bytes(&path, &text)?;
        self.records[spec.id] = Some(record);
        Ok(())
    }

    /// The finished records in trial order.
    pub fn finished(&self) -> impl Iterator<Item = &TrialRecord> {
        self.records.iter().flatten()
    }

    /// The best complete trial (highest objective; the lowest id among equals).
    pub fn best(&self) -> Option<&TrialRecord> {
        self.finished()
            .filter(|r| r.result.status == TrialStatus::Complete)
            .fold(None, |best: Option<&TrialRecord>, r| match best {
                Some(b) if b.result.objective >= r.result.objective => Some(b),
                _ => Some(r),
            })
    }

    /// The base config scored on every sequence (cached in `out/trials/base.json` for `resume`).
    pub fn base_result(&self) -> Result<TrialResult> {
        let path = self.plan.out.join("trials").join("base.json");
        if self.plan.resume {
            if let Some(r) = std::fs::read_to_string(&path)
                .ok()
                .and_then(|t| serde_json::from_str::<TrialRecord>(&t).ok())
                .filter(|r| r.version == RECORD_VERSION && r.key == self.key)
                .filter(|r| r.result.status == TrialStatus::Complete)
            {
                return Ok(r.result);
            }
        }
        let spec = TrialSpec {
            id: usize::MAX,
            batch: 0,
            params: Vec::new(),
            config: self.config_text(&self.base_name(), &[])?,
            sequences: self.sequence_paths(),
            objective: self.plan.objective,
            rungs: vec![Rung {
                sequences: self.plan.sequences.len(),
                threshold: None,
            }],
        };
        let result = run_trial(&spec);
        let record = TrialRecord {
            version: RECORD_VERSION,
            key: self.key.clone(),
            batch: 0,
            params: Vec::new(),
            result: result.clone(),
        };
        if let Ok(text) = serde_json::to_vec_pretty(&record) {
            rotrack_io::write_atomic_bytes(&path, &text)?;
        }
        Ok(result)
    }
}

/// A trial's tuned keys and values, in the space's order.
pub type Params = Vec<(String, toml::Value)>;

/// What a finished study gave.
#[derive(Debug, Clone, Serialize)]
pub struct TuneSummary {
    /// The output folder.
    pub out: PathBuf,
    /// Trials by how they ended.
    pub complete: usize,
    /// Pruned trials.
    pub pruned: usize,
    /// Failed trials.
    pub failed: usize,
    /// Trials reused from an earlier run.
    pub resumed: usize,
    /// The best trial: id, objective, values.
    pub best: Option<(usize, f64, Params)>,
    /// The base config's objective.
    pub base_objective: Option<f64>,
    /// `best.toml`, when a trial completed.
    pub best_toml: Option<PathBuf>,
}

/// Runs a whole study on this machine: each batch's trials on `plan.jobs` threads, a progress bar
/// with the best so far, then the outputs ([`Study::finish`]).
pub fn tune(plan: TunePlan) -> Result<TuneSummary> {
    let mut study = Study::open(plan)?;
    let jobs = if study.plan.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        study.plan.jobs
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| TuneError::Study(format!("thread pool: {e}")))?;
    let bar = if study.plan.progress {
        indicatif::ProgressBar::new(study.plan.trials as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} trials {elapsed_precise} (eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let objective = study.plan.objective.name();
    let mut best: Option<f64> = None;
    loop {
        let specs = study.next_batch()?;
        bar.set_position(study.finished().count() as u64);
        if specs.is_empty() {
            break;
        }
        let results: Vec<TrialResult> = pool.install(|| {
            specs
                .par_iter()
                .map(|s| {
                    let r = run_trial(s);
                    bar.inc(1);
                    r
                })
                .collect()
        });
        // Above the bar on a terminal; to stderr when there is none (a hidden bar prints nothing).
        let say = |line: String| {
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        };
        for (spec, r) in specs.iter().zip(results) {
            if let Some(e) = &r.error {
                say(format!("trial {} failed: {e}", r.id));
            }
            if r.status == TrialStatus::Complete
                && r.objective.is_some_and(|o| best.is_none_or(|b| o > b))
            {
                best = r.objective;
                let values: Vec<String> = spec
                    .params
                    .iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect();
                say(format!(
                    "trial {}: {objective} {:.3} (best so far) {}",
                    r.id,
                    r.objective.unwrap_or(f64::NAN),
                    values.join(" ")
                ));
            }
            study.tell(r)?;
        }
        if let Some(b) = best {
            bar.set_message(format!("best {objective} {b:.3}"));
        }
    }
    bar.finish_and_clear();
    study.finish()
}

/// The path of `to` relative to the folder `from` when both resolve (else `to` as given).
pub fn relative_path(from: &Path, to: &Path) -> PathBuf {
    let (Ok(a), Ok(b)) = (from.canonicalize(), to.canonicalize()) else {
        return to.to_path_buf();
    };
    let a: Vec<_> = a.components().collect();
    let b: Vec<_> = b.components().collect();
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    // Nothing shared but the root: the absolute path reads better than a climb to it.
    if common <= 1 {
        return b.iter().collect();
    }
    let mut out = PathBuf::new();
    for _ in common..a.len() {
        out.push("..");
    }
    for c in &b[common..] {
        out.push(c);
    }
    out
}
