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
    /// Print the merged config with each value's origin: the file it came from and the comment
    /// that file gives it (its own line's, else its table's, e.g. the paper's section), and, per
    /// component table, the keys left at the component's defaults.
    #[arg(long, conflicts_with = "print")]
    pub explain: bool,
    #[command(flatten)]
    pub topics: super::TopicArgs,
}

/// Checks every component table: the kind is registered and its fields are valid. With `--sequence`,
/// builds the whole pipeline for it, opened as `rotrack run` opens it (the config's `[source]`
/// options and the topic flags).
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut cfg = PipelineConfig::from_file(&args.config)?;
    if args.print || args.explain {
        let (table, prov) = rotrack::pipeline::read_config_with_provenance(&args.config)?;
        let mut notes = Notes {
            explain: args.explain,
            files: Default::default(),
        };
        print_table(&table, "", &prov, &mut notes)?;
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

/// What `--explain` adds to `--print`: the comments of the files values came from.
struct Notes {
    explain: bool,
    /// File → its lines.
    files: std::collections::BTreeMap<String, Vec<String>>,
}

impl Notes {
    fn lines(&mut self, file: &str) -> &[String] {
        self.files.entry(file.to_string()).or_insert_with(|| {
            std::fs::read_to_string(file)
                .map(|t| t.lines().map(str::to_string).collect())
                .unwrap_or_default()
        })
    }

    /// The comment `file` gives `key` of `[table]`: the one on its own line, else the comment
    /// block just above the table's header (its first sentence).
    fn comment(&mut self, file: &str, table: &str, key: &str) -> Option<String> {
        let lines = self.lines(file);
        let mut current = String::new();
        let mut header_at = None;
        for (i, line) in lines.iter().enumerate() {
            let t = line.trim();
            if let Some(h) = t.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
                current = h.trim().to_string();
                if current == table {
                    header_at = Some(i);
                }
                continue;
            }
            let own_key = t
                .split_once('=')
                .is_some_and(|(k, _)| k.trim() == key && !t.starts_with('#'));
            if current == table && own_key {
                if let Some((_, c)) = line.split_once(" #") {
                    return Some(c.trim().to_string());
                }
                break;
            }
        }
        let above: Vec<&str> = lines[..header_at?]
            .iter()
            .rev()
            .take_while(|l| l.trim_start().starts_with('#'))
            .map(|l| l.trim_start().trim_start_matches('#').trim())
            .collect();
        let text = above.into_iter().rev().collect::<Vec<_>>().join(" ");
        // Its first sentence: up to a ". " before a capital letter ("Eqs. (2)" goes on).
        let cut = text
            .match_indices(". ")
            .map(|(i, _)| i + 1)
            .find(|&i| text[i..].trim_start().starts_with(char::is_uppercase))
            .unwrap_or(text.len());
        let first = text[..cut].trim();
        (!first.is_empty()).then(|| format!("[{table}]: {first}"))
    }
}

/// The component defaults of table `path` (`kind` its kind): the tracker's own, or the
/// registered component's of the role the table is.
fn table_defaults(path: &str, kind: Option<&str>) -> Option<toml::Table> {
    if path == "tracker" {
        return toml::Table::try_from(rotrack::track::TrackerConfig::default()).ok();
    }
    // The table's last name is its role: `motion.smoother` is a smoother, `detector.backend` a
    // backend.
    let role = path.rsplit('.').next()?;
    let of_role: Vec<_> = rotrack::core::registry::factories()
        .into_iter()
        .filter(|f| f.role == role)
        .collect();
    // A table without `kind` is its role's only kind (e.g. `[locate]`, kind "anchor").
    let f = match kind {
        Some(k) => of_role.into_iter().find(|f| f.kind == k)?,
        None if of_role.len() == 1 => of_role[0],
        None => return None,
    };
    Some((f.defaults)())
}

/// Prints `t` as TOML, each value followed by `# <file>` (the file of its last setting); with
/// `--explain` also the comment that file gives it, and the keys left at their defaults.
fn print_table(
    t: &toml::Table,
    prefix: &str,
    prov: &rotrack::pipeline::Provenance,
    notes: &mut Notes,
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
        let note = match prov.get(&key) {
            Some(file) if notes.explain => match notes.comment(file, prefix, k) {
                Some(c) => format!("    # {file}: {c}"),
                None => format!("    # {file}: set there, no comment"),
            },
            Some(file) => format!("    # {file}"),
            None => String::new(),
        };
        outln!("{k} = {value}{note}")?;
    }
    if notes.explain && !prefix.is_empty() {
        let kind = t.get("kind").and_then(|v| v.as_str());
        if let Some(defaults) = table_defaults(prefix, kind) {
            let unset: Vec<_> = defaults
                .iter()
                .filter(|(k, _)| !t.contains_key(*k))
                .collect();
            if !unset.is_empty() {
                outln!(
                    "# left at the defaults of {}:",
                    kind.map_or(prefix.to_string(), |k| format!("{prefix} kind {k:?}"))
                )?;
                for (k, v) in unset {
                    outln!("#   {k} = {v}    (default)")?;
                }
            }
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
            print_table(sub, &key, prov, notes)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn explain_finds_a_values_own_comment_else_its_tables() {
        let dir = std::env::temp_dir().join(format!("rotrack-explain-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("c.toml");
        std::fs::write(
            &f,
            "# The paper: eq. (4) says so. More here.\n[occlusion]\njump_m = 0.1   # eq. (5)\nkind = \"depth-jump\"\n\n[locate]\nanchor = [0.5, 0.5]\n",
        )
        .unwrap();
        let file = f.display().to_string();
        let mut n = Notes {
            explain: true,
            files: Default::default(),
        };
        assert_eq!(
            n.comment(&file, "occlusion", "jump_m").as_deref(),
            Some("eq. (5)")
        );
        // "eq. (4)" does not end the sentence: a capital letter after ". " does.
        assert_eq!(
            n.comment(&file, "occlusion", "kind").as_deref(),
            Some("[occlusion]: The paper: eq. (4) says so.")
        );
        assert_eq!(n.comment(&file, "locate", "anchor"), None);
        assert_eq!(n.comment(&file, "nowhere", "x"), None);
        let _ = std::fs::remove_dir_all(&dir);
        // Defaults: the tracker's own, a kind's, and a table without `kind` of a one-kind role.
        assert!(table_defaults("tracker", None)
            .unwrap()
            .contains_key("track_buffer"));
        rotrack::link();
        assert!(table_defaults("occlusion", Some("depth-jump"))
            .unwrap()
            .contains_key("sigma_at_1m"));
        assert!(table_defaults("locate", None)
            .unwrap()
            .contains_key("max_hold"));
        assert!(table_defaults("detector.backend", Some("auto")).is_none());
    }

    /// Every shipped config passes `rotrack check` (kinds registered, fields valid, `auto`
    /// backends included).
    #[test]
    fn every_shipped_config_checks() {
        rotrack::link();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        let mut n = 0;
        for dir in [
            root.clone(),
            root.join("ablation"),
            root.join("ablation/paper"),
            root.join("recording"),
            root.join("mot17"),
            root.join("mot20"),
        ] {
            for e in std::fs::read_dir(&dir).unwrap() {
                let path = e.unwrap().path();
                if path.extension().is_some_and(|x| x == "toml") {
                    run(Args {
                        config: path.clone(),
                        sequence: None,
                        print: false,
                        explain: false,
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
