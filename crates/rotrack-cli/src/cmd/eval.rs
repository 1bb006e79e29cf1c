//! `rotrack eval`: CLEAR, Identity and HOTA of a results folder against MOTChallenge ground truth,
//! with TrackEval's conventions.

use std::path::PathBuf;

use anyhow::{bail, Context};
use rotrack::eval::{
    evaluate_folder, evaluate_one, pair_points, point_metrics, read_gt_targets, render, Benchmark,
    BenchmarkChoice, Format,
};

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
    /// Folder of sequence folders, each with `seqinfo.ini` and `gt/gt.txt`; or one sequence (a
    /// folder with `gt/gt.txt`, or a recording whose companion folder has it) with `--results` a
    /// file.
    #[arg(long)]
    pub gt: PathBuf,
    /// Folder of results files named `<sequence>.txt`; or one results file for one sequence.
    #[arg(long)]
    pub results: PathBuf,
    /// Also score the 3D target points of this file (`rotrack run`'s `<out>.points.csv`) against
    /// the sequence's `gt/points.csv` (simulated RGB-D sequences): median, RMSE and the fraction
    /// under 0.3 m, for all, occluded and visible targets. Needs one sequence and one results file.
    #[arg(long, value_name = "POINTS_CSV")]
    pub points: Option<PathBuf>,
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
    // One sequence: a folder with gt/gt.txt (or a recording beside its companion folder).
    let seq_dir = rotrack::io::recording::companion_dir(&args.gt);
    let one = seq_dir.join("gt/gt.txt").is_file();
    if one && !args.results.is_file() {
        bail!(
            "{} is one sequence (it has gt/gt.txt): --results must be its results file, and {} is not a file",
            args.gt.display(),
            args.results.display()
        );
    }
    if !one && args.results.is_file() {
        bail!(
            "--results {} is one file: --gt must be its sequence (a folder with gt/gt.txt), and {} has no gt/gt.txt",
            args.results.display(),
            seq_dir.display()
        );
    }
    if args.points.is_some() && !one {
        bail!("--points scores one sequence: give --gt <sequence> and --results <file>");
    }
    let report = if one {
        evaluate_one(&seq_dir, &args.results, benchmark)
    } else {
        evaluate_folder(&args.gt, &args.results, benchmark)
    }
    .with_context(|| {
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
    if let Some(points) = &args.points {
        let tracks = rotrack_viz::read_run(&args.results, Some(points))
            .with_context(|| format!("reading {}", points.display()))?;
        let gt = read_gt_targets(&seq_dir)
            .with_context(|| format!("reading the true points of {}", seq_dir.display()))?;
        let m = point_metrics(&pair_points(&tracks, &gt))?;
        match format {
            Format::Json => outln!("{}", serde_json::to_string(&m)?)?,
            _ => {
                outln!(
                    "3D points of {} (each track paired with the gt box it overlaps most, IoU >= {}):",
                    points.display(),
                    rotrack::eval::gt_points::PAIR_IOU
                )?;
                outln!(
                    "  {:<9} {:>6} {:>8} {:>10} {:>8} {:>8}",
                    "targets",
                    "pairs",
                    "missing",
                    "median m",
                    "RMSE m",
                    format!("<{} m", m.threshold_m)
                )?;
                for (name, s) in [
                    ("all", m.all),
                    ("occluded", m.occluded),
                    ("visible", m.visible),
                ] {
                    outln!(
                        "  {:<9} {:>6} {:>8} {:>10.3} {:>8.3} {:>8.3}",
                        name,
                        s.count,
                        s.missing,
                        s.median_m,
                        s.rmse_m,
                        s.frac_under
                    )?;
                }
            }
        }
    }
    Ok(())
}
