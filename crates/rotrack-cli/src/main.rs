//! `rotrack`: run, check, evaluate and benchmark ROTrack pipelines from the command line.
//!
//! Each subcommand lives in its own module under `cmd/` with an `Args` struct and a `run` function.

use clap::{Parser, Subcommand};

mod cmd;

/// ROTrack: multi-object tracking for mobile robots with RGB-D cameras and IMUs.
#[derive(Parser)]
#[command(name = "rotrack", version, about, long_about = None)]
struct Cli {
    /// Log filter (e.g. `info`, `rotrack=debug`); also read from `RUST_LOG`.
    #[arg(long, global = true, default_value = "warn")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List every role and its registered kinds, with their config keys and defaults.
    List(cmd::list::Args),
    /// Run a tracker config on a sequence and write MOTChallenge results.
    Run(cmd::run::Args),
    /// Check a config: kinds registered, fields valid; with --sequence, build every component.
    Check(cmd::check::Args),
    /// Score results against MOTChallenge ground truth: HOTA, CLEAR MOT and IDF1 as TrackEval.
    Eval(cmd::eval::Args),
    /// Generate a synthetic RGB-D + IMU sequence with ground truth from a scenario.
    Sim(cmd::sim::Args),
    /// Simulate the default scenario, run every built tracker variant on it and compare them.
    Demo(cmd::demo::Args),
    /// Run many configs on many sequences; write a report with tables, CSVs and plots.
    #[cfg(feature = "ablation")]
    Ablate(cmd::ablate::Args),
    /// Estimate the IMU-camera time offset, gyro scale and axis signs of a sequence.
    #[cfg(feature = "ablation")]
    Calibrate(cmd::calibrate::Args),
    /// List the known models, or fetch them (cache folders first, then upstream; sha256-checked).
    Models(cmd::models::Args),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let filter = std::env::var("RUST_LOG").unwrap_or_else(|_| cli.log.clone());
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new(filter))
        .with_writer(std::io::stderr)
        .init();
    rotrack::link();
    match cli.command {
        Command::List(a) => cmd::list::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Check(a) => cmd::check::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        #[cfg(feature = "ablation")]
        Command::Ablate(a) => cmd::ablate::run(a),
        #[cfg(feature = "ablation")]
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Models(a) => cmd::models::run(a),
    }
}
