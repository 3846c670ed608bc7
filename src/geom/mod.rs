//! Geometry primitives shared by every other part: exact predicates, tolerances,
//! axis-aligned boxes.
//!
//! Invariant kept here: every orientation decision in the project goes through
//! [`predicates`], so the meaning of "positive" is written exactly once.
#![forbid(unsafe_code)]

pub mod aabb;
pub mod bvh;
pub mod distance;
pub mod predicates;
pub mod ray;
pub mod surface;
pub mod tolerance;
pub mod winding;

pub use aabb::Aabb;
pub use surface::{EdgeReport, TriSurface};
pub use tolerance::Tolerances;

/// A point or vector in mesh coordinates (millimetres for the bundled data).
pub type P3 = [f64; 3];

/// `a - b`.
#[inline]
pub fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a + b`.
#[inline]
pub fn add(a: P3, b: P3) -> P3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a * s`.
#[inline]
pub fn scale(a: P3, s: f64) -> P3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Dot product.
#[inline]
pub fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
#[inline]
pub fn cross(a: P3, b: P3) -> P3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean length.
#[inline]
pub fn norm(a: P3) -> f64 {
    dot(a, a).sqrt()
}

/// Euclidean length without underflow or overflow on the way (scaled by the largest
/// component): `length([1e-300, 0, 0])` is `1e-300`, where [`norm`] gives 0.
pub fn length(a: P3) -> f64 {
    let m = a[0].abs().max(a[1].abs()).max(a[2].abs());
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * norm([a[0] / m, a[1] / m, a[2] / m])
}

/// The unit vector along `a`, or `None` when `a` is zero or not finite. Scales by the
/// largest component first, so a tiny vector (`[1e-300, 0, 0]`) whose squared length
/// underflows still has its direction.
pub fn unit(a: P3) -> Option<P3> {
    let m = a[0].abs().max(a[1].abs()).max(a[2].abs());
    if !(m.is_finite() && m > 0.0) {
        return None;
    }
    let b = [a[0] / m, a[1] / m, a[2] / m];
    let l = norm(b);
    Some([b[0] / l, b[1] / l, b[2] / l])
}

/// Euclidean distance.
#[inline]
pub fn dist(a: P3, b: P3) -> f64 {
    norm(sub(a, b))
}

/// Point on the segment `a`–`b` at parameter `t` (0 at `a`).
#[inline]
pub fn lerp(a: P3, b: P3, t: f64) -> P3 {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// Six times the signed volume of the tet `a b c d` in floating point
/// (positive for the project's positive orientation). For decisions use
/// [`predicates::orient`]; this is for measuring.
#[inline]
pub fn det6(a: P3, b: P3, c: P3, d: P3) -> f64 {
    let u = sub(b, a);
    let v = sub(c, a);
    let w = sub(d, a);
    dot(u, cross(v, w))
}

/// Signed volume of the tet `a b c d`.
#[inline]
pub fn tet_volume(a: P3, b: P3, c: P3, d: P3) -> f64 {
    det6(a, b, c, d) / 6.0
}

/// Neumaier's compensated sum: adds values so that the result does not depend on
/// the magnitude ordering of the terms beyond the last bit (deterministic for a
/// fixed order of `add` calls).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KahanSum {
    sum: f64,
    comp: f64,
}

impl KahanSum {
    /// Adds one term.
    #[inline]
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.comp += (self.sum - t) + x;
        } else {
            self.comp += (x - t) + self.sum;
        }
        self.sum = t;
    }

    /// Adds another partial sum (both its value and its compensation).
    #[inline]
    pub fn merge(&mut self, other: KahanSum) {
        self.add(other.sum);
        self.add(other.comp);
    }

    /// The compensated total.
    #[inline]
    pub fn value(&self) -> f64 {
        self.sum + self.comp
    }

    /// The running sum and its compensation, as kept (for state hashes).
    pub fn parts(&self) -> (f64, f64) {
        (self.sum, self.comp)
    }
}

/// The coordinate axis least aligned with `n` (a unit vector not parallel to a
/// non-zero `n`, for building a frame around it).
pub fn least_aligned_axis(n: P3) -> P3 {
    if n[0].abs() <= n[1].abs() && n[0].abs() <= n[2].abs() {
        [1.0, 0.0, 0.0]
    } else if n[1].abs() <= n[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    }
}
