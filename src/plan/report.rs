//! The clinical figures of a plan, per strategy: what is resected and what remains,
//! how much of each tumour stays in the remnant (R0: none), the smallest safety
//! margin between each tumour and the cut surface and where it is, and the cut
//! surface's area.
//!
//! A view is the trunk or one strategy (its operations and the trunk's are active).
//! Its hidden regions are the resected part; the rest is the remnant. The cut
//! surface is every tet face between a resected and a remnant tet; a tumour's
//! surface is every face of its tets that borders another material or the outside.
//! Figures come from the partitioned mesh's own tets and faces: no new geometry.
//! Tumours given as surface files are measured against the same cut surface (see
//! [`super::anatomy`]).

use rayon::prelude::*;
use serde::Serialize;

use super::centerlines::{CenterlineCrossing, CenterlineVessel};
use super::vessels::VesselCrossing;
use super::{Plan, Visibility};
use crate::geom::{cross, distance, norm, sub, KahanSum, TriSurface, P3};
use crate::mesh::TET_FACES;
use crate::partition::Partition;

/// A tumour to measure: the tets of a mesh material, or a closed surface.
#[derive(Clone, Copy, Debug)]
pub enum Tumour<'a> {
    /// The tets of this material.
    Material(u32),
    /// A closed, outward-oriented surface (from `--tumour FILE`), with its name.
    Surface {
        /// How the report names it (the file).
        name: &'a str,
        /// The surface.
        surface: &'a TriSurface,
    },
}

impl Tumour<'_> {
    /// How the report names it: `material N`, or the surface's name.
    pub fn name(&self) -> String {
        match self {
            Tumour::Material(m) => format!("material {m}"),
            Tumour::Surface { name, .. } => name.to_string(),
        }
    }
}

/// One tumour's figures in one view.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TumourFigures {
    /// How it is named (`material N`, or its file).
    pub name: String,
    /// Its material id (`None` for a surface tumour).
    pub material: Option<u32>,
    /// Its whole volume (mL).
    pub volume_ml: f64,
    /// Its volume left in the remnant (mL).
    pub in_remnant_ml: f64,
    /// Nothing of it is left in the remnant.
    pub r0: bool,
    /// Smallest distance between its surface and the cut surface (mm); `None` when
    /// the view cuts nothing.
    pub margin_mm: Option<f64>,
    /// Where: the closest points on the tumour's surface and on the cut surface.
    pub margin_at: Option<[P3; 2]>,
}

/// One view's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewFigures {
    /// The strategy (`None`: the trunk alone).
    pub strategy: Option<usize>,
    /// Its name.
    pub name: String,
    /// Resected volume (mL).
    pub resected_ml: f64,
    /// Remnant volume (mL).
    pub remnant_ml: f64,
    /// Remnant share of the whole organ (%).
    pub remnant_percent: f64,
    /// Area of the cut surface (cm²).
    pub cut_area_cm2: f64,
    /// Per tumour.
    pub tumours: Vec<TumourFigures>,
    /// Where the cut crosses a vessel surface, per vessel in order.
    pub vessels: Vec<VesselCrossing>,
    /// Where the cut crosses a vessel centerline, per centerline in order (see
    /// [`super::centerlines`]).
    pub centerlines: Vec<CenterlineCrossing>,
}

/// A vessel surface (from `--vessels FILE`) with its name.
#[derive(Clone, Copy, Debug)]
pub struct Vessel<'a> {
    /// How the report names it (the file).
    pub name: &'a str,
    /// The surface.
    pub surface: &'a TriSurface,
}

/// The figures of every view of `plan` over its partition `part`: the trunk, then
/// each strategy. `tumours`: the tumour materials.
pub fn figures(part: &Partition, plan: &Plan, tumours: &[u32]) -> Vec<ViewFigures> {
    let tumours: Vec<Tumour<'_>> = tumours.iter().map(|&m| Tumour::Material(m)).collect();
    figures_of(part, plan, &tumours, &[])
}

/// [`figures`] of tumours given as materials or surfaces, and of the vessel
/// surfaces the cut crosses.
pub fn figures_of(
    part: &Partition,
    plan: &Plan,
    tumours: &[Tumour<'_>],
    vessels: &[Vessel<'_>],
) -> Vec<ViewFigures> {
    figures_with(
        part,
        plan,
        &Measured {
            tumours,
            vessels,
            centerlines: &[],
        },
    )
}

/// What a report measures besides the volumes: tumours, vessel surfaces and
/// vessel centerlines.
#[derive(Clone, Copy, Debug, Default)]
pub struct Measured<'a> {
    /// Tumours (materials or surfaces).
    pub tumours: &'a [Tumour<'a>],
    /// Vessel surfaces.
    pub vessels: &'a [Vessel<'a>],
    /// Vessel centerlines.
    pub centerlines: &'a [CenterlineVessel<'a>],
}

/// [`figures_of`] with vessel centerlines too.
pub fn figures_with(part: &Partition, plan: &Plan, measured: &Measured<'_>) -> Vec<ViewFigures> {
    let views = std::iter::once(None).chain((0..plan.strategies.len()).map(Some));
    views
        .map(|s| view_figures(part, plan, s, measured))
        .collect()
}

/// Whether each tet is resected in the view of `strategy`.
fn resected_tets(part: &Partition, plan: &Plan, strategy: Option<usize>) -> Vec<bool> {
    let mask = plan.mask_for(strategy);
    let hidden: std::collections::BTreeSet<u64> = plan
        .visibility
        .iter()
        .filter(|e| e.strategy == strategy && e.mode == Visibility::Hidden)
        .map(|e| e.key)
        .collect();
    part.codes
        .iter()
        .map(|c| hidden.contains(&(c & mask)))
        .collect()
}

fn face_points(part: &Partition, t: usize, f: usize) -> [P3; 3] {
    let tet = part.mesh.tets[t];
    TET_FACES[f].map(|k| part.mesh.positions[tet[k] as usize])
}

fn area(t: &[P3; 3]) -> f64 {
    0.5 * norm(cross(sub(t[1], t[0]), sub(t[2], t[0])))
}

/// Faces `(tet, face)` where `border(t, neighbour)` holds, each once (`None`: the
/// mesh boundary).
fn faces_where(part: &Partition, border: impl Fn(usize, Option<usize>) -> bool) -> Vec<[P3; 3]> {
    let mut out = Vec::new();
    for t in 0..part.mesh.tets.len() {
        for f in 0..4 {
            let n = part.adjacency.across(t, f).map(|(u, _)| u);
            if n.is_none_or(|u| u > t) && border(t, n) {
                out.push(face_points(part, t, f));
            }
        }
    }
    out
}

/// Volume of each material tumour in the view, and of it in the remnant (mm³).
fn material_volumes(
    part: &Partition,
    resected: &[bool],
    tumours: &[Tumour<'_>],
) -> Vec<(f64, f64)> {
    let mut vol = vec![(KahanSum::default(), KahanSum::default()); tumours.len()];
    for (t, &out) in resected.iter().enumerate() {
        let m = part.mesh.materials[t];
        if let Some(k) = tumours
            .iter()
            .position(|x| matches!(x, Tumour::Material(id) if *id == m))
        {
            let v = part.mesh.tet_volume(t);
            vol[k].0.add(v);
            if !out {
                vol[k].1.add(v);
            }
        }
    }
    vol.into_iter()
        .map(|(a, b)| (a.value(), b.value()))
        .collect()
}

fn view_figures(
    part: &Partition,
    plan: &Plan,
    strategy: Option<usize>,
    measured: &Measured<'_>,
) -> ViewFigures {
    let Measured {
        tumours,
        vessels,
        centerlines,
    } = *measured;
    let resected = resected_tets(part, plan, strategy);
    let (mut res, mut rem) = (KahanSum::default(), KahanSum::default());
    for (t, &out) in resected.iter().enumerate() {
        let v = part.mesh.tet_volume(t);
        if out {
            res.add(v)
        } else {
            rem.add(v)
        }
    }
    let cut = faces_where(part, |t, n| n.is_some_and(|u| resected[t] != resected[u]));
    let mut cut_area = KahanSum::default();
    cut.iter().for_each(|t| cut_area.add(area(t)));
    let (res, rem) = (res.value(), rem.value());
    let total = res + rem;
    let volumes = material_volumes(part, &resected, tumours);
    ViewFigures {
        strategy,
        name: strategy.map_or("Trunk".to_string(), |s| plan.strategies[s].name.clone()),
        resected_ml: res / 1000.0,
        remnant_ml: rem / 1000.0,
        remnant_percent: if total > 0.0 {
            100.0 * rem / total
        } else {
            0.0
        },
        cut_area_cm2: cut_area.value() / 100.0,
        tumours: tumours
            .iter()
            .zip(volumes)
            .map(|(tumour, vols)| tumour_figures(part, (&resected, &cut), tumour, vols))
            .collect(),
        vessels: vessels
            .iter()
            .flat_map(|v| super::vessels::crossings(&cut, v.name, v.surface))
            .collect(),
        centerlines: centerline_crossings(&cut, centerlines),
    }
}

/// Where the cut surface `cut` crosses each of `centerlines`.
fn centerline_crossings(
    cut: &[[P3; 3]],
    centerlines: &[CenterlineVessel<'_>],
) -> Vec<CenterlineCrossing> {
    if centerlines.is_empty() || cut.is_empty() {
        return Vec::new();
    }
    let bvh = super::centerlines::cut_hierarchy(cut);
    centerlines
        .iter()
        .flat_map(|c| super::centerlines::crossings(cut, &bvh, c))
        .collect()
}

/// One tumour's figures, given whether each tet is resected, the cut surface and
/// (for a material tumour) its volumes whole and in the remnant.
fn tumour_figures(
    part: &Partition,
    (resected, cut): (&[bool], &[[P3; 3]]),
    tumour: &Tumour<'_>,
    (all, left): (f64, f64),
) -> TumourFigures {
    let (material, surface, volume, left, r0, crossed) = match tumour {
        Tumour::Material(material) => {
            let surface = faces_where(part, |t, n| {
                let m = |x: usize| part.mesh.materials[x] == *material;
                n.map_or(m(t), |u| m(t) != m(u))
            });
            (Some(*material), surface, all, left, left == 0.0, false)
        }
        Tumour::Surface { surface, .. } => {
            let tris = super::anatomy::triangles(surface);
            let crossed = super::anatomy::surfaces_cross(&tris, cut);
            let (left, r0) = super::anatomy::left_in_remnant(part, resected, surface, crossed);
            (None, tris, surface.volume().abs(), left, r0, crossed)
        }
    };
    let closest = closest_pair(&surface, cut).map(|c| if crossed { (0.0, c.1, c.2) } else { c });
    TumourFigures {
        name: tumour.name(),
        material,
        volume_ml: volume / 1000.0,
        in_remnant_ml: left / 1000.0,
        r0,
        margin_mm: closest.map(|c| c.0),
        margin_at: closest.map(|c| [c.1, c.2]),
    }
}

/// The closest pair of points between two triangle sets, `None` when either is
/// empty. Pairs whose boxes lie farther apart than the best so far are skipped.
fn closest_pair(a: &[[P3; 3]], b: &[[P3; 3]]) -> Option<(f64, P3, P3)> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let boxes: Vec<crate::geom::Aabb> = b.iter().map(crate::geom::Aabb::from_points).collect();
    a.par_iter()
        .map(|ta| {
            let ba = crate::geom::Aabb::from_points(ta);
            let mut best = (f64::INFINITY, ta[0], ta[0]);
            for (tb, bb) in b.iter().zip(&boxes) {
                if box_gap(&ba, bb) < best.0 {
                    let d = distance::triangle_triangle(ta, tb);
                    if d.0 < best.0 {
                        best = d;
                    }
                }
            }
            best
        })
        // Ties go to the first in order: the same answer on any number of threads.
        .reduce_with(|x, y| if y.0 < x.0 { y } else { x })
}

/// Distance between two boxes (0 when they overlap).
fn box_gap(a: &crate::geom::Aabb, b: &crate::geom::Aabb) -> f64 {
    let gap = |k: usize| (a.min[k] - b.max[k]).max(b.min[k] - a.max[k]).max(0.0);
    norm([gap(0), gap(1), gap(2)])
}
