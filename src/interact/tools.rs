//! Tool placement with the pen: each tool as a rigid frame (plus a size) in mesh
//! space, hover tests and the grab that makes a tool follow the pen.

use glam::{DQuat, DVec3, Quat, Vec3};

use super::pose::Pose;
use crate::partition::tool::Tool;

/// Hover distance: the pen's tip within this many mesh units (mm) of a tool's
/// surface, or inside a closed tool, hovers it.
pub const HOVER_MM: f64 = 6.0;

/// Which tool a palette button makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ToolKind {
    /// A cutting plane.
    Plane,
    /// A sphere.
    Sphere,
    /// An ellipsoid.
    Ellipsoid,
    /// A capped cylinder.
    Cylinder,
}

impl ToolKind {
    /// All kinds in palette order.
    pub const ALL: [ToolKind; 4] = [
        ToolKind::Plane,
        ToolKind::Sphere,
        ToolKind::Ellipsoid,
        ToolKind::Cylinder,
    ];

    /// Name on the palette.
    pub fn label(self) -> &'static str {
        match self {
            ToolKind::Plane => "Plane",
            ToolKind::Sphere => "Sphere",
            ToolKind::Ellipsoid => "Ellipsoid",
            ToolKind::Cylinder => "Cylinder",
        }
    }

    /// A new tool of this kind centred at `at` (mesh units), sized by `size` (a
    /// typical radius, e.g. a tenth of the organ's extent).
    pub fn make(self, at: [f64; 3], size: f64) -> Tool {
        match self {
            ToolKind::Plane => Tool::Plane {
                point: at,
                normal: [1.0, 0.0, 0.0],
            },
            ToolKind::Sphere => Tool::Sphere {
                center: at,
                radius: size,
            },
            ToolKind::Ellipsoid => Tool::Ellipsoid {
                center: at,
                radii: [size * 1.5, size, size * 0.75],
                rotation: [0.0, 0.0, 0.0, 1.0],
            },
            ToolKind::Cylinder => Tool::Cylinder {
                a: [at[0], at[1], at[2] - size * 1.5],
                b: [at[0], at[1], at[2] + size * 1.5],
                radius: size * 0.5,
            },
        }
    }
}

fn dv(p: [f64; 3]) -> DVec3 {
    DVec3::from_array(p)
}

/// The tool's frame in mesh space (`mesh_from_tool`): origin at its centre (a
/// plane's point), +Z along a plane's normal or a cylinder's axis, an ellipsoid's
/// rotation. Kept in f64 so that moving a tool does not round its parameters.
pub fn tool_frame(t: &Tool) -> (DVec3, DQuat) {
    match t {
        Tool::Plane { point, normal } => (
            dv(*point),
            DQuat::from_rotation_arc(DVec3::Z, dv(*normal).normalize_or(DVec3::Z)),
        ),
        Tool::Sphere { center, .. } => (dv(*center), DQuat::IDENTITY),
        Tool::Ellipsoid {
            center, rotation, ..
        } => (dv(*center), DQuat::from_array(*rotation).normalize()),
        Tool::Cylinder { a, b, .. } => {
            let (a, b) = (dv(*a), dv(*b));
            (
                (a + b) * 0.5,
                DQuat::from_rotation_arc(DVec3::Z, (b - a).normalize_or(DVec3::Z)),
            )
        }
    }
}

/// The tool moved to the frame `(origin, rotation)`, its size unchanged.
pub fn with_frame(t: &Tool, origin: DVec3, rotation: DQuat) -> Tool {
    let o = origin.to_array();
    match t {
        Tool::Plane { .. } => Tool::Plane {
            point: o,
            normal: (rotation * DVec3::Z).to_array(),
        },
        Tool::Sphere { radius, .. } => Tool::Sphere {
            center: o,
            radius: *radius,
        },
        Tool::Ellipsoid { radii, .. } => Tool::Ellipsoid {
            center: o,
            radii: *radii,
            rotation: rotation.normalize().to_array(),
        },
        Tool::Cylinder { a, b, radius } => {
            let half = (dv(*b) - dv(*a)).length() * 0.5;
            let axis = rotation * DVec3::Z;
            Tool::Cylinder {
                a: (origin - axis * half).to_array(),
                b: (origin + axis * half).to_array(),
                radius: *radius,
            }
        }
    }
}

/// The tool scaled by `s` about its centre (planes have no size).
pub fn scaled(t: &Tool, s: f64) -> Tool {
    match t {
        Tool::Sphere { center, radius } => Tool::Sphere {
            center: *center,
            radius: radius * s,
        },
        Tool::Ellipsoid {
            center,
            radii,
            rotation,
        } => Tool::Ellipsoid {
            center: *center,
            radii: radii.map(|r| r * s),
            rotation: *rotation,
        },
        Tool::Cylinder { a, b, radius } => {
            let (a, b) = (dv(*a), dv(*b));
            let c = (a + b) * 0.5;
            Tool::Cylinder {
                a: (c + (a - c) * s).to_array(),
                b: (c + (b - c) * s).to_array(),
                radius: radius * s,
            }
        }
        other => other.clone(),
    }
}

/// Whether the pen tip at `tip` (mesh units) hovers `tool`: inside a closed tool, or
/// within [`HOVER_MM`] of its surface.
pub fn hovers(tool: &Tool, tip: [f64; 3]) -> bool {
    match tool {
        Tool::Plane { point, normal } => {
            let n = dv(*normal).normalize_or(DVec3::Z);
            (dv(tip) - dv(*point)).dot(n).abs() < HOVER_MM
        }
        _ => tool.shape().is_some_and(|s| s.value(tip) < HOVER_MM),
    }
}

/// A pen pose in mesh space: the tip's position in mesh units, the same orientation.
pub fn pen_in_mesh(
    world_from_pen: &Pose,
    mesh_from_world: impl Fn(Vec3) -> Vec3,
) -> (DVec3, DQuat) {
    let p = mesh_from_world(world_from_pen.position);
    let q: Quat = world_from_pen.orientation;
    (
        DVec3::new(p.x as f64, p.y as f64, p.z as f64),
        DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64).normalize(),
    )
}

/// A grab in progress: the tool as it was and its frame in pen space.
#[derive(Clone, Debug, PartialEq)]
pub struct Grab {
    /// The tool when grabbed (or when the mode last changed).
    pub start: Tool,
    /// `pen_from_tool` at the grab: origin and rotation.
    pub pen_from_tool: (DVec3, DQuat),
    /// Scale mode (secondary button held): the tip's distance from the centre then.
    pub scale_from: Option<f64>,
    /// `mesh_from_pen` at the grab.
    pub mesh_from_pen_at_grab: (DVec3, DQuat),
}

impl Grab {
    /// Grabs `tool` with the pen at `mesh_from_pen`.
    pub fn new(tool: &Tool, mesh_from_pen: (DVec3, DQuat), scale_mode: bool) -> Grab {
        let (o, r) = tool_frame(tool);
        let (po, pr) = mesh_from_pen;
        let inv = pr.inverse();
        Grab {
            mesh_from_pen_at_grab: mesh_from_pen,
            start: tool.clone(),
            pen_from_tool: (inv * (o - po), inv * r),
            scale_from: scale_mode.then(|| (po - o).length().max(1e-6)),
        }
    }

    /// The tool for the pen now at `mesh_from_pen`: rigidly following the pen, or in
    /// scale mode scaled by the ratio of the tip's distances from the centre.
    pub fn follow(&self, mesh_from_pen: (DVec3, DQuat)) -> Tool {
        let (po, pr) = mesh_from_pen;
        if mesh_from_pen == self.mesh_from_pen_at_grab {
            // A tap: the tool stays bit for bit where it was (the rigid product
            // below rounds), so a grab that did not move changes nothing.
            return self.start.clone();
        }
        match self.scale_from {
            Some(d0) => {
                let (o, _) = tool_frame(&self.start);
                let s = ((po - o).length() / d0).clamp(0.05, 20.0);
                scaled(&self.start, s)
            }
            None => {
                let (to, tr) = self.pen_from_tool;
                with_frame(&self.start, po + pr * to, (pr * tr).normalize())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (dv(a) - dv(b)).length() < 1e-9
    }

    #[test]
    fn frames_round_trip_for_every_kind() {
        for k in ToolKind::ALL {
            let t = k.make([1.0, 2.0, 3.0], 10.0);
            let (o, r) = tool_frame(&t);
            let back = with_frame(&t, o, r);
            match (&t, &back) {
                (Tool::Plane { normal: a, .. }, Tool::Plane { normal: b, .. }) => {
                    assert!(close(*a, *b))
                }
                (Tool::Cylinder { a, b, .. }, Tool::Cylinder { a: a2, b: b2, .. }) => {
                    assert!(close(*a, *a2) && close(*b, *b2))
                }
                _ => assert_eq!(t, back),
            }
        }
    }

    #[test]
    fn grab_move_release_moves_the_tool_by_the_pen_motion() {
        let t = ToolKind::Sphere.make([10.0, 0.0, 0.0], 5.0);
        let pen0 = (DVec3::new(12.0, 0.0, 0.0), DQuat::IDENTITY);
        let g = Grab::new(&t, pen0, false);
        let pen1 = (DVec3::new(22.0, 5.0, -3.0), DQuat::IDENTITY);
        match g.follow(pen1) {
            Tool::Sphere { center, radius } => {
                assert!(close(center, [20.0, 5.0, -3.0]), "{center:?}");
                assert_eq!(radius, 5.0);
            }
            other => panic!("{other:?}"),
        }
        // Rotating the pen a quarter turn about Y swings the plane's normal with it.
        let p = ToolKind::Plane.make([0.0; 3], 1.0);
        let g = Grab::new(&p, (DVec3::ZERO, DQuat::IDENTITY), false);
        let turned = g.follow((
            DVec3::ZERO,
            DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
        ));
        match turned {
            Tool::Plane { normal, .. } => assert!(close(normal, [0.0, 0.0, -1.0]), "{normal:?}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn scale_mode_scales_by_the_tip_distance() {
        let t = ToolKind::Cylinder.make([0.0; 3], 4.0);
        let g = Grab::new(&t, (DVec3::new(0.0, 8.0, 0.0), DQuat::IDENTITY), true);
        match g.follow((DVec3::new(0.0, 16.0, 0.0), DQuat::IDENTITY)) {
            Tool::Cylinder { a, b, radius } => {
                assert_eq!(radius, 4.0);
                assert!(close(a, [0.0, 0.0, -12.0]) && close(b, [0.0, 0.0, 12.0]));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn hover_inside_near_and_far() {
        let s = ToolKind::Sphere.make([0.0; 3], 10.0);
        assert!(hovers(&s, [0.0, 0.0, 0.0]));
        assert!(hovers(&s, [14.0, 0.0, 0.0]));
        assert!(!hovers(&s, [17.0, 0.0, 0.0]));
        let p = ToolKind::Plane.make([0.0; 3], 1.0);
        assert!(hovers(&p, [5.0, 100.0, 0.0]) && !hovers(&p, [-7.0, 0.0, 0.0]));
    }
}
