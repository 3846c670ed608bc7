//! The generalized winding number of a triangle surface (Jacobson et al. 2013)
//! with the hierarchical evaluation of Barill et al. 2018: 1 inside a closed
//! outward surface, 0 outside, and a smooth, robust answer for surfaces with
//! holes, overlaps or flipped triangles.
//!
//! Near a point every triangle's solid angle is summed exactly (Van Oosterom &
//! Strackee); a node of the hierarchy far from the point (its centre farther
//! than [`FAR`] times its radius) counts as one dipole, its area-weighted normal
//! at its area-weighted centre. Used by resect as the independent check of what
//! a surface tool cuts ([`inside_volume_estimate`]); the cut itself decides
//! sides exactly (`partition::surface`).

use super::bvh::Bvh;
use super::surface::TriSurface;
use super::{add, cross, dot, norm, scale, sub, Aabb, KahanSum, P3};
use rayon::prelude::*;

/// A node counts as one dipole when its centre is this many radii away. The
/// dipole is the first-order term: deep inside a ball the sum is off by about
/// 0.6 % (2 % at two radii), and near the surface, where the winding number
/// crosses ½, the nodes are opened and the triangles summed exactly.
pub const FAR: f64 = 4.0;

/// A node's dipole: area-weighted normal (half the cross products), the
/// area-weighted centre and the area.
#[derive(Clone, Copy, Debug)]
struct Dipole {
    normal: P3,
    centre: P3,
    area: f64,
}

/// A surface prepared for winding numbers.
pub struct Winding {
    tris: Vec<[P3; 3]>,
    bvh: Bvh,
    dipoles: Vec<Dipole>,
    radius: Vec<f64>,
}

/// Solid angle of triangle `t` seen from `p`, over 4π (positive seen from the
/// side its counter-clockwise normal points away from).
pub fn triangle_winding(p: P3, t: &[P3; 3]) -> f64 {
    let (a, b, c) = (sub(t[0], p), sub(t[1], p), sub(t[2], p));
    let (la, lb, lc) = (norm(a), norm(b), norm(c));
    let num = dot(a, cross(b, c));
    let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    num.atan2(den) / (2.0 * std::f64::consts::PI)
}

impl Winding {
    /// Prepares `s`.
    pub fn new(s: &TriSurface) -> Winding {
        let tris = s.triangle_points();
        let bvh = Bvh::build(&tris);
        let dipoles = bvh.fold(
            |t| {
                let [a, b, c] = tris[t as usize];
                let n = scale(cross(sub(b, a), sub(c, a)), 0.5);
                let area = norm(n);
                Dipole {
                    normal: n,
                    centre: scale(add(add(a, b), c), area / 3.0),
                    area,
                }
            },
            |x, y| Dipole {
                normal: add(x.normal, y.normal),
                centre: add(x.centre, y.centre),
                area: x.area + y.area,
            },
        );
        // (The fold summed area × centre; divide once.)
        let dipoles: Vec<Dipole> = dipoles
            .into_iter()
            .map(|d| Dipole {
                centre: if d.area > 0.0 {
                    scale(d.centre, 1.0 / d.area)
                } else {
                    d.centre
                },
                ..d
            })
            .collect();
        let boxes = bvh.fold(|t| Aabb::from_points(&tris[t as usize]), |a, b| a.union(b));
        let radius = boxes
            .iter()
            .zip(&dipoles)
            .map(|(b, d)| {
                (0..8)
                    .map(|k| {
                        let corner =
                            [0, 1, 2].map(|a| if k >> a & 1 == 1 { b.max[a] } else { b.min[a] });
                        norm(sub(corner, d.centre))
                    })
                    .fold(0.0, f64::max)
            })
            .collect();
        Winding {
            tris,
            bvh,
            dipoles,
            radius,
        }
    }

    /// Whether a triangle's box may touch box `b`.
    pub fn touches(&self, b: &Aabb) -> bool {
        self.bvh.any_overlapping(b)
    }

    /// The winding number at `p`.
    pub fn at(&self, p: P3) -> f64 {
        let mut w = 0.0;
        let mut far = 0.0;
        self.bvh.visit_nodes(
            |i, _| {
                let d = &self.dipoles[i];
                let r = sub(d.centre, p);
                let l = norm(r);
                if l > FAR * self.radius[i] {
                    far += dot(d.normal, r) / (4.0 * std::f64::consts::PI * l * l * l);
                    false
                } else {
                    true
                }
            },
            |t| w += triangle_winding(p, &self.tris[t as usize]),
        );
        w + far
    }
}

/// An estimate of the volume of a tet mesh's part where `inside` holds, with
/// its standard error: a tet whose four corners agree and which no boundary
/// crosses (`crossed` is false) counts whole, every other tet by `samples`
/// uniform points in it (a fixed pseudo-random sequence per tet, so the
/// estimate is the same on any thread count), with its binomial variance.
pub fn inside_volume_estimate(
    positions: &[P3],
    tets: &[[u32; 4]],
    inside: &(dyn Fn(P3) -> bool + Sync),
    crossed: &(dyn Fn(&Aabb) -> bool + Sync),
    samples: usize,
) -> (f64, f64) {
    let corner: Vec<bool> = positions.par_iter().map(|&x| inside(x)).collect();
    let parts: Vec<(f64, f64)> = tets
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            let p = t.map(|v| positions[v as usize]);
            let vol = super::tet_volume(p[0], p[1], p[2], p[3]);
            let c = t.map(|v| corner[v as usize]);
            if c.iter().all(|&x| x == c[0]) && !crossed(&Aabb::from_points(&p)) {
                return (if c[0] { vol } else { 0.0 }, 0.0);
            }
            let mut rng = (i as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
            let mut next = || {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                (rng >> 11) as f64 / (1u64 << 53) as f64
            };
            let hits = (0..samples)
                .filter(|_| inside(point_in_tet(&p, [next(), next(), next()])))
                .count();
            let f = hits as f64 / samples as f64;
            (vol * f, vol * vol * f * (1.0 - f) / samples as f64)
        })
        .collect();
    let (mut v, mut var) = (KahanSum::default(), KahanSum::default());
    for (a, b) in parts {
        v.add(a);
        var.add(b);
    }
    (v.value(), var.value().sqrt())
}

/// A uniform point in tet `p` from three uniform numbers (folding the cube
/// into the unit tet, Rocchini & Cignoni 2000).
fn point_in_tet(p: &[P3; 4], u: [f64; 3]) -> P3 {
    let [mut s, mut t, mut v] = u;
    if s + t > 1.0 {
        s = 1.0 - s;
        t = 1.0 - t;
    }
    if t + v > 1.0 {
        let tmp = v;
        v = 1.0 - s - t;
        t = 1.0 - tmp;
    } else if s + t + v > 1.0 {
        let tmp = v;
        v = s + t + v - 1.0;
        s = 1.0 - t - tmp;
    }
    let a = 1.0 - s - t - v;
    let mut x = scale(p[0], a);
    x = add(x, scale(p[1], s));
    x = add(x, scale(p[2], t));
    add(x, scale(p[3], v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_inside_zero_outside() {
        let s = TriSurface::geodesic_sphere([0.0; 3], 10.0, 8);
        let w = Winding::new(&s);
        for p in [[0.0; 3], [3.0, -4.0, 5.0], [9.0, 0.0, 0.0]] {
            assert!((w.at(p) - 1.0).abs() < 1e-2, "{p:?}: {}", w.at(p));
        }
        for p in [[11.0, 0.0, 0.0], [40.0, 30.0, -20.0]] {
            assert!(w.at(p).abs() < 1e-2, "{p:?}: {}", w.at(p));
        }
        // The exact sum agrees with the hierarchy.
        let p = [2.0, 1.0, -3.0];
        let exact: f64 = w.tris.iter().map(|t| triangle_winding(p, t)).sum();
        assert!((exact - 1.0).abs() < 1e-9 && (w.at(p) - exact).abs() < 1e-2);
        // A tet's uniform points stay inside it and fill it evenly.
        let tet = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let mut c = [0.0; 3];
        let n = 20000;
        let mut r = 7u64;
        for _ in 0..n {
            let mut next = || {
                r = r
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (r >> 11) as f64 / (1u64 << 53) as f64
            };
            let x = point_in_tet(&tet, [next(), next(), next()]);
            assert!(x.iter().all(|&v| v >= 0.0) && x.iter().sum::<f64>() <= 1.0 + 1e-12);
            c = add(c, scale(x, 1.0 / n as f64));
        }
        assert!(c.iter().all(|&v| (v - 0.25).abs() < 0.01), "{c:?}");
    }
}
