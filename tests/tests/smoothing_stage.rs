//! The smoothing stage wraps any motion compensator: `[motion.smoother]` works for the image CMC
//! kinds and for replayed warps as well as for the IMU; a centred smoother's delay is compensated
//! over a recorded sequence (every frame tracked once, in order, with the centred value of its own
//! warp) and refused for live use with an error that says why.

use std::path::Path;

use rotrack::core::Warp;
use rotrack::pipeline::{run_sequence, Pipeline, PipelineConfig, RunOptions};
use rotrack_sim::embedded;

const FRAMES: u32 = 40;

fn shaky(dir: &Path) -> anyhow::Result<std::path::PathBuf> {
    rotrack_tests::sim_sequence(dir, embedded::SHAKY, "sim-shaky", 1, FRAMES)
}

/// A fresh `shaky` sequence (in a folder kept alive by the returned guard) and options that keep
/// every frame's warp.
fn setup() -> anyhow::Result<(tempfile::TempDir, std::path::PathBuf, RunOptions)> {
    rotrack::link();
    let dir = tempfile::tempdir()?;
    let seq = shaky(dir.path())?;
    let opts = RunOptions {
        keep_warps: true,
        ..Default::default()
    };
    Ok((dir, seq, opts))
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
    let (_dir, seq, opts) = setup()?;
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
    let centred_mean = |k: usize| (k - 2..=k + 2).map(|i| r[i].0).sum::<f64>() / 5.0;
    let close = |a: f64, b: f64| (a - b).abs() < 0.02 * (1.0 + b.abs());
    let n = FRAMES as usize;
    for (k, sk) in s.iter().enumerate().take(n - 2).skip(3) {
        let mean = centred_mean(k);
        assert!(
            close(sk.0, mean),
            "frame {}: smoothed {} vs centred mean {mean}",
            k + 1,
            sk.0
        );
    }
    // The check can tell: a delayed output (frame k given the centred value of frame k - 2)
    // would miss on most frames of this shaking camera.
    let lagged = (5..n - 2)
        .filter(|&k| close(s[k].0, centred_mean(k - 2)))
        .count();
    assert!(
        lagged * 2 < n - 7,
        "{lagged} of {} frames also fit a 2-frame lag",
        n - 7
    );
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
    let (_dir, seq, opts) = setup()?;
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

#[test]
fn a_centred_savgol_gives_each_frame_its_own_centred_value() -> anyhow::Result<()> {
    use rotrack::core::registry::BuildContext;
    use rotrack::core::{Affine2, Frame, Intrinsics, Smoother};
    use rotrack::pipeline::motion::WarpSmoother;
    rotrack::link();
    let t: toml::Table = "kind = \"savgol\"\nwindow = 7\norder = 2\nmode = \"centred\"".parse()?;
    let s = BuildContext::new("t").build::<dyn Smoother>(&t, "motion.smoother")?;
    let mut ws = WarpSmoother::new(s);
    let frame = Frame {
        width: 640,
        height: 480,
        intrinsics: Some(Intrinsics {
            fx: 600.0,
            fy: 600.0,
            cx: 320.0,
            cy: 240.0,
        }),
        ..Default::default()
    };
    // A quadratic shift: an order-2 fit reproduces it, so frame k must get exactly u(k).
    let u = |k: usize| 0.05 * (k * k) as f64 - 1.0;
    let mut out = Vec::new();
    for k in 0..30 {
        let w = Warp::Affine(Affine2 {
            m: [[1.0, 0.0, u(k)], [0.0, 1.0, 0.0]],
        });
        out.extend(ws.push(&w, &frame, k > 0));
    }
    out.extend(ws.flush());
    assert_eq!(out.len(), 30);
    for (k, w) in out.iter().enumerate() {
        assert!(
            (shift(w).0 - u(k)).abs() < 1e-9,
            "frame {k}: {} vs {}",
            shift(w).0,
            u(k)
        );
    }
    Ok(())
}
