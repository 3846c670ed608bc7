//! Tumours given as closed triangle surfaces (`--tumour FILE`) rather than mesh
//! materials: their figures in a view from the surface and the partitioned tets.
//!
//! The margin is the smallest distance between the surface and the cut surface (0
//! where they cross). A tumour the cut does not cross lies wholly on one side: it is
//! R0 when its vertices lie in resected tets (or nearest to them, outside the organ)
//! and wholly in the remnant otherwise. Only for a tumour the cut crosses is the
//! volume left in the remnant estimated: the share of the centres of a grid of
//! [`GRID_CELLS`] cells along the tumour's longest side that lie inside it and in a
//! remnant tet, times its enclosed volume.

use rayon::prelude::*;

use crate::geom::{ray::ray_triangle, sub, Aabb, TriSurface, P3};
use crate::partition::stored::{locate_points, PointTet};
use crate::partition::Partition;

/// Grid cells along a crossed tumour's longest side for the remnant estimate.
pub const GRID_CELLS: usize = 48;

/// A tumour's triangles as points.
pub(super) fn triangles(s: &TriSurface) -> Vec<[P3; 3]> {
    s.triangles
        .iter()
        .map(|t| t.map(|v| s.positions[v as usize]))
        .collect()
}

/// Whether some edge of `a` passes through a triangle of `b` (one of them must,
/// where two closed surfaces cross, in one direction or the other).
fn edges_cross(a: &[[P3; 3]], b: &[[P3; 3]]) -> bool {
    let boxes: Vec<Aabb> = b.iter().map(Aabb::from_points).collect();
    a.par_iter().any(|t| {
        (0..3).any(|k| {
            let (p, q) = (t[k], t[(k + 1) % 3]);
            let edge = Aabb::from_points(&[p, q]);
            b.iter().zip(&boxes).any(|(u, bx)| {
                edge.overlaps(bx)
                    && ray_triangle(p, sub(q, p), u[0], u[1], u[2]).is_some_and(|s| s <= 1.0)
            })
        })
    })
}

/// Whether the surfaces `a` and `b` cross.
pub(super) fn surfaces_cross(a: &[[P3; 3]], b: &[[P3; 3]]) -> bool {
    edges_cross(a, b) || edges_cross(b, a)
}

/// The grid centres inside the closed surface `tris` (box `bb`), by the parity of
/// the crossings of a line along z through each column of centres.
fn inside_points(tris: &[[P3; 3]], bb: &Aabb) -> Vec<P3> {
    let e = bb.extent();
    let cell = e[0].max(e[1]).max(e[2]) / GRID_CELLS as f64;
    if cell <= 0.0 {
        return Vec::new();
    }
    let n = e.map(|x| ((x / cell).ceil() as usize).max(1));
    let columns: Vec<(usize, usize)> = (0..n[1])
        .flat_map(|j| (0..n[0]).map(move |i| (i, j)))
        .collect();
    columns
        .par_iter()
        .flat_map_iter(|&(i, j)| {
            let x = bb.min[0] + (i as f64 + 0.5) * cell;
            let y = bb.min[1] + (j as f64 + 0.5) * cell;
            let below = [x, y, bb.min[2] - cell];
            let up = [0.0, 0.0, e[2] + 2.0 * cell];
            let mut hits: Vec<f64> = tris
                .iter()
                .filter_map(|t| ray_triangle(below, up, t[0], t[1], t[2]))
                .map(|s| below[2] + s * up[2])
                .collect();
            hits.sort_by(f64::total_cmp);
            (0..n[2]).filter_map(move |k| {
                let z = bb.min[2] + (k as f64 + 0.5) * cell;
                let crossed = hits.iter().filter(|&&h| h < z).count();
                (crossed % 2 == 1).then_some([x, y, z])
            })
        })
        .collect()
}

/// What is left of a surface tumour in the remnant: `(volume left, R0)`.
/// `crossed`: the cut crosses its surface; `resected[t]`: tet `t` is resected.
pub(super) fn left_in_remnant(
    part: &Partition,
    resected: &[bool],
    surface: &TriSurface,
    crossed: bool,
) -> (f64, bool) {
    let volume = surface.volume().abs();
    let in_remnant = |points: &[P3]| -> usize {
        locate_points(part, points)
            .iter()
            .filter(|l| l.is_some_and(|l| !resected[l.tet() as usize]))
            .count()
    };
    if !crossed {
        let left = in_remnant(&surface.positions) > 0;
        return if left { (volume, false) } else { (0.0, true) };
    }
    let tris = triangles(surface);
    let inside = inside_points(&tris, &surface.bounds());
    if inside.is_empty() {
        return (0.0, false);
    }
    let share = in_remnant(&inside) as f64 / inside.len() as f64;
    (volume * share, false)
}

/// Why the tumour surface `surface` (named `name`) cannot be measured in `part`,
/// if it cannot: it is not closed (its inside, volume and R0 are undefined), or
/// none of its vertices lies in a tet of the organ (a file in another frame, whose
/// figures would be meaningless: the organ holds nothing of it).
pub fn tumour_problem(part: &Partition, name: &str, surface: &TriSurface) -> Option<String> {
    if let Some(why) = open_tumour(name, surface) {
        return Some(why);
    }
    let inside = locate_points(part, &surface.positions)
        .iter()
        .any(|l| matches!(l, Some(PointTet::Inside(_))));
    if inside {
        return None;
    }
    let (b, m) = (surface.bounds(), part.mesh.bounds());
    let span = |a: &Aabb| {
        let f = |p: P3| format!("{:.1},{:.1},{:.1}", p[0], p[1], p[2]);
        format!("{} to {}", f(a.min), f(a.max))
    };
    Some(format!(
        "tumour {name} lies wholly outside the organ: none of its {} vertices is in a tet \
         (its bounds {}, the mesh's {}); is it in another frame? Give it in the mesh's millimetres",
        surface.positions.len(),
        span(&b),
        span(&m)
    ))
}

/// Why the tumour surface `surface` (named `name`) is not closed, if it is not.
pub fn open_tumour(name: &str, surface: &TriSurface) -> Option<String> {
    let e = surface.edge_report();
    (!e.is_closed()).then(|| {
        format!(
            "tumour {name}: a tumour must be a closed surface, and this one has {} open edges \
             ({} non-manifold and {} misoriented edges, {} degenerate triangles; `resect mesh validate` shows them)",
            e.boundary, e.non_manifold, e.misoriented, e.degenerate
        )
    })
}
