//! A study's outputs: `trials.csv`, `best.toml`, `report.md` and its plots.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Result, TuneError};
use crate::space::{set_key, value_text, Dist};
use crate::study::{relative_path, Study, TrialRecord, TuneSummary};
use crate::trial::{TrialResult, TrialStatus};

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt(x: Option<f64>) -> String {
    x.map(|v| v.to_string()).unwrap_or_default()
}

/// `trials.csv`: one row per finished trial, in trial order (no timings: two runs of a study with
/// the same seed write the same bytes).
pub fn trials_csv(study: &Study) -> String {
    let mut s = String::from("trial,batch,status");
    for p in &study.space.params {
        s.push(',');
        s.push_str(&csv_field(&p.key));
    }
    s.push_str(",objective,HOTA,IDF1,MOTA,sequences,error\n");
    for r in study.finished() {
        let res = &r.result;
        let _ = write!(s, "{},{},{}", res.id, r.batch, res.status.name());
        for (_, v) in &r.params {
            s.push(',');
            s.push_str(&csv_field(&value_text(v)));
        }
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{}",
            opt(res.objective),
            opt(res.score.map(|x| x.hota)),
            opt(res.score.map(|x| x.idf1)),
            opt(res.score.map(|x| x.mota)),
            res.sequences.len(),
            csv_field(res.error.as_deref().unwrap_or(""))
        );
    }
    s
}

/// `best.toml`: `base = <the base config, relative to the output folder>`, a name, and the best
/// trial's tuned keys only.
pub fn best_toml(study: &Study, best: &TrialRecord) -> Result<String> {
    let mut t = toml::Table::new();
    let base = relative_path(&study.plan.out, &study.plan.base);
    t.insert(
        "base".into(),
        toml::Value::String(base.to_string_lossy().replace('\\', "/")),
    );
    t.insert(
        "name".into(),
        toml::Value::String(format!("{}-tuned", study.base_name())),
    );
    for (k, v) in &best.params {
        set_key(&mut t, k, v.clone());
    }
    let body = toml::to_string(&t).map_err(|e| TuneError::Study(format!("best.toml: {e}")))?;
    let res = &best.result;
    Ok(format!(
        "# rotrack tune: trial {} of {}, {} {} over {} sequences ({} sampler, seed {}).\n\
         # Run it with `rotrack run --config best.toml --sequence <seq> --out <results.txt>`.\n{body}",
        res.id,
        study.plan.trials,
        study.plan.objective.name(),
        opt(res.objective),
        res.sequences.len(),
        study.plan.sampler.name(),
        study.plan.seed
    ))
}

/// How much of the objective's variance one key explains alone (the correlation ratio η² over
/// the complete trials: the key's values cut into four equal-count bins, or by choice).
pub fn importance(study: &Study) -> Vec<(String, f64)> {
    let done: Vec<&TrialRecord> = study
        .finished()
        .filter(|r| r.result.status == TrialStatus::Complete && r.result.objective.is_some())
        .collect();
    let ys: Vec<f64> = done.iter().filter_map(|r| r.result.objective).collect();
    let n = ys.len() as f64;
    let mean = ys.iter().sum::<f64>() / n.max(1.0);
    let total: f64 = ys.iter().map(|y| (y - mean).powi(2)).sum();
    study
        .space
        .params
        .iter()
        .enumerate()
        .map(|(k, p)| {
            if done.len() < 4 || total <= 0.0 {
                return (p.key.clone(), 0.0);
            }
            let group: Vec<usize> = match &p.dist {
                Dist::Choice(c) => done
                    .iter()
                    .map(|r| c.iter().position(|x| x == &r.params[k].1).unwrap_or(0))
                    .collect(),
                _ => {
                    let x: Vec<f64> = done
                        .iter()
                        .map(|r| match &r.params[k].1 {
                            toml::Value::Float(f) => *f,
                            toml::Value::Integer(i) => *i as f64,
                            _ => 0.0,
                        })
                        .collect();
                    let mut order: Vec<usize> = (0..x.len()).collect();
                    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]).then(a.cmp(&b)));
                    let mut g = vec![0; x.len()];
                    for (rank, &i) in order.iter().enumerate() {
                        g[i] = rank * 4 / x.len();
                    }
                    g
                }
            };
            let groups = group.iter().copied().max().unwrap_or(0) + 1;
            let mut sum = vec![0.0; groups];
            let mut cnt = vec![0.0; groups];
            for (g, y) in group.iter().zip(&ys) {
                sum[*g] += y;
                cnt[*g] += 1.0;
            }
            let between: f64 = (0..groups)
                .filter(|&g| cnt[g] > 0.0)
                .map(|g| cnt[g] * (sum[g] / cnt[g] - mean).powi(2))
                .sum();
            (p.key.clone(), between / total)
        })
        .collect()
}

fn score_cells(r: &TrialResult) -> String {
    match r.score {
        Some(s) => format!(
            "{:.3} | {:.3} | {:.3} | {:.3}",
            r.objective.unwrap_or(f64::NAN),
            s.hota,
            s.idf1,
            s.mota
        ),
        None => "- | - | - | -".into(),
    }
}

fn report_md(study: &Study, base: &TrialResult, plots: &[&str]) -> String {
    let plan = &study.plan;
    let obj = plan.objective.name();
    let mut s = String::new();
    let _ = writeln!(s, "# rotrack tune: {}\n", study.base_name());
    let _ = writeln!(s, "| setting | value |\n|---|---|");
    let _ = writeln!(s, "| base config | `{}` |", plan.base.display());
    let _ = writeln!(
        s,
        "| space | `{}` ({} keys) |",
        plan.space.display(),
        study.space.params.len()
    );
    let names: Vec<String> = plan
        .sequences
        .iter()
        .map(|p| rotrack_pipeline::sequence_name(p))
        .collect();
    let _ = writeln!(s, "| sequences | {} ({}) |", names.len(), names.join(", "));
    let _ = writeln!(
        s,
        "| objective | {obj} (maximised; COMBINED over the sequences) |"
    );
    let _ = writeln!(
        s,
        "| sampler | {} (seed {}, batches of {}, {} random trials first) |",
        plan.sampler.name(),
        plan.seed,
        plan.batch,
        study.key.startup
    );
    let _ = writeln!(
        s,
        "| successive halving | {} |",
        match plan.halving {
            Some(eta) => format!("η = {eta}, rungs at {:?} sequences", study.rungs),
            None => "off".into(),
        }
    );
    let _ = writeln!(
        s,
        "| trial 0 | {} |",
        if !plan.base_trial {
            "drawn like the others"
        } else if study
            .space
            .params
            .iter()
            .all(|p| p.base.as_ref().is_some_and(|v| p.admits(v)))
        {
            "the base config's own values"
        } else {
            "drawn (a base value lies outside the space)"
        }
    );
    let count = |st: TrialStatus| study.finished().filter(|r| r.result.status == st).count();
    let _ = writeln!(
        s,
        "| trials | {} complete, {} pruned, {} failed ({} reused from an earlier run) |",
        count(TrialStatus::Complete),
        count(TrialStatus::Pruned),
        count(TrialStatus::Failed),
        study.resumed
    );
    let secs: f64 = study.finished().map(|r| r.result.seconds).sum();
    let _ = writeln!(
        s,
        "| trial time | {secs:.1} s in all, {:.2} s per trial (CPU: {}) |\n",
        secs / study.finished().count().max(1) as f64,
        rotrack_ablation::machine_name()
    );
    let _ = writeln!(s, "## Best trials\n");
    let _ = write!(s, "| trial | objective ({obj}) | HOTA | IDF1 | MOTA |");
    for p in &study.space.params {
        let _ = write!(s, " `{}` |", p.key);
    }
    let _ = write!(s, "\n|---|---|---|---|---|");
    for _ in &study.space.params {
        s.push_str("---|");
    }
    s.push('\n');
    let _ = write!(s, "| base | {} |", score_cells(base));
    for p in &study.space.params {
        let v = crate::space::get_key(&study.base_table, &p.key)
            .map(|v| value_text(&v))
            .unwrap_or_else(|| "(default)".into());
        let _ = write!(s, " {v} |");
    }
    s.push('\n');
    let mut ranked: Vec<&TrialRecord> = study
        .finished()
        .filter(|r| r.result.status == TrialStatus::Complete)
        .collect();
    ranked.sort_by(|a, b| {
        b.result
            .objective
            .unwrap_or(f64::MIN)
            .total_cmp(&a.result.objective.unwrap_or(f64::MIN))
            .then(a.result.id.cmp(&b.result.id))
    });
    for r in ranked.iter().take(10) {
        let _ = write!(s, "| {} | {} |", r.result.id, score_cells(&r.result));
        for (_, v) in &r.params {
            let _ = write!(s, " {} |", value_text(v));
        }
        s.push('\n');
    }
    if let (Some(best), Some(b)) = (ranked.first(), base.objective) {
        let o = best.result.objective.unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "\nThe best trial ({}) scores {obj} {o:.3} against the base config's {b:.3} ({:+.3}) on the tuning sequences; `best.toml` holds it. Tuned values fit these sequences: check them on others before trusting the gain.",
            best.result.id,
            o - b
        );
        let _ = writeln!(s, "\n| sequence | base {obj} | best {obj} |\n|---|---|---|");
        for (a, bq) in base.sequences.iter().zip(&best.result.sequences) {
            let _ = writeln!(
                s,
                "| {} | {:.3} | {:.3} |",
                a.sequence,
                plan.objective.of(&a.score),
                plan.objective.of(&bq.score)
            );
        }
    }
    let _ = writeln!(s, "\n## What each key explains\n");
    let _ = writeln!(
        s,
        "The share of the complete trials' {obj} variance that a key explains alone (its values in four equal-count bins, or by choice: the correlation ratio η²). Keys interact, so the shares need not add up.\n"
    );
    let _ = writeln!(s, "| key | distribution | share |\n|---|---|---|");
    for ((k, share), p) in importance(study).iter().zip(&study.space.params) {
        let _ = writeln!(s, "| `{k}` | {} | {share:.2} |", p.dist);
    }
    for p in plots {
        let _ = writeln!(s, "\n![{p}]({p})");
    }
    let failed: Vec<&TrialRecord> = study
        .finished()
        .filter(|r| r.result.status == TrialStatus::Failed)
        .collect();
    if !failed.is_empty() {
        let _ = writeln!(s, "\n## Failed trials\n");
        for r in failed {
            let _ = writeln!(
                s,
                "- trial {}: {}",
                r.result.id,
                r.result.error.as_deref().unwrap_or("")
            );
        }
    }
    s
}

fn write(path: &Path, text: &str) -> Result<()> {
    rotrack_io::write_atomic_bytes(path, text.as_bytes()).map_err(Into::into)
}

impl Study {
    /// Writes the outputs: `trials.csv`, `best.toml` (when a trial completed), `report.md` with
    /// the base config's score beside the best trials, and the plots (feature `plots`).
    pub fn finish(&self) -> Result<TuneSummary> {
        let out = &self.plan.out;
        write(&out.join("trials.csv"), &trials_csv(self))?;
        let best = self.best();
        let best_toml = match best {
            Some(b) => {
                let p = out.join("best.toml");
                write(&p, &best_toml(self, b)?)?;
                Some(p)
            }
            None => None,
        };
        let base = self.base_result()?;
        #[cfg(feature = "plots")]
        let plots = crate::plots::write_plots(self, base.objective)?;
        #[cfg(not(feature = "plots"))]
        let plots: Vec<&str> = Vec::new();
        write(&out.join("report.md"), &report_md(self, &base, &plots))?;
        let count = |st: TrialStatus| self.finished().filter(|r| r.result.status == st).count();
        Ok(TuneSummary {
            out: out.clone(),
            complete: count(TrialStatus::Complete),
            pruned: count(TrialStatus::Pruned),
            failed: count(TrialStatus::Failed),
            resumed: self.resumed,
            best: best.map(|b| {
                (
                    b.result.id,
                    b.result.objective.unwrap_or(f64::NAN),
                    b.params.clone(),
                )
            }),
            base_objective: base.objective,
            best_toml,
        })
    }
}
