//! # rotrack-py
//!
//! The Python bindings of ROTrack (PyO3 + maturin): the extension module `rotrack._rotrack` of the
//! Python package `rotrack` (`python/rotrack`). It offers the streaming tracker
//! ([`tracker::Tracker`], on [`rotrack::LiveTracker`]) with numpy arrays in boxmot's layout, the
//! evaluation of a results folder (`rotrack eval`), the simulator (`rotrack sim`) and the list of
//! registered components (`rotrack list`), all through the library functions the CLI uses; and
//! what the distributed drivers of `rotrack.tune` and `rotrack.ablate` call ([`distributed`]:
//! a tuning study driven from Python, one trial or one ablation job per Ray task).
//!
//! Build the wheel with `maturin build -m crates/rotrack-py/Cargo.toml` (pyproject.toml turns on
//! the `extension-module` feature); `scripts/test-python.sh` builds it into a virtual environment
//! and runs the pytest suite in `tests/`.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

mod convert;
mod distributed;
mod errors;
mod tracker;

use errors::{to_py, RotrackError};

/// `evaluate(gt_dir, results_dir, benchmark="auto") -> dict`: CLEAR, Identity and HOTA of every
/// sequence of `gt_dir` that has a results file `<sequence>.txt` in `results_dir`, and COMBINED;
/// the same data as `rotrack eval --format json`.
#[pyfunction]
#[pyo3(signature = (gt_dir, results_dir, benchmark = "auto"))]
fn evaluate<'py>(
    py: Python<'py>,
    gt_dir: PathBuf,
    results_dir: PathBuf,
    benchmark: &str,
) -> PyResult<Bound<'py, PyAny>> {
    use rotrack::eval::{evaluate_folder, render, Benchmark, BenchmarkChoice, Format};
    let choice = match benchmark {
        "auto" => BenchmarkChoice::Auto,
        "mot15" => BenchmarkChoice::Fixed(Benchmark::Mot15),
        "mot17" => BenchmarkChoice::Fixed(Benchmark::Mot17),
        "mot20" => BenchmarkChoice::Fixed(Benchmark::Mot20),
        other => {
            return Err(PyValueError::new_err(format!(
                "benchmark `{other}` is not one of auto, mot15, mot17, mot20"
            )))
        }
    };
    let report = py
        .detach(|| evaluate_folder(&gt_dir, &results_dir, choice))
        .map_err(to_py)?;
    if report.sequences.is_empty() {
        return Err(RotrackError::new_err(format!(
            "no sequence in {} has both gt/gt.txt and a results file <sequence>.txt in {}",
            gt_dir.display(),
            results_dir.display()
        )));
    }
    // The CLI's JSON, parsed by Python: the dict holds exactly what `rotrack eval` prints.
    let text = render(&report, Format::Json);
    py.import("json")?.call_method1("loads", (text,))
}

/// `simulate(scenario, seed=1, out=..., frames=None) -> dict`: generates a synthetic RGB-D + IMU
/// sequence with ground truth (`rotrack sim`) and returns its summary.
#[pyfunction]
#[pyo3(signature = (scenario, seed = 1, out = None, frames = None))]
fn simulate<'py>(
    py: Python<'py>,
    scenario: &str,
    seed: u64,
    out: Option<PathBuf>,
    frames: Option<u32>,
) -> PyResult<Bound<'py, PyDict>> {
    let out =
        out.ok_or_else(|| PyValueError::new_err("simulate needs `out`, the sequence folder"))?;
    let scenario_arg = scenario.to_string();
    let summary = py
        .detach(|| {
            let s = rotrack_sim::load_scenario(&scenario_arg)?;
            let opts = rotrack_sim::Options {
                frames,
                progress: false,
            };
            rotrack_sim::generate(&s, seed, &out, &opts)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("dir", summary.dir.display().to_string())?;
    d.set_item("frames", summary.frames)?;
    d.set_item("seconds", summary.seconds)?;
    d.set_item("gt_boxes", summary.gt_boxes)?;
    d.set_item("mean_visibility", summary.mean_visibility)?;
    d.set_item("detections", summary.detections)?;
    d.set_item("imu_samples", summary.imu_samples)?;
    Ok(d)
}

/// `components() -> list[dict]`: every registered component (what `rotrack list` prints), each
/// `{"role", "kind", "summary", "defaults"}` with the config keys and their default values.
#[pyfunction]
fn components<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for f in rotrack::core::registry::factories() {
        let d = PyDict::new(py);
        d.set_item("role", f.role)?;
        d.set_item("kind", f.kind)?;
        d.set_item("summary", f.summary)?;
        let defaults = (f.defaults)();
        d.set_item("defaults", convert::toml_table(py, &defaults)?)?;
        // What `rotrack list` states after each key: its range, or a string option's choices.
        let ranges = PyDict::new(py);
        for (k, v) in &defaults {
            if let Some(r) = rotrack::core::options::rule_for(f.ranges, k) {
                ranges.set_item(k, r.range.describe())?;
            } else if let Some(c) = v
                .is_str()
                .then(|| rotrack::core::registry::string_choices(f, &defaults, k))
                .flatten()
            {
                ranges.set_item(k, format!("one of {}", c.join(" | ")))?;
            }
        }
        for r in f.ranges.iter().filter(|r| !defaults.contains_key(r.key)) {
            ranges.set_item(r.key, r.range.describe())?;
        }
        d.set_item("ranges", ranges)?;
        list.append(d)?;
    }
    Ok(list)
}

/// The extension module `rotrack._rotrack`.
#[pymodule]
fn _rotrack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    rotrack::link();
    m.add("RotrackError", m.py().get_type::<RotrackError>())?;
    m.add_class::<tracker::Tracker>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(components, m)?)?;
    m.add_class::<distributed::TuneStudy>()?;
    m.add_function(wrap_pyfunction!(distributed::tune_trial, m)?)?;
    m.add_function(wrap_pyfunction!(distributed::tune, m)?)?;
    m.add_function(wrap_pyfunction!(distributed::ablation_job, m)?)?;
    m.add_function(wrap_pyfunction!(distributed::ablation_report, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
