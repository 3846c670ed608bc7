//! Plan files: a plan saved and loaded again partitions the mesh bit for bit as
//! before (same partition and region hashes) on the phantom and the real liver, on
//! 1 and 2 threads; the command line writes and reads plans, refuses one made on
//! another mesh (unless --force) and one from a newer version, naming both.

#[path = "support/cli.rs"]
mod cli;
mod common;

use std::path::{Path, PathBuf};

use resect::geom::Tolerances;
use resect::mesh::phantom::{generate, PhantomParams};
use resect::mesh::TetMesh;
use resect::partition::{Partition, Tool};
use resect::plan::file::{self, Anatomy, MeshRef, PlanDoc, PlanHeader};
use resect::plan::hash::{mesh_hash, partition_hash, region_hashes};
use resect::plan::{History, Plan, Visibility};

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("plan_file-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A plan over `mesh` with a trunk plane, two strategies of shapes and hidden
/// regions, with undo steps.
fn plan_for(mesh: &TetMesh) -> History {
    let b = mesh.bounds();
    let c = resect::geom::lerp(b.min, b.max, 0.5);
    let d = resect::geom::norm(resect::geom::sub(b.max, b.min));
    let mut h = History::new(Plan::default());
    let add = common::add_operation;
    add(
        &mut h,
        Tool::Plane {
            point: c,
            normal: [0.3, 0.1, 1.0],
        },
    );
    h.edit(|p| {
        p.new_strategy();
        Ok::<_, ()>(())
    })
    .unwrap();
    add(
        &mut h,
        Tool::Sphere {
            center: [c[0] + 0.1 * d, c[1], c[2]],
            radius: 0.15 * d,
        },
    );
    h.edit(|p| {
        p.set_visibility(0b11, Visibility::Hidden);
        p.new_strategy();
        Ok::<_, ()>(())
    })
    .unwrap();
    add(
        &mut h,
        Tool::Cylinder {
            a: [c[0], c[1] - 0.3 * d, c[2]],
            b: [c[0], c[1] + 0.3 * d, c[2]],
            radius: 0.07 * d,
        },
    );
    h
}

fn partition(mesh: &TetMesh, tools: &[Tool], threads: usize) -> Partition {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut p = Partition::new(mesh.clone(), Tolerances::default()).unwrap();
        for t in tools {
            p.apply(t).unwrap();
        }
        p
    })
}

fn round_trip(name: &str, mesh: &TetMesh) {
    let history = plan_for(mesh);
    let doc = PlanDoc {
        header: PlanHeader::new(MeshRef::of(name, mesh), Anatomy::from_materials(mesh)),
        history,
        journal_seq: 0,
    };
    let path = scratch(name).join("plan.json");
    file::write(&path, &doc).unwrap();
    let back = file::read(&path).unwrap();
    back.check_mesh(&path, name, &mesh_hash(mesh), false)
        .unwrap();
    assert_eq!(back.history.steps(), doc.history.steps());
    let before = partition(mesh, &doc.history.plan().tools(), 2);
    assert_eq!(before.ops.len(), 3);
    for threads in [1, 2] {
        let after = partition(mesh, &back.history.plan().tools(), threads);
        assert_eq!(
            partition_hash(&after),
            partition_hash(&before),
            "{name}, {threads} threads"
        );
        assert_eq!(region_hashes(&after), region_hashes(&before));
    }
    assert!(region_hashes(&before).len() >= 4, "the tools cut {name}");
    // Undo survives: one step back is the plan before the cylinder.
    let mut h = back.history;
    assert!(h.undo() && h.undo());
    assert_eq!(h.plan().ops.len(), 2);
    assert!(h.redo());
    assert_eq!(
        h.plan().visibility_of(0b11),
        Visibility::Shown,
        "strategy 1 is its own view"
    );
}

#[test]
fn a_saved_plan_partitions_the_phantom_bit_for_bit() {
    let mesh = generate(&PhantomParams {
        target_tets: 20_000,
    })
    .unwrap()
    .mesh;
    round_trip("phantom:20000", &mesh);
}

#[test]
fn a_saved_plan_partitions_the_liver_bit_for_bit() {
    round_trip("liver_50k.msh", &common::sample_liver());
}

fn resect(args: &[&str], dir: &Path) -> (bool, String) {
    let (code, text) = cli::resect_in(dir, args);
    (code == Some(0), text)
}

fn hash_line(text: &str) -> String {
    text.lines()
        .find_map(|l| l.strip_prefix("partition hash "))
        .unwrap_or_else(|| panic!("no hash in {text}"))
        .to_string()
}

#[test]
fn the_command_line_saves_opens_and_refuses_plans() {
    let d = scratch("cli");
    let (ok, text) = resect(
        &[
            "partition",
            "--phantom-tets",
            "8000",
            "--op",
            "plane:0,0,0,0,0,1",
            "--op",
            "sphere:10,0,0,15",
            "--save-plan",
            "p.json",
        ],
        &d,
    );
    assert!(ok, "{text}");
    let made = hash_line(&text);
    // The plan names its mesh: no mesh argument is needed to reproduce it.
    let (ok, text) = resect(&["partition", "--plan", "p.json"], &d);
    assert!(ok, "{text}");
    assert_eq!(hash_line(&text), made);
    // One more operation on top, saved, gives a plan of three.
    let (ok, text) = resect(
        &[
            "partition",
            "--plan",
            "p.json",
            "--op",
            "sphere:-10,0,0,8",
            "--save-plan",
            "q.json",
        ],
        &d,
    );
    assert!(ok, "{text}");
    assert_ne!(hash_line(&text), made);
    assert_eq!(
        file::read(&d.join("q.json"))
            .unwrap()
            .history
            .plan()
            .ops
            .len(),
        3
    );
    // Another mesh: refused, naming both hashes; accepted with --force.
    let (ok, text) = resect(&["mesh", "phantom", "--tets", "5000", "--out", "m.msh"], &d);
    assert!(ok, "{text}");
    let (ok, text) = resect(&["partition", "m.msh", "--plan", "p.json"], &d);
    assert!(
        !ok && text.contains("p.json") && text.contains("--force"),
        "{text}"
    );
    let plan_hash = file::read(&d.join("p.json")).unwrap().header.mesh.hash;
    assert!(text.contains(&plan_hash), "{text}");
    let (ok, text) = resect(
        &[
            "partition",
            "m.msh",
            "--plan",
            "p.json",
            "--force",
            "--report",
            "r.json",
        ],
        &d,
    );
    assert!(ok, "{text}");
    let warning = text
        .lines()
        .find(|l| l.contains("anyway (--force)"))
        .unwrap_or_else(|| panic!("no warning of the forced mesh in {text}"));
    assert!(
        warning.contains(&plan_hash) && warning.contains("m.msh") && warning.contains("fnv1a64:"),
        "{warning}"
    );
    assert_eq!(warning.matches("fnv1a64:").count(), 2, "{warning}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    let forced = &report["mesh_forced"];
    assert_eq!(forced["plan_mesh_hash"], plan_hash.as_str(), "{report}");
    assert!(
        forced["mesh_hash"].as_str().is_some_and(|h| h != plan_hash),
        "{report}"
    );
    let (ok, text) = resect(&["partition", "--plan", "p.json", "--report", "r.json"], &d);
    assert!(ok && !text.contains("--force"), "{text}");
    let report = std::fs::read_to_string(d.join("r.json")).unwrap();
    assert!(
        !report.contains("mesh_forced"),
        "only when forced: {report}"
    );
    // A newer version: refused naming both versions.
    let newer = std::fs::read_to_string(d.join("p.json"))
        .unwrap()
        .replace(&format!("\"version\": {}", file::VERSION), "\"version\": 9");
    std::fs::write(d.join("n.json"), newer).unwrap();
    let (ok, text) = resect(&["partition", "--plan", "n.json"], &d);
    let ours = format!("version {}", file::VERSION);
    assert!(
        !ok && text.contains("version 9") && text.contains(&ours),
        "{text}"
    );
    // A truncated file: the line where it ends.
    let full = std::fs::read_to_string(d.join("p.json")).unwrap();
    let cut: String = full.lines().take(12).collect::<Vec<_>>().join("\n");
    std::fs::write(d.join("t.json"), cut).unwrap();
    let (ok, text) = resect(&["partition", "--plan", "t.json"], &d);
    assert!(!ok && text.contains("t.json: line 12"), "{text}");
}

/// Journals `tools` as changes of the plan at `path`, as a session killed before
/// saving leaves them.
fn journal_unsaved(path: &Path, tools: &[Tool]) {
    use resect::plan::journal;
    let doc = journal::open(path, false).unwrap().doc;
    let mut a = journal::Autosave::start(path, &doc, false).unwrap();
    let mut h = doc.history.clone();
    for t in tools {
        h.edit(|p| {
            p.pending = Some(t.clone());
            p.commit_pending()
        })
        .unwrap();
        a.record(&h).unwrap();
    }
}

/// The number of operations of the plan at `path`.
fn ops_in(path: &Path) -> usize {
    file::read(path).unwrap().history.plan().ops.len()
}

#[test]
fn save_plan_keeps_unsaved_changes_and_damaged_journals() {
    let d = scratch("targets");
    let phantom = ["partition", "--phantom-tets", "8000"];
    let (ok, text) = resect(
        &[
            &phantom[..],
            &["--op", "plane:0,0,0,0,0,1", "--save-plan", "k.json"],
        ]
        .concat(),
        &d,
    );
    assert!(ok, "{text}");
    let ball = |r: f64| Tool::Sphere {
        center: [0.0; 3],
        radius: r,
    };
    journal_unsaved(&d.join("k.json"), &[ball(5.0), ball(9.0)]);
    let (plan, journal) = (
        std::fs::read(d.join("k.json")).unwrap(),
        std::fs::read(d.join("k.json.journal")).unwrap(),
    );
    // A new plan over it: refused, naming the file, the changes and the way back.
    let again = [&phantom[..], &["--op", "sphere:1,1,1,4", "--save-plan"]].concat();
    let (ok, text) = resect(&[&again[..], &["k.json"]].concat(), &d);
    assert!(
        !ok && text.contains("k.json: not written")
            && text.contains("holds 2 change(s)")
            && text.contains("--plan k.json"),
        "{text}"
    );
    assert!(
        !text.contains("partition hash"),
        "refused before partitioning: {text}"
    );
    assert_eq!(std::fs::read(d.join("k.json")).unwrap(), plan);
    assert_eq!(std::fs::read(d.join("k.json.journal")).unwrap(), journal);
    // Opened and saved into itself: the changes are folded in.
    let (ok, text) = resect(
        &["partition", "--plan", "k.json", "--save-plan", "k.json"],
        &d,
    );
    assert!(ok && text.contains("restored 2 change(s)"), "{text}");
    assert_eq!(ops_in(&d.join("k.json")), 3);
    assert!(!d.join("k.json.journal").exists());
    // A plan that cannot be read is not written over.
    std::fs::write(d.join("c.json"), "{\"format\": \"resect-plan\",").unwrap();
    let (ok, text) = resect(&[&again[..], &["c.json"]].concat(), &d);
    assert!(
        !ok && text.contains("c.json: not written") && text.contains("cannot be read"),
        "{text}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("c.json")).unwrap(),
        "{\"format\": \"resect-plan\","
    );
    // A damaged journal opened with --force and written back is kept aside.
    journal_unsaved(&d.join("k.json"), &[ball(3.0), ball(4.0)]);
    let mut bad = std::fs::read(d.join("k.json.journal")).unwrap();
    let n = bad.len();
    bad[n - 30] ^= 0x02;
    std::fs::write(d.join("k.json.journal"), &bad).unwrap();
    let (ok, text) = resect(
        &[
            "partition",
            "--plan",
            "k.json",
            "--force",
            "--save-plan",
            "k.json",
        ],
        &d,
    );
    assert!(
        ok && text.contains("continuing from the last good state"),
        "{text}"
    );
    assert!(!text.contains("left as they are"), "{text}");
    assert_eq!(
        std::fs::read(d.join("k.json.journal.damaged")).unwrap(),
        bad
    );
    assert_eq!(ops_in(&d.join("k.json")), 4);
}
