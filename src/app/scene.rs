//! Scene building: the per-region interfaces of a partition (extracted from its
//! candidate list, so the cost follows the interface size), tumour surfaces and
//! extra surfaces, as a [`view::Scene`](crate::view::Scene).
//!
//! Surfaces inside the organ (tumours, vessels) are [`InnerSurface`]s: each triangle
//! knows the region it lies in and is drawn as that region is (hidden, ghosted or
//! shown), in `resect render` and in the client alike. Tool gizmos are not inside a
//! region and stay whatever is hidden: they show where the cuts are.

use super::cut_colors::{colour_cut, CutColors};
use crate::geom::TriSurface;
use crate::partition::interface::{self, material_surface, MaterialSurface};
use crate::partition::region::{point_codes, RegionSet};
use crate::partition::tool::Tool;
use crate::partition::Partition;
use crate::plan::Visibility;
use crate::view::{Camera, DrawMode, RegionStyle, Scene, SurfaceMesh};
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
    /// Colour the cut surface by its distance to the nearest tumour (`None`: in its
    /// region's colour).
    pub cut_colors: Option<CutColors>,
}

impl Default for View {
    fn default() -> Self {
        View {
            hidden: RegionSet::none(),
            ghosted: RegionSet::none(),
            ghost_alpha: 0.3,
            tumours: true,
            gizmos: true,
            cut_colors: Some(CutColors::default()),
        }
    }
}

impl View {
    /// How the region with leaf code `code` is drawn: hidden wins over ghosted.
    pub fn mode_of(&self, code: u64) -> DrawMode {
        if self.hidden.contains(code) {
            DrawMode::Hidden
        } else if self.ghosted.contains(code) {
            DrawMode::Ghost {
                alpha: self.ghost_alpha,
            }
        } else {
            DrawMode::Opaque
        }
    }
}

/// The draw mode of a plan's visibility (ghosted regions at opacity `ghost_alpha`).
pub fn draw_mode(v: Visibility, ghost_alpha: f32) -> DrawMode {
    match v {
        Visibility::Shown => DrawMode::Opaque,
        Visibility::Ghosted => DrawMode::Ghost { alpha: ghost_alpha },
        Visibility::Hidden => DrawMode::Hidden,
    }
}

pub use crate::plan::colors::region_color;

/// Colour of vessel surfaces.
pub const VESSEL_COLOR: [f32; 4] = [0.35, 0.45, 0.85, 1.0];

/// Colour of tumour surfaces (opaque, inside the organ).
pub const TUMOUR_COLOR: [f32; 4] = [0.95, 0.85, 0.20, 1.0];

pub use crate::plan::colors::GIZMO_COLOR;

/// The gizmo meshes of the tools of `p`'s applied operations, in operation order: one
/// per applied operation (stored ones have no tool). A plane's is clipped to the organ's box (a translucent polygon with
/// an outline, not a sheet as wide as the box diagonal that fills the picture); the
/// plane being placed keeps its sheet ([`tool_gizmo`]), which the pen grabs.
pub fn tool_gizmos(p: &Partition) -> Vec<SurfaceMesh> {
    let bb = p.mesh.bounds();
    let v = |x: crate::geom::P3| glam::Vec3::new(x[0] as f32, x[1] as f32, x[2] as f32);
    let gizmo = |tool: &Tool| match tool {
        Tool::Plane { point, normal } => {
            super::gizmo::clipped_plane_gizmo(v(*point), v(*normal), v(bb.min), v(bb.max))
        }
        Tool::Sphere { .. }
        | Tool::Ellipsoid { .. }
        | Tool::Cylinder { .. }
        | Tool::Surface(_)
        | Tool::Grid(_) => tool_gizmo(tool, &bb),
    };
    // An operation read from a file's codes has no tool, so no gizmo.
    p.ops
        .iter()
        .filter_map(|op| op.tool.as_ref().map(gizmo))
        .collect()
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
        Tool::Surface(st) => surface_tool_gizmo(&st.placed()),
        Tool::Grid(g) => {
            // The smooth sheet and a marker on every control point.
            let mut m = surface_tool_gizmo(&g.surface());
            let cell = (g.width.min(g.height) / (g.n - 1) as f64) as f32;
            for &p in g.points.iter() {
                m.append(&super::gizmo::point_marker(v(p), cell * 0.15));
            }
            m
        }
    }
}

/// A surface or grid tool's triangles, smoothly shaded. From the plain
/// triangles, not the prepared cutting surface: a tool dragged with the pen is a
/// new value every frame, and its hierarchy is built where it cuts (the preview
/// and partition threads), never on the frame thread.
fn surface_tool_gizmo(s: &TriSurface) -> SurfaceMesh {
    let pts: Vec<glam::Vec3> = s
        .positions
        .iter()
        .map(|p| glam::Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32))
        .collect();
    super::gizmo::grid_gizmo(&pts, &s.triangles)
}

/// The region index of each leaf code present in the partition (ids for the
/// id buffer are these indices). Every region has boundary faces, so the codes
/// present are those of the candidates' tets: the cost follows the interface size.
pub fn region_ids(p: &Partition) -> BTreeMap<u64, u32> {
    let mut codes: Vec<u64> = p.candidates.iter().map(|&c| p.codes[c.tet()]).collect();
    codes.sort_unstable();
    codes.dedup();
    codes
        .into_iter()
        .enumerate()
        .map(|(i, c)| (c, i as u32))
        .collect()
}

/// A surface inside the organ (a tumour, a vessel) whose triangles each carry the
/// leaf code of the region they lie in, so that every piece is drawn as its region.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InnerSurface {
    /// The triangles.
    pub mesh: SurfaceMesh,
    /// Leaf code per triangle.
    pub codes: Vec<u64>,
    /// Colour where drawn opaque (ghosted pieces take the ghost opacity).
    pub color: [f32; 4],
}

impl InnerSurface {
    /// A material's surface (tumour): each triangle has the code of its tet.
    pub fn of_material(p: &Partition, s: &MaterialSurface, color: [f32; 4]) -> InnerSurface {
        InnerSurface {
            mesh: compact(&p.mesh.positions, &s.triangles, |_| 0),
            codes: s.tets.iter().map(|&t| p.codes[t as usize]).collect(),
            color,
        }
    }

    /// A surface that is not made of the mesh's faces (vessels): each triangle has
    /// the code of its centre (see [`point_codes`]).
    pub fn placed(p: &Partition, mesh: SurfaceMesh, color: [f32; 4]) -> InnerSurface {
        let centres: Vec<crate::geom::P3> = mesh
            .indices
            .chunks_exact(3)
            .map(|t| {
                let q = |k: usize| glam::Vec3::from(mesh.positions[t[k] as usize]);
                let c = (q(0) + q(1) + q(2)) / 3.0;
                [c.x as f64, c.y as f64, c.z as f64]
            })
            .collect();
        InnerSurface {
            codes: point_codes(p, &centres),
            mesh,
            color,
        }
    }

    /// What to draw: the pieces in shown regions opaque, those in ghosted regions
    /// translucent, none of those in hidden regions (`mode_of` gives a code's mode).
    pub fn styled(&self, mode_of: impl Fn(u64) -> DrawMode) -> Vec<(SurfaceMesh, [f32; 4])> {
        let mut modes: Vec<(u64, DrawMode)> = Vec::new();
        let mut mode = |code: u64| match modes.binary_search_by_key(&code, |e| e.0) {
            Ok(i) => modes[i].1,
            Err(i) => {
                let m = mode_of(code);
                modes.insert(i, (code, m));
                m
            }
        };
        let per_tri: Vec<DrawMode> = self.codes.iter().map(|&c| mode(c)).collect();
        if per_tri.iter().all(|m| *m == DrawMode::Opaque) {
            return vec![(self.mesh.clone(), self.color)];
        }
        let pick = |keep: &dyn Fn(DrawMode) -> bool| {
            let mut m = SurfaceMesh {
                positions: self.mesh.positions.clone(),
                normals: self.mesh.normals.clone(),
                ..SurfaceMesh::default()
            };
            for (k, &mode) in per_tri.iter().enumerate() {
                if keep(mode) {
                    m.indices
                        .extend_from_slice(&self.mesh.indices[3 * k..3 * k + 3]);
                    if let Some(&r) = self.mesh.tri_region.get(k) {
                        m.tri_region.push(r);
                    }
                }
            }
            m
        };
        let mut out = Vec::new();
        let opaque = pick(&|m| m == DrawMode::Opaque);
        if opaque.triangle_count() > 0 {
            out.push((opaque, self.color));
        }
        // One translucent piece per ghost opacity (normally just one).
        let mut alphas: Vec<f32> = per_tri
            .iter()
            .filter_map(|m| match m {
                DrawMode::Ghost { alpha } => Some(*alpha),
                DrawMode::Opaque | DrawMode::Hidden => None,
            })
            .collect();
        alphas.sort_by(f32::total_cmp);
        alphas.dedup();
        for a in alphas {
            let ghost = pick(&|m| m == DrawMode::Ghost { alpha: a });
            let [r, g, b, _] = self.color;
            out.push((ghost, [r, g, b, a]));
        }
        out
    }
}

/// What a snapshot shows whatever the visibility: tumour surfaces. Computed once per
/// snapshot (a pass over all tets) and reused by every [`build_scene_with`].
#[derive(Clone, Debug, Default)]
pub struct SnapshotParts {
    /// One surface per tumour material.
    pub tumours: Vec<InnerSurface>,
}

/// Computes the [`SnapshotParts`] of a partition.
pub fn snapshot_parts(p: &Partition) -> SnapshotParts {
    let tumours = p
        .mesh
        .material_counts()
        .into_iter()
        .filter(|&(mat, _)| mat >= crate::mesh::phantom::MAT_TUMOUR)
        .map(|(mat, _)| InnerSurface::of_material(p, &material_surface(p, mat), TUMOUR_COLOR))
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

/// The organ as a view draws it: the surface of each of the view's regions, one
/// compacted mesh with a region id per triangle, and the regions' styles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrganPart {
    /// The regions' surfaces ([`interface::extract`]), region ids in `tri_region`.
    pub mesh: SurfaceMesh,
    /// One style per region, in the order of the view's regions.
    pub styles: Vec<RegionStyle>,
}

/// Builds the [`OrganPart`] of a view of `p`. `regions` lists the view's regions by
/// key (a leaf code masked by `mask`, the view's active operations; keys distinct)
/// with the way each is drawn. A region's id (in the mesh and the id buffer) is its
/// place in the list, its colour [`region_color`] of that id; a hidden region has no
/// triangles, and a leaf whose key is not listed counts as hidden.
pub fn organ_part(p: &Partition, mask: u64, regions: &[(u64, DrawMode)]) -> OrganPart {
    let mut table: Vec<(u64, Option<u32>)> = regions
        .iter()
        .enumerate()
        .map(|(i, &(key, mode))| (key, (mode != DrawMode::Hidden).then_some(i as u32)))
        .collect();
    table.sort_unstable_by_key(|e| e.0);
    let region_of = |code: u64| {
        let i = table.binary_search_by_key(&(code & mask), |e| e.0).ok()?;
        table[i].1
    };
    let iface = interface::extract(p, region_of);
    let mesh = compact(&p.mesh.positions, &iface.triangles, |k| iface.region[k]);
    let styles = regions
        .iter()
        .enumerate()
        .map(|(i, &(_, mode))| RegionStyle {
            id: i as u32,
            color: region_color(i),
            mode,
            counts_as: None,
        })
        .collect();
    OrganPart { mesh, styles }
}

/// Gives each region's style its colour: `colors[i]` for region id `i` (a plan's
/// region colours, [`crate::plan::ViewRegion::color`]). The cut-surface styles that
/// [`super::cut_colors::colour_cut`] adds keep theirs.
pub fn recolor(styles: &mut [RegionStyle], colors: &[[f32; 4]]) {
    for s in styles.iter_mut().filter(|s| s.counts_as.is_none()) {
        if let Some(&c) = colors.get(s.id as usize) {
            s.color = c;
        }
    }
}

/// The triangles of the tumour surfaces `tumours`, in mesh coordinates.
pub fn tumour_triangles<'a>(
    tumours: impl IntoIterator<Item = &'a SurfaceMesh>,
) -> Vec<[crate::geom::P3; 3]> {
    tumours
        .into_iter()
        .flat_map(|m| {
            m.indices
                .chunks_exact(3)
                .map(|t| std::array::from_fn(|c| m.positions[t[c] as usize].map(f64::from)))
        })
        .collect()
}

/// Builds the scene of a partition. `extras` (vessels) lie inside the organ: each
/// piece is drawn with its colour as the region it lies in ([`InnerSurface::placed`]);
/// `camera` defaults to one that fits the organ.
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
    // Every leaf its own region (all bits active), with the ids of `region_ids`.
    let regions: Vec<(u64, DrawMode)> = region_ids(p)
        .into_keys()
        .map(|code| (code, view.mode_of(code)))
        .collect();
    let mut part = organ_part(p, u64::MAX, &regions);
    if let Some(colors) = &view.cut_colors {
        let tumours = tumour_triangles(parts.tumours.iter().map(|t| &t.mesh));
        colour_cut(p, &mut part, &tumours, colors);
    }
    let OrganPart {
        mesh: organ,
        styles,
    } = part;
    let mut extra = Vec::new();
    if view.tumours {
        for t in &parts.tumours {
            extra.extend(t.styled(|c| view.mode_of(c)));
        }
    }
    if view.gizmos {
        extra.extend(tool_gizmos(p).into_iter().map(|m| (m, GIZMO_COLOR)));
    }
    for (s, color) in extras {
        let mesh = compact(&s.positions, &s.triangles, |_| 0);
        extra.extend(InnerSurface::placed(p, mesh, *color).styled(|c| view.mode_of(c)));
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
        // The box's cross-section at z = 0.4, not a wider sheet.
        for q in &gizmos[0].positions[..4] {
            assert!((q[2] - 0.4).abs() < 1e-6, "corner {q:?} off z = 0.4");
            assert!(
                q[..2]
                    .iter()
                    .all(|c| c.abs() < 1e-6 || (c - 1.0).abs() < 1e-6),
                "corner {q:?}"
            );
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

    /// A 6³ box with a tumour (material 2) in the corner x, y, z < 1/3, cut by the
    /// plane z = 0.5 (inside = below) and by the plane x = 0.5 (inside = left): the
    /// tumour lies in region "11", vessels are placed by the tests.
    fn box_with_tumour() -> Partition {
        let mut mesh = box_mesh([6, 6, 6], [0.0; 3], [1.0; 3]);
        for t in 0..mesh.tets.len() {
            let q = mesh.tets[t].map(|v| mesh.positions[v as usize]);
            if q.iter().all(|x| x.iter().all(|&c| c <= 1.0 / 3.0 + 1e-9)) {
                mesh.materials[t] = crate::mesh::phantom::MAT_TUMOUR;
            }
        }
        let mut p = Partition::new(mesh, Tolerances::default()).unwrap();
        for normal in [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]] {
            p.apply(&Tool::Plane {
                point: [0.5; 3],
                normal,
            })
            .unwrap();
        }
        p
    }

    /// Triangles of region `id` in an organ mesh, as triples of vertex indices.
    fn region_tris(m: &SurfaceMesh, id: u32) -> Vec<[u32; 3]> {
        let tris = m.indices.chunks_exact(3).zip(&m.tri_region);
        tris.filter(|(_, &r)| r == id)
            .map(|(t, _)| [t[0], t[1], t[2]])
            .collect()
    }

    #[test]
    fn the_organ_of_a_grouped_view_has_one_closed_surface_per_shown_region() {
        use crate::partition::interface::is_closed;
        let p = box_with_tumour();
        let ghost = DrawMode::Ghost { alpha: 0.3 };
        // Operation 1 inactive: its two sides share a key, so the x = 0.5 cut is
        // not drawn and each key's region is one closed surface.
        let grouped = organ_part(&p, 0b01, &[(0b00, DrawMode::Opaque), (0b01, ghost)]);
        let leaves = organ_part(
            &p,
            0b11,
            &[
                (0b00, DrawMode::Opaque),
                (0b01, ghost),
                (0b10, DrawMode::Opaque),
                (0b11, ghost),
            ],
        );
        for id in 0..2 {
            assert!(is_closed(&region_tris(&grouped.mesh, id)), "region {id}");
        }
        assert_eq!(grouped.mesh.tri_region.len(), grouped.mesh.triangle_count());
        assert!(grouped.mesh.triangle_count() < leaves.mesh.triangle_count());
        let styles: Vec<(u32, DrawMode, [f32; 4])> = grouped
            .styles
            .iter()
            .map(|s| (s.id, s.mode, s.color))
            .collect();
        assert_eq!(
            styles,
            vec![
                (0, DrawMode::Opaque, region_color(0)),
                (1, ghost, region_color(1))
            ]
        );
        // A hidden region, and a key left out of the list, have no triangles; their
        // neighbours stay closed.
        let hidden = organ_part(
            &p,
            0b11,
            &[
                (0b00, DrawMode::Opaque),
                (0b01, DrawMode::Hidden),
                (0b11, ghost),
            ],
        );
        assert!(region_tris(&hidden.mesh, 1).is_empty());
        for id in [0, 2] {
            let tris = region_tris(&hidden.mesh, id);
            assert!(!tris.is_empty() && is_closed(&tris), "region {id}");
        }
        assert_eq!(
            hidden.mesh.triangle_count(),
            region_tris(&leaves.mesh, 0).len() + region_tris(&leaves.mesh, 3).len()
        );
    }

    /// Triangles of the extras drawn in `color` with opacity `alpha`.
    fn drawn(scene: &Scene, color: [f32; 4], alpha: f32) -> usize {
        scene
            .extra
            .iter()
            .filter(|(_, c)| c[..3] == color[..3] && c[3] == alpha)
            .map(|(m, _)| m.triangle_count())
            .sum()
    }

    #[test]
    fn tumours_and_vessels_follow_the_visibility_of_their_region() {
        let p = box_with_tumour();
        let tumour_tris = snapshot_parts(&p).tumours[0].mesh.triangle_count();
        assert!(tumour_tris > 0);
        // A "vessel": one triangle in region 11 (the tumour's), one in region 00.
        let vessel = TriSurface {
            positions: vec![
                [0.1, 0.1, 0.1],
                [0.2, 0.1, 0.1],
                [0.1, 0.2, 0.1],
                [0.8, 0.8, 0.8],
                [0.9, 0.8, 0.8],
                [0.8, 0.9, 0.8],
            ],
            triangles: vec![[0, 1, 2], [3, 4, 5]],
        };
        let extras = [(vessel, VESSEL_COLOR)];
        let scene = |view: View| build_scene(&p, &view, &extras, None);
        let shown = scene(View::default());
        assert_eq!(drawn(&shown, TUMOUR_COLOR, 1.0), tumour_tris);
        assert_eq!(drawn(&shown, VESSEL_COLOR, 1.0), 2);
        // Hiding the tumour's region hides the tumour and that piece of the vessel.
        let hidden = scene(View {
            hidden: RegionSet::parse("11").unwrap(),
            ..View::default()
        });
        assert_eq!(drawn(&hidden, TUMOUR_COLOR, 1.0), 0);
        assert_eq!(drawn(&hidden, TUMOUR_COLOR, 0.3), 0);
        assert_eq!(drawn(&hidden, VESSEL_COLOR, 1.0), 1);
        // Hiding another region leaves it alone.
        let other = scene(View {
            hidden: RegionSet::parse("0x").unwrap(),
            ..View::default()
        });
        assert_eq!(drawn(&other, TUMOUR_COLOR, 1.0), tumour_tris);
        assert_eq!(drawn(&other, VESSEL_COLOR, 1.0), 1);
        // Ghosting it ghosts them, at the view's ghost opacity.
        let ghosted = scene(View {
            ghosted: RegionSet::parse("1x").unwrap(),
            ..View::default()
        });
        assert_eq!(drawn(&ghosted, TUMOUR_COLOR, 1.0), 0);
        assert_eq!(drawn(&ghosted, TUMOUR_COLOR, 0.3), tumour_tris);
        assert_eq!(drawn(&ghosted, VESSEL_COLOR, 0.3), 1);
        assert_eq!(drawn(&ghosted, VESSEL_COLOR, 1.0), 1);
        // Hidden wins over ghosted; the gizmos stay (they are the tools, not regions).
        let all_hidden = scene(View {
            hidden: RegionSet::all(),
            ghosted: RegionSet::all(),
            ..View::default()
        });
        let all: usize = all_hidden
            .extra
            .iter()
            .filter(|(_, c)| *c != GIZMO_COLOR)
            .map(|(m, _)| m.triangle_count())
            .sum();
        assert_eq!(all, 0);
        let gizmo_tris: usize = tool_gizmos(&p).iter().map(|m| m.triangle_count()).sum();
        assert!(gizmo_tris > 0);
        assert_eq!(drawn(&all_hidden, GIZMO_COLOR, GIZMO_COLOR[3]), gizmo_tris);
    }

    #[test]
    fn a_tumour_cut_by_a_plane_is_split_with_its_regions() {
        let mut p = box_with_tumour();
        // A third plane through the tumour (x = 1/6): part of it on each side.
        p.apply(&Tool::Plane {
            point: [1.0 / 6.0, 0.5, 0.5],
            normal: [1.0, 0.0, 0.0],
        })
        .unwrap();
        let t = &snapshot_parts(&p).tumours[0];
        let left = t.codes.iter().filter(|&&c| c == 0b111).count();
        let right = t.codes.iter().filter(|&&c| c == 0b011).count();
        assert!(left > 0 && right > 0 && left + right == t.codes.len());
        let view = View {
            hidden: RegionSet::parse("111").unwrap(),
            ..View::default()
        };
        let s = build_scene(&p, &view, &[], None);
        assert_eq!(drawn(&s, TUMOUR_COLOR, 1.0), right);
    }
}
