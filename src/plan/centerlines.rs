//! The vessels a cut crosses, from their centerlines (`--vessels FILE.vtp`): where
//! each polyline segment passes through a triangle of the cut surface, the angle
//! between the centerline and the cut there, and the vessel's radius there.
//!
//! A crossing is the point where a segment meets a cut triangle (plain floating
//! point, as the surface crossings: figures, not side decisions). A point found on
//! several triangles (a shared edge or corner) or at a polyline vertex (the end of
//! one segment, the start of the next) counts once: hits along a polyline closer
//! than 1e-9 of the scene's size are one. The angle is that of the segment to the
//! triangle's plane: 90° square across, as the surface crossings report it. The
//! radius comes from the centerline's radius array (interpolated along the
//! segment) when it has one; else from the vessel's surface when it is given too
//! (`ivc_centerline.vtp` pairs with `ivc.ply`), as the distance from the crossing
//! to the nearest point of that surface; else it is unknown.

use serde::Serialize;

use super::report::Vessel;
use crate::geom::bvh::Bvh;
use crate::geom::distance::closest_on_triangle;
use crate::geom::ray::ray_triangle;
use crate::geom::{cross, dist, dot, norm, sub, Aabb, TriSurface, P3};
use crate::mesh::io::Centerline;

/// Where the radius at a centerline crossing comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RadiusFrom {
    /// The centerline's radius array, interpolated along the segment.
    Array,
    /// The distance to the nearest point of the vessel's surface.
    Surface,
    /// Neither is given: the radius is unknown.
    Unknown,
}

/// One place where the cut crosses a vessel's centerline.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CenterlineCrossing {
    /// The vessel (its centerline file's name).
    pub vessel: String,
    /// Where the centerline meets the cut surface.
    pub point: P3,
    /// The vessel's radius there (mm); `None` when unknown.
    pub radius_mm: Option<f64>,
    /// Where the radius comes from.
    pub radius_from: RadiusFrom,
    /// The radius array's name or the surface file's (`None` when unknown).
    pub radius_source: Option<String>,
    /// Angle between the centerline and the cut surface (degrees; 90: square across).
    pub angle_deg: f64,
    /// The polyline (0-based, in file order) the crossing lies on.
    pub line: usize,
    /// Its segment (0-based along the polyline).
    pub segment: usize,
}

/// A vessel centerline to measure, with its name and the vessel's surface when
/// one is given.
#[derive(Clone, Copy, Debug)]
pub struct CenterlineVessel<'a> {
    /// How the report names it (the file).
    pub name: &'a str,
    /// The centerline.
    pub centerline: &'a Centerline,
    /// The vessel's surface, for the radius when the centerline has none.
    pub surface: Option<Vessel<'a>>,
}

/// A file name without its extension and without a `_centerline` suffix.
fn vessel_stem(name: &str) -> &str {
    let stem = std::path::Path::new(name)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(name);
    stem.strip_suffix("_centerline").unwrap_or(stem)
}

/// The surface among `surfaces` of the same vessel as the centerline `name`:
/// `NAME_centerline.vtp` (or `NAME.vtp`) pairs with `NAME.ply`, `NAME.stl`, …
pub fn paired_surface<'a>(name: &str, surfaces: &[Vessel<'a>]) -> Option<Vessel<'a>> {
    let stem = vessel_stem(name);
    surfaces
        .iter()
        .find(|s| vessel_stem(s.name) == stem)
        .copied()
}

/// A segment meeting a cut triangle: along which segment of the polyline, where
/// along it (0..=1), the point, and the angle to the triangle's plane.
struct Hit {
    segment: usize,
    s: f64,
    point: P3,
    angle_deg: f64,
}

/// The angle (degrees) between direction `d` and the plane of triangle `t`.
fn angle_to_plane(d: P3, t: &[P3; 3]) -> f64 {
    let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
    let sin = (dot(d, n).abs() / (norm(d) * norm(n))).clamp(0.0, 1.0);
    sin.asin().to_degrees()
}

/// Where the polyline `line` of `c` meets the cut, in order along it, each point
/// once (hits within `eps` of the previous one are dropped).
fn line_hits(c: &Centerline, line: &[u32], cut: &[[P3; 3]], bvh: &Bvh, eps: f64) -> Vec<Hit> {
    let mut hits = Vec::new();
    for (segment, w) in line.windows(2).enumerate() {
        let (a, b) = (c.points[w[0] as usize], c.points[w[1] as usize]);
        let d = sub(b, a);
        let mut found: Vec<Hit> = Vec::new();
        bvh.along_segment(a, b, |t| {
            let tri = &cut[t as usize];
            if let Some(s) = ray_triangle(a, d, tri[0], tri[1], tri[2]).filter(|&s| s <= 1.0) {
                found.push(Hit {
                    segment,
                    s,
                    point: std::array::from_fn(|k| a[k] + s * d[k]),
                    angle_deg: angle_to_plane(d, tri),
                });
            }
        });
        found.sort_by(|x, y| x.s.total_cmp(&y.s));
        hits.extend(found);
    }
    let mut out: Vec<Hit> = Vec::with_capacity(hits.len());
    for h in hits {
        if out.last().is_none_or(|p| dist(p.point, h.point) > eps) {
            out.push(h);
        }
    }
    out
}

/// The distance from `p` to the nearest point of the surface `s` (with its
/// hierarchy `bvh`).
fn distance_to_surface(p: P3, s: &TriSurface, bvh: &Bvh) -> Option<f64> {
    let tri = |t: u32| s.triangles[t as usize].map(|v| s.positions[v as usize]);
    bvh.nearest(p, |t| {
        let q = closest_on_triangle(p, &tri(t));
        dot(sub(p, q), sub(p, q))
    })
    .map(|(_, d2)| d2.sqrt())
}

/// How the radius is found for one centerline: from its array, from a surface
/// (with its hierarchy), or not at all.
enum RadiusBy<'a> {
    Array(&'a [f64], &'a str),
    Surface(&'a TriSurface, Bvh, &'a str),
    Unknown,
}

impl<'a> RadiusBy<'a> {
    fn of(v: &CenterlineVessel<'a>) -> RadiusBy<'a> {
        let c = v.centerline;
        match (&c.radius, v.surface) {
            (Some(r), _) => RadiusBy::Array(r, c.radius_array.as_deref().unwrap_or("radius")),
            (None, Some(s)) => RadiusBy::Surface(
                s.surface,
                Bvh::build(&super::anatomy::triangles(s.surface)),
                s.name,
            ),
            (None, None) => RadiusBy::Unknown,
        }
    }

    /// The radius at `h` on the polyline `line`, where it comes from and its source.
    fn at(&self, line: &[u32], h: &Hit) -> (Option<f64>, RadiusFrom, Option<String>) {
        match self {
            RadiusBy::Array(r, name) => {
                let (a, b) = (r[line[h.segment] as usize], r[line[h.segment + 1] as usize]);
                let radius = a + h.s * (b - a);
                (Some(radius), RadiusFrom::Array, Some(name.to_string()))
            }
            RadiusBy::Surface(s, bvh, name) => (
                distance_to_surface(h.point, s, bvh),
                RadiusFrom::Surface,
                Some(name.to_string()),
            ),
            RadiusBy::Unknown => (None, RadiusFrom::Unknown, None),
        }
    }
}

/// A hierarchy over the cut surface's triangles, for [`crossings`].
pub fn cut_hierarchy(cut: &[[P3; 3]]) -> Bvh {
    Bvh::build(cut)
}

/// Where the cut surface `cut` (with its hierarchy `bvh`) crosses the centerline
/// of `v`: per polyline in file order, in order along it.
pub fn crossings(cut: &[[P3; 3]], bvh: &Bvh, v: &CenterlineVessel<'_>) -> Vec<CenterlineCrossing> {
    let c = v.centerline;
    if cut.is_empty() || c.lines.is_empty() {
        return Vec::new();
    }
    let scene = bvh.bounds().union(&Aabb::from_points(&c.points));
    let eps = 1e-9 * scene.diagonal();
    let radius = RadiusBy::of(v);
    let mut out = Vec::new();
    for (li, line) in c.lines.iter().enumerate() {
        for h in line_hits(c, line, cut, bvh, eps) {
            let (radius_mm, radius_from, radius_source) = radius.at(line, &h);
            out.push(CenterlineCrossing {
                vessel: v.name.to_string(),
                point: h.point,
                radius_mm,
                radius_from,
                radius_source,
                angle_deg: h.angle_deg,
                line: li,
                segment: h.segment,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centerline_pairs_with_the_surface_of_its_vessel() {
        let s = TriSurface {
            positions: Vec::new(),
            triangles: Vec::new(),
        };
        let surfaces = [
            Vessel {
                name: "portal_vein_main.ply",
                surface: &s,
            },
            Vessel {
                name: "ivc.stl",
                surface: &s,
            },
        ];
        let pair = |n: &str| paired_surface(n, &surfaces).map(|v| v.name);
        assert_eq!(pair("ivc_centerline.vtp"), Some("ivc.stl"));
        assert_eq!(pair("ivc.vtp"), Some("ivc.stl"));
        assert_eq!(
            pair("portal_vein_main_centerline.vtp"),
            Some("portal_vein_main.ply")
        );
        assert_eq!(pair("portal_vein_left_centerline.vtp"), None);
    }

    #[test]
    fn a_point_on_a_shared_edge_or_at_a_polyline_vertex_counts_once() {
        // The square [0, 2]² at z = 0 in two triangles sharing the diagonal.
        let cut = [
            [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0]],
            [[0.0, 0.0, 0.0], [2.0, 2.0, 0.0], [0.0, 2.0, 0.0]],
        ];
        let bvh = cut_hierarchy(&cut);
        // Through the diagonal at (1, 1, 0); then a polyline whose vertex lies on
        // the cut at (0.5, 1.5, 0).
        let c = Centerline {
            points: vec![
                [1.0, 1.0, -1.0],
                [1.0, 1.0, 1.0],
                [0.5, 1.5, -1.0],
                [0.5, 1.5, 0.0],
                [0.5, 1.5, 1.0],
            ],
            lines: vec![vec![0, 1], vec![2, 3, 4]],
            ..Default::default()
        };
        let v = CenterlineVessel {
            name: "v.vtp",
            centerline: &c,
            surface: None,
        };
        let x = crossings(&cut, &bvh, &v);
        let at: Vec<(usize, usize, P3)> = x.iter().map(|c| (c.line, c.segment, c.point)).collect();
        assert_eq!(
            at,
            [(0, 0, [1.0, 1.0, 0.0]), (1, 0, [0.5, 1.5, 0.0])],
            "{x:?}"
        );
        assert!(x
            .iter()
            .all(|c| c.radius_mm.is_none() && c.radius_from == RadiusFrom::Unknown));
        assert!(x.iter().all(|c| (c.angle_deg - 90.0).abs() < 1e-12));
    }
}
