//! The client's clinical figures: computed off the frame thread for every view,
//! equal to `figures_of` on the same partition, shown side by side on the panel's
//! Compare tab, greyed while a newer plan's figures are pending, and drawn.

#[path = "support/cli.rs"]
mod cli;
mod support;

use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use resect::app::client::{Client, ClientOptions, FrameOut, PanelSource};
use resect::app::margins::MARGIN_COLOR;
use resect::geom::Tolerances;
use resect::interact::compare::{compare_table, PanelTab};
use resect::interact::{InputFrame, PanelEvent};
use resect::jobs::figures::FigureAnatomy;
use resect::jobs::JobOptions;
use resect::mesh::phantom::{generate, Phantom, PhantomParams};
use resect::partition::tool::Tool;
use resect::partition::Partition;
use resect::plan::report::ViewFigures;
use resect::plan::{Plan, Visibility};

/// The panel drawn flat at the window's top left, at its own size.
const PANEL_RECT: [f32; 4] = [0.0, 0.0, 500.0, 360.0];
const WINDOW: (u32, u32) = (640, 480);

/// Two strategies on the phantom: Strategy 1 hides what lies beyond a plane 10 mm
/// past the first tumour (which it takes out), Strategy 2 a sphere around the
/// second tumour; Strategy 2 is active.
fn two_strategies(ph: &Phantom) -> Plan {
    let (t0, t1) = (&ph.tumours[0], &ph.tumours[1]);
    let mut plan = Plan::default();
    plan.new_strategy();
    plan.pending = Some(Tool::Plane {
        point: [t0.center[0] - t0.radii[0] - 10.0, 0.0, 0.0],
        normal: [-1.0, 0.0, 0.0],
    });
    plan.commit_pending().unwrap();
    plan.set_visibility(plan.key(0b01), Visibility::Hidden);
    plan.new_strategy();
    plan.pending = Some(Tool::Sphere {
        center: t1.center,
        radius: t1.radii[0] + 8.0,
    });
    plan.commit_pending().unwrap();
    plan.set_visibility(plan.key(0b10), Visibility::Hidden);
    plan
}

/// A client on a small phantom with `plan`, whose figures thread computes once per
/// message on the returned sender.
fn client(ph: &Phantom, plan: Plan) -> (Client, Sender<()>) {
    let (release, hold) = crossbeam_channel::unbounded();
    let options = ClientOptions {
        jobs: JobOptions {
            threads: Some(1),
            fault: None,
        },
        figures_hold: Some(hold),
        ..ClientOptions::default()
    };
    let base = Partition::new(ph.mesh.clone(), Tolerances::default()).unwrap();
    (Client::with_plan(base, plan, options), release)
}

/// The next frame (33 ms after the last at `t`) with the panel over the window,
/// `events` its pointer; not to be drawn (the panel's texture changes wait).
fn frame(client: &mut Client, t: &mut f64, events: &[PanelEvent]) -> FrameOut {
    frame_drawn(client, t, events, false)
}

/// [`frame`], to be drawn when `submit`.
fn frame_drawn(client: &mut Client, t: &mut f64, events: &[PanelEvent], submit: bool) -> FrameOut {
    *t += 0.033;
    let input = InputFrame {
        t: *t,
        ..InputFrame::default()
    };
    let source = PanelSource::Window {
        rect: PANEL_RECT,
        events,
    };
    client.frame_with(&input, source, submit)
}

/// Clicks the named panel widget (press in one frame, release in the next).
fn click(client: &mut Client, t: &mut f64, name: &str) {
    let (x, y) = client.panel().widget(name).expect(name);
    frame(
        client,
        t,
        &[PanelEvent::Move(x, y), PanelEvent::Press(x, y)],
    );
    frame(client, t, &[PanelEvent::Release(x, y)]);
}

/// Frames until `done` holds (a minute at most); returns the frames made.
fn frames_until(client: &mut Client, t: &mut f64, done: impl Fn(&Client) -> bool) -> usize {
    let start = Instant::now();
    let mut n = 0;
    while !done(client) {
        assert!(start.elapsed() < Duration::from_secs(60), "waited a minute");
        frame(client, t, &[]);
        n += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
    n
}

/// The figures computed directly: the plan's operations applied to the phantom, the
/// tumour materials measured.
fn direct(ph: &Phantom, plan: &Plan) -> Vec<ViewFigures> {
    let mut part = Partition::new(ph.mesh.clone(), Tolerances::default()).unwrap();
    for tool in plan.tools() {
        part.apply(&tool).unwrap();
    }
    let materials: Vec<u32> = ph.tumours.iter().map(|t| t.material).collect();
    let tumours: Vec<_> = materials
        .iter()
        .map(|&m| resect::plan::report::Tumour::Material(m))
        .collect();
    resect::plan::report::figures_of(&part, plan, &tumours, &[])
}

fn phantom() -> Phantom {
    generate(&PhantomParams { target_tets: 8000 }).unwrap()
}

/// The phantom, its two strategies and a client on them whose partition is done and
/// whose panel shows the Compare tab (figures held), at time `t`.
struct Open {
    ph: Phantom,
    plan: Plan,
    client: Client,
    release: Sender<()>,
    t: f64,
}

fn compare_open() -> Open {
    let ph = phantom();
    let plan = two_strategies(&ph);
    let (mut client, release) = client(&ph, plan.clone());
    let mut t = 0.0;
    frames_until(&mut client, &mut t, |c| c.up_to_date());
    click(&mut client, &mut t, "tab.compare");
    assert_eq!(client.panel().tab(), PanelTab::Compare);
    Open {
        ph,
        plan,
        client,
        release,
        t,
    }
}

/// Shows Strategy 2's sphere again (it was hidden: resected).
fn show_the_sphere(client: &mut Client, plan: &Plan) {
    client.command(
        resect::interact::command::Command::SetVisibility {
            key: plan.key(0b10),
            mode: Visibility::Shown,
        },
        None,
    );
}

#[test]
fn the_panel_compares_the_strategies_with_figures_made_off_the_frame_thread() {
    let Open {
        ph,
        plan,
        mut client,
        release,
        mut t,
    } = compare_open();
    // The figures are held: frames go on while they are pending.
    let start = Instant::now();
    for k in 0..20 {
        let out = frame(&mut client, &mut t, &[]);
        assert!(out.cpu_ms < 1000.0, "frame {k} took {} ms", out.cpu_ms);
    }
    assert!(start.elapsed() < Duration::from_secs(20));
    assert!(client.figures().is_none() && !client.figures_current());
    assert!(client.panel().compare_cells().is_empty());
    release.send(()).unwrap();
    frames_until(&mut client, &mut t, |c| c.figures_current());
    let want = direct(&ph, &plan);
    assert_eq!(client.figures().unwrap().views, want);
    // Both strategies take their tumour out (the trunk cuts nothing).
    assert!(want[1].tumours[0].r0 && !want[1].tumours[1].r0, "{want:?}");
    assert!(want[2].tumours[1].r0 && !want[2].tumours[0].r0, "{want:?}");
    let margin = want[1].tumours[0].margin_mm.unwrap();
    assert!(
        margin > 3.0 && margin < 12.0,
        "plane 10 mm past the tumour: {margin}"
    );
    assert!(want[2].resected_ml > 0.0 && want[2].cut_area_cm2 > 0.0);
    frame(&mut client, &mut t, &[]);
    let cells = client.panel().compare_cells().to_vec();
    assert_eq!(cells, compare_table(&want, Some(1)));
    assert_eq!(cells[0][1..], ["Trunk", "Strategy 1", "▶ Strategy 2"]);
    assert!(cells.iter().any(|r| r[2] == "R0") && cells.iter().any(|r| r[3] == "R0"));
    // The active view's margins are drawn: a rod between the closest points and a
    // marker on each, centred on them.
    let marks = |out: &FrameOut| -> Vec<[f32; 3]> {
        out.scene
            .xray
            .iter()
            .filter(|(_, c)| *c == MARGIN_COLOR)
            .map(|(m, _)| {
                let n = m.positions.len() as f32;
                let sum = m
                    .positions
                    .iter()
                    .fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
                sum.map(|x| x / n)
            })
            .collect()
    };
    let drawn = marks(&frame(&mut client, &mut t, &[]));
    let ends: Vec<[f64; 3]> = want[2]
        .tumours
        .iter()
        .filter_map(|t| t.margin_at)
        .flatten()
        .collect();
    assert_eq!(ends.len(), 4, "both tumours have a margin in Strategy 2");
    for e in &ends {
        let near = |c: &[f32; 3]| (0..3).all(|k| (c[k] as f64 - e[k]).abs() < 1e-3);
        assert!(drawn.iter().any(near), "no marker at {e:?}: {drawn:?}");
    }
    assert_eq!(drawn.len(), 6, "two rods and four markers: {drawn:?}");

    // Showing Strategy 2's sphere again: the old figures stay, marked stale, until
    // the new ones come; then they are the new plan's.
    show_the_sphere(&mut client, &plan);
    frame(&mut client, &mut t, &[]);
    assert!(!client.figures_current());
    assert_eq!(client.panel().compare_cells(), cells.as_slice());
    release.send(()).unwrap();
    frames_until(&mut client, &mut t, |c| c.figures_current());
    let want = direct(&ph, client.plan());
    assert_eq!(client.figures().unwrap().views, want);
    assert_eq!(want[2].resected_ml, 0.0);
    assert!(!want[2].tumours[1].r0);
    // Strategy 2 cuts nothing now: no margins; nor are they drawn on Regions.
    assert!(marks(&frame(&mut client, &mut t, &[])).is_empty());
    click(&mut client, &mut t, "tab.regions");
    client.command(
        resect::interact::command::Command::SetStrategy(Some(0)),
        None,
    );
    // (Switching the strategy changes no figure: they stay current.)
    assert!(client.figures_current());
    assert!(marks(&frame(&mut client, &mut t, &[])).is_empty());
    drop(release);
}

/// The Compare tab is drawn: its table's text is bright where the figures are
/// current and grey while newer ones are pending.
#[test]
fn the_compare_tab_is_drawn_bright_when_current_and_grey_when_stale() {
    let Some(mut renderer) = support::renderer() else {
        return;
    };
    let Open {
        plan,
        mut client,
        release,
        mut t,
        ..
    } = compare_open();
    release.send(()).unwrap();
    frames_until(&mut client, &mut t, |c| c.figures_current());
    // The table lies between the status lines and the last row of buttons.
    let top = client.panel().widget_rects();
    let rect = |name: &str| top.iter().find(|(n, _)| n == name).unwrap().1;
    let (y0, y1) = (rect("strategy.trunk")[3] + 40.0, rect("recentre")[1]);
    let mut bright_text = |client: &mut Client, t: &mut f64| {
        let mut image = None;
        for _ in 0..3 {
            let out = frame_drawn(client, t, &[], true);
            image = Some(
                renderer
                    .render_offscreen(&out.scene, WINDOW.0, WINDOW.1)
                    .unwrap(),
            );
        }
        let image = image.unwrap();
        let mut n = 0;
        for y in y0 as u32..y1 as u32 {
            for x in 0..500 {
                let p = image.pixel(x, y);
                n += usize::from(p[..3].iter().all(|&c| c >= 200));
            }
        }
        n
    };
    let current = bright_text(&mut client, &mut t);
    show_the_sphere(&mut client, &plan);
    let stale = bright_text(&mut client, &mut t);
    assert!(!client.figures_current());
    assert!(
        current > 400 && stale * 4 < current,
        "bright text pixels: current {current}, stale {stale}"
    );
    support::assert_validation_clean(&renderer);
    drop(release);
}

/// Surfaces given as the tumours and vessels (`--tumour`, `--vessels`) are measured
/// too: a sphere round the first tumour is a tumour, and the figures list it after
/// the materials.
#[test]
fn surface_tumours_given_to_the_client_are_measured() {
    let ph = phantom();
    let plan = two_strategies(&ph);
    let (mut client, release) = client(&ph, plan.clone());
    let t0 = &ph.tumours[0];
    let around = resect::geom::TriSurface::geodesic_sphere(t0.center, t0.radii[0] + 1.0, 8);
    client.set_anatomy(FigureAnatomy {
        materials: vec![t0.material],
        tumour_files: vec![resect::jobs::figures::NamedSurface {
            name: "sphere.stl".into(),
            surface: around,
        }],
        vessel_files: Vec::new(),
        centerlines: Vec::new(),
    });
    drop(release); // no hold
    let mut t = 0.0;
    frames_until(&mut client, &mut t, |c| c.figures_current());
    let views = &client.figures().unwrap().views;
    let names: Vec<&str> = views[1].tumours.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["material 2", "sphere.stl"]);
    // Strategy 1's plane lies 10 mm past the tumour, 9 mm past the sphere.
    let sphere = &views[1].tumours[1];
    assert!(sphere.r0, "{sphere:?}");
    let margin = sphere.margin_mm.unwrap();
    assert!(margin > 7.0 && margin < 10.0, "{margin}");
}

/// `resect replay --plan P --vessels V`: the plan brings its tumour file, the
/// replay measures it and the vessels in report.json's figures, keeps both in the
/// plan it saves, and `resect report` on that plan gives the same figures.
#[test]
fn a_replay_reports_the_figures_of_its_plans_anatomy_files() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("client_figures-replay");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ph = phantom();
    let t0 = &ph.tumours[0];
    let around = resect::geom::TriSurface::geodesic_sphere(t0.center, t0.radii[0] + 1.0, 8);
    resect::mesh::io::write_surface(&dir.join("around.ply"), &around).unwrap();
    let at = [t0.center[0] + 30.0, t0.center[1], t0.center[2]];
    let vessel = resect::geom::TriSurface::geodesic_sphere(at, 3.0, 6);
    resect::mesh::io::write_surface(&dir.join("vessel.ply"), &vessel).unwrap();
    let plane = format!("plane:{},0,0,1,0,0", at[0]);
    let run = |args: &[&str]| {
        let (code, text) = cli::resect_in(&dir, args);
        assert_eq!(code, Some(0), "{args:?}: {text}");
        text
    };
    run(&[
        "partition",
        "--phantom-tets",
        "8000",
        "--op",
        &plane,
        "--save-plan",
        "p.json",
        "--tumour",
        "around.ply",
    ]);
    // The plane's inside (the first tumour's side) hidden: resected in the trunk.
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("p.json")).unwrap()).unwrap();
    doc["plan"]["visibility"] =
        serde_json::json!([{"strategy": null, "region": "o0+", "mode": "hidden"}]);
    std::fs::write(dir.join("p.json"), doc.to_string()).unwrap();
    // A session in which nobody moves.
    let still = r#"{"t": 0.0, "head": null, "pen": null, "panel": null, "buttons": {"tip": false, "secondary": false}}"#;
    std::fs::write(
        dir.join("still.poses"),
        format!(
            "{}\n{still}\n{}\n",
            r#"{"format": "resect-poses", "version": 1, "units": "m", "space": "world", "devices": ["head", "pen", "panel"], "mesh": "phantom:8000"}"#,
            still.replace("0.0", "0.5")
        ),
    )
    .unwrap();
    run(&[
        "replay",
        "still.poses",
        "--no-render",
        "--out",
        "out",
        "--plan",
        "p.json",
        "--save-plan",
        "end.json",
        "--vessels",
        "vessel.ply",
    ]);
    let read = |p: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join(p)).unwrap()).unwrap()
    };
    let figures = read("out/report.json")["figures"].clone();
    let names: Vec<&str> = figures[0]["tumours"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["material 2", "material 3", "around.ply"]);
    let trunk = &figures[0];
    // The first tumour and the sphere round it are resected, 6 mm from the cut at
    // least; the vessel on the plane is crossed once, where its radius is 3 mm.
    assert_eq!(trunk["tumours"][0]["r0"], true);
    assert_eq!(trunk["tumours"][2]["r0"], true);
    let margin = trunk["tumours"][2]["margin_mm"].as_f64().unwrap();
    assert!((5.0..7.0).contains(&margin), "{margin}");
    let crossings = trunk["vessels"].as_array().unwrap();
    assert_eq!(crossings.len(), 1, "{crossings:?}");
    let r = crossings[0]["radius_mm"].as_f64().unwrap();
    assert!(r > 2.5 && r <= 3.0, "{r}");
    run(&["report", "end.json", "--json", "r.json"]);
    assert_eq!(figures, read("r.json"));
    // A missing file is named, before the session runs.
    let (code, text) = cli::resect_in(
        &dir,
        &[
            "replay",
            "still.poses",
            "--no-render",
            "--tumour",
            "nope.stl",
        ],
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("--tumour: nope.stl"), "{text}");
}

/// A tumour given as a file colours the client's cut as a tumour material does: a
/// box without tumour tets, cut through a ball tumour file, its far side hidden.
#[test]
fn a_tumour_file_colours_the_cut() {
    use resect::app::cut_colors::{CUT_FAR_COLOR, CUT_NEAR_COLOR};
    let mesh = resect::mesh::grid::box_mesh([16, 16, 16], [0.0; 3], [40.0; 3]);
    let base = Partition::new(mesh, Tolerances::default()).unwrap();
    let mut plan = Plan::from_tools(vec![Tool::Plane {
        point: [0.0, 0.0, 16.0],
        normal: [0.0, 0.0, 1.0],
    }])
    .unwrap();
    plan.set_visibility(1, Visibility::Hidden);
    let options = ClientOptions {
        jobs: JobOptions {
            threads: Some(1),
            fault: None,
        },
        ..ClientOptions::default()
    };
    let mut client = Client::with_plan(base, plan, options);
    let mut t = 0.0;
    let cut_colours = |out: &FrameOut, c: [f32; 4]| {
        let ids: Vec<u32> = out
            .scene
            .styles
            .iter()
            .filter(|s| s.color == c)
            .map(|s| s.id)
            .collect();
        out.scene
            .organ
            .tri_region
            .iter()
            .filter(|r| ids.contains(r))
            .count()
    };
    frames_until(&mut client, &mut t, |c| {
        c.snapshot().partition.ops.len() == 1
    });
    let plain = frame(&mut client, &mut t, &[]);
    assert_eq!(
        cut_colours(&plain, CUT_NEAR_COLOR),
        0,
        "no tumour, no bands"
    );
    let ball = resect::geom::TriSurface::geodesic_sphere([20.0, 20.0, 14.0], 6.0, 8);
    client.set_anatomy(FigureAnatomy {
        tumour_files: vec![resect::jobs::figures::NamedSurface {
            name: "ball.stl".into(),
            surface: ball,
        }],
        ..FigureAnatomy::default()
    });
    let out = frame(&mut client, &mut t, &[]);
    let (near, far) = (
        cut_colours(&out, CUT_NEAR_COLOR),
        cut_colours(&out, CUT_FAR_COLOR),
    );
    assert!(
        near > 10 && far > 10,
        "near {near}, far {far} cut triangles"
    );
}
