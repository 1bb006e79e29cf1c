//! `rotrack ablate`: every config on every sequence, evaluated, with a report folder.

use std::path::{Path, PathBuf};

use anyhow::Context;
use rotrack_ablation::report::write_report;
use rotrack_ablation::{run_ablation, AblationPlan, JobStatus};

/// Arguments of `rotrack ablate`.
#[derive(clap::Args)]
pub struct Args {
    /// Tracker configs (TOML); a folder stands for every `*.toml` in it.
    #[arg(long, num_args = 1.., required = true)]
    pub configs: Vec<PathBuf>,
    /// Sequence folders; a folder without `seqinfo.ini` stands for every sequence folder in it.
    #[arg(long, num_args = 1.., required = true)]
    pub sequences: Vec<PathBuf>,
    /// The report folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Override every sequence's frame rate.
    #[arg(long)]
    pub frame_rate: Option<f64>,
    /// Reuse results already in `<out>/results` (after an interrupted run).
    #[arg(long)]
    pub resume: bool,
}

fn expand(paths: &[PathBuf], is_item: impl Fn(&Path) -> bool) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if is_item(p) {
            out.push(p.clone());
        } else if p.is_dir() {
            let mut items: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("reading {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|q| is_item(q))
                .collect();
            items.sort();
            anyhow::ensure!(!items.is_empty(), "{} holds nothing usable", p.display());
            out.extend(items);
        } else {
            anyhow::bail!("{} does not exist", p.display());
        }
    }
    Ok(out)
}

/// Runs the ablation and writes the report.
pub fn run(args: Args) -> anyhow::Result<()> {
    let configs = expand(&args.configs, |p| {
        p.is_file() && p.extension().is_some_and(|e| e == "toml")
    })?;
    let sequences = expand(&args.sequences, |p| p.join("seqinfo.ini").is_file())?;
    let plan = AblationPlan {
        configs,
        sequences,
        out: args.out.clone(),
        frame_rate: args.frame_rate,
        resume: args.resume,
        progress: true,
    };
    eprintln!(
        "running {} configs on {} sequences",
        plan.configs.len(),
        plan.sequences.len()
    );
    let result = run_ablation(&plan)?;
    let report = write_report(&result, &args.out)?;
    for j in &result.jobs {
        if let JobStatus::Failed(e) = &j.status {
            eprintln!("failed: {} on {}: {e}", j.config, j.sequence);
        }
    }
    outln!(
        "{:<24} {:>7} {:>7} {:>7} {:>6}",
        "variant",
        "HOTA",
        "IDF1",
        "MOTA",
        "IDSW"
    )?;
    for (c, e) in result.configs.iter().zip(&result.combined) {
        match e {
            Some(e) => outln!(
                "{:<24} {:>7.2} {:>7.2} {:>7.2} {:>6}",
                c.name,
                e.scores.hota,
                e.scores.idf1,
                e.scores.mota,
                e.scores.idsw
            )?,
            None => outln!(
                "{:<24} {:>7}",
                c.name,
                if c.config.is_err() { "failed" } else { "n/a" }
            )?,
        }
    }
    outln!("report: {}", report.display())?;
    Ok(())
}
