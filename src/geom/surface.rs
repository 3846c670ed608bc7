//! Triangle surfaces: tool grids, organ envelopes, tumours, vessels.

use super::{cross, sub, Aabb, KahanSum, P3};

/// An indexed triangle surface.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriSurface {
    /// Vertex positions.
    pub positions: Vec<P3>,
    /// Vertex indices of each triangle, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TriSurface {
    /// Bounding box.
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(&self.positions)
    }

    /// The corner points of every triangle.
    pub fn triangle_points(&self) -> Vec<[P3; 3]> {
        self.triangles
            .iter()
            .map(|t| t.map(|v| self.positions[v as usize]))
            .collect()
    }

    /// Total area.
    pub fn area(&self) -> f64 {
        let mut s = KahanSum::default();
        for t in &self.triangles {
            let p = t.map(|v| self.positions[v as usize]);
            s.add(0.5 * super::norm(cross(sub(p[1], p[0]), sub(p[2], p[0]))));
        }
        s.value()
    }

    /// Enclosed volume by the divergence theorem (meaningful for closed,
    /// consistently oriented surfaces; positive when normals point outward).
    pub fn volume(&self) -> f64 {
        let o = self.bounds().center();
        let mut s = KahanSum::default();
        for t in &self.triangles {
            let p = t.map(|v| self.positions[v as usize]);
            s.add(super::tet_volume(o, p[0], p[1], p[2]));
        }
        s.value()
    }

    /// How the triangles meet along their edges: the surface is closed and
    /// consistently oriented exactly when every edge is in two triangles that
    /// traverse it in opposite directions.
    pub fn edge_report(&self) -> EdgeReport {
        let mut directed: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .collect();
        directed.sort_unstable();
        let mut undirected: Vec<(u32, u32)> = directed
            .iter()
            .map(|&(a, b)| (a.min(b), a.max(b)))
            .collect();
        undirected.sort_unstable();
        let mut rep = EdgeReport::default();
        for run in undirected.chunk_by(|a, b| a == b) {
            rep.edges += 1;
            match run.len() {
                1 => rep.boundary += 1,
                2 => {}
                _ => rep.non_manifold += 1,
            }
        }
        rep.misoriented = directed
            .chunk_by(|a, b| a == b)
            .filter(|r| r.len() > 1)
            .count();
        rep.degenerate = self
            .triangles
            .iter()
            .filter(|t| t[0] == t[1] || t[1] == t[2] || t[0] == t[2])
            .count();
        rep
    }

    /// A geodesic sphere: the icosahedron with each face split into
    /// `frequency²` triangles, vertices pushed onto the sphere of `radius`
    /// around `center` (`20 · frequency²` triangles; 10 gives 2,000). Closed
    /// and outward; shared vertices are computed once (keyed by the
    /// icosahedron corners and integer weights), so no seam is left.
    pub fn geodesic_sphere(center: P3, radius: f64, frequency: u32) -> TriSurface {
        let f = frequency.max(1);
        let t = (1.0 + 5f64.sqrt()) / 2.0;
        let ico: [P3; 12] = [
            [-1.0, t, 0.0],
            [1.0, t, 0.0],
            [-1.0, -t, 0.0],
            [1.0, -t, 0.0],
            [0.0, -1.0, t],
            [0.0, 1.0, t],
            [0.0, -1.0, -t],
            [0.0, 1.0, -t],
            [t, 0.0, -1.0],
            [t, 0.0, 1.0],
            [-t, 0.0, -1.0],
            [-t, 0.0, 1.0],
        ];
        const FACES: [[usize; 3]; 20] = [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        let mut s = TriSurface::default();
        let mut ids: std::collections::BTreeMap<Vec<(usize, u32)>, u32> = Default::default();
        let mut vertex = |w: [(usize, u32); 3]| -> u32 {
            let mut key: Vec<(usize, u32)> = w.into_iter().filter(|x| x.1 > 0).collect();
            key.sort_unstable();
            if let Some(&i) = ids.get(&key) {
                return i;
            }
            let mut p = [0.0; 3];
            for &(v, k) in &key {
                p = super::add(p, super::scale(ico[v], k as f64 / f as f64));
            }
            let p = super::scale(p, radius / super::norm(p));
            let i = s.positions.len() as u32;
            s.positions.push(super::add(center, p));
            ids.insert(key, i);
            i
        };
        for [a, b, c] in FACES {
            // Point (i, j) of the face: weights (f − i − j, i, j) on (a, b, c).
            let mut at = |i: u32, j: u32| vertex([(a, f - i - j), (b, i), (c, j)]);
            for i in 0..f {
                for j in 0..f - i {
                    let (p, q, r) = (at(i, j), at(i + 1, j), at(i, j + 1));
                    s.triangles.push([p, q, r]);
                    if i + j + 1 < f {
                        let u = at(i + 1, j + 1);
                        s.triangles.push([q, u, r]);
                    }
                }
            }
        }
        s
    }

    /// Appends another surface.
    pub fn append(&mut self, o: &TriSurface) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&o.positions);
        self.triangles
            .extend(o.triangles.iter().map(|t| t.map(|v| v + base)));
    }
}

/// Edge figures of a [`TriSurface`] (see [`TriSurface::edge_report`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct EdgeReport {
    /// Distinct edges.
    pub edges: usize,
    /// Edges in one triangle only (holes).
    pub boundary: usize,
    /// Edges in more than two triangles.
    pub non_manifold: usize,
    /// Directed edges traversed by more than one triangle (flipped neighbours).
    pub misoriented: usize,
    /// Triangles with a repeated vertex.
    pub degenerate: usize,
}

impl EdgeReport {
    /// Closed, manifold and consistently oriented.
    pub fn is_closed(&self) -> bool {
        self.boundary == 0
            && self.non_manifold == 0
            && self.misoriented == 0
            && self.degenerate == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> TriSurface {
        TriSurface {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            triangles: vec![[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]],
        }
    }

    #[test]
    fn a_closed_tetrahedron_has_six_shared_edges() {
        let r = tetra().edge_report();
        assert_eq!(
            r,
            EdgeReport {
                edges: 6,
                ..Default::default()
            }
        );
        assert!(r.is_closed());
        assert!((tetra().volume() - 1.0 / 6.0).abs() < 1e-15);
    }

    #[test]
    fn holes_and_flipped_triangles_are_counted() {
        let mut open = tetra();
        open.triangles.pop();
        let r = open.edge_report();
        assert_eq!((r.boundary, r.misoriented), (3, 0));
        assert!(!r.is_closed());
        let mut flipped = tetra();
        flipped.triangles[0] = [1, 3, 2];
        let r = flipped.edge_report();
        assert_eq!((r.boundary, r.misoriented), (0, 3));
        assert!(!r.is_closed());
    }
    #[test]
    fn a_geodesic_sphere_is_closed_outward_and_round() {
        let s = TriSurface::geodesic_sphere([1.0, 2.0, 3.0], 10.0, 10);
        assert_eq!(s.triangles.len(), 2000);
        assert_eq!(s.positions.len(), 1002);
        assert!(s.edge_report().is_closed());
        let v = s.volume();
        let ball = 4.0 / 3.0 * std::f64::consts::PI * 1000.0;
        assert!(v > 0.98 * ball && v < ball, "{v} vs {ball}");
    }
}
