//! Session synthesis: a scripted "surgeon" that drives a headless [`Client`] with
//! pen and panel motion and records it as a pose file. It asks the client's panel
//! where each button is, so the recorded clicks land on the widgets a replay will
//! show. Waiting for a job is recorded as a `sync` sample, so replays are
//! deterministic. `resect dev synth-sessions` writes the shipped sessions with it.

use std::time::Duration;

use glam::{Quat, Vec3};

use super::client::{default_head, default_panel, default_pen, look_rotation, Client};
use crate::interact::pose_file::{Header, PoseFile, Sample};
use crate::interact::{Button, ButtonEdge, Buttons, InputFrame, PanelGeometry, Pose};

/// Frames per second of synthesised sessions.
pub const SYNTH_FPS: f64 = 30.0;

/// The scripted surgeon.
pub struct Robot {
    /// The client being driven.
    pub client: Client,
    step: u64,
    head: Pose,
    panel: Pose,
    pen: Pose,
    buttons: Buttons,
    prev: Buttons,
    sync_next: bool,
    samples: Vec<Sample>,
}

/// The pen's orientation for work on the organ: pointing forward and down.
fn working_orientation() -> Quat {
    look_rotation(Vec3::new(0.15, -0.6, -1.0), Vec3::Y)
}

impl Robot {
    /// A robot with the devices at their default poses.
    pub fn new(client: Client) -> Robot {
        let pen = default_pen();
        Robot {
            client,
            step: 0,
            head: default_head(),
            panel: default_panel(),
            pen,
            buttons: Buttons::default(),
            prev: Buttons::default(),
            sync_next: false,
            samples: Vec::new(),
        }
    }

    fn t(&self) -> f64 {
        self.step as f64 / SYNTH_FPS
    }

    /// Seconds recorded so far.
    pub fn duration(&self) -> f64 {
        self.t()
    }

    /// Records one frame and runs the client on it.
    pub fn tick(&mut self) {
        let t = self.t();
        let mut edges = Vec::new();
        for (button, was, now) in [
            (Button::Tip, self.prev.tip, self.buttons.tip),
            (
                Button::Secondary,
                self.prev.secondary,
                self.buttons.secondary,
            ),
        ] {
            if was != now {
                edges.push(ButtonEdge {
                    t,
                    button,
                    pressed: now,
                    pen: Some(self.pen),
                });
            }
        }
        let input = InputFrame {
            t,
            head: Some(self.head),
            pen: Some(self.pen),
            panel: Some(self.panel),
            buttons: self.buttons,
            edges,
            commands: Vec::new(),
        };
        self.client.frame(&input, false);
        self.samples.push(Sample {
            t,
            head: Some(self.head),
            pen: Some(self.pen),
            panel: Some(self.panel),
            buttons: self.buttons,
            sync: std::mem::take(&mut self.sync_next),
            commands: Vec::new(),
        });
        self.prev = self.buttons;
        self.step += 1;
    }

    /// Idles for `secs`.
    pub fn wait(&mut self, secs: f64) {
        for _ in 0..(secs * SYNTH_FPS).round() as u64 {
            self.tick();
        }
    }

    /// Moves the pen to `to` over `secs` (linear, slerp).
    pub fn move_pen(&mut self, to: Pose, secs: f64) {
        let from = self.pen;
        let n = ((secs * SYNTH_FPS).round() as u64).max(1);
        for k in 1..=n {
            self.pen = from.interpolate(&to, k as f32 / n as f32);
            self.tick();
        }
        self.pen = to;
    }

    /// Sets the tip button and records a frame.
    pub fn tip(&mut self, down: bool) {
        self.buttons.tip = down;
        self.tick();
    }

    /// Sets the secondary button and records a frame.
    pub fn secondary(&mut self, down: bool) {
        self.buttons.secondary = down;
        self.tick();
    }

    /// Waits (without recording) until every job is done and the snapshot is the
    /// plan's, then marks the next sample `sync`.
    pub fn settle(&mut self) {
        let start = std::time::Instant::now();
        while !self.client.up_to_date() {
            assert!(
                start.elapsed() < Duration::from_secs(600),
                "a job of the synthesised session did not finish"
            );
            std::thread::sleep(Duration::from_millis(5));
            // Let the client take the reply (not recorded: no time passes).
            let input = InputFrame {
                t: self.t(),
                head: Some(self.head),
                pen: Some(self.pen),
                panel: Some(self.panel),
                buttons: self.buttons,
                edges: Vec::new(),
                commands: Vec::new(),
            };
            self.client.frame(&input, false);
        }
        self.sync_next = true;
        self.tick();
    }

    /// Points the pen at a named panel widget and clicks it.
    pub fn click(&mut self, widget: &str) {
        self.click_fast(widget, 0.45);
    }

    /// [`Robot::click`] with the pen's travel time.
    pub fn click_fast(&mut self, widget: &str, travel: f64) {
        let (x, y) = self.client.panel().widget(widget).unwrap_or_else(|| {
            panic!(
                "the panel has no widget {widget} (has {:?})",
                self.client.panel().widget_names()
            )
        });
        let g = PanelGeometry {
            world_from_panel: self.panel,
            pixels: self.client.panel().pixels(),
        };
        self.move_pen(g.pen_pointing_at(x, y, 0.03), travel);
        self.wait(0.1);
        self.tip(true);
        self.wait(0.1);
        self.tip(false);
        self.wait(0.2);
    }

    fn world(&self, mesh: [f64; 3]) -> Vec3 {
        self.client.world_from_mesh().point(Vec3::new(
            mesh[0] as f32,
            mesh[1] as f32,
            mesh[2] as f32,
        ))
    }

    /// The pen's tip to a mesh point (working orientation).
    pub fn tip_to(&mut self, mesh: [f64; 3], secs: f64) {
        let to = Pose::new(self.world(mesh), working_orientation());
        self.move_pen(to, secs);
    }

    /// Grabs the placed tool at mesh point `at` and drags that point to `to`.
    pub fn drag(&mut self, at: [f64; 3], to: [f64; 3]) {
        self.tip_to(at, 0.5);
        self.wait(0.1);
        self.tip(true);
        self.tip_to(to, 1.0);
        self.wait(0.1);
        self.tip(false);
        self.wait(0.2);
    }

    /// Clicks the secondary button (with a grid placed: the next falloff).
    pub fn secondary_click(&mut self) {
        self.secondary(true);
        self.wait(0.1);
        self.secondary(false);
        self.wait(0.2);
    }

    /// Grabs the placed tool at `at` (away from its centre `centre`) and, in scale
    /// mode, moves the tip so its distance from the centre grows by `factor`.
    pub fn scale(&mut self, centre: [f64; 3], at: [f64; 3], factor: f64) {
        self.tip_to(at, 0.5);
        self.tip(true);
        self.secondary(true);
        let to = [0, 1, 2].map(|k| centre[k] + (at[k] - centre[k]) * factor);
        self.tip_to(to, 0.8);
        self.secondary(false);
        self.tip(false);
        self.wait(0.2);
    }

    /// The recorded session.
    pub fn finish(mut self, mesh: &str, note: &str) -> (PoseFile, Client) {
        self.wait(0.5);
        let file = PoseFile {
            header: Header::new(Some(mesh.to_string()), Some(note.to_string())),
            samples: self.samples,
        };
        (file, self.client)
    }
}

/// The shipped sessions: (file name, description, script).
pub type Script = fn(&mut Robot);

/// Tumour centres and radii of the built-in phantom (mm), for the scripts.
fn tumours() -> [([f64; 3], f64); 2] {
    let s = 0.958575;
    [
        ([35.0 * s, 5.0 * s, 8.0 * s], 23.0),
        ([-70.0 * s, -8.0 * s, 16.0 * s], 15.0),
    ]
}

fn organ_centre(r: &Robot) -> [f64; 3] {
    let b = r.client.snapshot().partition.mesh.bounds();
    crate::geom::lerp(b.min, b.max, 0.5)
}

/// Places a sphere from the palette and moves / sizes it to `centre`, `radius`.
fn place_sphere(r: &mut Robot, centre: [f64; 3], radius: f64) {
    r.click("tool.sphere");
    let c0 = organ_centre(r);
    let r0 = match &r.client.plan().pending {
        Some(crate::partition::tool::Tool::Sphere { radius, .. }) => *radius,
        other => panic!("expected a placed sphere, found {other:?}"),
    };
    r.drag(c0, centre);
    let at = [centre[0] + r0 * 0.5, centre[1], centre[2]];
    r.scale(centre, at, radius / r0);
}

/// Session 1, the paper's Figure 1: a plane cut to expose a tumour, hide one side,
/// a sphere around the tumour, partition, read the volumes.
pub fn figure1(r: &mut Robot) {
    let (t1, rad1) = tumours()[0];
    r.wait(0.5);
    r.click("tool.plane");
    let c = organ_centre(r);
    // The plane (normal +x) from the organ's centre to just left of the big tumour.
    r.drag(c, [t1[0] - rad1 - 6.0, c[1], c[2]]);
    r.click("partition");
    r.settle();
    // Hide the side the normal points to (outside, code 0): the tumour's side stays.
    r.click("region.0.hide");
    r.wait(0.3);
    r.click("region.0.show");
    r.click("region.1.hide");
    place_sphere(r, t1, rad1 + 10.0);
    r.click("partition");
    r.settle();
    // The resection: the sphere's inside on both sides of the plane; the plane's
    // far side comes back.
    r.click("region.01.hide");
    r.click("region.10.show");
    // Ghost the remnant's tumour side to see the cavity and the tumour left.
    r.click("region.00.ghost");
    r.wait(1.0);
}

/// Session 2, the paper's Figure 7: two small spheres around the two tumours
/// (strategy 1) versus one large sphere around both (strategy 2), switched on the panel.
pub fn figure7(r: &mut Robot) {
    let [(a, ra), (b, rb)] = tumours();
    r.wait(0.5);
    r.click("strategy.new");
    place_sphere(r, a, ra + 8.0);
    r.click("partition");
    place_sphere(r, b, rb + 8.0);
    r.click("partition");
    r.settle();
    r.click("region.10.hide");
    r.click("region.01.hide");
    r.click("strategy.new");
    let mid = [0, 1, 2].map(|k| (a[k] + b[k]) * 0.5);
    let half = crate::geom::norm(crate::geom::sub(a, b)) * 0.5;
    place_sphere(r, mid, half + ra + 5.0);
    r.click("partition");
    r.settle();
    r.click("region.xx1.hide");
    r.wait(0.5);
    r.click("strategy.0");
    r.wait(0.8);
    r.click("strategy.1");
    r.wait(0.8);
}

/// Session 3, panel-heavy: visibility toggles, ghosting, undo / redo, and a job
/// started while another runs.
pub fn panel_heavy(r: &mut Robot) {
    let (t1, _) = tumours()[0];
    r.wait(0.3);
    r.click("tool.plane");
    r.click("partition");
    // Straight on, without waiting: a sphere job queued behind the plane's.
    r.click_fast("tool.sphere", 0.15);
    r.click_fast("partition", 0.15);
    r.settle();
    r.click("region.00.ghost");
    r.click("region.01.hide");
    r.click("region.00.show");
    r.click("undo");
    r.click("undo");
    r.click("redo");
    r.click("tool.ellipsoid");
    let c = organ_centre(r);
    r.drag(c, t1);
    r.click("discard");
    r.click("undo");
    r.click("partition");
    // Undo the ellipsoid's operation while its job may still run, then redo it.
    r.click_fast("undo", 0.15);
    r.click_fast("redo", 0.15);
    r.settle();
    // Move the last operation's tool a little and partition again.
    r.click("edit_last");
    r.drag(t1, [t1[0] + 6.0, t1[1], t1[2] - 4.0]);
    r.click("partition");
    r.settle();
    r.click("region.011.ghost");
    r.click("region.000.hide");
    r.wait(1.0);
}

/// The placed grid.
fn pending_grid(r: &Robot) -> crate::partition::tool::GridTool {
    match r.client.plan().pending.as_ref() {
        Some(crate::partition::tool::Tool::Grid(g)) => g.clone(),
        other => panic!("expected a placed grid, found {other:?}"),
    }
}

/// Drags the placed grid's control point `k` by `dx` along x.
fn bend(r: &mut Robot, k: usize, dx: f64) {
    let at = pending_grid(r).points[k];
    r.drag(at, [at[0] + dx, at[1], at[2]]);
}

/// Session 4, the paper's Figures 5 and 6: a grid from the palette moved next to
/// the big tumour, bent around it with control-point drags (the falloff stepped
/// with the secondary button) until the tumour lies wholly on its inside, then
/// Partition and hide the inside.
pub fn grid_bend(r: &mut Robot) {
    let (t1, rad1) = tumours()[0];
    r.wait(0.5);
    r.click("tool.grid");
    // The flat grid (normal +x) through the pen's tip at the panel, moved whole
    // (grabbed at its centre, the middle of a cell, away from its control points)
    // to just left of the big tumour: the tumour is on its outside.
    let c = pending_grid(r).center;
    let plane_x = t1[0] - rad1 - GRID_GAP_MM;
    r.drag(c, [plane_x, c[1], c[2]]);
    // Falloff 4 cells: the point facing the tumour pulled over most of it...
    r.secondary_click();
    let g = pending_grid(r);
    let k = g.nearest_point([plane_x, t1[1], t1[2]]).0;
    bend(r, k, rad1 + GRID_GAP_MM);
    // ... then 8 cells: the whole sheet around it pulled past its far side.
    r.secondary_click();
    bend(r, k, rad1 + 2.0 * GRID_GAP_MM);
    // Falloff 1 cell (one step round): a last pull on the held point's four
    // neighbours, rounding the bump's tip.
    r.secondary_click();
    r.secondary_click();
    for m in [k - 1, k + 1, k - g.n, k + g.n] {
        bend(r, m, GRID_GAP_MM);
    }
    r.click("partition");
    r.settle();
    r.click("region.1.hide");
    r.wait(1.0);
}

/// The gap between the big tumour and the grid before and after bending (mm).
const GRID_GAP_MM: f64 = 8.0;

/// The shipped sessions.
pub const SESSIONS: [(&str, &str, Script); 4] = [
    (
        "figure1.poses",
        "Figure 1 workflow: plane cut to expose the tumour, hide one side, sphere around the tumour, partition, volumes",
        figure1,
    ),
    (
        "figure7.poses",
        "Figure 7 strategies: two small spheres (strategy 1) versus one large sphere (strategy 2), switched on the panel",
        figure7,
    ),
    (
        "panel.poses",
        "Panel-heavy: visibility toggles, ghosting, undo/redo, edit the last operation, a job started while another runs",
        panel_heavy,
    ),
    (
        "grid.poses",
        "Figures 5 and 6: a grid from the palette placed by the big tumour, bent around it with control-point drags (falloff stepped with the secondary button), partition, hide the inside",
        grid_bend,
    ),
];

/// The mesh the shipped sessions are made for.
pub const SESSION_MESH: &str = "phantom:50000";
