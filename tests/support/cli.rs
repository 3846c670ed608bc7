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
