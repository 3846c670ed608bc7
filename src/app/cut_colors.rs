//! The cut surface coloured by its distance to the nearest tumour: red nearer than
//! [`CutColors::near_mm`], yellow nearer than [`CutColors::far_mm`], green beyond.
//!
//! The cut surface of a view is every organ triangle that is not on the organ's
//! boundary (a face between two regions, shown because the region across is hidden
//! or drawn apart). Each gets the band of its centroid's distance to the nearest
//! tumour triangle, 0 when the centroid lies inside a tumour (a cut through a tumour
//! is red all over, not only near its rim), and is drawn in a style of its own that
//! counts as its region in the id buffer ([`RegionStyle::counts_as`]), so region
//! pixel counts do not change.
//! The same code colours `resect render`, the mirror, replays and the headset.

use std::collections::{HashMap, HashSet};

use super::scene::OrganPart;
use crate::geom::{dist, distance::closest_on_triangle, P3};
use crate::partition::Partition;
use crate::view::RegionStyle;

/// Distance bands of the cut surface (mesh units, millimetres for every shipped mesh).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CutColors {
    /// Nearer than this to a tumour: [`CUT_NEAR_COLOR`].
    pub near_mm: f64,
    /// Nearer than this (and not nearer than `near_mm`): [`CUT_MID_COLOR`]; beyond:
    /// [`CUT_FAR_COLOR`].
    pub far_mm: f64,
}

impl Default for CutColors {
    fn default() -> Self {
        CutColors {
            near_mm: 5.0,
            far_mm: 10.0,
        }
    }
}

impl CutColors {
    /// Parses `NEAR,FAR` (millimetres, 0 < NEAR < FAR, finite).
    pub fn parse(s: &str) -> Result<CutColors, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("{s}: expected two distances NEAR,FAR in mm, e.g. 5,10"))?;
        match v[..] {
            [near, far] if near > 0.0 && near < far && far.is_finite() => Ok(CutColors {
                near_mm: near,
                far_mm: far,
            }),
            _ => Err(format!(
                "{s}: expected two distances NEAR,FAR in mm with 0 < NEAR < FAR, e.g. 5,10"
            )),
        }
    }
}

/// Colour of the cut surface nearer than `near_mm` to a tumour.
pub const CUT_NEAR_COLOR: [f32; 4] = [0.85, 0.12, 0.10, 1.0];
/// Colour of the cut surface between `near_mm` and `far_mm` from a tumour.
pub const CUT_MID_COLOR: [f32; 4] = [0.92, 0.78, 0.12, 1.0];
/// Colour of the cut surface farther than `far_mm` from every tumour.
pub const CUT_FAR_COLOR: [f32; 4] = [0.20, 0.68, 0.25, 1.0];

/// A triangle's key by its corners' f32 bits, in sorted order.
fn tri_key(t: [[f32; 3]; 3]) -> [[u32; 3]; 3] {
    let mut k = t.map(|p| p.map(f32::to_bits));
    k.sort_unstable();
    k
}

/// Tumour triangles binned in cubes of side `cell`.
struct Bins {
    cell: f64,
    bins: HashMap<[i64; 3], Vec<[P3; 3]>>,
}

impl Bins {
    fn new(tris: &[[P3; 3]], cell: f64) -> Bins {
        let mut b = Bins {
            cell,
            bins: HashMap::new(),
        };
        for t in tris {
            let bb = crate::geom::Aabb::from_points(t);
            let (lo, hi) = (b.key(bb.min), b.key(bb.max));
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        b.bins.entry([x, y, z]).or_default().push(*t);
                    }
                }
            }
        }
        b
    }

    fn key(&self, p: P3) -> [i64; 3] {
        p.map(|x| (x / self.cell).floor() as i64)
    }

    /// The distance from `q` to the nearest triangle within one cell of it, or
    /// infinity (every triangle nearer than `cell` is found).
    fn distance(&self, q: P3) -> f64 {
        let k = self.key(q);
        let mut best = f64::INFINITY;
        for d in 0..27i64 {
            let n = [k[0] + d % 3 - 1, k[1] + d / 3 % 3 - 1, k[2] + d / 9 - 1];
            for t in self.bins.get(&n).into_iter().flatten() {
                best = best.min(dist(q, closest_on_triangle(q, t)));
            }
        }
        best
    }
}

/// Whether points lie inside the closed tumour surfaces: the parity of a ray's
/// crossings, the majority of three rays in directions no mesh is aligned with
/// (a ray that grazes an edge is outvoted).
struct Inside<'a> {
    tris: &'a [[P3; 3]],
    bvh: crate::geom::bvh::Bvh,
    bounds: crate::geom::Aabb,
}

impl<'a> Inside<'a> {
    const RAYS: [P3; 3] = [
        [0.267_261, 0.534_522, 0.801_784],
        [-0.639_602, 0.426_401, 0.639_602],
        [0.408_248, -0.816_497, 0.408_248],
    ];

    fn new(tris: &'a [[P3; 3]]) -> Inside<'a> {
        let bvh = crate::geom::bvh::Bvh::build(tris);
        Inside {
            bounds: bvh.bounds(),
            tris,
            bvh,
        }
    }

    fn contains(&self, q: P3) -> bool {
        if !self.bounds.contains(q) {
            return false;
        }
        let reach = 2.0 * self.bounds.diagonal();
        let odd = Inside::RAYS.iter().filter(|d| {
            let far = std::array::from_fn(|i| q[i] + reach * d[i]);
            let dir = crate::geom::sub(far, q);
            let mut crossings = 0usize;
            self.bvh.along_segment(q, far, |i| {
                let t = &self.tris[i as usize];
                let hit = crate::geom::ray::ray_triangle(q, dir, t[0], t[1], t[2]);
                crossings += usize::from(hit.is_some_and(|s| s > 0.0 && s <= 1.0));
            });
            crossings % 2 == 1
        });
        odd.count() >= 2
    }
}

/// Colours the cut triangles of `organ` (a view of `p`) by their distance to the
/// nearest of `tumours`' triangles; nothing changes without tumours.
pub fn colour_cut(p: &Partition, organ: &mut OrganPart, tumours: &[[P3; 3]], colors: &CutColors) {
    if tumours.is_empty() || organ.mesh.tri_region.is_empty() {
        return;
    }
    let f = |v: u32| p.mesh.positions[v as usize].map(|x| x as f32);
    let boundary: HashSet<[[u32; 3]; 3]> = p
        .adjacency
        .boundary_faces()
        .into_iter()
        .map(|h| tri_key(p.mesh.half_face(h).map(f)))
        .collect();
    let bins = Bins::new(tumours, colors.far_mm);
    let inside = Inside::new(tumours);
    let base = organ.styles.iter().map(|s| s.id + 1).max().unwrap_or(0);
    let bands = [CUT_NEAR_COLOR, CUT_MID_COLOR, CUT_FAR_COLOR];
    let mesh = &mut organ.mesh;
    for (k, region) in mesh.tri_region.iter_mut().enumerate() {
        let t: [[f32; 3]; 3] =
            std::array::from_fn(|c| mesh.positions[mesh.indices[3 * k + c] as usize]);
        if boundary.contains(&tri_key(t)) {
            continue;
        }
        let centre: P3 = std::array::from_fn(|i| t.iter().map(|q| q[i] as f64).sum::<f64>() / 3.0);
        let d = if inside.contains(centre) {
            0.0
        } else {
            bins.distance(centre)
        };
        let band = if d < colors.near_mm {
            0
        } else if d < colors.far_mm {
            1
        } else {
            2
        };
        let Some(own) = organ.styles.iter().find(|s| s.id == *region).copied() else {
            continue;
        };
        let id = base + 3 * own.id + band;
        let style = RegionStyle {
            id,
            color: bands[band as usize],
            mode: own.mode,
            counts_as: Some(own.counts_as.unwrap_or(own.id)),
        };
        if !organ.styles.iter().any(|s| s.id == id) {
            organ.styles.push(style);
        }
        *region = id;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::scene::{organ_part, tumour_triangles};
    use crate::partition::interface::material_surface;
    use crate::partition::Tool;
    use crate::view::DrawMode;

    /// A 40 mm box with a ball tumour (material 2) of radius 6 about (20, 20, 14),
    /// cut at z = 23; the upper side hidden.
    fn cut_ball() -> (Partition, OrganPart, Vec<[P3; 3]>) {
        cut_ball_at(23.0)
    }

    /// [`cut_ball`] cut at `z`.
    fn cut_ball_at(z: f64) -> (Partition, OrganPart, Vec<[P3; 3]>) {
        let mut m = crate::mesh::grid::box_mesh([20, 20, 20], [0.0; 3], [40.0; 3]);
        for t in 0..m.tets.len() {
            if m.tets[t]
                .iter()
                .all(|&v| dist(m.positions[v as usize], [20.0, 20.0, 14.0]) <= 6.0)
            {
                m.materials[t] = 2;
            }
        }
        let mut p = Partition::new(m, crate::geom::Tolerances::default()).unwrap();
        p.apply(&Tool::Plane {
            point: [0.0, 0.0, z],
            normal: [0.0, 0.0, 1.0],
        })
        .unwrap();
        let organ = organ_part(
            &p,
            u64::MAX,
            &[(0, DrawMode::Hidden), (1, DrawMode::Opaque)],
        );
        let s = material_surface(&p, 2);
        let tumours: Vec<[P3; 3]> = s
            .triangles
            .iter()
            .map(|t| t.map(|v| p.mesh.positions[v as usize]))
            .collect();
        (p, organ, tumours)
    }

    #[test]
    fn cut_triangles_take_the_band_of_their_distance_and_count_as_their_region() {
        let (p, mut organ, tumours) = cut_ball();
        let before = organ.clone();
        let colors = CutColors {
            near_mm: 10.0,
            far_mm: 20.0,
        };
        colour_cut(&p, &mut organ, &tumours, &colors);
        let mut seen = [0usize; 3];
        for (k, (&was, &now)) in before
            .mesh
            .tri_region
            .iter()
            .zip(&organ.mesh.tri_region)
            .enumerate()
        {
            let t: [P3; 3] = std::array::from_fn(|c| {
                organ.mesh.positions[organ.mesh.indices[3 * k + c] as usize].map(f64::from)
            });
            let on_cut = t.iter().all(|q| (q[2] - 23.0).abs() < 1e-4);
            let style = organ.styles.iter().find(|s| s.id == now).unwrap();
            if !on_cut {
                assert_eq!(now, was, "triangle {k} is on the boundary: not recoloured");
                continue;
            }
            assert_eq!(style.counts_as, Some(was), "triangle {k}");
            let c: P3 = std::array::from_fn(|i| t.iter().map(|q| q[i]).sum::<f64>() / 3.0);
            let d = tumours
                .iter()
                .map(|u| dist(c, closest_on_triangle(c, u)))
                .fold(f64::INFINITY, f64::min);
            let band = [CUT_NEAR_COLOR, CUT_MID_COLOR, CUT_FAR_COLOR]
                .iter()
                .position(|&x| x == style.color)
                .unwrap();
            let want = if d < 10.0 {
                0
            } else if d < 20.0 {
                1
            } else {
                2
            };
            assert_eq!(band, want, "triangle {k} at {d} mm");
            seen[band] += 1;
        }
        assert!(seen.iter().all(|&n| n > 0), "{seen:?}");
        // Without tumours nothing changes.
        let mut plain = before.clone();
        colour_cut(&p, &mut plain, &[], &colors);
        assert_eq!(plain, before);
        // Tumour surfaces as the scene draws them give the same answer.
        let drawn = crate::app::scene::snapshot_parts(&p);
        let tris = tumour_triangles(drawn.tumours.iter().map(|t| &t.mesh));
        assert_eq!(tris.len(), tumours.len());
    }

    #[test]
    fn a_cut_through_the_tumour_is_near_all_over_it() {
        // Through the ball's centre: the cut's middle lies farther than `near_mm`
        // from the tumour's surface, but inside it.
        let (p, mut organ, tumours) = cut_ball_at(14.0 + 1e-3);
        let colors = CutColors {
            near_mm: 1.0,
            far_mm: 2.0,
        };
        colour_cut(&p, &mut organ, &tumours, &colors);
        let mut inside = 0;
        for k in 0..organ.mesh.tri_region.len() {
            let t: [P3; 3] = std::array::from_fn(|c| {
                organ.mesh.positions[organ.mesh.indices[3 * k + c] as usize].map(f64::from)
            });
            let c: P3 = std::array::from_fn(|i| t.iter().map(|q| q[i]).sum::<f64>() / 3.0);
            let on_cut = t.iter().all(|q| (q[2] - 14.001).abs() < 1e-3);
            let surface = tumours
                .iter()
                .map(|u| dist(c, closest_on_triangle(c, u)))
                .fold(f64::INFINITY, f64::min);
            // Inside the tumour's tets and farther than `near_mm` from their surface.
            if on_cut && dist(c, [20.0, 20.0, c[2]]) < 3.0 && surface > colors.near_mm {
                let id = organ.mesh.tri_region[k];
                let style = organ.styles.iter().find(|s| s.id == id).unwrap();
                assert_eq!(
                    style.color, CUT_NEAR_COLOR,
                    "triangle {k}, {surface:.2} mm deep"
                );
                inside += 1;
            }
        }
        assert!(inside > 8, "{inside} cut triangles well inside the tumour");
    }

    #[test]
    fn bands_parse_and_bad_ones_are_named() {
        assert_eq!(
            CutColors::parse("3,7.5"),
            Ok(CutColors {
                near_mm: 3.0,
                far_mm: 7.5
            })
        );
        for bad in ["5", "10,5", "0,5", "a,b", "5,inf"] {
            let e = CutColors::parse(bad).unwrap_err();
            assert!(e.starts_with(bad) && e.contains("NEAR,FAR"), "{e}");
        }
    }
}
