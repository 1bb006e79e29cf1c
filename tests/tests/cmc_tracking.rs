//! Tracking SYNTH-640 (detections from its det.txt) with image-based camera motion compensation:
//! each of `botsort-ecc`, `botsort-orb` and `botsort-sof` must score HOTA within 1 point of
//! `botsort-replay` (the true warps) and at least half-way from `botsort` (no compensation) to the true warps.

use anyhow::Result;
use rotrack::eval::{evaluate_sequence, BenchmarkChoice, SequenceInput};
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};
use rotrack_testkit::shared_or_skip;
use rotrack_tests::config;

/// HOTA (0..100) and motion failures of a config on the sequence.
fn hota(name: &str, seq: &std::path::Path, out: &std::path::Path) -> Result<(f64, u64)> {
    let cfg = PipelineConfig::from_file(&config(&format!("{name}.toml")))?;
    let run = run_sequence(
        &cfg,
        seq,
        &RunOptions {
            frame_rate: Some(30.0),
            ..Default::default()
        },
    )?;
    let file = out.join(format!("{name}.txt"));
    rotrack::io::write_results(&file, &run.tracks)?;
    let eval = evaluate_sequence(&SequenceInput::read(seq, &file)?, BenchmarkChoice::Auto)?;
    let ms = run.timings.ms_per_frame(run.timings.motion);
    eprintln!(
        "{name}: HOTA {:.3} IDF1 {:.3} MOTA {:.3} IDSW {}, motion {ms:.2} ms/frame, {} motion failures",
        eval.scores.hota, eval.scores.idf1, eval.scores.mota, eval.scores.idsw, run.motion_failures
    );
    Ok((eval.scores.hota, run.motion_failures))
}

#[test]
fn image_cmc_tracks_as_well_as_the_true_warps() -> Result<()> {
    rotrack::link();
    let Some(shared) = shared_or_skip("CMC tracking on SYNTH-640") else {
        return Ok(());
    };
    let seq = shared.join("testdata/synth/SYNTH-640");
    let out = std::env::temp_dir().join(format!("rotrack-cmc-tracking-{}", std::process::id()));
    std::fs::create_dir_all(&out)?;
    let (none, _) = hota("botsort", &seq, &out)?;
    let (truth, _) = hota("botsort-replay", &seq, &out)?;
    // The sequence must make compensation matter, or the comparison below proves nothing.
    assert!(
        truth - none > 2.0,
        "true warps {truth:.3} vs none {none:.3}: SYNTH-640 should reward CMC"
    );
    for kind in ["ecc", "orb", "sof"] {
        let (h, failures) = hota(&format!("botsort-{kind}"), &seq, &out)?;
        assert_eq!(
            failures, 0,
            "{kind}: motion estimation failed on some frames"
        );
        assert!(
            h >= truth - 1.0,
            "{kind}: HOTA {h:.3} more than 1 point below the true warps' {truth:.3}"
        );
        // "Clearly above": at least half-way from no compensation to the true warps.
        assert!(
            h >= none + 0.5 * (truth - none),
            "{kind}: HOTA {h:.3} not clearly above no compensation ({none:.3})"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}
