//! TetGen `.node` / `.ele` (a `.face` file beside them is ignored on read).
//!
//! Numbering starts at the first point number of the `.node` file (0 or 1) and
//! must be consecutive, as TetGen requires. The first `.ele` attribute is the
//! region → material (0 when the file has none); second-order tets keep their four
//! corners. resect writes the region code as a second attribute and says so in a
//! first-line comment (`# resect attributes: material code`); only then is the
//! second attribute read back as the code (an integer, exact to 64 bits).

use super::common::{code_width, guard_count, perr, Lexer, PResult};
use super::{attach, CellData, IoError, RawTetMesh};
use crate::geom::P3;
use crate::mesh::TetMesh;
use std::fmt::Write as _;
use std::path::Path;

/// Parsed `.node`: positions and the first point number.
pub(crate) fn read_node(data: &[u8]) -> PResult<(Vec<P3>, u64)> {
    let mut l = Lexer::new(data, Some(b'#'));
    if l.peek().is_none() {
        return perr(
            l.at(),
            "empty file; expected the .node header \"<points> 3 <attributes> <markers>\"",
        );
    }
    let n = l.u64("the number of points")?;
    let nat = l.at();
    let dim = l.u64("the dimension")?;
    if dim != 3 {
        return perr(l.at(), format!("found dimension {dim}, expected 3"));
    }
    let nattr = l.u64("the number of point attributes")?;
    let nattr = guard_count(nattr, 2, l.remaining(), l.at(), "point attributes")?;
    let markers = l.u64("the boundary-marker flag (0 or 1)")?;
    if markers > 1 {
        return perr(
            l.at(),
            format!("found boundary-marker flag {markers}, expected 0 or 1"),
        );
    }
    let per = 4 + nattr + markers as usize;
    let n = guard_count(n, 2 * per as u64, l.remaining(), nat, "points")?;
    let mut pos = Vec::with_capacity(n);
    let mut base = 0;
    for i in 0..n {
        let id = l.u64("a point number")?;
        if i == 0 {
            if id > 1 {
                return perr(
                    l.at(),
                    format!("first point number is {id}; expected 0 or 1"),
                );
            }
            base = id;
        } else if id != base + i as u64 {
            return perr(
                l.at(),
                format!(
                    "found point number {id}, expected {} (points are numbered consecutively)",
                    base + i as u64
                ),
            );
        }
        let x = l.f64("an x coordinate")?;
        let y = l.f64("a y coordinate")?;
        let z = l.f64("a z coordinate")?;
        for _ in 0..nattr {
            l.f64("a point attribute")?;
        }
        if markers == 1 {
            l.i64("a boundary marker")?;
        }
        pos.push([x, y, z]);
    }
    if let Some(t) = l.token() {
        return perr(
            l.at(),
            format!(
                "found {} after the {n} points the header announced; expected the end of file",
                super::common::show(t)
            ),
        );
    }
    Ok((pos, base))
}

/// The comment that marks resect's second `.ele` attribute as the region code.
const CODE_ATTRIBUTE: &[u8] = b"# resect attributes: material code";
/// What follows [`CODE_ATTRIBUTE`] on its line: the operations behind the codes.
const CODE_OPERATIONS: &str = "; operations: ";

/// The operations the code comment gives (`…; operations: N`), else 0.
fn code_ops(data: &[u8]) -> usize {
    let line = data.split(|&b| b == b'\n').next().unwrap_or_default();
    let rest = String::from_utf8_lossy(&line[CODE_ATTRIBUTE.len().min(line.len())..]).into_owned();
    rest.trim()
        .strip_prefix(CODE_OPERATIONS.trim_start())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or(0)
}

/// Tets, materials and (when the file says it has them) codes of a `.ele`.
type Ele = (Vec<[u64; 4]>, Vec<u32>, Option<Vec<u64>>);

/// Parsed `.ele`, given the point count and first point number.
pub(crate) fn read_ele(data: &[u8], npoints: usize, base: u64) -> PResult<Ele> {
    let with_code = data.starts_with(CODE_ATTRIBUTE);
    let mut l = Lexer::new(data, Some(b'#'));
    if l.peek().is_none() {
        return perr(
            l.at(),
            "empty file; expected the .ele header \"<tets> 4 <attributes>\"",
        );
    }
    let m = l.u64("the number of tetrahedra")?;
    let mat = l.at();
    let npt = l.u64("the number of nodes per tetrahedron (4 or 10)")?;
    if npt != 4 && npt != 10 {
        return perr(
            l.at(),
            format!("found {npt} nodes per tetrahedron, expected 4 or 10"),
        );
    }
    let nattr = l.u64("the number of region attributes")?;
    let nattr = guard_count(nattr, 2, l.remaining(), l.at(), "region attributes")?;
    let m = guard_count(
        m,
        2 * (1 + npt + nattr as u64),
        l.remaining(),
        mat,
        "tetrahedra",
    )?;
    if m == 0 {
        return perr(
            mat,
            "the .ele file holds no tetrahedra; expected at least one",
        );
    }
    if with_code && nattr < 2 {
        return perr(
            mat,
            format!("the file says its second attribute is the region code but has {nattr} attribute(s); expected 2"),
        );
    }
    let mut tets = Vec::with_capacity(m);
    let mut mats = Vec::with_capacity(m);
    let mut codes = Vec::with_capacity(if with_code { m } else { 0 });
    for _ in 0..m {
        let id = l.u64("a tetrahedron number")?;
        let mut t = [0u64; 4];
        for k in 0..npt as usize {
            let v = l.i64("a node index")?;
            if k >= 4 {
                continue;
            }
            if v < base as i64 || (v - base as i64) as u64 >= npoints as u64 {
                return perr(
                    l.at(),
                    format!(
                        "tetrahedron {id} refers to point {v}; expected {}..={} (the .node file has {npoints} points numbered from {base})",
                        base,
                        npoints as u64 + base - 1
                    ),
                );
            }
            t[k] = (v - base as i64) as u64;
        }
        let mut material = 0u32;
        for a in 0..nattr {
            if a == 1 && with_code {
                codes.push(l.u64("a region code (whole number ≥ 0)")?);
                continue;
            }
            let v = l.f64("a region attribute")?;
            if a == 0 {
                if v < 0.0 || v > u32::MAX as f64 || v.fract() != 0.0 {
                    return perr(
                        l.at(),
                        format!("found region attribute {v}, expected a whole number ≥ 0"),
                    );
                }
                material = v as u32;
            }
        }
        tets.push(t);
        mats.push(material);
    }
    if let Some(t) = l.token() {
        return perr(
            l.at(),
            format!(
                "found {} after the {m} tetrahedra the header announced; expected the end of file",
                super::common::show(t)
            ),
        );
    }
    Ok((tets, mats, with_code.then_some(codes)))
}

/// Parses in-memory `.node` and `.ele` bytes.
pub fn from_bytes(node: &[u8], ele: &[u8]) -> Result<RawTetMesh, IoError> {
    parse(
        node,
        ele,
        Path::new("<memory>.node"),
        Path::new("<memory>.ele"),
    )
}

fn parse(node: &[u8], ele: &[u8], np: &Path, ep: &Path) -> Result<RawTetMesh, IoError> {
    let (positions, base) = read_node(node).map_err(attach(np))?;
    let (tets, materials, codes) = read_ele(ele, positions.len(), base).map_err(attach(ep))?;
    Ok(RawTetMesh {
        positions,
        tets,
        materials,
        code_ops: if codes.is_some() { code_ops(ele) } else { 0 },
        codes,
        ignored_elements: 0,
        ..Default::default()
    })
}

/// Reads `<stem>.node` and `<stem>.ele` given either path.
pub(crate) fn read_files(path: &Path) -> Result<RawTetMesh, IoError> {
    let np = path.with_extension("node");
    let ep = path.with_extension("ele");
    let rd = |p: &Path| {
        std::fs::read(p).map_err(|source| IoError::Io {
            path: p.to_path_buf(),
            source,
        })
    };
    let node = rd(&np)?;
    let ele = rd(&ep)?;
    parse(&node, &ele, &np, &ep)
}

/// Encodes `.node` and `.ele` (1-based, region attribute = material, then the
/// code when `cells` has one).
pub fn to_bytes(mesh: &TetMesh, cells: CellData<'_>) -> (Vec<u8>, Vec<u8>) {
    let mut node = String::with_capacity(mesh.positions.len() * 64 + 64);
    let _ = writeln!(node, "{} 3 0 0", mesh.positions.len());
    for (i, p) in mesh.positions.iter().enumerate() {
        let _ = writeln!(node, "{} {} {} {}", i + 1, p[0], p[1], p[2]);
    }
    let mut ele = String::with_capacity(mesh.tets.len() * 48 + 64);
    if let Some(codes) = cells.code {
        ele.push_str(std::str::from_utf8(CODE_ATTRIBUTE).unwrap_or_default());
        let _ = writeln!(ele, "{CODE_OPERATIONS}{}", code_width(codes, cells.ops));
    }
    let _ = writeln!(
        ele,
        "{} 4 {}",
        mesh.tets.len(),
        1 + cells.code.is_some() as u8
    );
    for (i, t) in mesh.tets.iter().enumerate() {
        let m = mesh.materials.get(i).copied().unwrap_or(0);
        let _ = write!(
            ele,
            "{} {} {} {} {} {m}",
            i + 1,
            t[0] + 1,
            t[1] + 1,
            t[2] + 1,
            t[3] + 1
        );
        match cells.code.and_then(|c| c.get(i)) {
            Some(c) => {
                let _ = writeln!(ele, " {c}");
            }
            None => ele.push('\n'),
        }
    }
    (node.into_bytes(), ele.into_bytes())
}
