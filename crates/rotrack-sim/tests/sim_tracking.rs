//! The `shaky` scenario really exercises motion compensation: with the same simulated detections,
//! BoT-SORT with the true warps (`configs/ablation/botsort-true-warps.toml`: `replay` of
//! `gt/warps.txt`) beats BoT-SORT without compensation (`configs/ablation/botsort.toml`) by a clear
//! HOTA margin.

use std::path::Path;

use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_eval::{evaluate_sequence, BenchmarkChoice, SequenceInput};
use rotrack_sim::{embedded, generate, Options, Scenario};

/// `configs/ablation/<name>.toml` (BoT-SORT as `rotrack demo` and `rotrack ablate` run it).
fn config(name: &str) -> anyhow::Result<PipelineConfig> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/ablation")
        .join(format!("{name}.toml"));
    Ok(PipelineConfig::from_file(&path)?)
}

fn hota(seq: &Path, name: &str) -> anyhow::Result<f64> {
    let cfg = config(name)?;
    let run = run_sequence(&cfg, seq, &RunOptions::default())?;
    let file = seq.join(format!("{name}.txt"));
    rotrack::io::write_results(&file, &run.tracks)?;
    let input = SequenceInput::read(seq, &file)?;
    Ok(evaluate_sequence(&input, BenchmarkChoice::Auto)?
        .scores
        .hota)
}

#[test]
fn true_warps_beat_no_compensation_on_shaky() -> anyhow::Result<()> {
    rotrack::link();
    let s = Scenario::parse(embedded::SHAKY, Path::new("shaky"))?;
    let dir = tempfile::tempdir()?;
    let seq = dir.path().join("sim-shaky");
    generate(
        &s,
        1,
        &seq,
        &Options {
            frames: Some(300),
            progress: false,
        },
    )?;
    let none = hota(&seq, "botsort")?;
    let replay = hota(&seq, "botsort-true-warps")?;
    eprintln!("shaky seed 1, 300 frames: HOTA none {none:.1}, true warps {replay:.1}");
    // Measured 34.3 vs 44.1 (seed 1); demand at least 5 HOTA points.
    assert!(
        replay > none + 5.0,
        "true warps {replay:.1} vs none {none:.1}"
    );
    Ok(())
}
