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
    /// the sequence's `gt/points.csv` (simulated RGB-D sequences): median, p90, RMSE, the
    /// fractions under 0.1 m and over 0.5 m, and the fraction of depth errors within twice the
    /// point's stated sigma (`dz<=2sd`; `-` for files without `sigma_m`), for all, occluded and
    /// visible targets and by the point's source. With a folder of sequences, a folder holding
    /// `<sequence>.points.csv` files: their records are pooled.
    #[arg(long, value_name = "POINTS_CSV")]
    pub points: Option<PathBuf>,
    /// With `--points`: also write every scored record to this CSV (sequence, frame, track id,
    /// true target id, source, hidden, estimate and truth in metres, error, stated sigma), for
    /// plotting or finding where the errors are.
    #[arg(long, value_name = "CSV", requires = "points")]
    pub point_records: Option<PathBuf>,
    /// With `--points`: also draw the error's distribution by point source, hidden and visible
    /// targets side by side, into this PNG (the share of records within each error up to 1 m;
    /// needs the `ablation` feature, as the default build has).
    #[arg(long, value_name = "PNG", requires = "points")]
    pub point_plot: Option<PathBuf>,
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
    if let Some(points) = &args.points {
        if !one && !points.is_dir() {
            bail!(
                "--points {}: with a folder of sequences, --points is the folder of their \
                 <sequence>.points.csv files",
                points.display()
            );
        }
    }
    refuse_overwriting_inputs(&args)?;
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
        // (sequence folder, results file, points file) of each scored sequence.
        let runs: Vec<(PathBuf, PathBuf, PathBuf)> = if one {
            vec![(seq_dir.clone(), args.results.clone(), points.clone())]
        } else {
            let mut runs = Vec::new();
            for s in &report.sequences {
                let file = points.join(format!("{}.points.csv", s.name));
                if file.is_file() {
                    runs.push((
                        args.gt.join(&s.name),
                        args.results.join(format!("{}.txt", s.name)),
                        file,
                    ));
                } else {
                    errln!("no 3D points for {}: {} is missing", s.name, file.display());
                }
            }
            if runs.is_empty() {
                bail!("no <sequence>.points.csv in {}", points.display());
            }
            runs
        };
        let mut records = Vec::new();
        let mut dump = String::new();
        for (seq, results, file) in &runs {
            let tracks = rotrack_viz::read_run(results, Some(file))
                .with_context(|| format!("reading {}", file.display()))?;
            let gt = read_gt_targets(seq)
                .with_context(|| format!("reading the true points of {}", seq.display()))?;
            let paired = pair_points(&tracks, &gt);
            if args.point_records.is_some() {
                let name = seq.file_name().map_or_else(
                    || seq.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                write_records(&mut dump, &name, &paired);
            }
            records.extend(paired);
        }
        if let Some(path) = &args.point_records {
            let text = format!("{POINT_RECORDS_HEADER}\n{dump}");
            rotrack::io::write_atomic_bytes(path, text.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        let m = point_metrics(&records)?;
        if let Some(png) = &args.point_plot {
            plot_points(png, &records, runs.len())?;
        }
        match format {
            Format::Json => outln!("{}", serde_json::to_string(&m)?)?,
            _ => {
                let what = if one {
                    points.display().to_string()
                } else {
                    format!("{} sequences, pooled", runs.len())
                };
                outln!(
                    "3D points of {what} (each track paired with the gt box it overlaps most, IoU >= {}):",
                    rotrack::eval::gt_points::PAIR_IOU
                )?;
                outln!(
                    "  {:<22} {:>6} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8}",
                    "targets",
                    "pairs",
                    "missing",
                    "median m",
                    "p90 m",
                    "RMSE m",
                    format!("<{} m", m.threshold_m),
                    format!(">{} m", rotrack::eval::GROSS_ERROR_M),
                    "dz<=2sd"
                )?;
                let row = |name: &str, s: &rotrack::eval::PointStats| {
                    format!(
                        "  {:<22} {:>6} {:>8} {:>9.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8}",
                        name,
                        s.count,
                        s.missing,
                        s.median_m,
                        s.p90_m,
                        s.rmse_m,
                        s.frac_under,
                        s.frac_gross,
                        s.within_2sigma
                            .map_or("-".to_string(), |c| format!("{c:.3}"))
                    )
                };
                for (name, s) in [
                    ("all", m.all),
                    ("occluded", m.occluded),
                    ("visible", m.visible),
                ] {
                    outln!("{}", row(name, &s))?;
                }
                outln!("  by point source (occluded: the true point is hidden behind another surface):")?;
                for g in &m.by_source {
                    let name = format!(
                        "{} {}",
                        if g.occluded { "occluded" } else { "visible" },
                        g.source.map_or("(none)", |s| s.name())
                    );
                    outln!("{}", row(&name, &g.stats))?;
                }
            }
        }
    }
    Ok(())
}

/// Refuses `--point-records` and `--point-plot` when either would overwrite what eval reads (the
/// sequences, the results, the points files) or the other; nothing is written then.
fn refuse_overwriting_inputs(args: &Args) -> anyhow::Result<()> {
    use rotrack::core::fs::{files_under, RolePath};
    let mut outputs = Vec::new();
    outputs.extend(
        args.point_records
            .iter()
            .map(|p| RolePath::new("--point-records", p)),
    );
    outputs.extend(
        args.point_plot
            .iter()
            .map(|p| RolePath::new("--point-plot", p)),
    );
    if outputs.is_empty() {
        return Ok(());
    }
    // One sequence, or a folder of them: each sequence's files, named by what they are.
    let seq_dir = rotrack::io::recording::companion_dir(&args.gt);
    let mut inputs = if seq_dir.join("gt/gt.txt").is_file() {
        crate::guard::sequence_inputs(&args.gt)
    } else {
        let mut v = vec![RolePath::new("the sequences", &args.gt)];
        for dir in std::fs::read_dir(&args.gt).into_iter().flatten().flatten() {
            if dir.path().is_dir() {
                v.extend(crate::guard::sequence_inputs(&dir.path()));
            }
        }
        v
    };
    // A folder may hold both the results and the points files (`rotrack run` writes them side
    // by side): each is named by what it is.
    let mut add = |role: &'static str, path: &PathBuf| {
        if path.is_dir() {
            let role_of = |rel: &std::path::Path| {
                let points = rel.to_string_lossy().ends_with(".points.csv");
                if points { "the points" } else { role }.to_string()
            };
            inputs.extend(files_under(path, 1, &role_of));
        } else {
            inputs.push(RolePath::new(role, path));
        }
    };
    add("the results", &args.results);
    if let Some(points) = &args.points {
        add("the points", points);
    }
    crate::guard::check(&inputs, &outputs)
}

/// The header of `--point-records`.
const POINT_RECORDS_HEADER: &str =
    "sequence,frame,id,truth_id,source,hidden,x,y,z,true_x,true_y,true_z,error_m,sigma_m";

/// Appends one CSV row per record (no header) to `out`.
fn write_records(out: &mut String, sequence: &str, records: &[rotrack::eval::PointRecord]) {
    use std::fmt::Write as _;
    for r in records {
        let e = r.estimate;
        let t = r.truth;
        let _ = writeln!(
            out,
            "{sequence},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
            r.frame,
            r.id,
            r.truth_id,
            r.source.map_or("", |s| s.name()),
            u8::from(r.occluded),
            e[0],
            e[1],
            e[2],
            t[0],
            t[1],
            t[2],
            rotrack::eval::point_distance(r),
            r.sigma_m
        );
    }
}

/// `--point-plot`: the error distribution by source ([`rotrack_ablation::point_plot`]).
#[cfg(feature = "ablation")]
fn plot_points(
    png: &std::path::Path,
    records: &[rotrack::eval::PointRecord],
    sequences: usize,
) -> anyhow::Result<()> {
    let title = format!("3D point error by source ({sequences} sequences)");
    rotrack_ablation::point_plot::write_point_plot(png, &title, records)
        .with_context(|| format!("drawing {}", png.display()))?;
    errln!("wrote {}", png.display());
    Ok(())
}

/// `--point-plot` in a build without plots: an error that says so.
#[cfg(not(feature = "ablation"))]
fn plot_points(
    png: &std::path::Path,
    _records: &[rotrack::eval::PointRecord],
    _sequences: usize,
) -> anyhow::Result<()> {
    anyhow::bail!(
        "--point-plot {}: this build has no plots (build rotrack-cli with the `ablation` feature)",
        png.display()
    )
}
