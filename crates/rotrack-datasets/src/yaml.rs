//! The small YAML subset of the ASL `sensor.yaml` files (EuRoC), parsed with file and line in errors.

use std::path::{Path, PathBuf};

use rotrack_core::{Error, Result};
use rotrack_source::strip_bom;

/// The YAML subset of the ASL `sensor.yaml` files: nested block mappings (`key: value`, `key:` opening
/// a nested mapping), flow lists `[...]` that may span lines, plain multi-line scalars, `#` comments.
/// Keys are stored with their parents, dot-joined (`T_BS.data`).
pub(crate) struct Yaml {
    pub(crate) path: PathBuf,
    /// (dotted key, value text, 1-based line of the key)
    entries: Vec<(String, String, usize)>,
}

impl Yaml {
    pub(crate) fn parse(text: &str, path: &Path) -> Result<Yaml> {
        let err = |line: usize, m: String| Error::parse(path, line, m);
        let mut entries: Vec<(String, String, usize)> = Vec::new();
        // Open parent mappings: (indent of the key, key).
        let mut parents: Vec<(usize, String)> = Vec::new();
        // An open flow list: (entry index, bracket depth, line it started on).
        let mut open_list: Option<(usize, i64, usize)> = None;
        // The last scalar entry and its key's indent, for plain multi-line scalars.
        let mut last_scalar: Option<(usize, usize)> = None;
        for (i, raw) in strip_bom(text).lines().enumerate() {
            let line = i + 1;
            let content = strip_comment(raw);
            if let Some((idx, depth, _)) = open_list.as_mut() {
                *depth += bracket_balance(content);
                entries[*idx].1.push(' ');
                entries[*idx].1.push_str(content.trim());
                if *depth <= 0 {
                    open_list = None;
                }
                continue;
            }
            let trimmed = content.trim();
            if trimmed.is_empty() {
                continue;
            }
            if content.starts_with('%') || trimmed == "---" || trimmed == "..." {
                continue;
            }
            let indent = content.len() - content.trim_start_matches([' ', '\t']).len();
            if content[..indent].contains('\t') {
                return Err(err(line, "tabs are not allowed in YAML indentation".into()));
            }
            let Some((key, value)) = split_key(trimmed) else {
                // A continuation of a plain scalar, when indented below its key.
                if let Some((idx, key_indent)) = last_scalar {
                    if indent > key_indent && !trimmed.starts_with(['[', '-', '{']) {
                        entries[idx].1.push(' ');
                        entries[idx].1.push_str(trimmed);
                        continue;
                    }
                }
                return Err(err(
                    line,
                    format!("expected `key: value`, found `{trimmed}`"),
                ));
            };
            while parents.last().is_some_and(|(pi, _)| *pi >= indent) {
                parents.pop();
            }
            let full: String = parents
                .iter()
                .map(|(_, k)| k.as_str())
                .chain(std::iter::once(key.as_str()))
                .collect::<Vec<_>>()
                .join(".");
            if let Some((_, _, first)) = entries.iter().find(|(k, _, _)| *k == full) {
                return Err(err(
                    line,
                    format!("`{full}` is given twice (first on line {first})"),
                ));
            }
            last_scalar = None;
            if value.is_empty() {
                parents.push((indent, key));
                entries.push((full, String::new(), line));
                continue;
            }
            let idx = entries.len();
            entries.push((full, value.to_string(), line));
            if value.starts_with('[') {
                let d = bracket_balance(value);
                if d > 0 {
                    open_list = Some((idx, d, line));
                }
            } else {
                last_scalar = Some((idx, indent));
            }
        }
        if let Some((idx, _, start)) = open_list {
            return Err(err(
                start,
                format!("the list of `{}` is not closed with `]`", entries[idx].0),
            ));
        }
        Ok(Yaml {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// The value of a dotted key (quotes removed) and its line.
    pub(crate) fn get(&self, key: &str) -> Option<(&str, usize)> {
        self.entries
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, l)| (unquote(v.trim()), *l))
    }

    /// A flow list of finite numbers `[a, b, ...]`; `None` when the key is absent.
    pub(crate) fn numbers(&self, key: &str) -> Result<Option<(Vec<f64>, usize)>> {
        let Some((v, line)) = self.get(key) else {
            return Ok(None);
        };
        let err = |m: String| Error::parse(&self.path, line, m);
        let inner = v
            .strip_prefix('[')
            .and_then(|s| s.strip_suffix(']'))
            .ok_or_else(|| err(format!("`{key}` must be a list `[...]`, found `{v}`")))?;
        let mut parts: Vec<&str> = inner.split(',').map(str::trim).collect();
        // A trailing comma (or an empty list) leaves one empty part at the end.
        if parts.last() == Some(&"") {
            parts.pop();
        }
        let mut out = Vec::with_capacity(parts.len());
        for p in parts {
            match p.parse::<f64>() {
                Ok(x) if x.is_finite() => out.push(x),
                _ => return Err(err(format!("`{key}` has `{p}`, not a finite number"))),
            }
        }
        Ok(Some((out, line)))
    }

    /// A single finite number; `None` when the key is absent.
    pub(crate) fn number(&self, key: &str) -> Result<Option<(f64, usize)>> {
        let Some((v, line)) = self.get(key) else {
            return Ok(None);
        };
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Some((x, line))),
            _ => Err(Error::parse(
                &self.path,
                line,
                format!("`{key}` is `{v}`, not a finite number"),
            )),
        }
    }
}

/// The line without a `#` comment (a `#` at the start or after whitespace, outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut prev_space = true;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' && prev_space => return &line[..i],
            None => {}
        }
        prev_space = c.is_whitespace();
    }
    line
}

fn bracket_balance(s: &str) -> i64 {
    s.chars().fold(0, |d, c| match c {
        '[' => d + 1,
        ']' => d - 1,
        _ => d,
    })
}

/// `key: value` or `key:`; the key unquoted. `None` when the line is not a mapping entry.
fn split_key(line: &str) -> Option<(String, &str)> {
    let bytes = line.as_bytes();
    let mut quote: Option<u8> = None;
    for (i, &b) in bytes.iter().enumerate() {
        match quote {
            Some(q) if b == q => quote = None,
            Some(_) => {}
            None if (b == b'"' || b == b'\'') && i == 0 => quote = Some(b),
            None if b == b':' && bytes.get(i + 1).is_none_or(|n| *n == b' ' || *n == b'\t') => {
                let key = unquote(line[..i].trim());
                if key.is_empty() || key.starts_with(['[', '{', '-']) {
                    return None;
                }
                return Some((key.to_string(), line[i + 1..].trim()));
            }
            None => {}
        }
    }
    None
}

fn unquote(s: &str) -> &str {
    for q in ['"', '\''] {
        if let Some(inner) = s.strip_prefix(q).and_then(|r| r.strip_suffix(q)) {
            return inner;
        }
    }
    s
}
