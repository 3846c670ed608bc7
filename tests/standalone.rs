//! The repository stands alone: no tracked file reaches into the team's sibling
//! folder of shared data and tools, so a clone on its own builds, tests and runs.
//! Only the benchmark records may name it, as where the measured meshes were read.

use std::path::Path;
use std::process::Command;

/// The sibling folder's relative path, spelled so this file does not name it.
fn needle() -> String {
    ["..", "shared"].join("/")
}

/// The benchmark records `docs/benchmarks.md` cites (`docs/bench-*.json`), which
/// keep the paths the measured meshes were read from.
fn is_benchmark_doc(path: &str) -> bool {
    path.starts_with("docs/bench-") && path.ends_with(".json")
}

fn tracked_files(root: &Path) -> Vec<String> {
    let out = Command::new("git")
        .args(["ls-files", "-z"])
        .current_dir(root)
        .output()
        .expect("git runs (the check needs a git checkout)");
    assert!(
        out.status.success(),
        "git ls-files failed in {} (not a git checkout?): {}",
        root.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .expect("tracked paths are UTF-8")
        .split('\0')
        .filter(|p| !p.is_empty())
        .map(str::to_owned)
        .collect()
}

fn names_needle(root: &Path, path: &str, needle: &[u8]) -> bool {
    match std::fs::read(root.join(path)) {
        Ok(bytes) => bytes.windows(needle.len()).any(|w| w == needle),
        // A tracked file deleted in the work tree names nothing.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(e) => panic!("{path}: {e}"),
    }
}

#[test]
fn no_tracked_file_but_the_benchmark_records_names_the_shared_folder() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let needle = needle();
    let files = tracked_files(root);
    assert!(files.len() > 50, "only {} tracked files?", files.len());
    let offenders: Vec<&String> = files
        .iter()
        .filter(|p| !is_benchmark_doc(p) && names_needle(root, p, needle.as_bytes()))
        .collect();
    assert!(
        offenders.is_empty(),
        "these tracked files name {needle}, so a clone without it would break: {offenders:?}"
    );
    // The search finds what it looks for: the oldest benchmark record names it.
    assert!(names_needle(
        root,
        "docs/bench-2026-12-14.json",
        needle.as_bytes()
    ));
}
