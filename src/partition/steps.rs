//! The single-crossing cut as pure steps, shared by every tool (planes, shapes
//! and, through the [`Classifier`] trait, any later tool).
//!
//! Each step reads the partition and returns data; none writes it. The steps,
//! in order: [`classify`] (one exact sign per vertex), [`assign_sides`] (the
//! side of every untouched tet, and the straddling ones), [`crossed_edges`] and
//! [`crossings`] (one parameter per crossed edge, computed once), node snapping
//! ([`Cut::snap`], with the tool's veto from [`vetoed_snaps`]), and subdivision
//! ([`Cut::subdivide`], children from the case table, each checked positive;
//! [`resolve`] snaps more until they all are, or gives up). `commit.rs` then
//! writes the result into the partition once, so an error in any step leaves
//! the partition exactly as it was.

use super::{case_index, cut_table, region, Classifier, Partition, PartitionError, Step};
use crate::geom::predicates::{orient, Sign};
use crate::geom::{lerp, P3};
use crate::mesh::{TetMesh, TET_EDGES};
use rayon::prelude::*;

/// Rounds of extra snapping allowed to make every child positive.
pub const MAX_REPAIR_ROUNDS: usize = 16;

/// Rounds of those that also snap away children flatter than the tool's
/// `Classifier::flat_child_rel`.
pub const MAX_FLAT_REPAIR_ROUNDS: usize = 4;

/// One bit per tet.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(super) struct TetBits(Vec<u64>);

impl TetBits {
    /// Whether tet `t` is marked.
    #[inline]
    pub(super) fn get(&self, t: usize) -> bool {
        self.0.get(t / 64).is_some_and(|w| w >> (t % 64) & 1 == 1)
    }

    /// Marks tet `t` (within the tets the bits were made for).
    #[inline]
    pub(super) fn set(&mut self, t: usize) {
        self.0[t / 64] |= 1 << (t % 64);
    }

    /// The words, 64 tets each (tet `t` is bit `t % 64` of word `t / 64`).
    pub(super) fn words(&self) -> &[u64] {
        &self.0
    }
}

/// Where every tet of the mesh lies before subdivision.
pub(super) struct Sides {
    /// Untouched tets inside the tool.
    pub inside: TetBits,
    /// Tets with vertices strictly on both sides, in increasing order.
    pub straddling: Vec<u32>,
    /// Untouched tets with three or more vertices on the tool, in increasing order.
    pub on_tool: Vec<u32>,
    /// Per chunk of the volume cache: all outside (`Some(false)`), all inside
    /// (`Some(true)`) or neither (`None`).
    pub chunk_sides: Vec<Option<bool>>,
}

/// The working state of one cut: what the steps decided so far. Owned by the
/// cut, never by the partition.
pub(super) struct Cut {
    /// The operation's bit.
    pub bit: u64,
    /// One sign per vertex (−1 inside, 0 on the tool, +1 outside).
    pub signs: Vec<i8>,
    /// Sides before subdivision.
    pub sides: Sides,
    /// Crossed edges as sorted `(low id, high id)`.
    pub edges: Vec<(u32, u32)>,
    /// Crossing parameter of each edge, from its low-id end.
    pub ts: Vec<f64>,
    /// Vertices snapped onto the tool.
    pub snapped: usize,
    /// Snaps the tool declined.
    pub snaps_declined: usize,
    /// Rounds of extra snapping that subdivision needed.
    pub repair_rounds: usize,
}

/// The children of the straddling tets, before they are written.
pub(super) struct Children {
    /// One new vertex per crossed edge, in edge order (ids from the mesh's
    /// vertex count on).
    pub new_points: Vec<P3>,
    /// Every child with its side (−1 inside, +1 outside), parent by parent.
    pub tets: Vec<([u32; 4], i8)>,
    /// `tets[offsets[i]..offsets[i + 1]]` are the children of straddling tet `i`.
    pub offsets: Vec<u32>,
}

/// `Err` when the test-only fault hook asks for a failure after `step`.
pub(super) fn fault_after(fault: Option<Step>, step: Step) -> Result<(), PartitionError> {
    match fault {
        Some(s) if s == step => Err(PartitionError::Injected { step }),
        _ => Ok(()),
    }
}

/// One exact sign per vertex, shared by every tet around it. A chunk of
/// vertices whose kept box lies wholly on one side takes that sign.
pub(super) fn classify(p: &Partition, tool: &dyn Classifier) -> Vec<i8> {
    let positions = &p.mesh.positions;
    let boxes = &p.vertex_boxes;
    let mut signs = vec![0i8; positions.len()];
    signs
        .par_chunks_mut(super::VERTEX_CHUNK)
        .zip(positions.par_chunks(super::VERTEX_CHUNK))
        .enumerate()
        .for_each(
            |(c, (s, pts))| match boxes.get(c).and_then(|b| tool.box_sign(b)) {
                Some(b) => s.fill(b.as_i8()),
                None => {
                    for (x, &q) in s.iter_mut().zip(pts) {
                        *x = tool.sign(q).as_i8();
                    }
                }
            },
        );
    signs
}

/// The sides of one chunk of tets (see [`assign_sides`]).
struct ChunkSides {
    words: Vec<u64>,
    straddling: Vec<u32>,
    on_tool: Vec<u32>,
    sides: Vec<Option<bool>>,
}

/// One pass over all tets: the side of every untouched tet, the straddling tets,
/// and the untouched tets with three or more vertices on the tool. A chunk (or
/// run of `region::BOX_SUB` tets) whose cached vertex box the tool puts wholly
/// on one side takes that side without reading its tets: every vertex of it
/// has that sign.
pub(super) fn assign_sides(p: &Partition, tool: &dyn Classifier, signs: &[i8]) -> Sides {
    const SUB: usize = region::VOLUME_CHUNK;
    const _: () =
        assert!(crate::mesh::CHUNK.is_multiple_of(SUB) && region::BOX_SUB.is_multiple_of(64));
    let n = p.mesh.tets.len();
    // Per volume chunk, the sign the tool gives each of its sub-chunks' boxes.
    let boxes: Vec<_> = p.volumes.boxes().take(n.div_ceil(SUB)).collect();
    let known: Vec<[Option<Sign>; region::SUBS]> = boxes
        .par_iter()
        .map(|b| match b {
            None => [None; region::SUBS],
            Some(b) => match tool.box_sign(&b.all) {
                Some(s) => [Some(s); region::SUBS],
                None => b.sub.map(|x| tool.box_sign(&x)),
            },
        })
        .collect();
    let parts: Vec<ChunkSides> = (0..n.div_ceil(crate::mesh::CHUNK))
        .into_par_iter()
        .map(|ci| {
            let start = ci * crate::mesh::CHUNK;
            let end = (start + crate::mesh::CHUNK).min(n);
            chunk_sides(&p.mesh, tool, signs, start..end, &known)
        })
        .collect();
    let mut out = Sides {
        inside: TetBits(Vec::with_capacity(n.div_ceil(64))),
        straddling: Vec::new(),
        on_tool: Vec::new(),
        chunk_sides: Vec::with_capacity(n.div_ceil(SUB)),
    };
    for c in parts {
        out.inside.0.extend(c.words);
        out.straddling.extend(c.straddling);
        out.on_tool.extend(c.on_tool);
        out.chunk_sides.extend(c.sides);
    }
    out
}

/// [`assign_sides`] for the tets `range` (a whole chunk of `mesh::CHUNK`).
fn chunk_sides(
    mesh: &TetMesh,
    tool: &dyn Classifier,
    signs: &[i8],
    range: std::ops::Range<usize>,
    known: &[[Option<Sign>; region::SUBS]],
) -> ChunkSides {
    const SUB: usize = region::VOLUME_CHUNK;
    let base = range.start;
    let len = range.len();
    let mut c = ChunkSides {
        words: vec![0u64; len.div_ceil(64)],
        straddling: Vec::new(),
        on_tool: Vec::new(),
        sides: Vec::with_capacity(len.div_ceil(SUB)),
    };
    let set = |words: &mut [u64], i: usize| words[i / 64] |= 1 << (i % 64);
    for j in 0..len.div_ceil(SUB) {
        let (mut inside, mut cut) = (0usize, false);
        let sub_len = SUB.min(len - j * SUB);
        for r in 0..sub_len.div_ceil(region::BOX_SUB) {
            let run = j * SUB + r * region::BOX_SUB..(j * SUB + (r + 1) * region::BOX_SUB).min(len);
            match known.get((base + j * SUB) / SUB).and_then(|k| k[r]) {
                Some(Sign::Negative) => {
                    // A run of 128 tets is two whole words, or the chunk's tail.
                    for i in run.clone() {
                        set(&mut c.words, i);
                    }
                    inside += run.len();
                    continue;
                }
                Some(_) => continue,
                None => {}
            }
            for i in run {
                let t = base + i;
                let s = mesh.tets[t].map(|v| signs[v as usize]);
                match tet_side(mesh, t, &s, tool) {
                    None => {
                        c.straddling.push(t as u32);
                        cut = true;
                        continue; // its children are decided later
                    }
                    Some(side) if side < 0 => {
                        set(&mut c.words, i);
                        inside += 1;
                    }
                    Some(_) => {}
                }
                if s.iter().filter(|&&x| x == 0).count() >= 3 {
                    c.on_tool.push(t as u32);
                }
            }
        }
        c.sides
            .push((!cut && (inside == 0 || inside == sub_len)).then_some(inside > 0));
    }
    c
}

/// Side of tet `t` with vertex signs `s`: `None` when it straddles, else −1
/// inside or +1 outside (the sign of its nonzero vertices, or the tool's
/// verdict on its centroid when all four lie on the tool).
#[inline]
pub(super) fn tet_side(mesh: &TetMesh, t: usize, s: &[i8; 4], tool: &dyn Classifier) -> Option<i8> {
    let (lo, hi) = (
        s[0].min(s[1]).min(s[2]).min(s[3]),
        s[0].max(s[1]).max(s[2]).max(s[3]),
    );
    if lo < 0 && hi > 0 {
        return None;
    }
    if lo < 0 || hi > 0 {
        return Some(if lo < 0 { -1 } else { 1 });
    }
    let p = mesh.tet_points(t);
    let c = [0, 1, 2].map(|a| (p[0][a] + p[1][a] + p[2][a] + p[3][a]) * 0.25);
    Some(if tool.side_of_flat(c) == Sign::Positive {
        1
    } else {
        -1
    })
}

/// Edges with ends strictly on opposite sides, as sorted `(low id, high id)`.
pub(super) fn crossed_edges(mesh: &TetMesh, signs: &[i8], straddling: &[u32]) -> Vec<(u32, u32)> {
    let mut e: Vec<u64> = straddling
        .par_iter()
        .flat_map_iter(|&t| {
            let tet = mesh.tets[t as usize];
            TET_EDGES.iter().filter_map(move |ends| {
                let (a, b) = (tet[ends[0]], tet[ends[1]]);
                (signs[a as usize] * signs[b as usize] < 0)
                    .then_some((a.min(b) as u64) << 32 | a.max(b) as u64)
            })
        })
        .collect();
    e.par_sort_unstable();
    e.dedup();
    e.into_iter()
        .map(|k| ((k >> 32) as u32, k as u32))
        .collect()
}

/// The crossing parameter of each edge, from its low-id end, computed once.
pub(super) fn crossings(mesh: &TetMesh, tool: &dyn Classifier, edges: &[(u32, u32)]) -> Vec<f64> {
    edges
        .par_iter()
        .map(|&(a, b)| tool.crossing(mesh.positions[a as usize], mesh.positions[b as usize]))
        .collect()
}

/// Node snapping: the ends within `snap` (a fraction of the edge) of their
/// edge's crossing that the tool lets go on it, sorted and unique.
pub(super) fn snap_candidates(
    mesh: &TetMesh,
    tool: &dyn Classifier,
    edges: &[(u32, u32)],
    ts: &[f64],
    snap: f64,
) -> Vec<u32> {
    let mut to_snap: Vec<u32> = edges
        .par_iter()
        .zip(ts)
        .filter_map(|(&(a, b), &t)| {
            if (t <= 0.0 || t < snap) && tool.may_snap(mesh.positions[a as usize]) {
                Some(a)
            } else if (t >= 1.0 || t > 1.0 - snap) && tool.may_snap(mesh.positions[b as usize]) {
                Some(b)
            } else {
                None
            }
        })
        .collect();
    to_snap.par_sort_unstable();
    to_snap.dedup();
    to_snap
}

/// The candidate vertices whose snap would take the cut of a straddling tet
/// around them beyond the tool's tolerance: every tet tests all subsets of its
/// candidate vertices, and one that fails vetoes all of them, so whatever
/// subset each tet keeps, it passed. Sorted and unique.
pub(super) fn vetoed_snaps(
    mesh: &TetMesh,
    tool: &dyn Classifier,
    straddling: &[u32],
    to_snap: &[u32],
) -> Vec<u32> {
    if !tool.may_break_on_snap() || to_snap.is_empty() {
        return Vec::new();
    }
    let mut cand = vec![false; mesh.positions.len()];
    for &v in to_snap {
        cand[v as usize] = true;
    }
    let mut vetoed: Vec<u32> = straddling
        .par_iter()
        .flat_map_iter(|&t| {
            let tet = mesh.tets[t as usize];
            let picks = (0..4)
                .filter(|&i| cand[tet[i] as usize])
                .fold(0u8, |m, i| m | 1 << i);
            let bad = picks != 0 && tool.snap_breaks(tet, &mesh.tet_points(t as usize), picks);
            (0..4)
                .filter(move |&i| bad && picks >> i & 1 == 1)
                .map(move |i| tet[i])
        })
        .collect();
    vetoed.par_sort_unstable();
    vetoed.dedup();
    vetoed
}

impl Cut {
    /// Puts the vertices `to_snap` on the tool: tets that no longer straddle
    /// take their side from the snapped signs (an untouched tet's nonzero
    /// vertices share one sign, so two untouched tets can only disagree across a
    /// face that was already on the tool), and edges no longer crossed leave
    /// the table. Snapping only removes crossings, so nothing is rescanned.
    pub(super) fn snap(&mut self, mesh: &TetMesh, tool: &dyn Classifier, mut to_snap: Vec<u32>) {
        if to_snap.is_empty() {
            return;
        }
        to_snap.par_sort_unstable();
        to_snap.dedup();
        for &v in &to_snap {
            self.signs[v as usize] = 0;
        }
        self.snapped += to_snap.len();
        let s = &self.signs;
        let sides = &mut self.sides;
        sides.straddling.retain(|&t| {
            let tet = mesh.tets[t as usize];
            let sg = tet.map(|v| s[v as usize]);
            let Some(side) = tet_side(mesh, t as usize, &sg, tool) else {
                return true;
            };
            if side < 0 {
                sides.inside.set(t as usize);
            }
            if sg.iter().filter(|&&x| x == 0).count() >= 3 {
                sides.on_tool.push(t);
            }
            false
        });
        // Tets that stopped straddling joined `on_tool` out of order.
        sides.on_tool.sort_unstable();
        let keep: Vec<bool> = self
            .edges
            .iter()
            .map(|&(a, b)| s[a as usize] * s[b as usize] < 0)
            .collect();
        let mut k = keep.iter();
        self.ts.retain(|_| *k.next().expect("one flag per edge"));
        let mut k = keep.iter();
        self.edges.retain(|_| *k.next().expect("one flag per edge"));
    }

    /// The children of every straddling tet from the case table, in order, with
    /// their sides (not yet checked for positivity).
    pub(super) fn subdivide(&self, mesh: &TetMesh) -> Children {
        let (signs, edges) = (&self.signs, &self.edges);
        let straddling = &self.sides.straddling;
        let base_v = mesh.positions.len() as u32;
        let new_points: Vec<P3> = edges
            .par_iter()
            .zip(&self.ts)
            .map(|(&(a, b), &t)| lerp(mesh.positions[a as usize], mesh.positions[b as usize], t))
            .collect();
        let counts: Vec<u32> = straddling
            .par_iter()
            .map(|&t| {
                cut_table::CUT_TABLE[case_index(&mesh.tets[t as usize], signs)]
                    .iter()
                    .map(|(_, p)| p.tet_count() as u32)
                    .sum()
            })
            .collect();
        let mut offsets = Vec::with_capacity(counts.len() + 1);
        offsets.push(0u32);
        for c in &counts {
            offsets.push(offsets.last().expect("non-empty") + c);
        }
        let tets: Vec<([u32; 4], i8)> = straddling
            .par_iter()
            .flat_map_iter(|&t| {
                let tet = mesh.tets[t as usize];
                let mut ids = [0u32; 10];
                ids[..4].copy_from_slice(&tet);
                for (e, ends) in TET_EDGES.iter().enumerate() {
                    let (a, b) = (tet[ends[0]], tet[ends[1]]);
                    if signs[a as usize] * signs[b as usize] < 0 {
                        let i = edges
                            .binary_search(&(a.min(b), a.max(b)))
                            .expect("crossed edge is in the table");
                        ids[4 + e] = base_v + i as u32;
                    }
                }
                let mut out = [([0u32; 4], 0i8); 6];
                let mut n = 0;
                for &(side, piece) in cut_table::CUT_TABLE[case_index(&tet, signs)] {
                    piece.emit(&ids, &mut |c| {
                        out[n] = (c, side);
                        n += 1;
                    });
                }
                out.into_iter().take(n)
            })
            .collect();
        Children {
            new_points,
            tets,
            offsets,
        }
    }

    /// The straddling tets with a child that is not positive by the exact
    /// predicate, and those with a positive child flatter than `flat_rel` ×
    /// its longest edge cubed (volume; 0 tests none).
    pub(super) fn non_positive(
        &self,
        mesh: &TetMesh,
        kids: &Children,
        flat_rel: f64,
    ) -> (Vec<u32>, Vec<u32>) {
        let base_v = mesh.positions.len() as u32;
        let point = |v: u32| -> P3 {
            if v < base_v {
                mesh.positions[v as usize]
            } else {
                kids.new_points[(v - base_v) as usize]
            }
        };
        let straddling = &self.sides.straddling;
        // 0: fine, 1: flat, 2: not positive.
        let worst: Vec<u8> = (0..straddling.len())
            .into_par_iter()
            .map(|i| {
                kids.tets[kids.offsets[i] as usize..kids.offsets[i + 1] as usize]
                    .iter()
                    .map(|(c, _)| {
                        let p = c.map(point);
                        if orient(p[0], p[1], p[2], p[3]) != Sign::Positive {
                            2
                        } else if flat_rel > 0.0 {
                            let l = super::longest_edge2(&p).sqrt();
                            let v = crate::geom::tet_volume(p[0], p[1], p[2], p[3]);
                            u8::from(v <= flat_rel * l * l * l)
                        } else {
                            0
                        }
                    })
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let pick = |w: u8| -> Vec<u32> {
            (0..straddling.len())
                .filter(|&i| worst[i] == w)
                .map(|i| straddling[i])
                .collect()
        };
        (pick(2), pick(1))
    }

    /// For each tet in `bad`, the end nearest its crossing on its most lopsided
    /// crossed edge: snapping it removes the thinnest child.
    pub(super) fn repair_snaps(&self, mesh: &TetMesh, bad: &[u32]) -> Vec<u32> {
        bad.iter()
            .filter_map(|&t| {
                let tet = mesh.tets[t as usize];
                TET_EDGES
                    .iter()
                    .filter_map(|e| {
                        let (a, b) = (tet[e[0]], tet[e[1]]);
                        let key = (a.min(b), a.max(b));
                        let t = self.ts[self.edges.binary_search(&key).ok()?];
                        Some(if t < 0.5 {
                            (t, key.0)
                        } else {
                            (1.0 - t, key.1)
                        })
                    })
                    .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))
                    .map(|(_, v)| v)
            })
            .collect()
    }
}

/// The steps of a cut up to its children (see the module docs), timed into
/// `laps`; `fault` is the test-only hook that fails after a chosen step.
pub(super) fn plan_cut(
    p: &Partition,
    tool: &dyn Classifier,
    bit: u64,
    fault: Option<Step>,
    laps: &mut super::Timer,
) -> Result<(Cut, Children), PartitionError> {
    let mesh = &p.mesh;
    let mut cut = crossed(p, tool, bit, fault, laps)?;
    let snap = p.tolerances.snap_fraction;
    let mut to_snap = snap_candidates(mesh, tool, &cut.edges, &cut.ts, snap);
    let vetoed = vetoed_snaps(mesh, tool, &cut.sides.straddling, &to_snap);
    to_snap.retain(|v| vetoed.binary_search(v).is_err());
    cut.snaps_declined = vetoed.len();
    cut.snap(mesh, tool, to_snap);
    fault_after(fault, Step::Snap)?;
    let kids = resolve(&mut cut, mesh, tool)?;
    laps.lap("subdivide");
    fault_after(fault, Step::Subdivide)?;
    Ok((cut, kids))
}

/// The cut before snapping: signs, sides, crossed edges and their crossings.
fn crossed(
    p: &Partition,
    tool: &dyn Classifier,
    bit: u64,
    fault: Option<Step>,
    laps: &mut super::Timer,
) -> Result<Cut, PartitionError> {
    let mesh = &p.mesh;
    let signs = classify(p, tool);
    laps.lap("classify");
    fault_after(fault, Step::Classify)?;
    let sides = assign_sides(p, tool, &signs);
    laps.lap("assign");
    fault_after(fault, Step::Assign)?;
    let edges = crossed_edges(mesh, &signs, &sides.straddling);
    let ts = crossings(mesh, tool, &edges);
    laps.lap("crossings");
    fault_after(fault, Step::Crossings)?;
    Ok(Cut {
        bit,
        signs,
        sides,
        edges,
        ts,
        snapped: 0,
        snaps_declined: 0,
        repair_rounds: 0,
    })
}

/// The cut's children without node snapping and without the positivity check:
/// enough to measure where its facets lie (`bias`), at about half the cost of
/// [`plan_cut`]. Its laps are not kept (the caller times it as a whole).
pub(super) fn plan_facets(
    p: &Partition,
    tool: &dyn Classifier,
    bit: u64,
) -> Result<(Cut, Children), PartitionError> {
    let cut = crossed(p, tool, bit, None, &mut super::Timer::new())?;
    let kids = cut.subdivide(&p.mesh);
    Ok((cut, kids))
}

/// Subdivides, and while some child is not positive snaps the vertex that
/// makes it so and subdivides again (these snaps are not vetoed: those
/// crossings lie within rounding of their vertex). Fails after
/// [`MAX_REPAIR_ROUNDS`] rounds.
pub(super) fn resolve(
    cut: &mut Cut,
    mesh: &TetMesh,
    tool: &dyn Classifier,
) -> Result<Children, PartitionError> {
    loop {
        let kids = cut.subdivide(mesh);
        let (bad, flat) = cut.non_positive(mesh, &kids, tool.flat_child_rel());
        // Flat children are snapped away for a few rounds, then kept (they
        // are positive); children that are not positive must go.
        let flat_rounds = cut.repair_rounds < MAX_FLAT_REPAIR_ROUNDS;
        if bad.is_empty() && (flat.is_empty() || !flat_rounds) {
            return Ok(kids);
        }
        cut.repair_rounds += 1;
        if cut.repair_rounds > MAX_REPAIR_ROUNDS {
            return Err(PartitionError::Unresolvable {
                tets: bad,
                rounds: cut.repair_rounds,
            });
        }
        let mut bad = bad;
        if flat_rounds {
            bad.extend(flat);
            bad.sort_unstable();
        }
        let to_snap = cut.repair_snaps(mesh, &bad);
        cut.snap(mesh, tool, to_snap);
    }
}
