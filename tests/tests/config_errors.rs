//! Bad input: configs and sequence files with errors give clear messages naming the file, the role,
//! the kind or field, and the line.

use std::path::PathBuf;

use rotrack::pipeline::{run_sequence, PipelineConfig, RunOptions};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rotrack-cfgtest-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SEQINFO: &str = "[Sequence]\nname=T\nimDir=img1\nframeRate=30\nseqLength=3\nimWidth=640\nimHeight=480\nimExt=.jpg\n";

fn seq_with_det(name: &str, det: &str) -> PathBuf {
    let d = tmpdir(name);
    std::fs::create_dir_all(d.join("det")).unwrap();
    std::fs::write(d.join("seqinfo.ini"), SEQINFO).unwrap();
    std::fs::write(d.join("det/det.txt"), det).unwrap();
    d
}

fn run_err(cfg_text: &str, seq: &std::path::Path) -> String {
    rotrack::link();
    let cfg = match PipelineConfig::from_str(cfg_text, "x.toml") {
        Ok(c) => c,
        Err(e) => return e.to_string(),
    };
    run_sequence(&cfg, seq, &RunOptions::default())
        .expect_err("should fail")
        .to_string()
}

const GOOD: &str = "[detector]\nkind = \"motfile\"\n[associator]\nkind = \"byte\"\n";

#[test]
fn unknown_kind_lists_registered_kinds() {
    let seq = seq_with_det("kind", "1,-1,1,2,3,4,0.9\n");
    let e = run_err(
        "[detector]\nkind = \"yolo\"\n[associator]\nkind = \"byte\"\n",
        &seq,
    );
    assert!(
        e.contains("unknown kind `yolo` for detector in x.toml"),
        "{e}"
    );
    assert!(e.contains("registered:") && e.contains("motfile"), "{e}");
}

#[test]
fn unknown_field_is_named() {
    let seq = seq_with_det("field", "1,-1,1,2,3,4,0.9\n");
    let e = run_err(
        "[detector]\nkind = \"motfile\"\n[associator]\nkind = \"byte\"\nmatch_threshold = 0.8\n",
        &seq,
    );
    assert!(
        e.contains("associator")
            && e.contains("`byte`")
            && e.contains("match_threshold")
            && e.contains("x.toml"),
        "{e}"
    );
    let e = run_err(&format!("{GOOD}[tracker]\ntrack_bufer = 3\n"), &seq);
    assert!(e.contains("tracker") && e.contains("track_bufer"), "{e}");
    let e = run_err(&format!("{GOOD}[trackr]\n"), &seq);
    assert!(e.contains("trackr"), "{e}");
}

#[test]
fn malformed_toml_names_file_and_line() {
    let seq = seq_with_det("toml", "1,-1,1,2,3,4,0.9\n");
    let e = run_err("[detector]\nkind = \"motfile\"\n[associator\n", &seq);
    assert!(e.contains("x.toml:3"), "{e}");
}

#[test]
fn malformed_det_line_names_file_and_line() {
    let seq = seq_with_det("det", "1,-1,1,2,3,4,0.9\n2,-1,1,2,abc,4,0.9\n");
    let e = run_err(GOOD, &seq);
    assert!(e.contains("det.txt:2") && e.contains("width"), "{e}");
}

#[test]
fn missing_seqinfo_is_named() {
    let d = tmpdir("noseqinfo");
    let e = run_err(GOOD, &d);
    assert!(e.contains("seqinfo.ini"), "{e}");
}

#[test]
fn short_gmc_file_is_an_error_naming_the_file() {
    let seq = seq_with_det("gmc", "1,-1,1,2,3,4,0.9\n");
    std::fs::write(
        seq.join("gmc.txt"),
        "0\t1\t0\t0\t0\t1\t0\n1\t1\t0\t0\t0\t1\t0\n",
    )
    .unwrap();
    let e = run_err(
        &format!("{GOOD}[motion]\nkind = \"replay\"\npath = \"{{sequence_dir}}/gmc.txt\"\n"),
        &seq,
    );
    assert!(
        e.contains("gmc.txt") && e.contains("2 warps") && e.contains("3 frames"),
        "{e}"
    );
}

#[test]
fn unknown_path_variable_is_named() {
    let seq = seq_with_det("var", "1,-1,1,2,3,4,0.9\n");
    let e = run_err("[detector]\nkind = \"motfile\"\npath = \"{seq_dir}/det/det.txt\"\n[associator]\nkind = \"byte\"\n", &seq);
    assert!(
        e.contains("{seq_dir}") && e.contains("{sequence_dir}"),
        "{e}"
    );
}
