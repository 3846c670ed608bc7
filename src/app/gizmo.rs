//! Models of what the user handles: tool gizmos (plane, sphere, ellipsoid, capped
//! cylinder, deformable grid), the pen and the panel, as plain [`SurfaceMesh`]es for
//! [`Scene::extra`](crate::view::Scene::extra).
//!
//! Invariant: every solid here is closed and consistently oriented (each edge used
//! twice, in opposite directions; triangles counter-clockwise seen from outside). The
//! plane's quad is a two-sided sheet (front and back triangles), which keeps the same
//! edge rule. Solids are flat shaded (no normals) and carry no region ids. The grid
//! gizmo ([`grid_gizmo`]) is the exception: a triangulated tool surface that the user
//! deforms, open or closed as given, with smooth vertex normals.
//!
//! Units: gizmos take scene (mesh) units; the pen and panel have physical sizes in
//! metres and a `units_per_metre` factor that converts them to mesh units.

use crate::view::SurfaceMesh;
use glam::{Mat4, Vec3};

/// Segments around the axis of revolved shapes.
const SEGMENTS: u32 = 24;

/// Pen length (tip to end cap) in metres.
pub const PEN_LENGTH_M: f32 = 0.14;
/// Pen body radius in metres.
pub const PEN_RADIUS_M: f32 = 0.005;
/// Length of the pen's conical tip in metres.
pub const PEN_TIP_M: f32 = 0.02;
/// Panel size (width, height, thickness) in metres.
pub const PANEL_SIZE_M: [f32; 3] = [0.25, 0.18, 0.01];

/// Revolves a profile of `(radius, z)` points around +Z. The first and last points
/// must have radius 0 (the poles, one vertex each); the profile runs from the bottom
/// pole to the top pole with the solid's inside on its left (for a convex solid: up
/// the outside), which orients the triangles outward.
fn lathe(profile: &[(f32, f32)], segments: u32) -> SurfaceMesh {
    assert!(
        profile.len() >= 3 && profile[0].0 == 0.0 && profile[profile.len() - 1].0 == 0.0,
        "lathe profile starts and ends on the axis"
    );
    let mut m = SurfaceMesh::default();
    let bottom = 0u32;
    m.positions.push([0.0, 0.0, profile[0].1]);
    let rings = &profile[1..profile.len() - 1];
    for &(r, z) in rings {
        for j in 0..segments {
            let phi = std::f32::consts::TAU * j as f32 / segments as f32;
            m.positions.push([r * phi.cos(), r * phi.sin(), z]);
        }
    }
    let top = m.positions.len() as u32;
    m.positions.push([0.0, 0.0, profile[profile.len() - 1].1]);
    let ring = |i: usize, j: u32| 1 + i as u32 * segments + j % segments;
    for j in 0..segments {
        m.indices
            .extend_from_slice(&[bottom, ring(0, j + 1), ring(0, j)]);
    }
    for i in 0..rings.len() - 1 {
        for j in 0..segments {
            let (a0, a1) = (ring(i, j), ring(i, j + 1));
            let (b0, b1) = (ring(i + 1, j), ring(i + 1, j + 1));
            m.indices.extend_from_slice(&[a0, a1, b1, a0, b1, b0]);
        }
    }
    let last = rings.len() - 1;
    for j in 0..segments {
        m.indices
            .extend_from_slice(&[ring(last, j), ring(last, j + 1), top]);
    }
    m
}

/// Applies `world_from_local` to every position.
fn transformed(mut m: SurfaceMesh, world_from_local: Mat4) -> SurfaceMesh {
    for p in &mut m.positions {
        *p = world_from_local.transform_point3(Vec3::from(*p)).into();
    }
    m
}

/// A rigid frame whose +Z is `axis` and whose origin is `origin`.
fn frame_along(origin: Vec3, axis: Vec3) -> Mat4 {
    let z = axis.try_normalize().unwrap_or(Vec3::Z);
    let x = z.any_orthonormal_vector();
    let y = z.cross(x);
    Mat4::from_cols(
        x.extend(0.0),
        y.extend(0.0),
        z.extend(0.0),
        origin.extend(1.0),
    )
}

/// An arrow from `origin` along `direction` of total `length`: a shaft of radius
/// `length / 40` and a cone head of a quarter of the length.
pub fn arrow(origin: Vec3, direction: Vec3, length: f32) -> SurfaceMesh {
    let (r, head_r, shaft) = (length / 40.0, length / 12.0, length * 0.75);
    let profile = [
        (0.0, 0.0),
        (r, 0.0),
        (r, shaft),
        (head_r, shaft),
        (0.0, length),
    ];
    transformed(lathe(&profile, SEGMENTS), frame_along(origin, direction))
}

/// The gizmo of a cutting plane through `point` with normal `normal`: a square sheet
/// in the plane, centred on the projection of the box centre onto the plane and as wide
/// as the box diagonal (so it covers the organ's cross-section wherever `point` is), plus
/// an arrow along the normal from that centre, a fifth of the diagonal long.
pub fn plane_gizmo(point: Vec3, normal: Vec3, bounds_min: Vec3, bounds_max: Vec3) -> SurfaceMesh {
    let n = normal.try_normalize().unwrap_or(Vec3::Z);
    let diagonal = (bounds_max - bounds_min).length().max(1e-6);
    let box_centre = (bounds_min + bounds_max) * 0.5;
    let centre = box_centre - n * n.dot(box_centre - point);
    let u = n.any_orthonormal_vector() * (diagonal * 0.5);
    let v = n.cross(u);
    let mut m = SurfaceMesh {
        positions: [-u - v, u - v, u + v, -u + v]
            .iter()
            .map(|&d| (centre + d).into())
            .collect(),
        normals: vec![],
        // Front (counter-clockwise around n) and back; the back splits along the other
        // diagonal so that every directed edge occurs once.
        indices: vec![0, 1, 2, 0, 2, 3, 1, 0, 3, 1, 3, 2],
        tri_region: vec![],
    };
    m.append(&arrow(centre, n, diagonal * 0.2));
    m
}

/// A convex polygon (corners counter-clockwise around its normal) as a two-sided
/// sheet: the front fans out from corner 0, the back from corner 1, so that no
/// diagonal is shared and every directed edge occurs once.
fn two_sided_polygon(corners: &[Vec3]) -> SurfaceMesh {
    let k = corners.len() as u32;
    let front = (1..k - 1).flat_map(|i| [0, i, i + 1]);
    let back = (2..k).flat_map(|j| [1, (j + 1) % k, j]);
    SurfaceMesh {
        positions: corners.iter().map(|&p| p.into()).collect(),
        normals: vec![],
        indices: front.chain(back).collect(),
        tri_region: vec![],
    }
}

/// Where the plane through `point` with unit normal `n` cuts the box's twelve edges:
/// the corners of the cross-section, counter-clockwise around `n`, without repeats
/// (a plane through a box corner meets several edges there). Fewer than three when
/// the plane misses the box or only touches it.
fn box_cross_section(point: Vec3, n: Vec3, bounds_min: Vec3, bounds_max: Vec3) -> Vec<Vec3> {
    let corner = |i: usize| {
        Vec3::select(
            glam::BVec3::new(i & 1 != 0, i & 2 != 0, i & 4 != 0),
            bounds_max,
            bounds_min,
        )
    };
    let same = 1e-6 * (bounds_max - bounds_min).length().max(1e-6);
    let mut hits: Vec<Vec3> = Vec::new();
    // The twelve edges join corners that differ in one bit.
    for i in 0..8 {
        for bit in [1, 2, 4] {
            let j = i | bit;
            if j == i {
                continue;
            }
            let (a, b) = (corner(i), corner(j));
            let (da, db) = (n.dot(a - point), n.dot(b - point));
            if (da <= 0.0) != (db <= 0.0) {
                let hit = a + (b - a) * (da / (da - db));
                if hits.iter().all(|h| h.distance(hit) > same) {
                    hits.push(hit);
                }
            }
        }
    }
    if hits.len() >= 3 {
        let centre = hits.iter().copied().sum::<Vec3>() / hits.len() as f32;
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let angle = |w: &Vec3| (*w - centre).dot(v).atan2((*w - centre).dot(u));
        hits.sort_by(|p, q| angle(p).total_cmp(&angle(q)));
    }
    hits
}

/// Width of the outline band of [`clipped_plane_gizmo`], as a share of the box diagonal.
const OUTLINE_WIDTH: f32 = 0.012;

/// A plane's gizmo clipped to the box `bounds_min`..`bounds_max` (the organ's): the
/// translucent polygon where the plane cuts the box (3 to 6 corners, two-sided), an
/// outline band along its edges inside it (drawn over the polygon, so the translucent
/// layers make the rim stand out), and the normal's arrow from its centre, a fifth of
/// the box diagonal long. A plane that misses the box gets only the arrow, at the box
/// centre's projection onto the plane.
pub fn clipped_plane_gizmo(
    point: Vec3,
    normal: Vec3,
    bounds_min: Vec3,
    bounds_max: Vec3,
) -> SurfaceMesh {
    let n = normal.try_normalize().unwrap_or(Vec3::Z);
    let diagonal = (bounds_max - bounds_min).length().max(1e-6);
    let corners = box_cross_section(point, n, bounds_min, bounds_max);
    let mut m = SurfaceMesh::default();
    let centre = if corners.len() >= 3 {
        m.append(&two_sided_polygon(&corners));
        let width = OUTLINE_WIDTH * diagonal;
        for (k, &a) in corners.iter().enumerate() {
            let b = corners[(k + 1) % corners.len()];
            // Counter-clockwise around n, the inside is on the edge's left.
            let inward = n.cross(b - a).normalize_or_zero() * width;
            m.append(&two_sided_polygon(&[a, b, b + inward, a + inward]));
        }
        corners.iter().copied().sum::<Vec3>() / corners.len() as f32
    } else {
        let box_centre = (bounds_min + bounds_max) * 0.5;
        box_centre - n * n.dot(box_centre - point)
    };
    m.append(&arrow(centre, n, diagonal * 0.2));
    m
}

/// A sphere gizmo (UV sphere, 12 rings × 24 segments) of `radius` around `centre`.
pub fn sphere_gizmo(centre: Vec3, radius: f32) -> SurfaceMesh {
    let rings = 12;
    // From the south pole up: radius sin θ at height −cos θ.
    let profile: Vec<(f32, f32)> = (0..=rings)
        .map(|i| {
            let theta = std::f32::consts::PI * i as f32 / rings as f32;
            let r = if i == 0 || i == rings {
                0.0
            } else {
                radius * theta.sin()
            };
            (r, -radius * theta.cos())
        })
        .collect();
    transformed(lathe(&profile, SEGMENTS), Mat4::from_translation(centre))
}

/// An ellipsoid gizmo: the sphere gizmo of radius 1 scaled by `radii` along its local
/// axes, rotated by `rotation` and moved to `centre`
/// (`world_from_unit = T(centre) · R · S(radii)`).
pub fn ellipsoid_gizmo(centre: Vec3, radii: Vec3, rotation: glam::Quat) -> SurfaceMesh {
    let world_from_unit =
        Mat4::from_scale_rotation_translation(radii, rotation.normalize(), centre);
    transformed(sphere_gizmo(Vec3::ZERO, 1.0), world_from_unit)
}

/// A capped cylinder gizmo of `radius` around the axis segment `a → b` (flat caps at
/// `a` and `b`, 24 segments around).
pub fn cylinder_gizmo(a: Vec3, b: Vec3, radius: f32) -> SurfaceMesh {
    let length = (b - a).length();
    let profile = [(0.0, 0.0), (radius, 0.0), (radius, length), (0.0, length)];
    transformed(lathe(&profile, SEGMENTS), frame_along(a, b - a))
}

/// The gizmo of a triangulated (deformable) tool surface given as `positions` and
/// `triangles`: the same vertices and triangles, with angle-weighted vertex normals
/// (each triangle's unit normal weighted by its corner angle, Thürmer & Wüthrich
/// 1998, which does not depend on how the surface is triangulated) so a bent grid
/// shades smoothly. Vertices no triangle uses get a zero normal; the mesh may be open.
pub fn grid_gizmo(positions: &[Vec3], triangles: &[[u32; 3]]) -> SurfaceMesh {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let p = t.map(|i| positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        if n == Vec3::ZERO {
            continue; // degenerate: no direction, and its angles are undefined
        }
        for k in 0..3 {
            let (a, b) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
            normals[t[k] as usize] += n * a.angle_between(b);
        }
    }
    SurfaceMesh {
        positions: positions.iter().map(|&p| p.into()).collect(),
        normals: normals
            .into_iter()
            .map(|n| n.normalize_or_zero().into())
            .collect(),
        indices: triangles.iter().flatten().copied().collect(),
        tri_region: vec![],
    }
}

/// A control-point marker: a closed octahedron of half-diagonal `r` around `c`.
pub fn point_marker(c: Vec3, r: f32) -> SurfaceMesh {
    let d = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    // Faces (+x|-x, +y|-y, +z|-z), counter-clockwise seen from outside.
    let mut indices = Vec::with_capacity(24);
    for (x, y, z) in [
        (0u32, 2u32, 4u32),
        (2, 1, 4),
        (1, 3, 4),
        (3, 0, 4),
        (2, 0, 5),
        (1, 2, 5),
        (3, 1, 5),
        (0, 3, 5),
    ] {
        indices.extend([x, y, z]);
    }
    SurfaceMesh {
        positions: d.iter().map(|&v| (c + v * r).into()).collect(),
        normals: vec![],
        indices,
        tri_region: vec![],
    }
}

/// A regular `nx` × `ny` grid of quads (two triangles each) spanning `origin` to
/// `origin + u + v`, counter-clockwise seen from the side `u × v` points to: the
/// starting shape of a deformable grid tool, for [`grid_gizmo`].
pub fn grid_surface(
    origin: Vec3,
    u: Vec3,
    v: Vec3,
    nx: u32,
    ny: u32,
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (nx, ny) = (nx.max(1), ny.max(1));
    let mut positions = Vec::with_capacity(((nx + 1) * (ny + 1)) as usize);
    for j in 0..=ny {
        for i in 0..=nx {
            positions.push(origin + u * (i as f32 / nx as f32) + v * (j as f32 / ny as f32));
        }
    }
    let at = |i: u32, j: u32| j * (nx + 1) + i;
    let mut triangles = Vec::with_capacity((2 * nx * ny) as usize);
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    (positions, triangles)
}

/// The pen: a thin cylinder with a cone tip. In pen space the tip is at the origin and
/// the pen points along −Z (its body extends along +Z); sizes are
/// [`PEN_LENGTH_M`], [`PEN_RADIUS_M`] and [`PEN_TIP_M`] times `units_per_metre`.
pub fn pen(world_from_pen: Mat4, units_per_metre: f32) -> SurfaceMesh {
    let s = units_per_metre;
    let (r, tip, len) = (PEN_RADIUS_M * s, PEN_TIP_M * s, PEN_LENGTH_M * s);
    let profile = [(0.0, 0.0), (r, tip), (r, len), (0.0, len)];
    transformed(lathe(&profile, SEGMENTS), world_from_pen)
}

/// An axis-aligned box from `lo` to `hi` as 12 outward triangles (flat shaded, no
/// region ids).
pub fn cuboid(lo: Vec3, hi: Vec3) -> SurfaceMesh {
    let corner = |i: usize| {
        Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut m = SurfaceMesh {
        positions: (0..8).map(|i| corner(i).into()).collect(),
        ..Default::default()
    };
    for q in quads {
        m.indices
            .extend_from_slice(&[q[0], q[1], q[2], q[0], q[2], q[3]]);
    }
    m
}

/// The panel: a flat box of [`PANEL_SIZE_M`] (times `units_per_metre`), centred on the
/// origin of panel space, its face in the XY plane and its front facing +Z.
pub fn panel(world_from_panel: Mat4, units_per_metre: f32) -> SurfaceMesh {
    let h = Vec3::from(PANEL_SIZE_M) * (units_per_metre * 0.5);
    transformed(cuboid(-h, h), world_from_panel)
}

/// World positions of the panel's front face (bottom-left, bottom-right, top-right,
/// top-left seen from the front), a hair in front of the box so a texture drawn there
/// is not z-fighting with it.
pub fn panel_face(world_from_panel: Mat4, units_per_metre: f32) -> [[f32; 3]; 4] {
    let h = Vec3::from(PANEL_SIZE_M) * (units_per_metre * 0.5);
    let z = h.z * 1.5;
    [
        Vec3::new(-h.x, -h.y, z),
        Vec3::new(h.x, -h.y, z),
        Vec3::new(h.x, h.y, z),
        Vec3::new(-h.x, h.y, z),
    ]
    .map(|p| world_from_panel.transform_point3(p).into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Every directed edge appears once and its reverse once; no degenerate triangles.
    fn assert_closed(m: &SurfaceMesh) {
        assert_eq!(m.indices.len() % 3, 0);
        let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
        for t in m.indices.chunks_exact(3) {
            assert!(
                t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
                "degenerate {t:?}"
            );
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}->{b} used {n} times in one direction");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}->{b} has no twin");
        }
    }

    /// Signed volume (positive for outward-oriented closed meshes).
    fn volume(m: &SurfaceMesh) -> f32 {
        m.indices
            .chunks_exact(3)
            .map(|t| {
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| Vec3::from(m.positions[i as usize]));
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    fn bent() -> Mat4 {
        Mat4::from_translation(Vec3::new(1.0, -2.0, 3.0))
            * Mat4::from_quat(glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 0.7))
    }

    #[test]
    fn sphere_is_closed_outward_and_at_the_radius() {
        let c = Vec3::new(1.0, 2.0, -3.0);
        let m = sphere_gizmo(c, 2.5);
        assert_closed(&m);
        for p in &m.positions {
            let d = (Vec3::from(*p) - c).length();
            assert!((d - 2.5).abs() < 1e-5, "vertex at distance {d}");
        }
        let v = volume(&m);
        let exact = 4.0 / 3.0 * std::f32::consts::PI * 2.5f32.powi(3);
        assert!(v > 0.9 * exact && v < exact, "volume {v} vs {exact}");
    }

    #[test]
    fn plane_quad_lies_in_the_plane_and_the_gizmo_is_closed() {
        let (point, normal) = (Vec3::new(0.2, 0.1, -0.3), Vec3::new(1.0, 2.0, 0.5));
        let (lo, hi) = (Vec3::new(-1.0, -2.0, -1.0), Vec3::new(2.0, 1.0, 1.0));
        let m = plane_gizmo(point, normal, lo, hi);
        assert_closed(&m);
        let n = normal.normalize();
        let quad = &m.positions[..4];
        for p in quad {
            let d = n.dot(Vec3::from(*p) - point);
            assert!(d.abs() < 1e-5, "quad vertex off the plane by {d}");
        }
        // Sized to the box: the sheet is as wide as the box diagonal.
        let side = (Vec3::from(quad[1]) - Vec3::from(quad[0])).length();
        assert!((side - (hi - lo).length()).abs() < 1e-4, "side {side}");
        // The front triangle faces along the normal.
        let [a, b, c] = [0, 1, 2].map(|i| Vec3::from(quad[i]));
        assert!((b - a).cross(c - a).dot(n) > 0.0);
        // The arrow leaves the plane on the normal's side.
        let far = m.positions[4..]
            .iter()
            .map(|p| n.dot(Vec3::from(*p) - point))
            .fold(f32::MIN, f32::max);
        assert!(far > 0.1 * (hi - lo).length(), "arrow reaches {far}");
    }

    /// Front-facing area along `n` of the triangles `tris` of `m` (negative: back).
    fn area_along(m: &SurfaceMesh, tris: &[u32], n: Vec3) -> f32 {
        tris.chunks(3)
            .map(|t| {
                let [a, b, c] = [0, 1, 2].map(|i| Vec3::from(m.positions[t[i] as usize]));
                (b - a).cross(c - a).dot(n) * 0.5
            })
            .sum()
    }

    #[test]
    fn a_clipped_plane_is_the_polygon_where_it_cuts_the_box() {
        let (lo, hi) = (Vec3::new(-1.0, -2.0, -1.0), Vec3::new(2.0, 1.0, 1.0));
        let inside = |p: Vec3| p.cmpge(lo - 1e-5).all() && p.cmple(hi + 1e-5).all();
        // An axis plane: the box's 3 × 2 cross-section, four corners.
        let point = Vec3::new(0.0, 0.5, 0.0);
        let m = clipped_plane_gizmo(point, Vec3::Y, lo, hi);
        assert_closed(&m);
        for p in &m.positions[..4] {
            assert!((p[1] - 0.5).abs() < 1e-6 && inside(Vec3::from(*p)), "{p:?}");
        }
        // The two front triangles face along the normal and cover 3 × 2; the back
        // two face away.
        let front = area_along(&m, &m.indices[..6], Vec3::Y);
        assert!((front - 6.0).abs() < 1e-4, "{front}");
        assert!((area_along(&m, &m.indices[6..12], Vec3::Y) + 6.0).abs() < 1e-4);
        // Everything in the plane (polygon and outline) stays in the box; the
        // outline is a band of OUTLINE_WIDTH × diagonal along the rim; the arrow
        // leaves the plane.
        let diagonal = (hi - lo).length();
        // (The polygon's 4 corners, then 4 per band; the arrow's base follows.)
        let sheet: Vec<Vec3> = m.positions[..4 + 4 * 4]
            .iter()
            .map(|&p| Vec3::from(p))
            .collect();
        for p in &sheet {
            assert!(
                (p.y - 0.5).abs() < 1e-5 && inside(*p),
                "{p} off the cross-section"
            );
            let to_rim = (p.x - lo.x).min(hi.x - p.x).min(p.z - lo.z).min(hi.z - p.z);
            assert!(
                to_rim < OUTLINE_WIDTH * diagonal + 1e-5,
                "{p} is not on the rim"
            );
        }
        // Each band: two front triangles facing along the normal, then two back ones.
        let outline: f32 = (0..4)
            .map(|b| area_along(&m, &m.indices[12 + 12 * b..18 + 12 * b], Vec3::Y))
            .sum();
        let rim = 2.0 * (3.0 + 2.0) * OUTLINE_WIDTH * diagonal;
        assert!(
            (outline - rim).abs() < 0.05 * rim,
            "outline {outline} vs {rim}"
        );
        let far = m
            .positions
            .iter()
            .map(|p| p[1] - 0.5)
            .fold(f32::MIN, f32::max);
        assert!(far > 0.15 * diagonal, "arrow reaches {far}");
        // A slanted plane near a corner: a triangle (three corners, then the band).
        let corner = clipped_plane_gizmo(Vec3::new(1.8, 0.8, 0.8), Vec3::ONE, lo, hi);
        assert_closed(&corner);
        // The vertices before the arrow's: the polygon's and its bands', all in the
        // plane.
        let arrow_only = arrow(Vec3::ZERO, Vec3::X, 1.0).positions.len();
        let on = |m: &SurfaceMesh, point: Vec3, n: Vec3| {
            let sheet = &m.positions[..m.positions.len() - arrow_only];
            for p in sheet {
                assert!(
                    n.normalize().dot(Vec3::from(*p) - point).abs() < 1e-5,
                    "{p:?}"
                );
            }
            sheet.len()
        };
        assert_eq!(on(&corner, Vec3::new(1.8, 0.8, 0.8), Vec3::ONE), 3 + 3 * 4);
        // Through the corner `lo`, where two of the box edges it cuts meet: that
        // corner is counted once, so no triangle is degenerate.
        let n = Vec3::new(1.0, 1.0, -1.0);
        let through_corner = clipped_plane_gizmo(lo, n, lo, hi);
        assert_closed(&through_corner);
        assert_eq!(on(&through_corner, lo, n), 3 + 3 * 4);
        // Touching one corner or one edge, or missing the box: only the arrow.
        let touching = [
            (lo, Vec3::ONE),
            (lo, Vec3::new(1.0, 1.0, 0.0)),
            (Vec3::new(9.0, 0.0, 0.0), Vec3::X),
        ];
        for (p, n) in touching {
            let g = clipped_plane_gizmo(p, n, lo, hi);
            assert_closed(&g);
            assert_eq!(g.positions.len(), arrow_only, "{p} {n}");
        }
    }

    #[test]
    fn pen_is_closed_with_its_tip_at_the_origin_pointing_down_z() {
        let local = pen(Mat4::IDENTITY, 1.0);
        assert_closed(&local);
        assert!(volume(&local) > 0.0, "outward");
        assert_eq!(local.positions[0], [0.0, 0.0, 0.0], "tip at the origin");
        let zmax = local
            .positions
            .iter()
            .map(|p| p[2])
            .fold(f32::MIN, f32::max);
        let zmin = local
            .positions
            .iter()
            .map(|p| p[2])
            .fold(f32::MAX, f32::min);
        assert_eq!(zmin, 0.0, "nothing beyond the tip along −Z");
        assert!((zmax - PEN_LENGTH_M).abs() < 1e-6);
        let world_from_pen = bent();
        let world = pen(world_from_pen, 1.0);
        assert_closed(&world);
        let tip = Vec3::from(world.positions[0]);
        assert!(tip.distance(world_from_pen.transform_point3(Vec3::ZERO)) < 1e-5);
    }

    #[test]
    fn panel_is_a_closed_box_of_the_physical_size_scaled_to_units() {
        let m = panel(Mat4::IDENTITY, 1000.0);
        assert_closed(&m);
        assert!(volume(&m) > 0.0, "outward");
        let (lo, hi) = m.bounds().unwrap();
        let size = Vec3::from(hi) - Vec3::from(lo);
        assert!((size - Vec3::new(250.0, 180.0, 10.0)).abs().max_element() < 1e-3);
        let world_from_panel = bent();
        let moved = panel(world_from_panel, 1000.0);
        assert_closed(&moved);
        let face = panel_face(world_from_panel, 1000.0);
        let [a, b, c] = [0, 1, 2].map(|i| Vec3::from(face[i]));
        let front = world_from_panel.transform_vector3(Vec3::Z);
        assert!((b - a).cross(c - a).dot(front) > 0.0, "face looks along +Z");
        assert!((a.distance(b) - 250.0).abs() < 1e-2);
    }

    #[test]
    fn cylinder_is_closed_outward_and_spans_its_axis_at_the_radius() {
        let (a, b, r) = (Vec3::new(1.0, -2.0, 0.5), Vec3::new(-0.5, 1.0, 3.0), 0.7);
        let m = cylinder_gizmo(a, b, r);
        assert_closed(&m);
        let axis = (b - a).normalize();
        let length = (b - a).length();
        for p in &m.positions {
            let d = Vec3::from(*p) - a;
            let along = d.dot(axis);
            let off = (d - axis * along).length();
            assert!(
                along.abs() < 1e-5 || (along - length).abs() < 1e-5,
                "vertex off the caps at {along}"
            );
            assert!(
                off < 1e-5 || (off - r).abs() < 1e-5,
                "vertex at radius {off}"
            );
        }
        // Both caps are there: a vertex at each axis end.
        assert!(m
            .positions
            .iter()
            .any(|p| Vec3::from(*p).distance(a) < 1e-5));
        assert!(m
            .positions
            .iter()
            .any(|p| Vec3::from(*p).distance(b) < 1e-5));
        // A 24-gon prism: volume ½·24·r²·sin(2π/24)·length, slightly below πr²·length.
        let prism = 12.0 * r * r * (std::f32::consts::TAU / 24.0).sin() * length;
        let v = volume(&m);
        assert!((v - prism).abs() < 1e-3 * prism, "volume {v} vs {prism}");
    }

    #[test]
    fn ellipsoid_vertices_lie_on_the_rotated_ellipsoid() {
        let (c, radii) = (Vec3::new(0.5, -1.0, 2.0), Vec3::new(3.0, 1.0, 0.5));
        let q = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.4, 1.2, -0.3);
        let m = ellipsoid_gizmo(c, radii, q);
        assert_closed(&m);
        assert!(volume(&m) > 0.0, "outward after a non-uniform scale");
        for p in &m.positions {
            // Back to the unit sphere: S⁻¹ · R⁻¹ · (p − c).
            let local = q.inverse() * (Vec3::from(*p) - c) / radii;
            assert!((local.length() - 1.0).abs() < 1e-5, "{local}");
        }
        // The longest semi-axis is the rotated local X.
        let far = m
            .positions
            .iter()
            .map(|p| (Vec3::from(*p) - c).length())
            .fold(0.0, f32::max);
        assert!((far - 3.0).abs() < 0.05, "reach {far}");
    }

    #[test]
    fn grid_gizmo_keeps_the_triangles_and_smooths_normals() {
        let (positions, triangles) = grid_surface(
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            4,
            2,
        );
        assert_eq!(positions.len(), 15);
        assert_eq!(triangles.len(), 16);
        let flat = grid_gizmo(&positions, &triangles);
        assert_eq!(flat.triangle_count(), 16);
        assert_eq!(flat.normals.len(), flat.positions.len());
        for n in &flat.normals {
            assert!(
                Vec3::from(*n).distance(Vec3::Z) < 1e-6,
                "flat grid normal {n:?}"
            );
        }
        // Every triangle faces +Z (counter-clockwise seen from u × v).
        for t in flat.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| Vec3::from(flat.positions[i as usize]));
            assert!((b - a).cross(c - a).z > 0.0);
        }
        // Bend it into a roof along x = 1: the ridge's normal is the average, +Z.
        let bent: Vec<Vec3> = positions
            .iter()
            .map(|p| Vec3::new(p.x, p.y, 1.0 - (p.x - 1.0).abs()))
            .collect();
        let roof = grid_gizmo(&bent, &triangles);
        for (p, n) in bent.iter().zip(&roof.normals) {
            let n = Vec3::from(*n);
            assert!((n.length() - 1.0).abs() < 1e-5);
            if (p.x - 1.0).abs() < 1e-6 {
                assert!(n.distance(Vec3::Z) < 1e-5, "ridge normal {n}");
            } else {
                let slope = Vec3::new((p.x - 1.0).signum(), 0.0, 1.0).normalize();
                assert!(n.distance(slope) < 1e-5, "slope normal {n} at {p}");
            }
        }
        // An unused vertex gets a zero normal, not NaN.
        let mut extra = positions.clone();
        extra.push(Vec3::splat(9.0));
        let lone = grid_gizmo(&extra, &triangles);
        assert_eq!(*lone.normals.last().unwrap(), [0.0; 3]);
    }

    #[test]
    fn arrow_is_closed_and_outward() {
        let m = arrow(Vec3::ONE, Vec3::new(0.0, -1.0, 1.0), 2.0);
        assert_closed(&m);
        assert!(volume(&m) > 0.0);
    }
}
