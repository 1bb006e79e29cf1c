//! Whether two paths name the same file, and the check every command makes before it writes: no
//! output may overwrite one of the command's inputs (or another of its outputs).
//!
//! "Same file" is by device and inode on unix (so through symlinks, hard links and `..`), by
//! canonical path elsewhere. A path whose file does not exist yet is compared by its canonical
//! parent folder and its name, so `out/../seq/det/det.txt` and `seq/det/det.txt` clash before
//! either is written.

use std::path::{Component, Path, PathBuf};

/// A path a command reads or writes, with what it is to the command (for messages): an input's
/// role reads as "the detections", an output's as "--out results".
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RolePath {
    /// What the path is, e.g. `the detections` or `--points`.
    pub role: String,
    /// The path as given.
    pub path: PathBuf,
}

impl RolePath {
    /// A path with its role.
    pub fn new(role: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        RolePath {
            role: role.into(),
            path: path.into(),
        }
    }
}

/// An output of a command that would replace one of its inputs or another output.
#[derive(Debug, Clone, thiserror::Error, PartialEq, Eq)]
pub enum ClashError {
    /// An output is an input.
    #[error(
        "{output_role} {} would overwrite {input_role} {} (an input); nothing was written",
        output.display(),
        input.display()
    )]
    Input {
        /// The output's role.
        output_role: String,
        /// The output path.
        output: PathBuf,
        /// The input's role.
        input_role: String,
        /// The input path.
        input: PathBuf,
    },
    /// Two outputs are the same file.
    #[error(
        "{first_role} {} and {second_role} {} are the same file; nothing was written",
        first.display(),
        second.display()
    )]
    Outputs {
        /// The first output's role.
        first_role: String,
        /// The first output path.
        first: PathBuf,
        /// The second output's role.
        second_role: String,
        /// The second output path.
        second: PathBuf,
    },
}

/// How a path is identified: an existing file by its identity, a missing one by its resolved path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Identity {
    #[cfg(unix)]
    Inode(u64, u64),
    #[cfg(not(unix))]
    Canonical(PathBuf),
    Missing(PathBuf),
}

fn identity(path: &Path) -> Identity {
    match std::fs::metadata(path) {
        #[cfg(unix)]
        Ok(m) => {
            use std::os::unix::fs::MetadataExt;
            Identity::Inode(m.dev(), m.ino())
        }
        #[cfg(not(unix))]
        Ok(_) => Identity::Canonical(std::fs::canonicalize(path).unwrap_or_else(|_| lexical(path))),
        Err(_) => Identity::Missing(resolve_missing(path)),
    }
}

/// The absolute path of `path` with `.` and `..` removed by their text (for folders that do not
/// exist either).
fn lexical(path: &Path) -> PathBuf {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    };
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

/// A missing file's path: the canonical form of its nearest existing ancestor, then the rest.
fn resolve_missing(path: &Path) -> PathBuf {
    let abs = lexical(path);
    let mut head = abs.as_path();
    let mut tail = Vec::new();
    loop {
        if let Ok(c) = std::fs::canonicalize(head) {
            let mut p = c;
            for name in tail.iter().rev() {
                p.push(name);
            }
            return p;
        }
        match (head.parent(), head.file_name()) {
            (Some(parent), Some(name)) => {
                tail.push(name.to_os_string());
                head = parent;
            }
            _ => return abs,
        }
    }
}

/// Whether `a` and `b` name the same file (or folder): by device and inode when both exist, by
/// canonical parent and name when neither does; an existing and a missing path never match.
pub fn same_file(a: &Path, b: &Path) -> bool {
    identity(a) == identity(b)
}

/// Refuses a command's outputs when one would overwrite an input or another output; call it before
/// writing anything. The error names both paths and both roles.
pub fn check_outputs(inputs: &[RolePath], outputs: &[RolePath]) -> Result<(), ClashError> {
    let ins: Vec<Identity> = inputs.iter().map(|i| identity(&i.path)).collect();
    let outs: Vec<Identity> = outputs.iter().map(|o| identity(&o.path)).collect();
    for (k, (o, oid)) in outputs.iter().zip(&outs).enumerate() {
        if let Some(i) = inputs.iter().zip(&ins).find(|(_, iid)| *iid == oid) {
            return Err(ClashError::Input {
                output_role: o.role.clone(),
                output: o.path.clone(),
                input_role: i.0.role.clone(),
                input: i.0.path.clone(),
            });
        }
        if let Some((first, _)) = outputs[..k].iter().zip(&outs).find(|(_, fid)| *fid == oid) {
            return Err(ClashError::Outputs {
                first_role: first.role.clone(),
                first: first.path.clone(),
                second_role: o.role.clone(),
                second: o.path.clone(),
            });
        }
    }
    Ok(())
}

/// Every file under `dir` (following symlinks, at most `max_depth` folders deep), for commands that
/// read a sequence folder: each with the role `role_of` gives its path relative to `dir`.
pub fn files_under(
    dir: &Path,
    max_depth: usize,
    role_of: &dyn Fn(&Path) -> String,
) -> Vec<RolePath> {
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), 0usize)];
    while let Some((d, depth)) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            match std::fs::metadata(&p) {
                Ok(m) if m.is_dir() => {
                    if depth < max_depth {
                        stack.push((p, depth + 1));
                    }
                }
                Ok(_) => {
                    let rel = p.strip_prefix(dir).unwrap_or(&p).to_path_buf();
                    out.push(RolePath::new(role_of(&rel), p));
                }
                Err(_) => {}
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rotrack-core-fs-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("seq/det")).unwrap();
        std::fs::write(d.join("seq/det/det.txt"), "1,-1,1,1,1,1,1\n").unwrap();
        d
    }

    #[test]
    fn same_file_through_dotdot_symlinks_and_hard_links() {
        let d = tmp("same");
        let det = d.join("seq/det/det.txt");
        assert!(same_file(&det, &d.join("seq/det/../det/./det.txt")));
        assert!(!same_file(&det, &d.join("seq/det")));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(d.join("seq"), d.join("link")).unwrap();
            assert!(same_file(&det, &d.join("link/det/det.txt")));
            std::fs::hard_link(&det, d.join("hard.txt")).unwrap();
            assert!(same_file(&det, &d.join("hard.txt")));
            // A missing file through the symlinked folder is the same missing file.
            assert!(same_file(&d.join("link/new.txt"), &d.join("seq/new.txt")));
            assert!(same_file(
                &d.join("link/a/b.txt"),
                &d.join("seq/a/../a/b.txt")
            ));
        }
        assert!(!same_file(&d.join("seq/new.txt"), &det));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_output_over_an_input_is_refused_naming_both() {
        let d = tmp("check");
        let inputs = [
            RolePath::new("the config", d.join("c.toml")),
            RolePath::new("the detections", d.join("seq/det/det.txt")),
        ];
        let ok = [RolePath::new("--out results", d.join("r.txt"))];
        assert_eq!(check_outputs(&inputs, &ok), Ok(()));
        let bad = [RolePath::new(
            "--out results",
            d.join("seq/../seq/det/det.txt"),
        )];
        let e = check_outputs(&inputs, &bad).unwrap_err().to_string();
        assert!(
            e.starts_with("--out results ")
                && e.contains("would overwrite the detections")
                && e.contains(&d.join("seq/det/det.txt").display().to_string())
                && e.contains("(an input)"),
            "{e}"
        );
        // Missing config and missing output at the same place clash too.
        let e = check_outputs(&inputs, &[RolePath::new("--points", d.join("./c.toml"))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("would overwrite the config"), "{e}");
        let twice = [
            RolePath::new("--out results", d.join("r.txt")),
            RolePath::new("--points", d.join("seq/../r.txt")),
        ];
        let e = check_outputs(&inputs, &twice).unwrap_err().to_string();
        assert!(
            e.contains("--out results") && e.contains("--points") && e.contains("same file"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn files_under_lists_every_file_with_its_role() {
        let d = tmp("walk");
        std::fs::write(d.join("seq/imu.csv"), "").unwrap();
        let mut v = files_under(&d.join("seq"), 4, &|rel| rel.display().to_string());
        v.sort_by(|a, b| a.role.cmp(&b.role));
        let roles: Vec<&str> = v.iter().map(|r| r.role.as_str()).collect();
        assert_eq!(roles, ["det/det.txt", "imu.csv"]);
        let _ = std::fs::remove_dir_all(&d);
    }
}
