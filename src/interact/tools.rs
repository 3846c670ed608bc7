//! Tool placement with the pen: each tool as a rigid frame (plus a size) in mesh
//! space, hover tests and the grab that makes a tool follow the pen.

use glam::{DQuat, DVec3, Quat, Vec3};

use super::pose::Pose;
use crate::geom::{Aabb, TriSurface};
use crate::partition::surface_tool::GRID_DEFAULT_N;
use crate::partition::tool::{GridTool, Placement, SurfaceTool, Tool};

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
    /// A triangle surface: the client's surface file, else a geodesic sphere.
    Surface,
    /// The deformable grid, placed flat like a plane and bent with the pen.
    Grid,
}

/// What new tools are made from besides the pen's tip: the organ's box (a grid
/// spans it) and the surface file the client was given (the Surface button's tool).
#[derive(Clone, Debug)]
pub struct Palette {
    /// The organ's bounding box, mesh units.
    pub organ_box: Aabb,
    /// The surface the Surface button places (`--tool-surface`), as read.
    pub surface: Option<SurfaceTool>,
}

/// A grid's side, as a multiple of the organ box's diagonal: the box's projection
/// onto any plane lies in a disc of the diagonal's diameter around the projected
/// centre, so a square this wide centred there has its rim outside the organ.
pub const GRID_SIDE_OF_DIAGONAL: f64 = 1.2;
/// Triangles of the geodesic sphere the Surface button places without a file.
pub const SPHERE_FREQUENCY: u32 = 10;
/// The name a generated Surface tool carries in place of a file (it has no file:
/// its CLI form is written as OBJ, see `plan::op_forms`).
pub const GENERATED_SPHERE: &str = "geodesic-sphere.obj";

impl ToolKind {
    /// All kinds in palette order.
    pub const ALL: [ToolKind; 6] = [
        ToolKind::Plane,
        ToolKind::Sphere,
        ToolKind::Ellipsoid,
        ToolKind::Cylinder,
        ToolKind::Surface,
        ToolKind::Grid,
    ];

    /// Name on the palette.
    pub fn label(self) -> &'static str {
        match self {
            ToolKind::Plane => "Plane",
            ToolKind::Sphere => "Sphere",
            ToolKind::Ellipsoid => "Ellipsoid",
            ToolKind::Cylinder => "Cylinder",
            ToolKind::Surface => "Surface",
            ToolKind::Grid => "Grid",
        }
    }

    /// A new tool of this kind centred at `at` (mesh units), sized by `size` (a
    /// typical radius, e.g. a tenth of the organ's extent). A surface is the
    /// palette's file where it lies (its own frame is the organ's), else a
    /// geodesic sphere of radius `size` at `at`; a grid is the flat
    /// [`GRID_DEFAULT_N`]² grid through `at` with normal +X, centred on the organ
    /// box's centre projected onto its plane and [`GRID_SIDE_OF_DIAGONAL`] times the
    /// box's diagonal wide, as a plane's sheet is drawn.
    pub fn make(self, at: [f64; 3], size: f64, palette: &Palette) -> Tool {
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
            ToolKind::Surface => Tool::Surface(palette.surface.clone().unwrap_or_else(|| {
                let sphere = TriSurface::geodesic_sphere(at, size, SPHERE_FREQUENCY);
                SurfaceTool::new(GENERATED_SPHERE.into(), Placement::IDENTITY, sphere)
            })),
            ToolKind::Grid => {
                let normal = DVec3::X;
                let c = dv(palette.organ_box.center());
                let centre = c - normal * normal.dot(c - dv(at));
                let side = palette.organ_box.diagonal() * GRID_SIDE_OF_DIAGONAL;
                let side = if side > 0.0 { side } else { size * 2.0 };
                Tool::Grid(GridTool::flat(
                    centre.to_array(),
                    normal.to_array(),
                    side,
                    side,
                    GRID_DEFAULT_N,
                ))
            }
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
        Tool::Surface(t) => (
            dv(t.placement.translation),
            DQuat::from_array(t.placement.rotation).normalize(),
        ),
        Tool::Grid(g) => (
            dv(g.center),
            DQuat::from_rotation_arc(DVec3::Z, dv(g.normal).normalize_or(DVec3::Z)),
        ),
    }
}

/// A grid moved rigidly by `new_from_old` (origin `o` and rotation `r` of the
/// old frame mapped onto those of the new one).
fn grid_moved(g: &GridTool, old: (DVec3, DQuat), new: (DVec3, DQuat)) -> GridTool {
    let turn = new.1 * old.1.inverse();
    let map = |p: [f64; 3]| (new.0 + turn * (dv(p) - old.0)).to_array();
    let normal = (turn * dv(g.normal)).to_array();
    let moved = GridTool::flat(map(g.center), normal, g.width, g.height, g.n);
    if g.is_flat() {
        return moved;
    }
    moved.with_points(g.points.iter().map(|&p| map(p)).collect())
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
        Tool::Surface(st) => Tool::Surface(st.with_placement(Placement {
            translation: o,
            rotation: rotation.normalize().to_array(),
            scale: st.placement.scale,
        })),
        Tool::Grid(g) => Tool::Grid(grid_moved(g, tool_frame(t), (origin, rotation))),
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
        Tool::Surface(st) => {
            // About the placed surface's centre: the translation moves with it.
            let c = dv(st.placed().bounds().center());
            let tr = c + (dv(st.placement.translation) - c) * s;
            Tool::Surface(st.with_placement(Placement {
                translation: tr.to_array(),
                scale: st.placement.scale * s,
                ..st.placement
            }))
        }
        Tool::Grid(g) => {
            let c = dv(g.center);
            let flat = GridTool::flat(g.center, g.normal, g.width * s, g.height * s, g.n);
            let pts = g
                .points
                .iter()
                .map(|&p| (c + (dv(p) - c) * s).to_array())
                .collect();
            Tool::Grid(flat.with_points(pts))
        }
        Tool::Plane { .. } => t.clone(),
    }
}

/// Limits on a tool's size, in mesh units: its smallest dimension stays at or above
/// `min` and its largest at or below `max` (a dimension is a radius, a semi-axis or a
/// cylinder's half length). Scaling with the pen never leaves them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SizeBounds {
    /// Smallest dimension allowed.
    pub min: f64,
    /// Largest dimension allowed.
    pub max: f64,
}

impl SizeBounds {
    /// Smallest dimension, as a fraction of the organ's bounding-box diagonal.
    pub const MIN_OF_DIAGONAL: f64 = 0.005;
    /// Largest dimension, as a fraction of the organ's bounding-box diagonal: a sphere
    /// this big swallows the whole organ wherever its centre is on it.
    pub const MAX_OF_DIAGONAL: f64 = 1.0;

    /// The bounds for an organ whose bounding box has this diagonal.
    pub fn for_organ(diagonal: f64) -> SizeBounds {
        SizeBounds {
            min: diagonal * Self::MIN_OF_DIAGONAL,
            max: diagonal * Self::MAX_OF_DIAGONAL,
        }
    }

    /// Whether a tool's [`extent`] lies within the bounds.
    pub fn contain(&self, extent: (f64, f64)) -> bool {
        extent.0 >= self.min && extent.1 <= self.max
    }
}

/// The tool's smallest and largest dimension (radius, semi-axis, half length), or
/// `None` for a plane (no size).
pub fn extent(t: &Tool) -> Option<(f64, f64)> {
    match t {
        Tool::Plane { .. } => None,
        Tool::Sphere { radius, .. } => Some((*radius, *radius)),
        Tool::Ellipsoid { radii, .. } => Some((
            radii.iter().copied().fold(f64::INFINITY, f64::min),
            radii.iter().copied().fold(0.0, f64::max),
        )),
        Tool::Cylinder { a, b, radius } => {
            let half = (dv(*b) - dv(*a)).length() * 0.5;
            Some((radius.min(half), radius.max(half)))
        }
        Tool::Surface(st) => {
            let e = st.placed().bounds().extent();
            let e = e.map(|x| 0.5 * x);
            Some((
                e.iter().copied().fold(f64::INFINITY, f64::min),
                e.iter().copied().fold(0.0, f64::max),
            ))
        }
        Tool::Grid(g) => Some((0.5 * g.width.min(g.height), 0.5 * g.width.max(g.height))),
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
        Tool::Sphere { .. } | Tool::Ellipsoid { .. } | Tool::Cylinder { .. } => {
            tool.shape().is_some_and(|s| s.value(tip) < HOVER_MM)
        }
        Tool::Surface(st) => {
            // In the file's frame: its surface is prepared once per file.
            let (s, at) = (st.source_prepared(), st.placement.unapply(tip));
            s.distance(at) * st.placement.scale < HOVER_MM || inside_closed(&s, at)
        }
        Tool::Grid(g) => {
            let s = g.prepared();
            s.distance(tip) < HOVER_MM || inside_closed(&s, tip)
        }
    }
}

/// Whether the segment `a → b` (mesh units) meets `tool` as drawn: a closed tool
/// anywhere on the segment (also when an end is inside), a plane where the segment
/// crosses it within the disc inscribed in its sheet (the sheet is centred on the
/// organ box's centre projected onto the plane and as wide as the box's diagonal).
pub fn segment_meets(tool: &Tool, a: DVec3, b: DVec3, organ_box: &Aabb) -> bool {
    match tool {
        Tool::Plane { point, normal } => {
            let n = dv(*normal).normalize_or(DVec3::Z);
            let (sa, sb) = ((a - dv(*point)).dot(n), (b - dv(*point)).dot(n));
            if sa * sb > 0.0 || sa == sb {
                return sa == 0.0 && sb == 0.0;
            }
            let q = a + (b - a) * (sa / (sa - sb));
            let centre = dv(organ_box.center());
            let centre = centre - n * n.dot(centre - dv(*point));
            (q - centre).length() <= organ_box.diagonal() * 0.5
        }
        Tool::Sphere { .. } | Tool::Ellipsoid { .. } | Tool::Cylinder { .. } => tool
            .shape()
            .and_then(|s| s.inside_interval(a.to_array(), b.to_array()))
            .is_some_and(|(t0, t1)| t1 >= 0.0 && t0 <= 1.0),
        Tool::Surface(st) => {
            let s = st.source_prepared();
            let p = &st.placement;
            let (a, b) = (p.unapply(a.to_array()), p.unapply(b.to_array()));
            !s.hits(a, b, None).is_empty() || inside_closed(&s, a)
        }
        Tool::Grid(g) => {
            let s = g.prepared();
            let (a, b) = (a.to_array(), b.to_array());
            !s.hits(a, b, None).is_empty() || inside_closed(&s, a)
        }
    }
}

/// Whether `p` lies inside `s`, a closed surface (never for an open one).
fn inside_closed(s: &crate::partition::surface::ToolSurface, p: [f64; 3]) -> bool {
    s.closed && s.side(p) == crate::geom::predicates::Sign::Negative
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

/// Falloff radii of a control-point drag, in grid cells: the secondary button steps
/// through them while a grid is placed.
pub const FALLOFF_CELLS: [f64; 4] = [1.0, 2.0, 4.0, 8.0];
/// The falloff a new client starts with (an index into [`FALLOFF_CELLS`]).
pub const DEFAULT_FALLOFF: usize = 1;
/// The reach of a control point as a fraction of the grid's cell: below half the
/// cell's half diagonal (0.71), so the middle of a cell is out of every point's
/// reach and grabs the grid whole.
pub const POINT_REACH_OF_CELL: f64 = 0.3;

/// The grid of a grid tool (`None` for every other kind).
pub fn as_grid(t: &Tool) -> Option<&GridTool> {
    match t {
        Tool::Grid(g) => Some(g),
        Tool::Plane { .. }
        | Tool::Sphere { .. }
        | Tool::Ellipsoid { .. }
        | Tool::Cylinder { .. }
        | Tool::Surface(_) => None,
    }
}

/// A grid's cell (mesh units): the larger spacing of its flat control points.
pub fn grid_cell(g: &GridTool) -> f64 {
    let steps = (g.n.max(2) - 1) as f64;
    (g.width / steps).max(g.height / steps)
}

/// How near (mesh units) the tip must be to a control point to grab it: the hover
/// distance [`HOVER_MM`], but at most [`POINT_REACH_OF_CELL`] of a cell.
pub fn point_reach(g: &GridTool) -> f64 {
    HOVER_MM.min(POINT_REACH_OF_CELL * grid_cell(g))
}

/// The control point the tip at `tip` grabs: the nearest one, when within
/// [`point_reach`].
pub fn grabbed_point(g: &GridTool, tip: DVec3) -> Option<usize> {
    let (k, d) = g.nearest_point(tip.to_array());
    (d <= point_reach(g)).then_some(k)
}

/// A control point dragged by the pen's tip: the point follows the tip's motion
/// since the grab, its neighbours with the falloff ([`GridTool::dragged`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PointDrag {
    /// The grid when grabbed.
    pub start: GridTool,
    /// The control point held.
    pub k: usize,
    /// The tip at the grab (mesh units).
    pub tip_at_grab: DVec3,
}

impl PointDrag {
    /// The grid with the tip now at `tip` and the falloff `cells` (grid cells).
    pub fn follow(&self, tip: DVec3, cells: f64) -> Tool {
        if tip == self.tip_at_grab {
            return Tool::Grid(self.start.clone());
        }
        let delta = (tip - self.tip_at_grab).to_array();
        let radius = cells * grid_cell(&self.start);
        Tool::Grid(self.start.dragged(self.k, delta, radius))
    }
}

/// The shortest lever arm of scale mode, as a fraction of the tool's largest dimension.
pub const MIN_LEVER_OF_SIZE: f64 = 0.5;

/// Scale mode's lever: the tip's distance from the tool's centre at the grab, and the
/// arm that distance changes are measured against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lever {
    /// The tip's distance from the centre when scaling began.
    pub from: f64,
    /// `from`, but at least [`MIN_LEVER_OF_SIZE`] times the tool's largest dimension,
    /// so a grab near the centre does not divide by a tiny distance.
    pub arm: f64,
}

impl Lever {
    /// The scale for the tip now at distance `d` from the centre: `1 + (d − from) /
    /// arm`. With a long enough lever that is the ratio of the tip's distances (a tip
    /// grabbed on the surface drags the surface with it); near the centre the size
    /// changes by `size / arm` (at most 2) mesh units per unit the tip moves away from
    /// or towards the centre. Continuous in `d` and in where the grab began.
    pub fn scale(&self, d: f64) -> f64 {
        1.0 + (d - self.from) / self.arm
    }
}

/// A grab in progress: the tool as it was and its frame in pen space.
#[derive(Clone, Debug, PartialEq)]
pub struct Grab {
    /// The tool when grabbed (or when the mode last changed).
    pub start: Tool,
    /// `pen_from_tool` at the grab: origin and rotation.
    pub pen_from_tool: (DVec3, DQuat),
    /// Scale mode (secondary button held): the lever.
    pub lever: Option<Lever>,
    /// What scaling may not leave.
    pub bounds: SizeBounds,
    /// `mesh_from_pen` at the grab.
    pub mesh_from_pen_at_grab: (DVec3, DQuat),
}

impl Grab {
    /// Grabs `tool` with the pen at `mesh_from_pen`; scaling stays within `bounds`.
    pub fn new(
        tool: &Tool,
        mesh_from_pen: (DVec3, DQuat),
        scale_mode: bool,
        bounds: SizeBounds,
    ) -> Grab {
        let (o, r) = tool_frame(tool);
        let (po, pr) = mesh_from_pen;
        let inv = pr.inverse();
        let from = (po - o).length();
        let largest = extent(tool).map_or(0.0, |e| e.1);
        Grab {
            mesh_from_pen_at_grab: mesh_from_pen,
            start: tool.clone(),
            pen_from_tool: (inv * (o - po), inv * r),
            lever: scale_mode.then(|| Lever {
                from,
                arm: from
                    .max(largest * MIN_LEVER_OF_SIZE)
                    .max(bounds.min)
                    .max(1e-9),
            }),
            bounds,
        }
    }

    /// The tool for the pen now at `mesh_from_pen`: rigidly following the pen, or in
    /// scale mode scaled by the [`Lever`], within the size bounds.
    pub fn follow(&self, mesh_from_pen: (DVec3, DQuat)) -> Tool {
        let (po, pr) = mesh_from_pen;
        if mesh_from_pen == self.mesh_from_pen_at_grab {
            // A tap: the tool stays bit for bit where it was (the rigid product
            // below rounds), so a grab that did not move changes nothing.
            return self.start.clone();
        }
        match (self.lever, extent(&self.start)) {
            (Some(lever), Some((smallest, largest))) => {
                let (o, _) = tool_frame(&self.start);
                let s = lever.scale((po - o).length());
                // Upper bound first: a tool too slender for both bounds keeps the upper.
                let s = s
                    .max(self.bounds.min / smallest)
                    .min(self.bounds.max / largest);
                scaled(&self.start, if s.is_finite() { s } else { 1.0 })
            }
            // A plane has no size: in scale mode it stays where it is.
            (Some(_), None) => self.start.clone(),
            (None, _) => {
                let (to, tr) = self.pen_from_tool;
                with_frame(&self.start, po + pr * to, (pr * tr).normalize())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::predicates::Sign;
    use std::sync::Arc;

    const WIDE: SizeBounds = SizeBounds {
        min: 1e-3,
        max: 1e3,
    };

    /// A 200 mm organ box around the origin, no surface file.
    fn palette() -> Palette {
        Palette {
            organ_box: Aabb {
                min: [-100.0; 3],
                max: [100.0; 3],
            },
            surface: None,
        }
    }

    fn radius(t: &Tool) -> f64 {
        match t {
            Tool::Sphere { radius, .. } => *radius,
            other => panic!("not a sphere: {other:?}"),
        }
    }

    fn at(x: f64) -> (DVec3, DQuat) {
        (DVec3::new(x, 0.0, 0.0), DQuat::IDENTITY)
    }

    #[test]
    fn scaling_from_the_centre_changes_the_size_by_the_tip_motion() {
        // Grabbed at the centre, a 5 mm move grows a 28 mm sphere by 10 mm (the 14 mm
        // minimum lever), not 20×.
        let t = ToolKind::Sphere.make([0.0; 3], 28.0, &palette());
        let g = Grab::new(&t, at(0.0), true, WIDE);
        assert!((radius(&g.follow(at(5.0))) - 38.0).abs() < 1e-9);
        // Grabbed on the surface, the surface follows the tip.
        let g = Grab::new(&t, at(28.0), true, WIDE);
        assert!((radius(&g.follow(at(42.0))) - 42.0).abs() < 1e-9);
        assert!((radius(&g.follow(at(14.0))) - 14.0).abs() < 1e-9);
        // Grabbed halfway or outside, by the ratio of distances.
        let g = Grab::new(&t, at(14.0), true, WIDE);
        assert!((radius(&g.follow(at(28.0))) - 56.0).abs() < 1e-9);
        let g = Grab::new(&t, at(56.0), true, WIDE);
        assert!((radius(&g.follow(at(112.0))) - 56.0).abs() < 1e-9);
        // Continuous: a small tip motion makes a small change wherever the grab began.
        for from in [0.0, 1e-7, 0.5, 10.0, 14.0, 28.0, 60.0] {
            let g = Grab::new(&t, at(from), true, WIDE);
            let r = radius(&g.follow(at(from + 0.1)));
            assert!((r - 28.0).abs() <= 0.2 + 1e-9, "grab at {from}: r = {r}");
        }
    }

    #[test]
    fn scaling_stays_within_the_size_bounds() {
        let bounds = SizeBounds::for_organ(300.0);
        let mut t = ToolKind::Ellipsoid.make([0.0; 3], 20.0, &palette());
        // Repeated grabs that shrink, then repeated grabs that grow, never leave them.
        for (from, to) in [(30.0, 0.0); 40].into_iter().chain([(0.0, 500.0); 40]) {
            t = Grab::new(&t, at(from), true, bounds).follow(at(to));
            assert!(bounds.contain(extent(&t).unwrap()), "{t:?}");
        }
        let (_, largest) = extent(&t).unwrap();
        assert!(
            (largest - bounds.max).abs() < 1e-9,
            "grows up to the bound: {t:?}"
        );
        // A plane has no size: scale mode leaves it alone.
        let p = ToolKind::Plane.make([0.0; 3], 1.0, &palette());
        assert_eq!(Grab::new(&p, at(3.0), true, bounds).follow(at(90.0)), p);
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (dv(a) - dv(b)).length() < 1e-9
    }

    #[test]
    fn frames_round_trip_for_every_kind() {
        for k in ToolKind::ALL {
            let t = k.make([1.0, 2.0, 3.0], 10.0, &palette());
            let (o, r) = tool_frame(&t);
            let back = with_frame(&t, o, r);
            match (&t, &back) {
                (Tool::Plane { normal: a, .. }, Tool::Plane { normal: b, .. }) => {
                    assert!(close(*a, *b))
                }
                (Tool::Cylinder { a, b, .. }, Tool::Cylinder { a: a2, b: b2, .. }) => {
                    assert!(close(*a, *a2) && close(*b, *b2))
                }
                (Tool::Grid(g), Tool::Grid(h)) => {
                    assert!(close(g.center, h.center) && close(g.normal, h.normal));
                    assert!(g
                        .points
                        .iter()
                        .zip(h.points.iter())
                        .all(|(&p, &q)| close(p, q)));
                }
                _ => assert_eq!(t, back),
            }
        }
    }

    #[test]
    fn grab_move_release_moves_the_tool_by_the_pen_motion() {
        let t = ToolKind::Sphere.make([10.0, 0.0, 0.0], 5.0, &palette());
        let pen0 = (DVec3::new(12.0, 0.0, 0.0), DQuat::IDENTITY);
        let g = Grab::new(&t, pen0, false, WIDE);
        let pen1 = (DVec3::new(22.0, 5.0, -3.0), DQuat::IDENTITY);
        match g.follow(pen1) {
            Tool::Sphere { center, radius } => {
                assert!(close(center, [20.0, 5.0, -3.0]), "{center:?}");
                assert_eq!(radius, 5.0);
            }
            other => panic!("{other:?}"),
        }
        // Rotating the pen a quarter turn about Y swings the plane's normal with it.
        let p = ToolKind::Plane.make([0.0; 3], 1.0, &palette());
        let g = Grab::new(&p, (DVec3::ZERO, DQuat::IDENTITY), false, WIDE);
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
        let t = ToolKind::Cylinder.make([0.0; 3], 4.0, &palette());
        let g = Grab::new(&t, (DVec3::new(0.0, 8.0, 0.0), DQuat::IDENTITY), true, WIDE);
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
        let s = ToolKind::Sphere.make([0.0; 3], 10.0, &palette());
        assert!(hovers(&s, [0.0, 0.0, 0.0]));
        assert!(hovers(&s, [14.0, 0.0, 0.0]));
        assert!(!hovers(&s, [17.0, 0.0, 0.0]));
        let p = ToolKind::Plane.make([0.0; 3], 1.0, &palette());
        assert!(hovers(&p, [5.0, 100.0, 0.0]) && !hovers(&p, [-7.0, 0.0, 0.0]));
    }

    #[test]
    fn a_moved_surface_is_hovered_in_its_files_frame_as_where_it_is_placed() {
        let sphere = TriSurface::geodesic_sphere([1.0, 2.0, 3.0], 8.0, 4);
        let file = SurfaceTool::new("s.obj".into(), Placement::IDENTITY, sphere);
        let q = glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.4, -1.1, 0.7);
        let moved = file.with_placement(Placement {
            translation: [20.0, -5.0, 9.0],
            rotation: [q.x, q.y, q.z, q.w],
            scale: 1.7,
        });
        // One file-frame surface for every placement: moving builds nothing.
        assert!(Arc::ptr_eq(
            &file.source_prepared(),
            &moved.source_prepared()
        ));
        let placed = moved.prepared();
        let tool = Tool::Surface(moved.clone());
        let organ = Aabb {
            min: [-100.0; 3],
            max: [100.0; 3],
        };
        let c = dv(placed.bounds().center());
        let mut hovered = 0;
        for k in 0..400 {
            let t = k as f64 * 0.618_034;
            let dir = DVec3::new(t.sin() * t.cos(), (1.3 * t).cos(), (0.7 * t).sin());
            let p = c + dir.normalize() * (k % 40) as f64 * 0.9;
            let want = placed.distance(p.to_array()) < HOVER_MM
                || (placed.closed && placed.side(p.to_array()) == Sign::Negative);
            assert_eq!(hovers(&tool, p.to_array()), want, "at {p:?}");
            hovered += usize::from(want);
            let b = p + DVec3::new(3.0, -2.0, 1.0) * (k % 7) as f64;
            let meets = !placed.hits(p.to_array(), b.to_array(), None).is_empty()
                || (placed.closed && placed.side(p.to_array()) == Sign::Negative);
            assert_eq!(segment_meets(&tool, p, b, &organ), meets, "{p:?} → {b:?}");
        }
        assert!(
            (100..300).contains(&hovered),
            "{hovered} of 400 points hover"
        );
    }

    #[test]
    fn the_surface_button_places_the_file_or_a_closed_sphere() {
        let at = [10.0, 0.0, 0.0];
        match ToolKind::Surface.make(at, 20.0, &palette()) {
            Tool::Surface(s) => {
                assert_eq!(s.path, GENERATED_SPHERE);
                assert_eq!(s.placement, Placement::IDENTITY);
                assert_eq!(s.source.triangles.len(), 2000);
                assert!(s.source.edge_report().is_closed());
                for &p in s.source.positions.iter() {
                    assert!(((dv(p) - dv(at)).length() - 20.0).abs() < 1e-9, "{p:?}");
                }
            }
            other => panic!("expected a surface, found {other:?}"),
        }
        let file = SurfaceTool::new(
            "segment.stl".into(),
            Placement::IDENTITY,
            TriSurface::geodesic_sphere([1.0, 2.0, 3.0], 5.0, 2),
        );
        let with_file = Palette {
            surface: Some(file.clone()),
            ..palette()
        };
        assert_eq!(
            ToolKind::Surface.make(at, 20.0, &with_file),
            Tool::Surface(file)
        );
    }

    #[test]
    fn the_grid_button_places_a_flat_grid_whose_rim_lies_outside_the_organ() {
        let p = palette();
        let g = match ToolKind::Grid.make([30.0, 50.0, -20.0], 20.0, &p) {
            Tool::Grid(g) => g,
            other => panic!("expected a grid, found {other:?}"),
        };
        assert!(g.is_flat());
        assert_eq!(g.n, GRID_DEFAULT_N);
        // Through the tip, centred on the box's centre projected onto its plane.
        assert_eq!((g.center, g.normal), ([30.0, 0.0, 0.0], [1.0, 0.0, 0.0]));
        let n = g.n;
        let rim = (0..n * n).filter(|k| {
            let (i, j) = (k / n, k % n);
            i == 0 || j == 0 || i == n - 1 || j == n - 1
        });
        let inside_box = |q: [f64; 3]| (0..3).all(|a| q[a].abs() <= 100.0);
        for k in rim {
            assert!(!inside_box(g.points[k]), "rim point {k} {:?}", g.points[k]);
        }
        // The cell and a control point's reach follow from its size.
        let cell = grid_cell(&g);
        assert!((cell - 1.2 * p.organ_box.diagonal() / (n - 1) as f64).abs() < 1e-9);
        assert_eq!(point_reach(&g), HOVER_MM.min(0.3 * cell));
    }
}
