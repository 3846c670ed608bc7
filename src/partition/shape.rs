//! Analytic cutting shapes: sphere, ellipsoid (any orientation) and capped
//! cylinder (any axis).
//!
//! A shape gives a signed value per point (inside < 0) and the crossings of a
//! segment, solved exactly (closed-form, numerically stable quadratic roots —
//! never by sampling). All three shapes are **convex**, which the refinement in
//! `refine.rs` relies on: a line meets a convex shape in one interval, so an edge
//! is crossed at most twice, a tet whose vertices are all inside lies wholly
//! inside, and a tet with no vertex inside can only be *poked*, which
//! [`Shape::penetration`] measures.

use crate::geom::{add, dot, lerp, norm, scale, sub, P3};

/// The crossings of a segment with a shape boundary: at most two for a convex
/// shape, sorted by parameter along the segment.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Crossings {
    t: [f64; 2],
    n: usize,
}

impl Crossings {
    /// Parameters in `(0, 1)`, increasing.
    pub fn as_slice(&self) -> &[f64] {
        &self.t[..self.n]
    }

    /// The first two of `ts` (parameters in `(0, 1)`, increasing).
    pub fn first_two(ts: &[f64]) -> Crossings {
        let mut c = Crossings::default();
        for &t in ts.iter().take(2) {
            c.t[c.n] = t;
            c.n += 1;
        }
        c
    }
}

/// An analytic shape. Implementations are convex (see the module docs).
pub trait Shape: Sync + Send {
    /// Signed value: negative inside, positive outside, zero on the boundary.
    /// A true signed distance (sphere, cylinder) or a scaled implicit whose
    /// magnitude approximates the distance near the boundary (ellipsoid).
    fn value(&self, p: P3) -> f64;

    /// The closed interval of line parameters `t` (over the whole line
    /// `a + t (b − a)`, not clamped) whose points are inside, or `None`.
    fn inside_interval(&self, a: P3, b: P3) -> Option<(f64, f64)>;

    /// A radius around `p` that the boundary certainly does not enter (a lower
    /// bound on the distance from `p` to the boundary).
    fn clearance(&self, p: P3) -> f64;

    /// An upper bound on the distance from `p` to the boundary (node snapping
    /// puts a vertex on the shape only when this is within tolerance). The
    /// default, `|value|`, is exact for the true signed distances.
    fn reach(&self, p: P3) -> f64 {
        self.value(p).abs()
    }

    /// How deep the shape enters the simplex spanned by `pts` (2, 3 or 4
    /// points): an upper bound on the largest distance from the boundary of any
    /// point of the simplex that lies inside the shape; `<= 0` when disjoint.
    fn penetration(&self, pts: &[P3]) -> f64;

    /// The smallest principal radius of curvature of the boundary (0 when it
    /// has creases). Refinement trusts a few samples on the cut of a tet much
    /// smaller than this, and tests the cut's outside children otherwise.
    fn min_curvature_radius(&self) -> f64;

    /// The length the deviation tolerance near `p` is relative to
    /// (`Tolerances::max_deviation_radius_rel`): the boundary's smallest
    /// principal radius of curvature at the boundary point nearest `p` along the
    /// ray from the shape's centre (an ellipsoid), or everywhere (a sphere's
    /// radius; a cylinder's radius, which also sets the size of its rims).
    fn deviation_scale(&self, p: P3) -> f64;

    /// The shape grown outward by `d` along its normals (shrunk when `d < 0`;
    /// `|d|` far below the shape's size). A cylinder keeps its caps: only its
    /// curved side is grown. Used to cancel the volume bias of the cut's
    /// inscribed facets (`partition::bias`).
    fn offset(&self, d: f64) -> Box<dyn Shape>;

    /// All crossings of the segment `a → b` strictly between its ends, sorted.
    fn crossings(&self, a: P3, b: P3) -> Crossings {
        let mut c = Crossings::default();
        if let Some((t0, t1)) = self.inside_interval(a, b) {
            for t in [t0, t1] {
                if t > 0.0 && t < 1.0 && (c.n == 0 || t > c.t[0]) {
                    c.t[c.n] = t;
                    c.n += 1;
                }
            }
        }
        c
    }
}

/// Parameter in `[0, 1]` of the single crossing of an edge whose end `a` has
/// value sign `sa` (negative: inside) and whose other end is on the other side.
/// Uses the exact interval; falls back to bisection on [`Shape::value`] when
/// rounding leaves the interval inconsistent with the vertex signs.
pub fn edge_crossing(shape: &dyn Shape, a: P3, b: P3, sa: f64) -> f64 {
    if let Some((t0, t1)) = shape.inside_interval(a, b) {
        let t = if sa < 0.0 { t1 } else { t0 };
        if (0.0..=1.0).contains(&t) {
            return t;
        }
    }
    // Bisection: the ends' values have opposite signs by assumption.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        let v = shape.value(lerp(a, b, m));
        if (v < 0.0) == (sa < 0.0) {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// Roots of `A t² + 2 B t + C = 0` (half-`b` form) as an ordered pair, computed
/// with the stable form `q = −(B + sign(B)·√(B² − AC))`, roots `q/A` and `C/q`.
/// `None` when there is no real root or the roots coincide (tangency).
pub fn quadratic_roots(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    if a == 0.0 {
        return None;
    }
    let disc = b * b - a * c;
    if disc <= 0.0 || !disc.is_finite() {
        return None;
    }
    let q = -(b + b.signum() * disc.sqrt());
    let (r1, r2) = if q == 0.0 {
        // b == 0 and c == 0 cannot give disc > 0 with q == 0 unless a·c < 0 and
        // b == 0 gives q = −√disc ≠ 0; kept for safety.
        let s = (-c / a).sqrt();
        (-s, s)
    } else {
        (q / a, c / q)
    };
    Some(if r1 <= r2 { (r1, r2) } else { (r2, r1) })
}

/// Interval of `t` where `|p + t d|² <= r²`, for the unit-ball style tests
/// (`None` when empty or tangent). When `d = 0` the whole line is inside or out.
fn ball_interval(p: P3, d: P3, r2: f64) -> Option<(f64, f64)> {
    let a = dot(d, d);
    let c = dot(p, p) - r2;
    if a == 0.0 {
        return (c < 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    quadratic_roots(a, dot(d, p), c)
}

// ---------------------------------------------------------------- distances

/// Closest point of the triangle `a b c` to `p` (by Voronoi regions of the
/// vertices, edges and face).
fn closest_on_triangle(p: P3, a: P3, b: P3, c: P3) -> P3 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return add(a, scale(ab, v));
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return add(a, scale(ac, w));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return add(b, scale(sub(c, b), w));
    }
    let denom = 1.0 / (va + vb + vc);
    if !denom.is_finite() {
        // Degenerate triangle: fall back to its edges.
        let e = [
            closest_on_segment(p, a, b),
            closest_on_segment(p, b, c),
            closest_on_segment(p, a, c),
        ];
        return e
            .into_iter()
            .min_by(|x, y| norm(sub(*x, p)).total_cmp(&norm(sub(*y, p))))
            .expect("three candidates");
    }
    let v = vb * denom;
    let w = vc * denom;
    add(a, add(scale(ab, v), scale(ac, w)))
}

fn closest_on_segment(p: P3, a: P3, b: P3) -> P3 {
    let d = sub(b, a);
    let l = dot(d, d);
    if l == 0.0 {
        return a;
    }
    lerp(a, b, (dot(sub(p, a), d) / l).clamp(0.0, 1.0))
}

/// Distance from `p` to the simplex spanned by 1–4 points (a solid tet for 4).
pub fn dist_to_simplex(p: P3, s: &[P3]) -> f64 {
    match s.len() {
        1 => norm(sub(p, s[0])),
        2 => norm(sub(p, closest_on_segment(p, s[0], s[1]))),
        3 => norm(sub(p, closest_on_triangle(p, s[0], s[1], s[2]))),
        4 => {
            // Inside when p is on the inner side of every face (floating point:
            // this is a tolerance test, not a topological decision).
            let faces = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];
            let vol = crate::geom::det6(s[0], s[1], s[2], s[3]);
            let inside = faces.iter().all(|f| {
                let d = crate::geom::det6(p, s[f[0]], s[f[1]], s[f[2]]);
                d * vol >= 0.0
            });
            if inside {
                return 0.0;
            }
            faces
                .iter()
                .map(|f| norm(sub(p, closest_on_triangle(p, s[f[0]], s[f[1]], s[f[2]]))))
                .fold(f64::INFINITY, f64::min)
        }
        n => panic!("simplex with {n} points (expected 1 to 4): internal invariant"),
    }
}

/// Distance from the origin to the convex hull of 2D points.
fn dist2_origin_to_hull(pts: &mut [[f64; 2]]) -> f64 {
    let n = pts.len();
    if n == 0 {
        return f64::INFINITY;
    }
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Andrew's monotone chain, counter-clockwise.
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * n);
    for &p in pts.iter() {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    let seg = |a: [f64; 2], b: [f64; 2]| {
        let d = [b[0] - a[0], b[1] - a[1]];
        let l = d[0] * d[0] + d[1] * d[1];
        let t = if l == 0.0 {
            0.0
        } else {
            (-(a[0] * d[0] + a[1] * d[1]) / l).clamp(0.0, 1.0)
        };
        let q = [a[0] + t * d[0], a[1] + t * d[1]];
        (q[0] * q[0] + q[1] * q[1]).sqrt()
    };
    match hull.len() {
        0 => (pts[0][0].powi(2) + pts[0][1].powi(2)).sqrt(),
        1 => (hull[0][0].powi(2) + hull[0][1].powi(2)).sqrt(),
        2 => seg(hull[0], hull[1]),
        m => {
            let o = [0.0, 0.0];
            if (0..m).all(|i| cross(hull[i], hull[(i + 1) % m], o) >= 0.0) {
                return 0.0;
            }
            (0..m)
                .map(|i| seg(hull[i], hull[(i + 1) % m]))
                .fold(f64::INFINITY, f64::min)
        }
    }
}

/// The shape's value at the centre of box `b` when the boundary stays farther
/// than `extra` from every point of the box, with a margin far above the
/// rounding of `value` (so every point of the box has the centre's sign);
/// `None` otherwise (also for a NaN clearance).
pub(crate) fn value_if_clear(shape: &dyn Shape, b: &crate::geom::Aabb, extra: f64) -> Option<f64> {
    if b.is_empty() {
        return None;
    }
    let c = b.center();
    let h = 0.5 * b.diagonal();
    let margin = 1e-3 * h + 1e-9 * (norm(c) + h);
    (shape.clearance(c) > h + margin + extra).then(|| shape.value(c))
}

// ---------------------------------------------------------------- shapes

/// A ball.
#[derive(Clone, Debug)]
pub struct Sphere {
    /// Centre.
    pub center: P3,
    /// Radius (> 0).
    pub radius: f64,
}

impl Shape for Sphere {
    fn value(&self, p: P3) -> f64 {
        norm(sub(p, self.center)) - self.radius
    }
    fn inside_interval(&self, a: P3, b: P3) -> Option<(f64, f64)> {
        ball_interval(sub(a, self.center), sub(b, a), self.radius * self.radius)
    }
    fn clearance(&self, p: P3) -> f64 {
        self.value(p).abs()
    }
    fn penetration(&self, pts: &[P3]) -> f64 {
        self.radius - dist_to_simplex(self.center, pts)
    }
    fn min_curvature_radius(&self) -> f64 {
        self.radius
    }
    fn deviation_scale(&self, _p: P3) -> f64 {
        self.radius
    }
    fn offset(&self, d: f64) -> Box<dyn Shape> {
        Box::new(Sphere {
            center: self.center,
            radius: self.radius + d,
        })
    }
}

/// An ellipsoid: the unit ball scaled by `radii` along local axes, rotated by a
/// unit quaternion and moved to `center`. `world_from_local = T(center)·R·S(radii)`.
#[derive(Clone, Debug)]
pub struct Ellipsoid {
    center: P3,
    radii: P3,
    /// Rows of `local_from_world` rotation (= columns of `R`).
    rot_t: [P3; 3],
    r_min: f64,
    r_max: f64,
}

/// Rotation matrix (rows) of a quaternion `[x, y, z, w]` (normalized here).
pub fn quat_matrix(q: [f64; 4]) -> [P3; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [x, y, z, w] = q.map(|c| c / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

impl Ellipsoid {
    /// Builds the ellipsoid; `rotation` is a non-zero quaternion `[x, y, z, w]`.
    pub fn new(center: P3, radii: P3, rotation: [f64; 4]) -> Ellipsoid {
        let m = quat_matrix(rotation);
        // local_from_world = Rᵀ: its rows are R's columns.
        let rot_t = [
            [m[0][0], m[1][0], m[2][0]],
            [m[0][1], m[1][1], m[2][1]],
            [m[0][2], m[1][2], m[2][2]],
        ];
        Ellipsoid {
            center,
            radii,
            rot_t,
            r_min: radii[0].min(radii[1]).min(radii[2]),
            r_max: radii[0].max(radii[1]).max(radii[2]),
        }
    }

    /// Direction `d` (world) in unit-ball space (no translation).
    #[inline]
    fn unit_dir(&self, d: P3) -> P3 {
        [0, 1, 2].map(|i| dot(self.rot_t[i], d) / self.radii[i])
    }

    /// Point in unit-ball space.
    #[inline]
    pub fn unit_from_world(&self, p: P3) -> P3 {
        self.unit_dir(sub(p, self.center))
    }
}

impl Shape for Ellipsoid {
    fn value(&self, p: P3) -> f64 {
        // f = |q|² − 1 divided by |∇f| = 2|q ⊘ radii|: the first-order distance,
        // accurate near the boundary; deep inside any negative number will do.
        let q = self.unit_from_world(p);
        let l = norm(q);
        if l < 0.5 {
            return (l - 1.0) * self.r_min;
        }
        let g = 2.0
            * norm([
                q[0] / self.radii[0],
                q[1] / self.radii[1],
                q[2] / self.radii[2],
            ]);
        (dot(q, q) - 1.0) / g
    }
    fn inside_interval(&self, a: P3, b: P3) -> Option<(f64, f64)> {
        ball_interval(self.unit_from_world(a), self.unit_dir(sub(b, a)), 1.0)
    }
    fn clearance(&self, p: P3) -> f64 {
        // world_from_unit stretches by at most r_max and at least r_min.
        (norm(self.unit_from_world(p)) - 1.0).abs() * self.r_min
    }
    fn reach(&self, p: P3) -> f64 {
        // The distance to the boundary point on the ray from the centre
        // through `p` (the value is only a first-order distance).
        let l = norm(self.unit_from_world(p));
        if l == 0.0 {
            return self.r_min;
        }
        norm(sub(p, self.center)) * (1.0 - 1.0 / l).abs()
    }
    fn penetration(&self, pts: &[P3]) -> f64 {
        let mut u = [[0.0; 3]; 4];
        for (i, p) in pts.iter().enumerate() {
            u[i] = self.unit_from_world(*p);
        }
        (1.0 - dist_to_simplex([0.0; 3], &u[..pts.len()])) * self.r_max
    }
    fn min_curvature_radius(&self) -> f64 {
        self.r_min * self.r_min / self.r_max
    }
    fn deviation_scale(&self, p: P3) -> f64 {
        let l = norm(self.unit_from_world(p));
        if l == 0.0 {
            return self.min_curvature_radius();
        }
        // The boundary point on the ray from the centre, in local axes.
        let d = sub(p, self.center);
        let x = [0, 1, 2].map(|i| dot(self.rot_t[i], d) / l);
        let [a, b, c] = self.radii;
        let h2 = (0..3)
            .map(|i| x[i] * x[i] / self.radii[i].powi(4))
            .sum::<f64>();
        let abc2 = (a * b * c).powi(2);
        // Gaussian and mean curvature of the ellipsoid at x; the larger
        // principal curvature is |H| + √(H² − K).
        let gauss = 1.0 / (abc2 * h2 * h2);
        let mean = (dot(x, x) - a * a - b * b - c * c).abs() / (2.0 * abc2 * h2 * h2.sqrt());
        let k_max = mean + (mean * mean - gauss).max(0.0).sqrt();
        (1.0 / k_max).clamp(
            self.min_curvature_radius(),
            self.r_max * self.r_max / self.r_min,
        )
    }
    fn offset(&self, d: f64) -> Box<dyn Shape> {
        let mut e = self.clone();
        e.radii = self.radii.map(|r| r + d);
        e.r_min += d;
        e.r_max += d;
        Box::new(e)
    }
}

/// A capped cylinder around the segment `a → b`.
#[derive(Clone, Debug)]
pub struct Cylinder {
    a: P3,
    /// Unit axis.
    w: P3,
    /// Two unit vectors perpendicular to the axis and each other.
    u: P3,
    v: P3,
    len: f64,
    radius: f64,
}

impl Cylinder {
    /// Builds the cylinder; `a != b`, `radius > 0`.
    pub fn new(a: P3, b: P3, radius: f64) -> Cylinder {
        let d = sub(b, a);
        let len = norm(d);
        let w = scale(d, 1.0 / len);
        let helper = if w[0].abs() <= w[1].abs() && w[0].abs() <= w[2].abs() {
            [1.0, 0.0, 0.0]
        } else if w[1].abs() <= w[2].abs() {
            [0.0, 1.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        };
        let u = crate::geom::cross(w, helper);
        let u = scale(u, 1.0 / norm(u));
        let v = crate::geom::cross(w, u);
        Cylinder {
            a,
            w,
            u,
            v,
            len,
            radius,
        }
    }

    /// Axial coordinate and perpendicular 2D coordinates of a point.
    #[inline]
    fn local(&self, p: P3) -> (f64, [f64; 2]) {
        let x = sub(p, self.a);
        (dot(x, self.w), [dot(x, self.u), dot(x, self.v)])
    }
}

impl Shape for Cylinder {
    fn value(&self, p: P3) -> f64 {
        let (s, q) = self.local(p);
        let dr = (q[0] * q[0] + q[1] * q[1]).sqrt() - self.radius;
        let da = (-s).max(s - self.len);
        if dr <= 0.0 && da <= 0.0 {
            dr.max(da)
        } else {
            (dr.max(0.0).powi(2) + da.max(0.0).powi(2)).sqrt()
        }
    }
    fn inside_interval(&self, a: P3, b: P3) -> Option<(f64, f64)> {
        let (s0, q0) = self.local(a);
        let (s1, q1) = self.local(b);
        // Slab 0 <= s <= len.
        let ds = s1 - s0;
        let (mut lo, mut hi) = if ds == 0.0 {
            if s0 < 0.0 || s0 > self.len {
                return None;
            }
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let ta = (0.0 - s0) / ds;
            let tb = (self.len - s0) / ds;
            (ta.min(tb), ta.max(tb))
        };
        // Infinite cylinder: |q0 + t (q1 − q0)|² <= r².
        let dq = [q1[0] - q0[0], q1[1] - q0[1]];
        let (c0, c1) = ball_interval(
            [q0[0], q0[1], 0.0],
            [dq[0], dq[1], 0.0],
            self.radius * self.radius,
        )?;
        lo = lo.max(c0);
        hi = hi.min(c1);
        (lo < hi).then_some((lo, hi))
    }
    fn clearance(&self, p: P3) -> f64 {
        self.value(p).abs()
    }
    fn penetration(&self, pts: &[P3]) -> f64 {
        // Clip the simplex to the slab 0 <= s <= len (every pair of a simplex's
        // points is an edge), then the radial depth from the projection's
        // distance to the axis and the axial depth from the clipped s range.
        let loc: Vec<(f64, [f64; 2])> = pts.iter().map(|&p| self.local(p)).collect();
        let mut clip: Vec<(f64, [f64; 2])> = Vec::with_capacity(16);
        for &(s, q) in &loc {
            if (0.0..=self.len).contains(&s) {
                clip.push((s, q));
            }
        }
        for i in 0..loc.len() {
            for j in i + 1..loc.len() {
                let ((si, qi), (sj, qj)) = (loc[i], loc[j]);
                for h in [0.0, self.len] {
                    if (si - h) * (sj - h) < 0.0 {
                        let t = (h - si) / (sj - si);
                        clip.push((
                            h,
                            [qi[0] + t * (qj[0] - qi[0]), qi[1] + t * (qj[1] - qi[1])],
                        ));
                    }
                }
            }
        }
        if clip.is_empty() {
            return -self.radius;
        }
        let smin = clip.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
        let smax = clip.iter().map(|c| c.0).fold(f64::NEG_INFINITY, f64::max);
        let half = 0.5 * self.len;
        let axial = if smin <= half && half <= smax {
            half
        } else {
            smin.min(self.len - smin).max(smax.min(self.len - smax))
        };
        let mut q: Vec<[f64; 2]> = clip.iter().map(|c| c.1).collect();
        let radial = self.radius - dist2_origin_to_hull(&mut q);
        radial.min(axial)
    }
    fn min_curvature_radius(&self) -> f64 {
        0.0 // the rims are creases
    }
    fn deviation_scale(&self, _p: P3) -> f64 {
        self.radius
    }
    fn offset(&self, d: f64) -> Box<dyn Shape> {
        let mut c = self.clone();
        c.radius += d;
        Box::new(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stable_roots_of_nearly_degenerate_quadratics() {
        // (t − 1e-9)(t − 1e9) = t² − (1e9 + 1e-9) t + 1
        let (r1, r2) = quadratic_roots(1.0, -0.5 * (1e9 + 1e-9), 1.0).unwrap();
        assert!((r1 - 1e-9).abs() < 1e-24, "{r1}");
        assert!((r2 - 1e9).abs() < 1e-6, "{r2}");
        assert!(quadratic_roots(1.0, 0.0, 1.0).is_none());
        assert!(
            quadratic_roots(1.0, 1.0, 1.0).is_none(),
            "tangent: no crossing"
        );
    }

    #[test]
    fn sphere_crossings_are_exact_and_sorted() {
        let s = Sphere {
            center: [0.0; 3],
            radius: 1.0,
        };
        let c = s.crossings([-2.0, 0.0, 0.0], [2.0, 0.0, 0.0]);
        assert_eq!(c.as_slice(), &[0.25, 0.75]);
        let c = s.crossings([0.0, 0.0, 0.0], [2.0, 0.0, 0.0]);
        assert_eq!(c.as_slice(), &[0.5]);
        assert!(s
            .crossings([-2.0, 1.0, 0.0], [2.0, 1.0, 0.0])
            .as_slice()
            .is_empty());
        assert_eq!(edge_crossing(&s, [0.0; 3], [2.0, 0.0, 0.0], -1.0), 0.5);
    }

    #[test]
    fn ellipsoid_rotated_matches_axis_aligned() {
        // 90° about z: local x becomes world y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let e = Ellipsoid::new([1.0, 2.0, 3.0], [3.0, 1.0, 1.0], [0.0, 0.0, h, h]);
        assert!(e.value([1.0, 4.9, 3.0]) < 0.0);
        assert!(e.value([3.9, 2.0, 3.0]) > 0.0);
        assert!(e.value([1.0, 5.0, 3.0]).abs() < 1e-12);
        let c = e.crossings([1.0, -2.0, 3.0], [1.0, 6.0, 3.0]);
        assert_eq!(c.as_slice().len(), 2);
        assert!(
            (c.as_slice()[0] - 1.0 / 8.0).abs() < 1e-12
                && (c.as_slice()[1] - 7.0 / 8.0).abs() < 1e-12
        );
    }

    #[test]
    fn ellipsoid_deviation_scale_is_the_smallest_principal_radius() {
        // Semi-axes 30, 20, 12 along x, y, z: at the tip of the long axis the
        // principal curvatures are a/b² and a/c², at the tip of the short one
        // c/a² and c/b².
        let e = Ellipsoid::new([1.0, 2.0, 3.0], [30.0, 20.0, 12.0], [0.0, 0.0, 0.0, 1.0]);
        let tip_a = e.deviation_scale([1.0 + 45.0, 2.0, 3.0]);
        assert!((tip_a - 144.0 / 30.0).abs() < 1e-9, "{tip_a}");
        let tip_c = e.deviation_scale([1.0, 2.0, 3.0 + 6.0]);
        assert!((tip_c - 400.0 / 12.0).abs() < 1e-9, "{tip_c}");
        // A sphere's is its radius everywhere.
        let s = Ellipsoid::new([0.0; 3], [5.0; 3], [0.1, 0.2, 0.3, 0.9]);
        assert!((s.deviation_scale([1.0, 2.0, -1.0]) - 5.0).abs() < 1e-12);
        // The offset grows every semi-axis.
        let o = e.offset(0.5);
        assert!(o.value([1.0 + 30.5, 2.0, 3.0]).abs() < 1e-12);
    }

    #[test]
    fn cylinder_crossings_combine_side_and_caps() {
        let c = Cylinder::new([0.0, 0.0, 0.0], [0.0, 0.0, 4.0], 1.0);
        // Along the axis: enters the bottom cap at z = 0, leaves the top at z = 4.
        let x = c.crossings([0.0, 0.0, -1.0], [0.0, 0.0, 5.0]);
        assert_eq!(x.as_slice().len(), 2);
        assert!(
            (x.as_slice()[0] - 1.0 / 6.0).abs() < 1e-15
                && (x.as_slice()[1] - 5.0 / 6.0).abs() < 1e-15
        );
        // Through the side and the top cap.
        let x = c.crossings([-2.0, 0.0, 2.0], [2.0, 0.0, 6.0]);
        assert_eq!(x.as_slice().len(), 2);
        assert!((x.as_slice()[0] - 0.25).abs() < 1e-15 && (x.as_slice()[1] - 0.5).abs() < 1e-15);
        assert!(
            c.value([0.0, 0.0, 2.0]) < 0.0
                && c.value([0.0, 1.5, 2.0]) > 0.0
                && c.value([0.0, 0.0, 4.5]) > 0.0
        );
        assert!((c.value([0.0, 0.5, 2.0]) + 0.5).abs() < 1e-15);
        // Penetration: a triangle above the top cap is clear, one poking into the side is not.
        assert!(c.penetration(&[[0.0, 0.0, 4.1], [1.0, 0.0, 4.2], [0.0, 1.0, 4.3]]) <= 0.0);
        assert!(c.penetration(&[[0.8, -1.0, 2.0], [0.8, 1.0, 2.0], [3.0, 0.0, 2.0]]) > 0.19);
    }

    #[test]
    fn penetration_detects_a_small_sphere_inside_a_tet() {
        let s = Sphere {
            center: [0.2, 0.2, 0.2],
            radius: 0.05,
        };
        let tet = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!((s.penetration(&tet) - 0.05).abs() < 1e-15);
        assert!(s.penetration(&tet[1..]) < 0.0);
        let far = Sphere {
            center: [2.0, 2.0, 2.0],
            radius: 0.05,
        };
        assert!(far.penetration(&tet) < 0.0);
    }
}
