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
    for f in factories {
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
            match registry_rule(f, k) {
                Some(range) => outln!("      {k} = {v}    # {range}")?,
                None => outln!("      {k} = {v}")?,
            }
        }
        // Ranged keys without a default (optional ones).
        for r in f.ranges.iter().filter(|r| !defaults.contains_key(r.key)) {
            outln!("      {} (optional)    # {}", r.key, r.range.describe())?;
        }
    }
    Ok(())
}

/// The stated range of `key` in words, when the component states one.
fn registry_rule(f: &registry::ComponentFactory, key: &str) -> Option<String> {
    rotrack::core::options::rule_for(f.ranges, key).map(|r| r.range.describe())
}
