//! `resect record` under Xvfb: the desktop mirror runs the client with the mouse
//! emulation, writes a pose file that parses, and that file replays headless.

#[path = "support/xvfb.rs"]
mod xvfb;

use std::process::Command;

use resect::interact::pose_file::PoseFile;

#[test]
fn record_writes_a_session_that_replays() {
    let Some(x) = xvfb::start_xvfb() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("resect-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let poses = dir.join("rec.poses");
    let exe = env!("CARGO_BIN_EXE_resect");
    let out = Command::new(exe)
        .env("DISPLAY", &x.display)
        .args(["record", "--frames", "30", "--phantom-tets", "8000"])
        .args(["--op", "plane:0,0,0,1,0,0", "--out"])
        .arg(&poses)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "resect record failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let f = PoseFile::read(&poses).unwrap();
    assert_eq!(f.samples.len(), 30);
    assert_eq!(f.header.ops, vec!["plane:0,0,0,1,0,0".to_string()]);
    assert!(f
        .samples
        .iter()
        .all(|s| s.head.is_some() && s.pen.is_some() && s.panel.is_some()));
    let r = Command::new(exe)
        .args(["replay", "--no-render", "--out"])
        .arg(dir.join("replay"))
        .arg(&poses)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("replay/report.json")).unwrap())
            .unwrap();
    // The recorded plan's operation was partitioned: two regions.
    assert_eq!(rep["regions"].as_array().unwrap().len(), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}
