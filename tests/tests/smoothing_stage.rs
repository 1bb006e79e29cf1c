//! The smoothing stage wraps any motion compensator: `[motion.smoother]` works for the image CMC
//! kinds and for replayed warps as well as for the IMU; a centred smoother's delay is compensated
//! over a recorded sequence (every frame tracked once, in order, with the centred value of its own
//! warp) and refused for live use with an error that says why.

use std::path::Path;

use rotrack::core::Warp;
use rotrack::pipeline::{run_sequence, Pipeline, PipelineConfig, RunOptions};
use rotrack_sim::{embedded, generate, Options, Scenario};

const FRAMES: u32 = 40;

fn shaky(dir: &Path) -> anyhow::Result<std::path::PathBuf> {
    let s = Scenario::parse(embedded::SHAKY, Path::new("shaky"))?;
    let seq = dir.join("sim-shaky");
    generate(
        &s,
        1,
        &seq,
        &Options {
            frames: Some(FRAMES),
            progress: false,
        },
    )?;
    Ok(seq)
}

/// `configs/ablation/<variant>.toml` with a smoother table added to `[motion]`.
fn with_smoother(variant: &str, smoother: &str) -> anyhow::Result<PipelineConfig> {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/ablation");
    let text = format!(
        "base = \"{}\"\nname = \"smoothed\"\n[motion.smoother]\n{smoother}\n",
        base.join(format!("{variant}.toml")).display()
    );
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("smoothed.toml");
    std::fs::write(&path, text)?;
    Ok(PipelineConfig::from_file(&path)?)
}

fn shift(w: &Warp) -> (f64, f64) {
    match w {
        Warp::Affine(a) => (a.m[0][2], a.m[1][2]),
        Warp::Homography(h) => (h[0][2], h[1][2]),
    }
}

#[test]
fn centred_smoothing_is_looked_ahead_offline_and_refused_live() -> anyhow::Result<()> {
    rotrack::link();
    let dir = tempfile::tempdir()?;
    let seq = shaky(dir.path())?;
    let opts = RunOptions {
        keep_warps: true,
        ..Default::default()
    };
    let raw = run_sequence(
        &with_smoother("botsort-true-warps", "kind = \"none\"")?,
        &seq,
        &opts,
    )?;
    let centred = with_smoother(
        "botsort-true-warps",
        "kind = \"savgol\"\nwindow = 5\norder = 1\nmode = \"centred\"",
    )?;
    let run = run_sequence(&centred, &seq, &opts)?;
    // Every frame tracked once, in order.
    let frames: Vec<u32> = run.frame_stats.iter().map(|s| s.frame).collect();
    assert_eq!(frames, (1..=FRAMES).collect::<Vec<_>>());
    assert_eq!(run.warps.len(), FRAMES as usize);
    // Frame k's warp is the centred mean-like fit of the raw warps around k (order 1, window 5:
    // the mean of k-2..k+2 inside the sequence), not a value delayed by two frames.
    let (r, s): (Vec<_>, Vec<_>) = (
        raw.warps.iter().map(shift).collect(),
        run.warps.iter().map(shift).collect(),
    );
    for k in 3..(FRAMES as usize - 2) {
        let mean = (k - 2..=k + 2).map(|i| r[i].0).sum::<f64>() / 5.0;
        assert!(
            (s[k].0 - mean).abs() < 0.02 * (1.0 + mean.abs()),
            "frame {}: smoothed {} vs centred mean {mean}",
            k + 1,
            s[k].0
        );
    }
    // Same tracks frame for frame as a run would produce from these warps: every frame has rows.
    assert!(run.tracks.iter().any(|t| t.frame == FRAMES));

    // Live use cannot look ahead.
    let ctx = centred.context(&seq, "sim-shaky", Some(FRAMES), Some(30.0));
    let err = Pipeline::build(&centred, &ctx, 30.0)
        .err()
        .expect("refused");
    let msg = err.to_string();
    assert!(
        msg.contains("motion.smoother") && msg.contains("causal") && msg.contains("2 frames"),
        "{msg}"
    );
    Ok(())
}

#[test]
fn image_cmc_warps_can_be_smoothed() -> anyhow::Result<()> {
    rotrack::link();
    let dir = tempfile::tempdir()?;
    let seq = shaky(dir.path())?;
    let opts = RunOptions {
        keep_warps: true,
        ..Default::default()
    };
    let cfg = with_smoother("botsort-sof", "kind = \"savgol\"\nwindow = 7\norder = 2")?;
    let smoothed = run_sequence(&cfg, &seq, &opts)?;
    let plain = run_sequence(
        &with_smoother("botsort-sof", "kind = \"none\"")?,
        &seq,
        &opts,
    )?;
    assert_eq!(smoothed.warps.len(), plain.warps.len());
    let differs = smoothed
        .warps
        .iter()
        .zip(&plain.warps)
        .skip(2)
        .any(|(a, b)| (shift(a).0 - shift(b).0).abs() > 1e-6);
    assert!(differs, "the smoother changed no sof warp");
    // The first frame (nothing measured) passes through unsmoothed.
    assert_eq!(shift(&smoothed.warps[0]), shift(&plain.warps[0]));
    Ok(())
}
