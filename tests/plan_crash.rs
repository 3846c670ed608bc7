//! Crash recovery: a replay that autosaves its plan (`--save-plan`) is killed with
//! SIGKILL at 50 pseudo-random moments (while the phantom is made, during partition
//! jobs, during journal appends, during the final save). After each kill the plan
//! reopens without error, every change the child reported as journaled is there,
//! and the state of each change number is the same in every run (and the last one
//! is the plan an uninterrupted replay saves).

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use resect::plan::journal;
use resect::plan::Plan;

type Steps = (Plan, Vec<Plan>, Vec<Plan>);

fn scratch() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan_crash");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the replay saving to `plan`; kills it after `kill_after` (None: lets it
/// finish). Returns the highest change number it reported as journaled and whether
/// it finished on its own.
fn run(dir: &Path, plan: &Path, kill_after: Option<Duration>) -> (u64, bool) {
    let session = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sessions/figure7.poses");
    let mut child = Command::new(env!("CARGO_BIN_EXE_resect"))
        .arg("replay")
        .arg(&session)
        .args(["--no-render", "--every", "0", "--out"])
        .arg(dir.join("out"))
        .arg("--save-plan")
        .arg(plan)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut acked = 0u64;
        let mut text = String::new();
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if let Some(rest) = line.split("autosaved change ").nth(1) {
                let n: u64 = rest.split(' ').next().unwrap().parse().unwrap();
                acked = acked.max(n);
            }
            text.push_str(&line);
            text.push('\n');
        }
        (acked, text)
    });
    let finished = match kill_after {
        None => {
            let status = child.wait().unwrap();
            assert!(status.success(), "the uninterrupted replay failed");
            true
        }
        Some(after) => {
            let start = Instant::now();
            loop {
                if let Some(status) = child.try_wait().unwrap() {
                    assert!(status.success(), "the replay failed before its kill");
                    break true;
                }
                if start.elapsed() >= after {
                    child.kill().unwrap(); // SIGKILL
                    child.wait().unwrap();
                    break false;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    };
    let (acked, text) = reader.join().unwrap();
    assert!(!text.contains("panicked"), "the replay panicked:\n{text}");
    (acked, finished)
}

fn steps_of(o: &journal::Opened) -> Steps {
    let (p, u, r) = o.doc.history.steps();
    (p.clone(), u.to_vec(), r.to_vec())
}

#[test]
fn killed_replays_lose_no_journaled_change() {
    let dir = scratch();
    let full = dir.join("full.plan.json");
    let t = Instant::now();
    let (changes, _) = run(&dir, &full, None);
    let duration = t.elapsed();
    assert!(changes >= 5, "the session makes changes ({changes})");
    let done = journal::open(&full, false).unwrap();
    assert_eq!(done.doc.journal_seq, changes);
    assert_eq!(done.restored, 0, "a save empties the journal");
    let final_steps = steps_of(&done);
    let mut by_seq: BTreeMap<u64, Steps> = BTreeMap::new();
    by_seq.insert(changes, final_steps);
    // xorshift: a fixed sequence of moments, reproducible from run to run.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let (mut killed, mut restored_some) = (0, false);
    for i in 0..50 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let after = duration.mul_f64((x % 1000) as f64 / 1000.0 * 1.05);
        let plan = dir.join(format!("kill{i}.plan.json"));
        let (acked, finished) = run(&dir, &plan, Some(after));
        killed += usize::from(!finished);
        if !plan.exists() {
            assert_eq!(acked, 0, "run {i}: changes reported, but no plan file");
            continue;
        }
        let o = journal::open(&plan, false)
            .unwrap_or_else(|e| panic!("run {i} (killed after {after:?}): {e}"));
        let seq = o.doc.journal_seq;
        assert!(
            seq >= acked,
            "run {i}: change {acked} was journaled, only {seq} restored"
        );
        if o.restored > 0 {
            restored_some = true;
            assert!(o.notes[0].contains("restored"), "{:?}", o.notes);
        }
        let steps = steps_of(&o);
        match by_seq.get(&seq) {
            Some(s) => assert_eq!(
                s, &steps,
                "run {i}: change {seq} differs from another run's"
            ),
            None => {
                by_seq.insert(seq, steps);
            }
        }
    }
    assert!(killed >= 30, "most runs are killed ({killed} of 50)");
    assert!(restored_some, "some kills land after journaled changes");
}
