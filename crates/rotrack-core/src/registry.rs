//! The component registry: plugins submit one [`ComponentFactory`] per `(role, kind)` with
//! [`register_component!`](crate::register_component), and pipelines build components from TOML
//! tables by kind name.
//!
//! A component table is `{ kind = "...", <config fields>... }`. The factory deserializes the fields
//! (without `kind`) into the component's own `Config` type, which should carry `#[serde(default)]` and
//! `#[serde(deny_unknown_fields)]` so that a misspelt key is an error naming the field. Nested
//! components (e.g. `[motion.smoother]`) are fields of type `Option<toml::Table>` that the factory
//! builds through [`BuildContext::build`].
//!
//! Registrations live in plugin crates that must be linked: the `rotrack` facade crate references
//! each enabled plugin (`use plugin as _;`), so depend on it (not on a bare plugin list) and call
//! `rotrack::link()` to keep registrations from being dropped by the linker.

use std::any::Any;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::roles::{
    Associator, Detector, MotionCompensator, OcclusionDetector, PointLocator, Segmenter, Smoother,
};

/// A trait-object type that is a pipeline role, with the role's name in configs.
pub trait Role: Any {
    /// The role's name (`detector`, `motion`, ...).
    const NAME: &'static str;
}

impl Role for dyn Detector {
    const NAME: &'static str = "detector";
}
impl Role for dyn MotionCompensator {
    const NAME: &'static str = "motion";
}
impl Role for dyn Smoother {
    const NAME: &'static str = "smoother";
}
impl Role for dyn Associator {
    const NAME: &'static str = "associator";
}
impl Role for dyn OcclusionDetector {
    const NAME: &'static str = "occlusion";
}
impl Role for dyn Segmenter {
    const NAME: &'static str = "segmenter";
}
impl Role for dyn PointLocator {
    const NAME: &'static str = "locate";
}

/// The type-erased output of a factory: a `Box<Box<dyn Role>>`.
pub type AnyComponent = Box<dyn Any + Send>;

/// Builds a component from its config table (without `kind`).
pub type BuildFn = fn(&toml::Table, &BuildContext) -> Result<AnyComponent>;

/// One registered component kind.
pub struct ComponentFactory {
    /// The role name ([`Role::NAME`]).
    pub role: &'static str,
    /// The kind name used in configs.
    pub kind: &'static str,
    /// One line on what it is.
    pub summary: &'static str,
    /// The config keys with their defaults, for `rotrack list`.
    pub defaults: fn() -> toml::Table,
    /// The factory.
    pub build: BuildFn,
    /// Validates the fields (unknown keys, types, [`ranges`](Self::ranges) and the component's own
    /// consistency checks) without building anything or reading any file.
    pub check: fn(&toml::Table) -> Result<()>,
    /// The stated ranges of its numeric options (checked by [`check`](Self::check) and before
    /// every build; printed by `rotrack list`).
    pub ranges: &'static [crate::options::Rule],
}

inventory::collect!(ComponentFactory);

/// Every registered factory, sorted by role then kind.
pub fn factories() -> Vec<&'static ComponentFactory> {
    let mut v: Vec<_> = inventory::iter::<ComponentFactory>.into_iter().collect();
    v.sort_by(|a, b| (a.role, a.kind).cmp(&(b.role, b.kind)));
    v
}

/// The words in backticks after "expected" in a config error (serde names the allowed variants
/// of an enum and the known fields of a table that way).
fn expected_words(message: &str) -> Vec<String> {
    let Some((_, tail)) = message.split_once("expected") else {
        return Vec::new();
    };
    // `a`, `b` or `c`: words in backticks while what separates them is a list's punctuation.
    let parts: Vec<&str> = tail.split('`').collect();
    let mut words = Vec::new();
    for (i, w) in parts.iter().enumerate().skip(1).step_by(2) {
        words.push(w.to_string());
        match parts.get(i + 1) {
            Some(&", ") | Some(&" or ") | Some(&", or ") if i + 2 < parts.len() => {}
            _ => break,
        }
    }
    words
}

/// The allowed strings of the string option `key` of component `f` (whose defaults are
/// `defaults`), as the component's own check states them when given a value it cannot accept
/// (serde names an enum's variants); `None` for a free string (a path, a name).
pub fn string_choices(
    f: &ComponentFactory,
    defaults: &toml::Table,
    key: &str,
) -> Option<Vec<String>> {
    let mut t = defaults.clone();
    t.insert(key.into(), "\u{1}not a choice".into());
    let message = probe(f, t)?;
    if !message.contains("unknown variant") {
        return None;
    }
    Some(expected_words(&message)).filter(|w| !w.is_empty())
}

/// Every key component `f` accepts, as its own check names them for an unknown key (serde lists
/// a table's fields); empty when the check does not say.
pub fn accepted_keys(f: &ComponentFactory, defaults: &toml::Table) -> Vec<String> {
    let mut t = defaults.clone();
    t.insert("zz_not_a_key".into(), 0.into());
    match probe(f, t) {
        Some(m) if m.contains("unknown field `zz_not_a_key`") => expected_words(&m),
        _ => Vec::new(),
    }
}

/// The component's check of `t` (with its `kind`, or without where the component's table does
/// not take it): the error message, if any.
fn probe(f: &ComponentFactory, mut t: toml::Table) -> Option<String> {
    let without = (f.check)(&t).err().map(|e| e.to_string());
    t.insert("kind".into(), f.kind.into());
    let with = (f.check)(&t).err().map(|e| e.to_string());
    // The probe's own error is the one that names the probe: prefer the run where `kind` was
    // not the complaint.
    match (without, with) {
        (Some(a), Some(b)) if a.contains("unknown field `kind`") => Some(b).or(Some(a)),
        (Some(a), Some(b)) if b.contains("unknown field `kind`") => Some(a).or(Some(b)),
        (a, b) => b.or(a),
    }
}

/// The kinds registered for `role`, sorted.
pub fn kinds(role: &str) -> Vec<&'static str> {
    factories()
        .into_iter()
        .filter(|f| f.role == role)
        .map(|f| f.kind)
        .collect()
}

/// What factories may know about the place they are built for: the config file (for error
/// messages), and variables substituted into string fields such as paths.
#[derive(Debug, Clone, Default)]
pub struct BuildContext {
    /// The config file name, or `<inline>`.
    pub source: String,
    /// Variables for [`BuildContext::expand`]: `sequence` (name), `sequence_dir`, `config_dir`, ...
    pub vars: BTreeMap<String, String>,
    /// The frame rate of the sequence, when known.
    pub frame_rate: Option<f64>,
}

impl BuildContext {
    /// A context for a config read from `source`.
    pub fn new(source: impl Into<String>) -> Self {
        BuildContext {
            source: source.into(),
            ..Default::default()
        }
    }

    /// Adds a variable.
    pub fn with_var(mut self, key: &str, value: impl Into<String>) -> Self {
        self.vars.insert(key.to_string(), value.into());
        self
    }

    /// Replaces every `{name}` in `s` by the variable `name`; an unknown variable is an error.
    pub fn expand(&self, s: &str) -> Result<String> {
        let mut out = String::with_capacity(s.len());
        let mut rest = s;
        while let Some(start) = rest.find('{') {
            out.push_str(&rest[..start]);
            let after = &rest[start + 1..];
            let Some(end) = after.find('}') else {
                out.push_str(&rest[start..]);
                return Ok(out);
            };
            let name = &after[..end];
            match self.vars.get(name) {
                Some(v) => out.push_str(v),
                None => {
                    return Err(Error::Config {
                        role: "path".into(),
                        kind: s.to_string(),
                        source_name: self.source.clone(),
                        message: format!(
                            "unknown variable `{{{name}}}`; known: {}",
                            self.vars
                                .keys()
                                .map(|k| format!("{{{k}}}"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    })
                }
            }
            rest = &after[end + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    /// Expands variables in a path string.
    pub fn path(&self, s: &str) -> Result<PathBuf> {
        Ok(PathBuf::from(self.expand(s)?))
    }

    /// Builds a component of role `R` from `table` (which holds `kind`). `at` is the table's TOML path
    /// (e.g. `motion.smoother`), used in errors.
    pub fn build<R: Role + ?Sized>(&self, table: &toml::Table, at: &str) -> Result<Box<R>> {
        let registered = || kinds(R::NAME).join(", ");
        let kind = match table.get("kind") {
            Some(toml::Value::String(k)) => k.as_str(),
            Some(other) => {
                return Err(Error::Config {
                    role: at.to_string(),
                    kind: other.to_string(),
                    source_name: self.source.clone(),
                    message: "`kind` must be a string".into(),
                })
            }
            None => {
                return Err(Error::MissingKind {
                    role: at.to_string(),
                    source_name: self.source.clone(),
                    registered: registered(),
                })
            }
        };
        let factory = factories()
            .into_iter()
            .find(|f| f.role == R::NAME && f.kind == kind)
            .ok_or_else(|| Error::UnknownKind {
                role: at.to_string(),
                kind: kind.to_string(),
                source_name: self.source.clone(),
                registered: registered(),
            })?;
        let mut fields = table.clone();
        fields.remove("kind");
        let ctx = BuildContext {
            source: self.source.clone(),
            ..self.clone()
        };
        let any =
            (factory.build)(&fields, &ctx).map_err(|e| annotate(e, at, kind, &self.source))?;
        any.downcast::<Box<R>>()
            .map(|b| *b)
            .map_err(|_| Error::Config {
                role: at.to_string(),
                kind: kind.to_string(),
                source_name: self.source.clone(),
                message: format!("factory did not produce a {}", R::NAME),
            })
    }

    /// Builds an optional nested component; `None` when the table is absent.
    pub fn build_optional<R: Role + ?Sized>(
        &self,
        table: Option<&toml::Table>,
        at: &str,
    ) -> Result<Option<Box<R>>> {
        table.map(|t| self.build::<R>(t, at)).transpose()
    }
}

/// Gives a nested error the outer table's path when it did not name one.
fn annotate(e: Error, at: &str, kind: &str, source: &str) -> Error {
    match e {
        Error::Config {
            role,
            kind: k,
            source_name,
            message,
        } if role.is_empty() => Error::Config {
            role: at.to_string(),
            kind: if k.is_empty() { kind.to_string() } else { k },
            source_name: if source_name.is_empty() {
                source.to_string()
            } else {
                source_name
            },
            message,
        },
        other => other,
    }
}

/// Deserializes a component config from its fields. Used by [`register_component!`](crate::register_component).
pub fn parse_config<C: DeserializeOwned>(fields: &toml::Table) -> Result<C> {
    toml::Value::Table(fields.clone())
        .try_into::<C>()
        .map_err(|e| {
            let message = e.to_string().trim().to_string();
            Error::Config {
                role: String::new(),
                kind: String::new(),
                source_name: String::new(),
                message: blame_key::<C>(fields, &message).unwrap_or(message),
            }
        })
}

/// The key a config error is about, when the error does not say (serde loses the key of a
/// `#[serde(flatten)]`ed field, e.g. the shared gyro-model keys): the one key that alone gives the
/// same error, prefixed to it (`` `gyro_scale`: invalid length 2 ``). `None` when the message
/// already names something or no single key reproduces it.
fn blame_key<C: DeserializeOwned>(fields: &toml::Table, message: &str) -> Option<String> {
    if message.contains('`') {
        return None;
    }
    fields.iter().find_map(|(k, v)| {
        let mut one = toml::Table::new();
        one.insert(k.clone(), v.clone());
        match toml::Value::Table(one).try_into::<C>() {
            Err(e) if e.to_string().trim() == message => Some(format!("`{k}`: {message}")),
            _ => None,
        }
    })
}

/// Checks fields against a component's ranges, as a config error the registry annotates with the
/// table, the kind and the file. Used by [`register_component!`](crate::register_component).
pub fn check_ranges(rules: &[crate::options::Rule], fields: &toml::Table) -> Result<()> {
    crate::options::check_rules(rules, fields).map_err(|message| Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message,
    })
}

/// The defaults of a config type as a TOML table (fields that are `None` by default are absent).
pub fn defaults_of<C: Default + Serialize>() -> toml::Table {
    toml::Table::try_from(C::default()).unwrap_or_default()
}

/// Wraps a built component for the registry. Used by [`register_component!`](crate::register_component).
pub fn erase<R: Role + ?Sized>(component: Box<R>) -> AnyComponent
where
    Box<R>: Send,
{
    Box::new(component)
}

/// Reads and parses a TOML config file, naming the file in errors. The file must be a regular
/// file of at most [`MAX_CONFIG_BYTES`](crate::fs::MAX_CONFIG_BYTES) (a device, a FIFO or a
/// folder is refused before it is opened).
pub fn read_toml(path: &Path) -> Result<toml::Table> {
    let text = crate::fs::read_text_limited(path, crate::fs::MAX_CONFIG_BYTES)?;
    parse_toml(&text, &path.display().to_string())
}

/// Parses TOML text; `source` names it in errors (with line and column).
pub fn parse_toml(text: &str, source: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].lines().count().max(1))
            .unwrap_or(0);
        Error::parse(source, line, e.message().to_string())
    })
}

/// Registers a component kind for a role.
///
/// ```ignore
/// rotrack_core::register_component! {
///     role: dyn rotrack_core::Detector,
///     kind: "motfile",
///     summary: "detections from a MOTChallenge det.txt",
///     config: MotFileConfig,
///     ranges: MOTFILE_RANGES,          // optional: &'static [options::Rule]
///     validate: MotFileConfig::check,  // optional: fn(&MotFileConfig) -> Result<()>
///     build: build_motfile,   // fn(MotFileConfig, &BuildContext) -> Result<Box<dyn Detector>>
/// }
/// ```
///
/// `ranges` and `validate` run in `rotrack check` (no file is read) and before every build.
#[macro_export]
macro_rules! register_component {
    (role: $role:ty, kind: $kind:literal, summary: $summary:literal, config: $cfg:ty,
     $(ranges: $ranges:expr,)? $(validate: $validate:expr,)? build: $build:path $(,)?) => {
        $crate::inventory::submit! {
            $crate::registry::ComponentFactory {
                role: <$role as $crate::registry::Role>::NAME,
                kind: $kind,
                summary: $summary,
                defaults: $crate::registry::defaults_of::<$cfg>,
                ranges: $crate::__ranges_or_none!($($ranges)?),
                check: |fields| {
                    let _cfg: $cfg = $crate::registry::parse_config(fields)?;
                    $crate::registry::check_ranges($crate::__ranges_or_none!($($ranges)?), fields)?;
                    $( let v: fn(&$cfg) -> $crate::Result<()> = $validate; v(&_cfg)?; )?
                    Ok(())
                },
                build: |fields, ctx| {
                    let cfg: $cfg = $crate::registry::parse_config(fields)?;
                    $crate::registry::check_ranges($crate::__ranges_or_none!($($ranges)?), fields)?;
                    $( let v: fn(&$cfg) -> $crate::Result<()> = $validate; v(&cfg)?; )?
                    let f: fn($cfg, &$crate::registry::BuildContext) -> $crate::Result<Box<$role>> = $build;
                    Ok($crate::registry::erase::<$role>(f(cfg, ctx)?))
                },
            }
        }
    };
}

/// The `ranges` of [`register_component!`](crate::register_component), none when not given.
#[doc(hidden)]
#[macro_export]
macro_rules! __ranges_or_none {
    () => {
        &[]
    };
    ($ranges:expr) => {
        $ranges
    };
}
