//! `ball-tracker`: tracks balls in a sequence with the `color-blob` detector of this example.
//!
//! ```text
//! cargo run -p rotrack-example-ball-detector -- --config examples/ball-detector/ball.toml --sequence <dir>
//! ```
//! Prints one MOTChallenge row per track and frame (`frame,id,left,top,width,height,score,-1,-1,-1`).

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};

/// Tracks coloured balls in a MOTChallenge-layout sequence.
#[derive(Parser)]
struct Args {
    /// Tracker config naming `kind = "color-blob"` as its detector.
    #[arg(long)]
    config: PathBuf,
    /// Sequence folder (`seqinfo.ini`, `img1/`).
    #[arg(long)]
    sequence: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    // Step 2 of the README: link the plugin (and the built-in ones) so their registrations are kept.
    rotrack_example_ball_detector::link();
    rotrack::link();
    let cfg = PipelineConfig::from_file(&args.config)?;
    let out = run_sequence(&cfg, &args.sequence, &RunOptions::default())
        .with_context(|| format!("tracking {}", args.sequence.display()))?;
    for t in &out.tracks {
        println!("{}", rotrack::io::mot::format_result(t));
    }
    eprintln!("{} frames, {} track rows", out.frames, out.tracks.len());
    Ok(())
}
