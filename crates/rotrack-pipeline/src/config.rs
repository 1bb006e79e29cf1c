//! Tracker configs: the TOML file of one variant, its `base` chain, and the build context of a
//! sequence.

use std::path::{Path, PathBuf};

use rotrack_core::registry::{parse_toml, read_toml, BuildContext};
use rotrack_core::{Error, Result};
use rotrack_track::TrackerConfig;

/// A parsed tracker config: component tables kept as TOML until a sequence is known.
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// The file it came from (or `<inline>`), for error messages.
    pub source: String,
    /// The folder of the file, for `{config_dir}`.
    pub config_dir: PathBuf,
    /// `name`: the variant's name (defaults to the file stem).
    pub name: String,
    /// `description`.
    pub description: String,
    /// `[detector]`.
    pub detector: toml::Table,
    /// `[motion]`, absent for a static camera.
    pub motion: Option<toml::Table>,
    /// `[associator]`.
    pub associator: toml::Table,
    /// `[tracker]`.
    pub tracker: TrackerConfig,
    /// `[locate]`: 3D target point options.
    pub locate: Option<toml::Table>,
    /// `[occlusion]`: the occlusion detector that triggers segmentation.
    pub occlusion: Option<toml::Table>,
    /// `[segmenter]`: the promptable segmenter.
    pub segmenter: Option<toml::Table>,
    /// `[source]`: which topics of a recording (MCAP, ROS 1 bag) to read and how; folder
    /// sequences ignore it.
    pub input: rotrack_io::recording::SourceOptions,
}

const TOP_LEVEL_KEYS: &[&str] = &[
    "base",
    "name",
    "description",
    "detector",
    "motion",
    "associator",
    "tracker",
    "locate",
    "occlusion",
    "segmenter",
    "source",
];

/// Reads a config file with its `base` chain resolved: `base = "other.toml"` (relative to the file)
/// loads that config first and merges this one over it, table by table (keys here replace keys
/// there; nested tables merge, unless this file names another `kind`, which replaces the table). The
/// `name` and `description` of a base are not inherited. A `base` cycle is an error. `unset =
/// ["segmenter.queue"]` drops keys the base chain sets (each must be set there) before this file's
/// values are merged.
pub fn read_config_table(path: &Path) -> Result<toml::Table> {
    read_with_base(&Disk, path, &mut Vec::new())
}

/// The files a `base` chain is resolved among: the filesystem ([`Disk`]) or a list of embedded
/// `(path, text)` pairs ([`Embedded`]).
trait ConfigFiles {
    /// The identity of the file at `path`, compared for the cycle check, and its name in errors.
    fn identify(&self, path: &Path) -> Result<(PathBuf, String)>;
    /// Parses the file at `path`, named `name` in errors.
    fn read(&self, path: &Path, name: &str) -> Result<toml::Table>;
}

/// Config files on disk, identified by their canonical path.
struct Disk;

impl ConfigFiles for Disk {
    fn identify(&self, path: &Path) -> Result<(PathBuf, String)> {
        let canonical = path.canonicalize().map_err(|e| Error::io(path, e))?;
        Ok((canonical, path.display().to_string()))
    }

    fn read(&self, path: &Path, _name: &str) -> Result<toml::Table> {
        read_toml(path)
    }
}

/// Config files embedded as `(relative path, text)` pairs, identified by their lexically
/// normalized path (`ablation/../botsort.toml` is `botsort.toml`).
struct Embedded<'a>(&'a [(&'a str, &'a str)]);

impl Embedded<'_> {
    fn text(&self, key: &str) -> Option<&str> {
        self.0
            .iter()
            .find(|(p, _)| normalize(Path::new(p)) == key)
            .map(|(_, t)| *t)
    }
}

impl ConfigFiles for Embedded<'_> {
    fn identify(&self, path: &Path) -> Result<(PathBuf, String)> {
        let key = normalize(path);
        let name = embedded_name(&key);
        if self.text(&key).is_none() {
            let known: Vec<&str> = self.0.iter().map(|(p, _)| *p).collect();
            return Err(Error::Config {
                role: "base".into(),
                kind: String::new(),
                source_name: name,
                message: format!("no such embedded config; embedded: {}", known.join(", ")),
            });
        }
        Ok((PathBuf::from(key), name))
    }

    fn read(&self, path: &Path, name: &str) -> Result<toml::Table> {
        let text = self.text(&normalize(path)).unwrap_or_default();
        parse_toml(text, name)
    }
}

/// How errors name an embedded config.
fn embedded_name(key: &str) -> String {
    format!("<embedded {key}>")
}

/// `path` with `.` dropped and `dir/..` folded, its components joined by `/` (a leading `..` that
/// has nothing to fold stays).
fn normalize(path: &Path) -> String {
    use std::path::Component;
    let mut parts: Vec<String> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if parts.last().is_some_and(|p| p != "..") => {
                parts.pop();
            }
            c => parts.push(c.as_os_str().to_string_lossy().into_owned()),
        }
    }
    parts.join("/")
}

fn read_with_base(
    files: &dyn ConfigFiles,
    path: &Path,
    chain: &mut Vec<PathBuf>,
) -> Result<toml::Table> {
    read_tracked(files, path, chain, &mut None)
}

/// Where each value of a merged config came from: dotted key (`segmenter.queue`) → the file.
pub type Provenance = std::collections::BTreeMap<String, String>;

/// [`read_config_table`] with the file each value came from.
pub fn read_config_with_provenance(path: &Path) -> Result<(toml::Table, Provenance)> {
    let mut prov = Some(Provenance::new());
    let table = read_tracked(&Disk, path, &mut Vec::new(), &mut prov)?;
    Ok((table, prov.unwrap_or_default()))
}

fn read_tracked(
    files: &dyn ConfigFiles,
    path: &Path,
    chain: &mut Vec<PathBuf>,
    prov: &mut Option<Provenance>,
) -> Result<toml::Table> {
    let (id, name) = files.identify(path)?;
    if chain.contains(&id) {
        return Err(Error::Config {
            role: "base".into(),
            kind: String::new(),
            source_name: name,
            message: "the `base` chain loops back to this file".into(),
        });
    }
    chain.push(id);
    let mut table = files.read(path, &name)?;
    let bad = |message: String| Error::Config {
        role: "unset".into(),
        kind: String::new(),
        source_name: name.clone(),
        message,
    };
    let unset: Vec<String> = match table.remove("unset") {
        None => Vec::new(),
        Some(toml::Value::Array(a)) => a
            .into_iter()
            .map(|v| match v {
                toml::Value::String(s) => Ok(s),
                other => Err(bad(format!(
                    "`unset` lists dotted keys as strings (e.g. \"segmenter.queue\"), found {other}"
                ))),
            })
            .collect::<Result<_>>()?,
        Some(other) => {
            return Err(bad(format!(
                "`unset` must be a list of dotted keys (e.g. [\"segmenter.queue\"]), found {other}"
            )))
        }
    };
    let Some(base) = table.remove("base") else {
        if !unset.is_empty() {
            return Err(bad(
                "`unset` removes keys a `base` config sets; this file has no `base`".into(),
            ));
        }
        if let Some(p) = prov.as_mut() {
            record(p, "", &table, &name);
        }
        return Ok(table);
    };
    let Some(base) = base.as_str() else {
        return Err(Error::Config {
            role: "base".into(),
            kind: String::new(),
            source_name: name,
            message: "`base` must be a file name".into(),
        });
    };
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let mut merged = read_tracked(files, &base_path, chain, prov)?;
    merged.remove("name");
    merged.remove("description");
    if let Some(p) = prov.as_mut() {
        p.remove("name");
        p.remove("description");
    }
    // Inherited keys this file drops, before its own values go in.
    for key in &unset {
        if !remove_dotted(&mut merged, key) {
            return Err(bad(format!(
                "`{key}` is not set by the base chain ({base}), so there is nothing to unset"
            )));
        }
        if let Some(p) = prov.as_mut() {
            p.retain(|k, _| k != key && !k.starts_with(&format!("{key}.")));
        }
    }
    if let Some(p) = prov.as_mut() {
        forget_replaced(p, "", &merged, &table);
        record(p, "", &table, &name);
    }
    merge(&mut merged, table);
    Ok(merged)
}

/// Removes `a.b.c` from `t`; whether it was there.
fn remove_dotted(t: &mut toml::Table, key: &str) -> bool {
    match key.split_once('.') {
        None => t.remove(key).is_some(),
        Some((head, rest)) => match t.get_mut(head) {
            Some(toml::Value::Table(sub)) => remove_dotted(sub, rest),
            _ => false,
        },
    }
}

/// Records every leaf of `t` (under `prefix`) as coming from `file`.
fn record(p: &mut Provenance, prefix: &str, t: &toml::Table, file: &str) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(sub) => record(p, &key, sub, file),
            _ => {
                p.insert(key, file.to_string());
            }
        }
    }
}

/// Drops the provenance of tables that `over` replaces whole (another `kind`), as [`merge`] does.
fn forget_replaced(p: &mut Provenance, prefix: &str, into: &toml::Table, over: &toml::Table) {
    for (k, v) in over {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (into.get(k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => {
                if b.contains_key("kind") && a.get("kind") != b.get("kind") {
                    p.retain(|pk, _| !pk.starts_with(&format!("{key}.")));
                } else {
                    forget_replaced(p, &key, a, b);
                }
            }
            (Some(toml::Value::Table(_)), _) => {
                p.retain(|pk, _| !pk.starts_with(&format!("{key}.")))
            }
            _ => {}
        }
    }
}

pub(crate) fn merge(into: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b))
                if !b.contains_key("kind") || a.get("kind") == b.get("kind") =>
            {
                merge(a, b)
            }
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

impl PipelineConfig {
    /// Reads a config file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let table = read_config_table(path)?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_table(table, &path.display().to_string(), &stem, dir)
    }

    /// Reads the config at `path` among embedded `(relative path, text)` pairs (e.g. the files of
    /// `configs/` built into a binary with `include_str!`), its `base` chain resolved among the same
    /// pairs exactly as [`PipelineConfig::from_file`] resolves it among files: relative to the
    /// referring path, merged the same way, a cycle an error. Errors name the embedded path as
    /// `<embedded PATH>`, which is also [`PipelineConfig::source`]; the name defaults to the file
    /// stem and `{config_dir}` is `.` (an embedded config has no folder).
    pub fn from_embedded(files: &[(&str, &str)], path: &str) -> Result<Self> {
        let table = read_with_base(&Embedded(files), Path::new(path), &mut Vec::new())?;
        let stem = Path::new(path)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let source = embedded_name(&normalize(Path::new(path)));
        Self::from_table(table, &source, &stem, PathBuf::from("."))
    }

    /// Parses config text; `source` names it in errors and is the default name.
    pub fn from_str(text: &str, source: &str) -> Result<Self> {
        Self::from_table(
            parse_toml(text, source)?,
            source,
            source,
            PathBuf::from("."),
        )
    }

    fn from_table(
        mut t: toml::Table,
        source: &str,
        default_name: &str,
        config_dir: PathBuf,
    ) -> Result<Self> {
        let err = |role: &str, message: String| Error::Config {
            role: role.to_string(),
            kind: String::new(),
            source_name: source.to_string(),
            message,
        };
        if let Some(k) = t.keys().find(|k| !TOP_LEVEL_KEYS.contains(&k.as_str())) {
            return Err(err(
                "config",
                format!(
                    "unknown table or key `{k}`; expected one of {}",
                    TOP_LEVEL_KEYS.join(", ")
                ),
            ));
        }
        let mut table = |key: &str, required: bool| -> Result<Option<toml::Table>> {
            match t.remove(key) {
                Some(toml::Value::Table(tab)) => Ok(Some(tab)),
                Some(other) => Err(err(
                    key,
                    format!("`{key}` must be a table, found {}", other.type_str()),
                )),
                None if required => Err(err(key, format!("missing table `[{key}]`"))),
                None => Ok(None),
            }
        };
        let detector = table("detector", true)?.unwrap_or_default();
        let associator = table("associator", true)?.unwrap_or_default();
        let motion = table("motion", false)?;
        let locate = table("locate", false)?;
        let occlusion = table("occlusion", false)?;
        let segmenter = table("segmenter", false)?;
        let input = match table("source", false)? {
            Some(tab) => rotrack_io::recording::SourceOptions::from_table(&tab)
                .map_err(|m| err("source", m))?,
            None => Default::default(),
        };
        let tracker = match table("tracker", false)? {
            Some(tab) => {
                let parsed = rotrack_core::registry::parse_config::<TrackerConfig>(&tab).map_err(
                    |e| match e {
                        Error::Config { message, .. } => err("tracker", message),
                        other => other,
                    },
                )?;
                rotrack_core::options::check_rules(rotrack_track::TRACKER_RANGES, &tab)
                    .map_err(|m| err("tracker", m))?;
                parsed
            }
            None => TrackerConfig::default(),
        };
        // `name` and `description` are strings: `name = [nan, nan]` is refused, not ignored.
        let string = |key: &str| -> Result<Option<String>> {
            match t.get(key) {
                None => Ok(None),
                Some(toml::Value::String(s)) => Ok(Some(s.clone())),
                Some(other) => Err(err(
                    key,
                    format!("`{key}` must be a string, found {}", other.type_str()),
                )),
            }
        };
        let name = string("name")?.unwrap_or_else(|| default_name.to_string());
        let description = string("description")?.unwrap_or_default();
        Ok(PipelineConfig {
            source: source.to_string(),
            config_dir,
            name,
            description,
            detector,
            motion,
            associator,
            tracker,
            locate,
            occlusion,
            segmenter,
            input,
        })
    }

    /// The build context for a sequence folder: variables `sequence`, `sequence_dir`, `config_dir`,
    /// `seq_length`.
    pub fn context(
        &self,
        sequence_dir: &Path,
        seq_name: &str,
        seq_length: Option<u32>,
        frame_rate: Option<f64>,
    ) -> BuildContext {
        let mut ctx = BuildContext::new(self.source.clone())
            .with_var("sequence", seq_name)
            .with_var("sequence_dir", sequence_dir.display().to_string())
            .with_var("config_dir", self.config_dir.display().to_string());
        if let Some(n) = seq_length {
            ctx = ctx.with_var("seq_length", n.to_string());
        }
        ctx.frame_rate = frame_rate;
        ctx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "name = \"base\"\ndescription = \"the base\"\n\
        [detector]\nkind = \"motfile\"\npath = \"det.txt\"\n\
        [associator]\nkind = \"byte\"\nmatch_thresh = 0.8\nlow_thresh = 0.1\n\
        [motion]\nkind = \"ecc\"\ndownscale = 2\n\
        [tracker]\ntrack_buffer = 30\n";

    fn err(files: &[(&str, &str)], path: &str) -> String {
        PipelineConfig::from_embedded(files, path)
            .expect_err("should fail")
            .to_string()
    }

    #[test]
    fn embedded_base_merges_relative_to_the_referring_path() {
        let files = [
            ("main.toml", BASE),
            (
                "ablation/variant.toml",
                "base = \"../main.toml\"\n[associator]\nmatch_thresh = 0.9\n\
                 [motion]\nkind = \"imu\"\nmodel = \"rotation\"\n[tracker]\ntrack_buffer = 60\n",
            ),
        ];
        let c = PipelineConfig::from_embedded(&files, "ablation/variant.toml").unwrap();
        assert_eq!(c.name, "variant", "a base's name is not inherited");
        assert_eq!(c.description, "");
        assert_eq!(c.source, "<embedded ablation/variant.toml>");
        assert_eq!(c.detector["path"].as_str(), Some("det.txt"));
        // Keys here replace keys there; the rest of the table merges.
        assert_eq!(c.associator["match_thresh"].as_float(), Some(0.9));
        assert_eq!(c.associator["low_thresh"].as_float(), Some(0.1));
        // Another `kind` replaces the whole table.
        let m = c.motion.as_ref().unwrap();
        assert_eq!(m["kind"].as_str(), Some("imu"));
        assert!(!m.contains_key("downscale"));
        assert_eq!(c.tracker.track_buffer, 60);
        // The base itself reads on its own, with its own name.
        let b = PipelineConfig::from_embedded(&files, "./main.toml").unwrap();
        assert_eq!(b.name, "base");
        assert_eq!(b.source, "<embedded main.toml>");
    }

    #[test]
    fn embedded_base_cycle_is_an_error_naming_the_embedded_path() {
        let files = [
            ("a.toml", "base = \"sub/b.toml\"\n"),
            ("sub/b.toml", "base = \"../a.toml\"\n"),
        ];
        let e = err(&files, "a.toml");
        assert!(e.contains("<embedded a.toml>"), "{e}");
        assert!(e.contains("loops back"), "{e}");
        let selfish = [("x.toml", "base = \"./x.toml\"\n")];
        let e = err(&selfish, "x.toml");
        assert!(
            e.contains("<embedded x.toml>") && e.contains("loops back"),
            "{e}"
        );
    }

    #[test]
    fn missing_embedded_base_or_file_is_an_error_naming_it() {
        let files = [("ablation/v.toml", "base = \"../gone.toml\"\n")];
        let e = err(&files, "ablation/v.toml");
        assert!(e.contains("<embedded gone.toml>"), "{e}");
        assert!(e.contains("no such embedded config"), "{e}");
        assert!(e.contains("ablation/v.toml"), "lists what is embedded: {e}");
        let e = err(&files, "nope.toml");
        assert!(e.contains("<embedded nope.toml>"), "{e}");
    }

    #[test]
    fn embedded_errors_name_the_embedded_path() {
        let files = [
            ("main.toml", BASE),
            ("bad.toml", "base = \"main.toml\"\n[tracker\n"),
            ("num.toml", "base = 3\n"),
        ];
        let e = err(&files, "bad.toml");
        assert!(e.contains("<embedded bad.toml>:"), "{e}");
        let e = err(&files, "num.toml");
        assert!(
            e.contains("<embedded num.toml>") && e.contains("file name"),
            "{e}"
        );
    }

    #[test]
    fn name_and_description_must_be_strings() {
        for (key, value) in [
            ("name", "[nan, nan]"),
            ("description", "nan"),
            ("name", "3"),
        ] {
            let text = BASE.replace(
                &format!(
                    "{key} = \"{}\"",
                    if key == "name" { "base" } else { "the base" }
                ),
                &format!("{key} = {value}"),
            );
            let e = PipelineConfig::from_str(&text, "c.toml")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("c.toml") && e.contains(&format!("`{key}` must be a string")),
                "{key} = {value}: {e}"
            );
        }
        let c = PipelineConfig::from_str(BASE, "c.toml").unwrap();
        assert_eq!(
            (c.name.as_str(), c.description.as_str()),
            ("base", "the base")
        );
    }

    #[test]
    fn config_files_and_their_bases_are_read_bounded() {
        let dir =
            std::env::temp_dir().join(format!("rotrack-config-bounded-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A base that never ends, a config that is a device, a config over the limit.
        let cfg = dir.join("zero.toml");
        std::fs::write(&cfg, "base = \"/dev/zero\"\n").unwrap();
        let e = read_config_table(&cfg).unwrap_err().to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("not a regular file"),
            "{e}"
        );
        let e = read_config_table(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let big = dir.join("big.toml");
        let f = std::fs::File::create(&big).unwrap();
        f.set_len(rotrack_core::fs::MAX_CONFIG_BYTES + 1).unwrap();
        let e = read_config_table(&big).unwrap_err().to_string();
        assert!(
            e.contains("big.toml") && e.contains("over the limit"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn normalize_folds_dots() {
        assert_eq!(
            normalize(Path::new("ablation/../botsort.toml")),
            "botsort.toml"
        );
        assert_eq!(normalize(Path::new("./a/./b.toml")), "a/b.toml");
        assert_eq!(normalize(Path::new("../x.toml")), "../x.toml");
        assert_eq!(normalize(Path::new("a/../../x.toml")), "../x.toml");
    }
}
