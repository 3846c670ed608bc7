//! Property test of the pen on the panel: over random panel and pen poses, with a tool
//! and an organ triangle that may stand in the way, a tip click issues exactly the
//! command of the widget whose front the pen reaches first — checked against an
//! independent computation here (plane equations in world space, not the panel's
//! inverse transform), and nothing when the tip is on the tool, the pen is behind the
//! panel, points away, or something opaque lies between (short of the last few
//! centimetres in front of the face, where the tip touches the panel).

use glam::{Mat3, Quat, Vec3};
use proptest::prelude::*;

use resect::geom::Aabb;
use resect::interact::command::PanelTab;
use resect::interact::panel::{Command, JobStatus, PanelDriver, PanelModel};
use resect::interact::tools::HOVER_MM;
use resect::interact::{
    Button, ButtonEdge, InputFrame, Interaction, OrganSurface, PanelGeometry, Pose, Surroundings,
    ToolKind, NEAR_PANEL_M, PANEL_FACE_M, PANEL_FACE_Z_M, RAY_REACH_M, TIP_SLACK_M,
};
use resect::partition::tool::Tool;
use resect::plan::{Plan, Volumes};

/// Mesh millimetres from world metres (the organ's origin at the world's).
fn mesh_from_world(w: Vec3) -> Vec3 {
    w * 1000.0
}

/// The command a click on the named widget issues with the model below (undo on,
/// redo off, no operations), or `None` for a disabled one.
fn command_of(name: &str) -> Option<Command> {
    for k in ToolKind::ALL {
        if name == format!("tool.{}", k.label().to_lowercase()) {
            return Some(Command::AddTool(k));
        }
    }
    match name {
        "partition" => Some(Command::Partition),
        "discard" => Some(Command::DiscardTool),
        "undo" => Some(Command::Undo),
        "strategy.trunk" => Some(Command::SetStrategy(None)),
        "strategy.new" => Some(Command::NewStrategy),
        "recentre" => Some(Command::Recentre),
        "plan.save" => Some(Command::SavePlan),
        "plan.open" => Some(Command::OpenPlan),
        "tab.regions" => Some(Command::ShowTab(PanelTab::Regions)),
        "tab.compare" => Some(Command::ShowTab(PanelTab::Compare)),
        "redo" | "edit_last" => None,
        other => panic!("the test does not know widget {other}"),
    }
}

/// One random case, in world metres.
#[derive(Clone, Debug)]
struct Case {
    world_from_panel: Pose,
    tip: Vec3,
    dir: Vec3,
    /// The tool being placed: a sphere (centre, radius), metres.
    sphere: Option<(Vec3, f32)>,
    /// An opaque organ triangle.
    triangle: Option<[Vec3; 3]>,
}

/// Why the independent computation gives no widget, or the pixel it reaches; `None`
/// when the case lies too close to a decision boundary for two float computations to
/// agree (such cases are skipped).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Expect {
    Grab,
    Nothing,
    Pixel(f32, f32),
}

const EPS: f32 = 1e-4;

fn near(a: f32, b: f32) -> bool {
    (a - b).abs() < EPS
}

/// Where the tip or ray reaches the panel's front face (world space) and the tip's
/// height over the face.
fn reach(c: &Case) -> Option<Option<(Vec3, f32)>> {
    let rot = Mat3::from_quat(c.world_from_panel.orientation);
    let (ex, ey, n) = (rot.x_axis, rot.y_axis, rot.z_axis);
    let face_centre = c.world_from_panel.position + n * PANEL_FACE_Z_M;
    let height = (c.tip - face_centre).dot(n);
    let along = c.dir.dot(n);
    if near(height, -TIP_SLACK_M) || near(height, NEAR_PANEL_M) {
        return None;
    }
    let on_face = if height < -TIP_SLACK_M {
        return Some(None);
    } else if height <= NEAR_PANEL_M {
        if near(along, 0.5) {
            return None;
        }
        if along > 0.5 {
            return Some(None);
        }
        c.tip - n * height
    } else {
        if along.abs() < 1e-3 {
            return None;
        }
        if along > 0.0 {
            return Some(None);
        }
        let t = -height / along;
        if near(t, RAY_REACH_M) {
            return None;
        }
        if t > RAY_REACH_M {
            return Some(None);
        }
        c.tip + c.dir * t
    };
    let (u, v) = (
        (on_face - face_centre).dot(ex),
        (on_face - face_centre).dot(ey),
    );
    let (hw, hh) = (PANEL_FACE_M[0] * 0.5, PANEL_FACE_M[1] * 0.5);
    if near(u.abs(), hw) || near(v.abs(), hh) {
        return None;
    }
    Some((u.abs() < hw && v.abs() < hh).then_some((on_face, height)))
}

/// Whether the segment `a → b` meets the ball, or `None` when it nearly touches it.
fn segment_meets_ball(a: Vec3, b: Vec3, centre: Vec3, r: f32) -> Option<bool> {
    let d = b - a;
    let s = ((centre - a).dot(d) / d.length_squared().max(1e-12)).clamp(0.0, 1.0);
    let gap = (a + d * s - centre).length() - r;
    (gap.abs() > EPS).then_some(gap < 0.0)
}

/// Whether the segment `a → b` crosses the triangle, or `None` when it nearly grazes an
/// edge or ends on its plane. Plane crossing, then same-side tests on the edges.
fn segment_meets_triangle(a: Vec3, b: Vec3, tri: [Vec3; 3]) -> Option<bool> {
    let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
    let (sa, sb) = ((a - tri[0]).dot(n), (b - tri[0]).dot(n));
    if sa.abs() < EPS || sb.abs() < EPS {
        return None;
    }
    if (sa > 0.0) == (sb > 0.0) {
        return Some(false);
    }
    let q = a + (b - a) * (sa / (sa - sb));
    let mut inside = true;
    for k in 0..3 {
        let (p0, p1) = (tri[k], tri[(k + 1) % 3]);
        let e = (p1 - p0).normalize();
        let side = e.cross(q - p0).dot(n);
        if side.abs() < EPS {
            return None;
        }
        inside &= side > 0.0;
    }
    Some(inside)
}

fn expect(c: &Case) -> Option<Expect> {
    if let Some((centre, r)) = c.sphere {
        // The hover distance is in mesh millimetres.
        let gap = (c.tip - centre).length() - r - HOVER_MM as f32 / 1000.0;
        if gap.abs() < EPS {
            return None;
        }
        if gap < 0.0 {
            return Some(Expect::Grab);
        }
    }
    let Some((on_face, height)) = reach(c)? else {
        return Some(Expect::Nothing);
    };
    // Obstacles count up to where the way is NEAR_PANEL_M above the face: a tip
    // nearer than that touches the panel.
    let mut blocked = false;
    if height > NEAR_PANEL_M {
        let open_end = c.tip + (on_face - c.tip) * ((height - NEAR_PANEL_M) / height);
        if let Some((centre, r)) = c.sphere {
            blocked |= segment_meets_ball(c.tip, open_end, centre, r)?;
        }
        if let Some(tri) = c.triangle {
            blocked |= segment_meets_triangle(c.tip, open_end, tri)?;
        }
    }
    if blocked {
        return Some(Expect::Nothing);
    }
    let rot = Mat3::from_quat(c.world_from_panel.orientation);
    let local = on_face - c.world_from_panel.position;
    let (u, v) = (local.dot(rot.x_axis), local.dot(rot.y_axis));
    Some(Expect::Pixel(
        (u / PANEL_FACE_M[0] + 0.5) * 500.0,
        (0.5 - v / PANEL_FACE_M[1]) * 360.0,
    ))
}

fn unit(v: Vec3) -> Vec3 {
    v.try_normalize().unwrap_or(Vec3::Z)
}

fn vec3(r: f32) -> impl Strategy<Value = Vec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

prop_compose! {
    fn case()(
        panel_at in vec3(0.5),
        axis in vec3(1.0),
        angle in 0.0f32..std::f32::consts::TAU,
        // Tip in panel space: over and around the face, in front and behind.
        local in (-0.16f32..0.16, -0.12f32..0.12, -0.06f32..0.4),
        // Aim: mostly at a point of the face (half of the time at the button rows
        // along its top), sometimes anywhere.
        aim in prop_oneof![
            (-0.14f32..0.14, -0.1f32..0.1),
            (-0.125f32..0.06, 0.064f32..0.088),
        ],
        wild in vec3(1.0),
        aim_wild in 0u8..6,
        sphere in proptest::option::weighted(0.4, (0.0f32..1.0, vec3(0.04), 0.005f32..0.05)),
        triangle in proptest::option::weighted(
            0.3,
            (0.0f32..1.0, vec3(0.1), vec3(0.1), vec3(0.1)),
        ),
    ) -> Case {
        let world_from_panel = Pose::new(panel_at, Quat::from_axis_angle(unit(axis), angle));
        let at = |p: Vec3| world_from_panel.transform_point(p);
        let tip = at(Vec3::new(local.0, local.1, local.2));
        let target = at(Vec3::new(aim.0, aim.1, PANEL_FACE_Z_M));
        let dir = if aim_wild == 0 { unit(wild) } else { unit(target - tip) };
        // Obstacles somewhere along the way from the tip to the target, or near it.
        let between = |s: f32, off: Vec3| tip + (target - tip) * s + off;
        Case {
            world_from_panel,
            tip,
            dir,
            sphere: sphere.map(|(s, off, r)| (between(s, off), r)),
            triangle: triangle.map(|(s, off, e1, e2)| {
                let c = between(s, off);
                [c - e1 - e2, c + e1 * 2.0 - e2, c - e1 + e2 * 2.0]
            }),
        }
    }
}

/// Clicks the panel with the pen of `c`; the commands and whether a grab began.
fn click(c: &Case, d: &mut PanelDriver, model: &PanelModel<'_>) -> (Vec<Command>, bool) {
    let geometry = PanelGeometry {
        world_from_panel: c.world_from_panel,
        pixels: d.pixels(),
    };
    let pen = Pose::new(c.tip, Quat::from_rotation_arc(-Vec3::Z, c.dir));
    let to_mm = |p: Vec3| mesh_from_world(p).as_dvec3().to_array();
    let tool = c.sphere.map(|(centre, r)| Tool::Sphere {
        center: to_mm(centre),
        radius: r as f64 * 1000.0,
    });
    let positions = c.triangle.map(|t| t.map(|p| mesh_from_world(p).to_array()));
    let world = Surroundings {
        panel: Some(&geometry),
        mesh_from_world: &mesh_from_world,
        organ: positions.as_ref().map(|p| OrganSurface {
            positions: p,
            indices: &[0, 1, 2],
            tri_region: &[0],
            opaque: &[true],
        }),
        organ_box: Aabb {
            min: [-500.0; 3],
            max: [500.0; 3],
        },
    };
    let mut i = Interaction::default();
    let mut commands = Vec::new();
    let mut grabbed = false;
    for (t, pressed) in [(1.0, true), (1.1, false)] {
        let input = InputFrame {
            t,
            pen: Some(pen),
            panel: Some(c.world_from_panel),
            edges: vec![ButtonEdge {
                t,
                button: Button::Tip,
                pressed,
                pen: Some(pen),
            }],
            ..InputFrame::default()
        };
        let u = i.update_inner(&input, tool.as_ref(), &world);
        grabbed |= u.grab_began;
        let (cmds, mut out) = d.run(t, &u.panel_events, model);
        out.textures_delta.clear();
        commands.extend(cmds);
    }
    (commands, grabbed)
}

/// The widget containing the pixel, `Some(None)` for none, `None` when the pixel is
/// within a pixel of a widget's border.
fn widget_at(d: &PanelDriver, x: f32, y: f32) -> Option<Option<String>> {
    let mut found = None;
    for (name, [x0, y0, x1, y1]) in d.widget_rects() {
        let within = |m: f32| x > x0 + m && x < x1 - m && y > y0 + m && y < y1 - m;
        if within(-1.0) && !within(1.0) {
            return None;
        }
        if within(1.0) {
            found = Some(name);
        }
    }
    Some(found)
}

/// The panel's contents in every case: an empty plan, undo on, redo off.
fn model<'a>(plan: &'a Plan, job: &'a JobStatus) -> PanelModel<'a> {
    PanelModel {
        plan,
        regions: &[],
        volumes: Volumes::default(),
        job,
        preview: None,
        undo_redo: (true, false),
        falloff_cells: None,
        figures: None,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn a_click_lands_only_on_the_widget_the_pen_reaches_first(c in case()) {
        let (plan, job) = (Plan::default(), JobStatus::default());
        let model = model(&plan, &job);
        let mut d = PanelDriver::default();
        for k in 0..2 {
            let (_, mut out) = d.run(k as f64 * 0.1, &[], &model);
            out.textures_delta.clear();
        }
        let expected = expect(&c);
        prop_assume!(expected.is_some(), "on a decision boundary");
        let want = match expected.expect("assumed") {
            Expect::Grab => {
                let (commands, grabbed) = click(&c, &mut d, &model);
                prop_assert!(grabbed && commands.is_empty(), "{commands:?} {grabbed}");
                return Ok(());
            }
            Expect::Nothing => None,
            Expect::Pixel(x, y) => {
                let w = widget_at(&d, x, y);
                prop_assume!(w.is_some(), "on a widget's border");
                w.expect("assumed").and_then(|name| command_of(&name))
            }
        };
        let (commands, grabbed) = click(&c, &mut d, &model);
        prop_assert!(!grabbed);
        prop_assert_eq!(commands, want.into_iter().collect::<Vec<_>>(), "{:?}", expected);
    }
}

/// The generator reaches every outcome often enough for the property to mean something.
#[test]
fn the_cases_cover_clicks_misses_blocks_and_grabs() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let (plan, job) = (Plan::default(), JobStatus::default());
    let mut d = PanelDriver::default();
    for k in 0..2 {
        let (_, mut out) = d.run(k as f64 * 0.1, &[], &model(&plan, &job));
        out.textures_delta.clear();
    }
    let mut runner = TestRunner::deterministic();
    let (mut pixels, mut nothing, mut grabs, mut blocked) = (0, 0, 0, 0);
    let mut commands = 0;
    for _ in 0..2000 {
        let c = case().new_tree(&mut runner).unwrap().current();
        match expect(&c) {
            Some(Expect::Pixel(x, y)) => {
                pixels += 1;
                let command = widget_at(&d, x, y).flatten().and_then(|n| command_of(&n));
                commands += usize::from(command.is_some());
            }
            Some(Expect::Nothing) => {
                nothing += 1;
                let clear = Case {
                    sphere: None,
                    triangle: None,
                    ..c.clone()
                };
                blocked += usize::from(matches!(expect(&clear), Some(Expect::Pixel(..))));
            }
            Some(Expect::Grab) => grabs += 1,
            None => {}
        }
    }
    eprintln!(
        "pixels {pixels} ({commands} on enabled buttons), nothing {nothing} \
         (blocked {blocked}), grabs {grabs}"
    );
    assert!(pixels > 400 && commands > 150 && nothing > 200 && blocked > 50 && grabs > 20);
}
