//! The undo journal of a shape's refinement.
//!
//! Refinement cannot be a pure step: each round splits edges of the mesh the
//! previous round made. So it writes the partition, and records here what it
//! overwrote; when a later step of the same operation fails, [`Undo::roll_back`]
//! puts every overwritten slot back and cuts the appended tails off, which
//! leaves the partition bit-identical to before the operation (capacities
//! aside). What refinement writes: tets split in place (their first child) and
//! their adjacency rows, links of neighbours to split tets, appended vertices,
//! tets and per-tet rows, the interface candidates and the volume cache.

use super::region::ChunkVolumes;
use super::Partition;
use crate::mesh::adjacency::HalfFace;

/// One overwrite, with the value it replaced.
#[derive(Debug)]
enum Entry {
    /// A tet rewritten in place: its vertices and adjacency row before.
    Tet(u32, [u32; 4], [HalfFace; 4]),
    /// A neighbour's link (half-face) rewritten: its value before.
    Link(HalfFace, HalfFace),
}

/// What one operation's refinement overwrote, to put back.
#[derive(Debug, Default)]
pub(super) struct Undo {
    tets: usize,
    positions: usize,
    vertex_boxes: usize,
    /// Every overwrite in the order it happened (a slot can be overwritten as a
    /// split tet in one round and as a neighbour in another: undone in reverse).
    entries: Vec<Entry>,
    /// Links `Partition::relink` rewrote in the current round, not yet entered.
    links: Vec<(HalfFace, HalfFace)>,
    candidates: Option<Vec<HalfFace>>,
    volumes: Option<ChunkVolumes>,
}

impl Undo {
    /// Starts a journal for partition `p` as it is now.
    pub(super) fn begin(p: &Partition) -> Undo {
        Undo {
            tets: p.mesh.tets.len(),
            positions: p.mesh.positions.len(),
            vertex_boxes: p.vertex_boxes.len(),
            ..Undo::default()
        }
    }

    /// Tet `t` (vertices `tet`, adjacency `row`) is about to be rewritten in place.
    pub(super) fn rewrite(&mut self, t: u32, tet: [u32; 4], row: [HalfFace; 4]) {
        if (t as usize) < self.tets {
            self.entries.push(Entry::Tet(t, tet, row));
        }
    }

    /// Where `Partition::relink` records the neighbour links it rewrites; call
    /// [`Undo::end_round`] after it.
    pub(super) fn links(&mut self) -> &mut Vec<(HalfFace, HalfFace)> {
        &mut self.links
    }

    /// Enters the round's links after its tets, in the order they happened.
    pub(super) fn end_round(&mut self) {
        let n = self.tets;
        let links = self.links.drain(..).filter(|&(x, _)| x.tet() < n);
        self.entries
            .extend(links.map(|(x, old)| Entry::Link(x, old)));
    }

    /// The candidates and the volume cache of `p` are about to change.
    pub(super) fn caches(&mut self, p: &Partition) {
        if self.candidates.is_none() {
            self.candidates = Some(p.candidates.clone());
            self.volumes = Some(p.volumes.clone());
        }
    }

    /// Puts `p` back as it was when the journal began.
    pub(super) fn roll_back(self, p: &mut Partition) {
        debug_assert!(self.links.is_empty(), "every round was ended");
        let nb = &mut p.adjacency.neighbours;
        for e in self.entries.iter().rev() {
            match *e {
                Entry::Tet(t, tet, row) => {
                    p.mesh.tets[t as usize] = tet;
                    nb[t as usize] = row;
                }
                Entry::Link(x, old) => nb[x.tet()][x.face()] = old,
            }
        }
        nb.truncate(self.tets);
        p.mesh.tets.truncate(self.tets);
        p.mesh.materials.truncate(self.tets);
        p.codes.truncate(self.tets);
        p.origin.truncate(self.tets);
        p.mesh.positions.truncate(self.positions);
        p.vertex_boxes.truncate(self.vertex_boxes);
        if let Some(c) = self.candidates {
            p.candidates = c;
        }
        if let Some(v) = self.volumes {
            p.volumes = v;
        }
        p.index = std::sync::OnceLock::new();
    }
}
