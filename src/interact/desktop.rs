//! Desktop emulation of the tracked devices: mouse and keys stand in for the pen and
//! the panel in the mirror window.
//!
//! - The head orbits the organ (middle drag, or Shift + left drag; Ctrl + wheel zooms).
//! - The pen's tip sits on the mouse ray at a depth (by default the depth of the tool
//!   being placed, so dragging moves it in the view plane; the wheel pushes it
//!   deeper or pulls it nearer) and points along the ray, so pointing at the panel is
//!   pointing with the mouse.
//! - Left button = the pen's tip button, right button = secondary (scale while
//!   dragging).
//! - The panel is docked in the lower left of the view (it follows the head); with
//!   [`DesktopEmulation::dock_panel`] it is drawn flat over the window instead
//!   ([`WindowPanel`]) and the mouse over it clicks its buttons directly.
//!
//! No window types here: the mirror forwards its events as plain values.

use glam::{Quat, Vec3};

use super::command::Command;
use super::pose::{Button, ButtonEdge, Buttons, InputFrame, Pose, WorldFromMesh};
use super::PanelEvent;

/// Vertical field of view of the head's camera (degrees), shared with the client's
/// camera so mouse rays match what is drawn.
pub const HEAD_FOV_Y_DEG: f32 = 60.0;

/// The panel docked in head space (metres, x right, y up, −z forward).
pub const PANEL_IN_HEAD: Vec3 = Vec3::new(-0.13, -0.12, -0.36);

/// The rotation whose −Z points along `forward`, +Y as close to `up` as possible.
pub fn look_rotation(forward: Vec3, up: Vec3) -> Quat {
    let f = forward.normalize();
    let r = f.cross(up).normalize();
    let u = r.cross(f);
    Quat::from_mat3(&glam::Mat3::from_cols(r, u, -f)).normalize()
}

/// The panel's pose for a head pose: docked at [`PANEL_IN_HEAD`], facing the head.
pub fn docked_panel(head: &Pose) -> Pose {
    let at = head.transform_point(PANEL_IN_HEAD);
    Pose::new(
        at,
        look_rotation(at - head.position, head.transform_vector(Vec3::Y)),
    )
}

/// Margin between the window's edges and a panel docked on it, pixels.
pub const WINDOW_PANEL_MARGIN: f32 = 12.0;

/// The panel drawn flat over the window: where its image lies, in window pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowPanel {
    /// Window pixel of the image's top-left corner.
    pub origin: (f32, f32),
    /// Window pixels per image pixel (1 unless the window is too small for the panel).
    pub scale: f32,
    /// The panel image's size in pixels.
    pub pixels: (u32, u32),
}

impl WindowPanel {
    /// The panel of `pixels` docked in the lower left of a window of `window` pixels,
    /// shrunk (never enlarged) to fit inside the margins.
    pub fn docked(window: (u32, u32), pixels: (u32, u32)) -> WindowPanel {
        let room = |w: u32| (w as f32 - 2.0 * WINDOW_PANEL_MARGIN).max(1.0);
        let (pw, ph) = (pixels.0.max(1) as f32, pixels.1.max(1) as f32);
        let scale = (room(window.0) / pw).min(room(window.1) / ph).min(1.0);
        WindowPanel {
            origin: (
                WINDOW_PANEL_MARGIN,
                (window.1 as f32 - WINDOW_PANEL_MARGIN - ph * scale).max(0.0),
            ),
            scale,
            pixels,
        }
    }

    /// `[min x, min y, max x, max y]` in window pixels.
    pub fn rect(&self) -> [f32; 4] {
        let (x, y) = self.origin;
        [
            x,
            y,
            x + self.pixels.0 as f32 * self.scale,
            y + self.pixels.1 as f32 * self.scale,
        ]
    }

    /// The window pixel of image pixel `p`.
    pub fn to_window(&self, p: (f32, f32)) -> (f32, f32) {
        (
            self.origin.0 + p.0 * self.scale,
            self.origin.1 + p.1 * self.scale,
        )
    }

    /// The image pixel under window pixel `w`, or `None` outside the panel.
    pub fn to_panel(&self, w: (f32, f32)) -> Option<(f32, f32)> {
        let [x0, y0, x1, y1] = self.rect();
        ((x0..x1).contains(&w.0) && (y0..y1).contains(&w.1))
            .then(|| ((w.0 - x0) / self.scale, (w.1 - y0) / self.scale))
    }
}

/// What the mouse buttons are used for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MouseButton {
    /// The pen's tip button (or orbit with Shift).
    Left,
    /// The pen's secondary button.
    Right,
    /// Orbit.
    Middle,
}

/// Mouse-and-keys state turned into device poses.
#[derive(Clone, Debug)]
pub struct DesktopEmulation {
    /// Orbit angles (radians) and distance (metres) of the head around the organ.
    pub yaw: f32,
    /// See `yaw`.
    pub pitch: f32,
    /// See `yaw`.
    pub distance: f32,
    /// Cursor in window pixels.
    pub cursor: (f32, f32),
    /// Window size in pixels.
    pub size: (u32, u32),
    /// Metres added to the pen's depth by the wheel.
    pub depth_offset: f32,
    /// Shift held.
    pub shift: bool,
    /// Ctrl held.
    pub ctrl: bool,
    buttons: Buttons,
    orbit_from: Option<(f32, f32)>,
    edges: Vec<(Button, bool)>,
    commands: Vec<Command>,
    focus: Option<Vec3>,
    /// The panel image's size when it is drawn over the window.
    window_panel: Option<(u32, u32)>,
    /// The mouse's events on the window panel since the last frame.
    panel_events: Vec<PanelEvent>,
    /// The cursor was over the window panel at the last move.
    over_panel: bool,
}

impl Default for DesktopEmulation {
    fn default() -> Self {
        DesktopEmulation {
            yaw: 0.0,
            // The head 0.22 m above and 0.3 m in front of the organ.
            pitch: 0.22f32.atan2(0.3),
            distance: 0.22f32.hypot(0.3),
            cursor: (0.0, 0.0),
            size: (1280, 800),
            depth_offset: 0.0,
            shift: false,
            ctrl: false,
            buttons: Buttons::default(),
            orbit_from: None,
            edges: Vec::new(),
            commands: Vec::new(),
            focus: None,
            window_panel: None,
            panel_events: Vec::new(),
            over_panel: false,
        }
    }
}

impl DesktopEmulation {
    /// The head: orbiting the organ's centre, looking at it.
    pub fn head(&self) -> Pose {
        let c = WorldFromMesh::ORGAN_CENTRE;
        let dir = Vec3::new(
            self.yaw.sin() * self.pitch.cos(),
            self.pitch.sin(),
            self.yaw.cos() * self.pitch.cos(),
        );
        let eye = c + dir * self.distance;
        Pose::new(eye, look_rotation(c - eye, Vec3::Y))
    }

    /// The world direction of the mouse ray through the cursor.
    pub fn ray(&self) -> Vec3 {
        let head = self.head();
        let (w, h) = (self.size.0.max(1) as f32, self.size.1.max(1) as f32);
        let tan = (HEAD_FOV_Y_DEG.to_radians() * 0.5).tan();
        let x = (2.0 * self.cursor.0 / w - 1.0) * tan * w / h;
        let y = (1.0 - 2.0 * self.cursor.1 / h) * tan;
        head.transform_vector(Vec3::new(x, y, -1.0).normalize())
    }

    /// The world point the pen's depth follows (the tool being placed); `None`: the
    /// organ's centre.
    pub fn set_focus(&mut self, focus: Option<Vec3>) {
        self.focus = focus;
    }

    /// The pen: tip on the mouse ray at the focus depth, pointing along the ray.
    pub fn pen(&self) -> Pose {
        let head = self.head();
        let d = self.ray();
        let focus = self.focus.unwrap_or(WorldFromMesh::ORGAN_CENTRE);
        let depth = ((focus - head.position).dot(d) + self.depth_offset).max(0.05);
        Pose::new(
            head.position + d * depth,
            look_rotation(d, head.transform_vector(Vec3::Y)),
        )
    }

    /// Draws the panel (an image of `pixels`) flat over the window from now on
    /// ([`WindowPanel::docked`]): the frames carry no tracked panel, and the left
    /// button over it clicks it ([`DesktopEmulation::take_panel_events`]).
    pub fn dock_panel(&mut self, pixels: (u32, u32)) {
        self.window_panel = Some(pixels);
    }

    /// Where the panel is drawn over the window, if it is.
    pub fn window_panel(&self) -> Option<WindowPanel> {
        self.window_panel.map(|p| WindowPanel::docked(self.size, p))
    }

    /// The image pixel of the window panel under the cursor.
    fn panel_pixel(&self) -> Option<(f32, f32)> {
        self.window_panel()?.to_panel(self.cursor)
    }

    /// The mouse's pointer events on the window panel since the last call.
    pub fn take_panel_events(&mut self) -> Vec<PanelEvent> {
        std::mem::take(&mut self.panel_events)
    }

    /// The cursor moved.
    pub fn mouse_moved(&mut self, x: f32, y: f32) {
        if let Some((x0, y0)) = self.orbit_from {
            self.yaw -= (x - x0) * 0.01;
            self.pitch = (self.pitch + (y - y0) * 0.01).clamp(-1.5, 1.5);
            self.orbit_from = Some((x, y));
        }
        self.cursor = (x, y);
        match self.panel_pixel() {
            Some((px, py)) => self.panel_events.push(PanelEvent::Move(px, py)),
            None if self.over_panel => self.panel_events.push(PanelEvent::Leave),
            None => {}
        }
        self.over_panel = self.panel_pixel().is_some();
    }

    /// A mouse button changed.
    pub fn mouse_button(&mut self, b: MouseButton, pressed: bool) {
        match b {
            MouseButton::Middle => self.orbit_from = pressed.then_some(self.cursor),
            MouseButton::Left if self.shift || (!pressed && self.orbit_from.is_some()) => {
                self.orbit_from = pressed.then_some(self.cursor)
            }
            MouseButton::Left if !self.buttons.tip && self.panel_pixel().is_some() => {
                let (x, y) = self.panel_pixel().expect("checked by the guard");
                self.panel_events.push(if pressed {
                    PanelEvent::Press(x, y)
                } else {
                    PanelEvent::Release(x, y)
                });
            }
            MouseButton::Left => {
                if self.buttons.tip != pressed {
                    self.buttons.tip = pressed;
                    self.edges.push((Button::Tip, pressed));
                }
            }
            MouseButton::Right => {
                if self.buttons.secondary != pressed {
                    self.buttons.secondary = pressed;
                    self.edges.push((Button::Secondary, pressed));
                }
            }
        }
    }

    /// The wheel turned by `lines` (positive: away from the user).
    pub fn wheel(&mut self, lines: f32) {
        if self.ctrl {
            self.distance = (self.distance * (1.0 - 0.1 * lines)).clamp(0.05, 3.0);
        } else {
            self.depth_offset += 0.01 * lines;
        }
    }

    /// Queues a command given by a key; it goes out with the next frame's input (so
    /// a recording carries it and the client applies it where the panel's go).
    pub fn command(&mut self, c: Command) {
        self.commands.push(c);
    }

    /// The input of a frame at time `t`: the button edges and commands since the last
    /// frame (at `t`, with the pen's pose now) and the poses.
    pub fn frame(&mut self, t: f64) -> InputFrame {
        let head = self.head();
        let pen = self.pen();
        let edges = self
            .edges
            .drain(..)
            .map(|(button, pressed)| ButtonEdge {
                t,
                button,
                pressed,
                pen: Some(pen),
            })
            .collect();
        InputFrame {
            t,
            head: Some(head),
            pen: Some(pen),
            panel: self.window_panel.is_none().then(|| docked_panel(&head)),
            buttons: self.buttons,
            edges,
            commands: std::mem::take(&mut self.commands),
        }
    }
}

/// The mouse and keys as the shared frame loop's pose source.
impl super::PoseSource for DesktopEmulation {
    fn frame(&mut self, t: f64) -> InputFrame {
        DesktopEmulation::frame(self, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interact::PanelGeometry;

    #[test]
    fn the_centre_pixel_points_at_the_organ() {
        let mut e = DesktopEmulation {
            size: (800, 600),
            ..Default::default()
        };
        e.mouse_moved(400.0, 300.0);
        let pen = e.pen();
        assert!((pen.position - WorldFromMesh::ORGAN_CENTRE).length() < 1e-4);
        // The pen points along the ray: its −Z is the ray direction.
        assert!((pen.transform_vector(-Vec3::Z) - e.ray()).length() < 1e-5);
    }

    #[test]
    fn clicking_where_the_panel_is_drawn_hits_the_panel() {
        let mut e = DesktopEmulation {
            size: (800, 600),
            ..Default::default()
        };
        let head = e.head();
        let g = PanelGeometry {
            world_from_panel: docked_panel(&head),
            pixels: (500, 360),
        };
        // Project the panel's centre into the window and put the cursor there.
        let centre = g
            .world_from_panel
            .transform_point(Vec3::new(0.0, 0.0, 0.0075));
        let v = head.inverse().transform_point(centre);
        let tan = (HEAD_FOV_Y_DEG.to_radians() * 0.5).tan();
        let x = (v.x / -v.z / (tan * 800.0 / 600.0) + 1.0) * 400.0;
        let y = (1.0 - v.y / -v.z / tan) * 300.0;
        e.mouse_moved(x, y);
        e.mouse_button(MouseButton::Left, true);
        let f = e.frame(1.0);
        let hit = g
            .hit(&f.edges[0].pen.unwrap())
            .expect("the mouse ray hits the panel");
        assert!(
            (hit.0 - 250.0).abs() < 1.0 && (hit.1 - 180.0).abs() < 1.0,
            "{hit:?}"
        );
        assert!(f.buttons.tip && f.edges[0].pressed);
        assert!(e.frame(1.1).edges.is_empty());
    }

    #[test]
    fn a_window_too_small_for_the_panel_shrinks_it_and_maps_the_mouse_back() {
        let p = WindowPanel::docked((424, 400), (500, 360));
        let [x0, y0, x1, y1] = p.rect();
        assert!((p.scale - 0.8).abs() < 1e-6, "{}", p.scale);
        assert_eq!([x0, x1], [WINDOW_PANEL_MARGIN, 424.0 - WINDOW_PANEL_MARGIN]);
        assert!((y1 - (400.0 - WINDOW_PANEL_MARGIN)).abs() < 1e-4 && y0 >= 0.0);
        let w = p.to_window((250.0, 100.0));
        let back = p.to_panel(w).unwrap();
        assert!((back.0 - 250.0).abs() < 1e-3 && (back.1 - 100.0).abs() < 1e-3);
        assert_eq!(p.to_panel((x1 + 1.0, y0 + 1.0)), None);
        assert_eq!(p.to_panel((x0 + 1.0, y0 - 1.0)), None);
    }

    #[test]
    fn shift_drag_orbits_instead_of_pressing() {
        let mut e = DesktopEmulation {
            shift: true,
            ..Default::default()
        };
        e.mouse_button(MouseButton::Left, true);
        e.mouse_moved(50.0, 0.0);
        e.mouse_button(MouseButton::Left, false);
        assert!(e.yaw < 0.0);
        assert!(e.frame(0.0).edges.is_empty());
    }
}
