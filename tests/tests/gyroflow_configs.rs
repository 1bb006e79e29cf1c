//! The gyroflow configs (configs/rotrack-gyroflow.toml and its ablation variants) load, and their
//! motion and smoother tables build.

use std::path::Path;

use rotrack::core::registry::BuildContext;
use rotrack::core::{MotionCompensator, Smoother};
use rotrack::pipeline::PipelineConfig;

#[test]
fn gyroflow_configs_build() -> anyhow::Result<()> {
    rotrack::link();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    for f in [
        "rotrack-gyroflow.toml",
        "ablation/rotrack-gyroflow.toml",
        "ablation/rotrack-gyroflow-online.toml",
    ] {
        let path = root.join(f);
        let cfg = PipelineConfig::from_file(&path)?;
        let ctx = BuildContext::new(path.display().to_string());
        let mut kinds = Vec::new();
        for c in cfg.components()? {
            match c.role {
                "motion" => {
                    ctx.build::<dyn MotionCompensator>(&c.table, c.at)?;
                }
                "smoother" => {
                    ctx.build::<dyn Smoother>(&c.table, c.at)?;
                }
                _ => continue,
            }
            kinds.push(
                c.table
                    .get("kind")
                    .and_then(|k| k.as_str())
                    .map(str::to_owned),
            );
        }
        assert_eq!(kinds[0].as_deref(), Some("gyroflow"), "{f}: {kinds:?}");
    }
    Ok(())
}
