//! Content hashes of meshes and partitions: what a plan file records to know it is
//! opened on the mesh it was made on, and what tests compare to say that two
//! partitions are bit-identical.
//!
//! The hash is 64-bit FNV-1a over a fixed little-endian byte stream (written down in
//! docs/plan-format.md so another program can recompute it): a tag, then each array
//! as its length (u64) followed by its elements — f64 coordinates as their IEEE bit
//! patterns, vertex indices and materials as u32, location codes as u64. It detects
//! changes; it is not a defence against someone forging a mesh.

use crate::mesh::TetMesh;
use crate::partition::Partition;

/// 64-bit FNV-1a.
#[derive(Clone, Copy, Debug)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Fnv64 {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    /// Feeds bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    /// Feeds a u64 (little-endian).
    pub fn u64(&mut self, x: u64) {
        self.write(&x.to_le_bytes());
    }

    /// Feeds a u32 (little-endian).
    pub fn u32(&mut self, x: u32) {
        self.write(&x.to_le_bytes());
    }

    /// Feeds an f64 as its bit pattern (little-endian).
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }

    /// The hash so far.
    pub fn value(&self) -> u64 {
        self.0
    }

    /// The hash as plan files write it: `fnv1a64:` and 16 lower-case hex digits.
    pub fn text(&self) -> String {
        format!("fnv1a64:{:016x}", self.0)
    }
}

/// Feeds a point count and each point's coordinates.
fn feed_points(h: &mut Fnv64, points: &[crate::geom::P3]) {
    h.u64(points.len() as u64);
    for p in points {
        p.iter().for_each(|&x| h.f64(x));
    }
}

/// Feeds the mesh's arrays (positions, tets, materials) after the tag `resect-mesh`.
fn feed_mesh(h: &mut Fnv64, mesh: &TetMesh) {
    h.write(b"resect-mesh\0");
    feed_points(h, &mesh.positions);
    h.u64(mesh.tets.len() as u64);
    for t in &mesh.tets {
        t.iter().for_each(|&v| h.u32(v));
    }
    h.u64(mesh.materials.len() as u64);
    mesh.materials.iter().for_each(|&m| h.u32(m));
}

/// The content hash of a mesh's positions, tets and materials.
pub fn mesh_hash(mesh: &TetMesh) -> String {
    let mut h = Fnv64::default();
    feed_mesh(&mut h, mesh);
    h.text()
}

/// The content hash of a triangle surface (a tumour or vessel file): the tag
/// `resect-surface`, the vertex count and each vertex's coordinates, the triangle
/// count and each triangle's three vertex indices.
pub fn surface_hash(s: &crate::geom::TriSurface) -> String {
    let mut h = Fnv64::default();
    h.write(b"resect-surface\0");
    feed_points(&mut h, &s.positions);
    h.u64(s.triangles.len() as u64);
    for t in &s.triangles {
        t.iter().for_each(|&v| h.u32(v));
    }
    h.text()
}

/// The content hash of a vessel centerline (a `.vtp` file in `anatomy`): the tag
/// `resect-centerline`, the point count and each point's coordinates, the polyline
/// count and each polyline's point count (u64) and point indices (u32), then the
/// radius count (0 without radii) and each radius.
pub fn centerline_hash(c: &crate::mesh::io::Centerline) -> String {
    let mut h = Fnv64::default();
    h.write(b"resect-centerline\0");
    feed_points(&mut h, &c.points);
    h.u64(c.lines.len() as u64);
    for l in &c.lines {
        h.u64(l.len() as u64);
        l.iter().for_each(|&v| h.u32(v));
    }
    let radius = c.radius.as_deref().unwrap_or(&[]);
    h.u64(radius.len() as u64);
    radius.iter().for_each(|&r| h.f64(r));
    h.text()
}

/// The content hash of a partition: its mesh (as [`mesh_hash`] feeds it) followed by
/// the tag `resect-codes` and the per-tet location codes.
pub fn partition_hash(part: &Partition) -> String {
    let mut h = Fnv64::default();
    feed_mesh(&mut h, &part.mesh);
    h.write(b"resect-codes\0");
    h.u64(part.codes.len() as u64);
    part.codes.iter().for_each(|&c| h.u64(c));
    h.text()
}

/// One hash per leaf region, by code (ascending): the tag `resect-region`, the code,
/// then for each of its tets in mesh order the four corners' coordinates and the
/// tet's material. Two partitions with equal region hashes have the same regions
/// made of the same tets, bit for bit.
pub fn region_hashes(part: &Partition) -> Vec<(u64, String)> {
    let mut by_code: std::collections::BTreeMap<u64, Fnv64> = std::collections::BTreeMap::new();
    for (t, (tet, &code)) in part.mesh.tets.iter().zip(&part.codes).enumerate() {
        let h = by_code.entry(code).or_insert_with(|| {
            let mut h = Fnv64::default();
            h.write(b"resect-region\0");
            h.u64(code);
            h
        });
        for &v in tet {
            part.mesh.positions[v as usize]
                .iter()
                .for_each(|&x| h.f64(x));
        }
        h.u32(part.mesh.materials.get(t).copied().unwrap_or(0));
    }
    by_code.into_iter().map(|(c, h)| (c, h.text())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_its_published_test_vectors() {
        let text = |s: &[u8]| {
            let mut h = Fnv64::default();
            h.write(s);
            h.value()
        };
        assert_eq!(text(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(text(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(text(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn a_mesh_hash_sees_every_array() {
        let m = crate::mesh::grid::box_mesh([1, 1, 1], [0.0; 3], [1.0; 3]);
        let base = mesh_hash(&m);
        let mut moved = m.clone();
        moved.positions[0][2] = f64::from_bits(moved.positions[0][2].to_bits() ^ 1);
        let mut relabelled = m.clone();
        relabelled.materials[0] += 1;
        let mut flipped = m.clone();
        flipped.tets[0].swap(0, 1);
        for other in [moved, relabelled, flipped] {
            assert_ne!(mesh_hash(&other), base);
        }
        assert_eq!(mesh_hash(&m.clone()), base);
        assert!(base.starts_with("fnv1a64:") && base.len() == 24, "{base}");
    }
}
