//! The shipped sessions replayed headless through the whole client: the plan they
//! build partitions exactly as `resect partition` does, hidden regions have no pixels
//! in the frames, and the sessions are what the synthesiser makes.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

use resect::app::client::{Client, ClientOptions};
use resect::app::replay::{display_name, replay, ReplayOptions, ReplayOutcome};
use resect::app::synth::{Robot, SESSIONS, SESSION_MESH};
use resect::interact::pose_file::{PoseFile, PoseFileSource};
use resect::partition::region::region_stats;
use resect::partition::tool::{GridTool, Tool};
use resect::partition::Partition;
use resect::plan::hash::partition_hash;
use resect::plan::Visibility;

fn session_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/sessions")
        .join(name)
}

fn base() -> Partition {
    support::session_base()
}

fn run(name: &str) -> (Client, ReplayOutcome) {
    let file = PoseFile::read(session_path(name)).unwrap();
    assert_eq!(file.header.mesh.as_deref(), Some(SESSION_MESH));
    let mut client = Client::new(base(), ClientOptions::default());
    let mut renderer = support::renderer();
    let opts = ReplayOptions {
        every: 45,
        size: (320, 240),
        ..ReplayOptions::default()
    };
    let out = replay(
        &mut client,
        &mut PoseFileSource::new(file),
        renderer.as_mut(),
        &opts,
    )
    .unwrap();
    if let Some(r) = &renderer {
        support::assert_validation_clean(r);
        assert!(out.drawn.len() >= 5, "{} frames drawn", out.drawn.len());
    }
    (client, out)
}

/// [`run`], then the checks every session passes: the snapshot is the direct
/// partition's and the frames show the view's visibility.
fn run_checked(name: &str) -> Client {
    let (client, out) = run(name);
    assert_same_as_direct(&client);
    assert_frames_show_visibility(&out);
    client
}

/// The replayed snapshot equals a direct partition by the plan's tools, bit for bit.
fn assert_same_as_direct(client: &Client) {
    let tools = client.plan().tools();
    let mut direct = base();
    for t in &tools {
        direct.apply(t).unwrap();
    }
    let snap = client.snapshot();
    assert_eq!(
        snap.partition.ops.len(),
        tools.len(),
        "the snapshot is the plan's"
    );
    let (a, b) = (region_stats(&snap.partition), region_stats(&direct));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.code, x.tets), (y.code, y.tets));
        assert_eq!(
            x.volume.to_bits(),
            y.volume.to_bits(),
            "region {} volume",
            x.code
        );
    }
}

/// Hidden regions draw no pixels; some visible region always does.
fn assert_frames_show_visibility(out: &ReplayOutcome) {
    let mut with_hidden = 0;
    for f in &out.drawn {
        for h in &f.hidden {
            assert!(
                !f.region_pixels.contains_key(h),
                "frame {}: hidden region {h} has {:?} pixels",
                f.frame,
                f.region_pixels.get(h)
            );
        }
        with_hidden += usize::from(!f.hidden.is_empty());
        assert!(
            f.region_pixels.values().sum::<usize>() > 0 || f.hidden.is_empty(),
            "frame {}: no region visible",
            f.frame
        );
    }
    if !out.drawn.is_empty() {
        assert!(with_hidden > 0, "the session hides something");
    }
}

#[test]
fn figure1_resects_the_big_tumour_with_a_sphere() {
    let client = run_checked("figure1.poses");
    let plan = client.plan();
    assert_eq!(plan.ops.len(), 2, "a plane and a sphere");
    let v = client.volumes();
    // The big tumour (≈ 33.5 mL) is inside the hidden sphere; the small one (≈ 13–14
    // mL) is left in the remnant.
    assert!(
        (12_000.0..15_000.0).contains(&v.tumour_in_remnant),
        "tumour left {}",
        v.tumour_in_remnant
    );
    let resected_tumour: f64 = client
        .regions()
        .iter()
        .filter(|r| r.visibility == Visibility::Hidden)
        .map(|r| r.tumour_volume)
        .sum();
    assert!(resected_tumour > 30_000.0, "{resected_tumour}");
    assert!((v.resected + v.remnant - v.total).abs() < 1e-6 * v.total);
}

#[test]
fn figure7_strategies_switch_without_recomputing() {
    let client = run_checked("figure7.poses");
    let plan = client.plan().clone();
    assert_eq!(plan.strategies.len(), 2);
    assert_eq!(plan.ops.iter().filter(|o| o.strategy == Some(0)).count(), 2);
    assert_eq!(plan.ops.iter().filter(|o| o.strategy == Some(1)).count(), 1);
    let leaves = &client.snapshot().regions;
    let by = |s: usize| {
        let mut p = plan.clone();
        p.set_active(Some(s)).unwrap();
        resect::plan::volumes(&p.regions(leaves))
    };
    let (small, large) = (by(0), by(1));
    // Both strategies take out both tumours; one large sphere takes far more liver.
    assert!(small.tumour_in_remnant < 1.0 && large.tumour_in_remnant < 1.0);
    assert!(
        small.resected > 0.0 && large.resected > 3.0 * small.resected,
        "{small:?} {large:?}"
    );
}

#[test]
fn panel_session_toggles_undoes_and_queues() {
    let client = run_checked("panel.poses");
    assert_eq!(client.plan().ops.len(), 3);
    let log = client.log.join("\n");
    for what in ["Undo", "Redo", "Ghosted", "DiscardTool", "EditLast"] {
        assert!(log.contains(what), "{what} missing from the log:\n{log}");
    }
    // The second partition was asked for without waiting for the first (no sync
    // between them in the file; whether it overlaps depends on the machine, so the
    // queueing itself is tested in jobs' unit tests), and undo/redo re-requested.
    assert!(log.matches("partition requested").count() >= 5, "{log}");
    let modes: Vec<Visibility> = client.regions().iter().map(|r| r.visibility).collect();
    assert!(modes.contains(&Visibility::Ghosted) && modes.contains(&Visibility::Hidden));
}

#[test]
fn shipped_sessions_are_what_the_synthesiser_makes() {
    for (name, note, script) in SESSIONS {
        let mut robot = Robot::new(Client::new(base(), ClientOptions::default()));
        script(&mut robot);
        let (file, _) = robot.finish(SESSION_MESH, note);
        let shipped = std::fs::read_to_string(session_path(name)).unwrap();
        let fresh =
            std::env::temp_dir().join(format!("resect-fresh-{}-{name}", std::process::id()));
        file.write(&fresh).unwrap();
        if std::fs::read_to_string(&fresh).unwrap() != shipped {
            panic!(
                "{name} is stale (fresh copy in {}): run `tools/synth-sessions`",
                fresh.display()
            );
        }
        std::fs::remove_file(&fresh).unwrap();
    }
}

/// `resect replay SESSION` into `dir` (drawing when there is a GPU) with `extra`
/// arguments: its report.
fn cli_replay(
    session: &str,
    dir: &Path,
    gpu: bool,
    extra: &[&std::ffi::OsStr],
) -> serde_json::Value {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_resect"));
    cmd.arg("replay")
        .arg(session_path(session))
        .args(["--every", "0", "--size", "160x120", "--out"])
        .arg(dir)
        .args(extra);
    if !gpu {
        cmd.arg("--no-render");
    }
    let st = cmd.status().unwrap();
    assert!(st.success(), "resect replay {session} failed");
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// The `--op` forms of a report's operations.
fn report_ops(rep: &serde_json::Value) -> Vec<String> {
    rep["plan"]["operations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["op"].as_str().unwrap().to_string())
        .collect()
}

/// `resect partition` of the session mesh with `ops`: its report (written in `dir`).
fn cli_partition(ops: &[String], dir: &Path) -> serde_json::Value {
    let mut part = Command::new(env!("CARGO_BIN_EXE_resect"));
    part.args([
        "partition",
        "--phantom-tets",
        SESSION_MESH.trim_start_matches("phantom:"),
    ]);
    for o in ops {
        part.arg("--op").arg(o);
    }
    let r2 = dir.join("partition.json");
    assert!(part.arg("--report").arg(&r2).status().unwrap().success());
    serde_json::from_str(&std::fs::read_to_string(&r2).unwrap()).unwrap()
}

#[test]
fn cli_replay_report_matches_cli_partition() {
    let dir = std::env::temp_dir().join(format!("resect-replay-{}", std::process::id()));
    let gpu = support::renderer().is_some();
    let rep = cli_replay("figure1.poses", &dir, gpu, &[]);
    let ops = report_ops(&rep);
    assert_eq!(ops.len(), 2);
    let rep2 = cli_partition(&ops, &dir);
    assert_eq!(
        rep["regions"], rep2["regions"],
        "replay and partition disagree"
    );
    assert_eq!(rep["mesh"], rep2["mesh"]);
    let names: Vec<String> = rep["view"]["regions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap().to_string())
        .collect();
    assert!(names.iter().all(|n| n != &display_name("")), "{names:?}");
    if gpu {
        let frames: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("frames.json")).unwrap())
                .unwrap();
        let last = frames.as_array().unwrap().last().unwrap();
        assert!(dir.join(last["file"].as_str().unwrap()).exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Tumour volume of the region with leaf code `code`.
fn tumour_of(stats: &[resect::partition::region::RegionStats], code: u64) -> f64 {
    stats
        .iter()
        .filter(|r| r.code == code)
        .flat_map(|r| r.materials.iter())
        .filter(|(&m, _)| m >= resect::mesh::phantom::MAT_TUMOUR)
        .map(|(_, &(_, v))| v)
        .sum()
}

#[test]
fn grid_session_bends_the_grid_around_the_tumour_and_hides_the_inside() {
    let client = run_checked("grid.poses");
    let plan = client.plan();
    assert_eq!(plan.ops.len(), 1, "one grid");
    let grid = match &plan.ops[0].tool {
        Tool::Grid(g) => g.clone(),
        other => panic!("expected a grid, found {other:?}"),
    };
    assert!(!grid.is_flat(), "the session bends the grid");
    let log = client.log.join("\n");
    assert!(log.matches("tool moved").count() >= 6, "{log}");
    // Every bit of tumour is inside (code 1), the hidden region.
    let stats = region_stats(&client.snapshot().partition);
    let (inside, outside) = (tumour_of(&stats, 1), tumour_of(&stats, 0));
    assert_eq!(outside, 0.0, "tumour left outside the grid: {outside} mm³");
    assert!(inside > 40_000.0, "both tumours inside: {inside} mm³");
    let hidden: Vec<String> = client
        .regions()
        .iter()
        .filter(|r| r.visibility == Visibility::Hidden)
        .map(|r| r.name.clone())
        .collect();
    assert_eq!(hidden, ["1"]);
    // The bend put the big tumour there: flat where it was placed, the grid leaves
    // it outside.
    let flat = GridTool::flat(grid.center, grid.normal, grid.width, grid.height, grid.n);
    let mut p = base();
    p.apply(&Tool::Grid(flat)).unwrap();
    let left = tumour_of(&region_stats(&p), 0);
    assert!(left > 25_000.0, "the flat grid leaves {left} mm³ outside");
}

#[test]
fn grid_session_report_names_its_obj_and_partition_with_it_agrees() {
    let dir = std::env::temp_dir().join(format!("resect-replay-grid-{}", std::process::id()));
    let plan = dir.join("grid-plan.json");
    let rep = cli_replay(
        "grid.poses",
        &dir,
        support::renderer().is_some(),
        &["--save-plan".as_ref(), plan.as_os_str()],
    );
    let ops = report_ops(&rep);
    let obj = dir.join("report-op1.obj");
    let obj = std::path::absolute(&obj).unwrap();
    assert_eq!(ops, [format!("surface:{}", obj.display())]);
    // The report's form cuts as the session did: the same regions, tet for tet and
    // volume for volume (the JSON numbers are written exactly).
    let rep2 = cli_partition(&ops, &dir);
    assert_eq!(
        rep["regions"], rep2["regions"],
        "replay and partition disagree"
    );
    // And the OBJ surface (identity placement) partitions bit-identically to the grid.
    let grid =
        serde_json::from_value::<Tool>(rep["plan"]["operations"][0]["tool"].clone()).unwrap();
    let surface = Tool::parse(&ops[0]).unwrap();
    let (mut a, mut b) = (base(), base());
    a.apply(&grid).unwrap();
    b.apply(&surface).unwrap();
    assert_eq!(partition_hash(&a), partition_hash(&b));
    // The saved plan partitioned into a .vtu: its legend names the grid by an OBJ
    // beside the mesh, which holds the same triangles.
    let vtu = dir.join("cut.vtu");
    let st = Command::new(env!("CARGO_BIN_EXE_resect"))
        .args(["partition", "--plan"])
        .arg(&plan)
        .arg("--out")
        .arg(&vtu)
        .status()
        .unwrap();
    assert!(st.success(), "resect partition --plan failed");
    let beside = std::path::absolute(dir.join("cut-op1.obj")).unwrap();
    let text = std::fs::read_to_string(&vtu).unwrap();
    assert!(text.contains(&format!("surface:{}", beside.display())));
    let again = Tool::parse(&format!("surface:{}", beside.display())).unwrap();
    assert_eq!(
        again.surface().unwrap().surface,
        surface.surface().unwrap().surface
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn replay_names_the_line_of_a_bad_pose_file() {
    let dir = std::env::temp_dir().join(format!("resect-badposes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(session_path("figure1.poses")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[5] = &lines[5][..40];
    let bad = dir.join("bad.poses");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_resect"))
        .args(["replay", "--no-render"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.poses:6:") && err.contains("truncated"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn replay_places_the_tool_surface_its_header_names_or_refuses_a_missing_one() {
    use resect::interact::pose_file::{Header, Sample};
    use resect::interact::{panel::Command as PanelCommand, ToolKind};
    let dir = std::env::temp_dir().join(format!("resect-toolsurface-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj = std::path::absolute(dir.join("ball.obj")).unwrap();
    let ball = resect::geom::TriSurface::geodesic_sphere([1.0, 2.0, 3.0], 9.0, 3);
    resect::mesh::io::write_surface(&obj, &ball).unwrap();
    let mut header = Header::new(Some(SESSION_MESH.into()), None);
    header.tool_surface = Some(obj.display().to_string());
    let sample = |t: f64, commands| Sample {
        t,
        commands,
        ..Sample::default()
    };
    let file = PoseFile {
        header,
        samples: vec![
            sample(0.0, vec![]),
            sample(0.1, vec![PanelCommand::AddTool(ToolKind::Surface)]),
            sample(0.2, vec![]),
        ],
    };
    let poses = dir.join("s.poses");
    file.write(&poses).unwrap();
    let replay_with = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_resect"))
            .args(["replay", "--no-render", "--every", "0", "--out"])
            .arg(&dir)
            .arg(&poses)
            .args(extra)
            .output()
            .unwrap()
    };
    let out = replay_with(&[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let pending = serde_json::from_value::<Tool>(rep["plan"]["pending"].clone()).unwrap();
    match pending {
        Tool::Surface(s) => {
            assert_eq!(s.path, obj.display().to_string());
            assert_eq!(*s.source, ball);
        }
        other => panic!("expected the header's surface, found {other:?}"),
    }
    // --tool-surface overrides the header; a missing file is named.
    let missing = dir.join("missing.stl");
    let out = replay_with(&["--tool-surface", missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("missing.stl"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
