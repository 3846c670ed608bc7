//! Closest points between triangles, segments and points (floating point, for
//! measurements such as safety margins; no side decision is made here).
//!
//! Two triangles that do not cross are closest at a vertex of one against the other,
//! or at a pair of edges; [`triangle_triangle`] takes the least of those fifteen.
//! Triangles of one conforming mesh never cross except at shared vertices or edges,
//! where the distance found is zero.

use super::{add, dot, lerp, scale, sub, P3};

/// Squared distance.
fn dist2(a: P3, b: P3) -> f64 {
    let d = sub(a, b);
    dot(d, d)
}

/// The point of triangle `t` closest to `p` (Voronoi regions of its vertices,
/// edges and face).
pub fn closest_on_triangle(p: P3, t: &[P3; 3]) -> P3 {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return add(a, scale(ab, d1 / (d1 - d3)));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return add(a, scale(ac, d2 / (d2 - d6)));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return lerp(b, c, (d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if denom == 0.0 {
        // A degenerate (flat) triangle: its edges hold the answer.
        return [(a, b), (b, c), (c, a)]
            .into_iter()
            .map(|(s, e)| closest_on_segment(p, s, e))
            .min_by(|x, y| dist2(p, *x).total_cmp(&dist2(p, *y)))
            .expect("three edges");
    }
    let (v, w) = (vb / denom, vc / denom);
    add(a, add(scale(ab, v), scale(ac, w)))
}

/// The point of segment `a → b` closest to `p`.
pub fn closest_on_segment(p: P3, a: P3, b: P3) -> P3 {
    let ab = sub(b, a);
    let l = dot(ab, ab);
    if l == 0.0 {
        return a;
    }
    lerp(a, b, (dot(sub(p, a), ab) / l).clamp(0.0, 1.0))
}

/// The closest points of segments `p0 → p1` and `q0 → q1`.
pub fn segment_segment(p0: P3, p1: P3, q0: P3, q1: P3) -> (P3, P3) {
    let (d1, d2, r) = (sub(p1, p0), sub(q1, q0), sub(p0, q0));
    let (a, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    if a == 0.0 {
        return (p0, closest_on_segment(p0, q0, q1));
    }
    if e == 0.0 {
        return (closest_on_segment(q0, p0, p1), q0);
    }
    let (b, c) = (dot(d1, d2), dot(d1, r));
    let denom = a * e - b * b;
    let mut s = if denom > 0.0 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0 // parallel: any s, then fix t
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (lerp(p0, p1, s), lerp(q0, q1, t))
}

/// The closest points of two triangles that do not cross (see the module
/// comment): `(distance, point on a, point on b)`.
pub fn triangle_triangle(a: &[P3; 3], b: &[P3; 3]) -> (f64, P3, P3) {
    let mut best = (f64::INFINITY, a[0], b[0]);
    let mut take = |pa: P3, pb: P3| {
        let d = dist2(pa, pb);
        if d < best.0 {
            best = (d, pa, pb);
        }
    };
    for k in 0..3 {
        take(a[k], closest_on_triangle(a[k], b));
        take(closest_on_triangle(b[k], a), b[k]);
        for j in 0..3 {
            let (pa, pb) = segment_segment(a[k], a[(k + 1) % 3], b[j], b[(j + 1) % 3]);
            take(pa, pb);
        }
    }
    (best.0.sqrt(), best.1, best.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_points_of_known_configurations() {
        let t = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        assert_eq!(closest_on_triangle([1.0, 1.0, 3.0], &t), [1.0, 1.0, 0.0]);
        assert_eq!(closest_on_triangle([-2.0, -2.0, 0.0], &t), [0.0, 0.0, 0.0]);
        assert_eq!(closest_on_triangle([3.0, 3.0, 0.0], &t), [2.0, 2.0, 0.0]);
        let (p, q) = segment_segment(
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [1.0, -1.0, 5.0],
            [1.0, 1.0, 5.0],
        );
        assert_eq!((p, q), ([1.0, 0.0, 0.0], [1.0, 0.0, 5.0]));
        // Edge against edge, crossed at right angles 3 apart: no vertex is that close.
        let a = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -5.0]];
        let b = [[0.0, -1.0, 3.0], [0.0, 1.0, 3.0], [0.0, 0.0, 8.0]];
        let (d, pa, pb) = triangle_triangle(&a, &b);
        assert!((d - 3.0).abs() < 1e-12, "{d}");
        assert_eq!((pa, pb), ([0.0, 0.0, 0.0], [0.0, 0.0, 3.0]));
    }
}
