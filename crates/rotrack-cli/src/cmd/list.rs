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
        // Options without a default value (absent: off), e.g. the output filter.
        for r in rotrack::track::TRACKER_RANGES
            .iter()
            .filter(|r| !defaults.contains_key(r.key))
        {
            outln!("      {} (optional)    # {}", r.key, r.range.describe())?;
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
                    .then(|| registry::string_choices(f, &defaults, k))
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
        for k in registry::accepted_keys(f, &defaults)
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

/// The stated range of `key` in words, when the component states one.
fn registry_rule(f: &registry::ComponentFactory, key: &str) -> Option<String> {
    rotrack::core::options::rule_for(f.ranges, key).map(|r| r.range.describe())
}
