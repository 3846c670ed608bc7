//! Global partitioning: the region tree (location codes per tet), the
//! partitioners, interface extraction and volumes.
//!
//! Invariants kept (DESIGN.md 1–5): after every operation the mesh is a
//! conforming complex of positive tets; volumes are conserved; each side decision
//! is one exact value per vertex shared by every tet around it; results are
//! bit-identical for any thread count (fixed chunking, order-preserving collects,
//! ids assigned from sorted keys).
#![forbid(unsafe_code)]

pub mod bias;
mod commit;
pub mod cut;
#[rustfmt::skip]
pub mod cut_table;
pub mod cut_table_gen;
pub mod edge_table;
mod figures;
pub mod interface;
pub mod refine;
pub mod region;
pub mod report;
pub mod shape;
mod steps;
pub mod stored;
pub mod surface;
pub mod surface_tool;
pub mod tool;
mod undo;

use crate::geom::{Aabb, Tolerances, P3};
use crate::mesh::adjacency::HalfFace;
use crate::mesh::{Adjacency, TetMesh, TET_EDGES};

pub use bias::BiasCorrection;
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
    /// Stored region codes do not fit the mesh or the operations
    /// ([`Partition::from_stored_codes`]).
    #[error("region codes: {0}")]
    BadCodes(String),
    /// The subdivision could not produce positive tets (an internal invariant).
    #[error("could not subdivide tets {tets:?} into positive tets after {rounds} snapping rounds")]
    Unresolvable {
        /// Parent tets.
        tets: Vec<u32>,
        /// Rounds tried.
        rounds: usize,
    },
    /// A test-only fault injected after a step (see [`Partition::apply_with_fault`]).
    #[error("injected fault after the {step:?} step (test hook)")]
    Injected {
        /// The step after which the operation failed.
        step: Step,
    },
}

/// The steps of an operation, in order, after which a test can inject a fault
/// ([`Partition::apply_with_fault`]). Commit follows the last and cannot fail.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[non_exhaustive]
pub enum Step {
    /// Refinement before a shape cut (writes the partition under an undo journal).
    Refine,
    /// One sign per vertex.
    Classify,
    /// The side of every untouched tet; the straddling tets.
    Assign,
    /// One crossing per crossed edge.
    Crossings,
    /// Node snapping.
    Snap,
    /// Children from the case table, all positive.
    Subdivide,
}

impl Step {
    /// Every step, in order.
    pub const ALL: [Step; 6] = [
        Step::Refine,
        Step::Classify,
        Step::Assign,
        Step::Crossings,
        Step::Snap,
        Step::Subdivide,
    ];
}

/// A tool whose cut can be planned on a grown copy of it (the volume-bias
/// correction, `bias`).
trait Growable: Sync {
    /// Signed value: negative inside, about the signed distance near the tool.
    fn value(&self, p: P3) -> f64;
    /// The tool grown by `d` along its normals (shrunk for `d < 0`).
    fn grown(&self, d: f64) -> Box<dyn Growable + '_>;
    /// The classifier, with `used` of the deviation tolerance already taken.
    fn classifier(&self, used: f64) -> Box<dyn Classifier + '_>;
}

/// An analytic shape (borrowed, or owned once grown).
struct GrowShape<'a> {
    shape: &'a dyn Shape,
    owned: Option<Box<dyn Shape>>,
    deviation: tool::ShapeDeviation,
}

impl GrowShape<'_> {
    fn get(&self) -> &dyn Shape {
        self.owned.as_deref().unwrap_or(self.shape)
    }
}

impl Growable for GrowShape<'_> {
    fn value(&self, p: P3) -> f64 {
        self.get().value(p)
    }
    fn grown(&self, d: f64) -> Box<dyn Growable + '_> {
        Box::new(GrowShape {
            shape: self.shape,
            owned: Some(self.get().offset(d)),
            deviation: self.deviation,
        })
    }
    fn classifier(&self, used: f64) -> Box<dyn Classifier + '_> {
        Box::new(ShapeClassifier {
            shape: self.get(),
            deviation: tool::ShapeDeviation {
                used,
                ..self.deviation
            },
        })
    }
}

/// A triangle surface with its deviation tolerance.
struct GrowSurface {
    tool: std::sync::Arc<surface::ToolSurface>,
    deviation: f64,
}

impl Growable for GrowSurface {
    fn value(&self, p: P3) -> f64 {
        self.tool.signed_distance(p)
    }
    fn grown(&self, d: f64) -> Box<dyn Growable + '_> {
        Box::new(GrowSurface {
            tool: std::sync::Arc::new(self.tool.offset(d)),
            deviation: self.deviation,
        })
    }
    fn classifier(&self, used: f64) -> Box<dyn Classifier + '_> {
        Box::new(surface::SurfaceClassifier {
            tool: &self.tool,
            deviation: (self.deviation - used).max(0.0),
        })
    }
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
    /// The offset that cancelled a shape cut's volume bias (`None` for planes,
    /// and for shapes that cut no facet).
    pub bias: Option<BiasCorrection>,
    /// The tool surface of a surface or grid cut (`None` for the others).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<surface::SurfaceStats>,
    /// Milliseconds per step.
    pub timings_ms: Vec<(String, f64)>,
}

/// One operation of a partition.
#[derive(Clone, Debug, Serialize)]
pub struct OpRecord {
    /// The tool applied; `None` for an operation whose sides were read from a
    /// file's region codes ([`Partition::from_stored_codes`]), which keeps no tool.
    pub tool: Option<Tool>,
    /// The operation's `--op` form (of the tool, or as the file gives it; empty
    /// when the file does not say).
    pub label: String,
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
    /// Interface candidates: the half-face of every boundary face and of
    /// both sides of every face between different codes, sorted.
    pub candidates: Vec<HalfFace>,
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

    /// Applies one tool: refine (shapes), classify, assign sides, cross, snap,
    /// subdivide — pure steps that return data (`steps.rs`) — then one commit
    /// that writes mesh, codes, adjacency, candidates and caches (`commit.rs`).
    /// On error the partition is bit-identical to before: nothing is written
    /// before the commit, and a shape's refinement, which must read its own
    /// rounds, writes under an undo journal that the error rolls back.
    pub fn apply(&mut self, tool: &Tool) -> Result<&OpStats, PartitionError> {
        self.apply_with_fault(tool, None)
    }

    /// [`Partition::apply`], failing after step `fault` when it is `Some`: the
    /// test-only hook that checks every step leaves nothing behind.
    #[doc(hidden)]
    pub fn apply_with_fault(
        &mut self,
        tool: &Tool,
        fault: Option<Step>,
    ) -> Result<&OpStats, PartitionError> {
        if self.ops.len() >= MAX_OPS {
            return Err(PartitionError::TooManyOps);
        }
        tool.check()?;
        let diag = self.mesh.bounds().diagonal();
        let stats = match tool {
            Tool::Plane { point, normal } => {
                let c = PlaneClassifier::new(*point, *normal, diag);
                self.cut(&c, fault)?
            }
            Tool::Sphere { .. } | Tool::Ellipsoid { .. } | Tool::Cylinder { .. } => {
                let shape = tool
                    .shape()
                    .expect("a sphere, ellipsoid or cylinder is a shape");
                let size = shape.deviation_scale(self.mesh.bounds().center());
                let refiner = refine::ShapeRefine(&*shape);
                let grow = GrowShape {
                    shape: &*shape,
                    owned: None,
                    deviation: tool::ShapeDeviation {
                        tolerances: self.tolerances,
                        diag,
                        used: 0.0,
                    },
                };
                self.apply_refined(&refiner, &grow, size, fault)?
            }
            Tool::Surface(_) | Tool::Grid(_) => {
                let surface = tool
                    .surface()
                    .expect("a surface or grid tool has a surface");
                let refiner = surface::SurfaceRefine { tool: &surface };
                let grow = GrowSurface {
                    deviation: surface.deviation(&self.tolerances, diag),
                    tool: surface.clone(),
                };
                let mut st =
                    self.apply_refined(&refiner, &grow, surface.deviation_scale(), fault)?;
                st.surface = Some(surface::SurfaceStats::of(&surface));
                st
            }
        };
        self.ops.push(OpRecord {
            tool: Some(tool.clone()),
            label: tool.cli_string(),
            stats,
        });
        Ok(&self.ops.last().expect("just pushed").stats)
    }

    /// A shape or surface: refine until every tet is cut at most once and has
    /// a unique side within tolerance (see `refine`), plan the single-crossing
    /// cut on the tool to measure its volume bias, then plan it again on the
    /// tool grown by the offset that cancels the bias (see `bias`) and commit
    /// that. The refinement is rolled back when anything after it fails.
    fn apply_refined(
        &mut self,
        refiner: &dyn refine::Refinable,
        tool: &dyn Growable,
        size: f64,
        fault: Option<Step>,
    ) -> Result<OpStats, PartitionError> {
        let diag = self.mesh.bounds().diagonal();
        let t = Instant::now();
        let mut undo = undo::Undo::begin(self);
        let refine = refine::refine(self, refiner, diag, &mut undo);
        let refine_ms = t.elapsed().as_secs_f64() * 1e3;
        let t_all = Instant::now();
        let mut laps = Timer::new();
        let planned = steps::fault_after(fault, Step::Refine)
            .and_then(|()| self.plan_unbiased(tool, size, fault, &mut laps));
        let (cut, kids, bias) = match planned {
            Ok(x) => x,
            Err(e) => {
                undo.roll_back(self);
                return Err(e);
            }
        };
        let mut st = self.finish(cut, kids, laps, t_all);
        st.bias = bias;
        st.refine = refine;
        st.timings_ms.insert(0, ("refine".into(), refine_ms));
        for (name, ms) in st.timings_ms.iter_mut() {
            if name == "partition" || name == "total" {
                *ms += refine_ms;
            }
        }
        Ok(st)
    }

    /// The cut planned on the tool grown by the offset that cancels the volume
    /// bias of the cut's facets on the tool itself (the cut on the tool, when
    /// the correction is off or there is nothing to cancel). `size` sets the
    /// probe offset. The "bias" lap times the measuring plan and the gap; the
    /// steps' laps are the kept plan's.
    fn plan_unbiased(
        &self,
        tool: &dyn Growable,
        size: f64,
        fault: Option<Step>,
        laps: &mut Timer,
    ) -> Result<(steps::Cut, steps::Children, Option<BiasCorrection>), PartitionError> {
        let bit = 1u64 << self.ops.len();
        let exact = tool.classifier(0.0);
        if !self.tolerances.cancel_volume_bias {
            let (cut, kids) = steps::plan_cut(self, &*exact, bit, fault, laps)?;
            return Ok((cut, kids, None));
        }
        // The facets of the cut on the tool itself (snapping only moves a few
        // vertices by less than the deviation, either way: left out here).
        let (cut, kids) = steps::plan_facets(self, &*exact, bit)?;
        let d = 1e-3 * size;
        let probe = tool.grown(d);
        let value = |x: P3| tool.value(x);
        let grown_value = |x: P3| probe.value(x);
        let bias = bias::correction(&self.mesh, &cut, &kids, &value, (&grown_value, d));
        drop((cut, kids, probe));
        laps.lap("bias");
        let Some(bias) = bias else {
            let (cut, kids) = steps::plan_cut(self, &*exact, bit, fault, laps)?;
            return Ok((cut, kids, None));
        };
        let grown = tool.grown(bias.offset);
        let c = grown.classifier(bias.offset.abs());
        let (cut, kids) = steps::plan_cut(self, &*c, bit, fault, laps)?;
        Ok((cut, kids, Some(bias)))
    }

    /// The single-crossing cut shared by every tool: the pure steps, then one
    /// commit, then the figures.
    pub(crate) fn cut(
        &mut self,
        tool: &dyn Classifier,
        fault: Option<Step>,
    ) -> Result<OpStats, PartitionError> {
        let bit = 1u64 << self.ops.len();
        let t_all = Instant::now();
        let mut laps = Timer::new();
        let (cut, kids) = steps::plan_cut(self, tool, bit, fault, &mut laps)?;
        Ok(self.finish(cut, kids, laps, t_all))
    }

    /// Commits a planned cut and takes its figures (infallible).
    fn finish(
        &mut self,
        cut: steps::Cut,
        kids: steps::Children,
        mut laps: Timer,
        t_all: Instant,
    ) -> OpStats {
        let done = commit::commit(self, &cut, kids, &mut laps);
        let partition_ms = t_all.elapsed().as_secs_f64() * 1e3;
        let mut st = figures::figures(self, &cut, &done);
        laps.lap("figures");
        st.timings_ms = laps.laps;
        st.timings_ms.push(("partition".into(), partition_ms));
        st.timings_ms
            .push(("total".into(), t_all.elapsed().as_secs_f64() * 1e3));
        st
    }

    /// Adds the boxes of the full vertex chunks appended since the last call.
    pub(crate) fn refresh_vertex_boxes(&mut self) {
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

    /// The index of the candidate list by region pair (built on first use).
    pub fn candidate_index(&self) -> &interface::CandidateIndex {
        self.index
            .get_or_init(|| interface::CandidateIndex::build(self))
    }

    /// A hash of the whole state, bit for bit: mesh, codes, origins, adjacency,
    /// candidates, the operations' tools, and the caches (volumes, vertex boxes,
    /// edge bound) that later operations read. Equal hashes before and after a
    /// failed operation show it left nothing behind. Deterministic across runs.
    pub fn state_hash(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for p in &self.mesh.positions {
            p.map(f64::to_bits).hash(&mut h);
        }
        self.mesh.tets.hash(&mut h);
        self.mesh.materials.hash(&mut h);
        self.codes.hash(&mut h);
        self.origin.hash(&mut h);
        self.adjacency.neighbours.hash(&mut h);
        self.candidates.hash(&mut h);
        for op in &self.ops {
            (format!("{:?}", op.tool), &op.label).hash(&mut h);
        }
        (self.original_volume.to_bits(), self.original_tets).hash(&mut h);
        self.edge2_bound.to_bits().hash(&mut h);
        for b in &self.vertex_boxes {
            (b.min.map(f64::to_bits), b.max.map(f64::to_bits)).hash(&mut h);
        }
        self.volumes.hash_into(&mut h);
        h.finish()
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
fn faces_not_of(faces: &[HalfFace], tets: &[u32], n: usize) -> Vec<HalfFace> {
    let parts: Vec<Vec<HalfFace>> = faces
        .par_chunks(crate::mesh::CHUNK)
        .map(|chunk| {
            let mut out = Vec::with_capacity(chunk.len());
            let mut k = tets.partition_point(|&t| (t as usize) < chunk[0].tet());
            for &c in chunk {
                let t = c.tet() as u32;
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
fn merge_sorted_unique(a: &[HalfFace], b: &[HalfFace]) -> Vec<HalfFace> {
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
    pub old_adj: &'a [[HalfFace; 4]],
    pub old_tets: &'a [[u32; 4]],
    pub created: &'a [u32],
    pub offsets: &'a [u32],
}

/// Adjacency rows of a split tet's children (at most six), and up to four back
/// links `(untouched neighbour face, child face)` with their count.
type ParentLinks = ([[HalfFace; 4]; 6], [(HalfFace, HalfFace); 4], usize);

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
                    deviation: tool::ShapeDeviation {
                        tolerances: Tolerances::default(),
                        diag: 1.0,
                        used: 0.0,
                    },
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
        let h = |c: u32| HalfFace::new((c / 4) as usize, (c % 4) as usize);
        let faces: Vec<HalfFace> = (0..40_000u32).filter(|c| c % 3 != 1).map(h).collect();
        let tets: Vec<u32> = (0..10_000u32)
            .filter(|t| t % 7 == 2 || *t > 9_990)
            .collect();
        let expect: Vec<HalfFace> = faces
            .iter()
            .copied()
            .filter(|c| tets.binary_search(&(c.tet() as u32)).is_err())
            .collect();
        assert_eq!(faces_not_of(&faces, &tets, 10_000), expect);
        let b: Vec<HalfFace> = (0..50_000u32).filter(|c| c % 5 == 0).map(h).collect();
        let mut all = [expect.clone(), b.clone()].concat();
        all.sort_unstable();
        all.dedup();
        assert_eq!(merge_sorted_unique(&expect, &b), all);
        assert_eq!(merge_sorted_unique(&[], &b), b);
    }
}
