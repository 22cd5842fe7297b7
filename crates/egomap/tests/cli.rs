//! The binary as a command-line tool: what happens around its output.

use std::process::{Command, Stdio};

use egomap_format::{write_object, DescriptorKind, Dims, FileKind, TrainingStats, Vocabulary};

/// `egomap inspect FILE | head`: the reader goes away before egomap writes. The process must
/// end quietly (SIGPIPE, as other tools do), not panic in `println!`.
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_ends_the_process_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.egv");
    let k = 4u32;
    let v = Vocabulary {
        kind: DescriptorKind::Sift,
        dim: 128,
        k,
        centroids: vec![0.5; (k * 128) as usize],
        marginals: vec![0.25; k as usize],
        seed: 1,
        stats: TrainingStats::default(),
    };
    let dims = Dims {
        descriptor_len: 128,
        vocab_size: k,
        vocab_fingerprint: v.fingerprint(),
    };
    write_object(&path, FileKind::Vocabulary, "cli test", dims, &v).unwrap();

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
