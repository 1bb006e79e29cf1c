//! The `shaky` scenario really exercises motion compensation: with the same simulated detections,
//! BoT-SORT with the true warps (`replay` of `gt/warps.txt`) beats BoT-SORT without compensation by
//! a clear HOTA margin.

use std::path::Path;

use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_eval::{evaluate_sequence, BenchmarkChoice, SequenceInput};
use rotrack_sim::{embedded, generate, Options, Scenario};

const BASE: &str = r#"
[detector]
kind = "motfile"
path = "{sequence_dir}/det/det.txt"

[associator]
kind = "byte"
high_thresh = 0.6
low_thresh = 0.1
match_thresh = 0.8
fuse_score = true

[tracker]
new_track_thresh = 0.7
track_buffer = 30
"#;

fn hota(seq: &Path, motion: &str, name: &str) -> anyhow::Result<f64> {
    let cfg = PipelineConfig::from_str(&format!("{BASE}{motion}"), name)?;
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
    let none = hota(&seq, "", "none")?;
    let replay = hota(
        &seq,
        "[motion]\nkind = \"replay\"\npath = \"{sequence_dir}/gt/warps.txt\"\n",
        "replay",
    )?;
    eprintln!("shaky seed 1, 300 frames: HOTA none {none:.1}, true warps {replay:.1}");
    // Measured 33.9 vs 43.8 (seed 1); demand at least 5 HOTA points.
    assert!(
        replay > none + 5.0,
        "true warps {replay:.1} vs none {none:.1}"
    );
    Ok(())
}
