//! The pen and the panel replayed from crafted pose files (tests/fixtures/input, made
//! from the shipped sessions): what the pen hits, what a click does, how a tool scales,
//! and that the tool being placed stays visible inside the organ (id-buffer pixels).
//!
//! Plan-state checks run without a GPU; the visibility check draws every frame.

mod support;

use std::path::{Path, PathBuf};

use resect::app::client::{Client, ClientOptions};
use resect::app::replay::{replay, ReplayOptions, ReplayOutcome};
use resect::app::synth::SESSION_MESH;
use resect::interact::pose_file::{PoseFile, PoseFileSource};
use resect::interact::tools::{extent, SizeBounds};
use resect::interact::PoseSource;
use resect::partition::tool::Tool;
use resect::partition::Partition;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/input")
        .join(name)
}

fn base() -> Partition {
    support::session_base()
}

fn read(name: &str) -> PoseFile {
    let file = PoseFile::read(fixture(name)).unwrap();
    assert_eq!(file.header.mesh.as_deref(), Some(SESSION_MESH), "{name}");
    file
}

/// Replays `name` without drawing; the client afterwards.
fn replay_plan(name: &str) -> Client {
    let mut client = Client::new(base(), ClientOptions::default());
    let opts = ReplayOptions {
        every: 0,
        ..ReplayOptions::default()
    };
    replay(
        &mut client,
        &mut PoseFileSource::new(read(name)),
        None,
        &opts,
    )
    .unwrap();
    client
}

/// Lines of the client's log that record a panel command (the log's other lines are
/// job events and "tool moved").
fn commands(client: &Client) -> Vec<String> {
    let events = ["snapshot ", "partition requested", "tool moved"];
    client
        .log
        .iter()
        .filter(|l| !events.iter().any(|e| l.starts_with(e)))
        .cloned()
        .collect()
}

fn sphere(t: Option<&Tool>) -> ([f64; 3], f64) {
    match t {
        Some(Tool::Sphere { center, radius }) => (*center, *radius),
        other => panic!("expected a placed sphere, found {other:?}"),
    }
}

#[test]
fn the_back_of_the_panel_cannot_be_clicked() {
    let client = replay_plan("c1_behind_panel.poses");
    assert_eq!(commands(&client), Vec::<String>::new());
    assert_eq!(client.plan().pending, None, "no plane added from behind");
}

#[test]
fn a_button_behind_the_organ_cannot_be_clicked() {
    let client = replay_plan("c2_panel_behind_organ.poses");
    assert_eq!(commands(&client), Vec::<String>::new());
    assert_eq!(client.plan().pending, None);
}

#[test]
fn a_tap_inside_the_tool_grabs_it_instead_of_partitioning() {
    let client = replay_plan("c3c_tap.poses");
    let log = commands(&client);
    assert_eq!(log, ["AddTool(Sphere)"], "{:?}", client.log);
    assert!(client.plan().ops.is_empty(), "no partition");
    assert!(
        client.log.iter().any(|l| l == "tool moved"),
        "{:?}",
        client.log
    );
    sphere(client.plan().pending.as_ref());
}

#[test]
fn a_drag_inside_the_tool_moves_it_wherever_the_panel_is() {
    let control = replay_plan("c3b_control.poses");
    let behind = replay_plan("c3_grab_vs_panel.poses");
    let (c0, r0) = sphere(control.plan().pending.as_ref());
    let (c1, r1) = sphere(behind.plan().pending.as_ref());
    assert_eq!(
        (c0, r0),
        (c1, r1),
        "the panel behind the organ changes nothing"
    );
    assert_eq!(commands(&behind), ["AddTool(Sphere)"], "{:?}", behind.log);
    // Placed at the organ's centre, then moved 20 mm along +x with the pen.
    let start = control.snapshot().partition.mesh.bounds().center();
    assert!(
        (c0[0] - start[0] - 20.0).abs() < 0.5,
        "moved 20 mm: {c0:?} from {start:?}"
    );
}

#[test]
fn near_the_panel_the_tip_clicks_what_it_is_over() {
    let client = replay_plan("c4_grazing.poses");
    assert_eq!(commands(&client), ["AddTool(Plane)"], "{:?}", client.log);
    assert!(matches!(client.plan().pending, Some(Tool::Plane { .. })));
}

/// Runs a pose file frame by frame (no drawing); the placed tool after each frame.
fn tools_per_frame(name: &str) -> (Vec<Option<Tool>>, SizeBounds) {
    let mut source = PoseFileSource::new(read(name));
    let mut client = Client::new(base(), ClientOptions::default());
    let bounds = SizeBounds::for_organ(client.snapshot().partition.mesh.bounds().diagonal());
    let t0 = source.file().samples[0].t;
    let end = source.end_time().unwrap();
    let mut tools = Vec::new();
    for k in 0.. {
        let t = t0 + k as f64 / 30.0;
        let input = source.frame(t);
        client.frame(&input, false);
        tools.push(client.plan().pending.clone());
        if t >= end {
            break;
        }
    }
    (tools, bounds)
}

#[test]
fn scaling_from_the_tool_centre_does_not_jump() {
    let (tools, _) = tools_per_frame("b3_centre.poses");
    let radii: Vec<f64> = tools.iter().flatten().map(|t| sphere(Some(t)).1).collect();
    let (first, last) = (radii[0], *radii.last().unwrap());
    // Secondary pressed at the centre, then a 5 mm move: against the minimum lever
    // (half the radius) the radius grows by 10 mm.
    assert!((last - first - 10.0).abs() < 0.5, "{first} -> {last}");
    let step = radii
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(step < 2.0, "largest change in one frame {step} mm");
}

#[test]
fn repeated_scaling_stays_within_the_size_bounds() {
    for (name, shrinks) in [
        ("b1_sphere_tiny.poses", true),
        ("b2_sphere_huge.poses", false),
    ] {
        let (tools, bounds) = tools_per_frame(name);
        let extents: Vec<(f64, f64)> = tools.iter().flatten().filter_map(extent).collect();
        assert!(extents.len() > 100, "{name}: the sphere was placed");
        for e in &extents {
            assert!(
                bounds.contain(*e),
                "{name}: extent {e:?} outside {bounds:?}"
            );
        }
        // The scaling did act, up to the bound it pushes against.
        let (first, last) = (extents[0].1, extents.last().unwrap().1);
        if shrinks {
            assert!(last < first * 0.8, "{name}: {first} -> {last}");
        } else {
            assert!(
                (last - bounds.max).abs() < 1e-9,
                "{name}: {first} -> {last}"
            );
        }
    }
}

#[test]
fn the_held_tool_is_visible_inside_the_organ_in_every_frame_of_the_drag() {
    let Some(mut renderer) = support::renderer() else {
        return;
    };
    let mut client = Client::new(base(), ClientOptions::default());
    let file = read("c3b_control.poses");
    // The drag: from the tip's press to its release.
    let presses: Vec<f64> = file
        .samples
        .windows(2)
        .filter(|w| w[0].buttons.tip != w[1].buttons.tip)
        .map(|w| w[1].t)
        .collect();
    let (down, up) = (presses[presses.len() - 2], presses[presses.len() - 1]);
    let opts = ReplayOptions {
        every: 1,
        size: (160, 120),
        ..ReplayOptions::default()
    };
    let out: ReplayOutcome = replay(
        &mut client,
        &mut PoseFileSource::new(file),
        Some(&mut renderer),
        &opts,
    )
    .unwrap();
    support::assert_validation_clean(&renderer);
    let (centre, radius) = sphere(client.plan().pending.as_ref());
    let b = client.snapshot().partition.mesh.bounds();
    let inside = (0..3).all(|k| centre[k] - radius > b.min[k] && centre[k] + radius < b.max[k]);
    assert!(inside, "the sphere lies inside the organ's box");
    let drag: Vec<_> = out
        .drawn
        .iter()
        .filter(|f| f.t >= down && f.t <= up)
        .collect();
    assert!(drag.len() >= 15, "{} frames of the drag", drag.len());
    for f in drag {
        let organ: usize = f.region_pixels.values().sum();
        assert!(
            f.tool_pixels > 0 && organ > 0,
            "frame {}: tool {} px, organ {organ} px",
            f.frame,
            f.tool_pixels
        );
    }
}
