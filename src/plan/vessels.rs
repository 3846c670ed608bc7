//! The vessels a cut crosses: where a vessel surface (`--vessels FILE`) meets the
//! cut surface, each crossing with its centre, the vessel's radius there and the
//! angle between the vessel and the cut.
//!
//! The vessel's triangles are intersected with the cut's (both plain floating
//! point: these are figures, not side decisions); the segments chain into one loop
//! per crossing. A tube of radius r crossing the cut at angle θ leaves an ellipse
//! of semi-axes r and r / sin θ: the radius is the loop's smallest distance from
//! its centre, and θ = asin(smallest / largest distance).
//!
//! A loop that is no such ellipse (where the cut passes a bifurcation, the two
//! branches' loops merge into one with a waist) would give the waist as the radius
//! and a near-zero angle. Such a loop is flagged `branching`: its area (a fan from
//! the centre) differs from the ellipse's π·smallest·largest by more than
//! [`ELLIPSE_AREA_TOLERANCE`], and its radius is then the area-equivalent one,
//! √(area / π), with the angle unknown.

use std::collections::HashMap;

use rayon::prelude::*;
use serde::Serialize;

use crate::geom::{
    cross, distance::closest_on_segment, norm, ray::ray_triangle, sub, Aabb, TriSurface, P3,
};

/// How far (as a ratio either way) a loop's area may be from that of the ellipse of
/// its smallest and largest distance from the centre before it is called branching.
/// A polygon of 8 or more sides about a tube is within 1.1 of it at any angle.
pub const ELLIPSE_AREA_TOLERANCE: f64 = 1.3;

/// One place where the cut crosses a vessel.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VesselCrossing {
    /// The vessel (its file's name).
    pub vessel: String,
    /// The crossing's centre on the cut surface (the loop's centroid).
    pub point: P3,
    /// The vessel's radius there (mm): the loop's smallest distance from its
    /// centre, or (`branching`) the radius of a circle of the loop's area.
    pub radius_mm: f64,
    /// Angle between the vessel and the cut surface (degrees; 90: square across);
    /// meaningless when `branching`.
    pub angle_deg: f64,
    /// Length of the loop where the vessel wall meets the cut (mm).
    pub loop_mm: f64,
    /// The loop is not ellipse-like (the cut passes a bifurcation, or the vessel
    /// is not a tube there): the radius is uncertain and the angle unknown.
    pub branching: bool,
}

/// Segment of a triangle–triangle intersection.
type Segment = [P3; 2];

/// Where the edges of `a` pass through `b`.
fn edge_hits(a: &[P3; 3], b: &[P3; 3], out: &mut Vec<P3>) {
    for k in 0..3 {
        let (p, q) = (a[k], a[(k + 1) % 3]);
        let d = sub(q, p);
        if let Some(s) = ray_triangle(p, d, b[0], b[1], b[2]).filter(|&s| s <= 1.0) {
            out.push([p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]]);
        }
    }
}

/// The segment where two triangles cross, if they do (not coplanar).
fn crossing(a: &[P3; 3], b: &[P3; 3]) -> Option<Segment> {
    let mut hits = Vec::with_capacity(4);
    edge_hits(a, b, &mut hits);
    edge_hits(b, a, &mut hits);
    let (mut best, mut far) = (0.0, None);
    for i in 0..hits.len() {
        for j in i + 1..hits.len() {
            let d = crate::geom::dist(hits[i], hits[j]);
            if d > best {
                (best, far) = (d, Some([hits[i], hits[j]]));
            }
        }
    }
    far
}

/// A uniform grid over the cut's triangles, to find those near a vessel triangle.
struct Bins {
    bounds: Aabb,
    cell: f64,
    bins: HashMap<[i64; 3], Vec<u32>>,
}

impl Bins {
    fn new(tris: &[[P3; 3]]) -> Bins {
        let bounds = tris
            .iter()
            .fold(Aabb::EMPTY, |b, t| b.union(&Aabb::from_points(t)));
        let mean_edge = tris
            .iter()
            .map(|t| crate::geom::dist(t[0], t[1]))
            .sum::<f64>()
            / tris.len().max(1) as f64;
        let mut b = Bins {
            bounds,
            cell: (2.0 * mean_edge).max(bounds.diagonal() * 1e-6).max(1e-12),
            bins: HashMap::new(),
        };
        for (i, t) in tris.iter().enumerate() {
            for key in b.keys(&Aabb::from_points(t)) {
                b.bins.entry(key).or_default().push(i as u32);
            }
        }
        b
    }

    fn key(&self, p: P3) -> [i64; 3] {
        std::array::from_fn(|k| ((p[k] - self.bounds.min[k]) / self.cell).floor() as i64)
    }

    fn keys(&self, b: &Aabb) -> Vec<[i64; 3]> {
        let (lo, hi) = (self.key(b.min), self.key(b.max));
        let mut out = Vec::new();
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    out.push([x, y, z]);
                }
            }
        }
        out
    }

    /// The triangles whose cells `b` touches, each once, in order.
    fn near(&self, b: &Aabb) -> Vec<u32> {
        if !b.overlaps(&self.bounds) {
            return Vec::new();
        }
        let mut v: Vec<u32> = self
            .keys(b)
            .iter()
            .filter_map(|k| self.bins.get(k))
            .flatten()
            .copied()
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// Groups segments that share end points (within `eps`) into loops.
fn loops(segments: &[Segment], eps: f64) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..segments.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let key = |p: P3| -> [i64; 3] { p.map(|x| (x / eps).floor() as i64) };
    let mut at: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, s) in segments.iter().enumerate() {
        for &p in s {
            at.entry(key(p)).or_default().push(i);
        }
    }
    for (i, s) in segments.iter().enumerate() {
        for &p in s {
            let k = key(p);
            for d in 0..27 {
                let n = [k[0] + d % 3 - 1, k[1] + d / 3 % 3 - 1, k[2] + d / 9 - 1];
                for &j in at.get(&n).into_iter().flatten() {
                    let close = segments[j].iter().any(|&q| crate::geom::dist(p, q) <= eps);
                    if close {
                        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..segments.len() {
        let r = root(&mut parent, i);
        groups.entry(r).or_default().push(i);
    }
    groups.into_values().collect()
}

/// The figures of one loop of segments.
fn crossing_figures(vessel: &str, segs: &[Segment]) -> VesselCrossing {
    let lengths: Vec<f64> = segs.iter().map(|s| crate::geom::dist(s[0], s[1])).collect();
    let total: f64 = lengths.iter().sum();
    let centre: P3 = std::array::from_fn(|k| {
        let w: f64 = segs
            .iter()
            .zip(&lengths)
            .map(|(s, l)| 0.5 * (s[0][k] + s[1][k]) * l)
            .sum();
        if total > 0.0 {
            w / total
        } else {
            segs[0][0][k]
        }
    });
    let nearest = segs
        .iter()
        .map(|s| crate::geom::dist(centre, closest_on_segment(centre, s[0], s[1])))
        .fold(f64::INFINITY, f64::min);
    let farthest = segs
        .iter()
        .flatten()
        .map(|&p| crate::geom::dist(centre, p))
        .fold(0.0, f64::max);
    let angle = if farthest > 0.0 {
        (nearest / farthest).clamp(0.0, 1.0).asin().to_degrees()
    } else {
        90.0
    };
    let area = fan_area(centre, segs);
    let ellipse = std::f64::consts::PI * nearest * farthest;
    let branching =
        !(area <= ELLIPSE_AREA_TOLERANCE * ellipse && ellipse <= ELLIPSE_AREA_TOLERANCE * area);
    VesselCrossing {
        vessel: vessel.to_string(),
        point: centre,
        radius_mm: if branching {
            (area / std::f64::consts::PI).sqrt()
        } else {
            nearest
        },
        angle_deg: angle,
        loop_mm: total,
        branching,
    }
}

/// The area of the triangles between `centre` and each segment (the loop's area
/// when every ray from the centre crosses it once; more otherwise).
fn fan_area(centre: P3, segs: &[Segment]) -> f64 {
    segs.iter()
        .map(|s| 0.5 * norm(cross(sub(s[0], centre), sub(s[1], centre))))
        .sum()
}

/// `segments` without points and without repeats (within `eps`, either direction):
/// a vessel edge lying in the cut, or a vessel vertex on it, is met by every
/// triangle around it, and counted once it keeps the loop's length and area right.
fn distinct(segments: Vec<Segment>, eps: f64) -> Vec<Segment> {
    let key = |p: P3| -> [i64; 3] { p.map(|x| (x / eps).round() as i64) };
    let mut seen = std::collections::HashSet::new();
    segments
        .into_iter()
        .filter(|s| {
            let (a, b) = (key(s[0]), key(s[1]));
            a != b && seen.insert(if a < b { (a, b) } else { (b, a) })
        })
        .collect()
}

/// Where the cut surface `cut` crosses the vessel surface `vessel` (named `name`):
/// one crossing per loop, in the order of their first segment.
pub fn crossings(cut: &[[P3; 3]], name: &str, vessel: &TriSurface) -> Vec<VesselCrossing> {
    if cut.is_empty() || vessel.triangles.is_empty() {
        return Vec::new();
    }
    let bins = Bins::new(cut);
    let segments: Vec<Segment> = vessel
        .triangles
        .par_iter()
        .flat_map_iter(|t| {
            let v = t.map(|i| vessel.positions[i as usize]);
            let b = Aabb::from_points(&v);
            bins.near(&b)
                .into_iter()
                .filter(move |&c| Aabb::from_points(&cut[c as usize]).overlaps(&b))
                .filter_map(move |c| crossing(&v, &cut[c as usize]))
        })
        .collect();
    let eps = 1e-7 * bins.bounds.union(&vessel.bounds()).diagonal();
    let segments = distinct(segments, eps);
    loops(&segments, eps)
        .into_iter()
        .map(|g| {
            let segs: Vec<Segment> = g.iter().map(|&i| segments[i]).collect();
            crossing_figures(name, &segs)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ball_centred_on_the_cut_is_one_round_crossing_of_its_radius() {
        // The plane x = 0 holds vertices and edges of the geodesic sphere: every
        // triangle around them meets it, the loop must still be the circle.
        let s = TriSurface::geodesic_sphere([0.0, 0.0, 0.0], 3.0, 6);
        let cut = [
            [[0.0, -10.0, -10.0], [0.0, 10.0, -10.0], [0.0, 10.0, 10.0]],
            [[0.0, -10.0, -10.0], [0.0, 10.0, 10.0], [0.0, -10.0, 10.0]],
        ];
        let c = crossings(&cut, "ball", &s);
        assert_eq!(c.len(), 1, "{c:?}");
        let c = &c[0];
        assert!(!c.branching, "{c:?}");
        assert!(c.radius_mm > 2.8 && c.radius_mm <= 3.0, "{c:?}");
        let circle = 2.0 * std::f64::consts::PI * 3.0;
        assert!(c.loop_mm > 0.97 * circle && c.loop_mm <= circle, "{c:?}");
    }
}
