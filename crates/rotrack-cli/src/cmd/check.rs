//! `rotrack check`: validate a config without running it. The rules are
//! [`PipelineConfig::check`] and [`PipelineConfig::check_sequence`]; this prints their verdict.

use std::path::PathBuf;

use rotrack::pipeline::PipelineConfig;

/// Arguments of `rotrack check`.
#[derive(clap::Args)]
pub struct Args {
    /// Tracker config (TOML).
    pub config: PathBuf,
    /// Also build every component for this sequence (loads det files, models, GMC files): any
    /// sequence `rotrack run` accepts, a folder (MOTChallenge, RGB-D + IMU, EuRoC, TUM RGB-D) or a
    /// recording (`.mcap`, ROS 2 bag folder, ROS 1 `.bag`).
    #[arg(long)]
    pub sequence: Option<PathBuf>,
    /// Print the merged config (its `base` chain resolved, `unset` keys dropped), each value with
    /// the file it came from.
    #[arg(long)]
    pub print: bool,
    #[command(flatten)]
    pub topics: super::TopicArgs,
}

/// Checks every component table: the kind is registered and its fields are valid. With `--sequence`,
/// builds the whole pipeline for it, opened as `rotrack run` opens it (the config's `[source]`
/// options and the topic flags).
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut cfg = PipelineConfig::from_file(&args.config)?;
    if args.print {
        let (table, prov) = rotrack::pipeline::read_config_with_provenance(&args.config)?;
        print_table(&table, "", &prov)?;
        outln!()?;
    }
    cfg.input = args.topics.apply(cfg.input);
    if let Some(seq) = &args.sequence {
        cfg.check_sequence(seq)?;
        outln!(
            "{}: OK (built for {})",
            args.config.display(),
            seq.display()
        )?;
    } else {
        cfg.check()?;
        outln!("{}: OK", args.config.display())?;
    }
    Ok(())
}

/// Prints `t` as TOML, each value followed by `# <file>` (the file of its last setting).
fn print_table(
    t: &toml::Table,
    prefix: &str,
    prov: &rotrack::pipeline::Provenance,
) -> anyhow::Result<()> {
    let (leaves, tables): (Vec<_>, Vec<_>) = t.iter().partition(|(_, v)| !v.is_table());
    if !prefix.is_empty() && !leaves.is_empty() {
        outln!("[{prefix}]")?;
    }
    for (k, v) in &leaves {
        let key = if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        };
        let value = toml::Value::to_string(v);
        match prov.get(&key) {
            Some(file) => outln!("{k} = {value}    # {file}")?,
            None => outln!("{k} = {value}")?,
        }
    }
    for (k, v) in tables {
        if let toml::Value::Table(sub) = v {
            let key = if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            };
            if !leaves.is_empty() || !prefix.is_empty() {
                outln!()?;
            }
            print_table(sub, &key, prov)?;
        }
    }
    Ok(())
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
        for dir in [root.clone(), root.join("ablation"), root.join("recording")] {
            for e in std::fs::read_dir(&dir).unwrap() {
                let path = e.unwrap().path();
                if path.extension().is_some_and(|x| x == "toml") {
                    run(Args {
                        config: path.clone(),
                        sequence: None,
                        print: false,
                        topics: Default::default(),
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
        let config = |backend: &str| {
            let text = format!(
                "[detector]\nkind = \"yolox\"\nmodel = \"m.onnx\"\n[detector.backend]\n{backend}\n\
                 [associator]\nkind = \"byte\"\n"
            );
            PipelineConfig::from_str(&text, "x.toml").unwrap().check()
        };
        let e = config("kind = \"auto\"\nthreads = 2\nlibrary = \"x\"").unwrap_err();
        assert!(e.to_string().contains("only `threads`"), "{e}");
        assert!(e.to_string().contains("detector.backend"), "{e}");
        let report = config("kind = \"auto\"\nthreads = 2").unwrap();
        assert!(
            report
                .tables
                .iter()
                .any(|t| t.at == "detector.backend" && t.kind == "auto"),
            "{report:?}"
        );
        let e =
            config("kind = \"ort\"\nfallback = [\"tract\", { kind = \"tract\", threads = -1 }]")
                .unwrap_err();
        assert!(e.to_string().contains("fallback[1]"), "{e}");
    }
}
