//! The tetrahedral mesh: positions, tets, materials, face adjacency, boundary.
//!
//! Invariants kept here: after [`TetMesh::from_parts`] every tet is positively
//! oriented by the exact predicate (negative ones are flipped, flat ones are an
//! error), every index is in range and no vertex is unused.
#![forbid(unsafe_code)]

pub mod adjacency;
pub mod grid;
pub mod io;
pub mod order;
pub mod phantom;
pub mod quality;
pub mod validate;

use crate::geom::predicates::{self, Sign};
use crate::geom::{Aabb, P3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use adjacency::Adjacency;

/// Index of a vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct VertexId(pub u32);

/// Index of a tet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct TetId(pub u32);

/// Local vertex indices of the face opposite each vertex, ordered so that the face
/// normal (right-hand rule) points out of a positive tet.
pub const TET_FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// Local vertex pairs of the six edges of a tet.
pub const TET_EDGES: [[usize; 2]; 6] = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]];

/// Largest number of tets a mesh may hold: adjacency packs `tet * 4 + face` in a u32.
pub const MAX_TETS: usize = (u32::MAX as usize) / 4 - 1;

/// A tetrahedral mesh in structure-of-arrays form.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TetMesh {
    /// Vertex positions (millimetres for the bundled data).
    pub positions: Vec<P3>,
    /// Vertex indices of each tet, positively oriented.
    pub tets: Vec<[u32; 4]>,
    /// Material id of each tet (e.g. 1 parenchyma, 2 tumour).
    pub materials: Vec<u32>,
}

/// Errors found while assembling a mesh from raw arrays.
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum MeshError {
    /// A tet names a vertex that does not exist.
    #[error("tet {tet} refers to vertex {vertex}, but the mesh has {count} vertices (indices 0..{count})")]
    IndexOutOfRange {
        /// Tet index.
        tet: usize,
        /// Offending vertex index.
        vertex: u64,
        /// Number of vertices.
        count: usize,
    },
    /// A tet uses the same vertex twice.
    #[error("tet {tet} uses vertex {vertex} twice; a tet needs four distinct vertices")]
    RepeatedVertex {
        /// Tet index.
        tet: usize,
        /// Repeated vertex.
        vertex: u32,
    },
    /// A coordinate is NaN, infinite or too large for exact predicates.
    #[error("vertex {vertex} has coordinate {value} on axis {axis}; expected a finite number below 1e100 in magnitude")]
    BadCoordinate {
        /// Vertex index.
        vertex: usize,
        /// Axis 0..3.
        axis: usize,
        /// Offending value.
        value: f64,
    },
    /// Tets with exactly zero volume.
    #[error("{} tet(s) are exactly flat (zero volume by exact predicate), first: {}; flat tets cannot be oriented — remove or repair them", .tets.len(), fmt_list(.tets))]
    FlatTets {
        /// Indices of the flat tets (in input order).
        tets: Vec<usize>,
    },
    /// Array lengths disagree.
    #[error("{what}: expected {expected} entries, found {found}")]
    LengthMismatch {
        /// What disagrees.
        what: &'static str,
        /// Expected count.
        expected: usize,
        /// Found count.
        found: usize,
    },
    /// More tets than the packed adjacency can address.
    #[error("mesh has {0} tets; at most {MAX_TETS} are supported")]
    TooLarge(usize),
    /// No tets at all.
    #[error("the mesh has no tets")]
    Empty,
}

/// Formats the first few items of a list for an error message.
pub fn fmt_list<T: std::fmt::Display>(items: &[T]) -> String {
    let mut s: Vec<String> = items.iter().take(8).map(|x| x.to_string()).collect();
    if items.len() > 8 {
        s.push(format!("… ({} more)", items.len() - 8));
    }
    s.join(", ")
}

/// What [`TetMesh::from_parts`] repaired or noticed.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LoadReport {
    /// Tets that were negatively oriented and had two vertices swapped.
    pub flipped: usize,
    /// Vertices no tet used, dropped (indices in the input numbering; first 64).
    pub unused_vertices: Vec<usize>,
    /// How many vertices were unused in all.
    pub unused_count: usize,
    /// Pairs of distinct vertices at identical coordinates (input numbering; first 64).
    pub duplicate_vertices: Vec<(usize, usize)>,
}

impl TetMesh {
    /// Assembles a mesh from raw arrays, checking indices and coordinates, orienting
    /// every tet positively by exact predicate, and dropping unused vertices.
    pub fn from_parts(
        positions: Vec<P3>,
        tets: Vec<[u64; 4]>,
        materials: Vec<u32>,
    ) -> Result<(TetMesh, LoadReport), MeshError> {
        if tets.is_empty() {
            return Err(MeshError::Empty);
        }
        if tets.len() > MAX_TETS {
            return Err(MeshError::TooLarge(tets.len()));
        }
        if materials.len() != tets.len() {
            return Err(MeshError::LengthMismatch {
                what: "materials per tet",
                expected: tets.len(),
                found: materials.len(),
            });
        }
        for (i, p) in positions.iter().enumerate() {
            for (axis, &value) in p.iter().enumerate() {
                if !predicates::valid_coord(value) {
                    return Err(MeshError::BadCoordinate {
                        vertex: i,
                        axis,
                        value,
                    });
                }
            }
        }
        let n = positions.len();
        let mut out: Vec<[u32; 4]> = Vec::with_capacity(tets.len());
        for (t, tet) in tets.iter().enumerate() {
            let mut v = [0u32; 4];
            for k in 0..4 {
                if tet[k] >= n as u64 {
                    return Err(MeshError::IndexOutOfRange {
                        tet: t,
                        vertex: tet[k],
                        count: n,
                    });
                }
                v[k] = tet[k] as u32;
            }
            for a in 0..4 {
                for b in a + 1..4 {
                    if v[a] == v[b] {
                        return Err(MeshError::RepeatedVertex {
                            tet: t,
                            vertex: v[a],
                        });
                    }
                }
            }
            out.push(v);
        }
        // Orient in parallel; collect flat ones in input order.
        let signs: Vec<Sign> = out
            .par_iter()
            .map(|t| {
                predicates::orient(
                    positions[t[0] as usize],
                    positions[t[1] as usize],
                    positions[t[2] as usize],
                    positions[t[3] as usize],
                )
            })
            .collect();
        let flat: Vec<usize> = signs
            .iter()
            .enumerate()
            .filter(|(_, s)| **s == Sign::Zero)
            .map(|(i, _)| i)
            .collect();
        if !flat.is_empty() {
            return Err(MeshError::FlatTets { tets: flat });
        }
        let mut report = LoadReport::default();
        for (t, s) in out.iter_mut().zip(&signs) {
            if *s == Sign::Negative {
                t.swap(2, 3);
                report.flipped += 1;
            }
        }
        // Drop unused vertices.
        let mut used = vec![false; n];
        for t in &out {
            for &v in t {
                used[v as usize] = true;
            }
        }
        let mut remap = vec![u32::MAX; n];
        let mut kept = Vec::with_capacity(n);
        for (i, p) in positions.iter().enumerate() {
            if used[i] {
                remap[i] = kept.len() as u32;
                kept.push(*p);
            } else {
                report.unused_count += 1;
                if report.unused_vertices.len() < 64 {
                    report.unused_vertices.push(i);
                }
            }
        }
        if report.unused_count > 0 {
            tracing::warn!(
                "dropped {} unused vertices (first: {})",
                report.unused_count,
                fmt_list(&report.unused_vertices)
            );
            for t in &mut out {
                for v in t.iter_mut() {
                    *v = remap[*v as usize];
                }
            }
        }
        let mesh = TetMesh {
            positions: kept,
            tets: out,
            materials,
        };
        let dups = validate::duplicate_vertices(&mesh.positions);
        if !dups.is_empty() {
            // Report in the input numbering.
            let mut inv = vec![0usize; mesh.positions.len()];
            for (i, &r) in remap.iter().enumerate() {
                if r != u32::MAX {
                    inv[r as usize] = i;
                }
            }
            report.duplicate_vertices = dups
                .iter()
                .take(64)
                .map(|&(a, b)| (inv[a as usize], inv[b as usize]))
                .collect();
            tracing::warn!(
                "{} pair(s) of vertices share coordinates (first: {:?}); the mesh will not validate",
                dups.len(),
                &report.duplicate_vertices[..report.duplicate_vertices.len().min(4)]
            );
        }
        Ok((mesh, report))
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of tets.
    pub fn num_tets(&self) -> usize {
        self.tets.len()
    }

    /// The four corner positions of tet `t`.
    #[inline]
    pub fn tet_points(&self, t: usize) -> [P3; 4] {
        let v = self.tets[t];
        [
            self.positions[v[0] as usize],
            self.positions[v[1] as usize],
            self.positions[v[2] as usize],
            self.positions[v[3] as usize],
        ]
    }

    /// Signed volume of tet `t`.
    #[inline]
    pub fn tet_volume(&self, t: usize) -> f64 {
        let p = self.tet_points(t);
        crate::geom::tet_volume(p[0], p[1], p[2], p[3])
    }

    /// Total volume with a deterministic compensated sum (fixed chunking, so the
    /// result does not depend on the thread count).
    pub fn volume(&self) -> f64 {
        let parts: Vec<crate::geom::KahanSum> = chunk_ranges(self.tets.len())
            .map(|ids| {
                let mut s = crate::geom::KahanSum::default();
                for t in ids {
                    s.add(self.tet_volume(t));
                }
                s
            })
            .collect();
        let mut total = crate::geom::KahanSum::default();
        for p in parts {
            total.merge(p);
        }
        total.value()
    }

    /// Bounding box of the vertices.
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(&self.positions)
    }

    /// Vertex indices of face `f` of tet `t`, ordered outward.
    #[inline]
    pub fn face(&self, t: usize, f: usize) -> [u32; 3] {
        let v = self.tets[t];
        let l = TET_FACES[f];
        [v[l[0]], v[l[1]], v[l[2]]]
    }

    /// The vertices of half-face `h` (as [`TetMesh::face`]).
    #[inline]
    pub fn half_face(&self, h: adjacency::HalfFace) -> [u32; 3] {
        self.face(h.tet(), h.face())
    }

    /// Distinct material ids in increasing order with their tet counts.
    pub fn material_counts(&self) -> Vec<(u32, usize)> {
        let mut m = std::collections::BTreeMap::new();
        for &x in &self.materials {
            *m.entry(x).or_insert(0usize) += 1;
        }
        m.into_iter().collect()
    }
}

/// Chunk size for deterministic parallel reductions: partial results are formed
/// over fixed index ranges and combined in order, whatever the thread count.
pub const CHUNK: usize = 16 * 1024;

/// Fixed index ranges of [`CHUNK`] items covering `0..n`, as a parallel iterator
/// whose collected order is the range order.
pub fn chunk_ranges(n: usize) -> impl IndexedParallelIterator<Item = std::ops::Range<usize>> {
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(move |c| c * CHUNK..((c + 1) * CHUNK).min(n))
}
