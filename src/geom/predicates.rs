//! The one place where exact predicates are called.
//!
//! `robust::orient3d(a, b, c, d)` is positive when `d` lies *below* the plane of
//! `a b c` (with `a b c` counter-clockwise seen from above), which is minus the
//! signed volume of the tet `a b c d`. The project's convention is the opposite
//! and is written here once: [`orient`] is positive exactly when the tet `a b c d`
//! has positive volume, i.e. `(b-a) · ((c-a) × (d-a)) > 0`. A test pins this on the
//! unit tet.

use super::P3;

/// Sign of an exact predicate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(i8)]
pub enum Sign {
    /// Strictly negative.
    Negative = -1,
    /// Exactly zero.
    Zero = 0,
    /// Strictly positive.
    Positive = 1,
}

impl Sign {
    /// Sign of a floating-point value (which must come from an exact predicate).
    #[inline]
    pub fn of(x: f64) -> Sign {
        if x > 0.0 {
            Sign::Positive
        } else if x < 0.0 {
            Sign::Negative
        } else {
            Sign::Zero
        }
    }

    /// As `-1`, `0` or `1`.
    #[inline]
    pub fn as_i8(self) -> i8 {
        self as i8
    }

    /// The opposite sign.
    #[inline]
    pub fn flip(self) -> Sign {
        match self {
            Sign::Negative => Sign::Positive,
            Sign::Zero => Sign::Zero,
            Sign::Positive => Sign::Negative,
        }
    }
}

/// Largest magnitude a coordinate may have for the predicates to stay exact:
/// the expansion arithmetic in `robust` needs products of differences to stay
/// finite, so coordinates are kept well inside the f64 range.
pub const MAX_COORD: f64 = 1.0e100;

/// Whether a coordinate is acceptable input for the predicates (finite and within
/// [`MAX_COORD`]).
#[inline]
pub fn valid_coord(x: f64) -> bool {
    x.is_finite() && x.abs() <= MAX_COORD
}

/// Whether every coordinate of a point is acceptable input for the predicates.
#[inline]
pub fn valid_point(p: P3) -> bool {
    valid_coord(p[0]) && valid_coord(p[1]) && valid_coord(p[2])
}

#[inline]
fn c(p: P3) -> robust::Coord3D<f64> {
    robust::Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// Exact orientation of the tet `a b c d`: positive when its volume is positive.
///
/// Inputs must satisfy [`valid_point`]; callers validate coordinates when a mesh
/// or tool is loaded, so this is checked only in debug builds.
#[inline]
pub fn orient(a: P3, b: P3, c_: P3, d: P3) -> Sign {
    debug_assert!(
        valid_point(a) && valid_point(b) && valid_point(c_) && valid_point(d),
        "predicate input must be finite (validated at load)"
    );
    Sign::of(-robust::orient3d(c(a), c(b), c(c_), c(d)))
}

/// Raw exact value (with the project's sign) of [`orient`]; its magnitude is the
/// floating-point approximation of six times the volume.
#[inline]
pub fn orient_value(a: P3, b: P3, c_: P3, d: P3) -> f64 {
    -robust::orient3d(c(a), c(b), c(c_), c(d))
}

/// Checked variant of [`orient`]: `None` if any coordinate is NaN, infinite or out
/// of range.
pub fn orient_checked(a: P3, b: P3, c_: P3, d: P3) -> Option<Sign> {
    if valid_point(a) && valid_point(b) && valid_point(c_) && valid_point(d) {
        Some(orient(a, b, c_, d))
    } else {
        None
    }
}

/// Exact 2D orientation of `a b c` in the plane spanned by two coordinate axes
/// (`i`, `j`): positive for counter-clockwise. Used to test collinearity on a
/// projection.
#[inline]
pub fn orient2_axes(a: P3, b: P3, c_: P3, i: usize, j: usize) -> Sign {
    let p = |p: P3| robust::Coord { x: p[i], y: p[j] };
    Sign::of(robust::orient2d(p(a), p(b), p(c_)))
}

/// Whether three points are exactly collinear (all three axis projections are).
pub fn collinear(a: P3, b: P3, c_: P3) -> bool {
    orient2_axes(a, b, c_, 0, 1) == Sign::Zero
        && orient2_axes(a, b, c_, 1, 2) == Sign::Zero
        && orient2_axes(a, b, c_, 0, 2) == Sign::Zero
}

/// Where a segment meets a triangle, decided exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentHit {
    /// They do not meet (or the segment lies in the triangle's plane).
    Miss,
    /// The segment passes through the triangle's interior, from the side
    /// `from` of its plane (the sign of [`orient`] of the triangle with the
    /// segment's start: positive on the normal side) to the other.
    Face {
        /// Side of the segment's start.
        from: Sign,
    },
    /// Through the interior of edge `k` (corners `k`, `k + 1 mod 3`).
    Edge {
        /// The edge's first corner.
        k: u8,
        /// Side of the segment's start.
        from: Sign,
    },
    /// Through corner `k`.
    Corner {
        /// The corner.
        k: u8,
        /// Side of the segment's start.
        from: Sign,
    },
    /// An end of the segment lies on the closed triangle (`0`: the start).
    End(u8),
}

/// How the closed segment `p q` meets the closed triangle `a b c`, by exact
/// predicates only: its ends' sides of the triangle's plane, then the sides of
/// the line `p q` from the triangle's edges (all the same: through the
/// interior; one zero: through an edge; two zero: through a corner).
pub fn segment_triangle(p: P3, q: P3, t: [P3; 3]) -> SegmentHit {
    let [a, b, c_] = t;
    let sp = orient(a, b, c_, p);
    let sq = orient(a, b, c_, q);
    if sp == Sign::Zero && sq == Sign::Zero {
        return SegmentHit::Miss;
    }
    if sp == Sign::Zero || sq == Sign::Zero {
        let (end, x) = if sp == Sign::Zero { (0, p) } else { (1, q) };
        return if point_in_triangle_on_plane(x, t) {
            SegmentHit::End(end)
        } else {
            SegmentHit::Miss
        };
    }
    if sp == sq {
        return SegmentHit::Miss;
    }
    let e = [orient(p, q, a, b), orient(p, q, b, c_), orient(p, q, c_, a)];
    let pos = e.contains(&Sign::Positive);
    let neg = e.contains(&Sign::Negative);
    if pos && neg {
        return SegmentHit::Miss;
    }
    let z = |k: usize| e[k] == Sign::Zero;
    match (z(0), z(1), z(2)) {
        (false, false, false) => SegmentHit::Face { from: sp },
        (true, false, false) => SegmentHit::Edge { k: 0, from: sp },
        (false, true, false) => SegmentHit::Edge { k: 1, from: sp },
        (false, false, true) => SegmentHit::Edge { k: 2, from: sp },
        // Edges k and k + 1 meet at corner k + 1.
        (true, true, false) => SegmentHit::Corner { k: 1, from: sp },
        (false, true, true) => SegmentHit::Corner { k: 2, from: sp },
        (true, false, true) => SegmentHit::Corner { k: 0, from: sp },
        // All three zero: a degenerate (collinear) triangle.
        (true, true, true) => SegmentHit::Miss,
    }
}

/// Whether `x`, which lies in the plane of triangle `t`, lies in the closed
/// triangle: exact 2D orientations on the projection that keeps the triangle
/// largest (any projection that does not flatten it gives the same answer).
pub fn point_in_triangle_on_plane(x: P3, t: [P3; 3]) -> bool {
    let n = super::cross(super::sub(t[1], t[0]), super::sub(t[2], t[0]));
    let drop = (0..3)
        .max_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs()))
        .expect("three axes");
    let (i, j) = ((drop + 1) % 3, (drop + 2) % 3);
    let s = [
        orient2_axes(t[0], t[1], x, i, j),
        orient2_axes(t[1], t[2], x, i, j),
        orient2_axes(t[2], t[0], x, i, j),
    ];
    let pos = s.contains(&Sign::Positive);
    let neg = s.contains(&Sign::Negative);
    !(pos && neg) && (orient2_axes(t[0], t[1], t[2], i, j) != Sign::Zero)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_tet_is_positive() {
        let o = [0.0, 0.0, 0.0];
        let x = [1.0, 0.0, 0.0];
        let y = [0.0, 1.0, 0.0];
        let z = [0.0, 0.0, 1.0];
        assert_eq!(orient(o, x, y, z), Sign::Positive);
        assert_eq!(orient(o, y, x, z), Sign::Negative);
        assert!(crate::geom::det6(o, x, y, z) > 0.0);
        assert_eq!(orient(o, x, y, [0.5, 0.5, 0.0]), Sign::Zero);
    }

    #[test]
    fn exact_where_float_fails() {
        // d is on the plane of a b c exactly, but naive arithmetic rounds.
        let a = [0.1, 0.2, 0.3];
        let b = [1.1, 0.2, 0.3];
        let c_ = [0.1, 1.2, 0.3];
        let d = [0.7, 0.9, 0.3];
        assert_eq!(orient(a, b, c_, d), Sign::Zero);
        let tiny = [0.7, 0.9, f64::from_bits(0.3f64.to_bits() + 1)];
        assert_eq!(orient(a, b, c_, tiny), Sign::Positive);
    }

    #[test]
    fn rejects_non_finite() {
        let o = [0.0, 0.0, 0.0];
        assert_eq!(orient_checked(o, o, o, [f64::NAN, 0.0, 0.0]), None);
        assert_eq!(orient_checked(o, o, o, [f64::INFINITY, 0.0, 0.0]), None);
        assert!(orient_checked(o, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]).is_some());
    }

    #[test]
    fn collinearity() {
        assert!(collinear([0.0; 3], [1.0, 1.0, 1.0], [3.0, 3.0, 3.0]));
        assert!(!collinear([0.0; 3], [1.0, 1.0, 1.0], [3.0, 3.0, 3.5]));
    }

    #[test]
    fn segments_meet_triangles_at_the_element_they_hit() {
        let t = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
        let up = |x: f64, y: f64| ([x, y, -1.0], [x, y, 1.0]);
        let (p, q) = up(0.5, 0.5);
        assert_eq!(
            segment_triangle(p, q, t),
            SegmentHit::Face {
                from: Sign::Negative
            }
        );
        let (p, q) = up(1.0, 0.0);
        assert_eq!(
            segment_triangle(p, q, t),
            SegmentHit::Edge {
                k: 0,
                from: Sign::Negative
            }
        );
        let (p, q) = up(1.0, 1.0);
        assert!(matches!(
            segment_triangle(p, q, t),
            SegmentHit::Edge { k: 1, .. }
        ));
        for (x, y, k) in [(0.0, 0.0, 0u8), (2.0, 0.0, 1), (0.0, 2.0, 2)] {
            let (p, q) = up(x, y);
            assert_eq!(
                segment_triangle(q, p, t),
                SegmentHit::Corner {
                    k,
                    from: Sign::Positive
                },
                "corner {k}"
            );
        }
        let (p, q) = up(1.5, 1.5);
        assert_eq!(segment_triangle(p, q, t), SegmentHit::Miss);
        assert_eq!(
            segment_triangle([0.5, 0.5, 0.0], [0.5, 0.5, 1.0], t),
            SegmentHit::End(0)
        );
        assert_eq!(
            segment_triangle([0.5, 0.5, 1.0], [0.5, 0.5, 2.0], t),
            SegmentHit::Miss
        );
    }
}
