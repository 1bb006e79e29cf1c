//! Helpers the CLI's integration tests share (each test file includes this module; not every file
//! uses every helper).
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `rotrack args` in `cwd`: (success, stdout, stderr).
pub fn rotrack_in(args: &[&str], cwd: &Path) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Writes a MOTChallenge sequence of `frames` frames at `seq` (`seqinfo.ini` and `det/det.txt`):
/// two boxes walking across, fast to track and long to run.
pub fn long_sequence(seq: &Path, frames: u32) {
    std::fs::create_dir_all(seq.join("det")).unwrap();
    std::fs::write(
        seq.join("seqinfo.ini"),
        format!(
            "[Sequence]\nname=L\nimDir=img1\nframeRate=30\nseqLength={frames}\nimWidth=640\n\
             imHeight=480\nimExt=.jpg\n"
        ),
    )
    .unwrap();
    let mut w = std::io::BufWriter::new(std::fs::File::create(seq.join("det/det.txt")).unwrap());
    for f in 1..=frames {
        let x = (f % 500) as f64;
        writeln!(w, "{f},-1,{x},100,40,90,0.9").unwrap();
        writeln!(w, "{f},-1,{},300,40,90,0.8", 500.0 - x).unwrap();
    }
}

/// `<dir>/c.toml`: detections from `det.txt`, ByteTrack association (the cheapest tracker).
pub fn motfile_config(dir: &Path) -> PathBuf {
    let c = dir.join("c.toml");
    std::fs::write(
        &c,
        "[detector]\nkind = \"motfile\"\n[associator]\nkind = \"byte\"\n",
    )
    .unwrap();
    c
}
