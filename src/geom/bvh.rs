//! A bounding-volume hierarchy over the triangles of a tool surface.
//!
//! Built per operation (a tool the pen bends changes every frame), so it is
//! built the simple way that is fast for a few thousand triangles: triangles are
//! sorted by centroid along the longest axis of their node's box and split at
//! the median, down to leaves of at most [`LEAF`] triangles. Boxes are `f64` and
//! hold their triangles' corners exactly, so a query that skips a box never
//! skips a triangle an exact test would have found. The layout is flat
//! (children after their parent, leaves pointing at a run of `order`), and the
//! build and every query visit nodes in a fixed order: the same answers on any
//! thread.
//!
//! (Hand-written rather than taken from a crate: the crates at hand store boxes
//! in `f32`, which rounds corners inward, and none exposes its nodes, which the
//! nearest-point search with its own pruning needs.)

use super::{Aabb, P3};

/// Most triangles in a leaf.
pub const LEAF: usize = 4;

/// One node: a box and either two children or a run of triangles.
#[derive(Clone, Debug, PartialEq)]
struct Node {
    bounds: Aabb,
    /// Leaf: first index into `order`; inner: the right child (the left child
    /// is the next node).
    first: u32,
    /// Triangles in the leaf; 0 for an inner node.
    count: u32,
}

/// The hierarchy over a list of triangles given by their corner points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

impl Bvh {
    /// Builds the hierarchy over `tris` (corner points per triangle).
    pub fn build(tris: &[[P3; 3]]) -> Bvh {
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let cent: Vec<P3> = tris
            .iter()
            .map(|t| [0, 1, 2].map(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0))
            .collect();
        let mut bvh = Bvh {
            nodes: Vec::with_capacity(2 * tris.len() / LEAF + 1),
            order: Vec::new(),
        };
        if !tris.is_empty() {
            bvh.split(tris, &cent, &mut order, 0);
        }
        bvh.order = order;
        bvh
    }

    /// Builds the node for `order[lo..lo + ids.len()]` (the slice `ids`).
    fn split(&mut self, tris: &[[P3; 3]], cent: &[P3], ids: &mut [u32], lo: usize) {
        let bounds = ids.iter().fold(Aabb::EMPTY, |b, &t| {
            b.union(&Aabb::from_points(&tris[t as usize]))
        });
        let me = self.nodes.len();
        self.nodes.push(Node {
            bounds,
            first: lo as u32,
            count: ids.len() as u32,
        });
        if ids.len() <= LEAF {
            return;
        }
        let e = bounds.extent();
        let axis = (0..3)
            .max_by(|&a, &b| e[a].total_cmp(&e[b]))
            .expect("three axes");
        ids.sort_unstable_by(|&a, &b| {
            cent[a as usize][axis]
                .total_cmp(&cent[b as usize][axis])
                .then(a.cmp(&b))
        });
        let mid = ids.len() / 2;
        let (left, right) = ids.split_at_mut(mid);
        self.split(tris, cent, left, lo);
        let r = self.nodes.len() as u32;
        self.split(tris, cent, right, lo + mid);
        self.nodes[me].first = r;
        self.nodes[me].count = 0;
    }

    /// Box of every triangle (empty for no triangles).
    pub fn bounds(&self) -> Aabb {
        self.nodes.first().map_or(Aabb::EMPTY, |n| n.bounds)
    }

    /// Nodes in the hierarchy.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Calls `f` with every triangle whose leaf box passes `keep` (a test on a
    /// node's box that must hold for every box holding a wanted triangle), in a
    /// fixed order.
    pub fn visit(&self, keep: impl Fn(&Aabb) -> bool, mut f: impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i];
            if !keep(&n.bounds) {
                continue;
            }
            if n.count > 0 {
                let r = n.first as usize..(n.first + n.count) as usize;
                for &t in &self.order[r] {
                    f(t);
                }
            } else {
                stack.push(n.first as usize);
                stack.push(i + 1);
            }
        }
    }

    /// One value per node folded up from its triangles (`leaf` per triangle,
    /// `merge` of two), indexed as [`Bvh::visit_nodes`] names nodes.
    pub fn fold<T: Clone>(&self, leaf: impl Fn(u32) -> T, merge: impl Fn(&T, &T) -> T) -> Vec<T> {
        let mut out: Vec<Option<T>> = vec![None; self.nodes.len()];
        // Children come after their parent: fold from the back.
        for i in (0..self.nodes.len()).rev() {
            let n = &self.nodes[i];
            let v = if n.count > 0 {
                let r = n.first as usize..(n.first + n.count) as usize;
                let mut it = self.order[r].iter().map(|&t| leaf(t));
                let first = it.next().expect("a leaf holds a triangle");
                it.fold(first, |a, b| merge(&a, &b))
            } else {
                let (l, r) = (i + 1, n.first as usize);
                merge(
                    out[l].as_ref().expect("child folded"),
                    out[r].as_ref().expect("child folded"),
                )
            };
            out[i] = Some(v);
        }
        out.into_iter()
            .map(|v| v.expect("every node folded"))
            .collect()
    }

    /// Walks the hierarchy: `descend(i, box)` says whether to open node `i`
    /// (when it does not, the node is taken whole by the caller); the triangles
    /// of opened leaves go to `f`.
    pub fn visit_nodes(
        &self,
        mut descend: impl FnMut(usize, &Aabb) -> bool,
        mut f: impl FnMut(u32),
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i];
            if !descend(i, &n.bounds) {
                continue;
            }
            if n.count > 0 {
                for &t in &self.order[n.first as usize..(n.first + n.count) as usize] {
                    f(t);
                }
            } else {
                stack.push(n.first as usize);
                stack.push(i + 1);
            }
        }
    }

    /// Triangles whose box may overlap box `b` (a superset of those that touch it).
    pub fn overlapping(&self, b: &Aabb, f: impl FnMut(u32)) {
        self.visit(|n| n.overlaps(b), f);
    }

    /// Whether some triangle's box may overlap box `b` (stops at the first).
    pub fn any_overlapping(&self, b: &Aabb) -> bool {
        let hit = std::cell::Cell::new(false);
        self.visit(|n| !hit.get() && n.overlaps(b), |_| hit.set(true));
        hit.get()
    }

    /// Triangles whose box the closed segment `a → b` may meet.
    pub fn along_segment(&self, a: P3, b: P3, f: impl FnMut(u32)) {
        let seg = Aabb::from_points(&[a, b]);
        self.visit(|n| n.overlaps(&seg) && segment_may_meet(a, b, n), f);
    }

    /// The triangle nearest `p` and its squared distance, by `dist2(p, t)`
    /// (`None` for no triangles). Ties go to the triangle met first in the fixed
    /// order.
    pub fn nearest(&self, p: P3, dist2: impl Fn(u32) -> f64) -> Option<(u32, f64)> {
        let mut best: Option<(u32, f64)> = None;
        let mut stack: Vec<(usize, f64)> = vec![(0, box_dist2(p, &self.nodes.first()?.bounds))];
        while let Some((i, d)) = stack.pop() {
            if best.is_some_and(|(_, b)| d > b) {
                continue;
            }
            let n = &self.nodes[i];
            if n.count > 0 {
                for &t in &self.order[n.first as usize..(n.first + n.count) as usize] {
                    let d = dist2(t);
                    if best.is_none_or(|(_, b)| d < b) {
                        best = Some((t, d));
                    }
                }
            } else {
                let (l, r) = (i + 1, n.first as usize);
                let (dl, dr) = (
                    box_dist2(p, &self.nodes[l].bounds),
                    box_dist2(p, &self.nodes[r].bounds),
                );
                // The nearer child is searched first (pushed last).
                if dl <= dr {
                    stack.push((r, dr));
                    stack.push((l, dl));
                } else {
                    stack.push((l, dl));
                    stack.push((r, dr));
                }
            }
        }
        best
    }
}

/// Squared distance from `p` to the closed box `b` (0 inside).
pub fn box_dist2(p: P3, b: &Aabb) -> f64 {
    (0..3)
        .map(|k| {
            let d = (b.min[k] - p[k]).max(p[k] - b.max[k]).max(0.0);
            d * d
        })
        .sum()
}

/// Whether segment `a → b` may meet box `n`: the slab test, widened by a
/// relative margin far above its rounding so that it never says no to a
/// segment that touches the box.
fn segment_may_meet(a: P3, b: P3, n: &Aabb) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        let pad = 1e-9 * (n.max[k] - n.min[k] + a[k].abs() + b[k].abs() + 1e-300);
        let (lo, hi) = (n.min[k] - pad, n.max[k] + pad);
        let d = b[k] - a[k];
        if d == 0.0 {
            if a[k] < lo || a[k] > hi {
                return false;
            }
            continue;
        }
        let (u, v) = ((lo - a[k]) / d, (hi - a[k]) / d);
        let (u, v) = if u <= v { (u, v) } else { (v, u) };
        t0 = t0.max(u);
        t1 = t1.min(v);
        if t0 > t1 {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::distance::closest_on_triangle;
    use crate::geom::sub;

    fn soup(n: usize) -> Vec<[P3; 3]> {
        // A deterministic scatter of small triangles.
        let mut s = 12345u64;
        let mut r = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let c = [r() * 100.0, r() * 100.0, r() * 100.0];
                [0, 1, 2].map(|_| [c[0] + r() * 5.0, c[1] + r() * 5.0, c[2] + r() * 5.0])
            })
            .collect()
    }

    #[test]
    fn queries_agree_with_brute_force() {
        let tris = soup(700);
        let bvh = Bvh::build(&tris);
        assert!(bvh.node_count() >= 700 / LEAF);
        let d2 = |p: P3, t: u32| {
            let q = closest_on_triangle(p, &tris[t as usize]);
            let d = sub(p, q);
            crate::geom::dot(d, d)
        };
        for p in [[50.0, 50.0, 50.0], [-20.0, 3.0, 140.0], [10.0, 90.0, 0.0]] {
            let (t, d) = bvh.nearest(p, |t| d2(p, t)).unwrap();
            let brute = (0..700u32).map(|t| d2(p, t)).fold(f64::INFINITY, f64::min);
            assert_eq!(d, brute, "nearest to {p:?}: triangle {t}");
        }
        let b = Aabb {
            min: [20.0, 20.0, 20.0],
            max: [40.0, 30.0, 60.0],
        };
        let mut got = Vec::new();
        bvh.overlapping(&b, |t| got.push(t));
        got.sort_unstable();
        let want: Vec<u32> = (0..700u32)
            .filter(|&t| Aabb::from_points(&tris[t as usize]).overlaps(&b))
            .collect();
        // A superset (a leaf's box may overlap where some of its triangles do not).
        assert!(want.iter().all(|t| got.binary_search(t).is_ok()));
        assert!(got.len() < 700 && !want.is_empty());
        // Every triangle the segment meets (by the exact test) is visited:
        // a segment from the origin through triangle 0's centroid and on.
        let t0 = tris[0];
        let c0 = [0, 1, 2].map(|k| (t0[0][k] + t0[1][k] + t0[2][k]) / 3.0);
        let (a, z) = ([0.0, 0.0, 0.0], crate::geom::scale(c0, 2.0));
        let mut seen = Vec::new();
        bvh.along_segment(a, z, |t| seen.push(t));
        let met: Vec<u32> = (0..700u32)
            .filter(|&t| {
                !matches!(
                    crate::geom::predicates::segment_triangle(a, z, tris[t as usize]),
                    crate::geom::predicates::SegmentHit::Miss
                )
            })
            .collect();
        assert!(met.contains(&0), "the segment meets triangle 0");
        assert!(
            met.iter().all(|t| seen.contains(t)),
            "{met:?} not all in {seen:?}"
        );
        assert!(seen.len() < 700);
        assert_eq!(bvh.any_overlapping(&b), !want.is_empty());
        assert!(Bvh::build(&[]).nearest(a, |_| 0.0).is_none());
    }
}
