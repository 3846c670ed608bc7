//! VTK legacy `.vtk` unstructured grids, ASCII and binary (big-endian).
//!
//! Reads the classic `CELLS n size` layout and the 5.x `OFFSETS`/`CONNECTIVITY`
//! layout; cell type 10 (tetra) is kept, cells of lower dimension are skipped
//! and counted, other volume cells are an error. `CELL_DATA` arrays (`SCALARS`
//! or `FIELD`) give the materials (the first of [`MATERIAL_ARRAYS`] present) and
//! the region codes (`code`); other cell arrays are listed as ignored.

use super::common::{
    code_width, finite, guard_count, perr, show, Cursor, Endian, Lexer, PErr, PResult,
};
use super::{CellData, Location, RawTetMesh};
use crate::mesh::TetMesh;
use std::fmt::Write as _;

/// Numbers read from an array, integer or float.
pub(crate) enum Nums {
    I(Vec<i64>),
    F(Vec<f64>),
}

impl Nums {
    pub fn len(&self) -> usize {
        match self {
            Nums::I(v) => v.len(),
            Nums::F(v) => v.len(),
        }
    }
    pub fn int(&self, i: usize) -> Option<i64> {
        match self {
            Nums::I(v) => v.get(i).copied(),
            Nums::F(v) => v.get(i).and_then(|&x| {
                if x.fract() == 0.0 && x.abs() < 9.0e15 {
                    Some(x as i64)
                } else {
                    None
                }
            }),
        }
    }
    pub fn float(&self, i: usize) -> Option<f64> {
        match self {
            Nums::I(v) => v.get(i).map(|&x| x as f64),
            Nums::F(v) => v.get(i).copied(),
        }
    }
}

/// Where each value of an array is, for messages.
pub(crate) enum Locs {
    Lines(Vec<u32>),
    Bytes { start: usize, size: usize },
    Same(Location),
}

impl Locs {
    pub fn at(&self, i: usize) -> Location {
        match self {
            Locs::Lines(v) => Location::Line(v.get(i).copied().unwrap_or(0) as usize),
            Locs::Bytes { start, size } => Location::Byte(start + i * size),
            Locs::Same(l) => *l,
        }
    }
}

/// (size in bytes, is float, is signed) of a VTK type name.
pub(crate) fn type_info(name: &[u8]) -> Option<(usize, bool, bool)> {
    let n = name.to_ascii_lowercase();
    Some(match n.as_slice() {
        b"bit" => return None,
        b"unsigned_char" | b"uint8" | b"vtktypeuint8" => (1, false, false),
        b"char" | b"signed_char" | b"int8" | b"vtktypeint8" => (1, false, true),
        b"unsigned_short" | b"uint16" | b"vtktypeuint16" => (2, false, false),
        b"short" | b"int16" | b"vtktypeint16" => (2, false, true),
        b"unsigned_int" | b"uint32" | b"vtktypeuint32" => (4, false, false),
        b"int" | b"int32" | b"vtktypeint32" => (4, false, true),
        b"unsigned_long" | b"uint64" | b"vtktypeuint64" | b"unsigned_long_long" => {
            (8, false, false)
        }
        b"long" | b"int64" | b"vtktypeint64" | b"vtkidtype" | b"long_long" => (8, false, true),
        b"float" | b"float32" => (4, true, true),
        b"double" | b"float64" => (8, true, true),
        _ => return None,
    })
}

/// Decodes one binary value.
pub(crate) fn decode(
    c: &mut Cursor<'_>,
    info: (usize, bool, bool),
    what: &str,
) -> PResult<Result<i64, f64>> {
    Ok(match info {
        (1, false, false) => Ok(c.u8(what)? as i64),
        (1, false, true) => Ok(c.i8(what)? as i64),
        (2, false, false) => Ok(c.u16(what)? as i64),
        (2, false, true) => Ok(c.i16(what)? as i64),
        (4, false, false) => Ok(c.u32(what)? as i64),
        (4, false, true) => Ok(c.i32(what)? as i64),
        (8, false, _) => Ok(c.i64(what)?),
        (4, true, _) => Err(c.f32(what)? as f64),
        _ => Err(c.f64(what)?),
    })
}

struct Reader<'a> {
    l: Lexer<'a>,
    data: &'a [u8],
    binary: bool,
}

impl<'a> Reader<'a> {
    /// Reads `count` values of type `ty` following the current line.
    fn array(
        &mut self,
        ty: &[u8],
        count: u64,
        what: &str,
        tyat: Location,
    ) -> PResult<(Nums, Locs)> {
        let info = type_info(ty).ok_or_else(|| PErr {
            at: tyat,
            msg: format!(
                "found data type {}, expected a VTK type such as int, long, float or double",
                show(ty)
            ),
        })?;
        let min = if self.binary { info.0 as u64 } else { 2 };
        let n = guard_count(count, min, self.l.remaining(), tyat, what)?;
        if self.binary {
            self.l.skip_line();
            let start = self.l.pos();
            let mut c = Cursor::new(self.data, start, Endian::Big);
            let nums = if info.1 {
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    let at = c.at();
                    let x = match decode(&mut c, info, what)? {
                        Ok(i) => i as f64,
                        Err(f) => f,
                    };
                    v.push(finite(x, at, what)?);
                }
                Nums::F(v)
            } else {
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    v.push(decode(&mut c, info, what)?.unwrap_or(0));
                }
                Nums::I(v)
            };
            self.l.set_pos(c.pos);
            Ok((
                nums,
                Locs::Bytes {
                    start,
                    size: info.0,
                },
            ))
        } else {
            let mut lines = Vec::with_capacity(n);
            let nums = if info.1 {
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    v.push(self.l.f64(what)?);
                    lines.push(self.line());
                }
                Nums::F(v)
            } else {
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    v.push(self.l.i64(what)?);
                    lines.push(self.line());
                }
                Nums::I(v)
            };
            Ok((nums, Locs::Lines(lines)))
        }
    }

    /// Skips `count` values of a `string` array: one per line in ASCII files; in
    /// binary ones each with a length prefix whose top two bits give its size.
    fn skip_strings(&mut self, count: u64, at: Location) -> PResult<()> {
        let n = guard_count(count, 1, self.l.remaining(), at, "strings")?;
        self.l.skip_line();
        if !self.binary {
            for _ in 0..n {
                self.l.rest_of_line();
            }
            return Ok(());
        }
        let mut c = Cursor::new(self.data, self.l.pos(), Endian::Big);
        for _ in 0..n {
            let first = c.u8("a string length")?;
            let len = match first >> 6 {
                3 => u64::from(first & 0x3f),
                2 => u64::from(first & 0x3f) << 8 | u64::from(c.u8("a string length")?),
                1 => {
                    let rest = c.take(3, "a string length")?;
                    rest.iter()
                        .fold(u64::from(first & 0x3f), |v, &b| v << 8 | u64::from(b))
                }
                _ => c.u64("a string length")?,
            };
            let len = usize::try_from(len).unwrap_or(usize::MAX);
            c.take(len, "the characters of a string")?;
        }
        self.l.set_pos(c.pos);
        Ok(())
    }

    fn line(&self) -> u32 {
        match self.l.at() {
            Location::Line(n) => n as u32,
            Location::Byte(_) => 0,
        }
    }
}

/// Name, components, tuples, type and location of a data array header.
type ArraySpec<'a> = (Vec<u8>, u64, u64, &'a [u8], Location);

fn cell_kind(t: i64) -> Result<bool, &'static str> {
    match t {
        10 => Ok(true),
        1..=9 | 21 | 22 | 23 | 28 | 30 | 34..=37 | 68..=70 | 75..=77 => Ok(false),
        11 => Err("voxel"),
        12 => Err("hexahedron"),
        13 => Err("wedge"),
        14 => Err("pyramid"),
        15 | 16 => Err("prism"),
        24 => Err("quadratic tetrahedron"),
        42 => Err("polyhedron"),
        _ => Err("unknown or non-tetrahedral volume cell"),
    }
}

pub(crate) fn read(data: &[u8]) -> PResult<RawTetMesh> {
    let mut l = Lexer::new(data, None);
    if l.peek().is_none() {
        return perr(
            Location::Line(1),
            "empty file; expected \"# vtk DataFile Version x.x\"",
        );
    }
    let head = l.rest_of_line();
    let hl = String::from_utf8_lossy(head).to_ascii_lowercase();
    let Some(ver) = hl.trim().strip_prefix("# vtk datafile version") else {
        return perr(
            Location::Line(1),
            format!(
                "found {}, expected \"# vtk DataFile Version x.x\"",
                show(head)
            ),
        );
    };
    let ver = ver.trim();
    let major: u32 = ver
        .split('.')
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    if !(1..=5).contains(&major) {
        return perr(
            Location::Line(1),
            format!("found VTK file version {ver:?}, expected a legacy version 1.0 to 5.1"),
        );
    }
    let title = l.rest_of_line();
    let enc = l.expect("ASCII or BINARY")?;
    let binary = if enc.eq_ignore_ascii_case(b"ascii") {
        false
    } else if enc.eq_ignore_ascii_case(b"binary") {
        true
    } else {
        return perr(
            l.at(),
            format!("found {}, expected ASCII or BINARY", show(enc)),
        );
    };
    l.keyword("DATASET")?;
    let ds = l.expect("a dataset type")?;
    if !ds.eq_ignore_ascii_case(b"UNSTRUCTURED_GRID") {
        return perr(
            l.at(),
            format!("found dataset {}, expected UNSTRUCTURED_GRID", show(ds)),
        );
    }
    let mut r = Reader { l, data, binary };
    let mut points: Option<Vec<f64>> = None;
    // Cells as (offsets into conn, connectivity, locations of connectivity).
    let mut cells: Option<(Vec<usize>, Nums, Locs)> = None;
    let mut types: Option<(Nums, Locs)> = None;
    let mut pick = CellPick::default();
    let mut section: Option<(bool, u64)> = None; // (cell data?, count)
    while let Some(tok) = r.l.token() {
        let at = r.l.at();
        let kw = tok.to_ascii_uppercase();
        match kw.as_slice() {
            b"POINTS" => {
                let n = r.l.u64("the number of points")?;
                let ty = r.l.expect("the point data type")?;
                let tyat = r.l.at();
                let count = n.saturating_mul(3);
                let (nums, _) = r.array(ty, count, "point coordinates", tyat)?;
                points = Some(match nums {
                    Nums::F(v) => v,
                    Nums::I(v) => v.into_iter().map(|x| x as f64).collect(),
                });
            }
            b"CELLS" => {
                let n = r.l.u64("the number of cells")?;
                let size = r.l.u64("the cell list size")?;
                let nat = r.l.at();
                if r.l.peek().map(|t| t.eq_ignore_ascii_case(b"OFFSETS")) == Some(true) {
                    r.l.token();
                    let ty = r.l.expect("the offsets data type")?;
                    let tyat = r.l.at();
                    let (offs, oloc) = r.array(ty, n, "cell offsets", tyat)?;
                    r.l.keyword("CONNECTIVITY")?;
                    let ty = r.l.expect("the connectivity data type")?;
                    let tyat = r.l.at();
                    let (conn, cloc) = r.array(ty, size, "cell connectivity", tyat)?;
                    let mut o = Vec::with_capacity(offs.len());
                    let mut prev = 0i64;
                    for i in 0..offs.len() {
                        let v = offs.int(i).unwrap_or(-1);
                        if v < prev || v as u64 > conn.len() as u64 || (i == 0 && v != 0) {
                            return perr(
                                oloc.at(i),
                                format!("found offset {v} for cell {i}, expected a non-decreasing offset from 0 up to {}", conn.len()),
                            );
                        }
                        prev = v;
                        o.push(v as usize);
                    }
                    // n offsets describe n-1 cells.
                    cells = Some((o, conn, cloc));
                } else {
                    let ty: &[u8] = b"int";
                    let (list, loc) = r.array(ty, size, "cell-list entries", nat)?;
                    let n = guard_count(n, 1, list.len() + 1, nat, "cells")?;
                    let mut o = Vec::with_capacity(n + 1);
                    let mut conn = Vec::with_capacity(list.len());
                    let mut cl = Vec::new();
                    let mut i = 0usize;
                    for c in 0..n {
                        o.push(conn.len());
                        let k = list.int(i).unwrap_or(-1);
                        if k < 0 || (i as u64 + 1 + k as u64) > list.len() as u64 {
                            return perr(
                                if i < list.len() { loc.at(i) } else { nat },
                                format!(
                                    "cell {c} claims {k} points, but the cell list (size {size}) does not hold them; expected the CELLS counts to agree{}",
                                    if binary { " (VTK legacy binary data is big-endian; little-endian data reads as huge counts)" } else { "" }
                                ),
                            );
                        }
                        for j in 0..k as usize {
                            conn.push(list.int(i + 1 + j).unwrap_or(-1));
                            cl.push(i + 1 + j);
                        }
                        i += 1 + k as usize;
                    }
                    o.push(conn.len());
                    if i != list.len() {
                        return perr(
                            nat,
                            format!("the {n} cells use {i} list entries, the header says {size}; expected the counts to agree"),
                        );
                    }
                    let locs = match loc {
                        Locs::Lines(v) => Locs::Lines(
                            cl.iter().map(|&j| v.get(j).copied().unwrap_or(0)).collect(),
                        ),
                        // Connectivity entries interleave with counts in binary;
                        // report the start of the cell list.
                        Locs::Bytes { start, .. } => Locs::Bytes { start, size: 0 },
                        l @ Locs::Same(_) => l,
                    };
                    cells = Some((o, Nums::I(conn), locs));
                }
            }
            b"CELL_TYPES" => {
                let n = r.l.u64("the number of cell types")?;
                let nat = r.l.at();
                types = Some(r.array(b"int", n, "cell types", nat)?);
            }
            b"CELL_DATA" | b"POINT_DATA" => {
                let n = r.l.u64("the number of values")?;
                section = Some((kw.as_slice() == b"CELL_DATA", n));
            }
            b"SCALARS" | b"FIELD" | b"VECTORS" | b"NORMALS" | b"TENSORS" | b"LOOKUP_TABLE" => {
                // FIELD before CELL_DATA/POINT_DATA is the dataset's own field
                // data (VTK writes it first): read past it.
                let (is_cell, n) = match (section, kw.as_slice()) {
                    (Some(s), _) => s,
                    (None, b"FIELD") => (false, 0),
                    (None, _) => {
                        return perr(
                            at,
                            format!("found {} outside CELL_DATA or POINT_DATA", show(tok)),
                        )
                    }
                };
                let mut arrays: Vec<ArraySpec<'_>> = Vec::new();
                match kw.as_slice() {
                    b"SCALARS" => {
                        let name = r.l.expect("an array name")?.to_vec();
                        let ty = r.l.expect("an array data type")?;
                        let tyat = r.l.at();
                        let mut ncomp = 1;
                        let rest = r.l.rest_of_line();
                        if let Some(t) = rest
                            .split(|b| b.is_ascii_whitespace())
                            .find(|t| !t.is_empty())
                        {
                            ncomp = super::common::parse_u64(t).ok_or_else(|| PErr {
                                at: tyat,
                                msg: format!(
                                    "found {}, expected the number of components",
                                    show(t)
                                ),
                            })?;
                        }
                        if r.l.peek().map(|t| t.eq_ignore_ascii_case(b"LOOKUP_TABLE")) == Some(true)
                        {
                            r.l.token();
                            r.l.expect("a lookup table name")?;
                        }
                        arrays.push((name, ncomp, n, ty, tyat));
                    }
                    b"VECTORS" | b"NORMALS" | b"TENSORS" => {
                        let name = r.l.expect("an array name")?.to_vec();
                        let ty = r.l.expect("an array data type")?;
                        let tyat = r.l.at();
                        let comps = if kw.as_slice() == b"TENSORS" { 9 } else { 3 };
                        arrays.push((name, comps, n, ty, tyat));
                    }
                    b"LOOKUP_TABLE" => {
                        r.l.expect("a lookup table name")?;
                        let k = r.l.u64("the table size")?;
                        let tyat = r.l.at();
                        let t: &[u8] = if binary { b"unsigned_char" } else { b"float" };
                        arrays.push((b"__lut".to_vec(), 4, k, t, tyat));
                    }
                    _ => {
                        r.l.expect("a field name")?;
                        let na = r.l.u64("the number of field arrays")?;
                        let na = guard_count(na, 8, r.l.remaining(), r.l.at(), "field arrays")?;
                        for _ in 0..na {
                            let name = r.l.expect("a field array name")?.to_vec();
                            let nc = r.l.u64("the number of components")?;
                            let nt = r.l.u64("the number of tuples")?;
                            let ty = r.l.expect("a data type")?;
                            let tyat = r.l.at();
                            // Read each field array right away (they follow one another).
                            let count = nc.saturating_mul(nt);
                            if ty.eq_ignore_ascii_case(b"string") {
                                r.skip_strings(count, tyat)?;
                                if is_cell {
                                    pick.ignore(&String::from_utf8_lossy(&name));
                                }
                                continue;
                            }
                            let arr = r.array(ty, count, "field array values", tyat)?;
                            if is_cell {
                                pick.offer(&String::from_utf8_lossy(&name), nc, arr, tyat)?;
                            }
                        }
                    }
                }
                for (name, nc, nt, ty, tyat) in arrays {
                    let count = nc.saturating_mul(nt);
                    let arr = r.array(ty, count, "array values", tyat)?;
                    if is_cell && name != b"__lut" {
                        pick.offer(&String::from_utf8_lossy(&name), nc, arr, tyat)?;
                    }
                }
            }
            b"METADATA" => {
                // Skip to the blank line that ends a metadata block.
                r.l.skip_line();
                loop {
                    if r.l.remaining() == 0 {
                        break;
                    }
                    let line = r.l.rest_of_line();
                    if line.iter().all(|b| b.is_ascii_whitespace()) {
                        break;
                    }
                }
            }
            _ => {
                return perr(
                    at,
                    format!(
                    "found {}, expected a keyword such as POINTS, CELLS, CELL_TYPES or CELL_DATA",
                    show(tok)
                ),
                )
            }
        }
    }
    let end = r.l.at();
    let points = points.ok_or_else(|| PErr {
        at: end,
        msg: "no POINTS section; expected points".into(),
    })?;
    let (offs, conn, cloc) = cells.ok_or_else(|| PErr {
        at: end,
        msg: "no CELLS section; expected cells".into(),
    })?;
    let (types, tloc) = types.ok_or_else(|| PErr {
        at: end,
        msg: "no CELL_TYPES section; expected cell types".into(),
    })?;
    let ncells = offs.len().saturating_sub(1);
    if types.len() != ncells {
        return perr(
            tloc.at(0),
            format!(
                "CELL_TYPES lists {} types for {ncells} cells; expected one type per cell",
                types.len()
            ),
        );
    }
    let npts = (points.len() / 3) as i64;
    let mut raw = RawTetMesh {
        positions: points.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        ..Default::default()
    };
    let mut kept = Vec::new();
    for c in 0..ncells {
        let ty = types.int(c).unwrap_or(-1);
        match cell_kind(ty) {
            Ok(false) => raw.ignored_elements += 1,
            Err(name) => {
                return perr(
                    tloc.at(c),
                    format!("mixed element types: cell {c} has type {ty} ({name}); only tetrahedra (type 10) are supported as volume cells"),
                )
            }
            Ok(true) => {
                let (a, b) = (offs[c], offs[c + 1]);
                if b - a != 4 {
                    return perr(
                        cloc.at(a),
                        format!("cell {c} is a tetrahedron (type 10) with {} points; expected 4", b - a),
                    );
                }
                let mut t = [0u64; 4];
                for k in 0..4 {
                    let v = conn.int(a + k).unwrap_or(-1);
                    if v < 0 || v >= npts {
                        return perr(
                            cloc.at(a + k),
                            format!("cell {c} refers to point {v}; expected 0..{npts} (0-based)"),
                        );
                    }
                    t[k] = v as u64;
                }
                raw.tets.push(t);
                kept.push(c);
            }
        }
    }
    if raw.tets.is_empty() {
        return perr(
            end,
            format!(
                "the file has no tetrahedra ({} other cell(s) skipped); expected cells of type 10",
                raw.ignored_elements
            ),
        );
    }
    pick.apply(&mut raw, &kept, ncells)?;
    if raw.codes.is_some() {
        raw.code_ops = title_code_ops(title);
    }
    Ok(raw)
}

/// What resect's title line says after the mesh's name when the cells have codes.
const TITLE_CODE_OPS: &str = "; code: ";

/// The operations behind the codes that resect's title gives
/// (`resect tetrahedral mesh; code: N operations`), else 0.
fn title_code_ops(title: &[u8]) -> usize {
    let title = String::from_utf8_lossy(title);
    title
        .split_once(TITLE_CODE_OPS)
        .and_then(|(_, rest)| rest.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// Names other tools give the per-cell material, best first: resect's own,
/// meshio's from Gmsh, Gmsh's and ParaView's, meshio's from Medit and TetGen.
pub(crate) const MATERIAL_ARRAYS: [&str; 5] = [
    "material",
    "gmsh:physical",
    "CellEntityIds",
    "medit:ref",
    "tetgen:ref",
];

/// The cell arrays of a file sorted into material, code and the rest.
#[derive(Default)]
pub(crate) struct CellPick {
    /// Rank in [`MATERIAL_ARRAYS`], name, values.
    pub material: Option<(usize, String, (Nums, Locs))>,
    /// The `code` array.
    pub code: Option<(Nums, Locs)>,
    /// Names of the cell arrays not used.
    pub ignored: Vec<String>,
}

impl CellPick {
    /// Whether an array of this name is used (so it is worth decoding).
    pub fn wants(&self, name: &str) -> bool {
        name == "code" || MATERIAL_ARRAYS.contains(&name)
    }

    /// Records an array the reader did not decode.
    pub fn ignore(&mut self, name: &str) {
        self.ignored.push(name.to_string());
    }

    /// Offers a decoded array of `ncomp` components.
    pub fn offer(
        &mut self,
        name: &str,
        ncomp: u64,
        arr: (Nums, Locs),
        at: Location,
    ) -> PResult<()> {
        let rank = MATERIAL_ARRAYS.iter().position(|&m| m == name);
        if rank.is_none() && name != "code" {
            self.ignore(name);
            return Ok(());
        }
        if ncomp != 1 {
            return perr(
                at,
                format!("cell array {name:?} has {ncomp} components, expected 1"),
            );
        }
        match rank {
            None => self.code = Some(arr),
            Some(r) => match &self.material {
                Some((best, _, _)) if *best <= r => self.ignore(name),
                _ => {
                    if let Some((_, old, _)) = self.material.take() {
                        self.ignore(&old);
                    }
                    self.material = Some((r, name.to_string(), arr));
                }
            },
        }
        Ok(())
    }

    /// Materials and codes of the kept cells into `raw` (with where they came from).
    pub fn apply(self, raw: &mut RawTetMesh, kept: &[usize], ncells: usize) -> PResult<()> {
        raw.materials = match &self.material {
            None => vec![0; kept.len()],
            Some((_, name, (m, loc))) => {
                whole_per_cell(m, loc, kept, ncells, name, |v| u32::try_from(v).ok())?
            }
        };
        if let Some((cd, loc)) = &self.code {
            let codes = whole_per_cell(cd, loc, kept, ncells, "code", |v| Some(v as u64))?;
            raw.codes = Some(codes);
        }
        raw.material_array = self.material.map(|m| m.1);
        raw.ignored_cell_arrays = self.ignored;
        Ok(())
    }
}

/// The values of the kept cells, each a whole number that `conv` accepts.
fn whole_per_cell<T>(
    a: &Nums,
    loc: &Locs,
    kept: &[usize],
    ncells: usize,
    name: &str,
    conv: impl Fn(i64) -> Option<T>,
) -> PResult<Vec<T>> {
    if a.len() != ncells {
        return perr(
            loc.at(0),
            format!(
                "{name} has {} values for {ncells} cells; expected one per cell",
                a.len()
            ),
        );
    }
    kept.iter()
        .map(|&c| {
            a.int(c).and_then(&conv).ok_or_else(|| PErr {
                at: loc.at(c),
                msg: format!(
                    "found {name} {} for cell {c}, expected a whole number ≥ 0",
                    a.float(c).unwrap_or(f64::NAN)
                ),
            })
        })
        .collect()
}

/// Whether some code does not fit an `int` (more than 31 operations).
fn code_needs_64_bits(codes: &[u64]) -> bool {
    codes.iter().any(|&c| c > i32::MAX as u64)
}

/// The type name of the `code` array: `int` when every code fits, else `long`
/// (8 bytes in VTK on 64-bit Linux and in meshio, which does not know
/// `vtktypeint64`).
fn code_type(wide: bool) -> &'static str {
    if wide {
        "long"
    } else {
        "int"
    }
}

/// Encodes a mesh as legacy VTK 4.2 (classic cell layout).
pub(crate) fn write(mesh: &TetMesh, cells: CellData<'_>, binary: bool) -> Vec<u8> {
    let n = mesh.positions.len();
    let m = mesh.tets.len();
    let mut o: Vec<u8> = Vec::with_capacity(
        if binary {
            24 * n + 32 * m
        } else {
            64 * n + 48 * m
        } + 512,
    );
    let mut s = String::new();
    let title = match cells.code {
        Some(c) => format!(
            "resect tetrahedral mesh{TITLE_CODE_OPS}{} operations",
            code_width(c, cells.ops)
        ),
        None => "resect tetrahedral mesh".into(),
    };
    let _ = write!(
        s,
        "# vtk DataFile Version 4.2\n{title}\n{}\nDATASET UNSTRUCTURED_GRID\nPOINTS {n} double\n",
        if binary { "BINARY" } else { "ASCII" }
    );
    if binary {
        o.extend_from_slice(s.as_bytes());
        for p in &mesh.positions {
            for v in p {
                o.extend_from_slice(&v.to_be_bytes());
            }
        }
        o.extend_from_slice(format!("\nCELLS {m} {}\n", 5 * m).as_bytes());
        for t in &mesh.tets {
            o.extend_from_slice(&4i32.to_be_bytes());
            for &v in t {
                o.extend_from_slice(&(v as i32).to_be_bytes());
            }
        }
        o.extend_from_slice(format!("\nCELL_TYPES {m}\n").as_bytes());
        for _ in 0..m {
            o.extend_from_slice(&10i32.to_be_bytes());
        }
        o.extend_from_slice(
            format!("\nCELL_DATA {m}\nSCALARS material int 1\nLOOKUP_TABLE default\n").as_bytes(),
        );
        for &mt in &mesh.materials {
            o.extend_from_slice(&(mt as i32).to_be_bytes());
        }
        if let Some(c) = cells.code {
            let wide = code_needs_64_bits(c);
            o.extend_from_slice(
                format!(
                    "\nSCALARS code {} 1\nLOOKUP_TABLE default\n",
                    code_type(wide)
                )
                .as_bytes(),
            );
            for &v in c {
                if wide {
                    o.extend_from_slice(&(v as i64).to_be_bytes());
                } else {
                    o.extend_from_slice(&(v as i32).to_be_bytes());
                }
            }
        }
        o.push(b'\n');
        o
    } else {
        for p in &mesh.positions {
            let _ = writeln!(s, "{} {} {}", p[0], p[1], p[2]);
        }
        let _ = writeln!(s, "CELLS {m} {}", 5 * m);
        for t in &mesh.tets {
            let _ = writeln!(s, "4 {} {} {} {}", t[0], t[1], t[2], t[3]);
        }
        let _ = writeln!(s, "CELL_TYPES {m}");
        for _ in 0..m {
            s.push_str("10\n");
        }
        let _ = write!(
            s,
            "CELL_DATA {m}\nSCALARS material int 1\nLOOKUP_TABLE default\n"
        );
        for &mt in &mesh.materials {
            let _ = writeln!(s, "{}", mt as i32);
        }
        if let Some(c) = cells.code {
            let ty = code_type(code_needs_64_bits(c));
            let _ = write!(s, "SCALARS code {ty} 1\nLOOKUP_TABLE default\n");
            for &v in c {
                let _ = writeln!(s, "{}", v as i64);
            }
        }
        s.into_bytes()
    }
}
