//! The two triangle-surface tools as the user gives them: a surface file
//! placed by a rigid transform and scale ([`SurfaceTool`], `surface:PATH@…`),
//! and the deformable grid ([`GridTool`], `grid:…`), an N×N sheet of control
//! points the pen bends. Both cut through [`ToolSurface`]; the prepared surface
//! is built once per tool value and shared by its clones.
//!
//! A plan embeds the triangles (file frame) with their hash, so a plan opens
//! the same tool even when the file has moved or changed. A bent grid's
//! triangles are written as OBJ ([`GridTool::write_obj`]) with every coordinate
//! in shortest round-trip form: `surface:THAT.obj` cuts bit-identically.

use super::surface::ToolSurface;
use super::PartitionError;
use crate::geom::surface::TriSurface;
use crate::geom::{add, cross, dot, norm, scale, sub, unit, P3};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, OnceLock};

/// Most control points along a grid side.
pub const GRID_MAX_N: usize = 256;
/// Default control points along a grid side.
pub const GRID_DEFAULT_N: usize = 32;

/// `organ_from_file`: `x ↦ translation + rotation · (scale · x)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// Translation (mesh units).
    pub translation: P3,
    /// Rotation quaternion `[x, y, z, w]` (normalized on use).
    pub rotation: [f64; 4],
    /// Uniform scale (> 0).
    pub scale: f64,
}

impl Placement {
    /// The identity (applied as an exact no-op).
    pub const IDENTITY: Placement = Placement {
        translation: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
        scale: 1.0,
    };

    /// The point in the organ's frame.
    pub fn apply(&self, x: P3) -> P3 {
        if *self == Placement::IDENTITY {
            return x;
        }
        let r = super::shape::quat_matrix(self.rotation);
        let s = scale(x, self.scale);
        add(self.translation, [0, 1, 2].map(|i| dot(r[i], s)))
    }

    /// The point of the organ's frame in the file's frame (the inverse of
    /// [`Placement::apply`], up to rounding).
    pub fn unapply(&self, x: P3) -> P3 {
        if *self == Placement::IDENTITY {
            return x;
        }
        let r = super::shape::quat_matrix(self.rotation);
        let v = sub(x, self.translation);
        let back = [0, 1, 2].map(|j| r[0][j] * v[0] + r[1][j] * v[1] + r[2][j] * v[2]);
        scale(back, 1.0 / self.scale)
    }

    fn numbers(&self) -> [f64; 8] {
        let (t, q) = (self.translation, self.rotation);
        [t[0], t[1], t[2], q[0], q[1], q[2], q[3], self.scale]
    }
}

/// A prepared surface, built on first use and shared by clones.
#[derive(Clone, Default)]
struct Prepared(Arc<OnceLock<Arc<ToolSurface>>>);

/// A cache, not part of the tool's value: its `Debug` (which `state_hash`
/// reads) does not depend on whether it was built.
impl std::fmt::Debug for Prepared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Prepared")
    }
}

impl Prepared {
    /// Drops this tool's hold on the built surface (other clones keep theirs).
    fn forget(&mut self) {
        *self = Prepared::default();
    }

    fn get(&self, make: impl FnOnce() -> TriSurface) -> Arc<ToolSurface> {
        self.0
            .get_or_init(|| Arc::new(ToolSurface::new(&make())))
            .clone()
    }
}

/// The triangles as a plan embeds them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmbeddedSurface {
    /// Vertex positions (file frame).
    pub positions: Vec<P3>,
    /// Triangles (vertex indices, counter-clockwise seen from outside).
    pub triangles: Vec<[u32; 3]>,
}

/// A closed or open surface read from a file, placed in the organ's frame.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "SurfaceOnDisk", into = "SurfaceOnDisk")]
pub struct SurfaceTool {
    /// The file as given.
    pub path: String,
    /// Where the file's frame sits in the organ's.
    pub placement: Placement,
    /// The triangles as read (file frame).
    pub source: Arc<TriSurface>,
    prepared: Prepared,
    /// The triangles as read, prepared: shared by every placement of this file.
    source_prepared: Prepared,
}

impl PartialEq for SurfaceTool {
    fn eq(&self, o: &SurfaceTool) -> bool {
        self.path == o.path && self.placement == o.placement && self.source == o.source
    }
}

/// [`SurfaceTool`] as a plan stores it.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SurfaceOnDisk {
    path: String,
    placement: Placement,
    /// FNV-1a of the embedded triangles (checked on load).
    hash: String,
    surface: EmbeddedSurface,
}

impl From<SurfaceTool> for SurfaceOnDisk {
    fn from(t: SurfaceTool) -> SurfaceOnDisk {
        SurfaceOnDisk {
            path: t.path.clone(),
            placement: t.placement,
            hash: surface_hash(&t.source),
            surface: EmbeddedSurface {
                positions: t.source.positions.clone(),
                triangles: t.source.triangles.clone(),
            },
        }
    }
}

impl TryFrom<SurfaceOnDisk> for SurfaceTool {
    type Error = String;
    fn try_from(d: SurfaceOnDisk) -> Result<SurfaceTool, String> {
        let source = TriSurface {
            positions: d.surface.positions,
            triangles: d.surface.triangles,
        };
        let n = source.positions.len();
        if let Some((i, t)) = source
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&v| v as usize >= n))
        {
            return Err(format!(
                "surface {}: triangle {i} {t:?} names a vertex beyond the {n} given",
                d.path
            ));
        }
        let hash = surface_hash(&source);
        if hash != d.hash {
            return Err(format!(
                "surface {}: the embedded triangles hash to {hash}, the plan says {}",
                d.path, d.hash
            ));
        }
        Ok(SurfaceTool::new(d.path, d.placement, source))
    }
}

/// FNV-1a (64 bit) of a surface's coordinates and indices, as hex.
pub fn surface_hash(s: &TriSurface) -> String {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    };
    for p in &s.positions {
        for x in p {
            eat(&x.to_bits().to_le_bytes());
        }
    }
    for t in &s.triangles {
        for v in t {
            eat(&v.to_le_bytes());
        }
    }
    format!("{h:016x}")
}

impl SurfaceTool {
    /// A tool from triangles in the file's frame.
    pub fn new(path: String, placement: Placement, source: TriSurface) -> SurfaceTool {
        SurfaceTool {
            path,
            placement,
            source: Arc::new(source),
            prepared: Prepared::default(),
            source_prepared: Prepared::default(),
        }
    }

    /// Parses `PATH[@TX,TY,TZ,QX,QY,QZ,QW,S]` and reads the file.
    pub fn parse(spec: &str, whole: &str) -> Result<SurfaceTool, PartitionError> {
        let bad = |msg: String| PartitionError::BadTool {
            tool: whole.to_string(),
            msg,
        };
        let (path, placement) = match spec.rsplit_once('@') {
            Some((path, nums)) => {
                let v: Result<Vec<f64>, _> = nums.split(',').map(|x| x.trim().parse()).collect();
                let v = v.map_err(|e| {
                    bad(format!(
                        "the placement after '@' could not be read ({e}); expected TX,TY,TZ,QX,QY,QZ,QW,S"
                    ))
                })?;
                if v.len() != 8 {
                    return Err(bad(format!(
                        "the placement takes 8 numbers TX,TY,TZ,QX,QY,QZ,QW,S, found {}",
                        v.len()
                    )));
                }
                let placement = Placement {
                    translation: [v[0], v[1], v[2]],
                    rotation: [v[3], v[4], v[5], v[6]],
                    scale: v[7],
                };
                (path, placement)
            }
            None => (spec, Placement::IDENTITY),
        };
        if path.is_empty() {
            return Err(bad("expected surface:PATH[@TX,TY,TZ,QX,QY,QZ,QW,S]".into()));
        }
        let source = crate::mesh::io::read_surface(std::path::Path::new(path))
            .map_err(|e| bad(format!("could not read the surface: {e}")))?;
        Ok(SurfaceTool::new(path.to_string(), placement, source))
    }

    /// The CLI form (numbers in shortest round-trip form).
    pub fn cli_string(&self) -> String {
        if self.placement == Placement::IDENTITY {
            return format!("surface:{}", self.path);
        }
        let nums: Vec<String> = self
            .placement
            .numbers()
            .iter()
            .map(|x| format!("{x:?}"))
            .collect();
        format!("surface:{}@{}", self.path, nums.join(","))
    }

    /// The triangles in the organ's frame.
    pub fn placed(&self) -> TriSurface {
        TriSurface {
            positions: self
                .source
                .positions
                .iter()
                .map(|&x| self.placement.apply(x))
                .collect(),
            triangles: self.source.triangles.clone(),
        }
    }

    /// The prepared surface (built once).
    pub fn prepared(&self) -> Arc<ToolSurface> {
        self.prepared.get(|| self.placed())
    }

    /// The file's triangles prepared in the file's frame, built once per file and
    /// kept by every placement of it: the pen's tests map their points into the
    /// file's frame ([`Placement::unapply`]) rather than build the placed surface
    /// on the frame thread each time the surface moves.
    pub fn source_prepared(&self) -> Arc<ToolSurface> {
        self.source_prepared.get(|| (*self.source).clone())
    }

    /// Lets go of the prepared surface (rebuilt on next use): what an undo step
    /// keeps is the tool's value, not its BVH.
    pub fn forget_prepared(&mut self) {
        self.prepared.forget();
    }

    /// The same file moved: `placement` replaced.
    pub fn with_placement(&self, placement: Placement) -> SurfaceTool {
        SurfaceTool {
            path: self.path.clone(),
            placement,
            source: self.source.clone(),
            prepared: Prepared::default(),
            source_prepared: self.source_prepared.clone(),
        }
    }

    /// The numbers to check for range, and the scale.
    pub(crate) fn check_numbers(&self) -> ([P3; 3], f64) {
        let q = self.placement.rotation;
        (
            [self.placement.translation, [q[0], q[1], q[2]], [q[3]; 3]],
            self.placement.scale,
        )
    }
}

/// The deformable grid: `n × n` control points, row-major, spanning `width ×
/// height` around `center` in the plane with outward `normal` until bent.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "GridOnDisk", into = "GridOnDisk")]
pub struct GridTool {
    /// Centre of the flat grid.
    pub center: P3,
    /// Outward normal of the flat grid (inside: the side opposite it).
    pub normal: P3,
    /// Extent along the grid's first axis (mesh units).
    pub width: f64,
    /// Extent along the second axis.
    pub height: f64,
    /// Control points per side (2 ..= [`GRID_MAX_N`]).
    pub n: usize,
    /// Control points, row-major (`points[i * n + j]`, row `i` along the second
    /// axis), in the organ's frame.
    pub points: Arc<Vec<P3>>,
    prepared: Prepared,
}

impl PartialEq for GridTool {
    fn eq(&self, o: &GridTool) -> bool {
        self.center == o.center
            && self.normal == o.normal
            && self.width == o.width
            && self.height == o.height
            && self.n == o.n
            && self.points == o.points
    }
}

/// [`GridTool`] as a plan stores it.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridOnDisk {
    center: P3,
    normal: P3,
    width: f64,
    height: f64,
    n: usize,
    /// Control points; absent for a flat grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    points: Option<Vec<P3>>,
}

impl From<GridTool> for GridOnDisk {
    fn from(g: GridTool) -> GridOnDisk {
        let flat = g.is_flat();
        GridOnDisk {
            center: g.center,
            normal: g.normal,
            width: g.width,
            height: g.height,
            n: g.n,
            points: (!flat).then(|| (*g.points).clone()),
        }
    }
}

impl TryFrom<GridOnDisk> for GridTool {
    type Error = String;
    fn try_from(d: GridOnDisk) -> Result<GridTool, String> {
        if !(2..=GRID_MAX_N).contains(&d.n) {
            return Err(format!(
                "grid has {} control points per side; expected 2 to {GRID_MAX_N}",
                d.n
            ));
        }
        if unit(d.normal).is_none() {
            return Err("grid normal has zero length".into());
        }
        let mut g = GridTool::flat(d.center, d.normal, d.width, d.height, d.n);
        if let Some(p) = d.points {
            if p.len() != d.n * d.n {
                return Err(format!(
                    "grid of {0}×{0} holds {1} control points; expected {2}",
                    d.n,
                    p.len(),
                    d.n * d.n
                ));
            }
            g = g.with_points(p);
        }
        Ok(g)
    }
}

/// Unit axes `(u, v)` of a plane with normal `n`, with `u × v = n̂`.
pub fn plane_axes(n: P3) -> (P3, P3) {
    let n = unit(n).unwrap_or([0.0, 0.0, 1.0]);
    let u = cross(crate::geom::least_aligned_axis(n), n);
    let u = scale(u, 1.0 / norm(u));
    (u, cross(n, u))
}

impl GridTool {
    /// The flat grid (`n` need not be checked yet: [`super::Tool::check`] does).
    pub fn flat(center: P3, normal: P3, width: f64, height: f64, n: usize) -> GridTool {
        let (u, v) = plane_axes(normal);
        let m = n.max(2);
        let points = (0..m * m)
            .map(|k| {
                let (i, j) = (k / m, k % m);
                let s = (j as f64 / (m - 1) as f64 - 0.5) * width;
                let t = (i as f64 / (m - 1) as f64 - 0.5) * height;
                add(center, add(scale(u, s), scale(v, t)))
            })
            .collect();
        GridTool {
            center,
            normal,
            width,
            height,
            n,
            points: Arc::new(points),
            prepared: Prepared::default(),
        }
    }

    /// The same grid with other control points (`n × n` of them).
    pub fn with_points(&self, points: Vec<P3>) -> GridTool {
        GridTool {
            points: Arc::new(points),
            prepared: Prepared::default(),
            ..self.clone()
        }
    }

    /// Parses `PX,PY,PZ,NX,NY,NZ,W,H[,N]`.
    pub fn parse(nums: &[f64], whole: &str) -> Result<GridTool, PartitionError> {
        if nums.len() != 8 && nums.len() != 9 {
            return Err(PartitionError::BadTool {
                tool: whole.to_string(),
                msg: format!(
                    "grid takes 8 numbers PX,PY,PZ,NX,NY,NZ,W,H or 9 with N control points per side, found {}",
                    nums.len()
                ),
            });
        }
        let n = match nums.get(8) {
            None => GRID_DEFAULT_N,
            Some(&x) if x.fract() == 0.0 && (2.0..=GRID_MAX_N as f64).contains(&x) => x as usize,
            Some(x) => {
                return Err(PartitionError::BadTool {
                    tool: whole.to_string(),
                    msg: format!("grid N must be a whole number from 2 to {GRID_MAX_N}, found {x}"),
                })
            }
        };
        Ok(GridTool::flat(
            [nums[0], nums[1], nums[2]],
            [nums[3], nums[4], nums[5]],
            nums[6],
            nums[7],
            n,
        ))
    }

    /// Whether the control points are the flat grid's.
    pub fn is_flat(&self) -> bool {
        let f = GridTool::flat(self.center, self.normal, self.width, self.height, self.n);
        f.points == self.points
    }

    /// The CLI form of the flat grid (a bent grid has none: see
    /// [`GridTool::write_obj`]).
    pub fn cli_string(&self) -> String {
        let c = self.center;
        let nn = self.normal;
        let v = [
            c[0],
            c[1],
            c[2],
            nn[0],
            nn[1],
            nn[2],
            self.width,
            self.height,
            self.n as f64,
        ];
        let s: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!("grid:{}", s.join(","))
    }

    /// The grid's triangles: two per cell, normals along the grid's normal.
    pub fn surface(&self) -> TriSurface {
        let n = self.n as u32;
        let mut triangles = Vec::with_capacity(2 * (self.n - 1) * (self.n - 1));
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let a = i * n + j;
                let (b, c, d) = (a + 1, a + n + 1, a + n);
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
            }
        }
        TriSurface {
            positions: (*self.points).clone(),
            triangles,
        }
    }

    /// The prepared surface (built once).
    pub fn prepared(&self) -> Arc<ToolSurface> {
        self.prepared.get(|| self.surface())
    }

    /// Lets go of the prepared surface (rebuilt on next use): what an undo step
    /// keeps is the tool's value, not its BVH.
    pub fn forget_prepared(&mut self) {
        self.prepared.forget();
    }

    /// Writes the grid's triangles as OBJ (exact coordinates), so that
    /// `surface:PATH` cuts as this grid does.
    pub fn write_obj(&self, path: &std::path::Path) -> Result<(), crate::mesh::io::IoError> {
        crate::mesh::io::write_surface(path, &self.surface())
    }

    /// Translation and normal/size numbers to check.
    pub(crate) fn check_numbers(&self) -> Vec<P3> {
        let mut v = vec![self.center, self.normal, [self.width, self.height, 1.0]];
        v.extend(self.points.iter().copied());
        v
    }

    /// Length of the normal.
    pub(crate) fn normal_length(&self) -> f64 {
        crate::geom::length(self.normal)
    }

    /// Moves the control points by `delta` with a smooth falloff around
    /// control point `k` (weight `(1 − (d/r)²)²` within distance `r` of it,
    /// measured on the flat grid's parameter plane), returning the bent grid.
    pub fn dragged(&self, k: usize, delta: P3, radius: f64) -> GridTool {
        let n = self.n;
        let (ki, kj) = (k / n, k % n);
        let cell = [self.width / (n - 1) as f64, self.height / (n - 1) as f64];
        let pts = self
            .points
            .iter()
            .enumerate()
            .map(|(m, &x)| {
                let (i, j) = (m / n, m % n);
                let du = (j as f64 - kj as f64) * cell[0];
                let dv = (i as f64 - ki as f64) * cell[1];
                let d2 = (du * du + dv * dv) / (radius * radius).max(f64::MIN_POSITIVE);
                let w = if m == k {
                    1.0
                } else if d2 < 1.0 {
                    (1.0 - d2) * (1.0 - d2)
                } else {
                    0.0
                };
                add(x, scale(delta, w))
            })
            .collect();
        self.with_points(pts)
    }

    /// The control point nearest `p` and its distance.
    pub fn nearest_point(&self, p: P3) -> (usize, f64) {
        self.points
            .iter()
            .enumerate()
            .map(|(k, &x)| (k, norm(sub(x, p))))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .expect("a grid has at least 4 control points")
    }
}
