//! Ray queries against triangles: where a pointing ray first meets a surface.
//!
//! Used to decide what the pen points at (the organ in front of the panel). These are
//! not side-of-tool decisions, so plain floating point is enough; a ray that grazes
//! an edge may report either neighbour.

use super::{cross, dot, sub, P3};

/// The ray parameter `t ≥ 0` at which `origin + t · dir` meets triangle `(a, b, c)`
/// (either side), or `None` when it misses or runs parallel to the triangle's plane
/// (Möller–Trumbore).
pub fn ray_triangle(origin: P3, dir: P3, a: P3, b: P3, c: P3) -> Option<f64> {
    let (e1, e2) = (sub(b, a), sub(c, a));
    let p = cross(dir, e2);
    let det = dot(e1, p);
    let scale = dot(e1, e1).max(dot(e2, e2)) * dot(dir, dir).sqrt();
    if det.abs() <= 1e-12 * scale || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub(origin, a);
    let u = dot(s, p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = cross(s, e1);
    let v = dot(dir, q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = dot(e2, q) * inv;
    (t >= 0.0).then_some(t)
}

/// The smallest ray parameter at which `origin + t · dir` meets any of `triangles`.
pub fn first_hit(origin: P3, dir: P3, triangles: impl IntoIterator<Item = [P3; 3]>) -> Option<f64> {
    triangles
        .into_iter()
        .filter_map(|[a, b, c]| ray_triangle(origin, dir, a, b, c))
        .min_by(f64::total_cmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRI: [P3; 3] = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]];

    #[test]
    fn a_ray_meets_a_triangle_from_either_side_only_ahead() {
        let [a, b, c] = TRI;
        assert_eq!(
            ray_triangle([0.5, 0.5, 3.0], [0.0, 0.0, -1.0], a, b, c),
            Some(3.0)
        );
        assert_eq!(
            ray_triangle([0.5, 0.5, -2.0], [0.0, 0.0, 2.0], a, b, c),
            Some(1.0)
        );
        // Behind the origin, outside the triangle, parallel: no hit.
        assert_eq!(
            ray_triangle([0.5, 0.5, 3.0], [0.0, 0.0, 1.0], a, b, c),
            None
        );
        assert_eq!(
            ray_triangle([1.5, 1.5, 3.0], [0.0, 0.0, -1.0], a, b, c),
            None
        );
        assert_eq!(
            ray_triangle([0.5, 0.5, 3.0], [1.0, 0.0, 0.0], a, b, c),
            None
        );
    }

    #[test]
    fn the_first_hit_is_the_nearest() {
        let lifted = TRI.map(|p| [p[0], p[1], 1.0]);
        let t = first_hit([0.2, 0.2, 5.0], [0.0, 0.0, -1.0], [TRI, lifted]);
        assert_eq!(t, Some(4.0));
        assert_eq!(first_hit([9.0, 9.0, 5.0], [0.0, 0.0, -1.0], [TRI]), None);
    }
}
