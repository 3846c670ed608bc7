//! Refinement before a shape cut, so that every tet is cut at most once and has
//! a unique side within the deviation tolerance.
//!
//! The rule (documented choice, see DESIGN.md "Analytic shape"): a tet is
//! *flagged* when the single-crossing cut could not represent the shape in it
//! within tolerance:
//!
//! - **poked**: no vertex is inside, yet the shape enters the tet deeper than
//!   `Tolerances::poke_deviation` (the smaller of the shape's deviation, below,
//!   and `max_deviation_edge_rel` × the tet's longest edge). This covers an edge
//!   crossed twice, a sphere smaller than a tet and a shape bulging through a face;
//! - **deviating**: the tet straddles the shape, and the shape's value at the
//!   centroid of the cut points (edge crossings and vertices on the shape) or at
//!   the midpoint of any two of them exceeds the shape's deviation there,
//!   `Tolerances::shape_deviation` (the smaller of `max_deviation_rel` ×
//!   diagonal and `max_deviation_radius_rel` × the shape's local radius of
//!   curvature, `Shape::deviation_scale` at the tet's centroid), or — for tets
//!   longer than a quarter of the boundary's smallest curvature radius, where a
//!   few samples no longer bound the deviation — the shape pokes deeper than
//!   that into one of the children the cut would assign outside (computed with
//!   the same case table and diagonals). The children assigned inside need no
//!   test: their corners are inside or on a convex shape. (Not the
//!   edge-relative bound here: along a crease — a cylinder's rim — a single cut
//!   deviates by about a third of the edge length however fine the mesh.)
//!
//! A tet whose vertices are all inside (or on) the shape is never flagged: the
//! shapes are convex, so it lies wholly inside. Nor is a tet whose longest edge
//! is at most the shape's deviation: it meets the tolerance trivially, and
//! this bounds refinement along creases such as a cylinder's rims.
//!
//! Flagged tets are refined by conforming edge splits. Per round the edges of
//! the flagged tets go into the shared edge table ([`EdgeCrossings`]: every
//! crossing of an edge, sorted from its lower-id vertex). A flagged tet with an
//! edge crossed twice proposes that edge, split between its two crossings (at
//! their midpoint, which lies inside the shape, so each half is crossed once;
//! bisected instead when that point is within [`CROSSING_SPLIT_MARGIN`] of an
//! end). Any other flagged tet proposes its longest edge, followed along the
//! longest-edge propagation path to a terminal edge (Rivara), bisected there.
//! Edges are taken greedily,
//! longest first (ties by vertex ids), when none of the tets around them is already taken, so
//! no tet has two split edges in one round and the mesh stays conforming. Every
//! child is checked with the exact `orient` predicate, and refused when flat to
//! rounding ([`FLAT_SPLIT_REL`]); an edge whose split would make such a tet is
//! never proposed again. Only tets created in a round
//! (and flagged tets not yet split) are re-tested in the next one, and interface
//! candidates are updated once at the end, so a round costs in proportion to
//! the tets it touches. The first round reads only the tets whose chunk (and
//! run of `region::BOX_SUB` tets) has a cached box within reach of the
//! boundary, and computes values only for vertex chunks within reach: a box
//! the boundary stays clear of gives every vertex in it the side of its centre
//! (see `vertex_values`), the same contract the cut's classification uses.
//! Rounds stop when nothing is flagged, or at [`MAX_REFINE_ROUNDS`] or a tet budget (then reported:
//! the remaining flagged tets are cut approximately, as in the paper).
//!
//! The cut's node snapping (a vertex within half the tolerance of the shape
//! put on it) is not anticipated here; instead the cut declines any snap that
//! would take one of the tets around the vertex beyond the tolerance (the same
//! tests on the snapped values, see [`snapping_deviates`]), so the cut without
//! snapping, which refinement has made keep to the tolerance, stays there.
//!
//! Refinement changes no code: children keep their parent's code, material and
//! origin, so the partition's regions and volumes are unchanged.

use super::edge_table::EdgeCrossings;
use super::shape::{edge_crossing, Shape};
use super::Partition;
use crate::geom::predicates::{orient, Sign};
use crate::geom::{lerp, scale, Tolerances, P3};
use crate::mesh::adjacency::{HalfFace, NONE};
use crate::mesh::{TetMesh, TET_EDGES};
use rayon::prelude::*;
use serde::Serialize;

/// An edge crossed twice is split between its crossings only when that point
/// is at least this share of the edge from either end (else bisected), so the
/// children keep their shape.
pub const CROSSING_SPLIT_MARGIN: f64 = 0.2;

/// Most refinement rounds per operation.
pub const MAX_REFINE_ROUNDS: usize = 2000;

/// Figures of the refinement step of one operation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RefineStats {
    /// Rounds of edge bisection.
    pub rounds: usize,
    /// Edges split (one new vertex each).
    pub edges_split: usize,
    /// Tets flagged in the first round.
    pub tets_flagged: usize,
    /// Tets still flagged when refinement stopped (0 unless a limit was hit).
    pub unresolved: usize,
    /// Whether the round limit or the tet budget stopped refinement.
    pub limit_hit: bool,
    /// Edges not split because a child would not have been positive.
    pub edges_rejected: usize,
    /// Of `edges_split`, edges crossed twice and split between their two
    /// crossings (the rest were bisected).
    pub split_between_crossings: usize,
}

/// What refinement reads of a tool: a value per point (its sign is the side;
/// inside < 0) with a clearance, the flag rule, and every crossing of an edge.
/// Analytic shapes ([`ShapeRefine`]) and triangle surfaces
/// (`partition::surface`) each give their own.
pub(super) trait Refinable: Sync {
    /// Value and clearance (a lower bound on the distance to the tool) at `x`.
    fn at(&self, x: P3) -> (f64, f64);
    /// [`Refinable::at`] for every vertex of `p`, or values that say as much to
    /// [`Refinable::flagged`] (see `vertex_values`).
    fn vertex_values(&self, p: &Partition) -> Vec<(f64, f64)>;
    /// Whether no tet with all vertices in box `b` can be flagged.
    fn box_unflagged(&self, b: &crate::geom::Aabb, edge2_bound: f64) -> bool;
    /// Whether tet `t` must be refined before the single-crossing cut.
    #[allow(clippy::too_many_arguments)]
    fn flagged(
        &self,
        mesh: &TetMesh,
        vals: &[(f64, f64)],
        t: usize,
        tol: &Tolerances,
        diag: f64,
        edge2_bound: f64,
    ) -> bool;
    /// The first two crossings of segment `a → b` strictly between its ends.
    fn crossings(&self, a: P3, b: P3) -> super::shape::Crossings;
}

/// Refinement for an analytic (convex) shape: the rule in the module docs.
pub(super) struct ShapeRefine<'a>(pub &'a dyn Shape);

impl Refinable for ShapeRefine<'_> {
    fn at(&self, x: P3) -> (f64, f64) {
        (self.0.value(x), self.0.clearance(x))
    }
    fn vertex_values(&self, p: &Partition) -> Vec<(f64, f64)> {
        vertex_values(p, self.0)
    }
    fn box_unflagged(&self, b: &crate::geom::Aabb, edge2_bound: f64) -> bool {
        box_unflagged(self.0, b, edge2_bound)
    }
    fn flagged(
        &self,
        mesh: &TetMesh,
        vals: &[(f64, f64)],
        t: usize,
        tol: &Tolerances,
        diag: f64,
        edge2_bound: f64,
    ) -> bool {
        flagged(mesh, vals, t, self.0, tol, diag, edge2_bound)
    }
    fn crossings(&self, a: P3, b: P3) -> super::shape::Crossings {
        self.0.crossings(a, b)
    }
}

/// Whether tet `t` must be refined before the single-crossing cut.
#[allow(clippy::too_many_arguments)]
fn flagged(
    mesh: &TetMesh,
    vals: &[(f64, f64)],
    t: usize,
    shape: &dyn Shape,
    tol: &Tolerances,
    diag: f64,
    edge2_bound: f64,
) -> bool {
    let tet = mesh.tets[t];
    let vc = tet.map(|v| vals[v as usize]);
    let s = vc.map(|x| x.0);
    if s.iter().all(|&x| x <= 0.0) {
        return false; // inside a convex shape
    }
    let outside = s.iter().all(|&x| x >= 0.0);
    // Farther from the boundary than any edge is long: the test below would say
    // so too, without reading the positions (most tets of a small shape).
    if outside && vc.iter().any(|x| x.1 * x.1 > edge2_bound) {
        return false;
    }
    let p = mesh.tet_points(t);
    let l2max = super::longest_edge2(&p);
    if outside && vc.iter().any(|x| x.1 * x.1 > l2max) {
        return false; // the boundary cannot reach any point of the tet
    }
    let lmax = l2max.sqrt();
    // A tet no longer than the absolute tolerance meets it trivially: every point
    // of it is within `lmax` of its cut points, which lie on the shape. This also
    // ends refinement along creases (a cylinder's rims), where the deviation of a
    // single cut stays proportional to the edge length.
    let c = [0, 1, 2].map(|a| (p[0][a] + p[1][a] + p[2][a] + p[3][a]) * 0.25);
    let dev = tol.shape_deviation(diag, shape.deviation_scale(c));
    if lmax <= dev {
        return false;
    }
    let tol = tol.poke_deviation(dev, lmax);
    // (The cut declines any node snap that would break this; see the module docs.)
    cut_flagged(tet, &p, &s, shape, dev, tol, lmax)
}

/// Whether snapping any non-empty subset of the vertices `picks` (bit `i`:
/// local vertex `i`) onto the shape would make the single cut of tet `tet`
/// deviate from it by more than `dev` (the absolute tolerance; the same tests
/// as [`cut_flagged`] on the snapped values).
pub(crate) fn snapping_deviates(
    shape: &dyn Shape,
    tet: [u32; 4],
    p: &[P3; 4],
    picks: u8,
    dev: f64,
) -> bool {
    let lmax = super::longest_edge2(p).sqrt();
    if lmax <= dev {
        return false; // within tolerance however it is cut
    }
    let s = p.map(|x| shape.value(x));
    let mut sub = picks;
    while sub != 0 {
        let z: [f64; 4] = std::array::from_fn(|i| if sub >> i & 1 == 1 { 0.0 } else { s[i] });
        if cut_flagged(tet, p, &z, shape, dev, dev, lmax) {
            return true;
        }
        sub = (sub - 1) & picks;
    }
    false
}

/// Whether the single cut of a tet with corner values `s` (some > 0) leaves a
/// deviation above tolerance: `tol` for pokes into a tet with no corner inside,
/// `dev` for a straddling tet.
fn cut_flagged(
    tet: [u32; 4],
    p: &[P3; 4],
    s: &[f64; 4],
    shape: &dyn Shape,
    dev: f64,
    tol: f64,
    lmax: f64,
) -> bool {
    if s.iter().all(|&x| x <= 0.0) {
        return false;
    }
    if s.iter().all(|&x| x >= 0.0) {
        return shape.penetration(p) > tol;
    }
    // Straddling. The crossings, one per edge with ends on opposite sides.
    let mut x = [[0.0; 3]; 6];
    for (k, e) in TET_EDGES.iter().enumerate() {
        let (i, j) = (e[0], e[1]);
        if s[i] * s[j] < 0.0 {
            let (i, j) = if tet[i] < tet[j] { (i, j) } else { (j, i) };
            x[k] = lerp(p[i], p[j], edge_crossing(shape, p[i], p[j], s[i]));
        }
    }
    // Quick samples on the cut: the centroid of the cut points and the midpoints
    // of any two (vertices on the shape count as cut points).
    let mut cut = [[0.0; 3]; 4];
    let mut n = 0;
    for i in 0..4 {
        if s[i] == 0.0 && n < 4 {
            cut[n] = p[i];
            n += 1;
        }
    }
    for (k, e) in TET_EDGES.iter().enumerate() {
        if s[e[0]] * s[e[1]] < 0.0 && n < 4 {
            cut[n] = x[k];
            n += 1;
        }
    }
    let mut c = [0.0; 3];
    for q in &cut[..n] {
        c = crate::geom::add(c, *q);
    }
    if shape.value(scale(c, 1.0 / n as f64)).abs() > dev {
        return true;
    }
    for i in 0..n {
        for j in i + 1..n {
            if shape.value(lerp(cut[i], cut[j], 0.5)).abs() > dev {
                return true;
            }
        }
    }
    // Far below the boundary's curvature radius the samples above bound the
    // deviation well; skip the costlier test of the children (most cut tets of a
    // large sphere).
    if shape.min_curvature_radius() >= 4.0 * lmax {
        return false;
    }
    // The children the cut will assign outside must not be poked: they tile the
    // outside part exactly (same case table, same diagonals: crossings ranked
    // above every vertex id and among themselves by edge key, as in the cut).
    // The inside children need no test: their corners are inside or on the
    // shape, so by convexity they lie inside.
    let mut ids = [0u32; 10];
    ids[..4].copy_from_slice(&tet);
    let mut key_buf = [((0u32, 0u32), 0usize); 6];
    let mut nk = 0;
    for (k, e) in TET_EDGES.iter().enumerate() {
        if s[e[0]] * s[e[1]] < 0.0 {
            let (a, b) = (tet[e[0]], tet[e[1]]);
            key_buf[nk] = ((a.min(b), a.max(b)), k);
            nk += 1;
        }
    }
    let keys = &mut key_buf[..nk];
    keys.sort_unstable();
    for (r, &(_, k)) in keys.iter().enumerate() {
        ids[4 + k] = u32::MAX - 8 + r as u32;
    }
    let local = |g: u32| -> P3 {
        if g >= u32::MAX - 8 {
            x[keys[(g - (u32::MAX - 8)) as usize].1]
        } else {
            p[tet.iter().position(|&v| v == g).expect("a corner")]
        }
    };
    let mut case = 0usize;
    let mut w = 1usize;
    for &v in s {
        case += (if v < 0.0 {
            0
        } else if v == 0.0 {
            1
        } else {
            2
        }) * w;
        w *= 3;
    }
    let mut poked = false;
    for &(side, piece) in super::cut_table::CUT_TABLE[case] {
        if side > 0 && !poked {
            piece.emit(&ids, &mut |t| {
                if !poked && shape.penetration(&t.map(local)) > dev {
                    poked = true;
                }
            });
        }
    }
    poked
}

/// Whether no tet with all vertices in the box can be flagged: the
/// box lies inside the shape, or farther outside than `sqrt(edge2_bound)`, with
/// a margin far above the rounding of `value` (so every vertex's value has the
/// box centre's sign).
fn box_unflagged(shape: &dyn Shape, b: &crate::geom::Aabb, edge2_bound: f64) -> bool {
    super::shape::value_if_clear(shape, b, 0.0).is_some_and(|v| v < 0.0)
        || super::shape::value_if_clear(shape, b, edge2_bound.sqrt()).is_some()
}

/// Value and clearance of every vertex, as `flagged` reads them. A chunk of
/// vertices whose box the boundary stays clear of gives every vertex the
/// value at the box centre, of the same sign as each vertex's own value (which
/// is all `flagged` reads of a value), and a clearance that says as much as the
/// vertex's own would: infinite when the box lies outside farther than any edge
/// is long (no tet with the vertex can be reached by the boundary), zero inside
/// (never read: a tet with a vertex inside is not wholly outside). Other
/// vertices get their own value and clearance.
fn vertex_values(p: &Partition, shape: &dyn Shape) -> Vec<(f64, f64)> {
    let reach = p.edge2_bound.sqrt();
    chunked_values(
        p,
        |b| match super::shape::value_if_clear(shape, b, reach) {
            Some(v) if v > 0.0 => Some((v, f64::INFINITY)),
            _ => super::shape::value_if_clear(shape, b, 0.0)
                .filter(|&v| v < 0.0)
                .map(|v| (v, 0.0)),
        },
        |x| (shape.value(x), shape.clearance(x)),
    )
}

/// A value per vertex: `whole(box)` gives one for every vertex of a chunk whose
/// cached box it can answer for, `each` gives the others their own.
pub(super) fn chunked_values(
    p: &Partition,
    whole: impl Fn(&crate::geom::Aabb) -> Option<(f64, f64)> + Sync,
    each: impl Fn(P3) -> (f64, f64) + Sync,
) -> Vec<(f64, f64)> {
    let mut vals = vec![(0.0, 0.0); p.mesh.positions.len()];
    vals.par_chunks_mut(super::VERTEX_CHUNK)
        .zip(p.mesh.positions.par_chunks(super::VERTEX_CHUNK))
        .enumerate()
        .for_each(
            |(c, (out, pts))| match p.vertex_boxes.get(c).and_then(&whole) {
                Some(x) => out.fill(x),
                None => {
                    for (o, &x) in out.iter_mut().zip(pts) {
                        *o = each(x);
                    }
                }
            },
        );
    vals
}

/// The tets around edge `a b`, walking across faces from `start` (which holds
/// the edge): one direction until back at `start` or at the boundary, then the
/// other direction when the ring is open.
fn edge_ring(p: &Partition, a: u32, b: u32, start: u32) -> Vec<u32> {
    let tets = &p.mesh.tets;
    let nb = &p.adjacency.neighbours;
    let others = |t: u32| -> [usize; 2] {
        let v = tets[t as usize];
        let mut o = [0usize; 2];
        let mut k = 0;
        for (i, &x) in v.iter().enumerate() {
            if x != a && x != b {
                o[k] = i;
                k += 1;
            }
        }
        assert_eq!(
            k, 2,
            "ring walk: tet {t} does not hold edge {a}-{b} (adjacency invariant)"
        );
        o
    };
    let mut ring = vec![start];
    for dir in 0..2 {
        let mut t = start;
        let mut exit = others(start)[dir];
        loop {
            let x = nb[t as usize][exit];
            if x == NONE {
                break;
            }
            let u = x.tet() as u32;
            if u == start {
                return ring; // closed ring
            }
            assert!(
                ring.len() < 1 << 16,
                "ring walk around {a}-{b} does not close (adjacency invariant)"
            );
            ring.push(u);
            // Entered through the face opposite local vertex x.face(); leave through
            // the other face holding the edge, opposite the entered face's third vertex.
            let entered = x.face();
            let o = others(u);
            exit = if o[0] == entered { o[1] } else { o[0] };
            t = u;
        }
    }
    ring
}

/// Children flatter than this × their longest edge cubed are refused: a split
/// through a tet that an earlier cut left flat to rounding would put the new
/// vertex within rounding of an old one (and a later split of the next edge
/// onto the same coordinates).
pub const FLAT_SPLIT_REL: f64 = 1e-12;

/// Whether a child is positive by the exact predicate and not flat to
/// rounding ([`FLAT_SPLIT_REL`]).
fn not_flat(p: &[P3; 4]) -> bool {
    if orient(p[0], p[1], p[2], p[3]) != Sign::Positive {
        return false;
    }
    let l = super::longest_edge2(p).sqrt();
    crate::geom::tet_volume(p[0], p[1], p[2], p[3]) > FLAT_SPLIT_REL * l * l * l
}

/// An edge's order for longest-edge bisection: squared length, then smaller
/// vertex ids first (stored as `u32::MAX − id`), a strict total order.
type Rank = (u64, u32, u32);

/// The two children of tet `tet` when edge `a b` is split at vertex `m`.
#[inline]
fn halves(tet: [u32; 4], a: u32, b: u32, m: u32) -> [[u32; 4]; 2] {
    [
        tet.map(|v| if v == b { m } else { v }),
        tet.map(|v| if v == a { m } else { v }),
    ]
}

/// Refines `p` for `tool` (see the module docs). Regions are unchanged.
pub(super) fn refine(
    p: &mut Partition,
    tool: &dyn Refinable,
    diag: f64,
    undo: &mut super::undo::Undo,
) -> RefineStats {
    let tol = p.tolerances;
    let mut st = RefineStats::default();
    // Value and clearance per vertex, computed once.
    let at = |x: P3| tool.at(x);
    p.refresh_vertex_boxes();
    let mut vals = tool.vertex_values(p);
    let budget = p
        .mesh
        .tets
        .len()
        .saturating_mul(4)
        .saturating_add(100_000)
        .min(crate::mesh::MAX_TETS / 2);
    let mut pending: Option<Vec<u32>> = None;
    let mut rejected: Vec<(u32, u32)> = Vec::new();
    let mut stamp: Vec<usize> = Vec::new();
    // Input tets changed by refinement; candidates are updated once at the end
    // (refinement changes no code, so only faces of changed tets are affected).
    let n_start = p.mesh.tets.len();
    let mut touched: Vec<u32> = Vec::new();
    loop {
        let flags: Vec<u32> = {
            let (mesh, vals) = (&p.mesh, &vals);
            let bound = p.edge2_bound;
            let test = |t: u32| tool.flagged(mesh, vals, t as usize, &tol, diag, bound);
            match &pending {
                None => {
                    // Chunks and sub-chunks whose cached vertex box lies wholly
                    // inside, or farther outside than any edge is long, hold no
                    // flagged tet.
                    let n = mesh.tets.len();
                    let sub = super::region::VOLUME_CHUNK;
                    let boxes: Vec<_> = p.volumes.boxes().collect();
                    (0..n.div_ceil(sub))
                        .into_par_iter()
                        .flat_map_iter(|c| {
                            let r = c * sub..((c + 1) * sub).min(n);
                            let b = boxes.get(c).copied().flatten();
                            let runs: Vec<std::ops::Range<usize>> = match b {
                                None => vec![r],
                                Some(b) if tool.box_unflagged(&b.all, bound) => Vec::new(),
                                Some(b) => r
                                    .clone()
                                    .step_by(super::region::BOX_SUB)
                                    .zip(&b.sub)
                                    .filter(|(_, x)| !tool.box_unflagged(x, bound))
                                    .map(|(s, _)| s..(s + super::region::BOX_SUB).min(r.end))
                                    .collect(),
                            };
                            runs.into_iter()
                                .flatten()
                                .map(|t| t as u32)
                                .filter(|&t| test(t))
                        })
                        .collect()
                }
                Some(v) => v.par_iter().copied().filter(|&t| test(t)).collect(),
            }
        };
        if pending.is_none() {
            st.tets_flagged = flags.len();
        }
        if flags.is_empty() {
            break;
        }
        if st.rounds >= MAX_REFINE_ROUNDS || p.mesh.tets.len() >= budget {
            st.limit_hit = true;
            st.unresolved = flags.len();
            break;
        }
        // Each flagged tet proposes its longest edge, and the proposal follows the
        // longest-edge propagation path (Rivara's LEPP) to a *terminal* edge, the
        // longest edge of every tet around it: bisecting only terminal edges keeps
        // the children's shapes bounded, where splitting a neighbour across a
        // shorter edge would degrade it round after round.
        let mesh = &p.mesh;
        let longest = |t: u32| -> Rank {
            let v = mesh.tets[t as usize];
            TET_EDGES
                .iter()
                .map(|e| {
                    let (a, b) = (v[e[0]].min(v[e[1]]), v[e[0]].max(v[e[1]]));
                    let d =
                        crate::geom::sub(mesh.positions[a as usize], mesh.positions[b as usize]);
                    (crate::geom::dot(d, d).to_bits(), u32::MAX - a, u32::MAX - b)
                })
                .max()
                .expect("six edges")
        };
        // The shared edge table of the flagged tets' edges: every crossing,
        // sorted from the edge's lower-id vertex. An edge crossed twice is
        // split between its two crossings (at their midpoint, a point inside
        // the shape), unless that point lies within `CROSSING_SPLIT_MARGIN` of
        // an end; every other edge at its midpoint.
        let table = EdgeCrossings::build(
            EdgeCrossings::edges_of(mesh, &flags),
            &mesh.positions,
            &|a, b| tool.crossings(a, b),
        );
        let split_at = |a: u32, b: u32| -> Option<f64> {
            let c = table.get(a, b)?;
            let t = 0.5 * (c.first()? + c.get(1)?);
            (CROSSING_SPLIT_MARGIN..=1.0 - CROSSING_SPLIT_MARGIN)
                .contains(&t)
                .then_some(t)
        };
        let rank = |a: u32, b: u32| -> Rank {
            let (a, b) = (a.min(b), a.max(b));
            let d = crate::geom::sub(mesh.positions[a as usize], mesh.positions[b as usize]);
            (crate::geom::dot(d, d).to_bits(), u32::MAX - a, u32::MAX - b)
        };
        let base_v = mesh.positions.len() as u32;
        let mut cand: Vec<(Rank, u32, Vec<u32>)> = flags
            .par_iter()
            .filter_map(|&t0| {
                // A flagged tet with an edge crossed twice proposes it (the
                // longest such); the others follow the longest-edge path.
                let v = mesh.tets[t0 as usize];
                let twice = TET_EDGES
                    .iter()
                    .filter(|e| split_at(v[e[0]], v[e[1]]).is_some())
                    .map(|e| rank(v[e[0]], v[e[1]]))
                    .max();
                if let Some(e) = twice {
                    let ring = edge_ring(p, u32::MAX - e.1, u32::MAX - e.2, t0);
                    return Some((e, t0, ring));
                }
                let (mut e, mut t) = (longest(t0), t0);
                for _ in 0..256 {
                    let (a, b) = (u32::MAX - e.1, u32::MAX - e.2);
                    let ring = edge_ring(p, a, b, t);
                    let (best, bt) = ring
                        .iter()
                        .map(|&r| (longest(r), r))
                        .max()
                        .expect("ring holds start");
                    if best == e {
                        return Some((e, t, ring));
                    }
                    (e, t) = (best, bt);
                }
                None
            })
            .collect();
        cand.sort_unstable_by_key(|c| (c.0, c.1));
        cand.dedup_by_key(|c| c.0);
        cand.retain(|c| {
            rejected
                .binary_search(&(u32::MAX - c.0 .1, u32::MAX - c.0 .2))
                .is_err()
        });
        cand.reverse(); // longest first
        if cand.is_empty() {
            st.unresolved = flags.len();
            break;
        }
        st.rounds += 1;
        // Where each edge is split (from its lower-id end `a`).
        let between: Vec<Option<f64>> = cand
            .iter()
            .map(|(e, _, _)| split_at(u32::MAX - e.1, u32::MAX - e.2))
            .collect();
        let at_t: Vec<f64> = between.iter().map(|s| s.unwrap_or(0.5)).collect();
        // Positivity of the children, in parallel.
        let rings: Vec<Option<&Vec<u32>>> = cand
            .par_iter()
            .zip(&at_t)
            .map(|((e, _, ring), &s)| {
                let (a, b) = (u32::MAX - e.1, u32::MAX - e.2);
                let m = lerp(mesh.positions[a as usize], mesh.positions[b as usize], s);
                let pt = |v: u32| {
                    if v == base_v {
                        m
                    } else {
                        mesh.positions[v as usize]
                    }
                };
                let ok = ring.iter().all(|&r| {
                    halves(mesh.tets[r as usize], a, b, base_v)
                        .iter()
                        .all(|c| not_flat(&c.map(pt)))
                });
                ok.then_some(ring)
            })
            .collect();
        // Greedy independent set: no tet in two accepted rings.
        stamp.resize(mesh.tets.len(), 0);
        let mut accepted: Vec<usize> = Vec::new();
        let mut newly_rejected = false;
        for (i, r) in rings.iter().enumerate() {
            match r {
                None => {
                    rejected.push((u32::MAX - cand[i].0 .1, u32::MAX - cand[i].0 .2));
                    st.edges_rejected += 1;
                    newly_rejected = true;
                }
                Some(r) => {
                    if r.iter().all(|&t| stamp[t as usize] != st.rounds) {
                        for &t in r.iter() {
                            stamp[t as usize] = st.rounds;
                        }
                        accepted.push(i);
                    }
                }
            }
        }
        if newly_rejected {
            rejected.sort_unstable();
        }
        // Split: the first child replaces its parent, the second is appended.
        let mut split: Vec<u32> = Vec::new();
        let mut old_adj: Vec<[HalfFace; 4]> = Vec::new();
        let mut old_tets: Vec<[u32; 4]> = Vec::new();
        let mut created: Vec<u32> = Vec::new();
        let round_base = p.mesh.positions.len() as u32;
        let mut new_edges: Vec<(u32, u32)> = Vec::with_capacity(accepted.len());
        for &i in &accepted {
            let (a, b) = (u32::MAX - cand[i].0 .1, u32::MAX - cand[i].0 .2);
            let m = p.mesh.positions.len() as u32;
            let mid = lerp(
                p.mesh.positions[a as usize],
                p.mesh.positions[b as usize],
                at_t[i],
            );
            st.split_between_crossings += between[i].is_some() as usize;
            p.mesh.positions.push(mid);
            new_edges.push((a, b));
            vals.push(at(mid));
            for &t in &cand[i].2 {
                let tu = t as usize;
                let (tet, row) = (p.mesh.tets[tu], p.adjacency.neighbours[tu]);
                undo.rewrite(t, tet, row);
                split.push(t);
                old_adj.push(row);
                old_tets.push(tet);
                let [c1, c2] = halves(tet, a, b, m);
                p.mesh.tets[tu] = c1;
                created.push(t);
                let code = p.codes[tu];
                created.push(super::commit::push_child(p, tu, c2, code));
            }
        }
        st.edges_split += accepted.len();
        tracing::debug!(
            "refine round {}: {} flagged, {} terminal edges, {} split, {} tets",
            st.rounds,
            flags.len(),
            cand.len(),
            accepted.len(),
            p.mesh.tets.len()
        );
        // relink wants parents sorted, each with its row and its two children.
        let mut order: Vec<usize> = (0..split.len()).collect();
        order.sort_unstable_by_key(|&k| split[k]);
        let old_adj: Vec<[HalfFace; 4]> = order.iter().map(|&k| old_adj[k]).collect();
        let old_tets: Vec<[u32; 4]> = order.iter().map(|&k| old_tets[k]).collect();
        let kids: Vec<u32> = order
            .iter()
            .flat_map(|&k| [created[2 * k], created[2 * k + 1]])
            .collect();
        split = order.iter().map(|&k| split[k]).collect();
        let offsets: Vec<u32> = (0..=split.len() as u32).map(|i| 2 * i).collect();
        p.relink(
            &super::SplitParents {
                parents: &split,
                old_adj: &old_adj,
                old_tets: &old_tets,
                created: &kids,
                offsets: &offsets,
            },
            round_base,
            &new_edges,
            Some(undo.links()),
        );
        undo.end_round();
        touched.extend(split.iter().copied().filter(|&t| (t as usize) < n_start));
        let mut next = created;
        next.extend_from_slice(&flags);
        next.par_sort_unstable();
        next.dedup();
        pending = Some(next);
    }
    if p.mesh.tets.len() > n_start {
        undo.caches(p);
        touched.par_sort_unstable();
        touched.dedup();
        for &t in &touched {
            p.volumes.touch(t);
        }
        p.volumes.touch_from(n_start, p.mesh.tets.len());
        let mut created = touched.clone();
        created.extend(n_start as u32..p.mesh.tets.len() as u32);
        p.update_candidates(&[], &touched, &created, &[], n_start);
    }
    st
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::grid::box_mesh;

    #[test]
    fn edge_ring_finds_every_tet_around_interior_and_boundary_edges() {
        let m = box_mesh([3, 3, 3], [0.0; 3], [3.0; 3]);
        let p = Partition::new(m, Tolerances::default()).unwrap();
        for t in 0..p.mesh.tets.len() as u32 {
            let v = p.mesh.tets[t as usize];
            for e in TET_EDGES {
                let (a, b) = (v[e[0]], v[e[1]]);
                let mut ring = edge_ring(&p, a, b, t);
                ring.sort_unstable();
                let expect: Vec<u32> = (0..p.mesh.tets.len() as u32)
                    .filter(|&u| {
                        let w = p.mesh.tets[u as usize];
                        w.contains(&a) && w.contains(&b)
                    })
                    .collect();
                assert_eq!(ring, expect, "edge {a}-{b} from tet {t}");
            }
        }
    }

    /// Vertex chunks clear of the boundary take their box centre's value: every
    /// tet is flagged exactly as with each vertex's own value and clearance.
    #[test]
    fn clear_vertex_chunks_flag_the_same_tets() {
        use crate::partition::shape::{Cylinder, Sphere};
        // 32 vertices a side: Morton chunks of 1024 vertices are compact boxes.
        let mut m = box_mesh([31, 31, 31], [0.0; 3], [31.0; 3]);
        crate::mesh::order::reorder(&mut m);
        let mut p = Partition::new(m, Tolerances::default()).unwrap();
        p.refresh_vertex_boxes();
        let diag = p.mesh.bounds().diagonal();
        let shapes: [Box<dyn Shape>; 4] = [
            // Smaller than a tet: pokes, flagged.
            Box::new(Sphere {
                center: [5.3, 6.1, 5.7],
                radius: 0.45,
            }),
            Box::new(Sphere {
                center: [9.3, 8.8, 9.1],
                radius: 6.2,
            }),
            Box::new(Cylinder::new([3.1, 4.2, 2.5], [12.3, 11.7, 4.1], 2.3)),
            // Holds whole chunks inside.
            Box::new(Sphere {
                center: [15.6, 15.4, 15.7],
                radius: 19.0,
            }),
        ];
        for (k, shape) in shapes.iter().enumerate() {
            let shape = &**shape;
            let fast = vertex_values(&p, shape);
            let exact: Vec<(f64, f64)> = p
                .mesh
                .positions
                .iter()
                .map(|&x| (shape.value(x), shape.clearance(x)))
                .collect();
            let taken = fast.iter().zip(&exact).filter(|(a, b)| a != b).count();
            let inside = fast.iter().filter(|x| x.0 < 0.0 && x.1 == 0.0).count();
            assert!(
                taken >= super::super::VERTEX_CHUNK && (k != 3 || inside > 0),
                "shape {k}: only {taken} vertices ({inside} inside) took a box value"
            );
            let (mut n, tol, bound) = (0, p.tolerances, p.edge2_bound);
            for t in 0..p.mesh.tets.len() {
                let a = flagged(&p.mesh, &fast, t, shape, &tol, diag, bound);
                let b = flagged(&p.mesh, &exact, t, shape, &tol, diag, bound);
                assert_eq!(a, b, "shape {k}, tet {t}");
                n += b as usize;
            }
            assert!(k != 0 || n > 0, "the small sphere flags tets");
        }
    }

    #[test]
    fn halves_keep_orientation_and_tile_the_parent() {
        let pts = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 0.0],
        ];
        let [c1, c2] = halves([0, 1, 2, 3], 0, 1, 4);
        let vol = |t: [u32; 4]| {
            crate::geom::det6(
                pts[t[0] as usize],
                pts[t[1] as usize],
                pts[t[2] as usize],
                pts[t[3] as usize],
            )
        };
        assert!(vol(c1) > 0.0 && vol(c2) > 0.0);
        assert_eq!(vol(c1) + vol(c2), vol([0, 1, 2, 3]));
    }
}
