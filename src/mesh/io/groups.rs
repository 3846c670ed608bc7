//! Tets grouped by (material, region code), and the names that say both.
//!
//! Formats with one integer per element (Gmsh physical tags, Medit references)
//! store a partitioned mesh as one group per (material, code) combination, named
//! `material=<id> code=<bits>` with the bits as the partition report spells them
//! (character k = operation k), so a reader recovers both and other tools see one
//! distinct tag per region.

use super::common::{code_bits, code_width, parse_code_bits};
use super::CellData;
use crate::mesh::TetMesh;

/// What a physical group's name says about its tets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct GroupName {
    /// Material id.
    pub material: Option<u32>,
    /// Region code.
    pub code: Option<u64>,
    /// Characters of the code's string (operations), 0 without a code.
    pub width: usize,
}

/// Parses the names resect writes: `material=<id>` and `code=<bits>` tokens
/// (character k of the bits = operation k, as in the partition report). A name
/// that is only `code=<bits>` comes from resect before 0.2, which wrote codes in
/// groups of their own with the most significant bit first; `material <id>` is
/// that version's material name.
pub(crate) fn parse_group_name(name: &str) -> GroupName {
    let mut g = GroupName::default();
    let tokens: Vec<&str> = name.split_whitespace().collect();
    if let [only] = tokens[..] {
        if let Some(bits) = only.strip_prefix("code=") {
            let reversed: String = bits.chars().rev().collect();
            g.code = parse_code_bits(&reversed);
            g.width = if g.code.is_some() { bits.len() } else { 0 };
            return g;
        }
    }
    if let ["material", id] = tokens[..] {
        g.material = id.parse().ok();
        return g;
    }
    for t in tokens {
        if let Some(v) = t.strip_prefix("material=") {
            g.material = v.parse().ok();
        } else if let Some(v) = t.strip_prefix("code=") {
            g.code = parse_code_bits(v);
            g.width = if g.code.is_some() { v.len() } else { 0 };
        }
    }
    g
}

/// The name of the physical group of the tets of `material` (and `code`).
pub(crate) fn group_name(material: u32, code: Option<u64>, width: usize) -> String {
    match code {
        Some(c) => format!("material={material} code={}", code_bits(c, width)),
        None => format!("material={material}"),
    }
}

/// One physical group per (material, code) combination, so every entity has a
/// single physical tag (Gmsh 2.2 writes an element once per tag).
pub(crate) struct Groups {
    /// (material, code) per group, sorted.
    pub keys: Vec<(u32, Option<u64>)>,
    /// Group of each tet.
    pub of: Vec<u32>,
    /// Physical tag per group: the material itself when there are no codes and
    /// it is not 0 (Gmsh drops tag 0), else 1, 2, ….
    pub tags: Vec<i32>,
    /// Physical name per group ([`group_name`]).
    pub names: Vec<String>,
}

pub(crate) fn groups(mesh: &TetMesh, cells: CellData<'_>) -> Groups {
    let key = |t: usize| (mesh.materials[t], cells.code.map(|c| c[t]));
    let mut keys: Vec<_> = (0..mesh.tets.len()).map(key).collect();
    keys.sort_unstable();
    keys.dedup();
    let of = (0..mesh.tets.len())
        .map(|t| {
            keys.binary_search(&key(t))
                .expect("every tet's key is in the sorted key list") as u32
        })
        .collect();
    let max = keys.iter().map(|k| k.0).max().unwrap_or(0);
    let by_material = cells.code.is_none() && max < i32::MAX as u32;
    let tags = keys
        .iter()
        .enumerate()
        .map(|(g, &(m, _))| match (by_material, m) {
            (true, 0) => max as i32 + 1,
            (true, m) => m as i32,
            (false, _) => g as i32 + 1,
        })
        .collect();
    let codes: Vec<u64> = keys.iter().filter_map(|k| k.1).collect();
    let width = code_width(&codes, cells.ops);
    let names = keys.iter().map(|&(m, c)| group_name(m, c, width)).collect();
    Groups {
        keys,
        of,
        tags,
        names,
    }
}
