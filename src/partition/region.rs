//! The region tree and region sets.
//!
//! Operation k splits every region into its part inside tool k (bit k = 1) and
//! outside (bit k = 0); a leaf of the tree is addressed by its location code. A
//! [`RegionSet`] is a predicate over codes: a union of `(mask, value)` terms, where
//! bits outside the mask are don't-care — that is how an operation of an inactive
//! strategy merges the regions it separated without recomputing geometry.

use super::Partition;
use crate::geom::KahanSum;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// A set of regions: codes matching any `(mask, value)` term.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash, Serialize)]
pub struct RegionSet {
    /// Terms; a code `c` is in the set when `c & mask == value` for some term.
    pub terms: Vec<(u64, u64)>,
}

impl RegionSet {
    /// Every region.
    pub fn all() -> RegionSet {
        RegionSet {
            terms: vec![(0, 0)],
        }
    }

    /// No region.
    pub fn none() -> RegionSet {
        RegionSet { terms: Vec::new() }
    }

    /// Exactly the leaf `code` over the first `ops` operations.
    pub fn leaf(code: u64, ops: usize) -> RegionSet {
        let mask = low_mask(ops);
        RegionSet {
            terms: vec![(mask, code & mask)],
        }
    }

    /// Regions inside (`inside = true`) or outside operation `k`.
    pub fn side(k: usize, inside: bool) -> RegionSet {
        RegionSet {
            terms: vec![(1 << k, if inside { 1 << k } else { 0 })],
        }
    }

    /// Union with another set.
    pub fn union(mut self, o: &RegionSet) -> RegionSet {
        self.terms.extend_from_slice(&o.terms);
        self
    }

    /// Intersection with another set (terms pairwise; conflicting pairs drop).
    pub fn intersect(&self, o: &RegionSet) -> RegionSet {
        let mut terms = Vec::new();
        for &(m1, v1) in &self.terms {
            for &(m2, v2) in &o.terms {
                let common = m1 & m2;
                if v1 & common == v2 & common {
                    terms.push((m1 | m2, v1 | v2));
                }
            }
        }
        RegionSet { terms }
    }

    /// The same set with operations in `dont_care` ignored (an inactive strategy).
    pub fn ignoring(&self, dont_care: u64) -> RegionSet {
        RegionSet {
            terms: self
                .terms
                .iter()
                .map(|&(m, v)| (m & !dont_care, v & !dont_care))
                .collect(),
        }
    }

    /// Parses a code string (`"01x1"`: character k is operation k; `x` or `*` =
    /// don't care).
    pub fn parse(s: &str) -> Result<RegionSet, String> {
        if s.len() > super::MAX_OPS {
            return Err(format!(
                "region code '{s}' is longer than {} characters",
                super::MAX_OPS
            ));
        }
        let (mut m, mut v) = (0u64, 0u64);
        for (k, ch) in s.chars().enumerate() {
            match ch {
                '0' => m |= 1 << k,
                '1' => {
                    m |= 1 << k;
                    v |= 1 << k
                }
                'x' | 'X' | '*' => {}
                _ => {
                    return Err(format!(
                        "region code '{s}': character {} is '{ch}', expected 0, 1 or x",
                        k + 1
                    ))
                }
            }
        }
        Ok(RegionSet {
            terms: vec![(m, v)],
        })
    }

    /// Parses a pattern that names a side (or `x`) for each of exactly `ops`
    /// operations: a shorter or longer pattern is refused instead of being read as
    /// padded or cut, and so is the empty pattern (`x…x` says "every region").
    pub fn parse_for_ops(s: &str, ops: usize) -> Result<RegionSet, String> {
        let len = s.chars().count();
        if ops == 0 {
            return Err(format!(
                "region code '{s}': there are no operations, so there are no regions to pick"
            ));
        }
        if len != ops {
            return Err(format!(
                "region code '{s}' has {len} characters, expected {ops} (one 0, 1 or x per operation, e.g. '{}')",
                "1".to_string() + &"x".repeat(ops - 1)
            ));
        }
        RegionSet::parse(s)
    }

    /// Whether `code` is in the set.
    #[inline]
    pub fn contains(&self, code: u64) -> bool {
        self.terms.iter().any(|&(m, v)| code & m == v)
    }
}

/// Leaf codes of arbitrary points (say, the centres of a vessel's triangles; not
/// mesh vertices): bit k is set when the point is inside operation k's tool by the
/// tool's own floating-point test (inside a shape, or on the side of a plane opposite
/// its normal), so a point on a cut may fall either way. An operation read from a
/// file's codes has no tool: its bit is the one of the tet the point lies in (or of
/// the nearest tet, for a point outside the organ).
pub fn point_codes(p: &Partition, points: &[crate::geom::P3]) -> Vec<u64> {
    let mut codes = vec![0u64; points.len()];
    let mut stored_bits = 0u64;
    for (k, op) in p.ops.iter().enumerate() {
        let inside = match &op.tool {
            Some(tool) => tool.inside_test(),
            None => {
                stored_bits |= 1 << k;
                continue;
            }
        };
        codes
            .par_iter_mut()
            .zip(points.par_iter())
            .for_each(|(c, &x)| {
                if inside(x) {
                    *c |= 1 << k;
                }
            });
    }
    if stored_bits != 0 {
        let located = super::stored::located_codes(p, points);
        for (c, l) in codes.iter_mut().zip(located) {
            *c |= l & stored_bits;
        }
    }
    codes
}

/// Bits 0..ops set.
pub fn low_mask(ops: usize) -> u64 {
    if ops >= 64 {
        u64::MAX
    } else {
        (1u64 << ops) - 1
    }
}

/// A code as the report's bit string: character k is the side of operation k.
pub fn code_string(code: u64, ops: usize) -> String {
    (0..ops)
        .map(|k| if code >> k & 1 == 1 { '1' } else { '0' })
        .collect()
}

/// Figures of one leaf region.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RegionStats {
    /// Location code.
    pub code: u64,
    /// Tets in the region.
    pub tets: usize,
    /// Volume (compensated sum over tets in id order).
    pub volume: f64,
    /// Per material: (tets, volume).
    pub materials: BTreeMap<u32, (usize, f64)>,
}

#[derive(Default, Clone)]
struct Acc {
    tets: usize,
    vol: KahanSum,
    mats: BTreeMap<u32, (usize, KahanSum)>,
}

/// Per-region figures of a partition (leaves present in the mesh, by code).
/// Deterministic: fixed chunks, merged in order.
pub fn region_stats(p: &Partition) -> Vec<RegionStats> {
    let parts: Vec<BTreeMap<u64, Acc>> = crate::mesh::chunk_ranges(p.mesh.tets.len())
        .map(|r| {
            let mut m: BTreeMap<u64, Acc> = BTreeMap::new();
            for t in r {
                let v = p.mesh.tet_volume(t);
                let a = m.entry(p.codes[t]).or_default();
                a.tets += 1;
                a.vol.add(v);
                let e = a.mats.entry(p.mesh.materials[t]).or_default();
                e.0 += 1;
                e.1.add(v);
            }
            m
        })
        .collect();
    let mut all: BTreeMap<u64, Acc> = BTreeMap::new();
    for part in parts {
        for (code, a) in part {
            let e = all.entry(code).or_default();
            e.tets += a.tets;
            e.vol.merge(a.vol);
            for (mat, (n, v)) in a.mats {
                let x = e.mats.entry(mat).or_default();
                x.0 += n;
                x.1.merge(v);
            }
        }
    }
    all.into_iter()
        .map(|(code, a)| RegionStats {
            code,
            tets: a.tets,
            volume: a.vol.value(),
            materials: a
                .mats
                .into_iter()
                .map(|(m, (n, v))| (m, (n, v.value())))
                .collect(),
        })
        .collect()
}

/// Volume of the tets whose code satisfies `pred` (deterministic).
pub fn volume_where(p: &Partition, pred: impl Fn(u64) -> bool + Sync) -> f64 {
    let parts: Vec<KahanSum> = crate::mesh::chunk_ranges(p.mesh.tets.len())
        .map(|r| {
            let mut s = KahanSum::default();
            for t in r {
                if pred(p.codes[t]) {
                    s.add(p.mesh.tet_volume(t));
                }
            }
            s
        })
        .collect();
    let mut s = KahanSum::default();
    for x in parts {
        s.merge(x);
    }
    s.value()
}

/// Volume and tet count of the tets whose code satisfies `pred` (deterministic).
pub fn volume_and_count_where(p: &Partition, pred: impl Fn(u64) -> bool + Sync) -> (f64, usize) {
    let parts: Vec<(KahanSum, usize)> = crate::mesh::chunk_ranges(p.mesh.tets.len())
        .map(|r| {
            let mut s = KahanSum::default();
            let mut n = 0;
            for t in r {
                if pred(p.codes[t]) {
                    s.add(p.mesh.tet_volume(t));
                    n += 1;
                }
            }
            (s, n)
        })
        .collect();
    let mut s = KahanSum::default();
    let mut n = 0;
    for (x, c) in parts {
        s.merge(x);
        n += c;
    }
    (s.value(), n)
}

/// Tets per chunk of the volume cache: small, so that a tool divides few chunks.
pub(crate) const VOLUME_CHUNK: usize = 1024;

fn volume_chunk(c: usize, n: usize) -> std::ops::Range<usize> {
    c * VOLUME_CHUNK..((c + 1) * VOLUME_CHUNK).min(n)
}

/// Tets per sub-chunk box: each chunk also keeps the box of every run of
/// [`BOX_SUB`] tets, since a chunk's Morton range of tets can span a box several
/// times wider than its tets (half-diagonals of about five tet edges at the
/// median on the phantoms), and a tool's surface passes through many such boxes.
pub(crate) const BOX_SUB: usize = 128;

/// Sub-chunk boxes per chunk.
pub(crate) const SUBS: usize = VOLUME_CHUNK / BOX_SUB;
const _: () = assert!(VOLUME_CHUNK.is_multiple_of(BOX_SUB));

/// The compensated volume sum of each fixed chunk of [`VOLUME_CHUNK`] tet ids,
/// in id order, and the bounding boxes of the chunk's vertices (of the whole
/// chunk and of each run of [`BOX_SUB`] tets); `None` marks a chunk whose tets
/// changed since. The boxes let the side pass and refinement skip chunks and
/// sub-chunks that lie wholly on one side of a tool.
/// Operations touch only the chunks of the tets they split and the appended
/// tail, so the inside volume of an operation re-sums only those chunks and the
/// ones the tool divides; a chunk wholly on one side takes its cached sum. Sums
/// merge in chunk order, so figures do not depend on the thread count.
/// (Updating per-region sums by subtracting parents is not enough: every tet
/// inside the tool changes region, split or not.)
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct ChunkVolumes {
    sums: Vec<Option<ChunkFigures>>,
}

/// Cached figures of one chunk of tets.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ChunkFigures {
    volume: KahanSum,
    boxes: ChunkBoxes,
}

/// Bounding boxes of the vertices of one chunk's tets: of the whole chunk, and
/// of each run of [`BOX_SUB`] tets (empty past the last tet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ChunkBoxes {
    /// The whole chunk.
    pub(crate) all: crate::geom::Aabb,
    /// Sub-chunk `k` holds tets `k * BOX_SUB..(k + 1) * BOX_SUB` of the chunk.
    pub(crate) sub: [crate::geom::Aabb; SUBS],
}

/// Figures of one chunk, adding each tet's volume to `inside` when `pred(t)`;
/// returns the figures and how many tets `pred` took.
fn chunk_figures(
    mesh: &crate::mesh::TetMesh,
    r: std::ops::Range<usize>,
    inside: &mut KahanSum,
    pred: impl Fn(usize) -> bool,
) -> (ChunkFigures, usize) {
    let mut f = ChunkFigures {
        volume: KahanSum::default(),
        boxes: ChunkBoxes {
            all: crate::geom::Aabb::EMPTY,
            sub: [crate::geom::Aabb::EMPTY; SUBS],
        },
    };
    let mut k = 0;
    let start = r.start;
    for t in r {
        let p = mesh.tet_points(t);
        let v = crate::geom::tet_volume(p[0], p[1], p[2], p[3]);
        f.volume.add(v);
        let b = &mut f.boxes.sub[(t - start) / BOX_SUB];
        for q in p {
            b.grow(q);
        }
        if pred(t) {
            inside.add(v);
            k += 1;
        }
    }
    f.boxes.all = f.boxes.sub.iter().fold(f.boxes.all, |a, b| a.union(b));
    (f, k)
}

fn chunk_sum(mesh: &crate::mesh::TetMesh, r: std::ops::Range<usize>) -> ChunkFigures {
    chunk_figures(mesh, r, &mut KahanSum::default(), |_| false).0
}

impl ChunkVolumes {
    /// Sums every chunk of `mesh`.
    pub(crate) fn of(mesh: &crate::mesh::TetMesh) -> ChunkVolumes {
        let n = mesh.tets.len();
        ChunkVolumes {
            sums: (0..n.div_ceil(VOLUME_CHUNK))
                .into_par_iter()
                .map(|c| Some(chunk_sum(mesh, volume_chunk(c, n))))
                .collect(),
        }
    }

    /// Marks the chunk holding tet `t` as changed.
    pub(crate) fn touch(&mut self, t: u32) {
        if let Some(x) = self.sums.get_mut(t as usize / VOLUME_CHUNK) {
            *x = None;
        }
    }

    /// Marks every chunk from the one holding tet `t` on as changed (tets
    /// appended from `t`), for a mesh of `n` tets.
    pub(crate) fn touch_from(&mut self, t: usize, n: usize) {
        self.sums.resize(n.div_ceil(VOLUME_CHUNK), None);
        for x in self.sums.iter_mut().skip(t / VOLUME_CHUNK) {
            *x = None;
        }
    }

    /// The bounding boxes of each chunk's vertices, `None` when stale.
    pub(crate) fn boxes(&self) -> impl Iterator<Item = Option<&ChunkBoxes>> + '_ {
        self.sums.iter().map(|x| x.as_ref().map(|f| &f.boxes))
    }

    /// Volume and count of the tets with `bit` set; `sides[c]` says whether the
    /// tets of chunk `c` are known to lie all outside (`Some(false)`), all
    /// inside (`Some(true)`) or not known to lie on one side (`None`, also for
    /// chunks beyond `sides`). Re-sums and caches stale chunks.
    pub(crate) fn inside(
        &mut self,
        p: (&crate::mesh::TetMesh, &[u64]),
        bit: u64,
        sides: &[Option<bool>],
    ) -> (f64, usize) {
        let (mesh, codes) = p;
        let n = mesh.tets.len();
        self.sums.resize(n.div_ceil(VOLUME_CHUNK), None);
        let parts: Vec<(KahanSum, usize, ChunkFigures)> = self
            .sums
            .par_iter()
            .enumerate()
            .map(|(c, cached)| {
                let r = volume_chunk(c, n);
                match (cached, sides.get(c).copied().flatten()) {
                    (Some(s), Some(true)) => (s.volume, r.len(), *s),
                    (Some(s), Some(false)) => (KahanSum::default(), 0, *s),
                    _ => {
                        let mut ins = KahanSum::default();
                        let (all, k) = chunk_figures(mesh, r, &mut ins, |t| codes[t] & bit != 0);
                        (ins, k, all)
                    }
                }
            })
            .collect();
        let mut s = KahanSum::default();
        let mut k = 0;
        for (x, (ins, count, all)) in self.sums.iter_mut().zip(parts) {
            s.merge(ins);
            k += count;
            *x = Some(all);
        }
        (s.value(), k)
    }

    /// Feeds every cached sum and box, bit for bit, to `h`.
    pub(crate) fn hash_into(&self, h: &mut impl std::hash::Hasher) {
        for x in &self.sums {
            let Some(f) = x else {
                h.write_u8(0);
                continue;
            };
            let (s, c) = f.volume.parts();
            h.write_u8(1);
            h.write_u64(s.to_bits());
            h.write_u64(c.to_bits());
            for b in std::iter::once(&f.boxes.all).chain(&f.boxes.sub) {
                for v in b.min.iter().chain(&b.max) {
                    h.write_u64(v.to_bits());
                }
            }
        }
    }

    /// Checks every cached sum against a fresh one.
    pub(crate) fn check(&self, mesh: &crate::mesh::TetMesh) -> Result<(), String> {
        let n = mesh.tets.len();
        for (c, x) in self.sums.iter().enumerate() {
            let r = volume_chunk(c, n);
            if let Some(s) = x {
                if r.is_empty() || *s != chunk_sum(mesh, r) {
                    return Err(format!("cached volume of tet chunk {c} is stale"));
                }
            }
        }
        Ok(())
    }
}

/// Volume of a region set.
pub fn set_volume(p: &Partition, set: &RegionSet) -> f64 {
    volume_where(p, |c| set.contains(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_and_dont_care() {
        let s = RegionSet::parse("1x0").unwrap();
        assert!(s.contains(0b001));
        assert!(s.contains(0b011));
        assert!(!s.contains(0b101));
        assert!(!s.contains(0b000));
        let t = s.ignoring(0b001);
        assert!(t.contains(0b000));
        assert_eq!(code_string(0b101, 4), "1010");
        assert!(RegionSet::parse("12").is_err());
        let i = RegionSet::side(0, true).intersect(&RegionSet::side(1, false));
        assert!(i.contains(0b01) && !i.contains(0b11) && !i.contains(0b00));
    }

    #[test]
    fn patterns_for_a_plan_name_every_operation() {
        assert_eq!(
            RegionSet::parse_for_ops("1x0", 3).unwrap(),
            RegionSet::parse("1x0").unwrap()
        );
        for (bad, why) in [
            ("1", "1 characters, expected 3"),
            ("1000", "4 characters, expected 3"),
        ] {
            let e = RegionSet::parse_for_ops(bad, 3).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
        let e = RegionSet::parse_for_ops("", 3).unwrap_err();
        assert!(e.contains("0 characters"), "{e}");
        assert!(RegionSet::parse_for_ops("", 0).is_err());
        assert!(RegionSet::parse_for_ops("1y", 2)
            .unwrap_err()
            .contains("'y'"));
    }

    #[test]
    fn point_codes_agree_with_the_tets_around_the_points() {
        use crate::partition::Tool;
        let mesh = crate::mesh::grid::box_mesh([5, 5, 5], [0.0; 3], [1.0; 3]);
        let mut p = Partition::new(mesh, crate::geom::Tolerances::default()).unwrap();
        p.apply(&Tool::Plane {
            point: [0.45, 0.5, 0.5],
            normal: [1.0, 0.0, 0.0],
        })
        .unwrap();
        p.apply(&Tool::Sphere {
            center: [0.5; 3],
            radius: 0.3,
        })
        .unwrap();
        let centres: Vec<_> = p
            .mesh
            .tets
            .iter()
            .map(|t| {
                let q = t.map(|v| p.mesh.positions[v as usize]);
                [0, 1, 2].map(|a| q.iter().map(|x| x[a]).sum::<f64>() / 4.0)
            })
            .collect();
        let codes = point_codes(&p, &centres);
        // The plane cut is exact: every centre is on its tet's side.
        assert!(codes.iter().zip(&p.codes).all(|(a, b)| a & 1 == b & 1));
        // The sphere's cut follows the sphere within its deviation: a tet whose
        // centre the sphere puts on the other side has it within that of the sphere.
        let sphere = p.ops[1]
            .tool
            .as_ref()
            .and_then(Tool::shape)
            .expect("a sphere");
        let dev = p
            .tolerances
            .shape_deviation(p.mesh.bounds().diagonal(), 0.3);
        let mut differ = 0;
        for ((a, b), c) in codes.iter().zip(&p.codes).zip(&centres) {
            if a != b {
                differ += 1;
                let v = sphere.value(*c);
                assert!(
                    v.abs() <= dev,
                    "centre {c:?} is {v} from the sphere (deviation {dev})"
                );
            }
        }
        assert!(differ * 10 < codes.len(), "{differ} of {}", codes.len());
        assert!(codes.iter().any(|c| c & 2 != 0) && codes.iter().any(|c| c & 2 == 0));
    }
}
