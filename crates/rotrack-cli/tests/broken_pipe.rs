//! A closed stdout pipe (`rotrack list | head -1`) ends the command quietly with the status of a
//! program ended by SIGPIPE (141), where `println!` used to panic.

use std::process::{Command, Stdio};

#[test]
fn list_into_a_closed_pipe_ends_quietly() {
    let (reader, writer) = std::io::pipe().unwrap();
    // The reader is gone before the first write, as `head -1` is after its line.
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .arg("list")
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(141), "{:?}: {stderr}", out.status);
    assert!(stderr.is_empty(), "{stderr}");
}

#[test]
fn list_into_an_open_pipe_prints_every_role() {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .arg("list")
        .output()
        .unwrap();
    assert!(out.status.success(), "{:?}", out.status);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.starts_with('[') && stdout.contains("[motion]"),
        "{stdout}"
    );
}

#[test]
fn an_error_with_stderr_closed_is_an_error_exit_not_a_crash() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["check", "/nonexistent/config.toml"])
        .stderr(writer)
        .output()
        .unwrap();
    // 1: the command's error exit; a panic on the closed stderr would exit with 101.
    assert_eq!(out.status.code(), Some(1), "{:?}", out.status);
}
