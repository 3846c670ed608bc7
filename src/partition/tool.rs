//! Cutting tools and their vertex classifiers.
//!
//! Convention, the same for every tool: a tool's normals point outward, and
//! **inside = bit 1** of the location code. For a plane, inside is
//! `n·(x − p) < 0`, the side opposite the normal; for a shape (sphere,
//! ellipsoid, capped cylinder) inside is where its signed value is negative.

use super::shape::{self, Shape};
pub use super::surface_tool::{GridTool, Placement, SurfaceTool};
use super::PartitionError;
use crate::geom::predicates::{orient, Sign};
use crate::geom::{add, cross, dot, norm, scale, sub, Aabb, P3};
use serde::{Deserialize, Serialize};

/// A cutting tool as placed by the user.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Tool {
    /// A plane through `point` with outward `normal` (need not be unit length).
    Plane {
        /// A point on the plane.
        point: P3,
        /// Outward normal.
        normal: P3,
    },
    /// A ball.
    Sphere {
        /// Centre.
        center: P3,
        /// Radius (> 0).
        radius: f64,
    },
    /// An ellipsoid with semi-axes `radii` along its local axes, rotated by the
    /// quaternion `rotation` (`[x, y, z, w]`, normalized on use; identity
    /// `[0, 0, 0, 1]`).
    Ellipsoid {
        /// Centre.
        center: P3,
        /// Semi-axis lengths (> 0).
        radii: P3,
        /// Orientation quaternion `[x, y, z, w]` (non-zero).
        rotation: [f64; 4],
    },
    /// A capped cylinder around the axis segment `a → b`.
    Cylinder {
        /// Centre of one cap.
        a: P3,
        /// Centre of the other cap.
        b: P3,
        /// Radius (> 0).
        radius: f64,
    },
    /// A closed or open triangle surface read from a file and placed
    /// (`surface:PATH[@TX,TY,TZ,QX,QY,QZ,QW,S]`).
    Surface(SurfaceTool),
    /// The deformable grid (`grid:PX,PY,PZ,NX,NY,NZ,W,H[,N]`), flat until the
    /// pen bends it.
    Grid(GridTool),
}

/// Largest magnitude of a tool's coordinates and sizes (mesh units; 10⁹ km in
/// millimetres). With mesh coordinates within [`crate::geom::predicates::MAX_COORD`], every
/// value computed from a tool in this range stays finite.
pub const TOOL_MAX: f64 = 1.0e12;
/// Smallest radius or cylinder length a tool may have (mesh units; a nanometre in
/// millimetres).
pub const TOOL_MIN_LENGTH: f64 = 1.0e-6;

/// A number for messages: three decimals, or scientific form when that would hide it.
fn short(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x:.3}")
    }
}

fn count_error(s: &str, kind: &str, want: &str, found: usize) -> PartitionError {
    PartitionError::BadTool {
        tool: s.to_string(),
        msg: format!("{kind} takes {want}, found {found} numbers"),
    }
}

impl Tool {
    /// Parses the CLI forms `plane:PX,PY,PZ,NX,NY,NZ`, `sphere:CX,CY,CZ,R`,
    /// `ellipsoid:CX,CY,CZ,RX,RY,RZ[,QX,QY,QZ,QW]`,
    /// `cylinder:AX,AY,AZ,BX,BY,BZ,R`, `surface:PATH[@TX,TY,TZ,QX,QY,QZ,QW,S]`
    /// (reads the file) and `grid:PX,PY,PZ,NX,NY,NZ,W,H[,N]`.
    pub fn parse(s: &str) -> Result<Tool, PartitionError> {
        let (kind, rest) = s.split_once(':').ok_or_else(|| PartitionError::BadTool {
            tool: s.to_string(),
            msg: "expected KIND:NUMBERS, e.g. plane:0,0,0,0,0,1".into(),
        })?;
        if kind == "surface" {
            let tool = Tool::Surface(SurfaceTool::parse(rest, s)?);
            tool.check()?;
            return Ok(tool);
        }
        let nums: Result<Vec<f64>, _> = rest.split(',').map(|x| x.trim().parse::<f64>()).collect();
        let nums = nums.map_err(|e| PartitionError::BadTool {
            tool: s.to_string(),
            msg: format!("a number could not be read ({e}); expected comma-separated numbers"),
        })?;
        let tool = match kind {
            "plane" => {
                if nums.len() != 6 {
                    return Err(PartitionError::BadTool {
                        tool: s.to_string(),
                        msg: format!(
                            "plane takes 6 numbers PX,PY,PZ,NX,NY,NZ, found {}",
                            nums.len()
                        ),
                    });
                }
                Tool::Plane {
                    point: [nums[0], nums[1], nums[2]],
                    normal: [nums[3], nums[4], nums[5]],
                }
            }
            "sphere" => {
                if nums.len() != 4 {
                    return Err(count_error(s, "sphere", "4 numbers CX,CY,CZ,R", nums.len()));
                }
                Tool::Sphere {
                    center: [nums[0], nums[1], nums[2]],
                    radius: nums[3],
                }
            }
            "ellipsoid" => {
                if nums.len() != 6 && nums.len() != 10 {
                    return Err(count_error(
                        s,
                        "ellipsoid",
                        "6 numbers CX,CY,CZ,RX,RY,RZ or 10 with a quaternion QX,QY,QZ,QW",
                        nums.len(),
                    ));
                }
                Tool::Ellipsoid {
                    center: [nums[0], nums[1], nums[2]],
                    radii: [nums[3], nums[4], nums[5]],
                    rotation: if nums.len() == 10 {
                        [nums[6], nums[7], nums[8], nums[9]]
                    } else {
                        [0.0, 0.0, 0.0, 1.0]
                    },
                }
            }
            "cylinder" => {
                if nums.len() != 7 {
                    return Err(count_error(
                        s,
                        "cylinder",
                        "7 numbers AX,AY,AZ,BX,BY,BZ,R",
                        nums.len(),
                    ));
                }
                Tool::Cylinder {
                    a: [nums[0], nums[1], nums[2]],
                    b: [nums[3], nums[4], nums[5]],
                    radius: nums[6],
                }
            }
            "grid" => Tool::Grid(GridTool::parse(&nums, s)?),
            other => {
                return Err(PartitionError::BadTool {
                    tool: s.to_string(),
                    msg: format!(
                    "unknown tool kind '{other}'; expected plane, sphere, ellipsoid, cylinder, surface or grid"
                ),
                })
            }
        };
        tool.check()?;
        Ok(tool)
    }

    /// Parses operation strings in order (the command line's `--op`s, a pose file's
    /// `ops`); the first that does not parse is the error.
    pub fn parse_all(ops: &[String]) -> Result<Vec<Tool>, PartitionError> {
        ops.iter().map(|s| Tool::parse(s)).collect()
    }

    /// The CLI form (`sphere:CX,CY,CZ,R`, …) with every number written exactly
    /// (shortest round-trip form): [`Tool::parse`] gives back the same tool.
    pub fn cli_string(&self) -> String {
        let join = |xs: &[f64]| {
            xs.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        match self {
            Tool::Plane { point, normal } => {
                format!("plane:{}", join(&[point.as_slice(), normal].concat()))
            }
            Tool::Sphere { center, radius } => {
                format!("sphere:{}", join(&[center.as_slice(), &[*radius]].concat()))
            }
            Tool::Ellipsoid {
                center,
                radii,
                rotation,
            } => format!(
                "ellipsoid:{}",
                join(&[center.as_slice(), radii, rotation].concat())
            ),
            Tool::Cylinder { a, b, radius } => {
                format!("cylinder:{}", join(&[a.as_slice(), b, &[*radius]].concat()))
            }
            Tool::Surface(t) => t.cli_string(),
            Tool::Grid(g) => g.cli_string(),
        }
    }

    /// Short human-readable description.
    pub fn describe(&self) -> String {
        let v = |p: &[f64]| p.iter().map(|&x| short(x)).collect::<Vec<_>>().join(", ");
        match self {
            Tool::Plane { point, normal } => {
                format!("plane through ({}) normal ({})", v(point), v(normal))
            }
            Tool::Sphere { center, radius } => {
                format!("sphere centre ({}) radius {}", v(center), short(*radius))
            }
            Tool::Ellipsoid {
                center,
                radii,
                rotation,
            } => format!(
                "ellipsoid centre ({}) radii ({}) rotation ({})",
                v(center),
                v(radii),
                v(rotation)
            ),
            Tool::Cylinder { a, b, radius } => {
                format!("cylinder ({}) → ({}) radius {}", v(a), v(b), short(*radius))
            }
            Tool::Surface(t) => format!(
                "surface {} ({} triangles) at ({}) scale {}",
                t.path,
                t.source.triangles.len(),
                v(&t.placement.translation),
                short(t.placement.scale)
            ),
            Tool::Grid(g) => format!(
                "{} {}×{} grid centre ({}) normal ({}) {} × {}",
                if g.is_flat() { "flat" } else { "bent" },
                g.n,
                g.n,
                v(&g.center),
                v(&g.normal),
                short(g.width),
                short(g.height)
            ),
        }
    }

    /// The prepared triangle surface of a surface or grid tool (`None` for the
    /// others), built once per tool value.
    pub fn surface(&self) -> Option<std::sync::Arc<super::surface::ToolSurface>> {
        match self {
            Tool::Plane { .. }
            | Tool::Sphere { .. }
            | Tool::Ellipsoid { .. }
            | Tool::Cylinder { .. } => None,
            Tool::Surface(t) => Some(t.prepared()),
            Tool::Grid(g) => Some(g.prepared()),
        }
    }

    /// Lets go of a surface or grid tool's prepared surface (nothing for the
    /// others): the value stays, the BVH is rebuilt on next use.
    pub fn forget_prepared(&mut self) {
        match self {
            Tool::Plane { .. }
            | Tool::Sphere { .. }
            | Tool::Ellipsoid { .. }
            | Tool::Cylinder { .. } => {}
            Tool::Surface(t) => t.forget_prepared(),
            Tool::Grid(g) => g.forget_prepared(),
        }
    }

    /// [`Tool::inside_test`] for many points at once (a surface or grid tool
    /// answers whole boxes of consecutive points where it can: the same answers).
    pub fn inside_all(&self, points: &[P3]) -> Vec<bool> {
        use rayon::prelude::*;
        match self {
            Tool::Surface(_) | Tool::Grid(_) => {
                let s = self
                    .surface()
                    .expect("a surface or grid tool has a surface");
                s.sides(points)
                    .into_iter()
                    .map(|x| x == Sign::Negative)
                    .collect()
            }
            Tool::Plane { .. }
            | Tool::Sphere { .. }
            | Tool::Ellipsoid { .. }
            | Tool::Cylinder { .. } => {
                let test = self.inside_test();
                points.par_iter().map(|&x| test(x)).collect()
            }
        }
    }

    /// A floating-point inside test for arbitrary points (not mesh vertices:
    /// a point on a cut may fall either way): inside a shape or surface, or on
    /// the side of a plane opposite its normal.
    pub fn inside_test(&self) -> Box<dyn Fn(P3) -> bool + Sync + Send> {
        match self {
            Tool::Plane { point, normal } => {
                let (point, normal) = (*point, *normal);
                Box::new(move |x| dot(normal, sub(x, point)) < 0.0)
            }
            Tool::Sphere { .. } | Tool::Ellipsoid { .. } | Tool::Cylinder { .. } => {
                let shape = self
                    .shape()
                    .expect("a sphere, ellipsoid or cylinder is a shape");
                Box::new(move |x| shape.value(x) < 0.0)
            }
            Tool::Surface(_) | Tool::Grid(_) => {
                let s = self
                    .surface()
                    .expect("a surface or grid tool has a surface");
                Box::new(move |x| s.side(x) == Sign::Negative)
            }
        }
    }

    /// The analytic shape of a shape tool (`None` for a plane or a surface).
    pub fn shape(&self) -> Option<Box<dyn Shape>> {
        match self {
            Tool::Plane { .. } | Tool::Surface(_) | Tool::Grid(_) => None,
            Tool::Sphere { center, radius } => Some(Box::new(shape::Sphere {
                center: *center,
                radius: *radius,
            })),
            Tool::Ellipsoid {
                center,
                radii,
                rotation,
            } => Some(Box::new(shape::Ellipsoid::new(*center, *radii, *rotation))),
            Tool::Cylinder { a, b, radius } => {
                Some(Box::new(shape::Cylinder::new(*a, *b, *radius)))
            }
        }
    }

    /// Rejects parameters outside each tool's domain (see [`TOOL_MAX`] and
    /// [`TOOL_MIN_LENGTH`]): NaN or infinity, coordinates beyond ±[`TOOL_MAX`], and
    /// lengths (radii, a cylinder's axis, the length of a plane's normal and of an
    /// ellipsoid's quaternion) outside [[`TOOL_MIN_LENGTH`], [`TOOL_MAX`]], measured
    /// without underflow. Within the domain every value the partitioner computes from
    /// the tool and a mesh point stays finite, and every normalisation downstream (in
    /// f64 or f32) divides by a length that is not an underflowed zero.
    pub fn check(&self) -> Result<(), PartitionError> {
        match self {
            Tool::Plane { point, normal } => {
                self.coordinates(&[*point, *normal])?;
                let l = crate::geom::length(*normal);
                if l == 0.0 {
                    return Err(
                        self.bad("plane normal has zero length; give a non-zero direction".into())
                    );
                }
                self.lengths("plane normal length", &[l])
            }
            Tool::Sphere { center, radius } => {
                self.coordinates(&[*center, [*radius; 3]])?;
                self.lengths("sphere radius", &[*radius])
            }
            Tool::Ellipsoid {
                center,
                radii,
                rotation,
            } => {
                self.coordinates(&[
                    *center,
                    *radii,
                    [rotation[0], rotation[1], rotation[2]],
                    [rotation[3]; 3],
                ])?;
                self.lengths("ellipsoid radii", radii)?;
                let m = rotation.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                if m == 0.0 {
                    return Err(self.bad(
                        "ellipsoid rotation quaternion has zero length; give a unit quaternion x,y,z,w (identity 0,0,0,1)"
                            .into(),
                    ));
                }
                let l = m * rotation
                    .iter()
                    .map(|x| (x / m) * (x / m))
                    .sum::<f64>()
                    .sqrt();
                self.lengths("ellipsoid rotation quaternion length", &[l])
            }
            Tool::Cylinder { a, b, radius } => {
                self.coordinates(&[*a, *b, [*radius; 3]])?;
                self.lengths("cylinder radius", &[*radius])?;
                let l = crate::geom::length(sub(*b, *a));
                if l == 0.0 {
                    return Err(self.bad(
                        "cylinder axis has zero length; the two cap centres must differ".into(),
                    ));
                }
                self.lengths("cylinder axis length", &[l])
            }
            Tool::Surface(t) => {
                let (nums, scale) = t.check_numbers();
                self.coordinates(&nums)?;
                self.lengths("surface scale", &[scale])?;
                let q = t.placement.rotation;
                if q.iter().all(|&x| x == 0.0) {
                    return Err(self.bad(
                        "surface rotation quaternion has zero length; give a unit quaternion x,y,z,w (identity 0,0,0,1)".into(),
                    ));
                }
                self.coordinates(&t.placed().positions)?;
                self.triangles_present(t.source.triangles.len())
            }
            Tool::Grid(g) => {
                self.coordinates(&g.check_numbers())?;
                if !(2..=super::surface_tool::GRID_MAX_N).contains(&g.n) {
                    return Err(self.bad(format!(
                        "a grid has 2 to {} control points per side, found {}",
                        super::surface_tool::GRID_MAX_N,
                        g.n
                    )));
                }
                if g.points.len() != g.n * g.n {
                    return Err(self.bad(format!(
                        "a {0}×{0} grid needs {1} control points, found {2}",
                        g.n,
                        g.n * g.n,
                        g.points.len()
                    )));
                }
                let l = g.normal_length();
                if l == 0.0 {
                    return Err(
                        self.bad("grid normal has zero length; give a non-zero direction".into())
                    );
                }
                self.lengths("grid normal length", &[l])?;
                self.lengths("grid width and height", &[g.width, g.height])
            }
        }
    }

    fn triangles_present(&self, n: usize) -> Result<(), PartitionError> {
        if n == 0 {
            return Err(self.bad("the surface has no triangles".into()));
        }
        Ok(())
    }

    fn bad(&self, msg: String) -> PartitionError {
        PartitionError::BadTool {
            tool: self.describe(),
            msg,
        }
    }

    fn coordinates(&self, pts: &[P3]) -> Result<(), PartitionError> {
        self.finite(pts)?;
        match pts.iter().flatten().find(|x| x.abs() > TOOL_MAX) {
            Some(x) => Err(self.bad(format!(
                "parameter {x:e} is out of range: tool coordinates and sizes lie within ±{TOOL_MAX:e}"
            ))),
            None => Ok(()),
        }
    }

    fn lengths(&self, what: &str, xs: &[f64]) -> Result<(), PartitionError> {
        self.positive(what, xs)?;
        match xs.iter().find(|&&x| x < TOOL_MIN_LENGTH) {
            Some(x) => Err(self.bad(format!(
                "{what} {x:e} is below the smallest supported length {TOOL_MIN_LENGTH:e}"
            ))),
            None => Ok(()),
        }
    }

    fn finite(&self, pts: &[P3]) -> Result<(), PartitionError> {
        if pts.iter().flatten().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(PartitionError::BadTool {
                tool: self.describe(),
                msg: "every parameter must be a finite number (no NaN or infinity)".into(),
            })
        }
    }

    fn positive(&self, what: &str, xs: &[f64]) -> Result<(), PartitionError> {
        if xs.iter().all(|&x| x > 0.0 && x.is_normal()) {
            Ok(())
        } else {
            Err(PartitionError::BadTool {
                tool: self.describe(),
                msg: format!("{what} must be positive, found {xs:?}"),
            })
        }
    }
}

/// One value per vertex and one crossing per edge, for one tool.
pub trait Classifier: Sync {
    /// Side of a point: positive outside, negative inside, zero on the tool.
    /// Must be exact (or a single stored value per vertex): neighbours share it.
    fn sign(&self, p: P3) -> Sign;
    /// Parameter in `[0, 1]` along `a → b` of the crossing, for an edge whose ends
    /// have opposite signs.
    fn crossing(&self, a: P3, b: P3) -> f64;
    /// Side of a tet all of whose vertices lie on the tool (rare: snapped slivers).
    fn side_of_flat(&self, centroid: P3) -> Sign;
    /// Whether node snapping may put vertex `p` on the tool (a shape allows it
    /// only within its deviation tolerance). Default: always.
    fn may_snap(&self, _p: P3) -> bool {
        true
    }
    /// `Some(s)` when [`Classifier::sign`] is certainly `s` (nonzero) at every
    /// point of the box; `None` when unknown. Default: unknown.
    fn box_sign(&self, _b: &Aabb) -> Option<Sign> {
        None
    }
    /// Whether snapping some of the vertices `picks` (bit `i`: local vertex
    /// `i`) of the straddling tet `tet` with corners `p` would put the cut
    /// farther from the tool than its tolerance; node snapping then leaves
    /// those vertices alone. Default: never (a plane's cut is exact).
    fn snap_breaks(&self, _tet: [u32; 4], _p: &[P3; 4], _picks: u8) -> bool {
        false
    }
    /// Whether [`Classifier::snap_breaks`] can ever be true (else the cut
    /// skips the test).
    fn may_break_on_snap(&self) -> bool {
        false
    }
    /// Children with a volume at or below this × their longest edge cubed are
    /// snapped away when a few more snaps can (0: only non-positive ones).
    fn flat_child_rel(&self) -> f64 {
        0.0
    }
}

/// Classifier of an analytic shape: the sign of its value per vertex, and the
/// single crossing of an edge from the exact line–shape interval.
pub struct ShapeClassifier<'a> {
    /// The shape.
    pub shape: &'a dyn Shape,
    /// The deviation the cut must keep to near each point; refinement has made
    /// the cut without snapping keep to it, and node snapping keeps to half of it.
    pub deviation: ShapeDeviation,
}

/// The deviation a shape's cut keeps to near a point:
/// `Tolerances::shape_deviation` at the shape's local radius of curvature, less
/// what an offset of the shape (the volume-bias correction) has already used.
#[derive(Clone, Copy, Debug)]
pub struct ShapeDeviation {
    /// The partition's tolerances.
    pub tolerances: crate::geom::Tolerances,
    /// The mesh's bounding-box diagonal.
    pub diag: f64,
    /// Part of the tolerance already taken (the offset's magnitude).
    pub used: f64,
}

impl ShapeDeviation {
    /// The deviation allowed near `p`.
    pub fn at(&self, shape: &dyn Shape, p: P3) -> f64 {
        let dev = self
            .tolerances
            .shape_deviation(self.diag, shape.deviation_scale(p));
        (dev - self.used).max(0.0)
    }
}

impl Classifier for ShapeClassifier<'_> {
    #[inline]
    fn sign(&self, p: P3) -> Sign {
        Sign::of(self.shape.value(p))
    }
    fn crossing(&self, a: P3, b: P3) -> f64 {
        shape::edge_crossing(self.shape, a, b, self.shape.value(a))
    }
    fn side_of_flat(&self, c: P3) -> Sign {
        let s = Sign::of(self.shape.value(c));
        if s == Sign::Zero {
            Sign::Negative
        } else {
            s
        }
    }
    fn may_snap(&self, p: P3) -> bool {
        self.shape.reach(p) <= 0.5 * self.deviation.at(self.shape, p)
    }
    /// A box the boundary stays clear of lies on the side of its centre.
    fn box_sign(&self, b: &Aabb) -> Option<Sign> {
        shape::value_if_clear(self.shape, b, 0.0)
            .map(Sign::of)
            .filter(|&s| s != Sign::Zero)
    }
    fn snap_breaks(&self, tet: [u32; 4], p: &[P3; 4], picks: u8) -> bool {
        let c = [0, 1, 2].map(|a| (p[0][a] + p[1][a] + p[2][a] + p[3][a]) * 0.25);
        let dev = self.deviation.at(self.shape, c);
        super::refine::snapping_deviates(self.shape, tet, p, picks, dev)
    }
    fn may_break_on_snap(&self) -> bool {
        true
    }
}

/// Exact plane classifier: `orient3d` against three points on the plane, computed
/// once from point and normal.
#[derive(Clone, Debug)]
pub struct PlaneClassifier {
    p: [P3; 3],
    n: P3,
    point: P3,
}

impl PlaneClassifier {
    /// Builds the three defining points at distance `scale_len` from `point`.
    pub fn new(point: P3, normal: P3, scale_len: f64) -> PlaneClassifier {
        let n = crate::geom::unit(normal).expect("a checked plane has a non-zero normal");
        let u = cross(n, crate::geom::least_aligned_axis(n));
        let u = scale(u, 1.0 / norm(u));
        let v = cross(n, u);
        let l = scale_len.max(1.0);
        let (p1, p2) = (add(point, scale(u, l)), add(point, scale(v, l)));
        // u × v = n × ... choose order so that orient(p0, p1, p2, point + n) > 0.
        let mut p = [point, p1, p2];
        if orient(p[0], p[1], p[2], add(point, scale(n, l))) == Sign::Negative {
            p.swap(1, 2);
        }
        PlaneClassifier { p, n, point }
    }
}

impl Classifier for PlaneClassifier {
    #[inline]
    fn sign(&self, x: P3) -> Sign {
        orient(self.p[0], self.p[1], self.p[2], x)
    }

    #[inline]
    fn crossing(&self, a: P3, b: P3) -> f64 {
        let da = dot(self.n, sub(a, self.point));
        let db = dot(self.n, sub(b, self.point));
        let d = da - db;
        if d == 0.0 {
            return 0.5;
        }
        (da / d).clamp(0.0, 1.0)
    }

    fn side_of_flat(&self, c: P3) -> Sign {
        Sign::of(dot(self.n, sub(c, self.point)))
    }
    /// Exact: `orient` is affine in the point, so over a box it takes its
    /// extremes at the corners.
    fn box_sign(&self, b: &Aabb) -> Option<Sign> {
        if b.is_empty() {
            return None; // a run with no tets (past the end of a short chunk)
        }
        let (lo, hi) = (b.min, b.max);
        let corner = |k: usize| [0, 1, 2].map(|a| if k >> a & 1 == 1 { hi[a] } else { lo[a] });
        let s = self.sign(corner(0));
        ((1..8).all(|k| self.sign(corner(k)) == s) && s != Sign::Zero).then_some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(s: &str) -> String {
        Tool::parse(s).expect_err(s).to_string()
    }

    #[test]
    fn each_tool_states_its_domain() {
        // Overflowing values: refused by range, not called inside or "not finite".
        let e = refused("ellipsoid:0,0,0,50,50,1e-100");
        assert!(
            e.contains("below the smallest supported length 1e-6"),
            "{e}"
        );
        let e = refused("sphere:0,0,0,1e200");
        assert!(e.contains("out of range") && e.contains("1e12"), "{e}");
        let e = refused("cylinder:0,0,0,0,0,1e-300,5");
        assert!(
            e.contains("axis length") && e.contains("below the smallest supported length"),
            "{e}"
        );
        let e = refused("sphere:1e13,0,0,1");
        assert!(e.contains("out of range"), "{e}");
        let e = refused("sphere:0,0,0,NaN");
        assert!(e.contains("finite"), "{e}");
        // A tiny normal or quaternion: its length is measured without underflow and
        // refused by the limit, not called zero.
        let e = refused("plane:0,0,0,1e-300,0,0");
        assert!(e.contains("plane normal length 1e-300 is below"), "{e}");
        let e = refused("ellipsoid:0,0,0,10,10,10,1e-200,0,0,0");
        assert!(e.contains("quaternion length 1e-200 is below"), "{e}");
        assert!(refused("plane:0,0,0,0,0,0").contains("zero length"));
        let p = Tool::parse("plane:0,0,0,1e-6,0,0").unwrap();
        let c = match &p {
            Tool::Plane { point, normal } => PlaneClassifier::new(*point, *normal, 1.0),
            other => panic!("{other:?}"),
        };
        assert_eq!(c.sign([1.0, 0.0, 0.0]), Sign::Positive);
        assert_eq!(c.sign([-1.0, 5.0, 0.0]), Sign::Negative);
        // The edges of the domain are accepted.
        for ok in [
            "sphere:0,0,0,1e-6",
            "sphere:1e12,0,0,1e12",
            "ellipsoid:0,0,0,1e-6,1e12,1",
            "cylinder:0,0,0,0,0,1e-6,1",
        ] {
            Tool::parse(ok).expect(ok);
        }
    }

    #[test]
    fn values_stay_finite_across_the_domain() {
        let far = [1.0e100, -1.0e100, 1.0e100];
        for s in [
            "ellipsoid:0,0,0,1e-6,1e12,1e-6,0.3,0.1,0.2,0.9",
            "ellipsoid:0,0,0,1,2,3,1e-6,0,0,0",
            "sphere:1e12,1e12,1e12,1e-6",
            "cylinder:0,0,0,1e-6,0,0,1e12",
        ] {
            let shape = Tool::parse(s).unwrap().shape().unwrap();
            for p in [far, [0.0; 3], [1e-7, 0.0, 0.0]] {
                let v = shape.value(p);
                assert!(v.is_finite(), "{s} at {p:?}: {v}");
            }
        }
    }
}
