//! Spaces and transforms of the head-mounted mode.
//!
//! - **stage** (the `world` of [`crate::interact`]): OpenXR's STAGE (or LOCAL) space,
//!   metres, y up. Poses of head, pen and panel are `stage_from_device`.
//! - **mesh**: the organ's millimetres; `stage_from_mesh` is the client's
//!   [`WorldFromMesh`] (the organ on a virtual table in front of the user).
//! - **eye**: one view of the headset, looking down −Z; `stage_from_eye` is the
//!   view's pose and its field of view four angles.
//!
//! Each eye is drawn with `clip_from_mesh = clip_from_eye · eye_from_stage ·
//! stage_from_mesh` (the renderer calls it `clip_from_world`: its world is mesh space).

use glam::{Mat4, Vec4};

use crate::interact::{Pose, WorldFromMesh};
use crate::render::EyeView;

/// A view's field of view: angles in radians from the view axis (left and down
/// negative), as OpenXR gives them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fov {
    /// Angle of the left edge.
    pub left: f32,
    /// Angle of the right edge.
    pub right: f32,
    /// Angle of the top edge.
    pub up: f32,
    /// Angle of the bottom edge.
    pub down: f32,
}

/// Nearest distance drawn, metres.
pub const NEAR_M: f32 = 0.01;
/// Farthest distance drawn, metres.
pub const FAR_M: f32 = 20.0;

/// Vulkan clip space (Y down, depth 0 at `near`, 1 at `far`) from eye space, for an
/// asymmetric field of view.
pub fn clip_from_eye(fov: Fov, near: f32, far: f32) -> Mat4 {
    let (l, r) = (fov.left.tan(), fov.right.tan());
    let (d, u) = (fov.down.tan(), fov.up.tan());
    Mat4::from_cols(
        Vec4::new(2.0 / (r - l), 0.0, 0.0, 0.0),
        Vec4::new(0.0, -2.0 / (u - d), 0.0, 0.0),
        Vec4::new(
            (r + l) / (r - l),
            -(u + d) / (u - d),
            far / (near - far),
            -1.0,
        ),
        Vec4::new(0.0, 0.0, near * far / (near - far), 0.0),
    )
}

/// How one eye sees the organ: `clip_from_mesh` and the eye in mesh space.
pub fn eye_view(stage_from_eye: &Pose, fov: Fov, stage_from_mesh: &WorldFromMesh) -> EyeView {
    let eye_from_stage = stage_from_eye.inverse().matrix();
    let clip_from_mesh =
        clip_from_eye(fov, NEAR_M, FAR_M) * eye_from_stage * stage_from_mesh.matrix();
    EyeView {
        clip_from_world: clip_from_mesh,
        eye: stage_from_mesh.inverse_point(stage_from_eye.position),
    }
}

/// A field of view is usable: finite, each edge within ±89°, left < right, down < up.
pub fn fov_usable(f: &Fov) -> bool {
    let lim = 89f32.to_radians();
    [f.left, f.right, f.up, f.down]
        .iter()
        .all(|a| a.is_finite() && a.abs() <= lim)
        && f.left < f.right
        && f.down < f.up
}

/// The field of view of a window of `aspect` (width / height) showing an eye whose
/// field is `fov`: the same vertical extent and centre, widened or narrowed to the
/// window's shape, so the mirror shows the eye's view undistorted.
pub fn fov_for_aspect(fov: Fov, aspect: f32) -> Fov {
    let (up, down) = (fov.up.tan(), fov.down.tan());
    let (left, right) = (fov.left.tan(), fov.right.tan());
    let half_width = 0.5 * (up - down) * aspect;
    let centre = 0.5 * (left + right);
    Fov {
        left: (centre - half_width).atan(),
        right: (centre + half_width).atan(),
        up: fov.up,
        down: fov.down,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};

    const FOV: Fov = Fov {
        left: -0.8,
        right: 0.6,
        up: 0.7,
        down: -0.9,
    };

    fn ndc(m: Mat4, p: Vec3) -> Vec3 {
        let c = m * p.extend(1.0);
        c.truncate() / c.w
    }

    #[test]
    fn the_frustum_edges_land_on_the_clip_edges() {
        let m = clip_from_eye(FOV, 0.1, 10.0);
        let z = -2.0;
        let at = |ax: f32, ay: f32| Vec3::new(ax.tan() * -z, ay.tan() * -z, z);
        assert!((ndc(m, at(FOV.left, 0.0)).x + 1.0).abs() < 1e-5);
        assert!((ndc(m, at(FOV.right, 0.0)).x - 1.0).abs() < 1e-5);
        // Vulkan: up is negative y.
        assert!((ndc(m, at(0.0, FOV.up)).y + 1.0).abs() < 1e-5);
        assert!((ndc(m, at(0.0, FOV.down)).y - 1.0).abs() < 1e-5);
        assert!(ndc(m, Vec3::new(0.0, 0.0, -0.1)).z.abs() < 1e-5);
        assert!((ndc(m, Vec3::new(0.0, 0.0, -10.0)).z - 1.0).abs() < 1e-5);
    }

    #[test]
    fn the_organ_in_front_of_the_eye_is_in_view_and_behind_is_not() {
        let wfm = WorldFromMesh {
            scale: 0.001,
            translation: Vec3::new(0.0, 1.1, -0.45),
        };
        let head = Pose::new(Vec3::new(0.0, 1.6, 0.0), Quat::from_rotation_x(-0.5));
        let v = eye_view(&head, FOV, &wfm);
        let organ = ndc(v.clip_from_world, Vec3::ZERO);
        assert!(organ.x.abs() < 1.0 && organ.y.abs() < 1.0, "{organ}");
        assert!((0.0..1.0).contains(&organ.z));
        assert!(
            (v.eye - Vec3::new(0.0, 500.0, 450.0)).length() < 1e-2,
            "{}",
            v.eye
        );
        // A point behind the head has w < 0.
        let behind = wfm.inverse_point(Vec3::new(0.0, 1.6, 1.0));
        assert!((v.clip_from_world * behind.extend(1.0)).w < 0.0);
    }

    #[test]
    fn only_usable_fields_of_view_are_taken() {
        assert!(fov_usable(&FOV));
        // Left edge right of the right edge.
        assert!(!fov_usable(&Fov { left: 0.7, ..FOV }));
        assert!(!fov_usable(&Fov {
            up: f32::NAN,
            ..FOV
        }));
    }

    #[test]
    fn a_mirror_window_keeps_the_eyes_vertical_field_and_takes_its_own_shape() {
        let f = fov_for_aspect(FOV, 16.0 / 9.0);
        assert_eq!((f.up, f.down), (FOV.up, FOV.down));
        let w = f.right.tan() - f.left.tan();
        let h = f.up.tan() - f.down.tan();
        assert!((w / h - 16.0 / 9.0).abs() < 1e-5);
        let centre = |l: f32, r: f32| 0.5 * (l.tan() + r.tan());
        assert!((centre(f.left, f.right) - centre(FOV.left, FOV.right)).abs() < 1e-6);
        assert!(fov_usable(&f));
    }
}
