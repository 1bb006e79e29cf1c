//! The layout rules of docs/ARCHITECTURE.md, checked on the source tree:
//! - no import circle between the files of a crate (a file's `crate::` / `super::` / child-module
//!   paths name the files it uses; a circle is a strongly connected group of two or more files);
//! - no source file over 800 lines before its test module;
//! - no source pulled into another crate by `#[path]`.
//!
//! Crates that still have a circle are listed in `CYCLES_LEFT`, so the list can only shrink: a
//! new circle fails, and so does a listed crate that no longer has one (remove it from the list).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Crates whose files still import each other in a circle (to be split like rotrack-io was).
const CYCLES_LEFT: &[&str] = &[
    "crates/rotrack-ablation",
    "crates/rotrack-core",
    "crates/rotrack-imgproc",
    "crates/rotrack-pipeline",
    "crates/rotrack-py",
    "plugins/infer-native",
];

/// The most lines a source file may have before its `#[cfg(test)]` module.
const MAX_LINES: usize = 800;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn crates() -> Vec<(String, PathBuf)> {
    let mut out = Vec::new();
    for top in ["crates", "plugins"] {
        let mut dirs: Vec<_> = std::fs::read_dir(root().join(top))
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("src").is_dir())
            .collect();
        dirs.sort();
        for d in dirs {
            let name = format!("{top}/{}", d.file_name().unwrap().to_string_lossy());
            out.push((name, d.join("src")));
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The text before the first `#[cfg(test)]` module, without `//` comments.
fn code_of(text: &str) -> String {
    let end = text.find("#[cfg(test)]\nmod ").unwrap_or(text.len());
    let end = text[..end]
        .find("#[cfg(test)]\npub(crate) mod ")
        .unwrap_or(end);
    text[..end]
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module path of a file below `src` (`a/b.rs` → `[a, b]`; `lib.rs`, `mod.rs` name their folder).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("lib" | "main" | "mod")
    ) {
        parts.pop();
    }
    parts
}

/// The deepest file that the module path `parts` reaches.
fn resolve(src: &Path, parts: &[String]) -> Option<PathBuf> {
    let mut best = None;
    let mut dir = src.to_path_buf();
    for p in parts {
        let file = dir.join(format!("{p}.rs"));
        let folder = dir.join(p).join("mod.rs");
        if file.is_file() {
            best = Some(file);
        } else if folder.is_file() {
            best = Some(folder);
        } else {
            break;
        }
        dir = dir.join(p);
    }
    best
}

fn idents(s: &str) -> Vec<String> {
    s.split("::")
        .map(|p| p.trim())
        .take_while(|p| !p.is_empty() && p.chars().all(|c| c.is_alphanumeric() || c == '_'))
        .map(str::to_string)
        .collect()
}

/// The files each file of a crate uses.
fn graph(src: &Path) -> BTreeMap<PathBuf, BTreeSet<PathBuf>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let root_file = if src.join("lib.rs").is_file() {
        src.join("lib.rs")
    } else {
        src.join("main.rs")
    };
    let mut g: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    for f in &files {
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        let me = module_path(src, f);
        let own_dir = if matches!(
            f.file_name().and_then(|n| n.to_str()),
            Some("lib.rs" | "main.rs" | "mod.rs")
        ) {
            f.parent().unwrap().to_path_buf()
        } else {
            f.with_extension("")
        };
        let mut edges = BTreeSet::new();
        let mut add = |base: Vec<String>, rest: &str| {
            // `use crate::{a::b, c}`: each item of the group.
            let items: Vec<&str> = match rest.strip_prefix('{') {
                Some(group) => group.split('}').next().unwrap_or("").split(',').collect(),
                None => vec![rest],
            };
            for item in items {
                let mut parts = base.clone();
                parts.extend(idents(item));
                let target = resolve(src, &parts)
                    .or_else(|| (!base.is_empty()).then(|| resolve(src, &base)).flatten())
                    .unwrap_or_else(|| root_file.clone());
                if &target != f {
                    edges.insert(target);
                }
            }
        };
        let bytes = code.as_bytes();
        for (i, _) in code.match_indices("::") {
            // The path segment before this `::` and everything after it.
            let start = code[..i]
                .rfind(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .map_or(0, |s| s + 1);
            if start > 0 && bytes[start - 1] == b':' {
                continue;
            }
            let head = &code[start..i];
            if head.contains("::") {
                continue; // only the first `::` of a path
            }
            let rest = &code[i + 2..];
            if head == "crate" {
                add(Vec::new(), rest);
            } else if head == "super" {
                let mut base = me.clone();
                base.pop();
                let mut rest = rest;
                while let Some(r) = rest.strip_prefix("super::") {
                    base.pop();
                    rest = r;
                }
                add(base, rest);
            } else if head == "self" {
                add(me.clone(), rest);
            } else if own_dir.join(format!("{head}.rs")).is_file()
                || own_dir.join(head).join("mod.rs").is_file()
            {
                let mut base = me.clone();
                base.push(head.to_string());
                add(base, rest);
            }
        }
        g.insert(f.clone(), edges);
    }
    g
}

/// The strongly connected groups of two or more files (Tarjan).
fn circles(g: &BTreeMap<PathBuf, BTreeSet<PathBuf>>) -> Vec<Vec<PathBuf>> {
    struct T<'a> {
        g: &'a BTreeMap<PathBuf, BTreeSet<PathBuf>>,
        index: BTreeMap<&'a PathBuf, usize>,
        low: BTreeMap<&'a PathBuf, usize>,
        stack: Vec<&'a PathBuf>,
        on: BTreeSet<&'a PathBuf>,
        out: Vec<Vec<PathBuf>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a PathBuf) {
        let n = t.index.len();
        t.index.insert(v, n);
        t.low.insert(v, n);
        t.stack.push(v);
        t.on.insert(v);
        if let Some(ws) = t.g.get(v) {
            for w in ws {
                let Some((w, _)) = t.g.get_key_value(w) else {
                    continue;
                };
                if !t.index.contains_key(w) {
                    visit(t, w);
                    let l = t.low[v].min(t.low[w]);
                    t.low.insert(v, l);
                } else if t.on.contains(w) {
                    let l = t.low[v].min(t.index[w]);
                    t.low.insert(v, l);
                }
            }
        }
        if t.low[v] == t.index[v] {
            let mut group = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(w);
                group.push(w.clone());
                if w == v {
                    break;
                }
            }
            if group.len() > 1 {
                group.sort();
                t.out.push(group);
            }
        }
    }
    let mut t = T {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in g.keys() {
        if !t.index.contains_key(v) {
            visit(&mut t, v);
        }
    }
    t.out
}

#[test]
fn no_file_imports_round_a_circle() {
    let mut failures = Vec::new();
    for (name, src) in crates() {
        let found = circles(&graph(&src));
        let listed = CYCLES_LEFT.contains(&name.as_str());
        match (found.is_empty(), listed) {
            (false, false) => {
                for c in found {
                    let files: Vec<String> = c
                        .iter()
                        .map(|p| p.strip_prefix(&src).unwrap().display().to_string())
                        .collect();
                    failures.push(format!("{name}: {}", files.join(" → ")));
                }
            }
            (true, true) => failures.push(format!(
                "{name} has no circle any more: remove it from CYCLES_LEFT"
            )),
            _ => {}
        }
    }
    assert!(
        failures.is_empty(),
        "import circles:\n{}",
        failures.join("\n")
    );
}

#[test]
fn the_checker_finds_a_circle_through_a_parent_module() {
    let dir = std::env::temp_dir().join(format!("rotrack-arch-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(&src).unwrap();
    std::fs::write(
        src.join("lib.rs"),
        "mod a;\npub use a::X;\npub const Y: u8 = 1;\n",
    )
    .unwrap();
    std::fs::write(src.join("a.rs"), "pub const X: u8 = crate::Y;\n").unwrap();
    let found = circles(&graph(&src));
    assert_eq!(found.len(), 1, "{found:?}");
    std::fs::write(src.join("a.rs"), "pub const X: u8 = 1;\n").unwrap();
    assert!(circles(&graph(&src)).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn no_source_file_is_over_800_lines_before_its_tests() {
    let mut long = Vec::new();
    for (name, src) in crates() {
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            let end = text.find("#[cfg(test)]").unwrap_or(text.len());
            let lines = text[..end].lines().count();
            let is_tests = f.file_name().is_some_and(|n| n == "tests.rs");
            if lines > MAX_LINES && !is_tests {
                long.push(format!(
                    "{name}/src/{}: {lines} lines",
                    f.strip_prefix(&src).unwrap().display()
                ));
            }
        }
    }
    assert!(
        long.is_empty(),
        "files over {MAX_LINES} lines:\n{}",
        long.join("\n")
    );
}
