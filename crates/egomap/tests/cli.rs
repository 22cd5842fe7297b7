//! The binary as a command-line tool: what happens around its output.

use std::process::{Command, Stdio};

mod common;

/// `egomap inspect FILE | head`: the reader goes away before egomap writes. The process must
/// end quietly (SIGPIPE, as other tools do), not panic in `println!`.
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_ends_the_process_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.egv");
    common::vocabulary(&path, 4);

    let mut child = Command::new(env!("CARGO_BIN_EXE_egomap"))
        .arg("inspect")
        .arg(&path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the read end at once: egomap is still starting up, so its first write fails.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        out.status.signal(),
        Some(libc_sigpipe()),
        "{:?} {err}",
        out.status
    );
}

#[cfg(unix)]
fn libc_sigpipe() -> i32 {
    13 // SIGPIPE on Linux and the BSDs
}

/// A frame rate that is not one is refused by the argument parser, naming the flag.
#[test]
fn a_folder_rate_that_is_not_a_rate_is_refused() {
    for bad in ["0", "-5", "nan", "fast"] {
        let out = Command::new(env!("CARGO_BIN_EXE_egomap"))
            .args(["segment", "frames/", "-o", "x.egs"])
            .arg(format!("--folder-fps={bad}"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(
            err.contains("--folder-fps") && err.contains("not a frame rate"),
            "{err}"
        );
    }
}

fn help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_egomap"))
        .args(args)
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The motion stage's threshold and the new-station threshold have their own names, and a
/// flag means one thing on every command.
#[test]
fn the_two_thresholds_have_distinct_names() {
    let run = help(&["run"]);
    assert!(run.contains("--motion-threshold") && run.contains("--station-threshold"));
    let segment = help(&["segment"]);
    assert!(segment.contains("--motion-threshold") && !segment.contains("--station-threshold"));
    for cmd in ["map", "sweep"] {
        let h = help(&[cmd]);
        assert!(h.contains("--station-threshold") && !h.contains("--motion-threshold"));
    }
    // `--threshold` alone is the old name of the station threshold, not of the motion one.
    let out = Command::new(env!("CARGO_BIN_EXE_egomap"))
        .args(["segment", "v.mp4", "-o", "v.egs", "--threshold", "1.01"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--threshold"),
        "{err}"
    );
}

/// Every command that writes takes `-o/--output`, and every option with a default shows it.
#[test]
fn every_command_names_its_output_and_its_defaults_alike() {
    for cmd in [
        &["run"][..],
        &["map"],
        &["segment"],
        &["quantise"],
        &["vocab", "train"],
        &["sweep"],
        &["report"],
        &["demo"],
        &["synth"],
    ] {
        let h = help(cmd);
        assert!(h.contains("-o, --output"), "{cmd:?}: {h}");
    }
    for (cmd, flag) in [
        (&["run"][..], "--station-threshold <"),
        (&["run"], "--motion-threshold <"),
        (&["run"], "--p-detect <"),
        (&["run"], "--revise <"),
        (&["run"], "--checkpoint-every <"),
        (&["segment"], "--motion-threshold <"),
        (&["vocab", "train"], "--max-iter <"),
        (&["vocab", "train"], "--hessian-threshold <"),
        (&["vocab", "train"], "-k, --k <"),
    ] {
        let h = help(cmd);
        let at = h
            .find(flag)
            .unwrap_or_else(|| panic!("{cmd:?} has no {flag}"));
        let rest = &h[at..];
        let end = rest[2..].find("\n  -").map_or(rest.len(), |e| e + 2);
        assert!(
            rest[..end].contains("[default"),
            "{cmd:?} {flag} shows no default: {}",
            &rest[..end]
        );
    }
}
