//! `rotrack ablate`: every config on every sequence, evaluated, with a report folder.

use std::path::{Path, PathBuf};

use anyhow::Context;
use rotrack::core::fs::RolePath;
use rotrack_ablation::figures::ReportOptions;
use rotrack_ablation::lock::{OutLock, LOCK_FILE};
use rotrack_ablation::report::write_report_with;
use rotrack_ablation::{run_ablation, AblationPlan, JobStatus};

/// Arguments of `rotrack ablate`.
#[derive(clap::Args)]
pub struct Args {
    /// Tracker configs (TOML); a folder stands for every `*.toml` in it.
    #[arg(long, num_args = 1.., required = true)]
    pub configs: Vec<PathBuf>,
    /// Sequences: folders (MOTChallenge, RGB-D + IMU, EuRoC, TUM) or recordings (`.mcap`, `.bag`); a
    /// folder that is none of these stands for every sequence in it.
    #[arg(long, num_args = 1.., required = true)]
    pub sequences: Vec<PathBuf>,
    /// The report folder (created with its missing parents). While the run writes there it holds
    /// the lock file `.rotrack-ablate.lock` in it, so a second run on the same folder is refused
    /// (a lock left by a run that was killed is taken over, with a warning). No report file may be
    /// an input (a config, its base chain, a sequence file).
    #[arg(long)]
    pub out: PathBuf,
    /// Override every sequence's frame rate.
    #[arg(long)]
    pub frame_rate: Option<f64>,
    /// Reuse results already in `<out>/results` (after an interrupted run) whose manifest matches the
    /// current config and sequence and whose results file is complete; other jobs run again, with a
    /// line saying why.
    #[arg(long)]
    pub resume: bool,
    /// Compare every motion source's warps with this variant's in the report (default: the true
    /// warps when a sequence has them, else the first sparse-flow, ORB, ECC, replay or IMU variant).
    #[arg(long, value_name = "VARIANT")]
    pub motion_reference: Option<String>,
    /// Also write each job as a Foxglove MCAP, `<out>/viz/<config>/<sequence>.mcap` (colour
    /// frames, 2D annotations, 3D points, warps; see `rotrack run --viz`).
    #[arg(long)]
    pub viz: bool,
}

/// Refuses a report whose files would replace an input: the report's fixed files and plots, and the
/// files already in its `results/` and `viz/` (which a job rewrites), against the configs with their
/// base chains and every sequence's files.
fn check_outputs(configs: &[PathBuf], sequences: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let mut inputs = Vec::new();
    for c in configs {
        inputs.extend(crate::guard::config_inputs(c));
    }
    for s in sequences {
        inputs.extend(crate::guard::sequence_inputs(s));
    }
    let mut outputs: Vec<RolePath> = [
        "report.md",
        "metrics.csv",
        "timing.csv",
        "frames.csv",
        "points.csv",
        LOCK_FILE,
    ]
    .iter()
    .map(|n| RolePath::new("--out report file", out.join(n)))
    .collect();
    for p in crate::guard::existing_in(out, |n| n.ends_with(".png")) {
        outputs.push(RolePath::new("--out report plot", p));
    }
    for sub in ["results", "viz"] {
        outputs.extend(rotrack::core::fs::files_under(&out.join(sub), 4, &|rel| {
            format!("--out {sub} file {}", rel.display())
        }));
    }
    crate::guard::check(&inputs, &outputs)
}

/// `paths` with each folder that is not itself an item replaced by the items in it (sorted).
pub(crate) fn expand(
    paths: &[PathBuf],
    is_item: impl Fn(&Path) -> bool,
) -> anyhow::Result<Vec<PathBuf>> {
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

/// Whether `p` is a sequence `ablate` and `tune` read: a folder (MOTChallenge, RGB-D + IMU, EuRoC,
/// TUM) or a recording.
pub(crate) fn is_sequence(p: &Path) -> bool {
    p.join("seqinfo.ini").is_file()
        || rotrack::io::recording::recording_file(p).is_some()
        || rotrack::io::is_euroc_folder(p)
        || rotrack::io::is_tum_folder(p)
}

/// Runs the ablation and writes the report. Every failed job is printed with its error; when any job
/// failed the command fails too (after writing what it could), naming the failed jobs.
pub fn run(args: Args) -> anyhow::Result<()> {
    let configs = expand(&args.configs, |p| {
        p.is_file() && p.extension().is_some_and(|e| e == "toml")
    })?;
    let sequences = expand(&args.sequences, is_sequence)?;
    check_outputs(&configs, &sequences, &args.out)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let lock = OutLock::acquire(&args.out)?;
    if let Some(pid) = lock.took_over {
        errln!(
            "warning: taking over the stale lock {} of pid {pid} (no longer running)",
            lock.path().display()
        );
    }
    let plan = AblationPlan {
        configs,
        sequences,
        out: args.out.clone(),
        frame_rate: args.frame_rate,
        resume: args.resume,
        progress: true,
        viz: args.viz,
        embedded: None,
    };
    errln!(
        "running {} configs on {} sequences",
        plan.configs.len(),
        plan.sequences.len()
    );
    let result = run_ablation(&plan)?;
    let mut reused = 0;
    for j in &result.jobs {
        match (&j.status, &j.redo_reason) {
            (JobStatus::Reused, _) => reused += 1,
            (_, Some(why)) => errln!("redoing {} on {}: {why}", j.config, j.sequence),
            _ => {}
        }
    }
    if plan.resume {
        errln!("reused {reused} of {} jobs", result.jobs.len());
    }
    let failed: Vec<String> = result
        .jobs
        .iter()
        .filter_map(|j| match &j.status {
            JobStatus::Failed(e) => {
                errln!("failed: {} on {}: {e}", j.config, j.sequence);
                Some(format!("{} on {}", j.config, j.sequence))
            }
            _ => None,
        })
        .collect();
    let opts = ReportOptions {
        motion_reference: args.motion_reference.clone(),
    };
    let report = write_report_with(&result, &args.out, &opts);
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
                if result
                    .jobs_of(&c.name)
                    .any(|j| matches!(j.status, JobStatus::Failed(_)))
                {
                    "failed"
                } else {
                    "n/a"
                }
            )?,
        }
    }
    let report = report.context("writing the report")?;
    drop(lock);
    outln!("report: {}", report.display())?;
    anyhow::ensure!(
        failed.is_empty(),
        "{} of {} jobs failed: {}",
        failed.len(),
        result.jobs.len(),
        failed.join(", ")
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("rotrack-cli-ablate-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn args(dir: &Path, configs: Vec<PathBuf>) -> Args {
        let seq = dir.join("tiny");
        std::fs::create_dir_all(&seq).unwrap();
        std::fs::write(
            seq.join("seqinfo.ini"),
            "[Sequence]\nname=tiny\nimDir=img1\nframeRate=30\nseqLength=3\nimWidth=64\nimHeight=48\nimExt=.jpg\n",
        )
        .unwrap();
        Args {
            configs,
            sequences: vec![seq],
            out: dir.join("out"),
            frame_rate: None,
            resume: false,
            motion_reference: None,
            viz: false,
        }
    }

    #[test]
    fn a_failing_config_makes_ablate_fail_after_writing_the_report() {
        let dir = tmp("failing");
        let bad = dir.join("broken.toml");
        std::fs::write(&bad, "name = \"broken\"\n[detector\n").unwrap();
        let e = run(args(&dir, vec![bad])).unwrap_err().to_string();
        assert!(e.contains("1 of 1 jobs failed: broken on tiny"), "{e}");
        assert!(dir.join("out").join("report.md").is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_config_name_that_leaves_the_report_folder_is_refused() {
        let dir = tmp("name");
        let bad = dir.join("escape.toml");
        std::fs::write(
            &bad,
            "name = \"../../x\"\n[detector]\nkind = \"motfile\"\npath = \"det.txt\"\n[associator]\nkind = \"byte\"\n",
        )
        .unwrap();
        let e = run(args(&dir, vec![bad.clone()])).unwrap_err().to_string();
        assert!(e.contains("jobs failed: escape on tiny"), "{e}");
        let md = std::fs::read_to_string(dir.join("out").join("report.md")).unwrap();
        assert!(
            md.contains(&bad.display().to_string()) && md.contains("not a plain file name"),
            "{md}"
        );
        assert!(!dir.join("x").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
