//! `rotrack tune`: search a config's keys for the best HOTA (or IDF1, MOTA, their mean) on
//! sequences with ground truth.

use std::path::PathBuf;

use rotrack::core::fs::RolePath;
use rotrack_tune::{Objective, SamplerKind, TunePlan};

/// Arguments of `rotrack tune`.
#[derive(clap::Args)]
pub struct Args {
    /// The base config (TOML); every trial is it with the tuned keys set.
    #[arg(long)]
    pub config: PathBuf,
    /// The search space (TOML): each tuned key in its table with a distribution, e.g.
    /// `[associator]` `match_thresh = { uniform = [0.6, 0.95] }` (also `log-uniform`, `int`,
    /// `choice`); checked against the keys' stated ranges (`rotrack list`).
    #[arg(long)]
    pub space: PathBuf,
    /// Sequence folders with ground truth (`gt/gt.txt`), or folders of them; successive halving
    /// adds them in this order.
    #[arg(long, num_args = 1.., required = true)]
    pub sequences: Vec<PathBuf>,
    /// Trials to run.
    #[arg(long, default_value_t = 20)]
    pub trials: usize,
    /// The output folder: `trials.csv`, `best.toml`, `report.md`, `convergence.png`,
    /// `slices.png`, and one record per trial in `trials/` (locked while the study runs).
    #[arg(long)]
    pub out: PathBuf,
    /// What is maximised: HOTA, IDF1, MOTA or weighted (their mean), COMBINED over the sequences.
    #[arg(long, default_value = "HOTA")]
    pub objective: Objective,
    /// random, or tpe (random for the first `--startup` trials, then TPE).
    #[arg(long, default_value = "tpe")]
    pub sampler: SamplerKind,
    /// Trials run at once (0: one per core). The trials do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// The seed of every draw: the same seed gives the same trials.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Trials proposed together, each batch from the results of the earlier ones (so that the
    /// trials do not depend on `--jobs` or on the order trials finish).
    #[arg(long, default_value_t = 4)]
    pub batch: usize,
    /// TPE's random start: trials drawn at random before TPE (default: 10, at least one batch,
    /// at most half the trials).
    #[arg(long)]
    pub startup: Option<usize>,
    /// Successive halving over the sequences with reduction factor η (e.g. 2 or 3): a trial goes
    /// on to more sequences only while it is in the top 1/η of the earlier trials at its rung.
    #[arg(long, value_name = "ETA")]
    pub halving: Option<usize>,
    /// Draw trial 0 like the others, instead of running the base config's own values first
    /// (which keeps the best trial from being worse than the base on these sequences).
    #[arg(long)]
    pub no_base_trial: bool,
    /// Reuse the trial records in `<out>/trials` of the same study (config, space, sequences,
    /// options) that finished; run the others.
    #[arg(long)]
    pub resume: bool,
}

/// Refuses a study whose outputs would replace an input: its fixed files, plots and trial records
/// against the base config with its chain, the space file and every sequence's files (tuning again
/// from an earlier `best.toml` in the same folder is the case this catches).
fn check_outputs(args: &Args, sequences: &[PathBuf]) -> anyhow::Result<()> {
    let mut inputs = crate::guard::config_inputs(&args.config);
    inputs.push(RolePath::new("--space", &args.space));
    for s in sequences {
        inputs.extend(crate::guard::sequence_inputs(s));
    }
    let mut outputs: Vec<RolePath> = [
        "trials.csv",
        "best.toml",
        "report.md",
        "convergence.png",
        "slices.png",
        rotrack_ablation::lock::LOCK_FILE,
    ]
    .iter()
    .map(|n| RolePath::new("--out study file", args.out.join(n)))
    .collect();
    outputs.extend(rotrack::core::fs::files_under(
        &args.out.join("trials"),
        1,
        &|rel| format!("--out trial record {}", rel.display()),
    ));
    crate::guard::check(&inputs, &outputs)
}

/// Runs the study and prints the best trial.
pub fn run(args: Args) -> anyhow::Result<()> {
    let sequences = crate::cmd::ablate::expand(&args.sequences, crate::cmd::ablate::is_sequence)?;
    check_outputs(&args, &sequences)?;
    let mut plan = TunePlan::new(
        args.config.clone(),
        args.space.clone(),
        sequences,
        args.out.clone(),
    );
    plan.trials = args.trials;
    plan.objective = args.objective;
    plan.sampler = args.sampler;
    plan.jobs = args.jobs;
    plan.seed = args.seed;
    plan.batch = args.batch;
    plan.startup = args.startup;
    plan.halving = args.halving;
    plan.resume = args.resume;
    plan.base_trial = !args.no_base_trial;
    plan.progress = true;
    errln!(
        "tuning {} on {} sequences: {} trials ({} sampler, seed {})",
        args.config.display(),
        plan.sequences.len(),
        plan.trials,
        plan.sampler.name(),
        plan.seed
    );
    let s = rotrack_tune::tune(plan)?;
    let obj = args.objective.name();
    outln!(
        "{} complete, {} pruned, {} failed{}",
        s.complete,
        s.pruned,
        s.failed,
        if s.resumed > 0 {
            format!(" ({} reused)", s.resumed)
        } else {
            String::new()
        }
    )?;
    if let Some(b) = s.base_objective {
        outln!("base config: {obj} {b:.3}")?;
    }
    match &s.best {
        Some((id, o, params)) => {
            outln!("best: trial {id}, {obj} {o:.3}")?;
            for (k, v) in params {
                outln!("  {k} = {v}")?;
            }
        }
        None => outln!("no trial completed")?,
    }
    if let Some(p) = &s.best_toml {
        outln!("best config: {}", p.display())?;
    }
    outln!("report: {}", s.out.join("report.md").display())?;
    anyhow::ensure!(
        s.complete > 0,
        "no trial completed (see {})",
        s.out.join("report.md").display()
    );
    Ok(())
}
