//! Writing a cut into the partition, once: the only place an operation's
//! result enters the mesh, codes, adjacency, candidates and caches. Nothing
//! here can fail, so an operation is all or nothing (see `steps.rs`).

use super::steps::{Children, Cut, TetBits};
use super::{faces_not_of, grow, merge_sorted_unique, ParentLinks, Partition, SplitParents};
use crate::mesh::adjacency::{face_key, HalfFace, NONE};
use crate::mesh::TET_FACES;
use rayon::prelude::*;

/// What [`commit`] wrote, for the operation's figures.
pub(super) struct Committed {
    /// The split tets' vertices before the cut, parent by parent.
    pub old_tets: Vec<[u32; 4]>,
    /// Every child, parent by parent (`created[offsets[i]..offsets[i + 1]]`).
    pub created: Vec<u32>,
    /// See `created`.
    pub offsets: Vec<u32>,
    /// Interface candidates added (sorted): every face the cut put between its sides.
    pub changed: Vec<HalfFace>,
    /// Vertices added on crossed edges.
    pub vertices_created: usize,
}

/// Appends tet `tet` as a child of tet `parent` (its material and origin) with
/// location code `code` and no neighbours yet; returns its id. Every per-tet
/// array grows here and nowhere else.
pub(super) fn push_child(p: &mut Partition, parent: usize, tet: [u32; 4], code: u64) -> u32 {
    let id = p.mesh.tets.len() as u32;
    p.mesh.tets.push(tet);
    p.mesh.materials.push(p.mesh.materials[parent]);
    p.codes.push(code);
    p.origin.push(p.origin[parent]);
    p.adjacency.neighbours.push([NONE; 4]);
    id
}

/// Sets `bit` in the code of every tet marked in `inside`.
fn set_inside(codes: &mut [u64], inside: &TetBits, bit: u64) {
    codes
        .par_chunks_mut(crate::mesh::CHUNK)
        .zip(inside.words().par_chunks(crate::mesh::CHUNK / 64))
        .for_each(|(codes, words)| {
            for (w, &word) in words.iter().enumerate() {
                let mut m = word;
                while m != 0 {
                    let i = m.trailing_zeros() as usize;
                    codes[w * 64 + i] |= bit;
                    m &= m - 1;
                }
            }
        });
}

/// Writes the cut: new vertices, the sides of untouched tets, the children (the
/// first replaces its parent, the rest are appended), adjacency, interface
/// candidates and the caches.
pub(super) fn commit(
    p: &mut Partition,
    cut: &Cut,
    kids: Children,
    laps: &mut super::Timer,
) -> Committed {
    let bit = cut.bit;
    let straddling = &cut.sides.straddling;
    let n_old = p.mesh.tets.len();
    let base_v = p.mesh.positions.len() as u32;
    let vertices_created = kids.new_points.len();
    grow(&mut p.mesh.positions, kids.new_points.len());
    p.mesh.positions.extend_from_slice(&kids.new_points);
    set_inside(&mut p.codes, &cut.sides.inside, bit);
    let extra = kids.tets.len() - straddling.len();
    grow(&mut p.mesh.tets, extra);
    grow(&mut p.mesh.materials, extra);
    grow(&mut p.codes, extra);
    grow(&mut p.origin, extra);
    grow(&mut p.adjacency.neighbours, extra);
    let mut old_adj: Vec<[HalfFace; 4]> = Vec::with_capacity(straddling.len());
    let mut old_tets: Vec<[u32; 4]> = Vec::with_capacity(straddling.len());
    let mut created: Vec<u32> = Vec::with_capacity(kids.tets.len());
    for (i, &parent) in straddling.iter().enumerate() {
        let par = parent as usize;
        p.volumes.touch(parent);
        old_adj.push(p.adjacency.neighbours[par]);
        old_tets.push(p.mesh.tets[par]);
        let code = p.codes[par] & !bit;
        let mine = &kids.tets[kids.offsets[i] as usize..kids.offsets[i + 1] as usize];
        for (j, &(tet, side)) in mine.iter().enumerate() {
            let c = code | if side < 0 { bit } else { 0 };
            if j == 0 {
                p.mesh.tets[par] = tet;
                p.codes[par] = c;
                created.push(parent);
            } else {
                created.push(push_child(p, par, tet, c));
            }
        }
    }
    p.volumes.touch_from(n_old, p.mesh.tets.len());
    laps.lap("write");
    p.relink(
        &SplitParents {
            parents: straddling,
            old_adj: &old_adj,
            old_tets: &old_tets,
            created: &created,
            offsets: &kids.offsets,
        },
        base_v,
        &cut.edges,
        None,
    );
    laps.lap("adjacency");
    let changed = p.update_candidates(&cut.signs, straddling, &created, &cut.sides.on_tool, n_old);
    p.refresh_vertex_boxes();
    laps.lap("candidates");
    Committed {
        old_tets,
        created,
        offsets: kids.offsets,
        changed,
        vertices_created,
    }
}

impl Partition {
    /// Rebuilds adjacency around the children of the split tets, parent by parent.
    ///
    /// Every child vertex is a corner of its parent or a new vertex on one of
    /// the parent's edges (`new_edges[v - base_v]` names that edge's ends), so
    /// which parent face a child face lies on follows from its vertices alone: a
    /// corner lies on the three faces not opposite it, an edge point on the two
    /// faces holding the edge, and a child face on the parent face all three
    /// share (none: it is inside the parent). Faces inside a parent pair among
    /// its own children; a face on a parent's face pairs with the untouched
    /// neighbour's face, or with the child of the split neighbour that lies on
    /// the same face with the same vertices (both sides split a shared face
    /// identically). No global sort, and each search is among a handful of faces.
    pub(crate) fn relink(
        &mut self,
        split: &SplitParents<'_>,
        base_v: u32,
        new_edges: &[(u32, u32)],
        mut journal: Option<&mut Vec<(HalfFace, HalfFace)>>,
    ) {
        let SplitParents {
            parents: straddling,
            old_adj,
            old_tets,
            created,
            offsets,
        } = *split;
        let mesh = &self.mesh;
        let range = |i: usize| offsets[i] as usize..offsets[i + 1] as usize;
        // Per child face: its vertex key and the parent face it lies on
        // (`INSIDE` when none), computed once per child.
        const INSIDE: u8 = 4;
        let mut parent_of = vec![0u32; created.len()];
        for i in 0..straddling.len() {
            parent_of[range(i)].fill(i as u32);
        }
        let faces: Vec<([[u32; 3]; 4], [u8; 4])> = created
            .par_iter()
            .zip(&parent_of)
            .map(|(&t, &i)| {
                let corners = old_tets[i as usize];
                let corner_mask = |v: u32| -> u8 {
                    let k = corners
                        .iter()
                        .position(|&c| c == v)
                        .expect("a child vertex is a corner of its parent or on its edge");
                    0b1111 & !(1u8 << k)
                };
                let mask = |v: u32| -> u8 {
                    if v < base_v {
                        corner_mask(v)
                    } else {
                        let (a, b) = new_edges[(v - base_v) as usize];
                        corner_mask(a) & corner_mask(b)
                    }
                };
                let v = mesh.tets[t as usize];
                let m = v.map(mask);
                let mut keys = [[0u32; 3]; 4];
                let mut class = [INSIDE; 4];
                for (f, l) in TET_FACES.iter().enumerate() {
                    keys[f] = face_key([v[l[0]], v[l[1]], v[l[2]]]);
                    let on = m[l[0]] & m[l[1]] & m[l[2]];
                    if on != 0 {
                        debug_assert_eq!(on.count_ones(), 1, "a child face on two parent faces");
                        class[f] = on.trailing_zeros() as u8;
                    }
                }
                (keys, class)
            })
            .collect();
        let per_parent: Vec<ParentLinks> = (0..straddling.len())
            .into_par_iter()
            .map(|i| {
                let mine = &created[range(i)];
                let mfaces = &faces[range(i)];
                let mut rows = [[NONE; 4]; 6];
                let mut back = [(NONE, NONE); 4];
                let mut nback = 0;
                // The split neighbour behind each parent face, if any.
                let split_nb = old_adj[i].map(|x| {
                    (x != NONE)
                        .then(|| straddling.binary_search(&(x.tet() as u32)).ok())
                        .flatten()
                });
                let mut done = [[false; 4]; 6];
                for (ci, (keys, class)) in mfaces.iter().enumerate() {
                    for f in 0..4 {
                        if done[ci][f] {
                            continue;
                        }
                        let key = keys[f];
                        let me = HalfFace::new(mine[ci] as usize, f);
                        if class[f] == INSIDE {
                            // Its twin is a later face of this parent's children.
                            let twin = (ci..mine.len()).find_map(|cj| {
                                (0..4).find_map(|g| {
                                    let other = (cj, g) != (ci, f)
                                        && mfaces[cj].1[g] == INSIDE
                                        && mfaces[cj].0[g] == key;
                                    other.then_some((cj, g))
                                })
                            });
                            if let Some((cj, g)) = twin {
                                rows[ci][f] = HalfFace::new(mine[cj] as usize, g);
                                rows[cj][g] = me;
                                done[cj][g] = true;
                            }
                            continue;
                        }
                        let pf = class[f] as usize;
                        let x = old_adj[i][pf];
                        if x == NONE {
                            continue;
                        }
                        match split_nb[pf] {
                            Some(j) => {
                                let nf = x.face() as u8;
                                let theirs = &faces[range(j)];
                                let hit = theirs.iter().enumerate().find_map(|(cj, (k, c))| {
                                    (0..4).find(|&g| c[g] == nf && k[g] == key).map(|g| (cj, g))
                                });
                                if let Some((cj, g)) = hit {
                                    let child = created[offsets[j] as usize + cj];
                                    rows[ci][f] = HalfFace::new(child as usize, g);
                                }
                            }
                            None => {
                                rows[ci][f] = x;
                                back[nback] = (x, me);
                                nback += 1;
                            }
                        }
                    }
                }
                (rows, back, nback)
            })
            .collect();
        let nb = &mut self.adjacency.neighbours;
        for (i, (rows, back, nback)) in per_parent.into_iter().enumerate() {
            for (&c, row) in created[range(i)].iter().zip(rows) {
                nb[c as usize] = row;
            }
            for &(x, c) in &back[..nback] {
                let slot = &mut nb[x.tet()][x.face()];
                if let Some(j) = journal.as_deref_mut() {
                    j.push((x, *slot));
                }
                *slot = c;
            }
        }
    }

    /// Replaces the candidates of the split tets by those of their children and
    /// of the faces on the tool; returns the candidates so added (sorted), which
    /// hold every face whose two tets the operation put on different sides.
    pub(super) fn update_candidates(
        &mut self,
        signs: &[i8],
        straddling: &[u32],
        created: &[u32],
        on_tool_tets: &[u32],
        n_old: usize,
    ) -> Vec<HalfFace> {
        let mesh = &self.mesh;
        let adj = &self.adjacency;
        let codes = &self.codes;
        let differs = |t: usize, f: usize| -> Option<HalfFace> {
            let x = adj.neighbours[t][f];
            (x == NONE || codes[x.tet()] != codes[t]).then_some(x)
        };
        let kept = faces_not_of(&self.candidates, straddling, n_old);
        // Faces of children, and the same faces seen from their neighbours.
        let push_face = |v: &mut Vec<HalfFace>, t: usize, f: usize| {
            if let Some(x) = differs(t, f) {
                v.push(HalfFace::new(t, f));
                if x != NONE {
                    v.push(x);
                }
            }
        };
        let from_children: Vec<HalfFace> = created
            .par_iter()
            .fold(Vec::new, |mut v, &t| {
                for f in 0..4 {
                    push_face(&mut v, t as usize, f);
                }
                v
            })
            .flatten()
            .collect();
        // Faces lying on the tool between untouched tets (all three vertices on it).
        let mut on_tool = Vec::new();
        for &t in on_tool_tets {
            let tet = mesh.tets[t as usize];
            for (f, l) in TET_FACES.iter().enumerate() {
                if l.iter().all(|&i| signs[tet[i] as usize] == 0) {
                    push_face(&mut on_tool, t as usize, f);
                }
            }
        }
        let mut new = from_children;
        new.extend(on_tool);
        new.par_sort_unstable();
        new.dedup();
        self.candidates = merge_sorted_unique(&kept, &new);
        self.index = std::sync::OnceLock::new();
        new
    }
}
