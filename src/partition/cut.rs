//! Splitting one cut tet into child tets from the case table.
//!
//! Pyramids and prisms are split by the smallest-global-id rule (Dompierre et
//! al. 1999): every quadrilateral face gets the diagonal through its smallest
//! vertex id, so two tets sharing a quad agree without talking to each other, and
//! a prism always splits into three tets.

/// A piece of a cut tet over local indices (0–3 vertices, 4 + e edge crossings).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Piece {
    /// A tet, positively ordered.
    Tet([u8; 4]),
    /// Quad `q0 q1 q2 q3` then apex; `q0 q1 q2 apex` positive.
    Pyramid([u8; 5]),
    /// Triangles `a0 a1 a2` and `b0 b1 b2` with `a_i`–`b_i` edges; `a0 a1 a2 b0` positive.
    Prism([u8; 6]),
}

impl Piece {
    /// Number of tets this piece becomes.
    #[inline]
    pub fn tet_count(&self) -> usize {
        match self {
            Piece::Tet(_) => 1,
            Piece::Pyramid(_) => 2,
            Piece::Prism(_) => 3,
        }
    }

    /// Emits the piece's tets over global ids (`ids[l]` for local index `l`).
    #[inline]
    pub fn emit(&self, ids: &[u32; 10], out: &mut impl FnMut([u32; 4])) {
        match *self {
            Piece::Tet(t) => out(t.map(|l| ids[l as usize])),
            Piece::Pyramid(p) => {
                let q = [
                    ids[p[0] as usize],
                    ids[p[1] as usize],
                    ids[p[2] as usize],
                    ids[p[3] as usize],
                ];
                let apex = ids[p[4] as usize];
                split_pyramid(q, apex, out);
            }
            Piece::Prism(r) => split_prism(r.map(|l| ids[l as usize]), out),
        }
    }
}

/// Splits a pyramid (quad `q` cyclic, `q0 q1 q2 apex` positive) by the diagonal
/// through the quad's smallest id.
#[inline]
pub fn split_pyramid(q: [u32; 4], apex: u32, out: &mut impl FnMut([u32; 4])) {
    let m = (0..4).min_by_key(|&i| q[i]).expect("four corners");
    if m % 2 == 0 {
        out([q[0], q[1], q[2], apex]);
        out([q[0], q[2], q[3], apex]);
    } else {
        out([q[1], q[2], q[3], apex]);
        out([q[1], q[3], q[0], apex]);
    }
}

/// Splits a prism `[a0 a1 a2 b0 b1 b2]` (`a0 a1 a2 b0` positive) into three tets
/// with every quad's diagonal through its smallest id.
#[inline]
pub fn split_prism(r: [u32; 6], out: &mut impl FnMut([u32; 4])) {
    let m = (0..6).min_by_key(|&i| r[i]).expect("six corners");
    // Mirror top and bottom (keeping orientation) so the smallest is on the bottom.
    let r = if m >= 3 {
        [r[3], r[5], r[4], r[0], r[2], r[1]]
    } else {
        r
    };
    let m = (0..3).min_by_key(|&i| r[i]).expect("three corners");
    let a = [r[m], r[(m + 1) % 3], r[(m + 2) % 3]];
    let b = [r[3 + m], r[3 + (m + 1) % 3], r[3 + (m + 2) % 3]];
    out([a[0], b[0], b[1], b[2]]);
    let lo = a[1].min(a[2]).min(b[1]).min(b[2]);
    if lo == a[1] || lo == b[2] {
        out([a[0], a[1], a[2], b[2]]);
        out([a[0], a[1], b[2], b[1]]);
    } else {
        out([a[0], a[1], a[2], b[1]]);
        out([a[0], b[1], a[2], b[2]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::det6;

    fn perms6() -> Vec<[u32; 6]> {
        let mut out = Vec::new();
        let mut p = [0u32, 1, 2, 3, 4, 5];
        fn heap(k: usize, p: &mut [u32; 6], out: &mut Vec<[u32; 6]>) {
            if k == 1 {
                out.push(*p);
                return;
            }
            for i in 0..k {
                heap(k - 1, p, out);
                if k.is_multiple_of(2) {
                    p.swap(i, k - 1);
                } else {
                    p.swap(0, k - 1);
                }
            }
        }
        heap(6, &mut p, &mut out);
        out
    }

    #[test]
    fn prism_splits_positive_and_tiles_for_every_id_order() {
        // A frustum: the part of a tet below a cut, as the cut cases produce.
        let base = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
        let apex = [0.3, 0.4, 2.0];
        let top = base.map(|b| crate::geom::lerp(b, apex, 0.4));
        let pts = [base[0], base[1], base[2], top[0], top[1], top[2]];
        let mut vol_ref = 0.0;
        split_prism([0, 1, 2, 3, 4, 5], &mut |t| {
            vol_ref += det6(
                pts[t[0] as usize],
                pts[t[1] as usize],
                pts[t[2] as usize],
                pts[t[3] as usize],
            )
        });
        for ids in perms6() {
            // ids[i] is the global id of local vertex i; invert to find positions.
            let pos = |g: u32| pts[ids.iter().position(|&x| x == g).expect("id")];
            let mut vol = 0.0;
            let mut n = 0;
            split_prism(ids, &mut |t| {
                let d = det6(pos(t[0]), pos(t[1]), pos(t[2]), pos(t[3]));
                assert!(d > 0.0, "ids {ids:?} tet {t:?} has det {d}");
                vol += d;
                n += 1;
            });
            assert_eq!(n, 3);
            assert!((vol - vol_ref).abs() < 1e-12, "{vol} vs {vol_ref}");
        }
    }
}
