//! What the Python package's distributed drivers (`rotrack.tune.ray`, `rotrack.ablate.ray`) call:
//! a study that proposes batches and takes results ([`TuneStudy`]), one trial as a pure function
//! of its JSON spec ([`tune_trial`]), one ablation job ([`ablation_job`]) and the ablation report
//! from the jobs' files ([`ablation_report`]). Specs and results cross as JSON text, so a Ray
//! task sends a string and returns one.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::RotrackError;

fn tune_err(e: rotrack_tune::TuneError) -> PyErr {
    RotrackError::new_err(e.to_string())
}

/// `value` as a JSON string (a serialisation failure is a `RotrackError`).
fn to_json(value: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| RotrackError::new_err(e.to_string()))
}

/// `value` as the Python object `json.loads` makes of its JSON.
fn to_py<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (to_json(value)?,))
}

/// `TuneStudy(config, space, sequences, out, trials=20, objective="HOTA", sampler="tpe", seed=0,
/// batch=4, startup=None, halving=None, resume=False, base_trial=True)`: the study `rotrack tune` runs, driven from
/// Python. `next_batch()` gives the next batch's trial specs (JSON strings; empty when done),
/// `tell(result)` records a result of `tune_trial`, `finish()` writes `trials.csv`, `best.toml`
/// and `report.md` and returns the summary. The trials are those of `rotrack tune` with the same
/// arguments, whatever runs them.
#[pyclass(module = "rotrack._rotrack")]
pub struct TuneStudy {
    study: rotrack_tune::Study,
}

#[pymethods]
impl TuneStudy {
    #[new]
    #[pyo3(signature = (config, space, sequences, out, trials = 20, objective = "HOTA", sampler = "tpe", seed = 0, batch = 4, startup = None, halving = None, resume = false, base_trial = true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        config: PathBuf,
        space: PathBuf,
        sequences: Vec<PathBuf>,
        out: PathBuf,
        trials: usize,
        objective: &str,
        sampler: &str,
        seed: u64,
        batch: usize,
        startup: Option<usize>,
        halving: Option<usize>,
        resume: bool,
        base_trial: bool,
    ) -> PyResult<Self> {
        let plan = tune_plan(
            rotrack_tune::TunePlan::new(config, space, sequences, out),
            trials,
            objective,
            sampler,
            seed,
            batch,
            startup,
            halving,
            resume,
            base_trial,
        )?;
        let study = py
            .detach(|| rotrack_tune::Study::open(plan))
            .map_err(tune_err)?;
        Ok(TuneStudy { study })
    }

    /// The next batch's trial specs as JSON strings (empty when the study is done).
    fn next_batch(&mut self) -> PyResult<Vec<String>> {
        let specs = self.study.next_batch().map_err(tune_err)?;
        specs.iter().map(to_json).collect()
    }

    /// Records a trial result (the JSON string `tune_trial` returned).
    fn tell(&mut self, result: &str) -> PyResult<()> {
        let r: rotrack_tune::TrialResult = serde_json::from_str(result)
            .map_err(|e| PyValueError::new_err(format!("not a trial result: {e}")))?;
        self.study.tell(r).map_err(tune_err)
    }

    /// Trials reused from an earlier run (`resume`).
    #[getter]
    fn resumed(&self) -> usize {
        self.study.resumed
    }

    /// Writes the outputs and returns the summary (a dict: counts, best trial, base objective).
    fn finish<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let study = &self.study;
        let s = py.detach(|| study.finish()).map_err(tune_err)?;
        to_py(py, &s)
    }
}

/// `plan` with the Python arguments of `TuneStudy` and `tune` (the study creates `out`).
#[allow(clippy::too_many_arguments)]
fn tune_plan(
    mut plan: rotrack_tune::TunePlan,
    trials: usize,
    objective: &str,
    sampler: &str,
    seed: u64,
    batch: usize,
    startup: Option<usize>,
    halving: Option<usize>,
    resume: bool,
    base_trial: bool,
) -> PyResult<rotrack_tune::TunePlan> {
    plan.trials = trials;
    plan.objective = objective.parse().map_err(PyValueError::new_err)?;
    plan.sampler = sampler.parse().map_err(PyValueError::new_err)?;
    plan.seed = seed;
    plan.batch = batch;
    plan.startup = startup;
    plan.halving = halving;
    plan.resume = resume;
    plan.base_trial = base_trial;
    Ok(plan)
}

/// `tune_trial(spec) -> str`: runs one trial (a JSON spec from `TuneStudy.next_batch`) on this
/// machine and returns its result as JSON; a failure is a result with its error, not an exception.
#[pyfunction]
pub fn tune_trial(py: Python<'_>, spec: &str) -> PyResult<String> {
    let spec: rotrack_tune::TrialSpec = serde_json::from_str(spec)
        .map_err(|e| PyValueError::new_err(format!("not a trial spec: {e}")))?;
    let result = py.detach(|| rotrack_tune::run_trial(&spec));
    to_json(&result)
}

/// `tune(config, space, sequences, out, trials=20, objective="HOTA", sampler="tpe", seed=0,
/// batch=4, startup=None, halving=None, resume=False, jobs=0, base_trial=True) -> dict`: `rotrack tune` on this
/// machine.
#[pyfunction]
#[pyo3(signature = (config, space, sequences, out, trials = 20, objective = "HOTA", sampler = "tpe", seed = 0, batch = 4, startup = None, halving = None, resume = false, jobs = 0, base_trial = true))]
#[allow(clippy::too_many_arguments)]
pub fn tune<'py>(
    py: Python<'py>,
    config: PathBuf,
    space: PathBuf,
    sequences: Vec<PathBuf>,
    out: PathBuf,
    trials: usize,
    objective: &str,
    sampler: &str,
    seed: u64,
    batch: usize,
    startup: Option<usize>,
    halving: Option<usize>,
    resume: bool,
    jobs: usize,
    base_trial: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let mut plan = tune_plan(
        rotrack_tune::TunePlan::new(config, space, sequences, out),
        trials,
        objective,
        sampler,
        seed,
        batch,
        startup,
        halving,
        resume,
        base_trial,
    )?;
    plan.jobs = jobs;
    let s = py.detach(|| rotrack_tune::tune(plan)).map_err(tune_err)?;
    to_py(py, &s)
}

fn plan(
    configs: Vec<PathBuf>,
    sequences: Vec<PathBuf>,
    out: PathBuf,
    frame_rate: Option<f64>,
) -> rotrack_ablation::AblationPlan {
    rotrack_ablation::AblationPlan {
        configs,
        sequences,
        out,
        frame_rate,
        ..Default::default()
    }
}

/// `ablation_job(configs, index, sequence, out, frame_rate=None) -> dict`: runs config `index`
/// of `configs` on `sequence` and writes its results and manifest under `out/results`, as
/// `rotrack ablate` does for that job; returns `{"config", "sequence", "status", "error"}`.
#[pyfunction]
#[pyo3(signature = (configs, index, sequence, out, frame_rate = None))]
pub fn ablation_job<'py>(
    py: Python<'py>,
    configs: Vec<PathBuf>,
    index: usize,
    sequence: PathBuf,
    out: PathBuf,
    frame_rate: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let p = plan(configs, Vec::new(), out, frame_rate);
    let j = py
        .detach(|| {
            if !sequence.exists() {
                return Err(format!(
                    "sequence {} does not exist on this machine ({})",
                    sequence.display(),
                    rotrack_tune::trial::host_name()
                ));
            }
            rotrack_ablation::run_one_job(&p, index, &sequence).map_err(|e| e.to_string())
        })
        .map_err(RotrackError::new_err)?;
    let (status, error) = match &j.status {
        rotrack_ablation::JobStatus::Failed(e) => ("failed", Some(e.clone())),
        _ => ("done", None),
    };
    let v = serde_json::json!({
        "config": j.config,
        "sequence": j.sequence,
        "status": status,
        "error": error,
    });
    to_py(py, &v)
}

/// `ablation_report(configs, sequences, out, failures={}, frame_rate=None) -> str`: the report of
/// an ablation whose jobs ran elsewhere (`ablation_job`): every job's results are reused from its
/// manifest; a job that failed on a worker (`failures`: `"<index>|<sequence>"` → its error) is
/// reported as failed with that error. Returns the path of `report.md`.
#[pyfunction]
#[pyo3(signature = (configs, sequences, out, failures = HashMap::new(), frame_rate = None))]
pub fn ablation_report(
    py: Python<'_>,
    configs: Vec<PathBuf>,
    sequences: Vec<PathBuf>,
    out: PathBuf,
    failures: HashMap<String, String>,
    frame_rate: Option<f64>,
) -> PyResult<String> {
    let mut p = plan(configs.clone(), sequences, out.clone(), frame_rate);
    p.resume = true;
    let report = py
        .detach(|| -> Result<PathBuf, String> {
            // Only a job without a finished manifest gets here: it failed on its worker.
            let runner = |cfg: &rotrack::pipeline::PipelineConfig,
                          seq: &Path,
                          _: &rotrack::pipeline::RunOptions| {
                let index = configs
                    .iter()
                    .position(|c| c.display().to_string() == cfg.source)
                    .map(|i| i.to_string())
                    .unwrap_or_default();
                let why = failures
                    .get(&format!("{index}|{}", seq.display()))
                    .cloned()
                    .unwrap_or_else(|| "the job has no finished results (it did not run)".into());
                Err(rotrack::core::Error::Component {
                    component: "worker".into(),
                    message: why,
                })
            };
            let mut result =
                rotrack_ablation::run_ablation_with(&p, &runner).map_err(|e| e.to_string())?;
            // The reused jobs ran for this report (on the workers): they are "ok", as in a local run.
            for j in &mut result.jobs {
                if j.status == rotrack_ablation::JobStatus::Reused {
                    j.status = rotrack_ablation::JobStatus::Done;
                }
            }
            rotrack_ablation::report::write_report(&result, &out).map_err(|e| e.to_string())
        })
        .map_err(RotrackError::new_err)?;
    Ok(report.display().to_string())
}
