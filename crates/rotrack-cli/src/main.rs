//! `rotrack`: run, check, evaluate and benchmark ROTrack pipelines from the command line.
//!
//! Each subcommand lives in its own module under `cmd/` with an `Args` struct and a `run` function.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `println!` that returns a failed write (as a [`StdoutError`]) instead of panicking, so that a
/// closed pipe (`rotrack list | head -1`) ends the command quietly: use it as `outln!(...)?`.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err($crate::StdoutError)
    }};
}

/// `eprintln!` that never panics: with stderr closed there is nowhere to report to, so a failed
/// write is dropped (`eprintln!` would panic and turn an error exit into a crash).
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// `print!` as [`outln!`] is `println!`.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*).map_err($crate::StdoutError)
    }};
}

mod cmd;
mod guard;
mod interrupt;

/// A write to stdout that failed, e.g. because the reader of a pipe has gone.
#[derive(Debug)]
pub struct StdoutError(pub std::io::Error);

impl std::fmt::Display for StdoutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write to stdout: {}", self.0)
    }
}

impl std::error::Error for StdoutError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.0)
    }
}

/// The exit status of a command whose output pipe was closed: 128 + SIGPIPE, what a shell reports
/// for a program the signal ended (the conventional status of `yes | head -1`), so that a script
/// with `pipefail` can tell the command did not finish.
const BROKEN_PIPE_STATUS: u8 = 141;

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
// Parsed once; boxing the node's flags would only obscure them.
#[allow(clippy::large_enum_variant)]
enum Command {
    /// List every role and its registered kinds, with their config keys and defaults.
    List(cmd::list::Args),
    /// Run a tracker config on a sequence and write MOTChallenge results.
    Run(cmd::run::Args),
    /// Draw a run's results over its sequence: annotated PNG frames and an animated GIF.
    Draw(cmd::draw::Args),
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
    /// Search a config's keys for the best HOTA (random or TPE, successive halving over sequences).
    #[cfg(feature = "ablation")]
    Tune(cmd::tune::Args),
    /// Show what a recording or sequence holds: topics, types, counts, rates, image formats, and
    /// what a tracker would read (and what is missing for RMC and 3D points).
    Inspect(cmd::inspect::Args),
    /// Convert a recording or sequence into the folder format, an MCAP or a ROS 1 bag.
    Convert(cmd::convert::Args),
    /// List the known models, or fetch them (cache folders first, then upstream; sha256-checked).
    Models(cmd::models::Args),
    /// The tracker as a ROS 2 node: subscribe to the camera and IMU, publish tracks, 3D points and
    /// markers (`rotrack ros2 play <recording>` publishes a recording for it).
    #[cfg(feature = "ros2")]
    Ros2(cmd::ros2::Args),
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        // The reader went away (`rotrack list | head -1`): stop quietly, as the signal would.
        Err(e)
            if e.downcast_ref::<StdoutError>()
                .is_some_and(|s| s.0.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            ExitCode::from(BROKEN_PIPE_STATUS)
        }
        // Ctrl-C or SIGTERM: the command stopped after writing a complete prefix and said so;
        // the status is 128 + the signal (130, 143).
        Err(e) if e.downcast_ref::<interrupt::Interrupted>().is_some() => {
            errln!("{e}");
            ExitCode::from(interrupt::status())
        }
        // As `fn main() -> anyhow::Result<()>` reports an error.
        Err(e) => {
            errln!("{}", error_report(&e));
            ExitCode::FAILURE
        }
    }
}

/// `Error: <what failed>` and its causes, one line each, leaving out a cause whose text the line
/// above already holds (a file error reads `<path>: <io error>` and its cause is that io error).
fn error_report(e: &anyhow::Error) -> String {
    let mut out = format!("Error: {e}");
    let mut causes: Vec<String> = Vec::new();
    let mut above = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !above.contains(&text) {
            causes.push(text.clone());
        }
        above = text;
    }
    if !causes.is_empty() {
        out.push_str("\n\nCaused by:");
        for c in &causes {
            out.push_str("\n    ");
            out.push_str(c);
        }
    }
    out
}

fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    #[allow(unused_mut)]
    let mut filter = std::env::var("RUST_LOG").unwrap_or_else(|_| cli.log.clone());
    // The node reports what it subscribed to, the camera it found and its counts at info level.
    #[cfg(feature = "ros2")]
    if matches!(cli.command, Command::Ros2(_))
        && std::env::var("RUST_LOG").is_err()
        && cli.log == "warn"
    {
        // ros2-client warns that ROS_DISTRO is unset, which is normal without a ROS install, and
        // RustDDS logs an error when its discovery queue is full at shutdown.
        filter = "warn,rotrack_ros2=info,ros2_client::distributions=error,rustdds::dds::pubsub=off"
            .into();
    }
    // Colours only on a terminal, and never with NO_COLOR set (https://no-color.org).
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr())
        && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new(filter))
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .init();
    rotrack::link();
    match cli.command {
        Command::List(a) => cmd::list::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Check(a) => cmd::check::run(a),
        Command::Draw(a) => cmd::draw::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Demo(a) => cmd::demo::run(a),
        #[cfg(feature = "ablation")]
        Command::Ablate(a) => cmd::ablate::run(a),
        #[cfg(feature = "ablation")]
        Command::Tune(a) => cmd::tune::run(a),
        #[cfg(feature = "ablation")]
        Command::Calibrate(a) => cmd::calibrate::run(a),
        Command::Models(a) => cmd::models::run(a),
        Command::Inspect(a) => cmd::inspect::run(a),
        Command::Convert(a) => cmd::convert::run(a),
        #[cfg(feature = "ros2")]
        Command::Ros2(a) => cmd::ros2::run(a),
    }
}
