//! The search space: which config keys a study varies, and how.
//!
//! A space file mirrors the config it tunes: each tuned key sits in its table with a distribution
//! instead of a value.
//!
//! ```toml
//! [associator]
//! high_thresh = { uniform = [0.3, 0.8] }      # a real number, uniform in [lo, hi)
//! match_thresh = { uniform = [0.6, 0.95] }
//! [tracker]
//! track_buffer = { int = [10, 90] }           # an integer in [lo, hi]
//! [detector]
//! score_thresh = { log-uniform = [0.05, 0.5] } # a real number, uniform in log between lo and hi
//! [motion.smoother]
//! window = { choice = [5, 9, 15] }            # one of the values (numbers, strings or booleans)
//! ```
//!
//! A dotted key written whole (`"associator.match_thresh" = { uniform = [0.6, 0.95] }`) is the
//! same key. [`Space::check_against`] checks every key against the base config and the component
//! registry before a trial runs: the table must be one of the base config's component tables (or
//! `[tracker]`), the key one its component accepts, a numeric range inside the key's stated range
//! (`rotrack list` prints them), a choice of the key's type, and the config with each end (or
//! each choice) must pass `rotrack check`.

use std::path::Path;

use rotrack_core::options::{rule_for, Range};
use rotrack_core::registry;
use rotrack_pipeline::PipelineConfig;

use crate::error::{Result, TuneError};

/// How one key is drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum Dist {
    /// A real number uniform in `[lo, hi)`.
    Uniform(f64, f64),
    /// A real number whose logarithm is uniform in `[ln lo, ln hi)` (`0 < lo < hi`).
    LogUniform(f64, f64),
    /// An integer uniform in `[lo, hi]`.
    Int(i64, i64),
    /// One of the values.
    Choice(Vec<toml::Value>),
}

impl Dist {
    /// The name in a space file (`uniform`, `log-uniform`, `int`, `choice`).
    pub fn name(&self) -> &'static str {
        match self {
            Dist::Uniform(..) => "uniform",
            Dist::LogUniform(..) => "log-uniform",
            Dist::Int(..) => "int",
            Dist::Choice(_) => "choice",
        }
    }

    /// The values a check builds the config with: both ends, or every choice.
    pub fn corners(&self) -> Vec<toml::Value> {
        match self {
            Dist::Uniform(lo, hi) | Dist::LogUniform(lo, hi) => {
                vec![toml::Value::Float(*lo), toml::Value::Float(*hi)]
            }
            Dist::Int(lo, hi) => vec![toml::Value::Integer(*lo), toml::Value::Integer(*hi)],
            Dist::Choice(v) => v.clone(),
        }
    }
}

impl std::fmt::Display for Dist {
    /// As in a space file: `uniform [0.6, 0.95]`, `choice [5, 9]`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dist::Uniform(lo, hi) | Dist::LogUniform(lo, hi) => {
                write!(f, "{} [{lo}, {hi}]", self.name())
            }
            Dist::Int(lo, hi) => write!(f, "int [{lo}, {hi}]"),
            Dist::Choice(v) => {
                let items: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                write!(f, "choice [{}]", items.join(", "))
            }
        }
    }
}

/// The distribution names a space file may use.
pub const DIST_NAMES: &[&str] = &["uniform", "log-uniform", "int", "choice"];

/// One tuned key.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// The dotted path of the key in the config (`associator.match_thresh`).
    pub key: String,
    /// How it is drawn.
    pub dist: Dist,
    /// Its value in the base config (or its component's default there), once
    /// [`Space::check_against`] has looked it up; `None` when the key has no default.
    pub base: Option<toml::Value>,
}

impl Param {
    /// Whether `v` is a value this key's distribution can draw.
    pub fn admits(&self, v: &toml::Value) -> bool {
        let num = match v {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        match &self.dist {
            Dist::Uniform(lo, hi) | Dist::LogUniform(lo, hi) => {
                num.is_some_and(|x| (*lo..=*hi).contains(&x))
            }
            Dist::Int(lo, hi) => v.as_integer().is_some_and(|x| (*lo..=*hi).contains(&x)),
            Dist::Choice(c) => c.contains(v),
        }
    }

    /// The table path and the key's own name (`motion.smoother`, `window`).
    pub fn split(&self) -> (&str, &str) {
        self.key.rsplit_once('.').unwrap_or(("", &self.key))
    }
}

/// A search space: the tuned keys in dotted-path order.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    /// The file it was read from (or a name), for errors.
    pub source: String,
    /// The keys, sorted by dotted path.
    pub params: Vec<Param>,
}

impl Space {
    /// Reads a space file.
    pub fn from_file(path: &Path) -> Result<Space> {
        let text = rotrack_core::fs::read_text_limited(path, rotrack_core::fs::MAX_CONFIG_BYTES)?;
        Space::parse(&text, &path.display().to_string())
    }

    /// Parses space text; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<Space> {
        let table = registry::parse_toml(text, source)?;
        let mut params = Vec::new();
        collect(&table, "", source, &mut params)?;
        if params.is_empty() {
            return Err(space_err(
                source,
                "",
                "the space is empty: give at least one key with a distribution, e.g. `[associator]` `match_thresh = { uniform = [0.6, 0.95] }`",
            ));
        }
        params.sort_by(|a, b| a.key.cmp(&b.key));
        if let Some(w) = params.windows(2).find(|w| w[0].key == w[1].key) {
            return Err(space_err(source, &w[0].key, "given twice"));
        }
        Ok(Space {
            source: source.to_string(),
            params,
        })
    }

    /// A canonical text of the space (every key and its distribution), for digests.
    pub fn canonical(&self) -> String {
        self.params
            .iter()
            .map(|p| format!("{} = {:?}\n", p.key, p.dist))
            .collect()
    }

    /// Checks every key against the base config (its merged table `base_table`): see the
    /// [module docs](self). Records each key's value in the base config ([`Param::base`]).
    pub fn check_against(&mut self, base_table: &toml::Table) -> Result<()> {
        let base = PipelineConfig::from_str(
            &toml::to_string(base_table).map_err(|e| space_err(&self.source, "", e))?,
            "the base config",
        )?;
        let components = base.components()?;
        for p in &mut self.params {
            let (table, name) = p.split();
            if table.is_empty() {
                return Err(space_err(
                    &self.source,
                    &p.key,
                    "a tuned key sits in its table (`[associator]` `match_thresh = ...`, or `\"associator.match_thresh\" = ...`)",
                ));
            }
            let spec = KeySpec::find(table, &components)
                .map_err(|m| space_err(&self.source, &p.key, m))?;
            if !spec.known.iter().any(|k| k == name) {
                return Err(space_err(
                    &self.source,
                    &p.key,
                    format!(
                        "not a key of [{table}] ({}); its keys: {}",
                        spec.what,
                        spec.known.join(", ")
                    ),
                ));
            }
            let rule = rule_for(spec.rules, name).map(|r| r.range);
            let base_value =
                get_key(base_table, &p.key).or_else(|| spec.defaults.get(name).cloned());
            check_dist(&p.dist, rule, spec.defaults.get(name))
                .map_err(|m| space_err(&self.source, &p.key, m))?;
            for v in p.dist.corners() {
                let mut t = base_table.clone();
                set_key(&mut t, &p.key, v.clone());
                let text = toml::to_string(&t).map_err(|e| space_err(&self.source, &p.key, e))?;
                PipelineConfig::from_str(&text, "the base config")
                    .map_err(|e| e.to_string())
                    .and_then(|c| c.check().map(|_| ()).map_err(|e| e.to_string()))
                    .map_err(|e| {
                        space_err(
                            &self.source,
                            &p.key,
                            format!("the config with {v} fails: {e}"),
                        )
                    })?;
            }
            p.base = base_value;
        }
        Ok(())
    }
}

fn space_err(file: &str, key: &str, message: impl std::fmt::Display) -> TuneError {
    TuneError::Space {
        file: file.to_string(),
        key: key.to_string(),
        message: message.to_string(),
    }
}

/// Walks the space table: a table with exactly one key, a distribution name, is a leaf.
fn collect(table: &toml::Table, prefix: &str, source: &str, out: &mut Vec<Param>) -> Result<()> {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) if t.keys().any(|n| DIST_NAMES.contains(&n.as_str())) => {
                if t.len() != 1 {
                    let extra: Vec<&str> = t.keys().map(String::as_str).collect();
                    return Err(space_err(
                        source,
                        &key,
                        format!("one distribution per key, found {}", extra.join(", ")),
                    ));
                }
                let (name, arg) = t.iter().next().expect("one entry");
                let dist = parse_dist(name, arg).map_err(|m| space_err(source, &key, m))?;
                out.push(Param {
                    key,
                    dist,
                    base: None,
                });
            }
            toml::Value::Table(t) => collect(t, &key, source, out)?,
            other => {
                return Err(space_err(
                    source,
                    &key,
                    format!(
                    "expected a distribution ({}), e.g. `{{ uniform = [0.6, 0.95] }}`; found {}",
                    DIST_NAMES.join(", "),
                    other.type_str()
                ),
                ))
            }
        }
    }
    Ok(())
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn parse_dist(name: &str, arg: &toml::Value) -> std::result::Result<Dist, String> {
    let pair = |what: &str| -> std::result::Result<(f64, f64), String> {
        match arg.as_array().map(Vec::as_slice) {
            Some([a, b]) => match (number(a), number(b)) {
                (Some(lo), Some(hi)) if lo.is_finite() && hi.is_finite() && lo < hi => Ok((lo, hi)),
                (Some(lo), Some(hi)) => Err(format!(
                    "`{name}` needs lo < hi, both finite; found [{lo}, {hi}]"
                )),
                _ => Err(format!("`{name}` takes two numbers [lo, hi] ({what})")),
            },
            _ => Err(format!("`{name}` takes two numbers [lo, hi] ({what})")),
        }
    };
    match name {
        "uniform" => pair("a real range").map(|(a, b)| Dist::Uniform(a, b)),
        "log-uniform" => {
            let (a, b) = pair("a positive real range")?;
            if a <= 0.0 {
                return Err(format!("`log-uniform` needs 0 < lo; found [{a}, {b}]"));
            }
            Ok(Dist::LogUniform(a, b))
        }
        "int" => match arg.as_array().map(Vec::as_slice) {
            Some([toml::Value::Integer(a), toml::Value::Integer(b)]) if a < b => {
                Ok(Dist::Int(*a, *b))
            }
            Some([toml::Value::Integer(a), toml::Value::Integer(b)]) => {
                Err(format!("`int` needs lo < hi; found [{a}, {b}]"))
            }
            _ => Err("`int` takes two integers [lo, hi]".into()),
        },
        "choice" => {
            let Some(values) = arg.as_array() else {
                return Err("`choice` takes a list of values".into());
            };
            if values.is_empty() {
                return Err("`choice` needs at least one value".into());
            }
            for (i, v) in values.iter().enumerate() {
                if !matches!(
                    v,
                    toml::Value::Integer(_)
                        | toml::Value::Float(_)
                        | toml::Value::String(_)
                        | toml::Value::Boolean(_)
                ) {
                    return Err(format!(
                        "choice {i} is a {}: choices are numbers, strings or booleans",
                        v.type_str()
                    ));
                }
                if values[..i].contains(v) {
                    return Err(format!("choice {v} is given twice"));
                }
                if number(v).is_some_and(|x| !x.is_finite()) {
                    return Err(format!("choice {v} is not finite"));
                }
            }
            let kinds: Vec<&str> = values.iter().map(|v| v.type_str()).collect();
            let numeric = values.iter().all(|v| number(v).is_some());
            if !numeric && kinds.iter().any(|k| *k != kinds[0]) {
                return Err(format!(
                    "choices mix types ({}); give values of one type",
                    kinds.join(", ")
                ));
            }
            Ok(Dist::Choice(values.clone()))
        }
        _ => unreachable!("collect only passes distribution names"),
    }
}

/// What a table's component accepts.
struct KeySpec {
    /// For messages: `byte associator`, `the tracker`.
    what: String,
    defaults: toml::Table,
    rules: &'static [rotrack_core::options::Rule],
    known: Vec<String>,
}

impl KeySpec {
    fn find(
        table: &str,
        components: &[rotrack_pipeline::ComponentTable],
    ) -> std::result::Result<KeySpec, String> {
        if table == "tracker" {
            let defaults = toml::Table::try_from(rotrack_track::TrackerConfig::default())
                .map_err(|e| e.to_string())?;
            let rules = rotrack_track::TRACKER_RANGES;
            let mut known: Vec<String> = defaults.keys().cloned().collect();
            known.extend(rules.iter().map(|r| r.key.to_string()));
            known.sort();
            known.dedup();
            return Ok(KeySpec {
                what: "the tracker".into(),
                defaults,
                rules,
                known,
            });
        }
        let Some(c) = components.iter().find(|c| c.at == table) else {
            let tables: Vec<&str> = std::iter::once("tracker")
                .chain(components.iter().map(|c| c.at))
                .collect();
            return Err(format!(
                "[{table}] is not a component table of the base config; its tables: {}",
                tables.join(", ")
            ));
        };
        let kind = c.table.get("kind").and_then(|k| k.as_str()).unwrap_or("");
        let Some(f) = registry::factories()
            .into_iter()
            .find(|f| f.role == c.role && f.kind == kind)
        else {
            return Err(format!(
                "the base config's [{table}] kind `{kind}` is not registered in this program"
            ));
        };
        let defaults = (f.defaults)();
        let mut known: Vec<String> = defaults.keys().cloned().collect();
        known.extend(f.ranges.iter().map(|r| r.key.to_string()));
        known.extend(
            registry::accepted_keys(f, &defaults)
                .into_iter()
                .filter(|k| k != "kind"),
        );
        known.sort();
        known.dedup();
        Ok(KeySpec {
            what: format!("{kind} {}", f.role),
            defaults,
            rules: f.ranges,
            known,
        })
    }
}

/// Checks a distribution against the key's stated range and the type of its default.
fn check_dist(
    dist: &Dist,
    rule: Option<Range>,
    default: Option<&toml::Value>,
) -> std::result::Result<(), String> {
    let stated = |r: &Range| r.describe();
    let outside = |lo: String, hi: String, r: &Range| {
        format!(
            "the range [{lo}, {hi}] leaves the key's stated range: {}",
            stated(r)
        )
    };
    match dist {
        Dist::Uniform(lo, hi) | Dist::LogUniform(lo, hi) => {
            match rule {
                Some(r @ (Range::Int(..) | Range::Odd(..))) => {
                    return Err(format!(
                        "takes {}: use `int` or `choice`, not `{}`",
                        stated(&r),
                        dist.name()
                    ))
                }
                Some(r @ Range::Reals(_)) => {
                    return Err(format!(
                        "takes {}: it cannot be tuned as one number",
                        stated(&r)
                    ))
                }
                Some(Range::Real(i)) if !(i.contains(*lo) && i.contains(*hi)) => {
                    return Err(outside(lo.to_string(), hi.to_string(), &Range::Real(i)))
                }
                _ => {}
            }
            match default {
                Some(toml::Value::Integer(_)) => Err(format!(
                    "an integer key (default {}): use `int` or `choice`",
                    default.expect("some")
                )),
                Some(
                    v @ (toml::Value::String(_) | toml::Value::Boolean(_) | toml::Value::Array(_)),
                ) => Err(format!("not a number (default {v}): use `choice`")),
                _ => Ok(()),
            }
        }
        Dist::Int(lo, hi) => {
            match rule {
                Some(r @ Range::Odd(..)) => {
                    return Err(format!("takes {}: use `choice` of odd values", stated(&r)))
                }
                Some(r @ Range::Int(a, b)) if *lo < a || *hi > b => {
                    return Err(outside(lo.to_string(), hi.to_string(), &r))
                }
                Some(Range::Real(i)) if !(i.contains(*lo as f64) && i.contains(*hi as f64)) => {
                    return Err(outside(lo.to_string(), hi.to_string(), &Range::Real(i)))
                }
                Some(r @ Range::Reals(_)) => {
                    return Err(format!(
                        "takes {}: it cannot be tuned as one number",
                        stated(&r)
                    ))
                }
                _ => {}
            }
            match default {
                Some(
                    v @ (toml::Value::String(_) | toml::Value::Boolean(_) | toml::Value::Array(_)),
                ) => Err(format!("not a number (default {v}): use `choice`")),
                _ => Ok(()),
            }
        }
        Dist::Choice(values) => {
            for v in values {
                if let Some(r) = rule {
                    r.check("value", v)
                        .map_err(|m| format!("choice {v}: {m}"))?;
                    if number(v).is_none() {
                        return Err(format!(
                            "choice {v} is a {}, the key takes {}",
                            v.type_str(),
                            stated(&r)
                        ));
                    }
                }
                if let Some(d) = default {
                    let ok = match (d, v) {
                        (toml::Value::Float(_), toml::Value::Integer(_)) => true,
                        (a, b) => a.same_type(b),
                    };
                    if !ok {
                        return Err(format!(
                            "choice {v} is a {}, the key takes a {} (default {d})",
                            v.type_str(),
                            d.type_str()
                        ));
                    }
                }
            }
            Ok(())
        }
    }
}

/// Sets the dotted `key` in `table`, creating the tables on its path that are missing.
pub fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().unwrap_or_default();
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        t = entry.as_table_mut().expect("a table");
    }
    t.insert(last.to_string(), value);
}

/// The value of the dotted `key` in `table`, when it is set.
pub fn get_key(table: &toml::Table, key: &str) -> Option<toml::Value> {
    let mut parts = key.split('.').peekable();
    let mut t = table;
    while let Some(p) = parts.next() {
        let v = t.get(p)?;
        if parts.peek().is_none() {
            return Some(v.clone());
        }
        t = v.as_table()?;
    }
    None
}

/// A config value as written in `trials.csv` (strings without their TOML quotes).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}
