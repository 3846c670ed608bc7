//! Interface extraction: the triangles bounding the visible regions of a view.
//!
//! Output triangles are faces of existing tets (no new geometry), oriented out of
//! the region they bound, indexed into the mesh's vertex array, each tagged with
//! that region's index. One function, [`extract`], serves every view: leaves,
//! grouped views (an inactive strategy's operations as don't-care bits), hidden
//! regions and region sets; it keeps each visible region's surface closed. Faces
//! are taken from the partition's candidate list (boundary faces and faces between
//! different codes), so the cost grows with the interface, not with the mesh. A
//! per-snapshot [`CandidateIndex`] names the pair of regions each candidate
//! separates, so a view is tested once per pair instead of once per face.

use super::region::RegionSet;
use super::Partition;
use crate::geom::{cross, norm, sub, KahanSum};
use crate::mesh::adjacency::{HalfFace, NONE};
use rayon::prelude::*;
use std::collections::HashMap;

/// The regions a candidate face separates: the code of its tet and the code of
/// the neighbour across it (`None` on the organ boundary).
pub type RegionPair = (u64, Option<u64>);

/// Index of a partition's candidate list, built once per snapshot: the distinct
/// region pairs (in order of first appearance along the list) and, per
/// candidate, its pair. Built from fixed chunks merged in order, so it does not
/// depend on the thread count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CandidateIndex {
    /// Distinct region pairs.
    pub pairs: Vec<RegionPair>,
    /// Per candidate (same order as `Partition::candidates`), its index in `pairs`.
    pub pair_of: Vec<u32>,
}

impl CandidateIndex {
    /// Builds the index of `p.candidates`.
    pub fn build(p: &Partition) -> CandidateIndex {
        let pair = |c: HalfFace| -> RegionPair {
            let t = c.tet();
            let x = p.adjacency.neighbours[t][c.face()];
            (p.codes[t], (x != NONE).then(|| p.codes[x.tet()]))
        };
        // Per chunk: its own pair ids, with the last pair remembered (neighbouring
        // candidates mostly separate the same two regions).
        let parts: Vec<(Vec<RegionPair>, Vec<u32>)> = p
            .candidates
            .par_chunks(crate::mesh::CHUNK)
            .map(|chunk| {
                let mut pairs: Vec<RegionPair> = Vec::new();
                let mut ids: HashMap<RegionPair, u32> = HashMap::new();
                let mut of = Vec::with_capacity(chunk.len());
                let mut last: Option<(RegionPair, u32)> = None;
                for &c in chunk {
                    let k = pair(c);
                    let id = match last {
                        Some((lk, li)) if lk == k => li,
                        _ => *ids.entry(k).or_insert_with(|| {
                            pairs.push(k);
                            pairs.len() as u32 - 1
                        }),
                    };
                    last = Some((k, id));
                    of.push(id);
                }
                (pairs, of)
            })
            .collect();
        let mut pairs: Vec<RegionPair> = Vec::new();
        let mut ids: HashMap<RegionPair, u32> = HashMap::new();
        let remaps: Vec<Vec<u32>> = parts
            .iter()
            .map(|(local, _)| {
                local
                    .iter()
                    .map(|&k| {
                        *ids.entry(k).or_insert_with(|| {
                            pairs.push(k);
                            pairs.len() as u32 - 1
                        })
                    })
                    .collect()
            })
            .collect();
        let pair_of = parts
            .par_iter()
            .zip(&remaps)
            .flat_map_iter(|((_, of), remap)| of.iter().map(|&i| remap[i as usize]))
            .collect();
        CandidateIndex { pairs, pair_of }
    }
}

/// The extracted surface of a view's regions.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Interface {
    /// Triangles (vertex ids of the partition's mesh), each oriented out of the
    /// region it bounds.
    pub triangles: Vec<[u32; 3]>,
    /// Index of the region each triangle bounds, as `region_of` named it.
    pub region: Vec<u32>,
}

/// The faces bounding each visible region of a view. `region_of` gives the region
/// index of a leaf code, `None` when that region is hidden; a view that groups
/// leaves gives every code of a group the same index (a grouped view passes
/// `|code| index_of(code & mask)`, so an inactive strategy's operation is a
/// don't-care bit; a region set is one group, see [`extract_set`]).
///
/// A candidate face is taken when its tet's region is visible and the tet across it
/// lies in another region, hidden or not, or is the organ boundary: each visible
/// region's surface is closed whatever its neighbours show. A face between two
/// visible regions appears once for each, with opposite orientations, so a ghosted
/// region shows its neighbour's cut behind it. The decision is made once per region
/// pair of the [`CandidateIndex`]; faces come in candidate order on any number of
/// threads.
pub fn extract(p: &Partition, region_of: impl Fn(u64) -> Option<u32>) -> Interface {
    let index = p.candidate_index();
    let take: Vec<Option<u32>> = index
        .pairs
        .iter()
        .map(|&(code, nb)| {
            let id = region_of(code)?;
            match nb {
                Some(n) if region_of(n) == Some(id) => None,
                _ => Some(id),
            }
        })
        .collect();
    let chosen: Vec<([u32; 3], u32)> = p
        .candidates
        .par_iter()
        .zip(index.pair_of.par_iter())
        .filter_map(|(&c, &k)| take[k as usize].map(|id| (p.mesh.half_face(c), id)))
        .collect();
    let (triangles, region) = chosen.into_iter().unzip();
    Interface { triangles, region }
}

/// The outer surface of the region set `set`: [`extract`] with the whole set as
/// region 0 and everything else hidden, so faces between two regions of the set
/// are left out.
pub fn extract_set(p: &Partition, set: &RegionSet) -> Interface {
    extract(p, |code| set.contains(code).then_some(0))
}

/// Area of the given triangles.
pub fn area(p: &Partition, tris: &[[u32; 3]]) -> f64 {
    let mut s = KahanSum::default();
    for f in tris {
        let q = f.map(|v| p.mesh.positions[v as usize]);
        s.add(0.5 * norm(cross(sub(q[1], q[0]), sub(q[2], q[0]))));
    }
    s.value()
}

/// Area of the faces separating the two sides of the operation with bit `bit`,
/// each seen from its inside tet, in candidate order.
pub fn cut_area(p: &Partition, bit: u64) -> f64 {
    cut_area_among(p, bit, &p.candidates)
}

/// [`cut_area`] over the sorted packed faces `faces` only: the same figure when
/// they hold every cut face, as the faces an operation changed do (every face
/// whose two tets take different sides of it is a face of a child or lies on
/// the tool).
pub(crate) fn cut_area_among(p: &Partition, bit: u64, faces: &[HalfFace]) -> f64 {
    let tris: Vec<[u32; 3]> = faces
        .iter()
        .filter(|&&c| {
            let t = c.tet();
            let x = p.adjacency.neighbours[t][c.face()];
            p.codes[t] & bit != 0 && x != NONE && p.codes[x.tet()] & bit == 0
        })
        .map(|&c| p.mesh.half_face(c))
        .collect();
    area(p, &tris)
}

/// The candidate list recomputed from scratch (for checks).
pub fn all_candidates(p: &Partition) -> Vec<HalfFace> {
    let parts: Vec<Vec<HalfFace>> = crate::mesh::chunk_ranges(p.mesh.tets.len())
        .map(|r| {
            let mut v = Vec::new();
            for t in r {
                for f in 0..4 {
                    let x = p.adjacency.neighbours[t][f];
                    if x == NONE || p.codes[x.tet()] != p.codes[t] {
                        v.push(HalfFace::new(t, f));
                    }
                }
            }
            v
        })
        .collect();
    parts.concat()
}

/// Whether every edge of the triangles is used an even number of times, with as
/// many uses in each direction (a closed, consistently oriented surface).
pub fn is_closed(tris: &[[u32; 3]]) -> bool {
    let mut e: Vec<(u32, u32, i32)> = Vec::with_capacity(tris.len() * 3);
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            e.push(if a < b { (a, b, 1) } else { (b, a, -1) });
        }
    }
    e.sort_unstable();
    let mut i = 0;
    while i < e.len() {
        let mut j = i;
        let mut bal = 0;
        while j < e.len() && (e[j].0, e[j].1) == (e[i].0, e[i].1) {
            bal += e[j].2;
            j += 1;
        }
        if bal != 0 {
            return false;
        }
        i = j;
    }
    true
}

/// The surface of one material (e.g. a tumour): its triangles and, per triangle,
/// the tet it bounds (whose code says which region that piece lies in).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialSurface {
    /// The material.
    pub material: u32,
    /// Triangles into the partition's vertices, oriented out of the material.
    pub triangles: Vec<[u32; 3]>,
    /// The material's tet behind each triangle.
    pub tets: Vec<u32>,
}

/// Faces between tets of material `material` and tets of any other material or
/// the organ boundary, oriented out of the material (e.g. a tumour's surface).
pub fn material_surface(p: &Partition, material: u32) -> MaterialSurface {
    let parts: Vec<Vec<([u32; 3], u32)>> = crate::mesh::chunk_ranges(p.mesh.tets.len())
        .map(|r| {
            let mut v = Vec::new();
            for t in r {
                if p.mesh.materials[t] != material {
                    continue;
                }
                for f in 0..4 {
                    let x = p.adjacency.neighbours[t][f];
                    if x == NONE || p.mesh.materials[x.tet()] != material {
                        v.push((p.mesh.face(t, f), t as u32));
                    }
                }
            }
            v
        })
        .collect();
    let (triangles, tets) = parts.concat().into_iter().unzip();
    MaterialSurface {
        material,
        triangles,
        tets,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::partition::Tool;

    /// An 8³ unit box cut by two tilted planes (bits 0 and 1) and a sphere (bit 2):
    /// eight leaves, each touching several others.
    fn cut_box() -> Partition {
        let mesh = crate::mesh::grid::box_mesh([8, 8, 8], [0.0; 3], [1.0; 3]);
        let mut p = Partition::new(mesh, Tolerances::default()).unwrap();
        for tool in [
            Tool::Plane {
                point: [0.52, 0.5, 0.5],
                normal: [1.0, 0.2, 0.0],
            },
            Tool::Plane {
                point: [0.5, 0.47, 0.5],
                normal: [0.1, 1.0, 0.3],
            },
            Tool::Sphere {
                center: [0.45, 0.55, 0.5],
                radius: 0.3,
            },
        ] {
            p.apply(&tool).unwrap();
        }
        p
    }

    /// The interface by its definition, over every face of every tet (no
    /// candidate list, no pair index), in packed face order.
    fn by_definition(p: &Partition, region_of: impl Fn(u64) -> Option<u32>) -> Interface {
        let mut out = Interface::default();
        for t in 0..p.mesh.tets.len() {
            let Some(id) = region_of(p.codes[t]) else {
                continue;
            };
            for f in 0..4 {
                let x = p.adjacency.neighbours[t][f];
                if x == NONE || region_of(p.codes[x.tet()]) != Some(id) {
                    out.triangles.push(p.mesh.face(t, f));
                    out.region.push(id);
                }
            }
        }
        out
    }

    fn of_region(i: &Interface, r: u32) -> Vec<[u32; 3]> {
        let tris = i.triangles.iter().zip(&i.region);
        tris.filter(|(_, &x)| x == r).map(|(t, _)| *t).collect()
    }

    /// Asserts every region's surface is closed; returns the regions present.
    fn assert_each_closed(i: &Interface) -> Vec<u32> {
        let mut ids = i.region.clone();
        ids.sort_unstable();
        ids.dedup();
        for &r in &ids {
            assert!(is_closed(&of_region(i, r)), "region {r} is not closed");
        }
        ids
    }

    #[test]
    fn every_leaf_is_a_closed_surface_as_defined() {
        let p = cut_box();
        let leaves = |c: u64| Some(c as u32);
        let i = extract(&p, leaves);
        assert_eq!(i, by_definition(&p, leaves));
        assert_eq!(assert_each_closed(&i), (0..8).collect::<Vec<u32>>());
        // The closedness check can fail: one triangle less opens a region.
        let mut open = of_region(&i, 5);
        open.pop();
        assert!(!is_closed(&open));
    }

    #[test]
    fn a_grouped_view_leaves_out_faces_between_leaves_of_one_key() {
        let p = cut_box();
        let mask = 0b101; // operation 1 inactive: leaves 0b.0. and 0b.1. share a key
        let keys = |c: u64| Some((c & mask) as u32);
        let grouped = extract(&p, keys);
        assert_eq!(grouped, by_definition(&p, keys));
        assert_eq!(
            assert_each_closed(&grouped),
            vec![0b000, 0b001, 0b100, 0b101]
        );
        // Neighbours that share a key exist, and none of their faces is drawn.
        let index = p.candidate_index();
        let shared = |&(c, nb): &RegionPair| nb.is_some_and(|n| n != c && n & mask == c & mask);
        assert!(index.pairs.iter().any(shared));
        let leaves = extract(&p, |c| Some(c as u32));
        let inner = (p.candidates.iter().zip(&index.pair_of))
            .filter(|(_, &k)| shared(&index.pairs[k as usize]))
            .map(|(&c, _)| p.mesh.half_face(c));
        let inner: Vec<[u32; 3]> = inner.collect();
        assert!(!inner.is_empty());
        assert!(inner.iter().all(|t| !grouped.triangles.contains(t)));
        assert_eq!(
            grouped.triangles.len() + inner.len(),
            leaves.triangles.len()
        );
    }

    #[test]
    fn hidden_regions_give_nothing_and_leave_their_neighbours_closed() {
        let p = cut_box();
        let mask = 0b101;
        let hidden = [0b001, 0b100];
        let visible = |c: u64| (!hidden.contains(&(c & mask))).then_some((c & mask) as u32);
        let i = extract(&p, visible);
        assert_eq!(i, by_definition(&p, visible));
        // A visible region keeps the whole surface it has when nothing is hidden,
        // its faces against hidden neighbours included.
        let all = extract(&p, |c| Some((c & mask) as u32));
        assert_eq!(assert_each_closed(&i), vec![0b000, 0b101]);
        for r in [0b000, 0b101] {
            assert_eq!(of_region(&i, r), of_region(&all, r));
        }
        let nothing = extract(&p, |_| None);
        assert!(nothing.triangles.is_empty() && nothing.region.is_empty());
    }

    #[test]
    fn a_region_set_is_one_closed_surface_without_its_inner_faces() {
        let p = cut_box();
        let set = RegionSet::side(0, true).union(&RegionSet::leaf(0b010, 3));
        let i = extract_set(&p, &set);
        let group = |c: u64| set.contains(c).then_some(0);
        assert_eq!(i, by_definition(&p, group));
        assert_eq!(assert_each_closed(&i), vec![0]);
        let all = extract_set(&p, &RegionSet::all());
        let boundary = p.adjacency.neighbours.iter().flatten();
        assert_eq!(
            all.triangles.len(),
            boundary.filter(|&&x| x == NONE).count()
        );
    }
}
