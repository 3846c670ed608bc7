//! Exports of a plan for other tools (`resect export`): per view (the trunk and each
//! strategy) its regions as closed surfaces with their codes, volumes and colours,
//! and the cut surface of each of its operations. Writers for glTF/GLB ([`gltf`]),
//! STL (through `mesh::io`), NRRD labelmaps ([`nrrd`]) and the CSV report
//! ([`csv`]) all start from one [`ExportModel`], so every file shows the same regions
//! under the same names.
//!
//! Region surfaces are the triangles `partition::interface::extract` gives for the
//! view (faces of existing tets, the ones the client draws): each region's surface
//! is closed and oriented out of it, so its enclosed volume is the region's volume.

pub mod csv;
pub mod gltf;
pub mod nrrd;
pub mod stage;

use super::{Plan, Visibility};
use crate::geom::TriSurface;
use crate::mesh::adjacency::NONE;
use crate::partition::interface::{self, extract};
use crate::partition::region::region_stats;
use crate::partition::Partition;

/// One region of a view.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportRegion {
    /// Its key (leaf code masked by the view's active operations).
    pub key: u64,
    /// Its code as the report spells it: character k is its side of operation k,
    /// `x` where operation k is not active in the view ([`Plan::region_name`]); `*`
    /// when the plan has no operations.
    pub code: String,
    /// Its stable id ([`Plan::region_id`], e.g. `o0+o3-`).
    pub id: String,
    /// Whether the surgeon hid it in this view (the resected part).
    pub resected: bool,
    /// How the client draws it in this view (hidden: resected).
    pub visibility: Visibility,
    /// Tets in it.
    pub tets: usize,
    /// Its volume (mL).
    pub volume_ml: f64,
    /// Its colour in the client (linear RGBA).
    pub color: [f32; 4],
    /// Its closed surface (mesh millimetres), oriented outwards.
    pub surface: TriSurface,
}

/// The cut surface of one operation active in a view.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportCut {
    /// The operation's index (its bit) in the plan.
    pub op: usize,
    /// Its stable id.
    pub op_id: u64,
    /// The faces between its two sides, oriented out of its inside.
    pub surface: TriSurface,
    /// Their area (cm²).
    pub area_cm2: f64,
}

/// One view: the trunk (`strategy: None`) or a strategy with the trunk.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportView {
    /// The strategy.
    pub strategy: Option<usize>,
    /// Its name as the report gives it.
    pub name: String,
    /// A file-name form of the name (lower case, `-` for anything else).
    pub slug: String,
    /// Bits of its active operations.
    pub mask: u64,
    /// Its regions, by key.
    pub regions: Vec<ExportRegion>,
    /// The cut surface of each of its active operations that cuts the organ.
    pub cuts: Vec<ExportCut>,
}

/// Everything the exports show, for every view of the plan.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportModel {
    /// The trunk, then each strategy.
    pub views: Vec<ExportView>,
}

/// A name as a file-name part: ASCII letters and digits in lower case, `-` for the
/// rest, runs of `-` merged.
pub fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        let c = if c.is_ascii_alphanumeric() {
            c.to_ascii_lowercase()
        } else {
            '-'
        };
        if !(c == '-' && s.ends_with('-')) {
            s.push(c);
        }
    }
    let s = s.trim_matches('-');
    if s.is_empty() {
        "view".into()
    } else {
        s.into()
    }
}

/// The triangles `tris` (indices into `positions`) with only the vertices they use,
/// in order of first use.
pub fn compact_surface(positions: &[crate::geom::P3], tris: &[[u32; 3]]) -> TriSurface {
    let mut index = vec![u32::MAX; positions.len()];
    let mut s = TriSurface::default();
    for t in tris {
        let t = t.map(|v| {
            let slot = &mut index[v as usize];
            if *slot == u32::MAX {
                *slot = s.positions.len() as u32;
                s.positions.push(positions[v as usize]);
            }
            *slot
        });
        s.triangles.push(t);
    }
    s
}

/// The faces between the two sides of operation `op`, each seen from its inside tet.
fn cut_triangles(p: &Partition, op: usize) -> Vec<[u32; 3]> {
    let bit = 1u64 << op;
    p.candidates
        .iter()
        .filter(|c| {
            let x = p.adjacency.neighbours[c.tet()][c.face()];
            p.codes[c.tet()] & bit != 0 && x != NONE && p.codes[x.tet()] & bit == 0
        })
        .map(|&c| p.mesh.half_face(c))
        .collect()
}

impl ExportModel {
    /// The model of `plan` over its partition `p` (the plan's operations applied in
    /// order, so operation k is bit k).
    pub fn build(p: &Partition, plan: &Plan) -> ExportModel {
        let leaves = region_stats(p);
        let mut views: Vec<ExportView> = std::iter::once(None)
            .chain((0..plan.strategies.len()).map(Some))
            .map(|s| {
                let mut view = plan.clone();
                view.active = s;
                build_view(p, &view, &leaves)
            })
            .collect();
        unique_slugs(&mut views);
        ExportModel { views }
    }
}

/// Makes the views' slugs unique, so their files do not overwrite each other: a
/// slug an earlier view has is given the view's place in the list (1 for the first
/// strategy, as in "Strategy 1"), e.g. `left-lobe-2` for the second strategy,
/// "left-lobe", after the first, "Left lobe" (and `-2`, `-3`… after that if needed).
fn unique_slugs(views: &mut [ExportView]) {
    let mut seen = std::collections::BTreeSet::new();
    for (k, v) in views.iter_mut().enumerate() {
        if seen.contains(&v.slug) {
            let base = format!("{}-{k}", v.slug);
            let mut s = base.clone();
            let mut n = 2;
            while seen.contains(&s) {
                s = format!("{base}-{n}");
                n += 1;
            }
            v.slug = s;
        }
        seen.insert(v.slug.clone());
    }
}

/// One view of the model: `plan` with the view's strategy active.
fn build_view(
    p: &Partition,
    plan: &Plan,
    leaves: &[crate::partition::region::RegionStats],
) -> ExportView {
    let strategy = plan.active;
    let mask = plan.active_mask();
    let grouped = plan.regions(leaves);
    let keys: Vec<u64> = grouped.iter().map(|r| r.key).collect();
    let iface = extract(p, |code| {
        keys.binary_search(&(code & mask)).ok().map(|i| i as u32)
    });
    let mut per_region: Vec<Vec<[u32; 3]>> = vec![Vec::new(); keys.len()];
    for (t, &r) in iface.triangles.iter().zip(&iface.region) {
        per_region[r as usize].push(*t);
    }
    let regions = grouped
        .iter()
        .zip(per_region)
        .map(|(r, tris)| ExportRegion {
            key: r.key,
            code: if r.name.is_empty() {
                "*".into()
            } else {
                r.name.clone()
            },
            id: plan.region_id(strategy, r.key),
            resected: r.visibility == Visibility::Hidden,
            visibility: r.visibility,
            tets: r.tets,
            volume_ml: r.volume / 1000.0,
            color: r.color,
            surface: compact_surface(&p.mesh.positions, &tris),
        })
        .collect();
    let cuts = (0..plan.ops.len())
        .filter(|k| mask >> k & 1 == 1)
        .filter_map(|k| {
            let tris = cut_triangles(p, k);
            (!tris.is_empty()).then(|| ExportCut {
                op: k,
                op_id: plan.ops[k].id,
                area_cm2: interface::area(p, &tris) / 100.0,
                surface: compact_surface(&p.mesh.positions, &tris),
            })
        })
        .collect();
    let name = strategy.map_or("Trunk".to_string(), |s| plan.strategies[s].name.clone());
    ExportView {
        strategy,
        slug: slug(&name),
        name,
        mask,
        regions,
        cuts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::mesh::grid::box_mesh;
    use crate::partition::Tool;

    fn cut_box() -> (Partition, Plan) {
        let tools = vec![
            Tool::Plane {
                point: [0.5, 0.5, 0.4],
                normal: [0.0, 0.0, 1.0],
            },
            Tool::Plane {
                point: [0.3, 0.5, 0.5],
                normal: [1.0, 0.0, 0.0],
            },
        ];
        let mut p = Partition::new(
            box_mesh([4, 4, 4], [0.0; 3], [10.0; 3]),
            Tolerances::default(),
        )
        .unwrap();
        for t in &tools {
            p.apply(t).unwrap();
        }
        let mut plan = Plan::from_tools(tools).unwrap();
        plan.new_strategy();
        plan.ops[1].strategy = Some(0);
        (p, plan)
    }

    #[test]
    fn each_region_is_closed_and_encloses_its_volume() {
        let (p, plan) = cut_box();
        let m = ExportModel::build(&p, &plan);
        assert_eq!(m.views.len(), 2);
        assert_eq!(m.views[0].regions.len(), 2, "trunk: two sides of op 0");
        assert_eq!(m.views[1].regions.len(), 4, "strategy: both ops");
        assert_eq!(m.views[0].regions[0].code, "0x");
        assert_eq!(m.views[1].slug, "strategy-1");
        for v in &m.views {
            let total: f64 = v.regions.iter().map(|r| r.volume_ml).sum();
            assert!(
                (total - 1.0).abs() < 1e-12,
                "{total} mL, not the box's 1 mL"
            );
            for r in &v.regions {
                assert!(r.surface.edge_report().is_closed(), "{} {}", v.name, r.code);
                let enclosed = r.surface.volume() / 1000.0;
                assert!(
                    (enclosed - r.volume_ml).abs() < 1e-12,
                    "{enclosed} vs {}",
                    r.volume_ml
                );
            }
        }
        assert_eq!(m.views[0].cuts.len(), 1);
        assert_eq!(m.views[1].cuts.len(), 2);
        // The plane z = 4 across the 10 × 10 box: 1 cm².
        assert!((m.views[0].cuts[0].area_cm2 - 1.0).abs() < 1e-9);
    }

    #[test]
    fn views_of_names_with_one_slug_get_their_place_in_the_list() {
        let (p, mut plan) = cut_box();
        plan.new_strategy();
        plan.new_strategy();
        plan.strategies[0].name = "Left lobe".into();
        plan.strategies[1].name = "left-lobe".into();
        plan.strategies[2].name = "Left lobe 2".into();
        let m = ExportModel::build(&p, &plan);
        let slugs: Vec<&str> = m.views.iter().map(|v| v.slug.as_str()).collect();
        assert_eq!(
            slugs,
            ["trunk", "left-lobe", "left-lobe-2", "left-lobe-2-3"]
        );
    }

    #[test]
    fn slugs_are_file_name_parts() {
        assert_eq!(slug("Strategy 1"), "strategy-1");
        assert_eq!(slug("  Left / right! "), "left-right");
        assert_eq!(slug("äöü"), "view");
    }
}
