//! `rotrack list`: the registered components of every role, with their config keys and defaults.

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
            outln!("      {k} = {v}")?;
        }
    }
    Ok(())
}
