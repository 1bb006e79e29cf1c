//! Bad input: every refused row is an error that names the file and the line.

use std::path::{Path, PathBuf};

use rotrack_eval::{evaluate_folder, BenchmarkChoice, SequenceInput};

/// A scratch folder under the system temp dir, removed on drop.
struct Scratch(PathBuf);
impl Scratch {
    fn new(tag: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("rotrack-eval-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}
impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const GT: &str =
    "1,1,10,10,20,40,1,-1,-1,-1\n2,1,12,10,20,40,1,-1,-1,-1\n3,1,14,10,20,40,1,-1,-1,-1\n";

/// Writes a 3-frame sequence `SEQ` with `gt` and a results file with `results`.
fn setup(s: &Scratch, gt: &str, results: &str) -> (PathBuf, PathBuf, PathBuf) {
    let seq = s.0.join("gt").join("SEQ");
    std::fs::create_dir_all(seq.join("gt")).unwrap();
    std::fs::write(
        seq.join("seqinfo.ini"),
        "[Sequence]\nname=SEQ\nimDir=img1\nframeRate=25\nseqLength=3\nimWidth=640\nimHeight=480\nimExt=.jpg\n",
    )
    .unwrap();
    std::fs::write(seq.join("gt").join("gt.txt"), gt).unwrap();
    let res_dir = s.0.join("res");
    std::fs::create_dir_all(&res_dir).unwrap();
    let res = res_dir.join("SEQ.txt");
    std::fs::write(&res, results).unwrap();
    (seq, res, res_dir)
}

fn error_of(tag: &str, gt: &str, results: &str) -> (String, PathBuf, PathBuf) {
    let s = Scratch::new(tag);
    let (seq, res, res_dir) = setup(&s, gt, results);
    let e = SequenceInput::read(&seq, &res)
        .expect_err("must be refused")
        .to_string();
    // The folder runner reports the same error instead of skipping the sequence.
    let folder = evaluate_folder(&s.0.join("gt"), &res_dir, BenchmarkChoice::Auto)
        .expect_err("refused")
        .to_string();
    assert_eq!(e, folder);
    (e, seq.join("gt").join("gt.txt"), res)
}

fn assert_names(e: &str, file: &Path, line: usize, words: &[&str]) {
    let at = format!("{}:{line}:", file.display());
    assert!(e.starts_with(&at), "`{e}` does not start with `{at}`");
    for w in words {
        assert!(e.contains(w), "`{e}` does not mention `{w}`");
    }
}

#[test]
fn frame_beyond_seq_length() {
    let (e, _, res) = error_of(
        "frame",
        GT,
        "1,5,10,10,20,40,1,-1,-1,-1\n4,5,10,10,20,40,1,-1,-1,-1\n",
    );
    assert_names(&e, &res, 2, &["frame 4", "seqLength 3"]);
}

#[test]
fn negative_size() {
    let (e, _, res) = error_of("size", GT, "1,5,10,10,20,40,1\n2,5,10,10,-20,40,1\n");
    assert_names(&e, &res, 2, &["negative", "width -20"]);
}

#[test]
fn non_numeric_field() {
    let (e, _, res) = error_of("nan", GT, "1,5,10,10,20,40,1\n\n2,5,10,ten,20,40,1\n");
    assert_names(&e, &res, 3, &["field 4", "top", "`ten`"]);
}

#[test]
fn duplicate_frame_and_id() {
    let (e, _, res) = error_of(
        "dup",
        GT,
        "1,5,10,10,20,40,1\n2,5,10,10,20,40,1\n2,5,50,10,20,40,1\n",
    );
    assert_names(&e, &res, 3, &["id 5", "frame 2", "line 2"]);
    let gt_dup = format!("{GT}3,1,99,10,20,40,1,-1,-1,-1\n");
    let (e, gt, _) = error_of("gtdup", &gt_dup, "1,5,10,10,20,40,1\n");
    assert_names(&e, &gt, 4, &["id 1", "frame 3", "line 3"]);
}

#[test]
fn too_few_fields() {
    let (e, _, res) = error_of("short", GT, "1,5,10,10\n");
    assert_names(&e, &res, 1, &["at least 7"]);
}

#[test]
fn missing_seqinfo_names_the_sequence() {
    let s = Scratch::new("noini");
    let (seq, res, _) = setup(&s, GT, "1,5,10,10,20,40,1\n");
    std::fs::remove_file(seq.join("seqinfo.ini")).unwrap();
    let e = SequenceInput::read(&seq, &res).unwrap_err().to_string();
    assert!(e.contains("SEQ") && e.contains("seqinfo.ini"), "{e}");
}

#[test]
fn empty_files_are_fine() {
    let s = Scratch::new("empty");
    let (_, _, res_dir) = setup(&s, "", "");
    let r = evaluate_folder(&s.0.join("gt"), &res_dir, BenchmarkChoice::Auto).unwrap();
    assert_eq!(r.sequences.len(), 1);
    assert_eq!(r.combined.scores.hota, 0.0);
}
