//! Medit / INRIA `.mesh` (ASCII): `Vertices`, `Tetrahedra` with reference →
//! material. Lower-dimensional sections are skipped and counted; other volume
//! elements are an error. Indices are 1-based.
//!
//! A partitioned mesh is written with one reference per (material, code) group
//! and comment lines `# resect-group <ref> material=<id> code=<bits>` that say
//! what each reference stands for; the reader honours them, so codes round-trip
//! while other tools see one reference per region.

use super::common::{guard_count, perr, show, Lexer, PResult};
use super::groups::{groups, parse_group_name, GroupName};
use super::{CellData, RawTetMesh};
use crate::mesh::TetMesh;
use std::collections::HashMap;
use std::fmt::Write as _;

/// Skippable sections: (keyword, numbers per entry, counts as ignored elements).
const SKIP: &[(&str, u64, bool)] = &[
    ("Edges", 3, true),
    ("Triangles", 4, true),
    ("Quadrilaterals", 5, true),
    ("Corners", 1, false),
    ("RequiredVertices", 1, false),
    ("Ridges", 1, false),
    ("RequiredEdges", 1, false),
    ("RequiredTriangles", 1, false),
    ("Normals", 3, false),
    ("Tangents", 3, false),
    ("NormalAtVertices", 2, false),
    ("TangentAtVertices", 2, false),
    ("Identifier", 0, false),
];

const VOLUME: &[&str] = &[
    "Hexahedra",
    "Prisms",
    "Pyramids",
    "TetrahedraP2",
    "HexahedraQ2",
];

const GROUP_COMMENT: &[u8] = b"# resect-group ";

/// The `# resect-group` comments: reference → what the group's name says.
fn group_comments(data: &[u8]) -> HashMap<i64, GroupName> {
    data.split(|&b| b == b'\n')
        .filter_map(|line| line.strip_prefix(GROUP_COMMENT))
        .filter_map(|rest| {
            let rest = std::str::from_utf8(rest).ok()?.trim();
            let (r, name) = rest.split_once(' ')?;
            Some((r.parse().ok()?, parse_group_name(name)))
        })
        .collect()
}

/// Replaces group references by the materials and codes their comments name.
fn apply_groups(raw: &mut RawTetMesh, refs: &[u32], groups: &HashMap<i64, GroupName>) {
    let has_code = groups.values().any(|g| g.code.is_some());
    let mut codes = Vec::with_capacity(if has_code { refs.len() } else { 0 });
    for (t, &r) in refs.iter().enumerate() {
        let g = groups.get(&i64::from(r)).copied().unwrap_or_default();
        raw.materials[t] = g.material.unwrap_or(r);
        if has_code {
            codes.push(g.code.unwrap_or(0));
        }
    }
    raw.codes = has_code.then_some(codes);
    raw.code_ops = groups.values().map(|g| g.width).max().unwrap_or(0);
}

pub(crate) fn read(data: &[u8]) -> PResult<RawTetMesh> {
    let mut raw = read_plain(data)?;
    let groups = group_comments(data);
    if !groups.is_empty() {
        let refs = raw.materials.clone();
        apply_groups(&mut raw, &refs, &groups);
    }
    Ok(raw)
}

fn read_plain(data: &[u8]) -> PResult<RawTetMesh> {
    let mut l = Lexer::new(data, Some(b'#'));
    if l.peek().is_none() {
        return perr(l.at(), "empty file; expected \"MeshVersionFormatted\"");
    }
    l.keyword("MeshVersionFormatted")?;
    let v = l.u64("the format version")?;
    if !(1..=4).contains(&v) {
        return perr(
            l.at(),
            format!("found MeshVersionFormatted {v}, expected 1, 2, 3 or 4"),
        );
    }
    let mut raw = RawTetMesh::default();
    let mut vert_at = None;
    let mut pending: Vec<([i64; 4], u32, crate::mesh::io::Location)> = Vec::new();
    while let Some(tok) = l.token() {
        let at = l.at();
        let kw = std::str::from_utf8(tok).unwrap_or("");
        let kwl = kw.to_ascii_lowercase();
        match kwl.as_str() {
            "end" => break,
            "dimension" => {
                let d = l.u64("the dimension")?;
                if d != 3 {
                    return perr(l.at(), format!("found Dimension {d}, expected 3"));
                }
            }
            "vertices" => {
                if vert_at.is_some() {
                    return perr(at, "a second Vertices section; expected one");
                }
                vert_at = Some(at);
                let n = l.u64("the number of vertices")?;
                let n = guard_count(n, 8, l.remaining(), l.at(), "vertices")?;
                raw.positions.reserve(n);
                for _ in 0..n {
                    let x = l.f64("an x coordinate")?;
                    let y = l.f64("a y coordinate")?;
                    let z = l.f64("a z coordinate")?;
                    l.i64("a vertex reference")?;
                    raw.positions.push([x, y, z]);
                }
            }
            "tetrahedra" => {
                let n = l.u64("the number of tetrahedra")?;
                let n = guard_count(n, 10, l.remaining(), l.at(), "tetrahedra")?;
                pending.reserve(n);
                for _ in 0..n {
                    let mut t = [0i64; 4];
                    for v in t.iter_mut() {
                        *v = l.i64("a vertex index")?;
                    }
                    let vat = l.at();
                    let r = l.i64("a tetrahedron reference")?;
                    let r = u32::try_from(r).or_else(|_| {
                        perr(
                            l.at(),
                            format!("found reference {r}, expected a material ≥ 0"),
                        )
                    })?;
                    pending.push((t, r, vat));
                }
            }
            _ => {
                if let Some(&(name, per, count)) =
                    SKIP.iter().find(|s| s.0.eq_ignore_ascii_case(&kwl))
                {
                    let n = l.u64(&format!("the number of {name}"))?;
                    let n = guard_count(n, 2 * per.max(1), l.remaining(), l.at(), name)?;
                    for _ in 0..n as u64 * per {
                        l.f64("a number")?;
                    }
                    if count {
                        raw.ignored_elements += n;
                    }
                } else if let Some(name) = VOLUME.iter().find(|s| s.eq_ignore_ascii_case(&kwl)) {
                    return perr(
                        at,
                        format!("mixed element types: found a {name} section; only Tetrahedra are supported as volume elements"),
                    );
                } else {
                    return perr(
                        at,
                        format!("found {}, expected a section keyword such as \"Vertices\", \"Tetrahedra\" or \"End\"", show(tok)),
                    );
                }
            }
        }
    }
    let n = raw.positions.len() as i64;
    if vert_at.is_none() {
        return perr(l.at(), "no Vertices section; expected vertices");
    }
    if pending.is_empty() {
        return perr(
            l.at(),
            format!("the file has no tetrahedra ({} other element(s) skipped); expected a Tetrahedra section", raw.ignored_elements),
        );
    }
    raw.tets.reserve(pending.len());
    for (t, r, at) in pending {
        let mut o = [0u64; 4];
        for k in 0..4 {
            if t[k] < 1 || t[k] > n {
                return perr(
                    at,
                    format!(
                        "tetrahedron refers to vertex {}; expected 1..={n} (1-based)",
                        t[k]
                    ),
                );
            }
            o[k] = (t[k] - 1) as u64;
        }
        raw.tets.push(o);
        raw.materials.push(r);
    }
    Ok(raw)
}

pub(crate) fn write(mesh: &TetMesh, cells: CellData<'_>) -> Vec<u8> {
    let mut s = String::with_capacity(mesh.positions.len() * 64 + mesh.tets.len() * 36 + 128);
    let _ = writeln!(s, "MeshVersionFormatted 2\nDimension 3");
    // Without codes the reference is the material itself.
    let grouped = cells.code.is_some().then(|| groups(mesh, cells));
    if let Some(g) = &grouped {
        s.push_str(
            "# Tetrahedra references are regions: material and code (character k = operation k)\n",
        );
        for (tag, name) in g.tags.iter().zip(&g.names) {
            let _ = writeln!(s, "# resect-group {tag} {name}");
        }
    }
    let _ = write!(s, "Vertices\n{}\n", mesh.positions.len());
    for p in &mesh.positions {
        let _ = writeln!(s, "{} {} {} 0", p[0], p[1], p[2]);
    }
    let _ = write!(s, "Tetrahedra\n{}\n", mesh.tets.len());
    for (i, (t, m)) in mesh.tets.iter().zip(&mesh.materials).enumerate() {
        let r = match &grouped {
            Some(g) => g.tags[g.of[i] as usize] as i64,
            None => i64::from(*m),
        };
        let _ = writeln!(s, "{} {} {} {} {r}", t[0] + 1, t[1] + 1, t[2] + 1, t[3] + 1);
    }
    s.push_str("End\n");
    s.into_bytes()
}
