//! "Never overwrite an input": the paths each command reads, for [`rotrack::core::fs::check_outputs`]
//! before it writes anything.

use std::path::{Path, PathBuf};

use rotrack::core::fs::{check_outputs, files_under, RolePath};

/// How deep a sequence folder is walked for its files (EuRoC's `mav0/cam0/data/` is 3).
const SEQUENCE_DEPTH: usize = 6;

/// The config file and every file of its `base` chain (each relative to the file naming it).
pub fn config_inputs(config: &Path) -> Vec<RolePath> {
    let mut out = vec![RolePath::new("the config", config)];
    let mut at = config.to_path_buf();
    // The chain is read again only for its `base` names; errors are the config reader's to report.
    for _ in 0..64 {
        let Ok(text) = std::fs::read_to_string(&at) else {
            break;
        };
        let Ok(table) = text.parse::<toml::Table>() else {
            break;
        };
        let Some(base) = table.get("base").and_then(|b| b.as_str()) else {
            break;
        };
        let next = at.parent().unwrap_or(Path::new(".")).join(base);
        if out.iter().any(|r| r.path == next) {
            break;
        }
        out.push(RolePath::new("the base config", &next));
        at = next;
    }
    out
}

/// What a file of a sequence folder is, by its path in the folder.
fn sequence_role(rel: &Path) -> String {
    let name = rel.to_string_lossy().replace('\\', "/");
    match name.as_str() {
        "det/det.txt" => "the detections".into(),
        "gt/gt.txt" => "the ground truth".into(),
        "seqinfo.ini" => "the sequence info".into(),
        "camera.toml" => "the camera file".into(),
        "times.txt" => "the frame times".into(),
        "imu.csv" => "the IMU file".into(),
        _ => format!("the sequence file {name} of"),
    }
}

/// The files a command reads from a sequence: a folder's files (detections, ground truth,
/// seqinfo.ini, camera.toml, times.txt, imu.csv, images, ...), or a recording file itself with the
/// det/ and gt/ of its companion folder.
pub fn sequence_inputs(sequence: &Path) -> Vec<RolePath> {
    let mut out = vec![RolePath::new(
        if sequence.is_file() {
            "the recording"
        } else {
            "the sequence"
        },
        sequence,
    )];
    let role = |rel: &Path| sequence_role(rel);
    if sequence.is_dir() {
        out.extend(files_under(sequence, SEQUENCE_DEPTH, &role));
    } else {
        let companion = rotrack::io::recording::companion_dir(sequence);
        if companion != sequence {
            for sub in ["det", "gt"] {
                let dir = companion.join(sub);
                for mut r in files_under(&dir, 1, &|rel| sequence_role(&Path::new(sub).join(rel))) {
                    r.path = dir.join(r.path.strip_prefix(&dir).unwrap_or(&r.path));
                    out.push(r);
                }
            }
        }
    }
    out
}

/// The existing files in `dir` (not below) whose names `keep` accepts.
pub fn existing_in(dir: &Path, keep: impl Fn(&str) -> bool) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| keep(&e.file_name().to_string_lossy()))
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}

/// Refuses the outputs that would overwrite an input or each other (nothing is written then).
pub fn check(inputs: &[RolePath], outputs: &[RolePath]) -> anyhow::Result<()> {
    check_outputs(inputs, outputs)?;
    Ok(())
}
