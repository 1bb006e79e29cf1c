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

/// Prints every role, its kinds, their summaries and config keys with defaults.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut last_role = "";
    for f in registry::factories() {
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
