//! Pen and panel: poses and pose files, tool placement with the pen, the pen's ray on
//! the panel, and (with the `ui` feature) the panel's egui contents.
//!
//! The per-frame logic is [`Interaction::update_inner`]: it takes only plain values (the
//! frame's input, the tool being placed, where the panel is) and returns what happened
//! (panel pointer events, the moved tool), so tests drive it without a window or GPU.
#![forbid(unsafe_code)]

pub mod command;
pub mod desktop;
#[cfg(feature = "ui")]
pub mod panel;
pub mod pose;
pub mod pose_file;
pub mod tools;

use glam::Vec3;

pub use pose::{Button, ButtonEdge, Buttons, InputFrame, Pose, PoseSource, WorldFromMesh};
pub use tools::{Grab, ToolKind};

use crate::partition::tool::Tool;

/// Size of the panel's face (width, height) in metres.
pub const PANEL_FACE_M: [f32; 2] = [0.25, 0.18];
/// Distance of the face in front of the panel's origin (+Z), metres.
pub const PANEL_FACE_Z_M: f32 = 0.0075;
/// The pen's ray reaches the panel up to this distance, metres.
pub const RAY_REACH_M: f32 = 1.5;
/// A tip this far behind the face (pressed into the panel) still counts as on it.
pub const TIP_SLACK_M: f32 = 0.01;

/// Where the panel is and how big its image is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanelGeometry {
    /// `world_from_panel`.
    pub world_from_panel: Pose,
    /// The panel image in pixels.
    pub pixels: (u32, u32),
}

impl PanelGeometry {
    /// Where the pen's ray (tip along −Z of the pen) meets the panel's face, in image
    /// pixels (origin top-left), or `None` when it misses or points away.
    pub fn hit(&self, world_from_pen: &Pose) -> Option<(f32, f32)> {
        let panel_from_world = self.world_from_panel.inverse();
        let o = panel_from_world.transform_point(world_from_pen.position);
        let d = panel_from_world.transform_vector(world_from_pen.transform_vector(-Vec3::Z));
        if d.z.abs() < 1e-6 {
            return None;
        }
        let t = (PANEL_FACE_Z_M - o.z) / d.z;
        if !(-TIP_SLACK_M..=RAY_REACH_M).contains(&t) {
            return None;
        }
        let p = o + d * t;
        let (w, h) = (PANEL_FACE_M[0], PANEL_FACE_M[1]);
        if p.x.abs() > w * 0.5 || p.y.abs() > h * 0.5 {
            return None;
        }
        Some((
            (p.x / w + 0.5) * self.pixels.0 as f32,
            (0.5 - p.y / h) * self.pixels.1 as f32,
        ))
    }

    /// The world pose of the pen whose tip is `distance` metres in front of image
    /// pixel `(x, y)`, pointing at it (used to synthesise sessions and in tests).
    pub fn pen_pointing_at(&self, x: f32, y: f32, distance: f32) -> Pose {
        let (w, h) = (PANEL_FACE_M[0], PANEL_FACE_M[1]);
        let local = Vec3::new(
            (x / self.pixels.0 as f32 - 0.5) * w,
            (0.5 - y / self.pixels.1 as f32) * h,
            PANEL_FACE_Z_M + distance,
        );
        // The pen's −Z points into the panel (panel −Z): pen axes = panel axes.
        self.world_from_panel
            .mul(&Pose::new(local, glam::Quat::IDENTITY))
    }
}

/// A pointer event for the panel's UI, in image pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PanelEvent {
    /// The pointer is at (x, y).
    Move(f32, f32),
    /// The tip button went down at (x, y).
    Press(f32, f32),
    /// The tip button came up at (x, y).
    Release(f32, f32),
    /// The pointer left the panel.
    Leave,
}

/// What one frame of interaction did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Update {
    /// Events for the panel's UI, in order.
    pub panel_events: Vec<PanelEvent>,
    /// The tool being placed, moved (when it changed).
    pub tool: Option<Tool>,
    /// A grab began this frame (the caller records an undo step).
    pub grab_began: bool,
    /// A grab ended this frame.
    pub grab_ended: bool,
    /// The pen hovers the tool being placed.
    pub hovered: bool,
    /// The pen's ray is on the panel here (pixels).
    pub pointer: Option<(f32, f32)>,
}

/// Pen state carried between frames.
#[derive(Clone, Debug, Default)]
pub struct Interaction {
    grab: Option<Grab>,
    /// The tip went down on the panel and is not up yet.
    panel_pressed: bool,
    /// Last pointer position on the panel.
    pointer: Option<(f32, f32)>,
    secondary: bool,
}

impl Interaction {
    /// Whether a tool is being dragged.
    pub fn grabbing(&self) -> bool {
        self.grab.is_some()
    }

    /// Ends a drag without a release (a command came first); the tool stays where it
    /// was last moved. True when a drag was open.
    pub fn cancel_grab(&mut self) -> bool {
        self.grab.take().is_some()
    }

    /// One frame: button edges first (each at its own time and pen pose), then the
    /// pen's pose now. `pending` is the tool being placed; `mesh_from_world` maps a
    /// world point into mesh units.
    pub fn update_inner(
        &mut self,
        input: &InputFrame,
        pending: Option<&Tool>,
        panel: Option<&PanelGeometry>,
        mesh_from_world: &dyn Fn(Vec3) -> Vec3,
    ) -> Update {
        let mut out = Update::default();
        let mut tool = pending.cloned();
        let hit = |pen: &Option<Pose>| -> Option<(f32, f32)> {
            match (pen, panel) {
                (Some(p), Some(g)) => g.hit(p),
                _ => None,
            }
        };
        for e in &input.edges {
            let at = hit(&e.pen);
            if let Some(p) = at {
                out.panel_events.push(PanelEvent::Move(p.0, p.1));
                self.pointer = Some(p);
            }
            match (e.button, e.pressed) {
                (Button::Tip, true) => {
                    if let Some(p) = at {
                        out.panel_events.push(PanelEvent::Press(p.0, p.1));
                        self.panel_pressed = true;
                    } else if let (Some(t), Some(pen)) = (&tool, &e.pen) {
                        let m = tools::pen_in_mesh(pen, mesh_from_world);
                        if tools::hovers(t, m.0.to_array()) {
                            self.grab = Some(Grab::new(t, m, self.secondary));
                            out.grab_began = true;
                        }
                    }
                }
                (Button::Tip, false) => {
                    if self.panel_pressed {
                        let p = at.or(self.pointer).unwrap_or((-1.0, -1.0));
                        out.panel_events.push(PanelEvent::Release(p.0, p.1));
                        self.panel_pressed = false;
                    }
                    if let Some(g) = self.grab.take() {
                        if let Some(pen) = &e.pen {
                            tool = Some(g.follow(tools::pen_in_mesh(pen, mesh_from_world)));
                        }
                        out.grab_ended = true;
                    }
                }
                (Button::Secondary, pressed) => {
                    self.secondary = pressed;
                    // Re-anchor so the mode switch does not make the tool jump.
                    if let (Some(g), Some(pen)) = (&self.grab, &e.pen) {
                        let m = tools::pen_in_mesh(pen, mesh_from_world);
                        let now = g.follow(m);
                        self.grab = Some(Grab::new(&now, m, pressed));
                        tool = Some(now);
                    }
                }
            }
        }
        if let (Some(g), Some(pen)) = (&self.grab, &input.pen) {
            tool = Some(g.follow(tools::pen_in_mesh(pen, mesh_from_world)));
        }
        let at = hit(&input.pen);
        match at {
            Some(p) => out.panel_events.push(PanelEvent::Move(p.0, p.1)),
            None if self.pointer.is_some() && !self.panel_pressed => {
                out.panel_events.push(PanelEvent::Leave)
            }
            None => {}
        }
        if at.is_some() || !self.panel_pressed {
            self.pointer = at;
        }
        out.pointer = at;
        if let (Some(t), Some(pen)) = (&tool, &input.pen) {
            out.hovered = at.is_none()
                && tools::hovers(t, tools::pen_in_mesh(pen, mesh_from_world).0.to_array());
        }
        if tool.as_ref() != pending {
            out.tool = tool;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn panel() -> PanelGeometry {
        PanelGeometry {
            world_from_panel: Pose::new(Vec3::new(0.0, 1.0, 0.0), Quat::from_rotation_y(0.3)),
            pixels: (500, 360),
        }
    }

    fn identity(v: Vec3) -> Vec3 {
        v
    }

    fn edge(t: f64, button: Button, pressed: bool, pen: Pose) -> ButtonEdge {
        ButtonEdge {
            t,
            button,
            pressed,
            pen: Some(pen),
        }
    }

    #[test]
    fn the_ray_hits_the_panel_where_the_pen_points() {
        let g = panel();
        for (x, y) in [(250.0, 180.0), (10.0, 20.0), (490.0, 350.0)] {
            let pen = g.pen_pointing_at(x, y, 0.05);
            let (hx, hy) = g.hit(&pen).expect("hit");
            assert!((hx - x).abs() < 0.01 && (hy - y).abs() < 0.01, "{hx} {hy}");
        }
        // Off the edge, or pointing away, misses.
        assert!(g.hit(&g.pen_pointing_at(520.0, 100.0, 0.05)).is_none());
        let mut away = g.pen_pointing_at(100.0, 100.0, 0.05);
        away.orientation *= Quat::from_rotation_y(std::f32::consts::PI);
        assert!(g.hit(&away).is_none());
    }

    #[test]
    fn a_tip_click_on_the_panel_becomes_press_and_release() {
        let g = panel();
        let pen = g.pen_pointing_at(100.0, 50.0, 0.0);
        let input = InputFrame {
            t: 1.0,
            pen: Some(pen),
            edges: vec![
                edge(0.95, Button::Tip, true, pen),
                edge(0.98, Button::Tip, false, pen),
            ],
            ..InputFrame::default()
        };
        let mut i = Interaction::default();
        let u = i.update_inner(&input, None, Some(&g), &identity);
        let kinds: Vec<&str> = u
            .panel_events
            .iter()
            .map(|e| match e {
                PanelEvent::Move(..) => "move",
                PanelEvent::Press(..) => "press",
                PanelEvent::Release(..) => "release",
                PanelEvent::Leave => "leave",
            })
            .collect();
        assert_eq!(kinds, ["move", "press", "move", "release", "move"]);
        assert!(u.pointer.is_some() && !u.grab_began);
    }

    #[test]
    fn grab_move_release_moves_the_pending_tool() {
        let sphere = Tool::Sphere {
            center: [0.0, 0.0, 0.0],
            radius: 10.0,
        };
        let at = |x: f32| Pose::new(Vec3::new(x, 0.0, 0.0), Quat::IDENTITY);
        let mut i = Interaction::default();
        let f0 = InputFrame {
            pen: Some(at(2.0)),
            edges: vec![edge(0.0, Button::Tip, true, at(2.0))],
            ..InputFrame::default()
        };
        let u = i.update_inner(&f0, Some(&sphere), None, &identity);
        assert!(u.grab_began && i.grabbing());
        let f1 = InputFrame {
            pen: Some(at(7.0)),
            ..InputFrame::default()
        };
        let moved = i
            .update_inner(&f1, Some(&sphere), None, &identity)
            .tool
            .unwrap();
        assert_eq!(
            moved,
            Tool::Sphere {
                center: [5.0, 0.0, 0.0],
                radius: 10.0
            }
        );
        let f2 = InputFrame {
            pen: Some(at(9.0)),
            edges: vec![edge(0.2, Button::Tip, false, at(8.0))],
            ..InputFrame::default()
        };
        let u = i.update_inner(&f2, Some(&moved), None, &identity);
        assert!(u.grab_ended && !i.grabbing());
        // Released at x = 8: the later motion to 9 does not move it.
        assert_eq!(
            u.tool,
            Some(Tool::Sphere {
                center: [6.0, 0.0, 0.0],
                radius: 10.0
            })
        );
        // A press far from the tool grabs nothing.
        let f3 = InputFrame {
            pen: Some(at(40.0)),
            edges: vec![edge(0.3, Button::Tip, true, at(40.0))],
            ..InputFrame::default()
        };
        assert!(
            !i.update_inner(&f3, Some(&moved), None, &identity)
                .grab_began
        );
    }
}
