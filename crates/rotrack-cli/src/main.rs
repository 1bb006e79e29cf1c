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
    }
}
