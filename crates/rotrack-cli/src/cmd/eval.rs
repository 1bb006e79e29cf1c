//! `rotrack eval`: CLEAR, Identity and HOTA of a results folder against MOTChallenge ground truth,
//! with TrackEval's conventions.

use std::path::PathBuf;

use anyhow::{bail, Context};
use rotrack::eval::{evaluate_folder, render, Benchmark, BenchmarkChoice, Format};

/// Output format.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum OutputFormat {
    /// Aligned text table.
    Table,
    /// Comma-separated values.
    Csv,
    /// JSON (sequences, COMBINED, skipped).
    Json,
}

/// Which MOTChallenge preprocessing rules apply.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum BenchmarkArg {
    /// From the data: MOT15 rules unless every gt row has a MOTChallenge class and visibility.
    Auto,
    /// No classes: only gt rows with conf 0 are ignored.
    Mot15,
    /// MOT16/17: distractor classes and the tracker boxes matched to them are removed.
    Mot17,
    /// MOT20: as MOT17, non-MOT vehicles are distractors too.
    Mot20,
}

/// Arguments of `rotrack eval`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder of sequence folders, each with `seqinfo.ini` and `gt/gt.txt`.
    #[arg(long)]
    pub gt: PathBuf,
    /// Folder of results files named `<sequence>.txt`.
    #[arg(long)]
    pub results: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    pub format: OutputFormat,
    /// Preprocessing rules.
    #[arg(long, value_enum, default_value = "auto")]
    pub benchmark: BenchmarkArg,
}

/// Evaluates every sequence that has both ground truth and results, prints one row per sequence
/// and COMBINED to stdout, and lists the skipped sequences on stderr.
pub fn run(args: Args) -> anyhow::Result<()> {
    let benchmark = match args.benchmark {
        BenchmarkArg::Auto => BenchmarkChoice::Auto,
        BenchmarkArg::Mot15 => BenchmarkChoice::Fixed(Benchmark::Mot15),
        BenchmarkArg::Mot17 => BenchmarkChoice::Fixed(Benchmark::Mot17),
        BenchmarkArg::Mot20 => BenchmarkChoice::Fixed(Benchmark::Mot20),
    };
    let report = evaluate_folder(&args.gt, &args.results, benchmark).with_context(|| {
        format!(
            "evaluating {} against {}",
            args.results.display(),
            args.gt.display()
        )
    })?;
    for s in &report.skipped {
        errln!("skipped {}: {}", s.name, s.reason);
    }
    if report.sequences.is_empty() {
        bail!(
            "no sequence in {} has both gt/gt.txt and a results file <sequence>.txt in {}",
            args.gt.display(),
            args.results.display()
        );
    }
    let format = match args.format {
        OutputFormat::Table => Format::Table,
        OutputFormat::Csv => Format::Csv,
        OutputFormat::Json => Format::Json,
    };
    out!("{}", render(&report, format))?;
    if matches!(format, Format::Json) {
        outln!()?;
    }
    Ok(())
}
