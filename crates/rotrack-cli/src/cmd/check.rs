//! `rotrack check`: validate a config without running it.

use std::path::PathBuf;

use rotrack::core::registry::factories;
use rotrack::pipeline::{sequence_name, Pipeline, PipelineConfig};

/// Arguments of `rotrack check`.
#[derive(clap::Args)]
pub struct Args {
    /// Tracker config (TOML).
    pub config: PathBuf,
    /// Also build every component for this sequence (loads det files, models, GMC files).
    #[arg(long)]
    pub sequence: Option<PathBuf>,
}

/// Checks every component table: the kind is registered and its fields are valid. With `--sequence`,
/// builds the whole pipeline.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = PipelineConfig::from_file(&args.config)?;
    let source = args.config.display().to_string();
    for c in cfg.components()? {
        check_table(c.role, c.at, &c.table, &source)?;
    }
    if let Some(seq) = &args.sequence {
        let info = rotrack::io::SeqInfo::read(seq)?;
        let ctx = cfg.context(
            seq,
            &sequence_name(seq),
            Some(info.seq_length),
            Some(info.frame_rate),
        );
        Pipeline::build(&cfg, &ctx, info.frame_rate)?;
        outln!(
            "{}: OK (built for {})",
            args.config.display(),
            seq.display()
        )?;
    } else {
        outln!("{}: OK", args.config.display())?;
    }
    Ok(())
}

/// Checks one `{ kind, ... }` table and, recursively, nested tables that name a kind. The role of a
/// nested table is its key (`smoother`, `backend`).
fn check_table(role: &str, at: &str, t: &toml::Table, source: &str) -> anyhow::Result<()> {
    let kind = t
        .get("kind")
        .and_then(|k| k.as_str())
        .ok_or_else(|| anyhow::anyhow!("missing `kind` for {at} in {source}"))?;
    let all = factories();
    if role == "backend" && kind == "auto" {
        return check_auto_backend(at, t, source);
    }
    let Some(f) = all.iter().find(|f| f.role == role && f.kind == kind) else {
        let known: Vec<_> = all
            .iter()
            .filter(|f| f.role == role)
            .map(|f| f.kind)
            .collect();
        anyhow::bail!(
            "unknown kind `{kind}` for {at} in {source}; registered: {}",
            known.join(", ")
        );
    };
    let mut fields = t.clone();
    fields.remove("kind");
    if role == "backend" {
        // `fallback`: the backends tried in order when this one fails to load (the loader's key).
        if let Some(list) = fields.remove("fallback") {
            let toml::Value::Array(list) = list else {
                anyhow::bail!("invalid config for {at} in {source}: `fallback` must be a list");
            };
            for (i, entry) in list.iter().enumerate() {
                let table = match entry {
                    toml::Value::String(kind) => {
                        toml::Table::from_iter([("kind".to_string(), kind.clone().into())])
                    }
                    toml::Value::Table(t) => t.clone(),
                    other => anyhow::bail!(
                        "invalid config for {at}.fallback[{i}] in {source}: expected a kind or a \
                         table, found {}",
                        other.type_str()
                    ),
                };
                check_table("backend", &format!("{at}.fallback[{i}]"), &table, source)?;
            }
        }
    }
    if let Err(e) = (f.check)(&fields) {
        let message = config_message(e);
        anyhow::bail!("invalid config for {at} `{kind}` in {source}: {message}");
    }
    for (k, v) in t {
        if let toml::Value::Table(sub) = v {
            if sub.contains_key("kind") {
                check_table(k, &format!("{at}.{k}"), sub, source)?;
            }
        }
    }
    Ok(())
}

/// `kind = "auto"`: at most `threads`, valid for each backend `auto` may pick.
fn check_auto_backend(at: &str, t: &toml::Table, source: &str) -> anyhow::Result<()> {
    let mut fields = t.clone();
    fields.remove("kind");
    if let Some(k) = fields.keys().find(|k| *k != "threads") {
        anyhow::bail!(
            "invalid config for {at} `auto` in {source}: `auto` takes only `threads` (it picks \
             among {}); found `{k}`: name a kind to set its options",
            rotrack::infer::AUTO_ORDER.join(", ")
        );
    }
    for f in factories()
        .iter()
        .filter(|f| f.role == "backend" && rotrack::infer::AUTO_ORDER.contains(&f.kind))
    {
        if let Err(e) = (f.check)(&fields) {
            let message = config_message(e);
            anyhow::bail!(
                "invalid config for {at} `auto` (as `{}`) in {source}: {message}",
                f.kind
            );
        }
    }
    Ok(())
}

fn config_message(e: rotrack::core::Error) -> String {
    match e {
        rotrack::core::Error::Config { message, .. } => message,
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shipped config passes `rotrack check` (kinds registered, fields valid, `auto`
    /// backends included).
    #[test]
    fn every_shipped_config_checks() {
        rotrack::link();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        let mut n = 0;
        for dir in [root.clone(), root.join("ablation")] {
            for e in std::fs::read_dir(&dir).unwrap() {
                let path = e.unwrap().path();
                if path.extension().is_some_and(|x| x == "toml") {
                    run(Args {
                        config: path.clone(),
                        sequence: None,
                    })
                    .unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                    n += 1;
                }
            }
        }
        assert!(n >= 15, "only {n} configs");
    }

    #[test]
    fn auto_backend_takes_only_threads() {
        rotrack::link();
        let t: toml::Table =
            toml::from_str("kind = \"auto\"\nthreads = 2\nlibrary = \"x\"").unwrap();
        let e = check_table("backend", "detector.backend", &t, "x.toml").unwrap_err();
        assert!(e.to_string().contains("only `threads`"), "{e}");
        let t: toml::Table = toml::from_str("kind = \"auto\"\nthreads = 2").unwrap();
        check_table("backend", "detector.backend", &t, "x.toml").unwrap();
        let t: toml::Table = toml::from_str(
            "kind = \"ort\"\nfallback = [\"tract\", { kind = \"tract\", threads = -1 }]",
        )
        .unwrap();
        let e = check_table("backend", "detector.backend", &t, "x.toml").unwrap_err();
        assert!(e.to_string().contains("fallback[1]"), "{e}");
    }
}
