//! Pose files the parser must refuse, each with the line and what was expected, and
//! odd ones it must take (a byte-order mark). Made from the shipped sessions.

use std::path::{Path, PathBuf};

use resect::interact::pose_file::PoseFile;

fn fixture(dir: &str, name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/poses")
        .join(dir)
        .join(name)
}

/// Every refused file: its name, the line the error names, and words it must say.
const REFUSED: &[(&str, usize, &[&str])] = &[
    (
        "buttons_not_obj.poses",
        2,
        &["buttons", "expected an object"],
    ),
    ("buttons_null.poses", 2, &["buttons", "expected an object"]),
    ("dup_devices.poses", 1, &["\"pen\" is listed twice"]),
    ("dupkey_t.poses", 2, &["key \"t\" appears twice"]),
    ("huge_pos.poses", 2, &["pen.p[0]", "within ±10000 m"]),
    (
        "pose_extra_key.poses",
        2,
        &["pen: unknown key \"zz\"", "p or q"],
    ),
    (
        "unknown_button.poses",
        2,
        &["unknown key \"trigger\"", "tip or secondary"],
    ),
    (
        "unknown_header_key.poses",
        1,
        &["unknown field `opps`", "ops"],
    ),
    ("e3_pen_3e38.poses", 56, &["pen.p[", "within ±10000 m"]),
    ("e1_head_1e39.poses", 2, &["head.p[1]", "within ±10000 m"]),
];

#[test]
fn malformed_pose_files_are_refused_with_file_and_line() {
    for (name, line, words) in REFUSED {
        let path = fixture("bad", name);
        let e = PoseFile::read(&path).expect_err(name).to_string();
        let at = format!("{}:{line}: ", path.display());
        assert!(e.starts_with(&at), "{name}: {e}");
        for w in *words {
            assert!(e.contains(w), "{name}: '{e}' lacks '{w}'");
        }
    }
    // Every file in the folder is covered above.
    let mut names: Vec<String> = std::fs::read_dir(fixture("bad", ""))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut listed: Vec<String> = REFUSED.iter().map(|r| r.0.to_string()).collect();
    listed.sort();
    assert_eq!(names, listed);
}

#[test]
fn a_byte_order_mark_is_accepted() {
    let f = PoseFile::read(fixture("odd", "bom.poses")).unwrap();
    assert_eq!(f.samples.len(), 1);
    assert_eq!(f.header.mesh.as_deref(), Some("phantom:5000"));
}

#[test]
fn header_operations_beyond_the_plan_limit_are_refused() {
    let path = fixture("client", "ops66.poses");
    let e = PoseFile::read(&path).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:1: ", path.display()))
            && e.contains("66 operations")
            && e.contains("at most 64"),
        "{e}"
    );
}

#[test]
fn a_position_beyond_f32_in_millimetres_names_its_line() {
    // The original of the undo case: the pen 1e39 m away during a drag.
    let path = fixture("client", "f1_undo_stuck.poses");
    let e = PoseFile::read(&path).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:71: pen.p[0]", path.display())),
        "{e}"
    );
}

/// Runs `resect replay --no-render ARGS` and returns (success, stderr).
fn replay(args: &[&str], session: &Path) -> (bool, String) {
    let out_dir = std::env::temp_dir().join(format!("resect-timing-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_resect"))
        .args(["replay", "--no-render", "--out"])
        .arg(&out_dir)
        .args(args)
        .arg(session)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&out_dir);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn replay_refuses_frame_rates_it_cannot_keep() {
    let session = fixture("odd", "bom.poses");
    for (fps, want) in [
        ("NaN", "above 0 and at most 1000"),
        ("inf", "above 0 and at most 1000"),
        ("0", "above 0 and at most 1000"),
        ("-30", "above 0 and at most 1000"),
        ("5000", "above 0 and at most 1000"),
        ("30fps", "not a number of frames per second"),
    ] {
        let (ok, err) = replay(&[&format!("--fps={fps}")], &session);
        assert!(
            !ok && err.contains("--fps") && err.contains(want),
            "--fps {fps}: {err}"
        );
    }
}

#[test]
fn replay_refuses_a_session_too_long_to_step() {
    // Valid as a file: two samples 10⁹ s apart.
    let session = fixture("odd", "huge_t2.poses");
    PoseFile::read(&session).unwrap();
    let (ok, err) = replay(&[], &session);
    assert!(!ok, "{err}");
    assert!(
        err.contains("huge_t2.poses")
            && err.contains("spans 1000000000 s")
            && err.contains("--fps"),
        "{err}"
    );
}
