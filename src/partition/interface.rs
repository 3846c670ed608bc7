//! Interface extraction: the triangles bounding a region set.
//!
//! Output triangles are faces of existing tets (no new geometry), oriented outward
//! from the set, indexed into the mesh's vertex array, each tagged with the code
//! of the region it bounds. They are taken from the partition's candidate list
//! (boundary faces and faces between different codes), so the cost grows with the
//! interface, not with the mesh. A per-snapshot [`CandidateIndex`] names the
//! pair of regions each candidate separates, so a region set is tested once per
//! pair instead of once per face.

use super::region::RegionSet;
use super::Partition;
use crate::geom::{cross, norm, sub, KahanSum};
use crate::mesh::adjacency::NONE;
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
        let pair = |c: u32| -> RegionPair {
            let t = (c / 4) as usize;
            let x = p.adjacency.neighbours[t][(c % 4) as usize];
            (p.codes[t], (x != NONE).then(|| p.codes[(x / 4) as usize]))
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

    /// The candidates whose pair `take` accepts, in list order, with whether
    /// each lies on the organ boundary.
    fn select(&self, p: &Partition, take: impl Fn(RegionPair) -> bool) -> Interface {
        let keep: Vec<bool> = self.pairs.iter().map(|&k| take(k)).collect();
        let mut out = Interface::default();
        for (&c, &k) in p.candidates.iter().zip(&self.pair_of) {
            if keep[k as usize] {
                let (code, nb) = self.pairs[k as usize];
                out.triangles
                    .push(p.mesh.face((c / 4) as usize, (c % 4) as usize));
                out.region.push(code);
                out.on_boundary.push(nb.is_none());
            }
        }
        out
    }
}

/// The extracted surface of a region set.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Interface {
    /// Triangles (vertex ids of the partition's mesh), outward from the set.
    pub triangles: Vec<[u32; 3]>,
    /// Code of the region (inside the set) each triangle bounds.
    pub region: Vec<u64>,
    /// Whether each triangle lies on the organ's boundary (else on a cut).
    pub on_boundary: Vec<bool>,
}

/// Extracts the interface of `set`: candidates whose tet is in the set and whose
/// neighbour is not (or is the organ boundary).
pub fn extract(p: &Partition, set: &RegionSet) -> Interface {
    p.candidate_index().select(p, |(c, nb)| {
        set.contains(c) && nb.is_none_or(|n| !set.contains(n))
    })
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

/// Cut (transection) area of the set's interface: triangles not on the organ boundary.
pub fn transection_area(p: &Partition, i: &Interface) -> f64 {
    let cut: Vec<[u32; 3]> = i
        .triangles
        .iter()
        .zip(&i.on_boundary)
        .filter(|(_, &b)| !b)
        .map(|(t, _)| *t)
        .collect();
    area(p, &cut)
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
pub(crate) fn cut_area_among(p: &Partition, bit: u64, faces: &[u32]) -> f64 {
    let tris: Vec<[u32; 3]> = faces
        .iter()
        .filter(|&&c| {
            let t = (c / 4) as usize;
            let x = p.adjacency.neighbours[t][(c % 4) as usize];
            p.codes[t] & bit != 0 && x != NONE && p.codes[(x / 4) as usize] & bit == 0
        })
        .map(|&c| p.mesh.face((c / 4) as usize, (c % 4) as usize))
        .collect();
    area(p, &tris)
}

/// The candidate list recomputed from scratch (for checks).
pub fn all_candidates(p: &Partition) -> Vec<u32> {
    let parts: Vec<Vec<u32>> = crate::mesh::chunk_ranges(p.mesh.tets.len())
        .map(|r| {
            let mut v = Vec::new();
            for t in r {
                for f in 0..4 {
                    let x = p.adjacency.neighbours[t][f];
                    if x == NONE || p.codes[(x / 4) as usize] != p.codes[t] {
                        v.push((t * 4 + f) as u32);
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

/// The boundary of every region in `visible`, each region separately: faces whose
/// tet is in the set and whose neighbour has a different code (or is the organ
/// boundary). A face between two visible regions appears once for each, with
/// opposite orientations, so a ghosted region shows its neighbour's cut behind it.
/// One pass over the candidates.
pub fn extract_regions(p: &Partition, visible: &RegionSet) -> Interface {
    extract_regions_where(p, |c| visible.contains(c))
}

/// [`extract_regions`] for any predicate over codes (e.g. "not hidden").
pub fn extract_regions_where(p: &Partition, visible: impl Fn(u64) -> bool + Sync) -> Interface {
    p.candidate_index().select(p, |(c, _)| visible(c))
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
                    if x == NONE || p.mesh.materials[(x / 4) as usize] != material {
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
