//! Running the `resect` binary from a test: the output of a command, or of one that
//! must succeed.
#![allow(dead_code)]

use std::process::{Command, Output};

/// The binary under test.
pub const EXE: &str = env!("CARGO_BIN_EXE_resect");

/// Runs `resect` with `args`.
pub fn resect(args: &[&str]) -> Output {
    Command::new(EXE).args(args).output().unwrap()
}

/// Runs `resect` with `args`, which must exit 0 (else the test fails with its stderr).
pub fn ok(args: &[&str]) -> Output {
    let out = resect(args);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `resect` with `args` in `dir` (logs at `warn`): its exit code and its
/// stdout followed by its stderr.
pub fn resect_in(dir: &std::path::Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(EXE)
        .args(args)
        .current_dir(dir)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code(), text)
}
