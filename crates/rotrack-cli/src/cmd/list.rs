//! `rotrack list`: the registered components of every role, with their config keys, defaults and
//! the stated range of each numeric key.

use rotrack::core::registry;

/// Arguments of `rotrack list`.
#[derive(clap::Args)]
pub struct Args {
    /// Only this role (e.g. `motion`).
    #[arg(long)]
    pub role: Option<String>,
}

/// The allowed strings of the `[tracker]` table's string options.
const TRACKER_CHOICES: &[(&str, &str)] = &[
    ("kalman", "xywh | xyah"),
    ("output", "confirmed | tracked"),
    ("iou", "continuous | plus-one"),
    ("removal", "immediate | reference"),
];

/// Prints every role, its kinds, their summaries and config keys with defaults.
pub fn run(args: Args) -> anyhow::Result<()> {
    let factories = registry::factories();
    if let Some(role) = &args.role {
        let mut roles: Vec<&str> = factories.iter().map(|f| f.role).collect();
        roles.push("tracker");
        roles.sort_unstable();
        roles.dedup();
        if !roles.contains(&role.as_str()) {
            anyhow::bail!(
                "--role `{role}` is not a role; the roles are {}",
                roles.join(", ")
            );
        }
    }
    if args.role.as_deref().is_none_or(|r| r == "tracker") {
        // Not a plugin: the tracker's own table, built into every pipeline.
        outln!("[tracker]")?;
        outln!("  (built in)   track lifecycle and Kalman filter (the [tracker] table of every config)")?;
        let defaults = toml::Table::try_from(rotrack::track::TrackerConfig::default())?;
        for (k, v) in &defaults {
            let range = rotrack::core::options::rule_for(rotrack::track::TRACKER_RANGES, k)
                .map(|r| r.range.describe())
                .or_else(|| {
                    TRACKER_CHOICES
                        .iter()
                        .find(|(key, _)| key == k)
                        .map(|(_, c)| format!("one of {c}"))
                });
            match range {
                Some(r) => outln!("      {k} = {v}    # {r}")?,
                None => outln!("      {k} = {v}")?,
            }
        }
        if args.role.is_some() {
            return Ok(());
        }
    }
    let mut last_role = "";
    for f in factories.iter().copied() {
        if args.role.as_deref().is_some_and(|r| r != f.role) {
            continue;
        }
        if f.role != last_role {
            outln!("[{}]", f.role)?;
            last_role = f.role;
        }
        outln!("  {:<12} {}", f.kind, f.summary)?;
        let defaults = (f.defaults)();
        for (k, v) in &defaults {
            let rule = registry_rule(f, k).or_else(|| {
                v.is_str()
                    .then(|| string_choices(f, &defaults, k))
                    .flatten()
                    .map(|c| format!("one of {}", c.join(" | ")))
            });
            match rule {
                Some(range) => outln!("      {k} = {v}    # {range}")?,
                None => outln!("      {k} = {v}")?,
            }
        }
        // Keys without a default (optional ones): ranged ones with their range, the others as
        // the component's own check names them.
        for r in f.ranges.iter().filter(|r| !defaults.contains_key(r.key)) {
            outln!("      {} (optional)    # {}", r.key, r.range.describe())?;
        }
        for k in all_keys(f, &defaults)
            .iter()
            .filter(|k| k.as_str() != "kind" && !defaults.contains_key(k.as_str()))
            .filter(|k| f.ranges.iter().all(|r| r.key != k.as_str()))
        {
            outln!("      {k} (optional)")?;
        }
        if f.role == "segmenter" && last_kind_of_role(&factories, f) {
            outln!("  (every kind: the pipeline's schedule keys of [segmenter])")?;
            outln!("      run = \"sync\"    # one of sync | async (a worker thread; masks applied when they come back)")?;
            outln!("      queue = 2    # an integer in [1, 64]; only with run = \"async\"")?;
            outln!("      lag_frames (optional)    # an integer in [1, 10000]: apply each mask this many frames after its request (reproducible); only with run = \"async\"")?;
        }
        if f.role == "backend" && last_kind_of_role(&factories, f) {
            outln!("  (every kind, and kind = \"auto\": the first that starts)")?;
            outln!("      fallback (optional)    # a list of backend tables tried in order when this one cannot start")?;
        }
    }
    Ok(())
}

/// Whether `f` is the last factory of its role (where the role's common keys are printed).
fn last_kind_of_role(all: &[&registry::ComponentFactory], f: &registry::ComponentFactory) -> bool {
    all.iter()
        .rfind(|g| g.role == f.role)
        .is_some_and(|g| g.kind == f.kind)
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

/// The allowed strings of option `key`, as the component's own check states them when given a
/// value it cannot accept.
fn string_choices(
    f: &registry::ComponentFactory,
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

/// Every key the component accepts, as its own check names them for an unknown key.
fn all_keys(f: &registry::ComponentFactory, defaults: &toml::Table) -> Vec<String> {
    let mut t = defaults.clone();
    t.insert("zz_not_a_key".into(), 0.into());
    match probe(f, t) {
        Some(m) if m.contains("unknown field `zz_not_a_key`") => expected_words(&m),
        _ => Vec::new(),
    }
}

/// The component's check of `t` (with its `kind`, or without where the component's table does
/// not take it): the error message, if any.
fn probe(f: &registry::ComponentFactory, mut t: toml::Table) -> Option<String> {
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

/// The stated range of `key` in words, when the component states one.
fn registry_rule(f: &registry::ComponentFactory, key: &str) -> Option<String> {
    rotrack::core::options::rule_for(f.ranges, key).map(|r| r.range.describe())
}
