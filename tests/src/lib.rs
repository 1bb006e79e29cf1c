//! Shared helpers for the integration tests: the workspace's configs, simulated sequences and
//! result rows (the shared data folder is `rotrack_testkit::shared_or_skip`).

use std::path::{Path, PathBuf};

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Generates `frames` frames of a simulator scenario (the text of one of `rotrack_sim::embedded`'s
/// scenarios) with `seed` into `dir/<name>` and returns that folder.
pub fn sim_sequence(
    dir: &Path,
    scenario: &str,
    name: &str,
    seed: u64,
    frames: u32,
) -> anyhow::Result<PathBuf> {
    let s = rotrack_sim::Scenario::parse(scenario, Path::new(name))?;
    let seq = dir.join(name);
    let opts = rotrack_sim::Options {
        frames: Some(frames),
        progress: false,
    };
    rotrack_sim::generate(&s, seed, &seq, &opts)?;
    Ok(seq)
}

/// A config file of the repository.
pub fn config(name: &str) -> PathBuf {
    workspace_root().join("configs").join(name)
}

/// One MOTChallenge result row: `(frame, id)` and `[left, top, width, height, score]`.
pub type ResultRow = ((u32, i64), [f64; 5]);

/// Reads a MOTChallenge results file into rows.
pub fn read_result_rows(path: &Path) -> anyhow::Result<Vec<ResultRow>> {
    let text = std::fs::read_to_string(path)?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let c: Vec<&str> = line.split(',').collect();
        anyhow::ensure!(c.len() >= 7, "{}:{}: short row", path.display(), i + 1);
        let v: Vec<f64> = c[..7]
            .iter()
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()?;
        rows.push(((v[0] as u32, v[1] as i64), [v[2], v[3], v[4], v[5], v[6]]));
    }
    Ok(rows)
}
