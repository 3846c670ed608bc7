//! Exhaustive validation of invariants 1 and 2 (DESIGN.md): the tets form a
//! conforming simplicial complex and every tet is positive by exact predicate.
//!
//! Checked: indices in range and distinct; every tet positive (exact `orient`);
//! no duplicate vertices or tets; every triangle shared by at most two tets, and
//! by two with opposite orientation; the boundary is a closed, consistently
//! oriented surface (every directed boundary edge is matched by its reverse); no
//! vertex lies on a boundary triangle or edge it does not belong to (the T-junction
//! a combinatorial check cannot see); the volume enclosed by the boundary equals
//! the tets' total volume; no unused vertices.

use super::adjacency::{opposite_orientation, Adjacency, HalfFace};
use super::{fmt_list, TetMesh};
use crate::geom::predicates::{self, orient, Sign};
use crate::geom::{Aabb, KahanSum, P3};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;

/// One kind of failure, with the elements involved (first few of each kind).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub enum Problem {
    /// A tet names a vertex index that does not exist.
    IndexOutOfRange {
        /// Offending tets.
        tets: Vec<usize>,
    },
    /// A tet repeats a vertex.
    RepeatedVertex {
        /// Offending tets.
        tets: Vec<usize>,
    },
    /// A coordinate is NaN, infinite or out of range.
    BadCoordinate {
        /// Offending vertices.
        vertices: Vec<usize>,
    },
    /// Tets whose exact orientation is not positive.
    NotPositive {
        /// Count.
        count: usize,
        /// First offenders.
        tets: Vec<usize>,
    },
    /// Distinct vertices with identical coordinates.
    DuplicateVertices {
        /// Count.
        count: usize,
        /// First pairs.
        pairs: Vec<(u32, u32)>,
    },
    /// Two tets with the same vertex set.
    DuplicateTets {
        /// Count.
        count: usize,
        /// First pairs.
        pairs: Vec<(u32, u32)>,
    },
    /// A triangle in three or more tets.
    NonManifoldFaces {
        /// Count.
        count: usize,
        /// First triangles (sorted vertex ids).
        faces: Vec<[u32; 3]>,
    },
    /// A triangle shared by two tets with the same orientation (they overlap).
    SameOrientation {
        /// Count.
        count: usize,
        /// First pairs of tets.
        pairs: Vec<(u32, u32)>,
    },
    /// Directed boundary edges without their reverse (holes, cracks, T-junctions).
    OpenBoundary {
        /// Count.
        count: usize,
        /// First directed edges.
        edges: Vec<(u32, u32)>,
    },
    /// A vertex lying on a boundary triangle (or its edge) it is not a corner of.
    TJunction {
        /// Count.
        count: usize,
        /// First (vertex, triangle as tet*4+face).
        hits: Vec<(u32, u32)>,
    },
    /// Enclosed volume and summed tet volume disagree.
    VolumeMismatch {
        /// Sum of tet volumes.
        tets: f64,
        /// Volume enclosed by the boundary (divergence theorem).
        boundary: f64,
    },
    /// Vertices no tet uses.
    UnusedVertices {
        /// Count.
        count: usize,
        /// First offenders.
        vertices: Vec<usize>,
    },
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Problem::IndexOutOfRange { tets } => write!(f, "tets with vertex indices out of range: {}", fmt_list(tets)),
            Problem::RepeatedVertex { tets } => write!(f, "tets repeating a vertex: {}", fmt_list(tets)),
            Problem::BadCoordinate { vertices } => write!(f, "vertices with NaN/inf/out-of-range coordinates: {}", fmt_list(vertices)),
            Problem::NotPositive { count, tets } => write!(f, "{count} tet(s) not positively oriented (exact orient3d): {}", fmt_list(tets)),
            Problem::DuplicateVertices { count, pairs } => write!(f, "{count} duplicate vertex pair(s): {pairs:?}"),
            Problem::DuplicateTets { count, pairs } => write!(f, "{count} duplicate tet pair(s): {pairs:?}"),
            Problem::NonManifoldFaces { count, faces } => write!(f, "{count} triangle(s) shared by more than two tets: {faces:?}"),
            Problem::SameOrientation { count, pairs } => write!(f, "{count} interior triangle(s) with the same orientation in both tets (tet pairs {pairs:?})"),
            Problem::OpenBoundary { count, edges } => write!(f, "boundary not closed and consistently oriented: {count} directed edge(s) without their reverse, first {edges:?}"),
            Problem::TJunction { count, hits } => write!(f, "{count} vertex/boundary-triangle contact(s) (T-junctions), first (vertex, tet*4+face) {hits:?}"),
            Problem::VolumeMismatch { tets, boundary } => write!(f, "tet volume {tets} differs from the volume enclosed by the boundary {boundary}"),
            Problem::UnusedVertices { count, vertices } => write!(f, "{count} vertex(es) used by no tet: {}", fmt_list(vertices)),
        }
    }
}

/// Result of [`validate`].
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// Number of vertices.
    pub vertices: usize,
    /// Number of tets.
    pub tets: usize,
    /// Interior triangles (shared by two tets).
    pub interior_faces: usize,
    /// Boundary triangles.
    pub boundary_faces: usize,
    /// Sum of tet volumes.
    pub volume: f64,
    /// Everything that failed; empty when valid.
    pub problems: Vec<Problem>,
}

impl Report {
    /// Whether every check passed.
    pub fn is_valid(&self) -> bool {
        self.problems.is_empty()
    }
}

const FIRST: usize = 8;

/// Pairs of distinct vertices with identical coordinates.
pub fn duplicate_vertices(positions: &[P3]) -> Vec<(u32, u32)> {
    let mut idx: Vec<u32> = (0..positions.len() as u32).collect();
    let cmp = |a: &u32, b: &u32| {
        let (p, q) = (positions[*a as usize], positions[*b as usize]);
        p[0].total_cmp(&q[0])
            .then(p[1].total_cmp(&q[1]))
            .then(p[2].total_cmp(&q[2]))
            .then(a.cmp(b))
    };
    idx.par_sort_unstable_by(cmp);
    idx.windows(2)
        .filter(|w| positions[w[0] as usize] == positions[w[1] as usize])
        .map(|w| (w[0], w[1]))
        .collect()
}

/// Pairs of tets (lower index first) that use the same four vertices in any order.
pub fn duplicate_tets(tets: &[[u32; 4]]) -> Vec<(u32, u32)> {
    let mut sorted: Vec<([u32; 4], u32)> = tets
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            let mut s = *t;
            s.sort_unstable();
            (s, i as u32)
        })
        .collect();
    sorted.par_sort_unstable();
    sorted
        .windows(2)
        .filter(|w| w[0].0 == w[1].0)
        .map(|w| (w[0].1, w[1].1))
        .collect()
}

/// Validates the mesh exhaustively. Never panics on bad input.
pub fn validate(mesh: &TetMesh) -> Report {
    let mut rep = Report {
        vertices: mesh.positions.len(),
        tets: mesh.tets.len(),
        ..Default::default()
    };
    let n = mesh.positions.len();
    // Structural checks first: later checks index positions.
    let bad_coord: Vec<usize> = (0..n)
        .filter(|&i| !predicates::valid_point(mesh.positions[i]))
        .take(FIRST)
        .collect();
    if !bad_coord.is_empty() {
        rep.problems.push(Problem::BadCoordinate {
            vertices: bad_coord,
        });
    }
    let oor: Vec<usize> = (0..mesh.tets.len())
        .filter(|&t| mesh.tets[t].iter().any(|&v| v as usize >= n))
        .take(FIRST)
        .collect();
    if !oor.is_empty() {
        rep.problems.push(Problem::IndexOutOfRange { tets: oor });
    }
    let rep_v: Vec<usize> = (0..mesh.tets.len())
        .filter(|&t| {
            let v = mesh.tets[t];
            (0..4).any(|a| (a + 1..4).any(|b| v[a] == v[b]))
        })
        .take(FIRST)
        .collect();
    if !rep_v.is_empty() {
        rep.problems.push(Problem::RepeatedVertex { tets: rep_v });
    }
    if mesh.materials.len() != mesh.tets.len() || !rep.problems.is_empty() {
        return rep;
    }
    // Positivity.
    let nonpos: Vec<usize> = (0..mesh.tets.len())
        .into_par_iter()
        .filter(|&t| {
            let p = mesh.tet_points(t);
            orient(p[0], p[1], p[2], p[3]) != Sign::Positive
        })
        .collect();
    if !nonpos.is_empty() {
        rep.problems.push(Problem::NotPositive {
            count: nonpos.len(),
            tets: nonpos[..nonpos.len().min(FIRST)].to_vec(),
        });
    }
    // Unused and duplicate vertices.
    let mut used = vec![false; n];
    for t in &mesh.tets {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let unused: Vec<usize> = (0..n).filter(|&i| !used[i]).collect();
    if !unused.is_empty() {
        rep.problems.push(Problem::UnusedVertices {
            count: unused.len(),
            vertices: unused[..unused.len().min(FIRST)].to_vec(),
        });
    }
    let dups = duplicate_vertices(&mesh.positions);
    if !dups.is_empty() {
        rep.problems.push(Problem::DuplicateVertices {
            count: dups.len(),
            pairs: dups[..dups.len().min(FIRST)].to_vec(),
        });
    }
    // Duplicate tets.
    let dup_t = duplicate_tets(&mesh.tets);
    if !dup_t.is_empty() {
        rep.problems.push(Problem::DuplicateTets {
            count: dup_t.len(),
            pairs: dup_t[..dup_t.len().min(FIRST)].to_vec(),
        });
    }
    // Faces.
    let (adj, nonmanifold) = Adjacency::build(mesh);
    if !nonmanifold.is_empty() {
        rep.problems.push(Problem::NonManifoldFaces {
            count: nonmanifold.len(),
            faces: nonmanifold.iter().take(FIRST).map(|f| f.vertices).collect(),
        });
    }
    let same: Vec<(u32, u32)> = (0..mesh.tets.len())
        .into_par_iter()
        .flat_map_iter(|t| {
            let adj = &adj;
            (0..4).filter_map(move |f| {
                let (u, g) = adj.across(t, f)?;
                (t < u && !opposite_orientation(mesh.face(t, f), mesh.face(u, g)))
                    .then_some((t as u32, u as u32))
            })
        })
        .collect();
    if !same.is_empty() {
        rep.problems.push(Problem::SameOrientation {
            count: same.len(),
            pairs: same[..same.len().min(FIRST)].to_vec(),
        });
    }
    let boundary = adj.boundary_faces();
    rep.boundary_faces = boundary.len();
    // Saturating: with duplicate tets a non-manifold face's tets are also counted
    // among the boundary faces.
    rep.interior_faces = (mesh.tets.len() * 4)
        .saturating_sub(boundary.len())
        .saturating_sub(nonmanifold.iter().map(|f| f.tets.len()).sum::<usize>())
        / 2;
    // Closed, consistently oriented boundary: each directed edge once, with its reverse.
    let mut directed: Vec<(u32, u32)> = boundary
        .par_iter()
        .flat_map_iter(|&id| {
            let f = mesh.half_face(id);
            [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])]
        })
        .collect();
    directed.par_sort_unstable();
    let mut open = Vec::new();
    let mut open_count = 0usize;
    for (i, &(a, b)) in directed.iter().enumerate() {
        let repeated = (i > 0 && directed[i - 1] == (a, b)) || directed.get(i + 1) == Some(&(a, b));
        if repeated || directed.binary_search(&(b, a)).is_err() {
            open_count += 1;
            if open.len() < FIRST {
                open.push((a, b));
            }
        }
    }
    if open_count > 0 {
        rep.problems.push(Problem::OpenBoundary {
            count: open_count,
            edges: open,
        });
    }
    // T-junctions on the boundary (geometric).
    let hits = boundary_contacts(mesh, &boundary);
    if !hits.is_empty() {
        rep.problems.push(Problem::TJunction {
            count: hits.len(),
            hits: hits[..hits.len().min(FIRST)].to_vec(),
        });
    }
    // Volume: tets vs enclosed by the boundary.
    let volume = mesh.volume();
    rep.volume = volume;
    let mut enclosed = KahanSum::default();
    for &id in &boundary {
        let f = mesh.half_face(id);
        let p = [
            mesh.positions[f[0] as usize],
            mesh.positions[f[1] as usize],
            mesh.positions[f[2] as usize],
        ];
        // Relative to a fixed origin near the mesh to limit cancellation.
        let o = mesh.positions[mesh.tets[0][0] as usize];
        enclosed.add(crate::geom::tet_volume(o, p[0], p[1], p[2]));
    }
    let enclosed = enclosed.value();
    if (enclosed - volume).abs() > 1e-9 * volume.abs().max(f64::MIN_POSITIVE) {
        rep.problems.push(Problem::VolumeMismatch {
            tets: volume,
            boundary: enclosed,
        });
    }
    rep
}

/// Vertices that lie exactly on a boundary triangle (interior or edge) of which
/// they are not a corner. Uses a uniform grid over the boundary triangles and
/// exact predicates; cost grows with the boundary size.
pub fn boundary_contacts(mesh: &TetMesh, boundary: &[HalfFace]) -> Vec<(u32, u32)> {
    if boundary.is_empty() {
        return Vec::new();
    }
    let tri = |id: HalfFace| mesh.half_face(id);
    let mut verts: Vec<u32> = boundary.iter().flat_map(|&id| tri(id)).collect();
    verts.par_sort_unstable();
    verts.dedup();
    let bb = Aabb::from_points(verts.iter().map(|&v| &mesh.positions[v as usize]));
    let area_per = (bb.extent()[0] * bb.extent()[1]
        + bb.extent()[1] * bb.extent()[2]
        + bb.extent()[0] * bb.extent()[2])
        * 2.0
        / boundary.len() as f64;
    let cell = (area_per.sqrt() * 2.0)
        .max(bb.diagonal() * 1e-6)
        .max(f64::MIN_POSITIVE);
    let key = |p: P3| -> (i64, i64, i64) {
        (
            ((p[0] - bb.min[0]) / cell).floor() as i64,
            ((p[1] - bb.min[1]) / cell).floor() as i64,
            ((p[2] - bb.min[2]) / cell).floor() as i64,
        )
    };
    let mut grid: HashMap<(i64, i64, i64), Vec<HalfFace>> = HashMap::new();
    for &id in boundary {
        let f = tri(id);
        let b = Aabb::from_points(f.iter().map(|&v| &mesh.positions[v as usize]));
        let (lo, hi) = (key(b.min), key(b.max));
        for x in lo.0..=hi.0 {
            for y in lo.1..=hi.1 {
                for z in lo.2..=hi.2 {
                    grid.entry((x, y, z)).or_default().push(id);
                }
            }
        }
    }
    let mut hits: Vec<(u32, u32)> = verts
        .par_iter()
        .flat_map_iter(|&v| {
            let p = mesh.positions[v as usize];
            let cands = grid.get(&key(p)).map(|c| c.as_slice()).unwrap_or(&[]);
            cands
                .iter()
                .filter(move |&&id| {
                    let f = tri(id);
                    !f.contains(&v)
                        && point_on_triangle(
                            p,
                            mesh.positions[f[0] as usize],
                            mesh.positions[f[1] as usize],
                            mesh.positions[f[2] as usize],
                        )
                })
                .map(move |&id| (v, id.packed()))
                .collect::<Vec<_>>()
        })
        .collect();
    hits.sort_unstable();
    hits
}

/// Whether `p` lies exactly in the closed triangle `a b c` (exact predicates).
pub fn point_on_triangle(p: P3, a: P3, b: P3, c: P3) -> bool {
    if orient(a, b, c, p) != Sign::Zero {
        return false;
    }
    // Project on a plane where the triangle is not degenerate.
    for (i, j) in [(0, 1), (1, 2), (0, 2)] {
        let s = predicates::orient2_axes(a, b, c, i, j);
        if s == Sign::Zero {
            continue;
        }
        let s1 = predicates::orient2_axes(a, b, p, i, j);
        let s2 = predicates::orient2_axes(b, c, p, i, j);
        let s3 = predicates::orient2_axes(c, a, p, i, j);
        return [s1, s2, s3].iter().all(|&x| x == s || x == Sign::Zero);
    }
    // Degenerate triangle: not a valid boundary face; leave it to other checks.
    false
}
