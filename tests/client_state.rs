//! The client's planning state: the reproduced defects (strategy switches, failed
//! jobs, undo/redo, replay endings), each as a test on the session it was found
//! with, and a model-based test that drives the client with random commands, drags,
//! partitions, injected job failures, undo/redo and strategy switches, checking after
//! every step what a surgeon relies on. No GPU: the client builds its scenes and the
//! tests read them.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::{Quat, Vec3};
use proptest::prelude::*;

use resect::app::client::{default_head, default_pen, Client, ClientOptions, FrameOut};
use resect::app::replay::{replay_with, ReplayOptions};
use resect::geom::Tolerances;
use resect::interact::command::Command;
use resect::interact::pose_file::{PoseFile, PoseFileSource};
use resect::interact::tools::tool_frame;
use resect::interact::{Button, ButtonEdge, InputFrame, Pose, ToolKind};
use resect::jobs::{Fault, FaultHook, JobOptions};
use resect::mesh::phantom::{generate, PhantomParams};
use resect::partition::tool::Tool;
use resect::partition::Partition;
use resect::plan::colors::{region_color, Rgb};
use resect::plan::{Plan, Visibility};
use resect::render::DrawMode;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/poses/client")
        .join(name)
}

fn phantom(n: usize) -> Partition {
    let ph = generate(&PhantomParams { target_tets: n }).unwrap();
    Partition::new(ph.mesh, Tolerances::default()).unwrap()
}

fn client_with(n: usize, plan: Plan, fault: Option<FaultHook>) -> Client {
    let options = ClientOptions {
        jobs: JobOptions {
            threads: Some(1),
            fault,
        },
        ..ClientOptions::default()
    };
    Client::with_plan(phantom(n), plan, options)
}

/// The frame draws exactly the view's shown and ghosted regions, each in its mode,
/// and names them in the view's order.
fn assert_scene_matches_view(client: &Client, out: &FrameOut) {
    let regions = client.regions();
    // A cut face coloured by its tumour distance has a style of its own that counts
    // as its region.
    let counts_as = |id: u32| {
        let style = out.scene.styles.iter().find(|s| s.id == id);
        style.and_then(|s| s.counts_as).unwrap_or(id)
    };
    let drawn: BTreeSet<u32> = out
        .scene
        .organ
        .tri_region
        .iter()
        .map(|&id| counts_as(id))
        .collect();
    let want: BTreeSet<u32> = regions
        .iter()
        .enumerate()
        .filter(|(_, r)| r.visibility != Visibility::Hidden)
        .map(|(i, _)| i as u32)
        .collect();
    assert_eq!(drawn, want, "drawn region ids vs the view's {regions:?}");
    let keys: Vec<u64> = regions.iter().map(|r| r.key).collect();
    assert_eq!(out.region_keys, keys);
    for (i, r) in regions.iter().enumerate() {
        let style = out.scene.styles.iter().find(|s| s.id == i as u32).unwrap();
        let ok = match (r.visibility, style.mode) {
            (Visibility::Shown, DrawMode::Opaque) => true,
            (Visibility::Ghosted, DrawMode::Ghost { .. }) => true,
            (Visibility::Hidden, DrawMode::Hidden) => true,
            (Visibility::Shown | Visibility::Ghosted | Visibility::Hidden, _) => false,
        };
        assert!(
            ok,
            "region {} is {:?}, drawn {:?}",
            r.name, r.visibility, style.mode
        );
        assert_eq!(
            style.color, r.color,
            "region {} drawn in another colour",
            r.name
        );
    }
}

/// Replays a fixture headless (no drawing), checking every frame's scene.
fn replay_fixture(name: &str, fault: Option<FaultHook>) -> Client {
    let file = PoseFile::read(fixture(name)).unwrap();
    let n: usize = file.header.mesh.as_deref().unwrap()["phantom:".len()..]
        .parse()
        .unwrap();
    let mut client = client_with(n, Plan::default(), fault);
    let mut frames = 0;
    replay_with(
        &mut client,
        &mut PoseFileSource::new(file),
        None,
        &ReplayOptions::default(),
        &mut |c, out| {
            assert_scene_matches_view(c, out);
            frames += 1;
        },
    )
    .unwrap();
    assert!(frames > 10);
    client
}

/// The plan, the snapshot and the regions tell the same story.
fn assert_settled_and_consistent(client: &Client) {
    let snap = client.snapshot();
    assert_eq!(
        snap.tools(),
        client.plan().tools(),
        "the snapshot is the plan's"
    );
    let tets: usize = snap.regions.iter().map(|r| r.tets).sum();
    assert_eq!(tets, snap.partition.mesh.tets.len());
    let total: f64 = client.regions().iter().map(|r| r.volume).sum();
    let v0 = snap.partition.original_volume;
    assert!((total - v0).abs() <= 1e-9 * v0, "{total} vs {v0}");
    let codes = 1u128 << snap.partition.ops.len();
    assert!(snap.regions.len() as u128 <= codes);
}

#[test]
fn regions_stay_drawn_across_strategy_switches() {
    // Figure 7 without its hide clicks: Strategy 1 → 2 → 1 used to lose `xx1`.
    let client = replay_fixture("f7_nohide.poses", None);
    assert_settled_and_consistent(&client);
    assert!(client.plan().strategies.len() >= 2);
    let names: Vec<String> = client.regions().iter().map(|r| r.name.clone()).collect();
    assert!(names.len() >= 2, "{names:?}");
}

#[test]
fn a_replay_ends_settled() {
    // Cut right after the Partition click: the report's plan, snapshot and regions agree.
    let client = replay_fixture("f1_trunc.poses", None);
    assert_eq!(client.plan().ops.len(), 1);
    assert_settled_and_consistent(&client);
    assert_eq!(client.regions().len(), 2);
}

#[test]
fn tapping_the_placed_tool_keeps_redo() {
    let tap = replay_fixture("redo_tap.poses", None);
    let notap = replay_fixture("redo_notap.poses", None);
    assert_eq!(tap.plan(), notap.plan());
    assert_eq!(
        tap.history().can_undo_redo(),
        notap.history().can_undo_redo()
    );
    assert_settled_and_consistent(&tap);
}

/// Fails planes whose point lies more than 5 m from the mesh origin (the pen dragged
/// far away).
fn far_planes_fail() -> FaultHook {
    Arc::new(|_, tool: &Tool| match tool {
        Tool::Plane { point, .. } if resect::geom::norm(*point) > 5000.0 => Some(Fault::Refuse(
            "plane far outside the organ (injected)".into(),
        )),
        _ => None,
    })
}

#[test]
fn undo_gets_past_a_failed_operation() {
    // The Figure 1 session with the pen 30 m away during the plane's drag: the
    // partition fails; every Undo after it steps back, none re-creates the failure.
    let client = replay_fixture("f1_undo_far.poses", Some(far_planes_fail()));
    let fails = client
        .log
        .iter()
        .filter(|l| l.contains("failed") && l.contains("back for editing"))
        .count();
    assert_eq!(fails, 1, "{:#?}", client.log);
    assert!(client.plan().ops.is_empty(), "{:?}", client.plan().ops);
    assert_settled_and_consistent(&client);
    // Four Undos went back past the failure to the start.
    assert_eq!(
        client.history().can_undo_redo(),
        (false, true),
        "{:#?}",
        client.log
    );
}

/// A small driver: frames at 30 Hz with the default head and a pen, no panel.
struct Driver {
    client: Client,
    t: f64,
    pen: Pose,
}

impl Driver {
    fn new(client: Client) -> Driver {
        let mut d = Driver {
            client,
            t: 0.0,
            pen: default_pen(),
        };
        d.settle();
        d
    }

    fn frame_with(&mut self, edges: Vec<ButtonEdge>, commands: Vec<Command>) -> FrameOut {
        self.t += 1.0 / 30.0;
        let input = InputFrame {
            t: self.t,
            head: Some(default_head()),
            pen: Some(self.pen),
            panel: None,
            buttons: Default::default(),
            edges,
            commands,
        };
        let out = self.client.frame(&input, false);
        assert_scene_matches_view(&self.client, &out);
        out
    }

    fn command(&mut self, c: Command) -> FrameOut {
        self.frame_with(Vec::new(), vec![c])
    }

    fn settle(&mut self) -> FrameOut {
        let start = Instant::now();
        loop {
            let out = self.frame_with(Vec::new(), Vec::new());
            if self.client.jobs_pending() == 0 && self.client.up_to_date() {
                return out;
            }
            assert!(
                start.elapsed() < Duration::from_secs(120),
                "jobs never settled"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn tip(&mut self, pressed: bool) -> FrameOut {
        let e = ButtonEdge {
            t: self.t + 0.01,
            button: Button::Tip,
            pressed,
            pen: Some(self.pen),
        };
        self.frame_with(vec![e], Vec::new())
    }

    /// Puts the pen's tip on the placed tool's centre and presses.
    fn grab(&mut self) {
        let at = self.client.pending_focus().expect("a tool is placed");
        self.pen = Pose::new(at, Quat::IDENTITY);
        self.tip(true);
    }

    /// Moves the pen by `mm` millimetres (world axes).
    fn move_pen(&mut self, mm: Vec3) -> FrameOut {
        self.pen.position += mm * 0.001;
        self.frame_with(Vec::new(), Vec::new())
    }
}

#[test]
fn partition_during_a_drag_commits_the_tool_once() {
    let mut d = Driver::new(client_with(5000, Plan::default(), None));
    d.command(Command::AddTool(ToolKind::Sphere));
    d.grab();
    d.move_pen(Vec3::new(5.0, 0.0, 0.0));
    d.command(Command::Partition);
    // The pen goes on moving and is released: nothing follows it any more.
    d.move_pen(Vec3::new(5.0, 0.0, 0.0));
    d.tip(false);
    d.settle();
    let plan = d.client.plan();
    assert_eq!(plan.ops.len(), 1);
    assert!(plan.pending.is_none(), "{:?}", plan.pending);
    // Ctrl+Z in a drag: the drag ends, Undo takes the step before it.
    d.command(Command::AddTool(ToolKind::Plane));
    let placed = d.client.plan().pending.clone();
    d.grab();
    d.move_pen(Vec3::new(0.0, 4.0, 0.0));
    assert_ne!(d.client.plan().pending, placed, "the drag moves the plane");
    d.command(Command::Undo);
    d.move_pen(Vec3::new(0.0, 4.0, 0.0));
    d.tip(false);
    let out = d.settle();
    assert_eq!(d.client.plan().pending, placed, "undo took the drag back");
    assert_eq!(d.client.plan().ops.len(), 1);
    assert_scene_matches_view(&d.client, &out);
}

#[test]
fn a_region_colour_is_drawn_kept_by_the_plan_and_undone() {
    let plan = Plan::from_tools(vec![Tool::Plane {
        point: [0.0; 3],
        normal: [1.0, 0.0, 0.0],
    }])
    .unwrap();
    let mut d = Driver::new(client_with(5000, plan, None));
    let out = d.settle();
    let colors = |out: &FrameOut| -> Vec<[f32; 4]> {
        (0..2u32)
            .map(|id| out.scene.styles.iter().find(|s| s.id == id).unwrap().color)
            .collect()
    };
    assert_eq!(colors(&out), vec![region_color(0), region_color(1)]);
    let key = d.client.regions()[1].key;
    let teal = Rgb([0x20, 0xa0, 0x90]);
    d.command(Command::SetRegionColor {
        key,
        color: Some(teal),
    });
    let out = d.settle();
    assert_eq!(colors(&out), vec![region_color(0), teal.linear()]);
    assert_eq!(d.client.plan().color_of(key), Some(teal));
    assert_scene_matches_view(&d.client, &out);
    d.command(Command::Undo);
    let out = d.settle();
    assert_eq!(colors(&out), vec![region_color(0), region_color(1)]);
    d.command(Command::Redo);
    assert_eq!(colors(&d.settle())[1], teal.linear());
}

#[test]
fn a_full_plan_refuses_the_next_partition_and_keeps_the_tool() {
    let tools: Vec<Tool> = (0..64)
        .map(|k| Tool::Plane {
            point: [-60.0 + 1.7 * k as f64, 0.0, 0.0],
            normal: [1.0, 0.0, 0.0],
        })
        .collect();
    let plan = Plan::from_tools(tools).unwrap();
    assert!(Plan::from_tools(vec![plan.ops[0].tool.clone(); 65]).is_err());
    let mut d = Driver::new(client_with(5000, plan, None));
    assert_settled_and_consistent(&d.client);
    d.command(Command::AddTool(ToolKind::Plane));
    let before = d.client.plan().clone();
    d.command(Command::Partition);
    d.settle();
    assert_eq!(d.client.plan(), &before, "refused: nothing changes");
    assert!(
        d.client.log.last().unwrap().contains("at most 64"),
        "{:?}",
        d.client.log.last()
    );
}

#[test]
fn a_failure_while_another_tool_is_placed_loses_neither() {
    let release = Arc::new(AtomicBool::new(false));
    let gate = release.clone();
    let fault: FaultHook = Arc::new(move |op, _| {
        if op == 1 {
            while !gate.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(1));
            }
            return Some(Fault::Refuse("injected".into()));
        }
        None
    });
    let plan = Plan::from_tools(vec![Tool::Plane {
        point: [0.0; 3],
        normal: [1.0, 0.0, 0.0],
    }])
    .unwrap();
    let mut d = Driver::new(client_with(5000, plan, Some(fault)));
    d.client.command(
        Command::SetVisibility {
            key: 1,
            mode: Visibility::Hidden,
        },
        None,
    );
    d.command(Command::AddTool(ToolKind::Sphere));
    let sphere = d.client.plan().pending.clone().unwrap();
    d.command(Command::Partition);
    d.command(Command::AddTool(ToolKind::Cylinder));
    let cylinder = d.client.plan().pending.clone().unwrap();
    release.store(true, Ordering::SeqCst);
    let out = d.settle();
    assert_scene_matches_view(&d.client, &out);
    let plan = d.client.plan().clone();
    assert_eq!(plan.ops.len(), 1);
    assert_eq!(
        plan.pending.as_ref(),
        Some(&sphere),
        "the failed tool is back"
    );
    // The message stays on the panel once the prefix it went back to is drawn.
    let error = d.client.job_status().error.clone().unwrap_or_default();
    assert!(
        error.contains("injected") && error.contains("back for editing"),
        "{error:?}"
    );
    // Its bit is gone from the visibility entries: only the plane's region is hidden.
    assert_eq!(plan.visibility.len(), 1, "{:?}", plan.visibility);
    assert_eq!(plan.visibility_of(1), Visibility::Hidden);
    d.command(Command::Undo);
    assert_eq!(
        d.client.plan().pending.as_ref(),
        Some(&cylinder),
        "Undo gives the cylinder back"
    );
    assert_eq!(d.client.plan().ops.len(), 1);
    d.command(Command::Redo);
    assert_eq!(d.client.plan(), &plan);
}

#[test]
fn the_frame_that_takes_up_a_snapshot_counts_as_a_job_frame() {
    let plan = Plan::from_tools(vec![Tool::Sphere {
        center: [0.0; 3],
        radius: 20.0,
    }])
    .unwrap();
    let mut d = Driver {
        client: client_with(20000, plan, None),
        t: 0.0,
        pen: default_pen(),
    };
    let first = d.client.snapshot().id;
    // The first frame asks for the partition.
    d.frame_with(Vec::new(), Vec::new());
    let start = Instant::now();
    loop {
        let out = d.frame_with(Vec::new(), Vec::new());
        if d.client.snapshot().id != first {
            assert!(out.during_job, "the frame that rebuilt the organ");
            break;
        }
        assert!(out.during_job, "a job runs");
        assert!(start.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(!d.frame_with(Vec::new(), Vec::new()).during_job);
}

// ------------------------------------------------------------------ model-based

/// One step of the model-based test.
#[derive(Clone, Debug)]
enum Step {
    /// Place a tool, drag it by the offset and partition (the common sequence).
    Place(usize, f32, f32, f32),
    Add(usize),
    Drag(f32, f32, f32),
    Partition,
    Discard,
    Undo,
    Redo,
    EditLast,
    NewStrategy,
    Strategy(Option<usize>),
    Visibility(usize, usize),
    Color(usize, u8),
}

fn step() -> impl Strategy<Value = Step> {
    prop_oneof![
        4 => (0usize..4, -40.0f32..50.0, -20.0f32..20.0, -20.0f32..20.0)
            .prop_map(|(k, x, y, z)| Step::Place(k, x, y, z)),
        2 => (0usize..4).prop_map(Step::Add),
        3 => (-40.0f32..40.0, -30.0f32..30.0, -30.0f32..30.0).prop_map(|(x, y, z)| Step::Drag(x, y, z)),
        4 => Just(Step::Partition),
        1 => Just(Step::Discard),
        3 => Just(Step::Undo),
        2 => Just(Step::Redo),
        1 => Just(Step::EditLast),
        1 => Just(Step::NewStrategy),
        2 => prop::option::of(0usize..3).prop_map(Step::Strategy),
        3 => (0usize..8, 0usize..3).prop_map(|(r, m)| Step::Visibility(r, m)),
        1 => (0usize..8, any::<u8>()).prop_map(|(r, c)| Step::Color(r, c)),
    ]
}

/// Tools whose origin lies more than 25 mm right of the organ's centre fail.
fn right_side_fails(centre_x: f64) -> (FaultHook, impl Fn(&Tool) -> bool) {
    let fails = move |t: &Tool| tool_frame(t).0.x > centre_x + 25.0;
    let hook: FaultHook = Arc::new(move |_, t: &Tool| {
        fails(t).then(|| Fault::Refuse("injected: right of the organ".into()))
    });
    (hook, fails)
}

fn apply(d: &mut Driver, s: &Step) {
    match s {
        Step::Place(k, x, y, z) => {
            apply(d, &Step::Add(*k));
            apply(d, &Step::Drag(*x, *y, *z));
            apply(d, &Step::Partition);
        }
        Step::Add(k) => {
            d.command(Command::AddTool(ToolKind::ALL[*k]));
        }
        Step::Drag(x, y, z) => {
            if d.client.plan().pending.is_some() {
                d.grab();
                d.move_pen(Vec3::new(*x, *y, *z) * 0.5);
                d.move_pen(Vec3::new(*x, *y, *z) * 0.5);
                d.tip(false);
                d.pen = default_pen();
            }
        }
        Step::Partition => {
            d.command(Command::Partition);
        }
        Step::Discard => {
            d.command(Command::DiscardTool);
        }
        Step::Undo => {
            d.command(Command::Undo);
        }
        Step::Redo => {
            d.command(Command::Redo);
        }
        Step::EditLast => {
            d.command(Command::EditLast);
        }
        Step::NewStrategy => {
            d.command(Command::NewStrategy);
        }
        Step::Strategy(s) => {
            d.command(Command::SetStrategy(*s));
        }
        Step::Visibility(r, m) => {
            let regions = d.client.regions();
            let key = regions[*r % regions.len()].key;
            let mode = [Visibility::Shown, Visibility::Ghosted, Visibility::Hidden][*m];
            d.command(Command::SetVisibility { key, mode });
        }
        Step::Color(r, c) => {
            let regions = d.client.regions();
            let key = regions[*r % regions.len()].key;
            // 0: back to the palette's colour.
            let color = (*c > 0).then_some(Rgb([*c, 255 - *c, 40]));
            d.command(Command::SetRegionColor { key, color });
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, .. ProptestConfig::default() })]

    /// After every step, once the jobs are done: the frame draws exactly the view's
    /// shown and ghosted regions; undo then redo gives the identical plan back; the
    /// plan's operations are exactly tools that succeed; the snapshot is the plan's
    /// and its regions tile the organ.
    #[test]
    fn the_client_keeps_its_state_straight(steps in prop::collection::vec(step(), 1..14)) {
        let base = phantom(5000);
        let b = base.mesh.bounds();
        let (hook, fails) = right_side_fails(0.5 * (b.min[0] + b.max[0]));
        let options = ClientOptions { jobs: JobOptions { threads: Some(1), fault: Some(hook) }, ..ClientOptions::default() };
        let mut d = Driver::new(Client::with_plan(base, Plan::default(), options));
        for s in &steps {
            apply(&mut d, s);
            let (depth, placing) = (d.client.history().depth(), d.client.plan().pending.is_some());
            let out = d.settle();
            // A job's result never adds history of its own (a failure corrects the
            // current step), except to keep a tool that was being placed.
            let after = d.client.history().depth();
            // (A correction equal to the step before replaces it: one undo step less.)
            let merged = depth.0 > 0 && after == (depth.0 - 1, depth.1);
            prop_assert!(after == depth || merged || (placing && after == (depth.0 + 1, depth.1)),
                "settling changed the history from {:?} to {:?}", depth, after);
            assert_scene_matches_view(&d.client, &out);
            assert_settled_and_consistent(&d.client);
            let plan = d.client.plan().clone();
            prop_assert!(plan.ops.iter().all(|o| !fails(&o.tool)), "a failing tool stayed in {:?}", plan.ops);
            if d.client.history().can_undo_redo().0 {
                d.client.command(Command::Undo, None);
                d.client.command(Command::Redo, None);
                prop_assert_eq!(d.client.plan(), &plan, "undo then redo");
            }
        }
    }
}

#[test]
fn a_pose_beyond_f32_in_millimetres_counts_as_untracked() {
    // 3e38 m is finite in f32 but not once in millimetres: the pen is dropped, not
    // turned into an infinite tool or a blank frame, and the client says so once.
    let mut d = Driver::new(client_with(5000, Plan::default(), None));
    d.command(Command::AddTool(ToolKind::Sphere));
    let placed = d.client.plan().pending.clone();
    d.pen = Pose::new(Vec3::new(3.0e38, 1.0, 0.0), Quat::IDENTITY);
    d.tip(true);
    let out = d.move_pen(Vec3::ZERO);
    d.tip(false);
    assert_eq!(d.client.plan().pending, placed, "nothing grabbed or moved");
    let finite =
        |m: &resect::render::SurfaceMesh| m.positions.iter().flatten().all(|x| x.is_finite());
    assert!(
        out.scene.extra.iter().all(|(m, _)| finite(m)),
        "no infinite pen gizmo"
    );
    let warnings: Vec<&String> = d
        .client
        .log
        .iter()
        .filter(|l| l.contains("outside the usable range"))
        .collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
}

#[test]
fn recentre_moves_the_organ_before_the_head_and_keeps_the_plan_and_the_tool_on_it() {
    let mut d = Driver::new(client_with(5000, Plan::default(), None));
    d.command(Command::AddTool(ToolKind::Sphere));
    let plan = d.client.plan().clone();
    let Some(Tool::Sphere { center, .. }) = plan.pending.clone() else {
        panic!("a sphere is placed")
    };
    let centre_mesh = Vec3::new(center[0] as f32, center[1] as f32, center[2] as f32);
    // The user walked 1.5 m to the right and turned left by 90°.
    let head = default_head();
    let turned = Pose::new(
        head.position + Vec3::new(1.5, 0.0, 0.0),
        Quat::from_rotation_y(std::f32::consts::FRAC_PI_2) * head.orientation,
    );
    d.t += 1.0 / 30.0;
    let input = InputFrame {
        t: d.t,
        head: Some(turned),
        commands: vec![Command::Recentre],
        ..InputFrame::default()
    };
    let out = d.client.frame(&input, false);
    assert_scene_matches_view(&d.client, &out);
    assert_eq!(d.client.plan(), &plan, "recentring changes no plan");
    // The tool (at the organ's centre) is now ahead (−X after the turn) and below.
    let offset = d.client.world_from_mesh().point(centre_mesh) - turned.position;
    assert!(offset.x < -0.29 && offset.z.abs() < 0.01, "{offset}");
    assert!((offset.y + 0.22).abs() < 1e-4, "{offset}");
    // The camera sees the organ straight ahead from there.
    let cam = d.client.camera(Some(&turned));
    let (eye, target) = (Vec3::from(cam.eye), Vec3::from(cam.target));
    let ahead = (target - eye).normalize();
    let to_tool = (centre_mesh - eye).normalize();
    assert!(ahead.dot(to_tool) > 0.99, "{ahead} {to_tool}");
}

/// The panel's Save writes the plan with its undo steps; Open brings the saved plan
/// back as one undo step; every command in between is in the journal, so reopening
/// without a save restores it. Without a plan file both are refused and say why.
#[test]
fn save_and_open_keep_the_plan_and_every_change_is_journaled() {
    use resect::plan::file::{MeshRef, PlanDoc, PlanHeader};
    use resect::plan::journal::{self, Autosave};
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("client_state-save");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.plan.json");
    let base = phantom(5000);
    let mut client = client_with(5000, Plan::default(), None);
    client.command(Command::SavePlan, None);
    assert!(
        client
            .job_status()
            .error
            .as_deref()
            .unwrap_or("")
            .contains("no plan file"),
        "{:?}",
        client.job_status()
    );
    let doc = PlanDoc {
        header: PlanHeader::new(MeshRef::of("phantom:5000", &base.mesh), Default::default()),
        history: client.history().clone(),
        journal_seq: 0,
    };
    client.set_autosave(Autosave::start(&path, &doc, false).unwrap());
    client.command(Command::AddTool(ToolKind::Sphere), None);
    client.command(Command::Partition, None);
    client.command(Command::SavePlan, None);
    let saved = client.plan().clone();
    assert_eq!(saved.ops.len(), 1);
    client.command(Command::AddTool(ToolKind::Sphere), None);
    client.command(Command::Partition, None);
    assert_eq!(client.plan().ops.len(), 2);
    // Not saved, but journaled: reopening restores both changes.
    let o = journal::open(&path, false).unwrap();
    assert_eq!((o.restored, o.doc.history.plan()), (2, client.plan()));
    client.command(Command::OpenPlan, None);
    assert_eq!(client.plan(), &saved);
    client.command(Command::Undo, None);
    assert_eq!(
        client.plan().ops.len(),
        2,
        "Undo gives the unsaved plan back"
    );
    // The saved file has the undo steps that led to it.
    let mut h = resect::plan::file::read(&path).unwrap().history;
    assert!(h.undo() && h.undo());
    assert!(h.plan().ops.is_empty() && h.plan().pending.is_none());
}
