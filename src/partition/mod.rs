//! Global partitioning: the region tree (location codes per tet), the
//! partitioners, interface extraction and volumes.
//!
//! Invariants kept (DESIGN.md 1–5): after every operation the mesh is a
//! conforming complex of positive tets; volumes are conserved; each side decision
//! is one exact value per vertex shared by every tet around it; results are
//! bit-identical for any thread count (fixed chunking, order-preserving collects,
//! ids assigned from sorted keys).
#![forbid(unsafe_code)]

pub mod cut;
#[rustfmt::skip]
pub mod cut_table;
pub mod cut_table_gen;
pub mod edge_table;
pub mod interface;
pub mod refine;
pub mod region;
pub mod report;
pub mod shape;
pub mod tool;

use crate::geom::predicates::{orient, Sign};
use crate::geom::{lerp, Aabb, Tolerances, P3};
use crate::mesh::adjacency::{face_key, NONE};
use crate::mesh::{quality, Adjacency, TetMesh, TET_EDGES, TET_FACES};

use rayon::prelude::*;
pub use refine::RefineStats;
use serde::Serialize;
pub use shape::Shape;
use std::time::Instant;
use thiserror::Error;
pub use tool::{Classifier, PlaneClassifier, ShapeClassifier, Tool};

/// Most operations one plan may hold (one bit each in a `u64` code).
pub const MAX_OPS: usize = 64;

/// Errors of partitioning.
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum PartitionError {
    /// The tool's parameters are unusable.
    #[error("tool {tool}: {msg}")]
    BadTool {
        /// The tool as given.
        tool: String,
        /// What is wrong and what is expected.
        msg: String,
    },
    /// The plan is full.
    #[error("a plan holds at most {MAX_OPS} operations; remove one before adding another")]
    TooManyOps,
    /// The input mesh is not a valid complex.
    #[error("the mesh is not a valid tetrahedral complex: {0}")]
    InvalidMesh(String),
    /// The subdivision could not produce positive tets (an internal invariant).
    #[error("could not subdivide tets {tets:?} into positive tets after {rounds} snapping rounds")]
    Unresolvable {
        /// Parent tets.
        tets: Vec<u32>,
        /// Rounds tried.
        rounds: usize,
    },
}

/// Figures of one operation.
#[derive(Clone, Debug, Default, Serialize)]
pub struct OpStats {
    /// Tets that straddled the tool and were subdivided.
    pub tets_split: usize,
    /// Tets created (children of the split tets).
    pub tets_created: usize,
    /// Vertices created on crossed edges.
    pub vertices_created: usize,
    /// Vertices snapped onto the tool (crossings within `snap_fraction` of them).
    pub vertices_snapped: usize,
    /// Snaps declined because they would have taken a shape's cut beyond
    /// `max_deviation` (always 0 for planes).
    pub snaps_declined: usize,
    /// Rounds of extra snapping needed to keep every child positive.
    pub repair_rounds: usize,
    /// Created tets with quality below `Tolerances::degenerate_quality`.
    pub degenerate_created: usize,
    /// `degenerate_created / tets_created` (0 when none created).
    pub degenerate_share: f64,
    /// Split tets that were already degenerate before the cut.
    pub degenerate_parents: usize,
    /// Degenerate created tets whose parent was not degenerate, as a share of the
    /// tets created from non-degenerate parents: what the cut itself caused.
    pub degenerate_share_new: f64,
    /// Smallest dihedral angle among created tets (degrees; 0 when none).
    pub min_dihedral_created_deg: f64,
    /// Smallest quality among created tets.
    pub min_quality_created: f64,
    /// Volume inside the tool after the operation.
    pub inside_volume: f64,
    /// Area of the cut surface (faces between the two sides of this operation).
    pub cut_area: f64,
    /// Whether the tool left every tet on one side.
    pub misses_mesh: bool,
    /// What `misses_mesh` means for this operation (empty when the tool cuts).
    pub note: String,
    /// Refinement before a shape cut (all zero for planes).
    pub refine: RefineStats,
    /// Milliseconds per step.
    pub timings_ms: Vec<(String, f64)>,
}

/// One applied operation.
#[derive(Clone, Debug, Serialize)]
pub struct OpRecord {
    /// The tool.
    pub tool: Tool,
    /// Its figures.
    pub stats: OpStats,
}

/// A partitioned mesh: the snapshot that jobs produce and the renderer draws.
#[derive(Debug)]
pub struct Partition {
    /// The current (subdivided) mesh.
    pub mesh: TetMesh,
    /// Its face adjacency, kept up to date by every operation.
    pub adjacency: Adjacency,
    /// Location code per tet: bit k = 1 when inside tool k.
    pub codes: Vec<u64>,
    /// Index of the input tet each tet descends from.
    pub origin: Vec<u32>,
    /// Interface candidates: packed `tet * 4 + face` of every boundary face and of
    /// both sides of every face between different codes, sorted.
    pub candidates: Vec<u32>,
    /// Applied operations in order (bit k = operation k).
    pub ops: Vec<OpRecord>,
    /// Volume of the input mesh.
    pub original_volume: f64,
    /// Tets of the input mesh.
    pub original_tets: usize,
    /// Tolerances used by operations.
    pub tolerances: Tolerances,
    /// Cached volume per chunk of tets, for the operations' figures.
    volumes: region::ChunkVolumes,
    /// Index of `candidates` by region pair, built on first use per snapshot.
    index: std::sync::OnceLock<interface::CandidateIndex>,
    /// An upper bound on every edge's squared length. Subdivision keeps it: a
    /// child lies in its parent, whose longest edge is its diameter.
    edge2_bound: f64,
    /// Bounding box of each full chunk of [`VERTEX_CHUNK`] vertices (vertices
    /// never move, so a box never goes stale; new chunks are added as vertices
    /// are appended).
    vertex_boxes: Vec<Aabb>,
}

/// Vertices per chunk of `Partition::vertex_boxes`.
const VERTEX_CHUNK: usize = 1024;

/// The squared length of the longest edge of any tet, inflated by a relative
/// 1e-6 in length so that rounding in later subdivisions stays below it.
fn edge2_bound(mesh: &TetMesh) -> f64 {
    let l2 = crate::mesh::chunk_ranges(mesh.tets.len())
        .map(|r| {
            r.map(|t| longest_edge2(&mesh.tet_points(t)))
                .fold(0.0, f64::max)
        })
        .reduce(|| 0.0, f64::max);
    l2 * (1.0 + 1e-6) * (1.0 + 1e-6)
}

/// Squared length of a tet's longest edge.
#[inline]
fn longest_edge2(p: &[P3; 4]) -> f64 {
    TET_EDGES
        .iter()
        .map(|e| {
            let d = crate::geom::sub(p[e[0]], p[e[1]]);
            crate::geom::dot(d, d)
        })
        .fold(0.0, f64::max)
}

/// Copies a vector keeping room for growth, so that the next operation on the
/// copy appends without reallocating (and copying) the whole array.
fn clone_with_headroom<T: Clone>(v: &Vec<T>) -> Vec<T> {
    let mut out = Vec::with_capacity(v.capacity().max(v.len() + v.len() / 8 + 1024));
    out.extend_from_slice(v);
    out
}

/// Makes room for `extra` more items, growing by at least an eighth so repeated
/// operations reallocate rarely without doubling the memory held.
fn grow<T>(v: &mut Vec<T>, extra: usize) {
    if v.capacity() - v.len() < extra {
        v.reserve_exact(extra.max(v.len() / 8));
    }
}

impl Clone for Partition {
    fn clone(&self) -> Partition {
        Partition {
            mesh: TetMesh {
                positions: clone_with_headroom(&self.mesh.positions),
                tets: clone_with_headroom(&self.mesh.tets),
                materials: clone_with_headroom(&self.mesh.materials),
            },
            adjacency: Adjacency {
                neighbours: clone_with_headroom(&self.adjacency.neighbours),
            },
            codes: clone_with_headroom(&self.codes),
            origin: clone_with_headroom(&self.origin),
            candidates: self.candidates.clone(),
            ops: self.ops.clone(),
            original_volume: self.original_volume,
            original_tets: self.original_tets,
            tolerances: self.tolerances,
            volumes: self.volumes.clone(),
            edge2_bound: self.edge2_bound,
            vertex_boxes: self.vertex_boxes.clone(),
            index: self.index.clone(),
        }
    }
}

impl Partition {
    /// Wraps a mesh as a partition with no operations. Fails when the mesh has
    /// faces shared by more than two tets.
    pub fn new(mesh: TetMesh, tolerances: Tolerances) -> Result<Partition, PartitionError> {
        let (adjacency, bad) = Adjacency::build(&mesh);
        if !bad.is_empty() {
            return Err(PartitionError::InvalidMesh(format!(
                "{} triangle(s) shared by more than two tets, first {:?}",
                bad.len(),
                bad[0].vertices
            )));
        }
        let candidates = adjacency.boundary_faces();
        let n = mesh.tets.len();
        let original_volume = mesh.volume();
        let volumes = region::ChunkVolumes::of(&mesh);
        let edge2_bound = edge2_bound(&mesh);
        let vertex_boxes = mesh
            .positions
            .par_chunks_exact(VERTEX_CHUNK)
            .map(Aabb::from_points)
            .collect();
        let mut codes = Vec::with_capacity(n + n / 8);
        codes.resize(n, 0);
        let mut origin = Vec::with_capacity(n + n / 8);
        origin.extend(0..n as u32);
        let mut mesh = mesh;
        grow(&mut mesh.tets, n / 8);
        grow(&mut mesh.materials, n / 8);
        let nv = mesh.positions.len();
        grow(&mut mesh.positions, nv / 8);
        let mut adjacency = adjacency;
        grow(&mut adjacency.neighbours, n / 8);
        Ok(Partition {
            codes,
            origin,
            candidates,
            ops: Vec::new(),
            original_volume,
            original_tets: n,
            tolerances,
            adjacency,
            mesh,
            volumes,
            edge2_bound,
            vertex_boxes,
            index: std::sync::OnceLock::new(),
        })
    }

    /// Applies one tool: classify, snap, subdivide, assign sides, update adjacency
    /// and candidates. On error the partition is unchanged.
    pub fn apply(&mut self, tool: &Tool) -> Result<&OpStats, PartitionError> {
        if self.ops.len() >= MAX_OPS {
            return Err(PartitionError::TooManyOps);
        }
        tool.check()?;
        let diag = self.mesh.bounds().diagonal();
        let stats = match tool {
            Tool::Plane { point, normal } => {
                let c = PlaneClassifier::new(*point, *normal, diag);
                self.apply_classifier(&c)?
            }
            _ => {
                let shape = tool.shape().expect("every tool but the plane is a shape");
                self.apply_shape(&*shape, diag)?
            }
        };
        self.ops.push(OpRecord {
            tool: tool.clone(),
            stats,
        });
        Ok(&self.ops.last().expect("just pushed").stats)
    }

    /// A shape: refine until every tet is cut at most once and has a unique side
    /// within tolerance (see `refine`), then the single-crossing cut with the
    /// shape's vertex signs and exact crossings. If the cut fails the mesh stays
    /// refined, which changes no region or volume.
    fn apply_shape(&mut self, shape: &dyn Shape, diag: f64) -> Result<OpStats, PartitionError> {
        let t = Instant::now();
        let refine = refine::refine(self, shape, diag);
        let refine_ms = t.elapsed().as_secs_f64() * 1e3;
        let c = ShapeClassifier {
            shape,
            // Snapping within half the tolerance, and never beyond it (see
            // `Classifier::snap_breaks`).
            max_deviation: 0.5 * self.tolerances.max_deviation(diag),
            tolerance: self.tolerances.max_deviation(diag),
        };
        let mut st = self.apply_classifier(&c)?;
        st.refine = refine;
        st.timings_ms.insert(0, ("refine".into(), refine_ms));
        for (name, ms) in st.timings_ms.iter_mut() {
            if name == "partition" || name == "total" {
                *ms += refine_ms;
            }
        }
        Ok(st)
    }

    /// Adds the boxes of the full vertex chunks appended since the last call.
    fn refresh_vertex_boxes(&mut self) {
        let positions = &self.mesh.positions;
        let full = positions.len() / VERTEX_CHUNK;
        let have = self.vertex_boxes.len().min(full);
        let fresh: Vec<Aabb> = positions[have * VERTEX_CHUNK..full * VERTEX_CHUNK]
            .par_chunks(VERTEX_CHUNK)
            .map(Aabb::from_points)
            .collect();
        self.vertex_boxes.truncate(have);
        self.vertex_boxes.extend(fresh);
    }

    /// The core shared by every tool with at most one crossing per edge.
    pub fn apply_classifier(&mut self, tool: &dyn Classifier) -> Result<OpStats, PartitionError> {
        let bit = 1u64 << self.ops.len();
        self.index = std::sync::OnceLock::new();
        let t_all = Instant::now();
        let mut timer = Timer::new();
        // 1. One exact value per vertex, shared by every tet around it. A chunk
        //    of vertices whose box lies wholly on one side takes that sign.
        self.refresh_vertex_boxes();
        let positions = &self.mesh.positions;
        let boxes = &self.vertex_boxes;
        let mut signs = vec![0i8; positions.len()];
        signs
            .par_chunks_mut(VERTEX_CHUNK)
            .zip(positions.par_chunks(VERTEX_CHUNK))
            .enumerate()
            .for_each(
                |(c, (s, p))| match boxes.get(c).and_then(|b| tool.box_sign(b)) {
                    Some(b) => s.fill(b.as_i8()),
                    None => {
                        for (x, &q) in s.iter_mut().zip(p) {
                            *x = tool.sign(q).as_i8();
                        }
                    }
                },
            );
        timer.lap("classify");
        // 2. One pass over all tets: the side of every untouched tet, the straddling
        //    tets, and the untouched tets with three or more vertices on the tool.
        //    Snapping below keeps these sides: an untouched tet's nonzero vertices
        //    share one sign, so two untouched tets can only disagree across a face
        //    that was already on the tool.
        let (mut straddling, mut on_tool_tets, chunk_sides) = self.assign_sides(tool, bit, &signs);
        timer.lap("assign");
        let mesh = &self.mesh;
        let mut edges = crossed_edges(mesh, &signs, &straddling);
        let mut ts: Vec<f64> = edges
            .par_iter()
            .map(|&(a, b)| tool.crossing(mesh.positions[a as usize], mesh.positions[b as usize]))
            .collect();
        timer.lap("crossings");
        // 2. Node snapping: a crossing within `snap` of an end puts that end on the tool.
        let snap = self.tolerances.snap_fraction;
        let mut to_snap: Vec<u32> = edges
            .par_iter()
            .zip(&ts)
            .filter_map(|(&(a, b), &t)| {
                if (t <= 0.0 || t < snap) && tool.may_snap(mesh.positions[a as usize]) {
                    Some(a)
                } else if (t >= 1.0 || t > 1.0 - snap) && tool.may_snap(mesh.positions[b as usize])
                {
                    Some(b)
                } else {
                    None
                }
            })
            .collect();
        // A snap that would take the cut of a straddling tet around the vertex
        // beyond the tool's tolerance is declined: every tet tests all subsets
        // of its candidate vertices, and one that fails vetoes all of them, so
        // whatever subset each tet keeps, it passed. (Snaps added below to
        // keep children positive are not vetoed: those crossings lie within
        // rounding of their vertex.)
        to_snap.par_sort_unstable();
        to_snap.dedup();
        let vetoed = if !tool.may_break_on_snap() || to_snap.is_empty() {
            Vec::new()
        } else {
            let mut cand = vec![false; mesh.positions.len()];
            for &v in &to_snap {
                cand[v as usize] = true;
            }
            let mut vetoed: Vec<u32> = straddling
                .par_iter()
                .flat_map_iter(|&t| {
                    let tet = mesh.tets[t as usize];
                    let picks = (0..4)
                        .filter(|&i| cand[tet[i] as usize])
                        .fold(0u8, |m, i| m | 1 << i);
                    let bad =
                        picks != 0 && tool.snap_breaks(tet, &mesh.tet_points(t as usize), picks);
                    (0..4)
                        .filter(move |&i| bad && picks >> i & 1 == 1)
                        .map(move |i| tet[i])
                })
                .collect();
            vetoed.par_sort_unstable();
            vetoed.dedup();
            vetoed
        };
        to_snap.retain(|v| vetoed.binary_search(v).is_err());
        let snaps_declined = vetoed.len();
        let mut snapped = 0usize;
        let mut rounds = 0usize;
        let base_v = mesh.positions.len() as u32;
        let (new_points, children, offsets) = loop {
            if !to_snap.is_empty() {
                to_snap.par_sort_unstable();
                to_snap.dedup();
                for &v in &to_snap {
                    signs[v as usize] = 0;
                }
                snapped += to_snap.len();
                // Snapping only removes crossings: filter instead of rescanning.
                let s = &signs;
                // Tets that no longer straddle take their side from the snapped signs.
                let codes = &mut self.codes;
                straddling.retain(|&t| {
                    let tet = &mesh.tets[t as usize];
                    if straddles(tet, s) {
                        return true;
                    }
                    let side = untouched_side(mesh, t as usize, s, tool);
                    if side < 0 {
                        codes[t as usize] |= bit;
                    }
                    if tet.iter().filter(|&&v| s[v as usize] == 0).count() >= 3 {
                        on_tool_tets.push(t);
                    }
                    false
                });
                let keep: Vec<bool> = edges
                    .iter()
                    .map(|&(a, b)| s[a as usize] * s[b as usize] < 0)
                    .collect();
                let mut i = 0;
                ts.retain(|_| {
                    i += 1;
                    keep[i - 1]
                });
                let mut i = 0;
                edges.retain(|_| {
                    i += 1;
                    keep[i - 1]
                });
            }
            let new_points: Vec<P3> = edges
                .par_iter()
                .zip(&ts)
                .map(|(&(a, b), &t)| {
                    lerp(mesh.positions[a as usize], mesh.positions[b as usize], t)
                })
                .collect();
            let point = |v: u32| -> P3 {
                if v < base_v {
                    mesh.positions[v as usize]
                } else {
                    new_points[(v - base_v) as usize]
                }
            };
            // 3. Children of each straddling tet in order, flat, with their side.
            let counts: Vec<u32> = straddling
                .par_iter()
                .map(|&t| {
                    cut_table::CUT_TABLE[case_index(&mesh.tets[t as usize], &signs)]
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
            let children: Vec<([u32; 4], i8)> = straddling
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
                    for &(side, piece) in cut_table::CUT_TABLE[case_index(&tet, &signs)] {
                        piece.emit(&ids, &mut |c| {
                            out[n] = (c, side);
                            n += 1;
                        });
                    }
                    out.into_iter().take(n)
                })
                .collect();
            // Every child must be positive by exact predicate; otherwise snap more.
            let bad: Vec<u32> = (0..straddling.len())
                .into_par_iter()
                .filter(|&i| {
                    children[offsets[i] as usize..offsets[i + 1] as usize]
                        .iter()
                        .any(|(c, _)| {
                            orient(point(c[0]), point(c[1]), point(c[2]), point(c[3]))
                                != Sign::Positive
                        })
                })
                .map(|i| straddling[i])
                .collect();
            if bad.is_empty() {
                break (new_points, children, offsets);
            }
            rounds += 1;
            if rounds > 16 {
                return Err(PartitionError::Unresolvable { tets: bad, rounds });
            }
            // Snap the end nearest its crossing on each bad tet's most lopsided edge.
            to_snap = bad
                .iter()
                .filter_map(|&t| {
                    let tet = mesh.tets[t as usize];
                    TET_EDGES
                        .iter()
                        .filter_map(|e| {
                            let (a, b) = (tet[e[0]], tet[e[1]]);
                            let key = (a.min(b), a.max(b));
                            let t = ts[edges.binary_search(&key).ok()?];
                            Some(if t < 0.5 {
                                (t, key.0)
                            } else {
                                (1.0 - t, key.1)
                            })
                        })
                        .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))
                        .map(|(_, v)| v)
                })
                .collect();
        };
        timer.lap("subdivide");
        let n_old = self.mesh.tets.len();
        // 5. Children: the first replaces its parent, the rest are appended.
        let vertices_created = new_points.len();
        grow(&mut self.mesh.positions, new_points.len());
        self.mesh.positions.extend_from_slice(&new_points);
        let extra = children.len() - straddling.len();
        grow(&mut self.mesh.tets, extra);
        grow(&mut self.mesh.materials, extra);
        grow(&mut self.codes, extra);
        grow(&mut self.origin, extra);
        grow(&mut self.adjacency.neighbours, extra);
        let mut old_adj: Vec<[u32; 4]> = Vec::with_capacity(straddling.len());
        let mut old_tets: Vec<[u32; 4]> = Vec::with_capacity(straddling.len());
        let mut created: Vec<u32> = Vec::with_capacity(children.len());
        for (i, &parent) in straddling.iter().enumerate() {
            let p = parent as usize;
            self.volumes.touch(parent);
            old_adj.push(self.adjacency.neighbours[p]);
            old_tets.push(self.mesh.tets[p]);
            let code = self.codes[p] & !bit;
            let (mat, org) = (self.mesh.materials[p], self.origin[p]);
            for (j, &(tet, side)) in children[offsets[i] as usize..offsets[i + 1] as usize]
                .iter()
                .enumerate()
            {
                let c = code | if side < 0 { bit } else { 0 };
                if j == 0 {
                    self.mesh.tets[p] = tet;
                    self.codes[p] = c;
                    created.push(parent);
                } else {
                    created.push(self.mesh.tets.len() as u32);
                    self.mesh.tets.push(tet);
                    self.mesh.materials.push(mat);
                    self.codes.push(c);
                    self.origin.push(org);
                    self.adjacency.neighbours.push([NONE; 4]);
                }
            }
        }
        self.volumes.touch_from(n_old, self.mesh.tets.len());
        timer.lap("write");
        // 6. Adjacency among children and to untouched neighbours.
        self.relink(
            &SplitParents {
                parents: &straddling,
                old_adj: &old_adj,
                old_tets: &old_tets,
                created: &created,
                offsets: &offsets,
            },
            base_v,
            &edges,
        );
        timer.lap("adjacency");
        // 7. Interface candidates.
        let changed = self.update_candidates(&signs, &straddling, &created, &on_tool_tets, n_old);
        timer.lap("candidates");
        let partition_ms = t_all.elapsed().as_secs_f64() * 1e3;
        // 8. Figures (not part of the partition proper; timed separately).
        // Parents that were already degenerate (real meshes carry slivers): their
        // children are counted apart, so the figure measures what cutting created.
        let dq = self.tolerances.degenerate_quality;
        // One pass per parent: its own quality, then its children's.
        let cq = (0..straddling.len())
            .into_par_iter()
            .map(|i| {
                let pq = quality::tet_quality(old_tets[i].map(|v| self.mesh.positions[v as usize]));
                let bad = pq < dq;
                let kids = &created[offsets[i] as usize..offsets[i + 1] as usize];
                let mut acc = ChildQuality {
                    bad_parents: bad as usize,
                    from_good: if bad { 0 } else { kids.len() },
                    ..ChildQuality::NONE
                };
                for &t in kids {
                    let p = self.mesh.tet_points(t as usize);
                    let q = quality::tet_quality(p);
                    acc.min_q = acc.min_q.min(q);
                    acc.min_c = acc.min_c.min(quality::min_normal_cosine(p));
                    if q < dq {
                        acc.degenerate += 1;
                        acc.degenerate_from_good += !bad as usize;
                    }
                }
                acc
            })
            .reduce(|| ChildQuality::NONE, ChildQuality::merge);
        let (min_q, min_d, degenerate, from_good) = (
            cq.min_q,
            quality::dihedral_of_cosine(cq.min_c),
            cq.degenerate,
            cq.degenerate_from_good,
        );
        let (degenerate_parents, from_good_parents) = (cq.bad_parents, cq.from_good);
        let none = created.is_empty();
        let (inside_volume, inside_tets) =
            self.volumes
                .inside((&self.mesh, &self.codes), bit, &chunk_sides);
        let cut_area = interface::cut_area_among(self, bit, &changed);
        timer.lap("figures");
        let mut timings = timer.laps;
        timings.push(("partition".into(), partition_ms));
        timings.push(("total".into(), t_all.elapsed().as_secs_f64() * 1e3));
        Ok(OpStats {
            tets_split: straddling.len(),
            tets_created: created.len(),
            vertices_created,
            vertices_snapped: snapped,
            snaps_declined,
            repair_rounds: rounds,
            degenerate_created: degenerate,
            degenerate_parents,
            degenerate_share_new: if from_good_parents == 0 {
                0.0
            } else {
                from_good as f64 / from_good_parents as f64
            },
            degenerate_share: if created.is_empty() {
                0.0
            } else {
                degenerate as f64 / created.len() as f64
            },
            min_dihedral_created_deg: if none { 0.0 } else { min_d },
            min_quality_created: if none { 0.0 } else { min_q },
            inside_volume,
            cut_area,
            misses_mesh: inside_tets == 0 || inside_tets == self.mesh.tets.len(),
            note: if inside_tets == 0 {
                "tool misses the mesh: no tet is inside it, the inside region is empty".into()
            } else if inside_tets == self.mesh.tets.len() {
                "the mesh lies wholly inside the tool: the outside region is empty".into()
            } else {
                String::new()
            },
            refine: RefineStats::default(),
            timings_ms: timings,
        })
    }

    /// Sets bit `bit` of every untouched tet inside the tool. Returns the straddling
    /// tets and the untouched tets with at least three vertices on the tool, both in
    /// increasing order, and for each chunk of the volume cache whether its tets
    /// all lie outside (`Some(false)`), all inside (`Some(true)`) or neither.
    /// A chunk (or run of `region::BOX_SUB` tets) whose cached vertex box the
    /// tool puts wholly on one side takes that side without reading its tets:
    /// every vertex of it has that sign.
    #[allow(clippy::type_complexity)]
    fn assign_sides(
        &mut self,
        tool: &dyn Classifier,
        bit: u64,
        signs: &[i8],
    ) -> (Vec<u32>, Vec<u32>, Vec<Option<bool>>) {
        const SUB: usize = region::VOLUME_CHUNK;
        const _: () = assert!(crate::mesh::CHUNK % SUB == 0);
        let mesh = &self.mesh;
        // Per chunk, the sign the tool gives each of its sub-chunks' boxes.
        let known: Vec<[Option<Sign>; region::SUBS]> = self
            .volumes
            .boxes()
            .take(self.codes.len().div_ceil(SUB))
            .collect::<Vec<_>>()
            .par_iter()
            .map(|b| match b {
                None => [None; region::SUBS],
                Some(b) => match tool.box_sign(&b.all) {
                    Some(s) => [Some(s); region::SUBS],
                    None => b.sub.map(|x| tool.box_sign(&x)),
                },
            })
            .collect();
        let parts: Vec<(Vec<u32>, Vec<u32>, Vec<Option<bool>>)> = self
            .codes
            .par_chunks_mut(crate::mesh::CHUNK)
            .enumerate()
            .map(|(ci, codes)| {
                let mut on_tool = Vec::new();
                let mut straddling = Vec::new();
                // Per volume chunk: tets inside, and whether one straddles.
                let mut inside = vec![(0usize, false); codes.len().div_ceil(SUB)];
                let base = ci * crate::mesh::CHUNK;
                for (j, sub) in codes.chunks_mut(SUB).enumerate() {
                    let kn = known.get(base / SUB + j).copied();
                    for (r, run) in sub.chunks_mut(region::BOX_SUB).enumerate() {
                        match kn.and_then(|k| k[r]) {
                            Some(Sign::Negative) => {
                                run.iter_mut().for_each(|c| *c |= bit);
                                inside[j].0 += run.len();
                                continue;
                            }
                            Some(_) => continue,
                            None => {}
                        }
                        for (k, code) in run.iter_mut().enumerate() {
                            let i = j * SUB + r * region::BOX_SUB + k;
                            let t = base + i;
                            let v = mesh.tets[t];
                            let s = [
                                signs[v[0] as usize],
                                signs[v[1] as usize],
                                signs[v[2] as usize],
                                signs[v[3] as usize],
                            ];
                            let (lo, hi) = (
                                s[0].min(s[1]).min(s[2]).min(s[3]),
                                s[0].max(s[1]).max(s[2]).max(s[3]),
                            );
                            let side = if lo < 0 && hi > 0 {
                                straddling.push(t as u32);
                                inside[i / SUB].1 = true;
                                continue; // its children are written later
                            } else if lo < 0 {
                                -1
                            } else if hi > 0 {
                                1
                            } else {
                                let p = mesh.tet_points(t);
                                let c = [0, 1, 2]
                                    .map(|a| (p[0][a] + p[1][a] + p[2][a] + p[3][a]) * 0.25);
                                if tool.side_of_flat(c) == Sign::Positive {
                                    1
                                } else {
                                    -1
                                }
                            };
                            if side < 0 {
                                *code |= bit;
                                inside[i / SUB].0 += 1;
                            }
                            if s.iter().filter(|&&x| x == 0).count() >= 3 {
                                on_tool.push(t as u32);
                            }
                        }
                    }
                }
                let sides = inside
                    .iter()
                    .enumerate()
                    .map(|(j, &(k, cut))| {
                        let len = SUB.min(codes.len() - j * SUB);
                        (!cut && (k == 0 || k == len)).then_some(k > 0)
                    })
                    .collect();
                (straddling, on_tool, sides)
            })
            .collect();
        let mut straddling = Vec::new();
        let mut on_tool = Vec::new();
        let mut sides = Vec::with_capacity(self.codes.len().div_ceil(SUB));
        for (a, b, c) in parts {
            straddling.extend(a);
            on_tool.extend(b);
            sides.extend(c);
        }
        (straddling, on_tool, sides)
    }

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
                        .then(|| straddling.binary_search(&(x / 4)).ok())
                        .flatten()
                });
                let mut done = [[false; 4]; 6];
                for (ci, (keys, class)) in mfaces.iter().enumerate() {
                    for f in 0..4 {
                        if done[ci][f] {
                            continue;
                        }
                        let key = keys[f];
                        let me = mine[ci] * 4 + f as u32;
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
                                rows[ci][f] = mine[cj] * 4 + g as u32;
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
                                let nf = (x % 4) as u8;
                                let theirs = &faces[range(j)];
                                let hit = theirs.iter().enumerate().find_map(|(cj, (k, c))| {
                                    (0..4).find(|&g| c[g] == nf && k[g] == key).map(|g| (cj, g))
                                });
                                if let Some((cj, g)) = hit {
                                    rows[ci][f] = created[offsets[j] as usize + cj] * 4 + g as u32;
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
                nb[(x / 4) as usize][(x % 4) as usize] = c;
            }
        }
    }

    /// Replaces the candidates of the split tets by those of their children and
    /// of the faces on the tool; returns the candidates so added (sorted), which
    /// hold every face whose two tets the operation put on different sides.
    fn update_candidates(
        &mut self,
        signs: &[i8],
        straddling: &[u32],
        created: &[u32],
        on_tool_tets: &[u32],
        n_old: usize,
    ) -> Vec<u32> {
        let mesh = &self.mesh;
        let adj = &self.adjacency;
        let codes = &self.codes;
        let differs = |t: usize, f: usize| -> Option<u32> {
            let x = adj.neighbours[t][f];
            (x == NONE || codes[(x / 4) as usize] != codes[t]).then_some(x)
        };
        let kept = faces_not_of(&self.candidates, straddling, n_old);
        // Faces of children, and the same faces seen from their neighbours.
        let push_face = |v: &mut Vec<u32>, t: usize, f: usize| {
            if let Some(x) = differs(t, f) {
                v.push((t * 4 + f) as u32);
                if x != NONE {
                    v.push(x);
                }
            }
        };
        let from_children: Vec<u32> = created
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

    /// The index of the candidate list by region pair (built on first use).
    pub fn candidate_index(&self) -> &interface::CandidateIndex {
        self.index
            .get_or_init(|| interface::CandidateIndex::build(self))
    }

    /// Checks the partition's own bookkeeping (array lengths, adjacency links,
    /// candidates list) on top of `mesh::validate`.
    pub fn sanity_check(&self) -> Result<(), String> {
        let n = self.mesh.tets.len();
        if self.codes.len() != n || self.origin.len() != n || self.mesh.materials.len() != n {
            return Err("per-tet arrays have different lengths".into());
        }
        self.adjacency.sanity_check(&self.mesh)?;
        self.volumes.check(&self.mesh)?;
        for (c, b) in self.vertex_boxes.iter().enumerate() {
            let pts = self
                .mesh
                .positions
                .get(c * VERTEX_CHUNK..(c + 1) * VERTEX_CHUNK);
            if pts.map(Aabb::from_points) != Some(*b) {
                return Err(format!("vertex chunk {c}: kept box is stale"));
            }
        }
        let l2 = edge2_bound(&self.mesh) / ((1.0 + 1e-6) * (1.0 + 1e-6));
        if l2 > self.edge2_bound {
            return Err(format!(
                "an edge is longer than the kept bound: {l2} > {} (squared)",
                self.edge2_bound
            ));
        }
        let expect = interface::all_candidates(self);
        if expect != self.candidates {
            return Err(format!(
                "candidate list is stale: {} kept, {} expected",
                self.candidates.len(),
                expect.len()
            ));
        }
        if let Some(i) = self.index.get() {
            if *i != interface::CandidateIndex::build(self) {
                return Err("candidate index is stale".into());
            }
        }
        Ok(())
    }
}

/// The sorted packed faces `faces` (`tet * 4 + face`) whose tet is not in the
/// sorted list `tets` (all below `n`): a merge walk per fixed chunk, no search per face.
fn faces_not_of(faces: &[u32], tets: &[u32], n: usize) -> Vec<u32> {
    let parts: Vec<Vec<u32>> = faces
        .par_chunks(crate::mesh::CHUNK)
        .map(|chunk| {
            let mut out = Vec::with_capacity(chunk.len());
            let mut k = tets.partition_point(|&t| t < chunk[0] / 4);
            for &c in chunk {
                let t = c / 4;
                while k < tets.len() && tets[k] < t {
                    k += 1;
                }
                if (t as usize) >= n || k == tets.len() || tets[k] != t {
                    out.push(c);
                }
            }
            out
        })
        .collect();
    parts.concat()
}

/// The union of two sorted lists without duplicates, each sorted and unique.
fn merge_sorted_unique(a: &[u32], b: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let (x, y) = (a[i], b[j]);
        out.push(x.min(y));
        i += (x <= y) as usize;
        j += (y <= x) as usize;
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

/// Case index of a tet from its vertices' signs.
#[inline]
pub fn case_index(tet: &[u32; 4], signs: &[i8]) -> usize {
    let mut c = 0usize;
    let mut p = 1usize;
    for &v in tet {
        c += (signs[v as usize] + 1) as usize * p;
        p *= 3;
    }
    c
}

/// The tets one step split, for [`Partition::relink`]: the parents in
/// increasing order with their adjacency rows and vertices from before the
/// split, and their children (`created[offsets[i]..offsets[i + 1]]` are
/// parent `i`'s, at most six, the first in the parent's own slot).
#[derive(Clone, Copy)]
pub(crate) struct SplitParents<'a> {
    pub parents: &'a [u32],
    pub old_adj: &'a [[u32; 4]],
    pub old_tets: &'a [[u32; 4]],
    pub created: &'a [u32],
    pub offsets: &'a [u32],
}

/// Adjacency rows of a split tet's children (at most six), and up to four back
/// links `(untouched neighbour face, child face)` with their count.
type ParentLinks = ([[u32; 4]; 6], [(u32, u32); 4], usize);

/// Side (+1 outside, −1 inside) of a tet that does not straddle: the sign of its
/// nonzero vertices, or the tool's verdict on its centroid when all lie on the tool.
fn untouched_side(mesh: &TetMesh, t: usize, signs: &[i8], tool: &dyn Classifier) -> i8 {
    let v = mesh.tets[t];
    if let Some(&s) = v.iter().map(|&x| &signs[x as usize]).find(|&&s| s != 0) {
        return s;
    }
    let p = mesh.tet_points(t);
    let c = [0, 1, 2].map(|a| (p[0][a] + p[1][a] + p[2][a] + p[3][a]) * 0.25);
    if tool.side_of_flat(c) == Sign::Positive {
        1
    } else {
        -1
    }
}

/// Whether a tet has vertices strictly on both sides.
#[inline]
fn straddles(tet: &[u32; 4], signs: &[i8]) -> bool {
    let s = tet.map(|v| signs[v as usize]);
    s.iter().any(|&x| x < 0) && s.iter().any(|&x| x > 0)
}

/// Quality figures of the children of split tets, merged over parents (minima
/// and counts: the same for any split of the work).
#[derive(Clone, Copy)]
struct ChildQuality {
    min_q: f64,
    /// Smallest normal cosine (the smallest dihedral angle is taken of it).
    min_c: f64,
    /// Degenerate children, and those of them whose parent was not degenerate.
    degenerate: usize,
    degenerate_from_good: usize,
    /// Degenerate parents, and the children of the other parents.
    bad_parents: usize,
    from_good: usize,
}

impl ChildQuality {
    const NONE: ChildQuality = ChildQuality {
        min_q: f64::INFINITY,
        min_c: f64::INFINITY,
        degenerate: 0,
        degenerate_from_good: 0,
        bad_parents: 0,
        from_good: 0,
    };

    fn merge(self, o: ChildQuality) -> ChildQuality {
        ChildQuality {
            min_q: self.min_q.min(o.min_q),
            min_c: self.min_c.min(o.min_c),
            degenerate: self.degenerate + o.degenerate,
            degenerate_from_good: self.degenerate_from_good + o.degenerate_from_good,
            bad_parents: self.bad_parents + o.bad_parents,
            from_good: self.from_good + o.from_good,
        }
    }
}

/// Wall-clock laps of an operation's steps.
struct Timer {
    t: Instant,
    laps: Vec<(String, f64)>,
}

impl Timer {
    fn new() -> Timer {
        Timer {
            t: Instant::now(),
            laps: Vec::new(),
        }
    }
    fn lap(&mut self, name: &str) {
        self.laps
            .push((name.to_string(), self.t.elapsed().as_secs_f64() * 1e3));
        self.t = Instant::now();
    }
}

/// Edges with ends strictly on opposite sides, as sorted `(low id, high id)`.
fn crossed_edges(mesh: &TetMesh, signs: &[i8], straddling: &[u32]) -> Vec<(u32, u32)> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A Morton-ordered box mesh of 83k tets.
    fn test_mesh() -> TetMesh {
        let mut m = crate::mesh::grid::box_mesh([24, 24, 24], [0.0; 3], [24.0; 3]);
        crate::mesh::order::reorder(&mut m);
        m
    }

    /// Shapes large and smaller than a tet (refined), a plane, and a shape again.
    fn test_tools() -> [Tool; 5] {
        [
            Tool::Sphere {
                center: [12.3, 11.8, 12.1],
                radius: 7.7,
            },
            Tool::Sphere {
                center: [5.3, 6.1, 5.7],
                radius: 0.45,
            },
            Tool::Plane {
                point: [12.0, 11.0, 13.0],
                normal: [0.3, 1.0, 0.2],
            },
            Tool::Cylinder {
                a: [3.1, 4.2, 2.5],
                b: [20.3, 18.7, 21.1],
                radius: 3.3,
            },
            Tool::Sphere {
                center: [12.3, 11.8, 12.1],
                radius: 7.7,
            },
        ]
    }

    /// The chunk boxes only skip work: a partition that forgets its tet chunk
    /// boxes before every operation (so refinement, the side pass and the
    /// inside volume read every tet) ends with the same mesh, codes and figures.
    #[test]
    fn chunk_box_skips_change_no_result() {
        let mut a = Partition::new(test_mesh(), Tolerances::default()).unwrap();
        let mut b = a.clone();
        let mut sub_only = 0;
        for t in &test_tools() {
            if let Some(s) = t.shape() {
                let c = ShapeClassifier {
                    shape: &*s,
                    max_deviation: 0.0,
                    tolerance: 0.0,
                };
                sub_only += a
                    .volumes
                    .boxes()
                    .flatten()
                    .filter(|x| c.box_sign(&x.all).is_none())
                    .map(|x| x.sub.iter().filter(|y| c.box_sign(y).is_some()).count())
                    .sum::<usize>();
            }
            let mut sa = a.apply(t).unwrap().clone();
            b.volumes.touch_from(0, b.mesh.tets.len());
            let mut sb = b.apply(t).unwrap().clone();
            sa.timings_ms.clear();
            sb.timings_ms.clear();
            assert_eq!(format!("{sa:?}"), format!("{sb:?}"), "{t:?}");
        }
        assert!(sub_only > 0, "no sub-chunk box decided a side on its own");
        assert_eq!(a.mesh.tets, b.mesh.tets);
        assert_eq!(a.mesh.positions, b.mesh.positions);
        assert_eq!(a.codes, b.codes);
        assert_eq!(a.candidates, b.candidates);
        a.sanity_check().unwrap();
    }

    /// The cut area summed over the faces an operation changed is the one over
    /// all candidates, to the bit.
    #[test]
    fn cut_area_of_changed_faces_is_the_one_of_all_candidates() {
        let mut p = Partition::new(test_mesh(), Tolerances::default()).unwrap();
        for (k, t) in test_tools().iter().enumerate() {
            let a = p.apply(t).unwrap().cut_area;
            assert!(a > 0.0, "{t:?}");
            assert_eq!(
                a.to_bits(),
                interface::cut_area(&p, 1 << k).to_bits(),
                "{t:?}"
            );
        }
    }

    #[test]
    fn candidate_list_helpers_match_filter_and_sort() {
        let faces: Vec<u32> = (0..40_000u32).filter(|c| c % 3 != 1).collect();
        let tets: Vec<u32> = (0..10_000u32)
            .filter(|t| t % 7 == 2 || *t > 9_990)
            .collect();
        let expect: Vec<u32> = faces
            .iter()
            .copied()
            .filter(|c| tets.binary_search(&(c / 4)).is_err())
            .collect();
        assert_eq!(faces_not_of(&faces, &tets, 10_000), expect);
        let b: Vec<u32> = (0..50_000u32).filter(|c| c % 5 == 0).collect();
        let mut all = [expect.clone(), b.clone()].concat();
        all.sort_unstable();
        all.dedup();
        assert_eq!(merge_sorted_unique(&expect, &b), all);
        assert_eq!(merge_sorted_unique(&[], &b), b);
    }
}
