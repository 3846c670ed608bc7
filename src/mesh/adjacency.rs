//! Face adjacency: for each tet face, the neighbouring tet face across it.
//!
//! Entries are [`HalfFace`]s (a tet and one of its four faces in one `u32`), so
//! updating a neighbour's back link needs no search. Built in parallel by sorting face keys; the result does not depend
//! on the thread count because keys are unique once paired with their face id.

use super::{TetMesh, TET_FACES};
use rayon::prelude::*;

/// One face of one tet: face `f` of tet `t` (the face opposite local vertex
/// `f`, see [`TET_FACES`]), packed as `4 t + f` in a `u32` (hence
/// `mesh::MAX_TETS`). Adjacency links and interface candidates name faces so;
/// sorting half-faces sorts by tet, then face.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(transparent)]
pub struct HalfFace(u32);

impl HalfFace {
    /// No face: the link of a face on the mesh boundary.
    pub const NONE: HalfFace = HalfFace(u32::MAX);

    /// Face `face` (0–3) of tet `tet`.
    #[inline]
    pub fn new(tet: usize, face: usize) -> HalfFace {
        debug_assert!(face < 4 && tet < super::MAX_TETS, "half-face {tet}/{face}");
        HalfFace((tet * 4 + face) as u32)
    }

    /// The tet.
    #[inline]
    pub fn tet(self) -> usize {
        (self.0 / 4) as usize
    }

    /// The local face (0–3).
    #[inline]
    pub fn face(self) -> usize {
        (self.0 % 4) as usize
    }

    /// The packed number `4 t + f` (for reports and files).
    #[inline]
    pub fn packed(self) -> u32 {
        self.0
    }

    /// Whether this is [`HalfFace::NONE`].
    #[inline]
    pub fn is_none(self) -> bool {
        self == HalfFace::NONE
    }
}

/// Marker for a face on the mesh boundary (the link across it).
pub const NONE: HalfFace = HalfFace::NONE;

/// Neighbour across each face: the half-face on the other side, or [`NONE`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Adjacency {
    /// Per tet, per local face (the face opposite local vertex `f`).
    pub neighbours: Vec<[HalfFace; 4]>,
}

/// A triangle shared by more than two tets (found while building adjacency).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NonManifoldFace {
    /// Sorted vertex ids of the triangle.
    pub vertices: [u32; 3],
    /// The tets that all contain it.
    pub tets: Vec<u32>,
}

/// Sorted vertex triple of a face: the key two tets share.
#[inline]
pub fn face_key(f: [u32; 3]) -> [u32; 3] {
    let mut k = f;
    if k[0] > k[1] {
        k.swap(0, 1);
    }
    if k[1] > k[2] {
        k.swap(1, 2);
    }
    if k[0] > k[1] {
        k.swap(0, 1);
    }
    k
}

impl Adjacency {
    /// Builds adjacency for the whole mesh. Faces shared by three or more tets are
    /// returned separately (and left unlinked); the mesh is then not a complex.
    pub fn build(mesh: &TetMesh) -> (Adjacency, Vec<NonManifoldFace>) {
        let n = mesh.tets.len();
        let mut keys: Vec<([u32; 3], HalfFace)> = (0..n * 4)
            .into_par_iter()
            .map(|id| {
                (
                    face_key(mesh.face(id / 4, id % 4)),
                    HalfFace::new(id / 4, id % 4),
                )
            })
            .collect();
        keys.par_sort_unstable();
        let mut neighbours = vec![[NONE; 4]; n];
        let mut bad = Vec::new();
        let mut i = 0;
        while i < keys.len() {
            let mut j = i + 1;
            while j < keys.len() && keys[j].0 == keys[i].0 {
                j += 1;
            }
            match j - i {
                1 => {}
                2 => {
                    let (a, b) = (keys[i].1, keys[i + 1].1);
                    neighbours[a.tet()][a.face()] = b;
                    neighbours[b.tet()][b.face()] = a;
                }
                _ => bad.push(NonManifoldFace {
                    vertices: keys[i].0,
                    tets: keys[i..j].iter().map(|k| k.1.tet() as u32).collect(),
                }),
            }
            i = j;
        }
        (Adjacency { neighbours }, bad)
    }

    /// Neighbour of face `f` of tet `t` as `(tet, face)`, or `None` on the boundary.
    #[inline]
    pub fn across(&self, t: usize, f: usize) -> Option<(usize, usize)> {
        let x = self.neighbours[t][f];
        (x != NONE).then_some((x.tet(), x.face()))
    }

    /// Boundary faces, in increasing order.
    pub fn boundary_faces(&self) -> Vec<HalfFace> {
        let parts: Vec<Vec<HalfFace>> = super::chunk_ranges(self.neighbours.len())
            .map(|r| {
                let mut v = Vec::new();
                for t in r {
                    for f in 0..4 {
                        if self.neighbours[t][f] == NONE {
                            v.push(HalfFace::new(t, f));
                        }
                    }
                }
                v
            })
            .collect();
        parts.concat()
    }

    /// Checks that links are symmetric and that linked faces have the same vertices.
    pub fn sanity_check(&self, mesh: &TetMesh) -> Result<(), String> {
        if self.neighbours.len() != mesh.tets.len() {
            return Err(format!(
                "adjacency has {} entries for {} tets",
                self.neighbours.len(),
                mesh.tets.len()
            ));
        }
        for t in 0..mesh.tets.len() {
            for f in 0..4 {
                let x = self.neighbours[t][f];
                if x == NONE {
                    continue;
                }
                let (u, g) = (x.tet(), x.face());
                if u >= mesh.tets.len() {
                    return Err(format!("tet {t} face {f}: neighbour {u} out of range"));
                }
                if self.neighbours[u][g] != HalfFace::new(t, f) {
                    return Err(format!(
                        "tet {t} face {f}: link to {u}/{g} is not symmetric"
                    ));
                }
                if face_key(mesh.face(t, f)) != face_key(mesh.face(u, g)) {
                    return Err(format!(
                        "tet {t} face {f} and tet {u} face {g} have different vertices"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Whether two outward faces of neighbouring tets have opposite orientation
/// (`b` is a rotation of `a` reversed).
pub fn opposite_orientation(a: [u32; 3], b: [u32; 3]) -> bool {
    let r = [b[0], b[2], b[1]];
    (0..3).any(|s| a == [r[s], r[(s + 1) % 3], r[(s + 2) % 3]])
}

/// Local face index of `TET_FACES` whose vertex set matches `key` (sorted), if any.
pub fn local_face_of(tet: [u32; 4], key: [u32; 3]) -> Option<usize> {
    (0..4).find(|&f| {
        let l = TET_FACES[f];
        face_key([tet[l[0]], tet[l[1]], tet[l[2]]]) == key
    })
}
