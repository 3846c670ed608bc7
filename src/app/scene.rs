//! Scene building: the per-region interfaces of a partition (extracted from its
//! candidate list, so the cost follows the interface size), tumour surfaces and
//! extra surfaces, as a [`render::Scene`](crate::render::Scene).

use crate::geom::TriSurface;
use crate::partition::interface::{extract_regions_where, material_surface};
use crate::partition::region::RegionSet;
use crate::partition::tool::Tool;
use crate::partition::Partition;
use crate::render::{Camera, DrawMode, RegionStyle, Scene, SurfaceMesh};
use std::collections::BTreeMap;

/// What to show of the regions.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Regions not drawn.
    pub hidden: RegionSet,
    /// Regions drawn translucent (unless hidden).
    pub ghosted: RegionSet,
    /// Opacity of ghosted regions.
    pub ghost_alpha: f32,
    /// Draw tumour materials (ids ≥ 2) as their own surfaces.
    pub tumours: bool,
    /// Draw a ghosted gizmo ([`GIZMO_COLOR`]) for the tool of every applied operation.
    pub gizmos: bool,
}

impl Default for View {
    fn default() -> Self {
        View {
            hidden: RegionSet::none(),
            ghosted: RegionSet::none(),
            ghost_alpha: 0.3,
            tumours: true,
            gizmos: true,
        }
    }
}

/// Colour of the region with index `i` (a fixed, distinguishable palette).
pub fn region_color(i: usize) -> [f32; 4] {
    const P: [[f32; 3]; 8] = [
        [0.80, 0.36, 0.30],
        [0.33, 0.60, 0.80],
        [0.45, 0.72, 0.38],
        [0.85, 0.70, 0.30],
        [0.60, 0.45, 0.75],
        [0.35, 0.75, 0.70],
        [0.85, 0.50, 0.65],
        [0.60, 0.60, 0.55],
    ];
    let c = P[i % P.len()];
    [c[0], c[1], c[2], 1.0]
}

/// Colour of vessel surfaces.
pub const VESSEL_COLOR: [f32; 4] = [0.35, 0.45, 0.85, 1.0];

/// Colour of tumour surfaces (opaque, inside the organ).
pub const TUMOUR_COLOR: [f32; 4] = [0.95, 0.85, 0.20, 1.0];

/// Colour of tool gizmos: alpha < 1, so they are ghosted (never occlude the organ and
/// never write the id buffer).
pub const GIZMO_COLOR: [f32; 4] = [0.55, 0.85, 1.0, 0.35];

/// The gizmo meshes of the tools of `p`'s applied operations, in operation order: one
/// per operation.
pub fn tool_gizmos(p: &Partition) -> Vec<SurfaceMesh> {
    let bb = p.mesh.bounds();
    p.ops.iter().map(|op| tool_gizmo(&op.tool, &bb)).collect()
}

/// The gizmo of one tool (the match is exhaustive, so a new tool kind needs its
/// gizmo); a plane's quad spans `bounds` (the organ's box).
pub fn tool_gizmo(tool: &Tool, bounds: &crate::geom::Aabb) -> SurfaceMesh {
    use super::gizmo::{cylinder_gizmo, ellipsoid_gizmo, plane_gizmo, sphere_gizmo};
    let bb = bounds;
    let v = |x: crate::geom::P3| glam::Vec3::new(x[0] as f32, x[1] as f32, x[2] as f32);
    match tool {
        Tool::Plane { point, normal } => plane_gizmo(v(*point), v(*normal), v(bb.min), v(bb.max)),
        Tool::Sphere { center, radius } => sphere_gizmo(v(*center), *radius as f32),
        Tool::Ellipsoid {
            center,
            radii,
            rotation,
        } => {
            let [x, y, z, w] = rotation.map(|c| c as f32);
            ellipsoid_gizmo(v(*center), v(*radii), glam::Quat::from_xyzw(x, y, z, w))
        }
        Tool::Cylinder { a, b, radius } => cylinder_gizmo(v(*a), v(*b), *radius as f32),
    }
}

/// The region index of each leaf code present in the partition (ids for the
/// id buffer are these indices). Every region has boundary faces, so the codes
/// present are those of the candidates' tets: the cost follows the interface size.
pub fn region_ids(p: &Partition) -> BTreeMap<u64, u32> {
    let mut codes: Vec<u64> = p
        .candidates
        .iter()
        .map(|&c| p.codes[(c / 4) as usize])
        .collect();
    codes.sort_unstable();
    codes.dedup();
    codes
        .into_iter()
        .enumerate()
        .map(|(i, c)| (c, i as u32))
        .collect()
}

/// What a snapshot shows whatever the visibility: tumour surfaces. Computed once per
/// snapshot (a pass over all tets) and reused by every [`build_scene_with`].
#[derive(Clone, Debug, Default)]
pub struct SnapshotParts {
    /// One surface per tumour material.
    pub tumours: Vec<SurfaceMesh>,
}

/// Computes the [`SnapshotParts`] of a partition.
pub fn snapshot_parts(p: &Partition) -> SnapshotParts {
    let tumours = p
        .mesh
        .material_counts()
        .into_iter()
        .filter(|&(mat, _)| mat >= crate::mesh::phantom::MAT_TUMOUR)
        .map(|(mat, _)| compact(&p.mesh.positions, &material_surface(p, mat), |_| 0))
        .collect();
    SnapshotParts { tumours }
}

/// Compacts triangles over a large vertex array into a small mesh (a dense remap
/// array: one pass, no hashing).
pub(crate) fn compact(
    positions: &[crate::geom::P3],
    tris: &[[u32; 3]],
    region: impl Fn(usize) -> u32,
) -> SurfaceMesh {
    let mut remap = vec![u32::MAX; positions.len()];
    let mut m = SurfaceMesh {
        indices: Vec::with_capacity(tris.len() * 3),
        tri_region: Vec::with_capacity(tris.len()),
        ..SurfaceMesh::default()
    };
    for (k, t) in tris.iter().enumerate() {
        for &v in t {
            let r = &mut remap[v as usize];
            if *r == u32::MAX {
                *r = m.positions.len() as u32;
                let p = positions[v as usize];
                m.positions.push([p[0] as f32, p[1] as f32, p[2] as f32]);
            }
            m.indices.push(*r);
        }
        m.tri_region.push(region(k));
    }
    m
}

/// Builds the scene of a partition. `extras` are drawn with their colours
/// (vessels, tool gizmos); `camera` defaults to one that fits the organ.
pub fn build_scene(
    p: &Partition,
    view: &View,
    extras: &[(TriSurface, [f32; 4])],
    camera: Option<Camera>,
) -> Scene {
    build_scene_with(p, &snapshot_parts(p), view, extras, camera)
}

/// [`build_scene`] reusing the snapshot's [`SnapshotParts`]: what runs when only the
/// visibility changes. Its cost follows the interface size.
pub fn build_scene_with(
    p: &Partition,
    parts: &SnapshotParts,
    view: &View,
    extras: &[(TriSurface, [f32; 4])],
    camera: Option<Camera>,
) -> Scene {
    let ids = region_ids(p);
    let iface = extract_regions_where(p, |c| !view.hidden.contains(c));
    let organ = compact(&p.mesh.positions, &iface.triangles, |k| {
        ids[&iface.region[k]]
    });
    let styles = ids
        .iter()
        .map(|(&code, &id)| RegionStyle {
            id,
            color: region_color(id as usize),
            mode: if view.hidden.contains(code) {
                DrawMode::Hidden
            } else if view.ghosted.contains(code) {
                DrawMode::Ghost {
                    alpha: view.ghost_alpha,
                }
            } else {
                DrawMode::Opaque
            },
        })
        .collect();
    let mut extra = Vec::new();
    if view.tumours {
        for t in &parts.tumours {
            extra.push((t.clone(), TUMOUR_COLOR));
        }
    }
    if view.gizmos {
        extra.extend(tool_gizmos(p).into_iter().map(|m| (m, GIZMO_COLOR)));
    }
    for (s, color) in extras {
        extra.push((compact(&s.positions, &s.triangles, |_| 0), *color));
    }
    let bb = p.mesh.bounds();
    let f = |x: crate::geom::P3| [x[0] as f32, x[1] as f32, x[2] as f32];
    Scene {
        organ,
        styles,
        extra,
        xray: Vec::new(),
        camera: camera.unwrap_or_else(|| Camera::fit(f(bb.min), f(bb.max))),
        panel: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::mesh::grid::box_mesh;

    fn cut_box() -> Partition {
        let mesh = box_mesh([3, 3, 3], [0.0; 3], [1.0; 3]);
        let mut p = Partition::new(mesh, Tolerances::default()).unwrap();
        p.apply(&Tool::Plane {
            point: [0.5, 0.5, 0.4],
            normal: [0.0, 0.0, 1.0],
        })
        .unwrap();
        p
    }

    #[test]
    fn every_applied_plane_gets_a_ghosted_gizmo_in_its_plane() {
        let p = cut_box();
        let gizmos = tool_gizmos(&p);
        assert_eq!(gizmos.len(), 1);
        for q in &gizmos[0].positions[..4] {
            assert!((q[2] - 0.4).abs() < 1e-6, "quad vertex {q:?} off z = 0.4");
        }
        let with = build_scene(&p, &View::default(), &[], None);
        let ghosted: Vec<_> = with
            .extra
            .iter()
            .filter(|(_, c)| *c == GIZMO_COLOR)
            .collect();
        assert_eq!(ghosted.len(), 1);
        const { assert!(GIZMO_COLOR[3] < 1.0, "gizmos are ghosted") };
        let without = build_scene(
            &p,
            &View {
                gizmos: false,
                ..View::default()
            },
            &[],
            None,
        );
        assert_eq!(without.extra.len(), with.extra.len() - 1);
    }

    #[test]
    fn cylinders_and_ellipsoids_get_gizmos_where_the_tool_is() {
        let mut p = cut_box();
        p.apply(&Tool::Cylinder {
            a: [0.2, 0.5, 0.1],
            b: [0.8, 0.5, 0.9],
            radius: 0.15,
        })
        .unwrap();
        p.apply(&Tool::Ellipsoid {
            center: [0.5, 0.5, 0.5],
            radii: [0.3, 0.2, 0.1],
            rotation: [0.0, 0.0, 0.38268343, 0.92387953], // 45° about z
        })
        .unwrap();
        let gizmos = tool_gizmos(&p);
        assert_eq!(gizmos.len(), 3, "one gizmo per operation");
        let (lo, hi) = gizmos[1].bounds().unwrap();
        // The cylinder's axis runs in the y = 0.5 plane; its caps reach y = 0.5 ± r
        // (within the 24-gon's inset, r·(1 − cos 7.5°) < 2e-3).
        assert!((lo[1] - 0.35).abs() < 2e-3 && (hi[1] - 0.65).abs() < 2e-3);
        assert!(lo[0] < 0.2 && hi[0] > 0.8 && lo[2] < 0.1 && hi[2] > 0.9);
        // The ellipsoid's long axis is turned 45° into the xy diagonal.
        let c = glam::Vec3::splat(0.5);
        let far = gizmos[2]
            .positions
            .iter()
            .map(|q| glam::Vec3::from(*q) - c)
            .max_by(|a, b| a.length().total_cmp(&b.length()))
            .unwrap();
        assert!((far.length() - 0.3).abs() < 0.01, "{far}");
        assert!(
            (far.x.abs() - far.y.abs()).abs() < 0.02 && far.z.abs() < 1e-3,
            "{far}"
        );
    }
}
