//! Triangle-surface tools (the paper's section 4.3): a closed surface (a
//! segment, a vessel territory, an imported resection volume) or an open sheet
//! (the deformable grid the pen bends) placed in the organ's frame.
//!
//! **Side of a point.** Outward normals, inside = bit 1, as for every tool.
//! - A *closed* tool (every edge traversed as often in one direction as in the
//!   other, so its winding number is an integer off the surface) uses the exact
//!   winding number: the signed count of crossings of a ray from the point,
//!   each decided by exact predicates ([`segment_triangle`]); a ray that meets a
//!   triangle's edge or corner is replaced by the next of a fixed list. Inside
//!   is winding number > 0, so a self-intersecting closed soup gives the union
//!   of what it wraps. A point exactly on a triangle is on the tool.
//! - An *open* tool (a boundary: a grid, a surface with holes) uses the side of
//!   its nearest feature: the exact side of the nearest triangle's plane, of
//!   both planes at an edge (inside at a reflex edge when inside either, at a
//!   convex one when inside both), and of the angle-weighted normal at a corner.
//!   Beyond its rim a sheet therefore **extends along the planes of its rim
//!   triangles**: a flat grid cuts exactly as its plane, a bent one as if
//!   continued straight from its border, a hole is bridged by its rim's planes.
//!   (The sign of the generalized winding number would continue a cup-shaped
//!   grid across the whole half-space above its rim and cut tissue the cup does
//!   not hold; see the tests.)
//!
//! **Crossings.** A tet edge meets the tool where [`segment_triangle`] says so;
//! a hit on a tool edge or corner is keyed by that element, so the two
//! triangles around it give one crossing, and every tet around the tet edge
//! reads the same one (the cut computes each edge's crossing once). An edge of
//! an open tool whose sides differ without a hit crosses the rim's extension:
//! its crossing is found by bisection on the side.
//!
//! **Refinement** ([`SurfaceRefine`]): a tet is refined when one of its edges is
//! met more than once, when an edge met once has ends on the same side, when
//! the tool pokes into a tet whose corners all lie on one side (a tool corner,
//! or the middle of a tool edge's part inside the tet, deeper than the
//! deviation tolerance from its faces), or when the tool bends inside a
//! straddling tet farther than the tolerance from the plane of the tet's
//! crossings while the tet is longer than twice the bending triangle's longest
//! edge. Tets no longer than the tolerance are never refined. Below twice the
//! tool's own edge length the single cut passes through the tool's exact
//! crossings and what the bends leave between them is the volume bias that
//! `partition::bias` cancels, as for the analytic shapes. (Following every
//! crease down to the tolerance cost hundreds of thousands of tets per
//! Couinaud segment on the 50k liver; pokes use the tolerance, not the
//! shapes' edge-relative bound, for the same reason: the bumps of one
//! segment's surface in its neighbour's band.)

use super::refine::Refinable;
use super::shape::Crossings;
use super::tool::Classifier;
use super::Partition;
use crate::geom::bvh::Bvh;
use crate::geom::distance::closest_on_triangle;
use crate::geom::predicates::{orient, segment_triangle, SegmentHit, Sign};
use crate::geom::surface::TriSurface;
use crate::geom::{add, cross, dot, lerp, norm, scale, sub, unit, Aabb, Tolerances, P3};
use crate::mesh::{TetMesh, TET_EDGES, TET_FACES};
use rayon::prelude::*;
use std::time::Instant;

/// No neighbour across an edge (a rim, or an edge not shared by exactly two
/// consistently oriented triangles).
const NO: u32 = u32::MAX;

/// Ray directions for the winding number, tried in order until one meets no
/// tool edge or corner (irrational-looking so that grid-aligned tools are not
/// met edge-on).
const RAYS: [P3; 6] = [
    [0.573_219_1, 0.374_181_3, 0.729_091_7],
    [-0.312_877_4, 0.899_120_3, 0.306_122_9],
    [0.811_352_1, -0.241_903_5, -0.532_100_6],
    [-0.151_004_7, -0.622_811_9, 0.767_612_3],
    [0.447_215_5, 0.774_916_2, -0.446_900_4],
    [-0.701_229_8, -0.103_447_7, -0.705_413_1],
];

/// A tool surface ready to cut: placed triangles, their hierarchy, topology.
#[derive(Debug)]
pub struct ToolSurface {
    /// The triangles in the organ's frame (degenerate ones dropped).
    pub surface: TriSurface,
    tris: Vec<[P3; 3]>,
    bvh: Bvh,
    /// Every edge traversed equally often both ways: the winding number is an
    /// integer off the surface and decides the side exactly.
    pub closed: bool,
    /// Neighbour across edge `k` (corners `k`, `k + 1`) of each triangle.
    neighbour: Vec<[u32; 3]>,
    /// Angle-weighted normal per vertex (unit, or zero where undefined).
    vertex_normal: Vec<P3>,
    /// Longest edge of each triangle.
    edge: Vec<f64>,
    /// What is wrong with the surface, for the user (empty for a clean one).
    pub warnings: Vec<String>,
    /// Time to build the hierarchy and topology (ms).
    pub build_ms: f64,
}

impl ToolSurface {
    /// Prepares `surface` (in the organ's frame) for cutting. A closed surface
    /// whose normals point inward is turned outward (with a warning).
    pub fn new(surface: &TriSurface) -> ToolSurface {
        let t0 = Instant::now();
        let mut warnings = Vec::new();
        let mut s = TriSurface {
            positions: surface.positions.clone(),
            triangles: Vec::with_capacity(surface.triangles.len()),
        };
        let mut degenerate = 0usize;
        for t in &surface.triangles {
            let p = t.map(|v| surface.positions[v as usize]);
            if crate::geom::predicates::collinear(p[0], p[1], p[2]) {
                degenerate += 1;
            } else {
                s.triangles.push(*t);
            }
        }
        if degenerate > 0 {
            warnings.push(format!(
                "{degenerate} degenerate triangles (zero area) were left out"
            ));
        }
        let report = s.edge_report();
        let closed = balanced(&s.triangles);
        if closed && s.volume() < 0.0 {
            for t in &mut s.triangles {
                t.swap(1, 2);
            }
            warnings.push("the surface's normals pointed inward; turned outward".into());
        }
        if report.boundary > 0 {
            warnings.push(format!(
                "open surface: {} boundary edges; beyond its rim it extends along its rim triangles' planes",
                report.boundary
            ));
        }
        if report.non_manifold > 0 {
            warnings.push(format!(
                "{} edges are shared by more than two triangles (non-manifold)",
                report.non_manifold
            ));
        }
        if report.misoriented > 0 {
            warnings.push(format!(
                "{} edges join triangles of opposite orientation",
                report.misoriented
            ));
        }
        let tris = s.triangle_points();
        let bvh = Bvh::build(&tris);
        let neighbour = neighbours(&s.triangles);
        let vertex_normal = vertex_normals(&s, &tris);
        let edge = tris
            .iter()
            .map(|t| {
                (0..3)
                    .map(|k| norm(sub(t[(k + 1) % 3], t[k])))
                    .fold(0.0, f64::max)
            })
            .collect();
        let mut tool = ToolSurface {
            surface: s,
            edge,
            tris,
            bvh,
            closed,
            neighbour,
            vertex_normal,
            warnings,
            build_ms: 0.0,
        };
        let crossings = tool.self_intersections();
        if crossings > 0 {
            tool.warnings.push(format!(
                "{crossings} pairs of triangles intersect; {}",
                if closed {
                    "inside is where the surface winds at least once (the union)"
                } else {
                    "each point takes the side of its nearest triangle"
                }
            ));
        }
        tool.build_ms = t0.elapsed().as_secs_f64() * 1e3;
        tool
    }

    /// Triangles (after degenerate ones were dropped).
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// Box of the triangles.
    pub fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    /// The length the deviation tolerance is relative to: the radius of the
    /// ball whose bounding box has the tool's diagonal.
    pub fn deviation_scale(&self) -> f64 {
        self.bounds().diagonal() / (2.0 * 3f64.sqrt())
    }

    /// The deviation the cut keeps to (see `Tolerances::shape_deviation`).
    pub fn deviation(&self, tol: &Tolerances, diag: f64) -> f64 {
        tol.shape_deviation(diag, self.deviation_scale())
    }

    /// Pairs of non-adjacent triangles that meet (an edge of one through the other).
    fn self_intersections(&self) -> usize {
        let tri = &self.surface.triangles;
        (0..self.tris.len())
            .into_par_iter()
            .map(|i| {
                let mut n = 0;
                let b = Aabb::from_points(&self.tris[i]);
                self.bvh.overlapping(&b, |j| {
                    let j = j as usize;
                    if j <= i || tri[i].iter().any(|v| tri[j].contains(v)) {
                        return;
                    }
                    let meets = |a: usize, b: usize| {
                        (0..3).any(|k| {
                            let (p, q) = (self.tris[a][k], self.tris[a][(k + 1) % 3]);
                            !matches!(segment_triangle(p, q, self.tris[b]), SegmentHit::Miss)
                        })
                    };
                    if meets(i, j) || meets(j, i) {
                        n += 1;
                    }
                });
                n
            })
            .sum()
    }

    /// Squared distance from `p` to triangle `t`.
    fn dist2_to(&self, p: P3, t: u32) -> f64 {
        let d = sub(p, closest_on_triangle(p, &self.tris[t as usize]));
        dot(d, d)
    }

    /// The nearest triangle and the squared distance to it.
    fn nearest(&self, p: P3) -> Option<(u32, f64)> {
        self.bvh.nearest(p, |t| self.dist2_to(p, t))
    }

    /// Distance from `p` to the surface (infinite for no triangles).
    pub fn distance(&self, p: P3) -> f64 {
        self.nearest(p).map_or(f64::INFINITY, |(_, d)| d.sqrt())
    }

    /// [`ToolSurface::side`] and [`ToolSurface::distance`] with one nearest query.
    pub fn side_and_distance(&self, p: P3) -> (Sign, f64) {
        let Some((t, d2)) = self.nearest(p) else {
            return (Sign::Positive, f64::INFINITY);
        };
        let side = if self.closed {
            self.winding_side(p)
        } else {
            self.nearest_side_from(p, t, d2)
        };
        (side, d2.sqrt())
    }

    /// The side every point of box `b` has, when that can be told from the box
    /// alone (`None` otherwise). Closed tools: no triangle touches the box (the
    /// winding number is constant off the surface). Open tools: every point of
    /// the box has its nearest feature on a triangle within `D + 2ρ` of the
    /// box's centre (`D` the centre's distance to the tool, `ρ` the box's half
    /// diagonal), and the box lies strictly on one side of every such
    /// triangle's plane, which then is the side of any of their features.
    pub fn box_side(&self, b: &Aabb) -> Option<Sign> {
        if b.is_empty() {
            return None;
        }
        if self.closed {
            if self.within(b, 0.0) {
                return None;
            }
            return Some(self.side(b.center())).filter(|&s| s != Sign::Zero);
        }
        let c = b.center();
        let rho = 0.5 * b.diagonal();
        let (_, d2) = self.nearest(c)?;
        let r = d2.sqrt() + 2.0 * rho;
        let corners: [P3; 8] = std::array::from_fn(|k| {
            [0, 1, 2].map(|a| if k >> a & 1 == 1 { b.max[a] } else { b.min[a] })
        });
        let mut side: Option<Sign> = None;
        let mixed = std::cell::Cell::new(false);
        self.bvh.visit(
            |n| !mixed.get() && crate::geom::bvh::box_dist2(c, n) <= r * r,
            |t| {
                if mixed.get() {
                    return;
                }
                let [x, y, z] = self.tris[t as usize];
                let s = orient(x, y, z, corners[0]);
                let split =
                    s == Sign::Zero || corners[1..].iter().any(|&q| orient(x, y, z, q) != s);
                if split || side.is_some_and(|v| v != s) {
                    mixed.set(true);
                } else {
                    side = Some(s);
                }
            },
        );
        let mixed = mixed.get();
        if mixed {
            None
        } else {
            side
        }
    }

    /// The side of each point, by boxes of consecutive points where a box can
    /// tell ([`ToolSurface::box_side`]), else point by point. The same as
    /// [`ToolSurface::side`] per point.
    pub fn sides(&self, points: &[P3]) -> Vec<Sign> {
        let mut out = vec![Sign::Zero; points.len()];
        out.par_chunks_mut(256)
            .zip(points.par_chunks(256))
            .for_each(|(o, pts)| match self.box_side(&Aabb::from_points(pts)) {
                Some(s) => o.fill(s),
                None => {
                    for (x, &p) in o.iter_mut().zip(pts) {
                        *x = self.side(p);
                    }
                }
            });
        out
    }

    /// Side of `p` (negative inside; see the module docs).
    pub fn side(&self, p: P3) -> Sign {
        if self.closed {
            self.winding_side(p)
        } else {
            self.nearest_side(p)
        }
    }

    /// Signed distance: the distance with the side of the nearest feature
    /// (near the surface the same side as [`ToolSurface::side`]).
    pub fn signed_distance(&self, p: P3) -> f64 {
        match self.nearest(p) {
            None => f64::INFINITY,
            Some((t, d2)) => {
                let s = self.side_at_nearest(p, t);
                d2.sqrt() * s.as_i8() as f64
            }
        }
    }

    /// The exact winding-number side (closed tools).
    fn winding_side(&self, p: P3) -> Sign {
        let b = self.bounds();
        if !b.contains(p) {
            return Sign::Positive;
        }
        let reach = 2.0 * b.diagonal() + 1.0;
        'ray: for dir in RAYS {
            let q = add(p, scale(dir, reach));
            let mut winding = 0i64;
            let mut degenerate = false;
            let mut on = false;
            self.bvh.along_segment(p, q, |t| {
                match segment_triangle(p, q, self.tris[t as usize]) {
                    SegmentHit::Miss => {}
                    SegmentHit::Face { from } => {
                        winding += if from == Sign::Negative { 1 } else { -1 }
                    }
                    SegmentHit::End(0) => on = true,
                    SegmentHit::Edge { .. } | SegmentHit::Corner { .. } | SegmentHit::End(_) => {
                        degenerate = true
                    }
                }
            });
            if on {
                return Sign::Zero;
            }
            if degenerate {
                continue 'ray;
            }
            return if winding > 0 {
                Sign::Negative
            } else {
                Sign::Positive
            };
        }
        // Every ray grazed an edge (never seen): the nearest feature decides.
        self.nearest_side(p)
    }

    /// Side of the nearest feature (open tools; see the module docs).
    fn nearest_side(&self, p: P3) -> Sign {
        match self.nearest(p) {
            None => Sign::Positive,
            Some((t, d2)) => self.nearest_side_from(p, t, d2),
        }
    }

    /// [`ToolSurface::nearest_side`] with the nearest triangle known.
    fn nearest_side_from(&self, p: P3, t: u32, d2: f64) -> Sign {
        if d2 == 0.0 && self.on_triangle(p, t) {
            return Sign::Zero;
        }
        match self.side_at_nearest(p, t) {
            Sign::Zero => Sign::Positive,
            s => s,
        }
    }

    /// Whether `p` lies exactly on triangle `t`.
    fn on_triangle(&self, p: P3, t: u32) -> bool {
        let [a, b, c] = self.tris[t as usize];
        orient(a, b, c, p) == Sign::Zero
            && crate::geom::predicates::point_in_triangle_on_plane(p, self.tris[t as usize])
    }

    /// The side of `p` by the feature of triangle `t` nearest it.
    fn side_at_nearest(&self, p: P3, t: u32) -> Sign {
        let tri = self.tris[t as usize];
        let [a, b, c] = tri;
        let own = orient(a, b, c, p);
        let q = closest_on_triangle(p, &tri);
        // Which feature holds q: a corner, an edge, or the interior.
        let tiny = 1e-12 * (norm(sub(b, a)) + norm(sub(c, a)));
        let at = |x: P3| norm(sub(q, x)) <= tiny;
        if let Some(k) = (0..3).find(|&k| at(tri[k])) {
            let v = self.surface.triangles[t as usize][k] as usize;
            let s = Sign::of(dot(sub(p, tri[k]), self.vertex_normal[v]));
            return if s == Sign::Zero { own } else { s };
        }
        let on_edge = |k: usize| {
            let (u, w) = (tri[k], tri[(k + 1) % 3]);
            let e = sub(w, u);
            let r = sub(q, u);
            norm(cross(e, r)) <= tiny * norm(e)
        };
        let Some(k) = (0..3).find(|&k| on_edge(k)) else {
            return own;
        };
        let n = self.neighbour[t as usize][k];
        if n == NO {
            return own; // a rim edge: its triangle's plane extends beyond it
        }
        let [x, y, z] = self.tris[n as usize];
        let other = orient(x, y, z, p);
        if own == other || other == Sign::Zero {
            return own;
        }
        if own == Sign::Zero {
            return other;
        }
        // The two planes disagree: at a convex edge (the neighbour's far corner
        // below this triangle's plane) inside is the intersection, at a reflex
        // edge the union.
        let far = self.surface.triangles[n as usize]
            .iter()
            .position(|v| !self.surface.triangles[t as usize].contains(v))
            .map_or(x, |i| self.tris[n as usize][i]);
        if orient(a, b, c, far) == Sign::Negative {
            Sign::Positive
        } else {
            Sign::Negative
        }
    }

    /// Every hit of segment `p → q` strictly between its ends, keyed by the tool
    /// element hit (one per face, edge or corner), as `(t along the segment,
    /// key)` sorted by `t`. Only triangles in `among` (or all, when `None`) are
    /// tested.
    pub fn hits(&self, p: P3, q: P3, among: Option<&[u32]>) -> Vec<(f64, u64)> {
        let mut out: Vec<(f64, u64)> = Vec::new();
        let mut test = |t: u32| {
            let tri = self.tris[t as usize];
            let ids = self.surface.triangles[t as usize];
            let key = match segment_triangle(p, q, tri) {
                SegmentHit::Miss | SegmentHit::End(_) => return,
                SegmentHit::Face { .. } => (t as u64) << 2,
                SegmentHit::Edge { k, .. } => {
                    let (u, w) = (ids[k as usize], ids[(k as usize + 1) % 3]);
                    ((u.min(w) as u64) << 34) | ((u.max(w) as u64) << 2) | 1
                }
                SegmentHit::Corner { k, .. } => ((ids[k as usize] as u64) << 2) | 2,
            };
            // The ends' exact orientations have opposite signs, so their ratio
            // lies strictly inside the segment even for a sliver triangle
            // (whose float normal may not).
            let dp = crate::geom::predicates::orient_value(tri[0], tri[1], tri[2], p);
            let dq = crate::geom::predicates::orient_value(tri[0], tri[1], tri[2], q);
            let s = dp / (dp - dq);
            out.push((
                if s.is_finite() {
                    s.clamp(0.0, 1.0)
                } else {
                    0.5
                },
                key,
            ));
        };
        match among {
            Some(list) => list.iter().copied().for_each(&mut test),
            None => self.bvh.along_segment(p, q, test),
        }
        out.sort_unstable_by_key(|h| h.1);
        out.dedup_by_key(|h| h.1);
        out.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out
    }

    /// The tool grown by `d` along its vertices' normals (shrunk for `d < 0`):
    /// the same triangles and topology (and warnings), moved; the hierarchy is
    /// built anew.
    pub fn offset(&self, d: f64) -> ToolSurface {
        let t0 = Instant::now();
        let mut surface = self.surface.clone();
        for (x, n) in surface.positions.iter_mut().zip(&self.vertex_normal) {
            *x = add(*x, scale(*n, d));
        }
        let tris = surface.triangle_points();
        let bvh = Bvh::build(&tris);
        ToolSurface {
            surface,
            tris,
            bvh,
            closed: self.closed,
            neighbour: self.neighbour.clone(),
            vertex_normal: self.vertex_normal.clone(),
            edge: self.edge.clone(),
            warnings: self.warnings.clone(),
            build_ms: t0.elapsed().as_secs_f64() * 1e3,
        }
    }

    /// Whether some triangle comes within `r` of box `b` (by boxes: may say yes
    /// for a triangle slightly farther).
    fn within(&self, b: &Aabb, r: f64) -> bool {
        self.bvh.any_overlapping(&Aabb {
            min: b.min.map(|x| x - r),
            max: b.max.map(|x| x + r),
        })
    }
}

/// Figures of a tool surface, for the operation's report.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SurfaceStats {
    /// Triangles cut with.
    pub triangles: usize,
    /// Closed (the exact winding number decides sides) or open (the nearest feature).
    pub closed: bool,
    /// What is wrong with the surface (empty for a clean one).
    pub warnings: Vec<String>,
    /// Time to build the hierarchy and topology (ms).
    pub build_ms: f64,
}

impl SurfaceStats {
    /// The figures of `tool`.
    pub fn of(tool: &ToolSurface) -> SurfaceStats {
        SurfaceStats {
            triangles: tool.triangle_count(),
            closed: tool.closed,
            warnings: tool.warnings.clone(),
            build_ms: tool.build_ms,
        }
    }
}

/// Whether every edge is traversed as often one way as the other.
fn balanced(tris: &[[u32; 3]]) -> bool {
    let mut e: Vec<(u32, u32, i32)> = tris
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
        .map(|(a, b)| if a < b { (a, b, 1) } else { (b, a, -1) })
        .collect();
    e.sort_unstable_by_key(|x| (x.0, x.1));
    e.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1))
        .all(|run| run.iter().map(|x| x.2).sum::<i32>() == 0)
}

/// Neighbour across each edge: the other triangle when exactly two share it
/// with opposite directions, else [`NO`].
fn neighbours(tris: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let mut e: Vec<((u32, u32), u32, usize)> = Vec::with_capacity(3 * tris.len());
    for (i, t) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            e.push(((a.min(b), a.max(b)), i as u32, k));
        }
    }
    e.sort_unstable();
    let mut out = vec![[NO; 3]; tris.len()];
    for run in e.chunk_by(|x, y| x.0 == y.0) {
        if let [(_, i, k), (_, j, l)] = run {
            let forward = |t: u32, k: usize| tris[t as usize][k] < tris[t as usize][(k + 1) % 3];
            if forward(*i, *k) != forward(*j, *l) {
                out[*i as usize][*k] = *j;
                out[*j as usize][*l] = *i;
            }
        }
    }
    out
}

/// Angle-weighted unit normal per vertex (zero where the angles cancel).
fn vertex_normals(s: &TriSurface, tris: &[[P3; 3]]) -> Vec<P3> {
    let mut n = vec![[0.0; 3]; s.positions.len()];
    for (ids, p) in s.triangles.iter().zip(tris) {
        let Some(face) = unit(cross(sub(p[1], p[0]), sub(p[2], p[0]))) else {
            continue;
        };
        for k in 0..3 {
            let (u, w) = (sub(p[(k + 1) % 3], p[k]), sub(p[(k + 2) % 3], p[k]));
            let angle = dot(u, w) / (norm(u) * norm(w));
            let angle = angle.clamp(-1.0, 1.0).acos();
            n[ids[k] as usize] = add(n[ids[k] as usize], scale(face, angle));
        }
    }
    n.into_iter().map(|x| unit(x).unwrap_or([0.0; 3])).collect()
}

/// The classifier of a tool surface: its side per vertex, one crossing per
/// edge, and snapping within half its deviation.
pub struct SurfaceClassifier<'a> {
    /// The tool.
    pub tool: &'a ToolSurface,
    /// The deviation the cut keeps to.
    pub deviation: f64,
}

impl Classifier for SurfaceClassifier<'_> {
    fn sign(&self, p: P3) -> Sign {
        self.tool.side(p)
    }
    fn crossing(&self, a: P3, b: P3) -> f64 {
        if let Some(&(t, _)) = self.tool.hits(a, b, None).first() {
            return t;
        }
        // Across an open tool's rim extension: bisection on the side.
        let sa = self.tool.side(a);
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..48 {
            let m = 0.5 * (lo + hi);
            if self.tool.side(lerp(a, b, m)) == sa {
                lo = m;
            } else {
                hi = m;
            }
        }
        0.5 * (lo + hi)
    }
    fn side_of_flat(&self, c: P3) -> Sign {
        match self.tool.side(c) {
            Sign::Zero => Sign::Negative,
            s => s,
        }
    }
    fn may_snap(&self, p: P3) -> bool {
        self.tool.distance(p) <= 0.5 * self.deviation
    }
    /// A tool triangle's plane can hold a tet face (the liver's flat bottom
    /// and a segment's): crossings on the other edges then make children
    /// flat to rounding, whose near-crossing edges a later cut would split
    /// into coincident vertices.
    fn flat_child_rel(&self) -> f64 {
        1e-9
    }
    fn box_sign(&self, b: &Aabb) -> Option<Sign> {
        self.tool.box_side(b)
    }
}

/// Refinement for a tool surface (see the module docs).
pub(super) struct SurfaceRefine<'a> {
    /// The tool.
    pub tool: &'a ToolSurface,
}

impl Refinable for SurfaceRefine<'_> {
    /// The exact side (what the cut will read) times the distance.
    fn at(&self, x: P3) -> (f64, f64) {
        let (s, d) = self.tool.side_and_distance(x);
        (d * s.as_i8() as f64, d)
    }
    /// Vertices in a chunk no triangle comes within any edge's length of get
    /// an infinite clearance (their tets are not reached); the sign is not read.
    fn vertex_values(&self, p: &Partition) -> Vec<(f64, f64)> {
        let reach = p.edge2_bound.sqrt();
        super::refine::chunked_values(
            p,
            |b| (!b.is_empty() && !self.tool.within(b, reach)).then_some((1.0, f64::INFINITY)),
            |x| self.at(x),
        )
    }
    fn box_unflagged(&self, b: &Aabb, edge2_bound: f64) -> bool {
        !self.tool.within(b, edge2_bound.sqrt())
    }
    fn flagged(
        &self,
        mesh: &TetMesh,
        vals: &[(f64, f64)],
        t: usize,
        tol: &Tolerances,
        diag: f64,
        _edge2_bound: f64,
    ) -> bool {
        let tet = mesh.tets[t];
        let vc = tet.map(|v| vals[v as usize]);
        let p = mesh.tet_points(t);
        let l2max = super::longest_edge2(&p);
        if vc.iter().any(|x| x.1 * x.1 > l2max) {
            return false; // the tool cannot reach any point of the tet
        }
        let lmax = l2max.sqrt();
        let dev = self.tool.deviation(tol, diag);
        if lmax <= dev {
            return false;
        }
        // Pokes within the deviation tolerance (not the shapes' edge-relative
        // bound: a segment surface's bumps would refine its neighbour's band
        // down to the tolerance).
        let poke = dev;
        let mut near: Vec<u32> = Vec::new();
        self.tool
            .bvh
            .overlapping(&Aabb::from_points(&p), |i| near.push(i));
        if near.is_empty() {
            return false;
        }
        tet_needs_refinement(self.tool, &near, &p, vc.map(|x| x.0), dev, poke)
    }
    fn crossings(&self, a: P3, b: P3) -> Crossings {
        let ts: Vec<f64> = self
            .tool
            .hits(a, b, None)
            .into_iter()
            .map(|h| h.0)
            .filter(|&t| t > 0.0 && t < 1.0)
            .collect();
        Crossings::first_two(&ts)
    }
}

/// The flag rule of [`SurfaceRefine`] for a tet with corners `p` and corner
/// values `s`, near the tool triangles `near`, with the deviation and poke
/// tolerances `dev` and `poke`.
fn tet_needs_refinement(
    tool: &ToolSurface,
    near: &[u32],
    p: &[P3; 4],
    s: [f64; 4],
    dev: f64,
    poke: f64,
) -> bool {
    // Every tet edge met at most once, and where once, with ends on two sides.
    for [i, j] in TET_EDGES {
        match tool.hits(p[i], p[j], Some(near)).len() {
            0 => {}
            1 if s[i] * s[j] < 0.0 => {}
            _ => return true,
        }
    }
    let straddles = s.iter().any(|&x| x < 0.0) && s.iter().any(|&x| x > 0.0);
    // How far a point inside the tet lies from what its single cut keeps: from
    // the plane of its crossings when it straddles, else from its faces.
    let plane = if straddles {
        let mut cut: Vec<P3> = TET_EDGES
            .iter()
            .filter(|&&[i, j]| s[i] * s[j] < 0.0)
            .filter_map(|&[i, j]| {
                let h = tool.hits(p[i], p[j], Some(near));
                h.first().map(|x| lerp(p[i], p[j], x.0))
            })
            .collect();
        cut.extend((0..4).filter(|&i| s[i] == 0.0).map(|i| p[i]));
        cut_plane(&cut)
    } else {
        None
    };
    let depth = |x: P3| match plane {
        Some((n, c)) => dot(n, sub(x, c)).abs(),
        None => face_distance(p, x),
    };
    let lmax = super::longest_edge2(p).sqrt();
    let ids = &tool.surface.triangles;
    for &t in near {
        // A straddling tet follows the tool's bends down to twice the tool's
        // own edge length (finer, the cut passes through the tool's exact
        // crossings and the bias correction cancels what the bends leave; a
        // tet that followed every crease down to the tolerance would cost
        // hundreds of thousands of tets per segment surface).
        let limit = if straddles {
            if lmax <= 2.0 * tool.edge[t as usize] {
                continue;
            }
            dev
        } else {
            poke
        };
        let tri = tool.tris[t as usize];
        for k in 0..3 {
            if inside_tet(p, tri[k]) && depth(tri[k]) > limit {
                return true;
            }
            // Each tool edge is tested once: by its lower-id direction, or by
            // its only triangle at a rim.
            let (u, w) = (ids[t as usize][k], ids[t as usize][(k + 1) % 3]);
            if u < w || tool.neighbour[t as usize][k] == NO {
                let m = clipped_middle(p, tri[k], tri[(k + 1) % 3]);
                if m.is_some_and(|m| depth(m) > limit) {
                    return true;
                }
            }
        }
    }
    false
}

/// The plane through a tet's cut points (unit normal, point), `None` when
/// there are fewer than three or they are collinear.
fn cut_plane(pts: &[P3]) -> Option<(P3, P3)> {
    if pts.len() < 3 {
        return None;
    }
    let c = scale(
        pts.iter().fold([0.0; 3], |a, &x| add(a, x)),
        1.0 / pts.len() as f64,
    );
    let n = if pts.len() >= 4 {
        cross(sub(pts[2], pts[0]), sub(pts[3], pts[1]))
    } else {
        cross(sub(pts[1], pts[0]), sub(pts[2], pts[0]))
    };
    unit(n).map(|n| (n, c))
}

/// Whether `x` lies in the closed tet `p` (positive tet).
fn inside_tet(p: &[P3; 4], x: P3) -> bool {
    TET_FACES.iter().all(|f| {
        // The faces are listed outward (their missing corner is below them).
        orient(p[f[0]], p[f[1]], p[f[2]], x) != Sign::Positive
    })
}

/// Distance from `x` (inside the tet) to the nearest face plane.
fn face_distance(p: &[P3; 4], x: P3) -> f64 {
    TET_FACES
        .iter()
        .map(|f| {
            let n = cross(sub(p[f[1]], p[f[0]]), sub(p[f[2]], p[f[0]]));
            dot(n, sub(x, p[f[0]])).abs() / norm(n).max(f64::MIN_POSITIVE)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The middle of the part of segment `a b` inside the tet, when that part has
/// length (floating point: a measure, not a decision).
fn clipped_middle(p: &[P3; 4], a: P3, b: P3) -> Option<P3> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for f in TET_FACES {
        // Inside: below the outward face (the side of its missing corner).
        let n = cross(sub(p[f[2]], p[f[0]]), sub(p[f[1]], p[f[0]]));
        let (fa, fb) = (dot(n, sub(a, p[f[0]])), dot(n, sub(b, p[f[0]])));
        if fa < 0.0 && fb < 0.0 {
            return None;
        }
        if fa < 0.0 {
            t0 = t0.max(fa / (fa - fb));
        } else if fb < 0.0 {
            t1 = t1.min(fa / (fa - fb));
        }
    }
    (t1 > t0).then(|| lerp(a, b, 0.5 * (t0 + t1)))
}
