//! The shared edge table of a shape: every crossing of each edge with the
//! shape's boundary, held once per edge in a sorted bucket.
//!
//! An edge is keyed by its two vertex ids `(low, high)`; its bucket holds the
//! parameters `t` in `(0, 1)` of all its crossings along `low → high`, sorted
//! by distance from the lower-id vertex, so every tet around the edge reads the
//! same crossings in the same order whichever way it lists the edge. (For the
//! convex shapes a bucket holds at most two.) Refinement reads it to split an
//! edge between two consecutive crossings.

use super::shape::Crossings;
use crate::geom::P3;
use rayon::prelude::*;

/// Below this many edges the table is built on the calling thread: most
/// refinement rounds flag a few tets, where handing work to the pool costs
/// more than the work (the result is the same either way).
const SMALL: usize = 8192;

/// Sorted crossing buckets for a sorted set of edges (compressed rows: the
/// crossings of edge `i` are `t[start[i]..start[i + 1]]`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EdgeCrossings {
    edges: Vec<(u32, u32)>,
    start: Vec<u32>,
    t: Vec<f64>,
}

impl EdgeCrossings {
    /// The crossings of each edge in `edges` (each `(low, high)` with
    /// `low < high`, sorted and without repeats) with `shape`'s boundary.
    pub fn build(
        edges: Vec<(u32, u32)>,
        positions: &[P3],
        crossings: &(dyn Fn(P3, P3) -> Crossings + Sync),
    ) -> EdgeCrossings {
        debug_assert!(edges.windows(2).all(|w| w[0] < w[1]) && edges.iter().all(|e| e.0 < e.1));
        let one = |&(a, b): &(u32, u32)| crossings(positions[a as usize], positions[b as usize]);
        let per: Vec<Crossings> = if edges.len() < SMALL {
            edges.iter().map(one).collect()
        } else {
            edges.par_iter().map(one).collect()
        };
        let mut start = Vec::with_capacity(edges.len() + 1);
        let mut t = Vec::new();
        start.push(0u32);
        for c in &per {
            t.extend_from_slice(c.as_slice());
            start.push(t.len() as u32);
        }
        EdgeCrossings { edges, start, t }
    }

    /// The edges of the tets `tets` of `mesh`, sorted and without repeats.
    pub fn edges_of(mesh: &crate::mesh::TetMesh, tets: &[u32]) -> Vec<(u32, u32)> {
        let of = |&t: &u32| {
            let v = mesh.tets[t as usize];
            crate::mesh::TET_EDGES.map(|[i, j]| (v[i].min(v[j]), v[i].max(v[j])))
        };
        let mut e: Vec<(u32, u32)>;
        if tets.len() * 6 < SMALL {
            e = tets.iter().flat_map(of).collect();
            e.sort_unstable();
        } else {
            e = tets.par_iter().flat_map_iter(of).collect();
            e.par_sort_unstable();
        }
        e.dedup();
        e
    }

    /// Number of edges held.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// Whether no edge is held.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// The crossings of edge `a b` (either order) as parameters from its
    /// lower-id vertex, increasing; `None` when the edge is not in the table.
    pub fn get(&self, a: u32, b: u32) -> Option<&[f64]> {
        let i = self.edges.binary_search(&(a.min(b), a.max(b))).ok()?;
        Some(&self.t[self.start[i] as usize..self.start[i + 1] as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::partition::shape::{Shape, Sphere};

    #[test]
    fn buckets_hold_every_crossing_sorted_from_the_lower_id_vertex() {
        // A unit sphere at the origin; vertex 3 has the lowest id on the edge
        // that passes through the sphere, so its crossings are read from it.
        let pos = [
            [-2.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [5.0, 5.0, 5.0],
            [2.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
        ];
        let s = Sphere {
            center: [0.0; 3],
            radius: 1.0,
        };
        let tab = EdgeCrossings::build(vec![(0, 2), (0, 4), (1, 3), (3, 4)], &pos, &|a, b| {
            s.crossings(a, b)
        });
        assert_eq!(tab.len(), 4);
        // Both ends outside, no crossing.
        assert_eq!(tab.get(2, 0), Some(&[][..]));
        // From (−2,0,0) to (0.5,0,0): one crossing at x = −1.
        let c = tab.get(4, 0).unwrap();
        assert_eq!(c.len(), 1);
        assert!((c[0] - 1.0 / 2.5).abs() < 1e-15);
        // From the centre out: one crossing, half way.
        assert!((tab.get(3, 1).unwrap()[0] - 0.5).abs() < 1e-15);
        // From (2,0,0) (id 3) to (0.5,0,0) (id 4): one crossing at x = 1.
        assert!((tab.get(4, 3).unwrap()[0] - 1.0 / 1.5).abs() < 1e-15);
        assert_eq!(tab.get(1, 2), None);
        // An edge through the sphere: two crossings, sorted from its low end.
        let pos2 = [[3.0, 0.1, 0.0], [-3.0, 0.1, 0.0]];
        let tab2 = EdgeCrossings::build(vec![(0, 1)], &pos2, &|a, b| s.crossings(a, b));
        let c = tab2.get(1, 0).unwrap();
        assert_eq!(c.len(), 2);
        assert!(c[0] < c[1]);
        // x(t) = 3 − 6t: the first crossing from vertex 0 is at x ≈ +0.995.
        let x0 = 3.0 - 6.0 * c[0];
        assert!((x0 - (1.0f64 - 0.01).sqrt()).abs() < 1e-12, "{x0}");
        let m = crate::mesh::TetMesh {
            positions: pos.to_vec(),
            tets: vec![[3, 1, 2, 0], [1, 2, 0, 4]],
            materials: vec![0, 0],
        };
        assert_eq!(
            EdgeCrossings::edges_of(&m, &[1, 0]),
            vec![
                (0, 1),
                (0, 2),
                (0, 3),
                (0, 4),
                (1, 2),
                (1, 3),
                (1, 4),
                (2, 3),
                (2, 4)
            ]
        );
    }
}
