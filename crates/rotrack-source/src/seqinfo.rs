//! The sequence description: a MOTChallenge `seqinfo.ini` and the limits every reader applies.

use std::collections::BTreeMap;
use std::path::Path;

use rotrack_core::{Error, Result};

/// The most frames a sequence may have (`seqLength`, and any frame number in `det.txt`, `gt.txt`
/// or a results file): ten million, 92 hours at 30 fps. The det.txt reader makes one (empty) list
/// per frame, so an unbounded length would let a corrupt file ask for any amount of memory.
pub const MAX_SEQ_LENGTH: u32 = 10_000_000;

/// The largest image side in `seqinfo.ini` (`imWidth`, `imHeight`), pixels.
pub const MAX_IMAGE_SIDE: u32 = 100_000;

/// `text` without a leading UTF-8 byte order mark (which some editors write).
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// The `[Sequence]` section of a MOTChallenge `seqinfo.ini`.
#[derive(Debug, Clone, PartialEq)]
pub struct SeqInfo {
    /// `name`.
    pub name: String,
    /// `imDir` (usually `img1`).
    pub im_dir: String,
    /// `frameRate`.
    pub frame_rate: f64,
    /// `seqLength`: the number of frames.
    pub seq_length: u32,
    /// `imWidth`.
    pub im_width: u32,
    /// `imHeight`.
    pub im_height: u32,
    /// `imExt` (e.g. `.jpg`).
    pub im_ext: String,
}

impl SeqInfo {
    /// Reads `<dir>/seqinfo.ini`: a regular file of at most
    /// [`MAX_DESCRIPTION_BYTES`](rotrack_core::fs::MAX_DESCRIPTION_BYTES).
    pub fn read(dir: &Path) -> Result<SeqInfo> {
        let path = dir.join("seqinfo.ini");
        let text =
            rotrack_core::fs::read_text_limited(&path, rotrack_core::fs::MAX_DESCRIPTION_BYTES)?;
        Self::parse(&text, &path)
    }

    /// Parses the text of a `seqinfo.ini`; `path` names it in errors (with the line). A leading
    /// UTF-8 byte order mark is skipped; the keys must follow a `[Sequence]` header (exactly that
    /// line; no other section); a key given twice is an error; `seqLength` may be at most
    /// [`MAX_SEQ_LENGTH`] (0 is an empty sequence) and `imWidth` / `imHeight` must lie in
    /// `1..=`[`MAX_IMAGE_SIDE`].
    pub fn parse(text: &str, path: &Path) -> Result<SeqInfo> {
        let mut kv: BTreeMap<String, (usize, String)> = BTreeMap::new();
        let mut header: Option<usize> = None;
        for (i, line) in strip_bom(text).lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with(';') || line.starts_with('#') {
                continue;
            }
            if line.starts_with('[') {
                if line != "[Sequence]" {
                    return Err(Error::parse(
                        path,
                        i + 1,
                        format!(
                            "expected the section header `[Sequence]`, found `{}`",
                            line.escape_debug()
                        ),
                    ));
                }
                if let Some(first) = header {
                    return Err(Error::parse(
                        path,
                        i + 1,
                        format!("a second `[Sequence]` header (the first is on line {first})"),
                    ));
                }
                header = Some(i + 1);
                continue;
            }
            if header.is_none() {
                return Err(Error::parse(
                    path,
                    i + 1,
                    format!("`{line}` comes before the `[Sequence]` header"),
                ));
            }
            let Some((k, v)) = line.split_once('=') else {
                return Err(Error::parse(
                    path,
                    i + 1,
                    format!("expected `key=value`, found `{line}`"),
                ));
            };
            let key = k.trim();
            if let Some((first, _)) = kv.get(key) {
                return Err(Error::parse(
                    path,
                    i + 1,
                    format!("duplicate key `{key}` (first given on line {first})"),
                ));
            }
            kv.insert(key.to_string(), (i + 1, v.trim().to_string()));
        }
        if header.is_none() {
            return Err(Error::parse(path, 0, "missing the `[Sequence]` header"));
        }
        let get = |key: &str| -> Result<&(usize, String)> {
            kv.get(key)
                .ok_or_else(|| Error::parse(path, 0, format!("missing key `{key}`")))
        };
        fn num<T: std::str::FromStr>(
            path: &Path,
            key: &str,
            (line, v): &(usize, String),
        ) -> Result<T> {
            v.parse::<T>()
                .map_err(|_| Error::parse(path, *line, format!("`{key}` is not a number: `{v}`")))
        }
        let frame_rate: f64 = num(path, "frameRate", get("frameRate")?)?;
        if !(frame_rate.is_finite() && frame_rate > 0.0) {
            return Err(Error::parse(
                path,
                get("frameRate")?.0,
                "`frameRate` must be positive",
            ));
        }
        let bounded = |key: &str, min: u32, max: u32| -> Result<u32> {
            let entry = get(key)?;
            let v: u32 = num(path, key, entry)?;
            if v > max {
                return Err(Error::parse(
                    path,
                    entry.0,
                    format!("`{key}` = {v} is out of range: must be at most {max}"),
                ));
            }
            if v < min {
                return Err(Error::parse(
                    path,
                    entry.0,
                    format!("`{key}` = {v} is out of range: must be at least {min}"),
                ));
            }
            Ok(v)
        };
        Ok(SeqInfo {
            name: kv.get("name").map(|v| v.1.clone()).unwrap_or_default(),
            im_dir: kv
                .get("imDir")
                .map(|v| v.1.clone())
                .unwrap_or_else(|| "img1".into()),
            frame_rate,
            seq_length: bounded("seqLength", 0, MAX_SEQ_LENGTH)?,
            im_width: bounded("imWidth", 1, MAX_IMAGE_SIDE)?,
            im_height: bounded("imHeight", 1, MAX_IMAGE_SIDE)?,
            im_ext: kv
                .get("imExt")
                .map(|v| v.1.clone())
                .unwrap_or_else(|| ".jpg".into()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seqinfo_missing_key_is_named() {
        let e = SeqInfo::parse(
            "[Sequence]\nname=x\nframeRate=25\n",
            Path::new("s/seqinfo.ini"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("seqLength"), "{e}");
        let s = SeqInfo::parse(
            "[Sequence]\nname=x\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=640\nimHeight=480\nimExt=.jpg\n",
            Path::new("seqinfo.ini"),
        )
        .unwrap();
        assert_eq!(s.seq_length, 3);
        assert_eq!(s.frame_rate, 25.0);
    }

    const SEQINFO: &str = "[Sequence]\nname=x\nimDir=img1\nframeRate=25\nseqLength=3\n\
                           imWidth=640\nimHeight=480\nimExt=.jpg\n";

    #[test]
    fn seqinfo_bounds_seq_length_and_image_size() {
        let p = Path::new("s/seqinfo.ini");
        // About 1e9 frames made the det.txt reader allocate a list per frame (an abort).
        let e = SeqInfo::parse(&SEQINFO.replace("seqLength=3", "seqLength=1000000000"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s/seqinfo.ini:5")
                && e.contains("`seqLength` = 1000000000")
                && e.contains("10000000"),
            "{e}"
        );
        let max = SEQINFO.replace("seqLength=3", &format!("seqLength={MAX_SEQ_LENGTH}"));
        assert_eq!(SeqInfo::parse(&max, p).unwrap().seq_length, MAX_SEQ_LENGTH);
        let e = SeqInfo::parse(&SEQINFO.replace("imWidth=640", "imWidth=4000000000"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s/seqinfo.ini:6") && e.contains("`imWidth`"),
            "{e}"
        );
    }

    #[test]
    fn seqinfo_refuses_a_duplicate_key_naming_file_and_line() {
        let text = SEQINFO.replace("seqLength=3\n", "seqLength=3\nseqLength=300\n");
        let e = SeqInfo::parse(&text, Path::new("s/seqinfo.ini"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s/seqinfo.ini:6")
                && e.contains("duplicate key `seqLength`")
                && e.contains("line 5"),
            "{e}"
        );
    }

    #[test]
    fn seqinfo_needs_its_sequence_header_and_positive_sizes() {
        let p = Path::new("s/seqinfo.ini");
        let bare = SEQINFO.replace("[Sequence]\n", "");
        let e = SeqInfo::parse(&bare, p).unwrap_err().to_string();
        assert!(
            e.contains("s/seqinfo.ini:1") && e.contains("before the `[Sequence]` header"),
            "{e}"
        );
        let e = SeqInfo::parse("; only a comment\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing the `[Sequence]` header"), "{e}");
        for header in ["[Sequence\0]", "[sequence]", "[Sequence", "[Other]"] {
            let text = SEQINFO.replace("[Sequence]", header);
            let e = SeqInfo::parse(&text, p).unwrap_err().to_string();
            assert!(
                e.contains("s/seqinfo.ini:1") && e.contains("`[Sequence]`"),
                "{e}"
            );
        }
        let e = SeqInfo::parse(&format!("{SEQINFO}[Sequence]\n"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s/seqinfo.ini:9") && e.contains("second"), "{e}");
        for (from, to, line) in [
            ("imHeight=480", "imHeight=0", 7),
            ("imWidth=640", "imWidth=0", 6),
        ] {
            let e = SeqInfo::parse(&SEQINFO.replace(from, to), p)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("s/seqinfo.ini:{line}")) && e.contains("at least 1"),
                "{e}"
            );
        }
        // An empty sequence is a sequence.
        let empty = SeqInfo::parse(&SEQINFO.replace("seqLength=3", "seqLength=0"), p).unwrap();
        assert_eq!(empty.seq_length, 0);
        // Leading comments and blank lines before the header are fine.
        assert!(SeqInfo::parse(&format!("; made by hand\n\n{SEQINFO}"), p).is_ok());
    }
}
