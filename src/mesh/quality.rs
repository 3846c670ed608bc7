//! Element quality figures.
//!
//! The quality measure is the normalized volume–edge-length ratio
//! `q = 6·√2·V / l_rms³` (`l_rms` the root mean square of the six edge lengths):
//! 1 for the regular tet, 0 for a flat one, and it goes to 0 for every kind of
//! degenerate tet (needles, wedges, slivers, caps), unlike the aspect ratio of
//! edges alone.

use super::{adjacency::Adjacency, TetMesh, TET_EDGES, TET_FACES};
use crate::geom::{cross, dot, norm, sub, KahanSum, P3};
use rayon::prelude::*;
use serde::Serialize;

/// A tet whose smallest dihedral angle is below this many degrees is a sliver.
pub const SLIVER_DIHEDRAL_DEG: f64 = 5.0;

/// Quality `q = 6·√2·V / l_rms³` of a tet (1 for the regular tet).
pub fn tet_quality(p: [P3; 4]) -> f64 {
    let v = crate::geom::tet_volume(p[0], p[1], p[2], p[3]);
    let mut s = 0.0;
    for e in TET_EDGES {
        let d = sub(p[e[0]], p[e[1]]);
        s += dot(d, d);
    }
    let l = (s / 6.0).sqrt();
    if l == 0.0 {
        return 0.0;
    }
    6.0 * std::f64::consts::SQRT_2 * v / (l * l * l)
}

/// Per edge (in `TET_EDGES` order), the two faces holding it: the faces
/// opposite the other two vertices, in increasing order (`o1 = 6 − e0 − e1 − o0`).
const EDGE_FACES: [[usize; 2]; 6] = {
    let mut out = [[0usize; 2]; 6];
    let mut k = 0;
    while k < 6 {
        let e = TET_EDGES[k];
        let mut o0 = 0;
        while o0 == e[0] || o0 == e[1] {
            o0 += 1;
        }
        out[k] = [o0, 6 - e[0] - e[1] - o0];
        k += 1;
    }
    out
};

/// Outward normal of each face (opposite vertex k) and its length.
#[inline]
fn face_normals(p: [P3; 4]) -> ([P3; 4], [f64; 4]) {
    let n: [P3; 4] = TET_FACES.map(|f| cross(sub(p[f[1]], p[f[0]]), sub(p[f[2]], p[f[0]])));
    (n, n.map(norm))
}

/// Cosine of the exterior angle between the normals of faces `o0` and `o1`
/// (1 when one is degenerate).
#[inline]
fn normal_cosine(n: &[P3; 4], len: &[f64; 4], [o0, o1]: [usize; 2]) -> f64 {
    let d = len[o0] * len[o1];
    if d > 0.0 {
        (dot(n[o0], n[o1]) / d).clamp(-1.0, 1.0)
    } else {
        1.0
    }
}

/// Cosines of the six exterior angles between face normals, in `TET_EDGES`
/// order: the interior dihedral angle at edge k is `180° − acos(c[k])`.
fn normal_cosines(p: [P3; 4]) -> [f64; 6] {
    let (n, len) = face_normals(p);
    EDGE_FACES.map(|e| normal_cosine(&n, &len, e))
}

/// The six interior dihedral angles of a tet in degrees, in `TET_EDGES` order.
pub fn dihedral_angles_deg(p: [P3; 4]) -> [f64; 6] {
    normal_cosines(p).map(|c| 180.0 - c.acos().to_degrees())
}

/// The smallest interior dihedral angle of a tet in degrees: one `acos` instead
/// of six (the angle falls as the normals' cosine falls). The smallest cosine
/// is taken as it is computed, without an array: this is the hot loop of every
/// cut's figures.
#[inline]
pub fn min_dihedral_angle_deg(p: [P3; 4]) -> f64 {
    dihedral_of_cosine(min_normal_cosine(p))
}

/// The smallest of a tet's six normal cosines: the smallest dihedral angle is
/// [`dihedral_of_cosine`] of it, so the smallest angle over many tets needs
/// one `acos`, of their smallest cosine.
#[inline]
pub fn min_normal_cosine(p: [P3; 4]) -> f64 {
    let (n, len) = face_normals(p);
    let mut c = f64::INFINITY;
    for e in EDGE_FACES {
        c = c.min(normal_cosine(&n, &len, e));
    }
    c
}

/// The interior dihedral angle (degrees) whose face normals have cosine `c`
/// (decreasing in `c`).
#[inline]
pub fn dihedral_of_cosine(c: f64) -> f64 {
    180.0 - c.acos().to_degrees()
}

/// Summary of a mesh's quality.
#[derive(Clone, Debug, Serialize)]
pub struct QualitySummary {
    /// Smallest dihedral angle over all tets, degrees.
    pub min_dihedral_deg: f64,
    /// Largest dihedral angle over all tets, degrees.
    pub max_dihedral_deg: f64,
    /// Smallest quality.
    pub min_quality: f64,
    /// Mean quality.
    pub mean_quality: f64,
    /// Histogram of quality in ten bins `[0,0.1), …, [0.9,1]`.
    pub quality_histogram: [usize; 10],
    /// Tets with a dihedral angle below [`SLIVER_DIHEDRAL_DEG`].
    pub slivers: usize,
    /// Smallest tet volume.
    pub min_volume: f64,
    /// Name of the quality measure.
    pub measure: &'static str,
}

#[derive(Clone, Copy)]
struct Acc {
    min_d: f64,
    max_d: f64,
    min_q: f64,
    sum_q: KahanSum,
    hist: [usize; 10],
    slivers: usize,
    min_v: f64,
}

impl Acc {
    fn new() -> Self {
        Acc {
            min_d: f64::INFINITY,
            max_d: f64::NEG_INFINITY,
            min_q: f64::INFINITY,
            sum_q: KahanSum::default(),
            hist: [0; 10],
            slivers: 0,
            min_v: f64::INFINITY,
        }
    }
    fn add(&mut self, p: [P3; 4]) {
        let d = dihedral_angles_deg(p);
        let (lo, hi) = d
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        self.min_d = self.min_d.min(lo);
        self.max_d = self.max_d.max(hi);
        if lo < SLIVER_DIHEDRAL_DEG {
            self.slivers += 1;
        }
        let q = tet_quality(p);
        self.min_q = self.min_q.min(q);
        self.sum_q.add(q);
        self.hist[((q * 10.0).floor().max(0.0) as usize).min(9)] += 1;
        self.min_v = self
            .min_v
            .min(crate::geom::tet_volume(p[0], p[1], p[2], p[3]));
    }
    fn merge(mut self, o: Acc) -> Acc {
        self.min_d = self.min_d.min(o.min_d);
        self.max_d = self.max_d.max(o.max_d);
        self.min_q = self.min_q.min(o.min_q);
        self.sum_q.merge(o.sum_q);
        for k in 0..10 {
            self.hist[k] += o.hist[k];
        }
        self.slivers += o.slivers;
        self.min_v = self.min_v.min(o.min_v);
        self
    }
}

/// Quality summary over the tets listed in `ids` (all tets when `None`).
pub fn summarize(mesh: &TetMesh, ids: Option<&[u32]>) -> QualitySummary {
    let n = ids.map_or(mesh.tets.len(), |v| v.len());
    let get = |i: usize| ids.map_or(i, |v| v[i] as usize);
    let parts: Vec<Acc> = super::chunk_ranges(n)
        .map(|r| {
            let mut a = Acc::new();
            for i in r {
                a.add(mesh.tet_points(get(i)));
            }
            a
        })
        .collect();
    let a = parts.into_iter().fold(Acc::new(), Acc::merge);
    QualitySummary {
        min_dihedral_deg: if n > 0 { a.min_d } else { 0.0 },
        max_dihedral_deg: if n > 0 { a.max_d } else { 0.0 },
        min_quality: if n > 0 { a.min_q } else { 0.0 },
        mean_quality: if n > 0 {
            a.sum_q.value() / n as f64
        } else {
            0.0
        },
        quality_histogram: a.hist,
        slivers: a.slivers,
        min_volume: if n > 0 { a.min_v } else { 0.0 },
        measure: "6*sqrt(2)*V/l_rms^3 (1 = regular tet)",
    }
}

/// Total area of the boundary triangles.
pub fn boundary_area(mesh: &TetMesh, adj: &Adjacency) -> f64 {
    let mut s = KahanSum::default();
    for id in adj.boundary_faces() {
        let f = mesh.half_face(id);
        let p = f.map(|v| mesh.positions[v as usize]);
        s.add(0.5 * norm(cross(sub(p[1], p[0]), sub(p[2], p[0]))));
    }
    s.value()
}

/// Per-tet qualities (parallel).
pub fn qualities(mesh: &TetMesh) -> Vec<f64> {
    (0..mesh.tets.len())
        .into_par_iter()
        .map(|t| tet_quality(mesh.tet_points(t)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_tet_has_quality_one() {
        let p = [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ];
        let o = if crate::geom::det6(p[0], p[1], p[2], p[3]) > 0.0 {
            p
        } else {
            [p[0], p[2], p[1], p[3]]
        };
        assert!((tet_quality(o) - 1.0).abs() < 1e-12);
        for a in dihedral_angles_deg(o) {
            assert!((a - 70.528_779_365_509_3).abs() < 1e-9, "{a}");
        }
    }

    #[test]
    fn corner_tet_angles() {
        let p = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let d = dihedral_angles_deg(p);
        // Edges at the origin corner are right angles.
        assert!(
            (d[0] - 90.0).abs() < 1e-9 && (d[1] - 90.0).abs() < 1e-9 && (d[2] - 90.0).abs() < 1e-9
        );
        assert!(tet_quality(p) > 0.5 && tet_quality(p) < 1.0);
    }

    #[test]
    fn edge_faces_are_the_two_faces_holding_each_edge() {
        for (e, f) in TET_EDGES.iter().zip(EDGE_FACES) {
            assert!(f[0] < f[1], "{e:?}: {f:?}");
            for o in f {
                assert!(TET_FACES[o].contains(&e[0]) && TET_FACES[o].contains(&e[1]));
            }
        }
    }

    #[test]
    fn min_dihedral_is_the_smallest_of_the_six() {
        let tets = [
            [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [[0.0; 3], [3.0, 0.1, 0.0], [0.2, 1.0, 0.0], [0.5, 0.4, 0.05]],
            [
                [0.0; 3],
                [1.0, 0.0, 0.0],
                [0.5, 1e-3, 0.0],
                [0.5, 0.0, 1e-3],
            ],
        ];
        for p in tets {
            let all = dihedral_angles_deg(p)
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            assert!((min_dihedral_angle_deg(p) - all).abs() < 1e-9, "{p:?}");
        }
    }
}
