//! Pen and panel: poses and pose files, tool placement with the pen, the pen's ray on
//! the panel, and (with the `ui` feature) the panel's egui contents.
//!
//! The per-frame logic is [`Interaction::update_inner`]: it takes only plain values (the
//! frame's input, the tool being placed, and the [`Surroundings`]: where the panel is,
//! the organ's drawn surface and box) and returns what happened (panel pointer events,
//! the moved tool), so tests drive it without a window or GPU.
//!
//! Who gets the pen: a tool under the tip wins a press; the panel gets the pen only
//! through its front face and only when neither the organ's opaque surface nor the tool
//! lies between the tip and the point it reaches; near the face the tip's own position
//! decides ([`PanelGeometry::reach`]).
#![forbid(unsafe_code)]

pub mod command;
#[cfg(feature = "ui")]
pub mod compare;
pub mod desktop;
#[cfg(feature = "ui")]
pub mod panel;
pub mod pose;
pub mod pose_file;
pub mod tools;

use glam::{DVec3, Vec3};

pub use pose::{Button, ButtonEdge, Buttons, InputFrame, Pose, PoseSource, WorldFromMesh};
pub use tools::{Grab, Palette, PointDrag, SizeBounds, ToolKind};

use crate::geom::Aabb;
use crate::partition::tool::Tool;

/// Size of the panel's face (width, height) in metres.
pub const PANEL_FACE_M: [f32; 2] = [0.25, 0.18];
/// Distance of the face in front of the panel's origin (+Z), metres.
pub const PANEL_FACE_Z_M: f32 = 0.0075;
/// The pen's ray reaches the panel up to this distance, metres.
pub const RAY_REACH_M: f32 = 1.5;
/// A tip this far behind the face (pressed into the panel) still counts as on it.
pub const TIP_SLACK_M: f32 = 0.01;
/// A tip at most this far in front of the face (metres) points with its own position:
/// its foot on the face is the pointer, whatever the pen's direction, so a ray that
/// grazes the panel cannot click far from the tip.
pub const NEAR_PANEL_M: f32 = 0.03;
/// Near the face, a pen pointing away from it by more than 30° does not point at it
/// (the largest component of its direction along the face's normal, +Z).
const NEAR_AWAY_Z: f32 = 0.5;

/// Where the panel is and how big its image is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanelGeometry {
    /// `world_from_panel`.
    pub world_from_panel: Pose,
    /// The panel image in pixels.
    pub pixels: (u32, u32),
}

/// Where the pen reaches the panel's face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanelReach {
    /// Image pixel (origin top-left).
    pub pixel: (f32, f32),
    /// The point on the face, world space.
    pub at: Vec3,
    /// The tip's height over the face, metres (negative: pressed into it).
    pub height: f32,
}

impl PanelReach {
    /// The part of the way from the tip to the face that something can block, as a
    /// fraction from the tip: all but the last [`NEAR_PANEL_M`] in front of the face,
    /// where the tip is on the panel (so nothing counts there; 0 when the tip is that
    /// near).
    pub fn open_fraction(&self) -> f32 {
        if self.height > NEAR_PANEL_M {
            (self.height - NEAR_PANEL_M) / self.height
        } else {
            0.0
        }
    }
}

impl PanelGeometry {
    /// Where the pen reaches the panel's front face, or `None`. Only the front can be
    /// reached: the tip must not be behind the face (more than [`TIP_SLACK_M`]). Within
    /// [`NEAR_PANEL_M`] of the face the tip's foot on the face decides; farther away the
    /// ray (tip along −Z of the pen) must enter the face from the front within
    /// [`RAY_REACH_M`].
    pub fn reach(&self, world_from_pen: &Pose) -> Option<PanelReach> {
        let panel_from_world = self.world_from_panel.inverse();
        let o = panel_from_world.transform_point(world_from_pen.position);
        let d = panel_from_world.transform_vector(world_from_pen.transform_vector(-Vec3::Z));
        let height = o.z - PANEL_FACE_Z_M;
        if !(-TIP_SLACK_M..).contains(&height) {
            return None;
        }
        let p = if height <= NEAR_PANEL_M {
            if d.z > NEAR_AWAY_Z {
                return None;
            }
            Vec3::new(o.x, o.y, PANEL_FACE_Z_M)
        } else {
            if d.z >= -1e-6 {
                return None;
            }
            let t = -height / d.z;
            if t > RAY_REACH_M {
                return None;
            }
            o + d * t
        };
        let (w, h) = (PANEL_FACE_M[0], PANEL_FACE_M[1]);
        if !(p.x.abs() <= w * 0.5 && p.y.abs() <= h * 0.5) {
            return None;
        }
        Some(PanelReach {
            pixel: (
                (p.x / w + 0.5) * self.pixels.0 as f32,
                (0.5 - p.y / h) * self.pixels.1 as f32,
            ),
            at: self.world_from_panel.transform_point(p),
            height,
        })
    }

    /// The image pixel the pen reaches ([`PanelGeometry::reach`]).
    pub fn hit(&self, world_from_pen: &Pose) -> Option<(f32, f32)> {
        self.reach(world_from_pen).map(|r| r.pixel)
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

/// The organ's surface as drawn, which the pen's ray cannot pass: triangles in mesh
/// units with a region id each; only regions drawn opaque stop the ray (ghosted ones
/// are seen through, hidden ones are not in the surface).
#[derive(Clone, Copy, Debug)]
pub struct OrganSurface<'a> {
    /// Vertex positions, mesh units.
    pub positions: &'a [[f32; 3]],
    /// Three vertex indices per triangle.
    pub indices: &'a [u32],
    /// Region id per triangle.
    pub tri_region: &'a [u32],
    /// Whether region id `i` is drawn opaque (ids past the end are not).
    pub opaque: &'a [bool],
}

impl OrganSurface<'_> {
    /// The smallest `t ≥ 0` at which `origin + t · dir` meets an opaque triangle.
    pub fn first_hit(&self, origin: DVec3, dir: DVec3) -> Option<f64> {
        let corner = |i: u32| self.positions[i as usize].map(f64::from);
        let triangles = self
            .indices
            .chunks_exact(3)
            .zip(self.tri_region)
            .filter(|&(_, &r)| self.opaque.get(r as usize).copied().unwrap_or(false))
            .map(|(t, _)| [corner(t[0]), corner(t[1]), corner(t[2])]);
        crate::geom::ray::first_hit(origin.to_array(), dir.to_array(), triangles)
    }
}

/// What the pen acts on besides the tool being placed, as plain values.
#[derive(Clone, Copy)]
pub struct Surroundings<'a> {
    /// Where the panel is, if tracked.
    pub panel: Option<&'a PanelGeometry>,
    /// Maps a world point into mesh units.
    pub mesh_from_world: &'a dyn Fn(Vec3) -> Vec3,
    /// The organ's drawn surface, if any (it hides the panel behind it).
    pub organ: Option<OrganSurface<'a>>,
    /// The organ's bounding box, mesh units: tool sizes are bounded relative to it
    /// ([`SizeBounds::for_organ`]) and a plane's sheet is as wide as its diagonal.
    pub organ_box: Aabb,
}

impl Surroundings<'_> {
    /// Whether the segment `a → b` (mesh units) meets the organ's opaque surface or
    /// the tool being placed before reaching `b`.
    pub fn blocked(&self, a: DVec3, b: DVec3, tool: Option<&Tool>) -> bool {
        let by_organ = self
            .organ
            .as_ref()
            .and_then(|o| o.first_hit(a, b - a))
            .is_some_and(|t| t < 1.0);
        by_organ || tool.is_some_and(|t| tools::segment_meets(t, a, b, &self.organ_box))
    }

    /// The bounds on tool sizes.
    pub fn size_bounds(&self) -> SizeBounds {
        SizeBounds::for_organ(self.organ_box.diagonal())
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
#[derive(Clone, Debug)]
pub struct Interaction {
    /// A tool moved (or scaled) whole.
    grab: Option<Grab>,
    /// A grid's control point dragged.
    point: Option<PointDrag>,
    /// The grid drag's falloff: an index into [`tools::FALLOFF_CELLS`].
    falloff: usize,
    /// The tip went down on the panel and is not up yet.
    panel_pressed: bool,
    /// Last pointer position on the panel.
    pointer: Option<(f32, f32)>,
    secondary: bool,
}

impl Default for Interaction {
    fn default() -> Self {
        Interaction {
            grab: None,
            point: None,
            falloff: tools::DEFAULT_FALLOFF,
            panel_pressed: false,
            pointer: None,
            secondary: false,
        }
    }
}

impl Interaction {
    /// Whether a tool (or a grid's control point) is being dragged.
    pub fn grabbing(&self) -> bool {
        self.grab.is_some() || self.point.is_some()
    }

    /// The grid's control point being dragged, if any.
    pub fn dragged_point(&self) -> Option<usize> {
        self.point.as_ref().map(|d| d.k)
    }

    /// The falloff radius of a grid drag, in grid cells (the secondary button
    /// steps through [`tools::FALLOFF_CELLS`] while a grid is placed).
    pub fn falloff_cells(&self) -> f64 {
        tools::FALLOFF_CELLS[self.falloff]
    }

    /// Ends a drag without a release (a command came first); the tool stays where it
    /// was last moved. True when a drag was open.
    pub fn cancel_grab(&mut self) -> bool {
        let rigid = self.grab.take().is_some();
        self.point.take().is_some() || rigid
    }

    /// The tool for the pen now at `pen` (mesh space) while a drag is open.
    fn follow(&self, pen: (DVec3, glam::DQuat)) -> Option<Tool> {
        match (&self.grab, &self.point) {
            (_, Some(d)) => Some(d.follow(pen.0, self.falloff_cells())),
            (Some(g), None) => Some(g.follow(pen)),
            (None, None) => None,
        }
    }

    /// A tip press with the pen at `m` (mesh space) on `tool`: a grid's control
    /// point within reach is dragged; otherwise a hovered tool is grabbed whole (a
    /// grid never in scale mode: its secondary button sets the falloff). True when
    /// something was grabbed.
    fn press_on_tool(&mut self, tool: &Tool, m: (DVec3, glam::DQuat), bounds: SizeBounds) -> bool {
        if let Some(g) = tools::as_grid(tool) {
            if let Some(k) = tools::grabbed_point(g, m.0) {
                self.point = Some(PointDrag {
                    start: g.clone(),
                    k,
                    tip_at_grab: m.0,
                });
                return true;
            }
        }
        if !tools::hovers(tool, m.0.to_array()) {
            return false;
        }
        let scale_mode = self.secondary && tools::as_grid(tool).is_none();
        self.grab = Some(Grab::new(tool, m, scale_mode, bounds));
        true
    }

    /// Where the pen points on the panel, if the panel gets the pen: not while a tool
    /// is dragged, not when the tip is on the tool (the tool wins), and only when
    /// nothing (organ, tool) lies between the tip and the point it reaches, short of
    /// the last [`NEAR_PANEL_M`] in front of the face (see [`PanelReach::open_fraction`]:
    /// a tip that near touches the panel).
    fn panel_pointer(
        &self,
        world: &Surroundings<'_>,
        pen: Option<&Pose>,
        tool: Option<&Tool>,
    ) -> Option<(f32, f32)> {
        let (pen, panel) = (pen?, world.panel?);
        if self.grabbing() {
            return None;
        }
        let tip = tools::pen_in_mesh(pen, world.mesh_from_world).0;
        if tool.is_some_and(|t| tools::hovers(t, tip.to_array())) {
            return None;
        }
        let reach = panel.reach(pen)?;
        let open = reach.open_fraction();
        if open <= 0.0 {
            return Some(reach.pixel);
        }
        let to = pen.position + (reach.at - pen.position) * open;
        let to = (world.mesh_from_world)(to).as_dvec3();
        (!world.blocked(tip, to, tool)).then_some(reach.pixel)
    }

    /// One frame: button edges first (each at its own time and pen pose), then the
    /// pen's pose now. `pending` is the tool being placed.
    pub fn update_inner(
        &mut self,
        input: &InputFrame,
        pending: Option<&Tool>,
        world: &Surroundings<'_>,
    ) -> Update {
        let mut out = Update::default();
        let mut tool = pending.cloned();
        let bounds = world.size_bounds();
        let in_mesh = |pen: &Pose| tools::pen_in_mesh(pen, world.mesh_from_world);
        for e in &input.edges {
            let at = self.panel_pointer(world, e.pen.as_ref(), tool.as_ref());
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
                        out.grab_began = self.press_on_tool(t, in_mesh(pen), bounds);
                    }
                }
                (Button::Tip, false) => {
                    if self.panel_pressed {
                        let p = at.or(self.pointer).unwrap_or((-1.0, -1.0));
                        out.panel_events.push(PanelEvent::Release(p.0, p.1));
                        self.panel_pressed = false;
                    }
                    if self.grabbing() {
                        if let Some(pen) = &e.pen {
                            tool = self.follow(in_mesh(pen));
                        }
                        self.cancel_grab();
                        out.grab_ended = true;
                    }
                }
                (Button::Secondary, pressed)
                    if tool.as_ref().and_then(tools::as_grid).is_some() =>
                {
                    // A grid's secondary button steps the falloff (an open point
                    // drag follows the new radius from the next pose on).
                    self.secondary = pressed;
                    if pressed {
                        self.falloff = (self.falloff + 1) % tools::FALLOFF_CELLS.len();
                    }
                }
                (Button::Secondary, pressed) => {
                    self.secondary = pressed;
                    // Re-anchor so the mode switch does not make the tool jump.
                    if let (Some(g), Some(pen)) = (&self.grab, &e.pen) {
                        let m = in_mesh(pen);
                        let now = g.follow(m);
                        self.grab = Some(Grab::new(&now, m, pressed, bounds));
                        tool = Some(now);
                    }
                }
            }
        }
        if let Some(pen) = &input.pen {
            tool = self.follow(in_mesh(pen)).or(tool);
        }
        let at = self.panel_pointer(world, input.pen.as_ref(), tool.as_ref());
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
        // A held tool counts as hovered; not testing it keeps a dragged surface's
        // cutting hierarchy (a new one every frame) off the frame thread.
        if let (Some(t), Some(pen)) = (&tool, &input.pen) {
            out.hovered = self.grabbing() || tools::hovers(t, in_mesh(pen).0.to_array());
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

    /// A 200 mm organ box around the origin, no organ surface, mesh = world units.
    fn world(panel: Option<&PanelGeometry>) -> Surroundings<'_> {
        Surroundings {
            panel,
            mesh_from_world: &identity,
            organ: None,
            organ_box: Aabb {
                min: [-100.0; 3],
                max: [100.0; 3],
            },
        }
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
        let u = i.update_inner(&input, None, &world(Some(&g)));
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
        let u = i.update_inner(&f0, Some(&sphere), &world(None));
        assert!(u.grab_began && i.grabbing());
        let f1 = InputFrame {
            pen: Some(at(7.0)),
            ..InputFrame::default()
        };
        let moved = i
            .update_inner(&f1, Some(&sphere), &world(None))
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
        let u = i.update_inner(&f2, Some(&moved), &world(None));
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
        assert!(!i.update_inner(&f3, Some(&moved), &world(None)).grab_began);
    }

    /// Panel-space position and rotation to a world pen pose.
    fn pen_in_panel(g: &PanelGeometry, local: Vec3, rotation: Quat) -> Pose {
        g.world_from_panel.mul(&Pose::new(local, rotation))
    }

    #[test]
    fn only_the_front_of_the_panel_can_be_reached() {
        let g = panel();
        let centre = Vec3::new(0.0, 0.0, PANEL_FACE_Z_M);
        // 5 cm behind, pointing at the back (the pen's −Z along the panel's +Z).
        let behind = pen_in_panel(
            &g,
            centre - Vec3::Z * 0.05,
            Quat::from_rotation_y(std::f32::consts::PI),
        );
        assert_eq!(g.reach(&behind), None);
        // 5 cm behind pointing the other way, through the panel towards its front.
        assert_eq!(
            g.reach(&pen_in_panel(&g, centre - Vec3::Z * 0.05, Quat::IDENTITY)),
            None
        );
        // Pressed a little into the face still counts.
        let pressed = pen_in_panel(&g, centre - Vec3::Z * 0.005, Quat::IDENTITY);
        let (x, y) = g.hit(&pressed).expect("pressed into the face");
        assert!((x - 250.0).abs() < 0.01 && (y - 180.0).abs() < 0.01);
    }

    #[test]
    fn near_the_face_the_tip_decides_not_a_grazing_ray() {
        let g = panel();
        let tip = g.pen_pointing_at(100.0, 50.0, 0.002).position;
        // Nearly parallel to the face: the ray would meet it about 10 cm away.
        let grazing = Pose::new(
            tip,
            g.world_from_panel.orientation * Quat::from_rotation_x(-1.55),
        );
        let (x, y) = g.hit(&grazing).expect("the tip is over the panel");
        assert!(
            (x - 100.0).abs() < 0.01 && (y - 50.0).abs() < 0.01,
            "{x} {y}"
        );
        // Pointing clearly away from the face near it: no pointer.
        let away = Pose::new(
            tip,
            g.world_from_panel.orientation * Quat::from_rotation_x(2.5),
        );
        assert_eq!(g.hit(&away), None);
        // Farther than NEAR_PANEL_M the ray decides.
        let far = g.pen_pointing_at(100.0, 50.0, 0.2);
        let tilted = Pose::new(far.position, far.orientation * Quat::from_rotation_y(0.2));
        let (x, _) = g.hit(&tilted).expect("the tilted ray still meets the face");
        assert!((x - 100.0).abs() > 50.0, "{x}");
    }

    fn press(pen: Pose) -> InputFrame {
        InputFrame {
            t: 1.0,
            pen: Some(pen),
            edges: vec![edge(0.9, Button::Tip, true, pen)],
            ..InputFrame::default()
        }
    }

    #[test]
    fn a_tool_under_the_tip_wins_the_press_over_the_panel() {
        let g = panel();
        // Mesh millimetres, so that the hover distance means 6 mm.
        let mm = |v: Vec3| v * 1000.0;
        let w = Surroundings {
            mesh_from_world: &mm,
            ..world(Some(&g))
        };
        let pen = g.pen_pointing_at(250.0, 180.0, 0.3);
        let sphere_at = |c: Vec3| Tool::Sphere {
            center: mm(c).as_dvec3().to_array(),
            radius: 20.0,
        };
        let mut i = Interaction::default();
        let u = i.update_inner(&press(pen), Some(&sphere_at(pen.position)), &w);
        assert!(u.grab_began && u.hovered, "{u:?}");
        assert!(u.panel_events.is_empty(), "{:?}", u.panel_events);
        // The same press with the sphere between the tip and the panel (not under the
        // tip) reaches neither.
        let between = pen.position + g.world_from_panel.transform_vector(-Vec3::Z) * 0.15;
        let mut i = Interaction::default();
        let u = i.update_inner(&press(pen), Some(&sphere_at(between)), &w);
        assert!(!u.grab_began && u.panel_events.is_empty(), "{u:?}");
        // Off the ray, the panel gets the press.
        let aside = between + g.world_from_panel.transform_vector(Vec3::X) * 0.05;
        let mut i = Interaction::default();
        let u = i.update_inner(&press(pen), Some(&sphere_at(aside)), &w);
        let centre_pressed = |e: &PanelEvent| matches!(*e, PanelEvent::Press(x, y) if (x - 250.0).abs() < 0.01 && (y - 180.0).abs() < 0.01);
        assert!(u.panel_events.iter().any(centre_pressed), "{u:?}");
    }

    #[test]
    fn an_opaque_organ_between_tip_and_panel_hides_the_panel() {
        let g = panel();
        let pen = g.pen_pointing_at(250.0, 180.0, 0.3);
        // A large triangle across the ray, 10 cm in front of the panel.
        let c = g.world_from_panel.transform_point(Vec3::new(0.0, 0.0, 0.1));
        let (u, v) = (
            g.world_from_panel.transform_vector(Vec3::X),
            g.world_from_panel.transform_vector(Vec3::Y),
        );
        let positions = [c - u - v, c + u * 2.0 - v, c - u + v * 2.0].map(|p| p.to_array());
        let mut presses = Vec::new();
        for opaque in [true, false] {
            let flags = [opaque];
            let organ = OrganSurface {
                positions: &positions,
                indices: &[0, 1, 2],
                tri_region: &[0],
                opaque: &flags,
            };
            let w = Surroundings {
                organ: Some(organ),
                ..world(Some(&g))
            };
            let u = Interaction::default().update_inner(&press(pen), None, &w);
            presses.push(
                u.panel_events
                    .iter()
                    .any(|e| matches!(e, PanelEvent::Press(..))),
            );
        }
        // Opaque: hidden; ghosted: seen (and clicked) through.
        assert_eq!(presses, [false, true]);
        // A tip nearer the face than NEAR_PANEL_M touches the panel: the same triangle
        // 1 cm in front of the face, the tip 2 cm in front of it, pointing through it.
        let shift = g
            .world_from_panel
            .transform_point(Vec3::new(0.0, 0.0, PANEL_FACE_Z_M + 0.01))
            - c;
        let moved = positions.map(|p| (Vec3::from(p) + shift).to_array());
        let organ = OrganSurface {
            positions: &moved,
            indices: &[0, 1, 2],
            tri_region: &[0],
            opaque: &[true],
        };
        let w = Surroundings {
            organ: Some(organ),
            ..world(Some(&g))
        };
        let touching = g.pen_pointing_at(250.0, 180.0, 0.02);
        let u = Interaction::default().update_inner(&press(touching), None, &w);
        assert!(
            u.panel_events
                .iter()
                .any(|e| matches!(e, PanelEvent::Press(..))),
            "{u:?}"
        );
    }
    // --- the grid bent with the pen ---

    use crate::partition::tool::GridTool;

    /// A flat 5×5 grid in the z = 0 plane, 40 mm wide: cells of 10 mm, control
    /// points at multiples of 10 from −20 to 20, a point's reach 3 mm.
    fn grid() -> GridTool {
        GridTool::flat([0.0; 3], [0.0, 0.0, 1.0], 40.0, 40.0, 5)
    }

    fn pen_at(p: [f64; 3]) -> Pose {
        Pose::new(
            Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32),
            Quat::IDENTITY,
        )
    }

    fn frame(pen: [f64; 3], edges: Vec<ButtonEdge>) -> InputFrame {
        InputFrame {
            pen: Some(pen_at(pen)),
            edges,
            ..InputFrame::default()
        }
    }

    fn grid_of(t: Option<Tool>) -> GridTool {
        match t {
            Some(Tool::Grid(g)) => g,
            other => panic!("expected a grid, found {other:?}"),
        }
    }

    /// Presses the tip at `from`, moves to `to`, releases there: the tool after.
    fn drag(i: &mut Interaction, t: &Tool, from: [f64; 3], to: [f64; 3]) -> GridTool {
        let w = world(None);
        let down = frame(from, vec![edge(0.0, Button::Tip, true, pen_at(from))]);
        let u = i.update_inner(&down, Some(t), &w);
        assert!(u.grab_began, "nothing grabbed at {from:?}");
        let up = frame(to, vec![edge(0.1, Button::Tip, false, pen_at(to))]);
        let u = i.update_inner(&up, Some(t), &w);
        assert!(u.grab_ended && !i.grabbing());
        grid_of(u.tool)
    }

    fn index(g: &GridTool, x: f64, y: f64) -> usize {
        g.points
            .iter()
            .position(|p| p[0] == x && p[1] == y)
            .expect("a control point there")
    }

    #[test]
    fn the_tip_near_a_control_point_drags_that_point_with_the_falloff() {
        let g = grid();
        let t = Tool::Grid(g.clone());
        let mut i = Interaction::default();
        assert_eq!(i.falloff_cells(), 2.0);
        // 1.5 mm from the point (10, 0): that point, not (0, 0) or (10, 10).
        let w = world(None);
        let down = frame(
            [11.0, 0.5, 1.0],
            vec![edge(0.0, Button::Tip, true, pen_at([11.0, 0.5, 1.0]))],
        );
        i.update_inner(&down, Some(&t), &w);
        assert_eq!(i.dragged_point(), Some(index(&g, 10.0, 0.0)));
        let up = frame(
            [11.0, 0.5, 9.0],
            vec![edge(0.1, Button::Tip, false, pen_at([11.0, 0.5, 9.0]))],
        );
        let bent = grid_of(i.update_inner(&up, Some(&t), &w).tool);
        let z = |x, y| bent.points[index(&g, x, y)][2];
        // The held point follows the tip (8 mm up); within 2 cells the weight is
        // (1 − (d / 20)²)²: 0.5625 at one cell, 0.25 at √2 cells; none at 2 cells.
        assert_eq!(z(10.0, 0.0), 8.0);
        assert_eq!(z(0.0, 0.0), 8.0 * 0.5625);
        assert_eq!(z(20.0, 0.0), 8.0 * 0.5625);
        assert!((z(0.0, 10.0) - 8.0 * 0.25).abs() < 1e-12);
        assert_eq!(z(-10.0, 0.0), 0.0);
        assert_eq!(z(10.0, 20.0), 0.0);
        // Only z changed.
        for (p, q) in g.points.iter().zip(bent.points.iter()) {
            assert_eq!((p[0], p[1]), (q[0], q[1]));
        }
    }

    #[test]
    fn away_from_the_control_points_the_grid_moves_whole() {
        let g = grid();
        let t = Tool::Grid(g.clone());
        let mut i = Interaction::default();
        // The middle of a cell: 7 mm from its corners, on the sheet (hovered).
        let moved = drag(&mut i, &t, [5.0, 5.0, 0.0], [5.0, 5.0, 4.0]);
        assert_eq!(i.dragged_point(), None);
        for (p, q) in g.points.iter().zip(moved.points.iter()) {
            assert!((q[2] - p[2] - 4.0).abs() < 1e-9 && (q[0] - p[0]).abs() < 1e-9);
        }
        // Far from the sheet nothing is grabbed.
        let w = world(None);
        let far = frame(
            [5.0, 5.0, 30.0],
            vec![edge(0.0, Button::Tip, true, pen_at([5.0, 5.0, 30.0]))],
        );
        assert!(!i.update_inner(&far, Some(&t), &w).grab_began);
    }

    #[test]
    fn the_secondary_button_steps_the_falloff_while_a_grid_is_placed() {
        let t = Tool::Grid(grid());
        let w = world(None);
        let mut i = Interaction::default();
        let mut seen = vec![i.falloff_cells()];
        for k in 0..4 {
            let t0 = k as f64;
            let click = frame(
                [60.0, 0.0, 0.0],
                vec![
                    edge(t0, Button::Secondary, true, pen_at([60.0, 0.0, 0.0])),
                    edge(
                        t0 + 0.05,
                        Button::Secondary,
                        false,
                        pen_at([60.0, 0.0, 0.0]),
                    ),
                ],
            );
            assert_eq!(i.update_inner(&click, Some(&t), &w).tool, None);
            seen.push(i.falloff_cells());
        }
        assert_eq!(seen, [2.0, 4.0, 8.0, 1.0, 2.0]);
        // With another tool placed it is scale mode as before: the falloff stays.
        let sphere = Tool::Sphere {
            center: [0.0; 3],
            radius: 10.0,
        };
        let press = frame(
            [60.0, 0.0, 0.0],
            vec![edge(9.0, Button::Secondary, true, pen_at([60.0, 0.0, 0.0]))],
        );
        i.update_inner(&press, Some(&sphere), &w);
        assert_eq!(i.falloff_cells(), 2.0);
    }

    #[test]
    fn a_falloff_step_during_a_drag_reshapes_the_bend() {
        let g = grid();
        let t = Tool::Grid(g.clone());
        let w = world(None);
        let mut i = Interaction::default();
        let at = [0.0, 0.0, 0.0];
        i.update_inner(
            &frame(at, vec![edge(0.0, Button::Tip, true, pen_at(at))]),
            Some(&t),
            &w,
        );
        let up = [0.0, 0.0, 10.0];
        let two = grid_of(i.update_inner(&frame(up, vec![]), Some(&t), &w).tool);
        let step = frame(up, vec![edge(0.1, Button::Secondary, true, pen_at(up))]);
        let four = grid_of(i.update_inner(&step, Some(&t), &w).tool);
        let z = |g: &GridTool, x, y| g.points[index(&grid(), x, y)][2];
        // Two cells: the point two cells away stays; four cells: it rises by
        // (1 − (20 / 40)²)² = 0.5625 of the drag.
        assert_eq!(z(&two, 20.0, 0.0), 0.0);
        assert_eq!(z(&four, 20.0, 0.0), 10.0 * 0.5625);
        assert_eq!(z(&four, 0.0, 0.0), 10.0);
        assert!(i.grabbing(), "the step does not end the drag");
    }

    #[test]
    fn edit_last_gives_the_bent_grid_back_to_the_pen() {
        let mut i = Interaction::default();
        let bent = drag(
            &mut i,
            &Tool::Grid(grid()),
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 6.0],
        );
        let mut plan = crate::plan::Plan {
            pending: Some(Tool::Grid(bent.clone())),
            ..crate::plan::Plan::default()
        };
        plan.commit_pending().unwrap();
        assert!(plan.pending.is_none());
        assert!(plan.edit_last());
        let back = grid_of(plan.pending.clone());
        assert_eq!(back, bent);
        assert!(!back.is_flat());
        // And it bends on from there: the held point is now at z = 6.
        let t = plan.pending.clone().unwrap();
        let again = drag(&mut i, &t, [0.0, 0.0, 6.0], [0.0, 0.0, 9.0]);
        assert_eq!(again.points[index(&grid(), 0.0, 0.0)][2], 9.0);
        assert_eq!(again.points[index(&grid(), 10.0, 0.0)][2], 9.0 * 0.5625);
    }
}
