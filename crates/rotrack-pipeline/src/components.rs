//! The component tables of a config, in stage order, as the pipeline builds them.

use rotrack_core::{Error, Result};

use crate::config::PipelineConfig;
use crate::points::{locate_table, split_schedule};

/// One component table of a config: its role, where it sits in the file, and the table with its
/// `kind`.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentTable {
    /// The role (`detector`, `motion`, `smoother`, ...), as registered.
    pub role: &'static str,
    /// The TOML path (`motion.smoother`), for errors.
    pub at: &'static str,
    /// The table, `kind` included.
    pub table: toml::Table,
}

impl PipelineConfig {
    /// Whether the config locates 3D target points (a `[locate]` or `[occlusion]` table).
    pub fn locates(&self) -> bool {
        self.locate.is_some() || self.occlusion.is_some()
    }

    /// Every component table of the config, in stage order, as the pipeline builds them:
    /// `[motion.smoother]` split from `[motion]` (the smoothing stage wraps any motion kind), and
    /// `[locate]` with its default kind.
    pub fn components(&self) -> Result<Vec<ComponentTable>> {
        let entry = |role, at, table: &toml::Table| ComponentTable {
            role,
            at,
            table: table.clone(),
        };
        let mut out = vec![entry("detector", "detector", &self.detector)];
        if let Some(m) = &self.motion {
            let mut m = m.clone();
            let smoother = m.remove("smoother");
            out.push(entry("motion", "motion", &m));
            match smoother {
                Some(toml::Value::Table(t)) => out.push(entry("smoother", "motion.smoother", &t)),
                Some(other) => {
                    return Err(Error::Config {
                        role: "motion.smoother".into(),
                        kind: String::new(),
                        source_name: self.source.clone(),
                        message: format!("must be a table, found {}", other.type_str()),
                    })
                }
                None => {}
            }
        }
        out.push(entry("associator", "associator", &self.associator));
        if self.locates() {
            let t = locate_table(self.locate.as_ref());
            out.push(entry("locate", "locate", &t));
        }
        if let Some(t) = &self.occlusion {
            out.push(entry("occlusion", "occlusion", t));
        }
        if let Some(t) = &self.segmenter {
            // `run`, `queue` and `lag_frames` are the pipeline's (when the segmenter runs).
            let (t, _) = split_schedule(t, &self.source)?;
            out.push(entry("segmenter", "segmenter", &t));
        }
        Ok(out)
    }
}
