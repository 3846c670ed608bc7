//! `resect record` under Xvfb: the desktop mirror runs the client with the mouse
//! emulation, writes a pose file that parses, and that file replays headless.

#[path = "support/xvfb.rs"]
mod xvfb;

use std::process::Command;
use std::time::Instant;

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
    // The mirror draws its panel over the window (clicked with the mouse, recorded as
    // commands): it tracks no panel pose.
    assert!(f
        .samples
        .iter()
        .all(|s| s.head.is_some() && s.pen.is_some() && s.panel.is_none()));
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

/// Runs `xdotool ARGS` on `display` and returns what it printed; panics with its
/// output when it fails.
fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("xdotool")
        .env("DISPLAY", display)
        .args(args)
        .output()
        .expect("xdotool runs (Debian: xdotool; tools/deps.sh installs it)");
    assert!(
        out.status.success(),
        "xdotool {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_recording_carries_keys_and_hides_and_replays_to_the_same_plan() {
    let Some(x) = xvfb::start_xvfb() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("resect-record-keys-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (poses, live) = (dir.join("keys.poses"), dir.join("live.json"));
    let exe = env!("CARGO_BIN_EXE_resect");
    let mut child = Command::new(exe)
        .env("DISPLAY", &x.display)
        .args([
            "record",
            "--phantom-tets",
            "8000",
            "--op",
            "plane:0,0,0,1,0,0",
        ])
        .args(["--hide", "1", "--out"])
        .arg(&poses)
        .arg("--report")
        .arg(&live)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let found = xdotool(&x.display, &["search", "--sync", "--name", "resect"]);
    let window = found
        .lines()
        .next()
        .expect("the mirror's window")
        .to_string();
    // No window manager gives the window the keyboard: focus it.
    xdotool(&x.display, &["windowfocus", "--sync", &window]);
    let pause = |s: f64| std::thread::sleep(std::time::Duration::from_secs_f64(s));
    pause(1.5);
    for (key, wait) in [
        ("2", 0.4),
        ("p", 2.5),
        ("3", 0.4),
        ("ctrl+z", 0.4),
        ("ctrl+z", 0.4),
        ("ctrl+y", 0.4),
        ("4", 0.4),
        ("Delete", 0.4),
        ("Escape", 0.0),
    ] {
        xdotool(&x.display, &["key", key]);
        pause(wait);
    }
    let deadline = Instant::now() + std::time::Duration::from_secs(180);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("resect record did not close on Escape within 180 s");
        }
        pause(0.1);
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "resect record failed: {err}");
    let f = PoseFile::read(&poses).unwrap();
    let commands: Vec<_> = f.samples.iter().flat_map(|s| s.commands.clone()).collect();
    assert_eq!(commands.len(), 9, "the hide and eight keys: {commands:?}");
    assert!(
        f.samples.iter().any(|s| s.sync),
        "a job's end is a sync point"
    );
    let r = Command::new(exe)
        .args(["replay", "--no-render", "--out"])
        .arg(dir.join("replay"))
        .arg(&poses)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (live, replayed) = (read(&live), read(&dir.join("replay/report.json")));
    assert_eq!(live["plan"], replayed["plan"]);
    assert_eq!(live["view"], replayed["view"]);
    assert_eq!(live["figures"], replayed["figures"]);
    assert!(
        live["figures"][0]["cut_area_cm2"].as_f64().unwrap() > 0.0,
        "{}",
        live["figures"]
    );
    // The session did something: a sphere partitioned, the plane's inside hidden.
    assert_eq!(live["plan"]["operations"].as_array().unwrap().len(), 2);
    assert!(live["plan"]["visibility"].as_array().unwrap().len() >= 2);
    std::fs::remove_dir_all(&dir).unwrap();
}
