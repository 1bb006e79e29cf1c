//! Validating a config without running it (what `rotrack check` runs): every component table names
//! a registered kind and its fields are valid, nested tables that name a kind (`motion.smoother`,
//! `detector.backend`) included, with the inference backend's own rules: a `fallback` list of kinds
//! or tables, each checked as a backend, and `kind = "auto"`, which takes only `threads` and must be
//! valid for every backend it may pick ([`rotrack_infer::AUTO_ORDER`]). With a sequence, the whole
//! pipeline is built for it, opened as [`run_sequence`](crate::run_sequence) opens it (any folder or
//! recording, with the config's `[source]` options).

use std::path::Path;

use rotrack_core::registry::factories;
use rotrack_io::FrameSource;

use crate::config::PipelineConfig;
use crate::run::sequence_name;
use crate::step::Pipeline;

/// Why a config was refused. The messages are those of `rotrack check`.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// A component table without a `kind`.
    #[error("missing `kind` for {at} in {file}")]
    MissingKind {
        /// The TOML path of the table (`detector.backend`).
        at: String,
        /// The config it is in ([`PipelineConfig::source`]).
        file: String,
    },
    /// A `kind` that no linked plugin registered for the role.
    #[error("unknown kind `{kind}` for {at} in {file}; registered: {}", registered.join(", "))]
    UnknownKind {
        /// The kind named.
        kind: String,
        /// The TOML path of the table.
        at: String,
        /// The config it is in.
        file: String,
        /// The kinds registered for the role.
        registered: Vec<&'static str>,
    },
    /// A table whose fields its kind refuses, or a malformed `fallback`; `kind` is the kind
    /// checked, `None` for a `fallback` that is no list of kinds or tables.
    #[error("invalid config for {at}{} in {file}: {message}", kind.as_ref().map(|k| format!(" `{k}`")).unwrap_or_default())]
    Invalid {
        /// The TOML path of the table (`detector.backend.fallback[1]`).
        at: String,
        /// The kind checked.
        kind: Option<String>,
        /// The config it is in.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A `kind = "auto"` backend with a key other than `threads`.
    #[error(
        "invalid config for {at} `auto` in {file}: `auto` takes only `threads` (it picks among {}); \
         found `{key}`: name a kind to set its options",
        rotrack_infer::AUTO_ORDER.join(", ")
    )]
    AutoKey {
        /// The TOML path of the table.
        at: String,
        /// The config it is in.
        file: String,
        /// The key found.
        key: String,
    },
    /// A `kind = "auto"` backend whose options one of the backends it may pick refuses.
    #[error("invalid config for {at} `auto` (as `{backend}`) in {file}: {message}")]
    AutoInvalid {
        /// The TOML path of the table.
        at: String,
        /// The backend that refused.
        backend: &'static str,
        /// The config it is in.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// Reading the config's tables, opening the sequence or building the pipeline for it.
    #[error(transparent)]
    Core(#[from] rotrack_core::Error),
}

/// One table that [`PipelineConfig::check`] checked.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedTable {
    /// The role it was checked as (`detector`, `smoother`, `backend`, ...).
    pub role: String,
    /// The TOML path (`detector.backend.fallback[0]`).
    pub at: String,
    /// Its kind.
    pub kind: String,
}

/// The sequence a config was built for by [`PipelineConfig::check_sequence`].
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltFor {
    /// The sequence's name ([`sequence_name`]).
    pub name: String,
    /// Its frame count.
    pub frames: u32,
    /// Its frame rate (the pipeline was built for it).
    pub frame_rate: f64,
}

/// What a successful check covered.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CheckReport {
    /// Every table checked, in stage order (a table's nested tables after it).
    pub tables: Vec<CheckedTable>,
    /// The sequence the pipeline was built for, with [`PipelineConfig::check_sequence`].
    pub built_for: Option<BuiltFor>,
}

impl PipelineConfig {
    /// Checks every component table: the kind is registered and its fields are valid (nested tables
    /// and the backend rules included, see the [module docs](self)). Only the kinds of the plugins
    /// linked into this program are known.
    pub fn check(&self) -> Result<CheckReport, CheckError> {
        let mut report = CheckReport::default();
        for c in self.components()? {
            check_table(c.role, c.at, &c.table, &self.source, &mut report.tables)?;
        }
        Ok(report)
    }

    /// [`check`](Self::check), then builds the whole pipeline for the sequence at `sequence` (loads
    /// det files, models, GMC files), opened as [`run_sequence`](crate::run_sequence) opens it.
    pub fn check_sequence(&self, sequence: &Path) -> Result<CheckReport, CheckError> {
        let mut report = self.check()?;
        let mut source = rotrack_io::open_sequence_with(sequence, &self.input)?;
        report.built_for = Some(self.build_for(source.as_mut())?);
        Ok(report)
    }

    /// Builds the pipeline for an opened source, as a run over it would ([`Pipeline::build_offline`]
    /// in the source's build context), and drops it.
    fn build_for(&self, source: &mut dyn FrameSource) -> Result<BuiltFor, CheckError> {
        let info = source.info().clone();
        let dir = source.dir().to_path_buf();
        let name = sequence_name(&dir);
        if !(info.frame_rate.is_finite() && info.frame_rate > 0.0) {
            return Err(rotrack_core::Error::component(
                "pipeline",
                format!("frame rate must be positive, got {}", info.frame_rate),
            )
            .into());
        }
        let ctx = self.context(&dir, &name, Some(info.seq_length), Some(info.frame_rate));
        Pipeline::build_offline(self, &ctx, info.frame_rate)?;
        Ok(BuiltFor {
            name,
            frames: info.seq_length,
            frame_rate: info.frame_rate,
        })
    }
}

/// Checks one `{ kind, ... }` table and, recursively, nested tables that name a kind. The role of a
/// nested table is its key (`smoother`, `backend`).
fn check_table(
    role: &str,
    at: &str,
    t: &toml::Table,
    file: &str,
    checked: &mut Vec<CheckedTable>,
) -> Result<(), CheckError> {
    let kind = t
        .get("kind")
        .and_then(|k| k.as_str())
        .ok_or_else(|| CheckError::MissingKind {
            at: at.into(),
            file: file.into(),
        })?;
    if role == "backend" && kind == "auto" {
        check_auto_backend(at, t, file)?;
        checked.push(CheckedTable {
            role: role.into(),
            at: at.into(),
            kind: kind.into(),
        });
        return Ok(());
    }
    let all = factories();
    let Some(f) = all.iter().find(|f| f.role == role && f.kind == kind) else {
        return Err(CheckError::UnknownKind {
            kind: kind.into(),
            at: at.into(),
            file: file.into(),
            registered: all
                .iter()
                .filter(|f| f.role == role)
                .map(|f| f.kind)
                .collect(),
        });
    };
    let mut fields = t.clone();
    fields.remove("kind");
    let mut nested = Vec::new();
    if role == "backend" {
        // `fallback`: the backends tried in order when this one fails to load (the loader's key).
        if let Some(list) = fields.remove("fallback") {
            let toml::Value::Array(list) = list else {
                return Err(CheckError::Invalid {
                    at: at.into(),
                    kind: None,
                    file: file.into(),
                    message: "`fallback` must be a list".into(),
                });
            };
            for (i, entry) in list.iter().enumerate() {
                let entry_at = format!("{at}.fallback[{i}]");
                let table = match entry {
                    toml::Value::String(kind) => {
                        toml::Table::from_iter([("kind".to_string(), kind.clone().into())])
                    }
                    toml::Value::Table(t) => t.clone(),
                    other => {
                        return Err(CheckError::Invalid {
                            at: entry_at,
                            kind: None,
                            file: file.into(),
                            message: format!(
                                "expected a kind or a table, found {}",
                                other.type_str()
                            ),
                        })
                    }
                };
                check_table("backend", &entry_at, &table, file, &mut nested)?;
            }
        }
    }
    if let Err(e) = (f.check)(&fields) {
        return Err(CheckError::Invalid {
            at: at.into(),
            kind: Some(kind.into()),
            file: file.into(),
            message: config_message(e),
        });
    }
    checked.push(CheckedTable {
        role: role.into(),
        at: at.into(),
        kind: kind.into(),
    });
    checked.append(&mut nested);
    for (k, v) in t {
        if let toml::Value::Table(sub) = v {
            if sub.contains_key("kind") {
                check_table(k, &format!("{at}.{k}"), sub, file, checked)?;
            }
        }
    }
    Ok(())
}

/// `kind = "auto"`: at most `threads`, valid for each backend `auto` may pick.
fn check_auto_backend(at: &str, t: &toml::Table, file: &str) -> Result<(), CheckError> {
    let mut fields = t.clone();
    fields.remove("kind");
    if let Some(k) = fields.keys().find(|k| *k != "threads") {
        return Err(CheckError::AutoKey {
            at: at.into(),
            file: file.into(),
            key: k.clone(),
        });
    }
    for f in factories()
        .iter()
        .filter(|f| f.role == "backend" && rotrack_infer::AUTO_ORDER.contains(&f.kind))
    {
        if let Err(e) = (f.check)(&fields) {
            return Err(CheckError::AutoInvalid {
                at: at.into(),
                backend: f.kind,
                file: file.into(),
                message: config_message(e),
            });
        }
    }
    Ok(())
}

/// The message of a factory's check error, without the role and file it would name.
fn config_message(e: rotrack_core::Error) -> String {
    match e {
        rotrack_core::Error::Config { message, .. } => message,
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(t: &str) -> Result<Vec<CheckedTable>, CheckError> {
        let t: toml::Table = toml::from_str(t).unwrap();
        let mut checked = Vec::new();
        check_table("backend", "detector.backend", &t, "x.toml", &mut checked)?;
        Ok(checked)
    }

    #[test]
    fn tables_without_a_kind_or_with_an_unknown_kind_are_refused() {
        let e = check("threads = 2").unwrap_err();
        assert_eq!(
            e.to_string(),
            "missing `kind` for detector.backend in x.toml"
        );
        let e = check("kind = \"no-such-backend\"").unwrap_err();
        assert!(
            e.to_string().starts_with(
                "unknown kind `no-such-backend` for detector.backend in x.toml; registered:"
            ),
            "{e}"
        );
        assert!(matches!(e, CheckError::UnknownKind { .. }));
    }

    #[test]
    fn auto_takes_only_threads() {
        let e = check("kind = \"auto\"\nthreads = 2\nlibrary = \"x\"").unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid config for detector.backend `auto` in x.toml: `auto` takes only `threads` \
             (it picks among ort, native, tract); found `library`: name a kind to set its options"
        );
        let checked = check("kind = \"auto\"\nthreads = 2").unwrap();
        assert_eq!(
            checked,
            [CheckedTable {
                role: "backend".into(),
                at: "detector.backend".into(),
                kind: "auto".into()
            }]
        );
    }

    #[test]
    fn a_fallback_must_be_a_list_of_kinds_or_tables() {
        let e = check("kind = \"auto\"\nfallback = 3").unwrap_err();
        assert!(
            matches!(e, CheckError::AutoKey { ref key, .. } if key == "fallback"),
            "{e}"
        );
        // The registry of this test binary has no backends: the kind is unknown before its
        // `fallback` is read, so the list's own rules are checked through `Invalid`'s message.
        let e = CheckError::Invalid {
            at: "detector.backend".into(),
            kind: None,
            file: "x.toml".into(),
            message: "`fallback` must be a list".into(),
        };
        assert_eq!(
            e.to_string(),
            "invalid config for detector.backend in x.toml: `fallback` must be a list"
        );
        let e = CheckError::Invalid {
            at: "detector.backend".into(),
            kind: Some("ort".into()),
            file: "x.toml".into(),
            message: "bad".into(),
        };
        assert_eq!(
            e.to_string(),
            "invalid config for detector.backend `ort` in x.toml: bad"
        );
    }
}
