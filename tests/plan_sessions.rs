//! Plans in interactive sessions: `resect record --plan` (the mirror under Xvfb)
//! opens the plan on the mesh it names, autosaves into it and saves it on closing;
//! the recorded session replays from the same plan; a session refuses a plan on
//! another mesh, and `--op` next to `--plan`, before any window opens.

#[path = "support/xvfb.rs"]
mod xvfb;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use resect::plan::{file, journal};

fn scratch(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("plan_sessions-{test}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn resect(dir: &Path, display: Option<&str>, args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_resect"));
    c.args(args).current_dir(dir).env("RUST_LOG", "warn");
    match display {
        Some(d) => c.env("DISPLAY", d),
        None => c.env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY"),
    };
    c.output().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn a_recorded_session_opens_autosaves_and_saves_its_plan() {
    let Some(x) = xvfb::start_xvfb() else {
        return;
    };
    let d = scratch("record");
    let made = resect(
        &d,
        None,
        &[
            "partition",
            "--phantom-tets",
            "8000",
            "--op",
            "plane:0,0,0,1,0,0",
            "--save-plan",
            "p.json",
        ],
    );
    assert!(made.status.success(), "{}", text(&made));
    let before = file::read(&d.join("p.json")).unwrap();
    let rec = resect(
        &d,
        Some(&x.display),
        &[
            "record", "--frames", "20", "--plan", "p.json", "--out", "s.poses",
        ],
    );
    let t = text(&rec);
    assert!(rec.status.success(), "{t}");
    assert!(
        t.contains("autosaving the plan to p.json") && t.contains("saved the plan to p.json"),
        "{t}"
    );
    // Saved on closing: the journal is empty and the plan is the one opened.
    assert_eq!(
        std::fs::metadata(journal::journal_path(&d.join("p.json")))
            .unwrap()
            .len(),
        0
    );
    let after = journal::open(&d.join("p.json"), false).unwrap();
    assert_eq!(after.restored, 0);
    assert_eq!(after.doc.header.id, before.header.id);
    assert_eq!(after.doc.history.plan().ops, before.history.plan().ops);
    // The session replays from the same plan and writes the plan it ended with.
    let rep = resect(
        &d,
        None,
        &[
            "replay",
            "s.poses",
            "--no-render",
            "--out",
            "r",
            "--plan",
            "p.json",
            "--save-plan",
            "q.json",
        ],
    );
    assert!(rep.status.success(), "{}", text(&rep));
    let q = file::read(&d.join("q.json")).unwrap();
    assert_eq!(q.history.plan().ops, before.history.plan().ops);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r/report.json")).unwrap()).unwrap();
    assert_eq!(
        report["regions"].as_array().unwrap().len(),
        2,
        "the plan's cut"
    );
}

#[test]
fn sessions_refuse_a_plan_on_another_mesh_before_opening_a_window() {
    let d = scratch("refuse");
    for args in [
        &[
            "partition",
            "--phantom-tets",
            "5000",
            "--op",
            "sphere:0,0,0,20",
            "--save-plan",
            "p.json",
        ][..],
        &["mesh", "phantom", "--tets", "6000", "--out", "m.msh"][..],
    ] {
        let o = resect(&d, None, args);
        assert!(o.status.success(), "{}", text(&o));
    }
    for cmd in ["mirror", "xr"] {
        let o = resect(&d, None, &[cmd, "m.msh", "--plan", "p.json"]);
        let t = text(&o);
        assert!(
            !o.status.success()
                && t.contains("was made on mesh phantom:5000")
                && t.contains("--force"),
            "{cmd}: {t}"
        );
        let o = resect(
            &d,
            None,
            &[cmd, "--plan", "p.json", "--op", "plane:0,0,0,0,0,1"],
        );
        let t = text(&o);
        assert!(
            !o.status.success() && t.contains("--plan holds the operations"),
            "{cmd}: {t}"
        );
    }
    // Nothing was written over the plan.
    assert_eq!(
        file::read(&d.join("p.json"))
            .unwrap()
            .history
            .plan()
            .ops
            .len(),
        1
    );
}
