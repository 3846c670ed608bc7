//! `resect bench --xr`: the head-mounted mode's client frame times while partition
//! jobs run, against the idle frames of the same runs.
//!
//! Each repetition runs `resect xr` on the active OpenXR runtime (a child process,
//! so each one starts clean) with a plane cut in its plan and a generated pose file
//! (given to the test runtime as `XRSIM_POSES`) that adds an operation every second:
//! every partition is a full job on the worker while the frame loop goes on. The report's frame times say how long the client's frames took with
//! and without a job running; the target is a p99 during jobs within 2 ms of the idle
//! p99.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{ensure, Context, Result};
use serde_json::{json, Value};

use resect::app::client::{Client, ClientOptions};
use resect::app::synth::Robot;
use resect::interact::pose_file::PoseFile;

/// How far the p99 frame time during jobs may lie above the idle p99 (ms).
pub const TARGET_P99_MARGIN_MS: f64 = 2.0;

/// The plan's cut, a plane through the organ's middle (phantoms are centred at 0).
const PLANE: &str = "plane:0,0,0,1,0.3,0.2";

/// The widgets the scripted surgeon clicks in turn, then "Partition" (the panel's
/// top row, whose places do not depend on the mesh).
const TOOLS: [&str; 4] = [
    "tool.plane",
    "tool.sphere",
    "tool.cylinder",
    "tool.ellipsoid",
];

/// A session of about `seconds` in which the pen picks a tool on the tracked panel
/// and partitions with it, over and over (each a new operation at the pen's tip:
/// a whole job, never a cached snapshot), scripted on a small phantom. Nothing waits
/// for the jobs: they run while the frames go on.
fn session(seconds: u32) -> Result<PoseFile> {
    let base = super::session::base_partition("phantom:20000")?;
    let mut robot = Robot::new(Client::new(base, ClientOptions::default()));
    robot.wait(1.0);
    let mut k = 0;
    while robot.duration() < f64::from(seconds) {
        robot.click(TOOLS[k % TOOLS.len()]);
        robot.click("partition");
        k += 1;
    }
    let (file, _) = robot.finish(
        "phantom:20000",
        "resect bench --xr: a tool and a partition, again and again",
    );
    Ok(file)
}

/// One `resect xr` run; its report's `session` block.
fn run_once(mesh: &str, poses: &Path, out: &Path) -> Result<Value> {
    let exe = std::env::current_exe().context("the resect executable")?;
    let run = Command::new(exe)
        .args(["xr", mesh, "--op", PLANE, "--out"])
        .arg(out)
        .env("XRSIM_POSES", poses)
        .output()
        .context("starting resect xr")?;
    ensure!(
        run.status.success(),
        "resect xr {mesh} failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report = out.join("report.json");
    let text = std::fs::read_to_string(&report).with_context(|| report.display().to_string())?;
    let rep: Value = serde_json::from_str(&text)?;
    Ok(rep["session"].clone())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Runs the benchmark on each mesh, `reps` times; prints a table and returns the JSON.
pub fn run(meshes: &[String], reps: usize, seconds: u32) -> Result<Value> {
    let dir = std::env::temp_dir().join(format!("resect-bench-xr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
    let poses = dir.join("repartition.poses");
    session(seconds)?.write(&poses)?;
    say!(
        "{:<20} {:>4} {:>10} {:>10} {:>10} {:>10} {:>8} {:>10} {:>7}",
        "mesh",
        "reps",
        "idle p50",
        "idle p99",
        "busy p50",
        "busy p99",
        "busy fr",
        "Δp99 ms",
        "target"
    );
    let mut rows = Vec::new();
    for mesh in meshes {
        let mut per_rep = Vec::new();
        for k in 0..reps {
            let s = run_once(mesh, &poses, &dir.join(format!("rep{k}")))?;
            per_rep.push(s["frame_times_ms"].clone());
        }
        let field = |part: &str, q: &str| -> Vec<f64> {
            per_rep
                .iter()
                .map(|t| t[part][q].as_f64().unwrap_or(f64::NAN))
                .collect()
        };
        let margins: Vec<f64> = field("busy", "p99")
            .iter()
            .zip(field("idle", "p99"))
            .map(|(b, i)| b - i)
            .collect();
        let margin = median(margins.clone());
        let busy_frames = median(field("busy", "frames"));
        let met = margin <= TARGET_P99_MARGIN_MS && busy_frames > 0.0;
        let row = json!({
            "mesh": mesh,
            "reps": reps,
            "idle_p50_ms": median(field("idle", "p50")),
            "idle_p99_ms": median(field("idle", "p99")),
            "busy_p50_ms": median(field("busy", "p50")),
            "busy_p99_ms": median(field("busy", "p99")),
            "busy_frames": busy_frames,
            "p99_margin_ms": margin,
            "p99_margin_per_rep_ms": margins,
            "target_ms": TARGET_P99_MARGIN_MS,
            "met": met,
            "per_rep": per_rep,
        });
        say!(
            "{:<20} {:>4} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>8.0} {:>10.2} {:>7}",
            mesh,
            reps,
            row["idle_p50_ms"].as_f64().unwrap_or(f64::NAN),
            row["idle_p99_ms"].as_f64().unwrap_or(f64::NAN),
            row["busy_p50_ms"].as_f64().unwrap_or(f64::NAN),
            row["busy_p99_ms"].as_f64().unwrap_or(f64::NAN),
            busy_frames,
            margin,
            if met { "met" } else { "NOT met" }
        );
        rows.push(row);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(json!({ "xr_frame_times": rows, "session_seconds": seconds }))
}

/// Where `--json` goes, or nowhere.
pub fn write_json(path: Option<&PathBuf>, v: &Value) -> Result<()> {
    if let Some(p) = path {
        std::fs::write(p, serde_json::to_string_pretty(v)?)
            .with_context(|| p.display().to_string())?;
        say!("wrote {}", p.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use resect::interact::pose_file::PoseFileSource;

    #[test]
    fn the_session_adds_one_operation_after_another_without_waiting() {
        let file = session(6).unwrap();
        assert!(file.duration() >= 6.0);
        assert!(
            file.samples.iter().all(|s| !s.sync),
            "nothing waits for a job"
        );
        // Replayed on the phantom it was made on, it partitions with each tool in turn.
        let base = super::super::session::base_partition("phantom:20000").unwrap();
        let mut client = Client::new(base, ClientOptions::default());
        let mut source = PoseFileSource::new(file);
        let opts = resect::app::replay::ReplayOptions::default();
        resect::app::replay::replay(&mut client, &mut source, None, &opts).unwrap();
        let ops = &client.plan().ops;
        assert!(ops.len() >= 2, "{:?}", client.log);
        let kind = |o: &resect::plan::PlanOp| std::mem::discriminant(&o.tool);
        assert!(
            ops.windows(2).all(|w| kind(&w[0]) != kind(&w[1])),
            "{ops:?}"
        );
    }
}
