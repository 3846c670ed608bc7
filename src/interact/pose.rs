//! Poses of the tracked devices and the input of one frame.
//!
//! Units and spaces: world space is metres, y up, right-handed (the OpenXR stage
//! convention). A [`Pose`] is a rigid transform `world_from_device`. The organ's
//! millimetre coordinates map into the world by one [`WorldFromMesh`].

use glam::{Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// A rigid transform: orientation then translation (`world_from_device`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position in metres.
    pub position: Vec3,
    /// Orientation (unit quaternion).
    pub orientation: Quat,
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        position: Vec3::ZERO,
        orientation: Quat::IDENTITY,
    };

    /// A pose at `position` with `orientation`.
    pub fn new(position: Vec3, orientation: Quat) -> Pose {
        Pose {
            position,
            orientation,
        }
    }

    /// The pose as a matrix.
    pub fn matrix(&self) -> Mat4 {
        Mat4::from_rotation_translation(self.orientation, self.position)
    }

    /// Maps a point of device space into world space.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.position + self.orientation * p
    }

    /// Maps a direction of device space into world space.
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        self.orientation * v
    }

    /// The inverse transform (`device_from_world` for a `world_from_device`).
    pub fn inverse(&self) -> Pose {
        let q = self.orientation.inverse();
        Pose {
            position: -(q * self.position),
            orientation: q,
        }
    }

    /// `self * other` (`a_from_c = a_from_b * b_from_c`).
    pub fn mul(&self, other: &Pose) -> Pose {
        Pose {
            position: self.transform_point(other.position),
            orientation: (self.orientation * other.orientation).normalize(),
        }
    }

    /// Interpolation at `s ∈ [0, 1]`: positions linearly, orientations by slerp.
    pub fn interpolate(&self, other: &Pose, s: f32) -> Pose {
        Pose {
            position: self.position.lerp(other.position, s),
            orientation: self.orientation.slerp(other.orientation, s).normalize(),
        }
    }
}

/// The pen's buttons.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Buttons {
    /// The tip / primary button (clicks, grabs).
    pub tip: bool,
    /// The secondary button (scale mode while grabbing).
    pub secondary: bool,
}

/// One of the pen's buttons.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Button {
    /// The tip / primary button.
    Tip,
    /// The secondary button.
    Secondary,
}

/// A button press or release at an exact time, with the pen's pose then.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ButtonEdge {
    /// Time in seconds.
    pub t: f64,
    /// Which button.
    pub button: Button,
    /// Pressed (else released).
    pub pressed: bool,
    /// `world_from_pen` at `t`, if tracked.
    pub pen: Option<Pose>,
}

/// What the devices report for one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InputFrame {
    /// The requested time in seconds.
    pub t: f64,
    /// `world_from_head`, if tracked.
    pub head: Option<Pose>,
    /// `world_from_pen` (tip at the origin, pointing along −Z), if tracked.
    pub pen: Option<Pose>,
    /// `world_from_panel` (face in the XY plane, front +Z), if tracked.
    pub panel: Option<Pose>,
    /// Button state at `t`.
    pub buttons: Buttons,
    /// Edges since the previous request (exclusive) up to `t` (inclusive), in order.
    pub edges: Vec<ButtonEdge>,
    /// Commands given in the same span other than by the pen on the panel (desktop
    /// keys, recorded sessions), in order; applied after the panel's.
    pub commands: Vec<super::command::Command>,
}

/// Something that reports device poses for a requested time: a pose file, the
/// desktop emulation, or (later) OpenXR actions.
pub trait PoseSource {
    /// The input at time `t` (seconds, non-decreasing between calls). Edges are those
    /// after the previous call's `t`.
    fn frame(&mut self, t: f64) -> InputFrame;
    /// The last time with data, for finite sources.
    fn end_time(&self) -> Option<f64> {
        None
    }
}

/// The map from the organ's millimetre coordinates into the world's metres:
/// `world = scale · mesh + translation`, with the organ's bounding-box centre placed at
/// [`WorldFromMesh::ORGAN_CENTRE`] (a table in front of a standing surgeon).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldFromMesh {
    /// Metres per mesh unit (0.001 for millimetres).
    pub scale: f32,
    /// World position of the mesh origin.
    pub translation: Vec3,
}

impl WorldFromMesh {
    /// Where the organ's centre sits in the world, metres.
    pub const ORGAN_CENTRE: Vec3 = Vec3::new(0.0, 1.1, -0.45);

    /// The map for a mesh in millimetres with the given bounding box.
    pub fn for_bounds(min: [f64; 3], max: [f64; 3]) -> WorldFromMesh {
        let c = Vec3::new(
            ((min[0] + max[0]) * 0.5) as f32,
            ((min[1] + max[1]) * 0.5) as f32,
            ((min[2] + max[2]) * 0.5) as f32,
        );
        let scale = 0.001;
        WorldFromMesh {
            scale,
            translation: Self::ORGAN_CENTRE - c * scale,
        }
    }

    /// Where the organ's centre sits relative to a standing user's eyes: this far
    /// ahead (horizontally) and this far below, metres (as the default head sees it).
    pub const CENTRE_AHEAD: f32 = 0.3;
    /// See [`WorldFromMesh::CENTRE_AHEAD`].
    pub const CENTRE_BELOW: f32 = 0.22;

    /// The same map with the organ moved (not turned) in front of `head`: its centre
    /// [`Self::CENTRE_AHEAD`] ahead along the head's horizontal gaze and
    /// [`Self::CENTRE_BELOW`] below the eyes. A head looking straight up or down keeps
    /// the organ's direction from the head.
    pub fn in_front_of(&self, head: &Pose, mesh_centre: Vec3) -> WorldFromMesh {
        let gaze = head.transform_vector(Vec3::NEG_Z);
        let level = Vec3::new(gaze.x, 0.0, gaze.z);
        let to_organ = self.point(mesh_centre) - head.position;
        let ahead = [level, Vec3::new(to_organ.x, 0.0, to_organ.z), Vec3::NEG_Z]
            .into_iter()
            .find(|v| v.length() > 1e-3)
            .unwrap_or(Vec3::NEG_Z)
            .normalize();
        let centre = head.position + ahead * Self::CENTRE_AHEAD - Vec3::Y * Self::CENTRE_BELOW;
        WorldFromMesh {
            scale: self.scale,
            translation: centre - mesh_centre * self.scale,
        }
    }

    /// A mesh point in the world.
    pub fn point(&self, p: Vec3) -> Vec3 {
        p * self.scale + self.translation
    }

    /// A world point in mesh coordinates (`mesh_from_world`).
    pub fn inverse_point(&self, w: Vec3) -> Vec3 {
        (w - self.translation) / self.scale
    }

    /// The map as a matrix.
    pub fn matrix(&self) -> Mat4 {
        Mat4::from_translation(self.translation) * Mat4::from_scale(Vec3::splat(self.scale))
    }

    /// Mesh units per metre.
    pub fn units_per_metre(&self) -> f32 {
        1.0 / self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composition_reads_right_to_left() {
        let world_from_a = Pose::new(Vec3::new(1.0, 0.0, 0.0), Quat::from_rotation_y(0.5));
        let a_from_b = Pose::new(Vec3::new(0.0, 2.0, 0.0), Quat::from_rotation_x(0.3));
        let world_from_b = world_from_a.mul(&a_from_b);
        let p = Vec3::new(0.1, 0.2, 0.3);
        let direct = world_from_a.transform_point(a_from_b.transform_point(p));
        assert!((world_from_b.transform_point(p) - direct).length() < 1e-6);
        let back = world_from_b
            .inverse()
            .transform_point(world_from_b.transform_point(p));
        assert!((back - p).length() < 1e-6);
        let m = world_from_b.matrix().transform_point3(p);
        assert!((m - direct).length() < 1e-6);
    }

    #[test]
    fn recentring_puts_the_organ_ahead_of_and_below_the_head_whichever_way_it_looks() {
        let wfm = WorldFromMesh::for_bounds([0.0; 3], [100.0, 200.0, 50.0]);
        let c = Vec3::new(50.0, 100.0, 25.0);
        let head = Pose::new(
            Vec3::new(2.0, 1.7, 3.0),
            Quat::from_rotation_y(1.0) * Quat::from_rotation_x(-0.4),
        );
        let moved = wfm.in_front_of(&head, c);
        assert_eq!(moved.scale, wfm.scale);
        let offset = moved.point(c) - head.position;
        assert!(
            (offset.y + WorldFromMesh::CENTRE_BELOW).abs() < 1e-5,
            "{offset}"
        );
        let level = Vec3::new(offset.x, 0.0, offset.z);
        assert!((level.length() - WorldFromMesh::CENTRE_AHEAD).abs() < 1e-5);
        // Along the head's gaze (turned 1 rad left of −Z), whatever its pitch.
        let gaze = Quat::from_rotation_y(1.0) * Vec3::NEG_Z;
        assert!(level.normalize().dot(gaze) > 0.9999);
        // Straight down: the organ keeps its direction from the head.
        let down = Pose::new(
            head.position,
            Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2),
        );
        let d = wfm.in_front_of(&down, c).point(c) - head.position;
        let before = wfm.point(c) - head.position;
        let (d, before) = (Vec3::new(d.x, 0.0, d.z), Vec3::new(before.x, 0.0, before.z));
        assert!(d.normalize().dot(before.normalize()) > 0.9999);
    }

    #[test]
    fn world_from_mesh_places_the_centre_and_inverts() {
        let w = WorldFromMesh::for_bounds([-100.0, -50.0, 0.0], [100.0, 50.0, 80.0]);
        let c = w.point(Vec3::new(0.0, 0.0, 40.0));
        assert!((c - WorldFromMesh::ORGAN_CENTRE).length() < 1e-6);
        let p = Vec3::new(12.0, -3.0, 7.0);
        assert!((w.inverse_point(w.point(p)) - p).length() < 1e-3);
        assert!((w.matrix().transform_point3(p) - w.point(p)).length() < 1e-6);
    }
}
