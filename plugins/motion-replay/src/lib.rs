//! # rotrack-motion-replay
//!
//! Warps replayed from a file in BoT-SORT's GMC-file format (`tracker/gmc.py`, `file` mode): one line
//! per frame, `index<TAB>h00<TAB>h01<TAB>h02<TAB>h10<TAB>h11<TAB>h12`, the 2x3 affine taking pixels of
//! frame k-1 to frame k (line 0 is frame 1, normally the identity). Useful for deterministic tests,
//! precomputed CMC, and the simulator's true warps. Registered as motion kind `replay`.
//!
//! The file is read and checked when the component is built: every line must have 7 numeric fields,
//! the index must count up from 0, and when the sequence length is known the file must cover it.
//!
//! Config keys (defaults): `path` (required; variables `{sequence}`, `{sequence_dir}`).

use std::path::PathBuf;

use rotrack_core::registry::BuildContext;
use rotrack_core::{Affine2, Error, MotionCompensator, MotionInput, Result, Warp};
use serde::{Deserialize, Serialize};

/// Config of the `replay` motion compensator.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplayConfig {
    /// The GMC file.
    pub path: String,
}

/// Reads a GMC file into one affine per line (the reader lives in `rotrack-io`, shared with the
/// simulator's `gt/warps.txt`).
pub use rotrack_rgbd::read_warps as read_gmc_file;

/// Replays precomputed warps by frame index.
#[derive(Debug)]
pub struct ReplayMotion {
    path: PathBuf,
    warps: Vec<Affine2>,
}

impl ReplayMotion {
    /// Replays `warps` (index 0 = frame 1); `path` names the source in errors.
    pub fn new(path: PathBuf, warps: Vec<Affine2>) -> Self {
        ReplayMotion { path, warps }
    }
}

impl MotionCompensator for ReplayMotion {
    fn estimate(&mut self, input: &MotionInput<'_>) -> Result<Warp> {
        let f = input.frame.index;
        f.checked_sub(1)
            .and_then(|i| self.warps.get(i as usize))
            .map(|a| Warp::Affine(*a))
            .ok_or_else(|| {
                Error::frame(
                    f,
                    format!(
                        "{} has {} warps, none for frame {f}",
                        self.path.display(),
                        self.warps.len()
                    ),
                )
            })
    }

    fn needs_color(&self) -> bool {
        false
    }

    fn failures(&self) -> u64 {
        0
    }
}

fn build(cfg: ReplayConfig, ctx: &BuildContext) -> Result<Box<dyn MotionCompensator>> {
    if cfg.path.is_empty() {
        return Err(Error::Config {
            role: "motion".into(),
            kind: "replay".into(),
            source_name: ctx.source.clone(),
            message: "missing field `path` (the GMC file)".into(),
        });
    }
    let path = ctx.path(&cfg.path)?;
    let warps = read_gmc_file(&path)?;
    if let Some(n) = ctx
        .vars
        .get("seq_length")
        .and_then(|s| s.parse::<usize>().ok())
    {
        if warps.len() < n {
            return Err(Error::parse(
                &path,
                warps.len(),
                format!(
                    "the file has {} warps but the sequence has {n} frames",
                    warps.len()
                ),
            ));
        }
    }
    Ok(Box::new(ReplayMotion::new(path, warps)))
}

rotrack_core::register_component! {
    role: dyn MotionCompensator,
    kind: "replay",
    summary: "warps replayed from a BoT-SORT GMC file (precomputed or true warps)",
    config: ReplayConfig,
    build: build,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_and_checks_gmc_lines() {
        let dir = std::env::temp_dir().join(format!("rotrack-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("gmc.txt");
        std::fs::write(&p, "0\t1\t0\t0\t0\t1\t0\t\n1\t1\t0\t5\t0\t1\t-3\t\n").unwrap();
        let w = read_gmc_file(&p).unwrap();
        assert_eq!(w.len(), 2);
        assert_eq!(w[1], Affine2::translation(5.0, -3.0));
        std::fs::write(&p, "0\t1\t0\t0\t0\t1\t0\n1\t1\tx\t5\t0\t1\t-3\n").unwrap();
        let e = read_gmc_file(&p).unwrap_err().to_string();
        assert!(e.contains("gmc.txt:2") && e.contains("h01"), "{e}");
        std::fs::write(&p, "0\t1\t0\t0\t0\t1\t0\n5\t1\t0\t5\t0\t1\t-3\n").unwrap();
        let e = read_gmc_file(&p).unwrap_err().to_string();
        assert!(
            e.contains("gmc.txt:2") && e.contains("expected index 1"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
