//! Gmsh `.msh` 2.2 and 4.1, ASCII and binary.
//!
//! resect writes one physical group per (material, code) combination, named
//! `material=<id> code=<bits>` (the bits as the partition report prints them:
//! character k = operation k), so every entity and element has exactly one
//! physical tag and a Gmsh 2.2 resave does not repeat elements. On read, a group
//! name in that form gives the material and code; otherwise the physical tag of a
//! tet's entity (4.1) or element (2.2) is the material, falling back to the
//! elementary tag. Elements of
//! lower dimension are skipped and counted; other volume elements are an error.
//! Elements are returned in element-tag order, so a written mesh reads back in
//! its own tet order.

use super::common::{
    finite, guard_count, perr, show, Cursor, Endian, Lexer, PErr, PResult, Progress,
};
use super::groups::{groups, parse_group_name, GroupName, Groups};
use super::{CellData, Location, MshFormat, RawTetMesh};
use crate::mesh::TetMesh;
use std::collections::HashMap;
use std::fmt::Write as _;

/// Node count and dimension of a Gmsh element type, `None` when unknown.
fn element_info(t: i64) -> Option<(usize, u8, &'static str)> {
    Some(match t {
        1 => (2, 1, "line"),
        2 => (3, 2, "triangle"),
        3 => (4, 2, "quadrangle"),
        4 => (4, 3, "tetrahedron"),
        5 => (8, 3, "hexahedron"),
        6 => (6, 3, "prism"),
        7 => (5, 3, "pyramid"),
        8 => (3, 1, "second-order line"),
        9 => (6, 2, "second-order triangle"),
        10 => (9, 2, "second-order quadrangle"),
        11 => (10, 3, "second-order tetrahedron"),
        12 => (27, 3, "second-order hexahedron"),
        13 => (18, 3, "second-order prism"),
        14 => (14, 3, "second-order pyramid"),
        15 => (1, 0, "point"),
        16 => (8, 2, "8-node quadrangle"),
        17 => (20, 3, "20-node hexahedron"),
        18 => (15, 3, "15-node prism"),
        19 => (13, 3, "13-node pyramid"),
        20 => (9, 2, "9-node triangle"),
        21 => (10, 2, "10-node triangle"),
        22 => (12, 2, "12-node triangle"),
        23 => (15, 2, "15-node triangle"),
        24 => (15, 2, "15-node triangle"),
        25 => (21, 2, "21-node triangle"),
        26 => (4, 1, "4-node line"),
        27 => (5, 1, "5-node line"),
        28 => (6, 1, "6-node line"),
        29 => (20, 3, "20-node tetrahedron"),
        30 => (35, 3, "35-node tetrahedron"),
        31 => (56, 3, "56-node tetrahedron"),
        92 => (64, 3, "64-node hexahedron"),
        93 => (125, 3, "125-node hexahedron"),
        _ => return None,
    })
}

/// Checks an element type: `Ok(Some(nodes))` to skip, `Ok(None)` for a tet.
fn classify(t: i64, at: Location, tag: Option<u64>) -> PResult<Option<usize>> {
    match element_info(t) {
        Some((_, 3, _)) if t == 4 => Ok(None),
        Some((_, 3, name)) => perr(
            at,
            format!(
                "mixed element types: found {name} elements (type {t}){}; \
                 only linear tetrahedra (type 4) are supported as volume elements",
                tag.map(|g| format!(", first element tag {g}"))
                    .unwrap_or_default()
            ),
        ),
        Some((n, _, _)) => Ok(Some(n)),
        None => perr(
            at,
            format!(
                "found unknown element type {t}; expected a Gmsh element type (4 for tetrahedra)"
            ),
        ),
    }
}

/// Numbers of a 4.1 file, text or binary.
trait Src {
    fn int(&mut self, what: &str) -> PResult<i64>;
    fn size(&mut self, what: &str) -> PResult<u64>;
    fn dbl(&mut self, what: &str) -> PResult<f64>;
    fn at(&self) -> Location;
    fn remaining(&self) -> usize;
    /// Smallest encoding of a number whose binary size is `b`.
    fn min_bytes(&self, b: u64) -> u64;
    fn pos(&self) -> usize;
    /// The next `n` raw bytes and their offset, for binary sources only.
    fn raw(&mut self, _n: usize, _what: &str) -> PResult<Option<(&[u8], usize)>> {
        Ok(None)
    }
}

impl Src for Lexer<'_> {
    #[inline]
    fn int(&mut self, what: &str) -> PResult<i64> {
        self.i64(what)
    }
    #[inline]
    fn size(&mut self, what: &str) -> PResult<u64> {
        self.u64(what)
    }
    #[inline]
    fn dbl(&mut self, what: &str) -> PResult<f64> {
        self.f64(what)
    }
    fn at(&self) -> Location {
        Lexer::at(self)
    }
    fn remaining(&self) -> usize {
        Lexer::remaining(self)
    }
    fn min_bytes(&self, _b: u64) -> u64 {
        2
    }
    fn pos(&self) -> usize {
        Lexer::pos(self)
    }
}

impl Src for Cursor<'_> {
    #[inline]
    fn int(&mut self, what: &str) -> PResult<i64> {
        self.i32(what).map(|v| v as i64)
    }
    #[inline]
    fn size(&mut self, what: &str) -> PResult<u64> {
        self.u64(what)
    }
    #[inline]
    fn dbl(&mut self, what: &str) -> PResult<f64> {
        let at = Cursor::at(self);
        finite(self.f64(what)?, at, what)
    }
    fn at(&self) -> Location {
        Cursor::at(self)
    }
    fn remaining(&self) -> usize {
        Cursor::remaining(self)
    }
    fn min_bytes(&self, b: u64) -> u64 {
        b
    }
    fn pos(&self) -> usize {
        self.pos
    }
    fn raw(&mut self, n: usize, what: &str) -> PResult<Option<(&[u8], usize)>> {
        let base = self.pos;
        self.take(n, what).map(|b| Some((b, base)))
    }
}

/// Node tag → index.
enum NodeMap {
    Dense(Vec<u32>),
    Sparse(HashMap<u64, u32>),
}

impl NodeMap {
    fn build(tags: &[u64], at: Location) -> PResult<NodeMap> {
        let max = tags.iter().copied().max().unwrap_or(0);
        let dense_ok = max <= (tags.len() as u64).saturating_mul(4).max(1 << 16);
        let dup = |t: u64| {
            perr(
                at,
                format!("node tag {t} is defined twice; expected every node tag once"),
            )
        };
        if dense_ok {
            let mut v = vec![u32::MAX; max as usize + 1];
            for (i, &t) in tags.iter().enumerate() {
                let slot = &mut v[t as usize];
                if *slot != u32::MAX {
                    return dup(t);
                }
                *slot = i as u32;
            }
            Ok(NodeMap::Dense(v))
        } else {
            let mut m = HashMap::with_capacity(tags.len());
            for (i, &t) in tags.iter().enumerate() {
                if m.insert(t, i as u32).is_some() {
                    return dup(t);
                }
            }
            Ok(NodeMap::Sparse(m))
        }
    }

    #[inline]
    fn get(&self, t: u64) -> Option<u32> {
        match self {
            NodeMap::Dense(v) => v.get(t as usize).copied().filter(|&i| i != u32::MAX),
            NodeMap::Sparse(m) => m.get(&t).copied(),
        }
    }
}

/// Tets in file order (structure of arrays: no per-element tuple copies).
#[derive(Default)]
struct Elems {
    tags: Vec<u64>,
    tets: Vec<[u64; 4]>,
    mats: Vec<u32>,
    codes: Vec<u64>,
}

impl Elems {
    #[inline(always)]
    fn push(&mut self, tag: u64, t: [u64; 4], m: u32, c: Option<u64>) {
        self.tags.push(tag);
        self.tets.push(t);
        self.mats.push(m);
        self.codes.push(c.unwrap_or(0));
    }
    fn len(&self) -> usize {
        self.tets.len()
    }
    fn is_empty(&self) -> bool {
        self.tets.is_empty()
    }
    fn reserve(&mut self, n: usize) {
        self.tags.reserve(n);
        self.tets.reserve(n);
        self.mats.reserve(n);
        self.codes.reserve(n);
    }
}

#[derive(Default)]
struct State {
    version: u8, // 2 or 4
    binary: bool,
    /// Volume physical tag → what its name says.
    groups: HashMap<i64, GroupName>,
    /// Volume entity tag → physical tags.
    volumes: HashMap<i64, Vec<i64>>,
    node_tags: Vec<u64>,
    positions: Vec<[f64; 3]>,
    nodes_at: Option<Location>,
    map: Option<NodeMap>,
    /// Tets as node indices with their element tags, materials and codes.
    elems: Elems,
    has_code: bool,
    ignored: usize,
    saw_elements: bool,
}

/// Reads a `.msh` file from memory.
pub(crate) fn read(data: &[u8], progress: &Progress) -> PResult<RawTetMesh> {
    let mut l = Lexer::new(data, None);
    let first = match l.token() {
        None => return perr(Location::Line(1), "empty file; expected \"$MeshFormat\""),
        Some(t) => t,
    };
    if first != b"$MeshFormat" {
        return perr(
            l.at(),
            format!(
                "found {}, expected \"$MeshFormat\" (not a Gmsh file?)",
                show(first)
            ),
        );
    }
    let mut st = State::default();
    let ver = l.expect("the format version (2.2 or 4.1)")?;
    st.version = match ver {
        b"4.1" => 4,
        b"2.2" | b"2.1" | b"2.0" | b"2" => 2,
        _ => {
            return perr(
                l.at(),
                format!(
                    "found format version {}, expected 2.2 or 4.1 (re-export the mesh with Gmsh as version 4.1)",
                    show(ver)
                ),
            )
        }
    };
    let ft = l.u64("the file type (0 ASCII, 1 binary)")?;
    st.binary = match ft {
        0 => false,
        1 => true,
        _ => {
            return perr(
                l.at(),
                format!("found file type {ft}, expected 0 (ASCII) or 1 (binary)"),
            )
        }
    };
    let ds = l.u64("the data size")?;
    if ds != 8 {
        return perr(
            l.at(),
            format!("found data size {ds}, expected 8 (size_t and double of 8 bytes)"),
        );
    }
    if st.binary {
        l.set_byte_mode(true);
        l.skip_line();
        let pos = l.pos();
        let mut c = Cursor::new(data, pos, Endian::Little);
        let marker = c.take(4, "the binary endianness marker (int 1)")?;
        match marker {
            [1, 0, 0, 0] => {}
            [0, 0, 0, 1] => {
                return perr(
                    Location::Byte(pos),
                    "binary endianness marker reads 16777216: the file is big-endian; expected little-endian data (int 1 as 01 00 00 00)",
                )
            }
            m => {
                return perr(
                    Location::Byte(pos),
                    format!(
                        "found endianness marker bytes {m:02x?}, expected the int 1 (01 00 00 00)"
                    ),
                )
            }
        }
        l.set_pos(c.pos);
    }
    l.keyword("$EndMeshFormat")?;
    while let Some(tok) = l.token() {
        let at = l.at();
        match tok {
            b"$PhysicalNames" => physical_names(&mut l, &mut st)?,
            b"$Entities" if st.version == 4 => {
                if st.binary {
                    let mut c = Cursor::new(data, l.pos(), Endian::Little);
                    skip_newline(&mut c);
                    entities(&mut c, &mut st)?;
                    l.set_pos(c.pos);
                } else {
                    entities(&mut l, &mut st)?;
                }
                l.keyword("$EndEntities")?;
            }
            b"$Nodes" => {
                if st.nodes_at.is_some() {
                    return perr(at, "a second $Nodes section; expected one");
                }
                st.nodes_at = Some(at);
                if st.version == 4 {
                    if st.binary {
                        let mut c = Cursor::new(data, l.pos(), Endian::Little);
                        skip_newline(&mut c);
                        nodes41(&mut c, &mut st, progress)?;
                        l.set_pos(c.pos);
                    } else {
                        nodes41(&mut l, &mut st, progress)?;
                    }
                } else {
                    nodes22(&mut l, data, &mut st, progress)?;
                }
                l.keyword("$EndNodes")?;
                st.map = Some(NodeMap::build(&st.node_tags, at)?);
            }
            b"$Elements" => {
                if st.saw_elements {
                    return perr(at, "a second $Elements section; expected one");
                }
                st.saw_elements = true;
                if st.map.is_none() {
                    return perr(
                        at,
                        "found $Elements before $Nodes; expected the nodes first",
                    );
                }
                if st.version == 4 {
                    if st.binary {
                        let mut c = Cursor::new(data, l.pos(), Endian::Little);
                        skip_newline(&mut c);
                        elements41(&mut c, &mut st, progress)?;
                        l.set_pos(c.pos);
                    } else {
                        elements41(&mut l, &mut st, progress)?;
                    }
                } else {
                    elements22(&mut l, data, &mut st, progress)?;
                }
                l.keyword("$EndElements")?;
            }
            t if t.starts_with(b"$") && !t.starts_with(b"$End") => {
                // Unknown section (NodeData, Periodic, ...): skip to its end marker.
                let mut end = b"$End".to_vec();
                end.extend_from_slice(&t[1..]);
                let rest = l.rest();
                match find(rest, &end) {
                    Some(off) => l.set_pos(l.pos() + off + end.len()),
                    None => {
                        return perr(
                            at,
                            format!(
                                "section {} has no {}; the file is truncated",
                                show(t),
                                show(&end)
                            ),
                        )
                    }
                }
            }
            t => {
                return perr(
                    at,
                    format!(
                        "found {}, expected a section header such as \"$Nodes\" or \"$Elements\"",
                        show(t)
                    ),
                )
            }
        }
    }
    if st.nodes_at.is_none() {
        return perr(
            l.at(),
            "end of file without a $Nodes section; expected nodes",
        );
    }
    if !st.saw_elements {
        return perr(
            l.at(),
            "end of file without an $Elements section; expected tetrahedra",
        );
    }
    if st.elems.is_empty() {
        return perr(
            l.at(),
            format!(
                "the file has no tetrahedra ({} other element(s) skipped); expected at least one element of type 4",
                st.ignored
            ),
        );
    }
    let mut e = st.elems;
    if !e.tags.windows(2).all(|w| w[0] <= w[1]) {
        let mut order: Vec<usize> = (0..e.len()).collect();
        order.sort_by_key(|&i| e.tags[i]);
        e.tets = order.iter().map(|&i| e.tets[i]).collect();
        e.mats = order.iter().map(|&i| e.mats[i]).collect();
        e.codes = order.iter().map(|&i| e.codes[i]).collect();
    }
    Ok(RawTetMesh {
        positions: st.positions,
        tets: e.tets,
        materials: e.mats,
        codes: st.has_code.then_some(e.codes),
        code_ops: st.groups.values().map(|g| g.width).max().unwrap_or(0),
        ignored_elements: st.ignored,
        ..Default::default()
    })
}

fn skip_newline(c: &mut Cursor<'_>) {
    if c.data.get(c.pos) == Some(&b'\r') {
        c.pos += 1;
    }
    if c.data.get(c.pos) == Some(&b'\n') {
        c.pos += 1;
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    if needle.is_empty() || hay.len() < needle.len() {
        return None;
    }
    hay.windows(needle.len()).position(|w| w == needle)
}

fn physical_names(l: &mut Lexer<'_>, st: &mut State) -> PResult<()> {
    let n = l.u64("the number of physical names")?;
    let n = guard_count(n, 6, l.remaining(), l.at(), "physical names")?;
    for _ in 0..n {
        let dim = l.i64("a physical dimension")?;
        let tag = l.i64("a physical tag")?;
        let at = l.at();
        let rest = l.rest_of_line();
        let s = std::str::from_utf8(rest).map_err(|_| PErr {
            at,
            msg: format!("physical name {} is not valid UTF-8", show(rest)),
        })?;
        let s = s.trim();
        let name = s
            .strip_prefix('"')
            .and_then(|x| x.strip_suffix('"'))
            .ok_or_else(|| PErr {
                at,
                msg: format!(
                    "found {}, expected a quoted physical name",
                    show(s.as_bytes())
                ),
            })?;
        if dim == 3 {
            st.groups.insert(tag, parse_group_name(name));
        }
    }
    l.keyword("$EndPhysicalNames")
}

fn entities<S: Src>(s: &mut S, st: &mut State) -> PResult<()> {
    let mut counts = [0u64; 4];
    for (d, c) in counts.iter_mut().enumerate() {
        *c = s.size(
            [
                "the number of points",
                "the number of curves",
                "the number of surfaces",
                "the number of volumes",
            ][d],
        )?;
    }
    for (dim, &count) in counts.iter().enumerate() {
        let min = s.min_bytes(8) * if dim == 0 { 4 } else { 8 };
        let count = guard_count(count, min, s.remaining(), s.at(), "entities")?;
        for _ in 0..count {
            let tag = s.int("an entity tag")?;
            let nbox = if dim == 0 { 3 } else { 6 };
            for _ in 0..nbox {
                s.dbl("an entity bounding-box coordinate")?;
            }
            let np = s.size("the number of physical tags")?;
            let np = guard_count(np, s.min_bytes(4), s.remaining(), s.at(), "physical tags")?;
            let mut phys = Vec::with_capacity(np);
            for _ in 0..np {
                phys.push(s.int("a physical tag")?);
            }
            if dim > 0 {
                let nb = s.size("the number of bounding entities")?;
                let nb = guard_count(
                    nb,
                    s.min_bytes(4),
                    s.remaining(),
                    s.at(),
                    "bounding entities",
                )?;
                for _ in 0..nb {
                    s.int("a bounding entity tag")?;
                }
            }
            if dim == 3 {
                st.volumes.insert(tag, phys);
            }
        }
    }
    Ok(())
}

fn nodes41<S: Src>(s: &mut S, st: &mut State, progress: &Progress) -> PResult<()> {
    let nblocks = s.size("the number of node blocks")?;
    let total = s.size("the number of nodes")?;
    let at = s.at();
    let total = guard_count(total, s.min_bytes(8) * 4, s.remaining(), at, "nodes")?;
    s.size("the smallest node tag")?;
    s.size("the largest node tag")?;
    let nblocks = guard_count(
        nblocks,
        s.min_bytes(4) * 4,
        s.remaining(),
        s.at(),
        "node blocks",
    )?;
    st.node_tags.reserve(total);
    st.positions.reserve(total);
    for _ in 0..nblocks {
        let dim = s.int("the entity dimension of a node block")?;
        s.int("the entity tag of a node block")?;
        let param = s.int("the parametric flag of a node block")?;
        let n = s.size("the number of nodes in the block")?;
        let bat = s.at();
        let nparam = if param != 0 {
            dim.clamp(0, 3) as u64
        } else {
            0
        };
        let n = guard_count(
            n,
            s.min_bytes(8) * (4 + nparam),
            s.remaining(),
            bat,
            "nodes in the block",
        )?;
        if st.node_tags.len() + n > total {
            return perr(
                bat,
                format!(
                    "node blocks hold more than the {total} nodes the $Nodes header announced; expected the counts to agree"
                ),
            );
        }
        let first = st.node_tags.len();
        for _ in 0..n {
            st.node_tags.push(s.size("a node tag")?);
        }
        for _ in 0..n {
            let x = s.dbl("a node x coordinate")?;
            let y = s.dbl("a node y coordinate")?;
            let z = s.dbl("a node z coordinate")?;
            for _ in 0..nparam {
                s.dbl("a parametric node coordinate")?;
            }
            st.positions.push([x, y, z]);
            if st.positions.len().is_multiple_of(65536) {
                progress.set(s.pos());
            }
        }
        debug_assert_eq!(st.positions.len() - first, n);
    }
    if st.node_tags.len() != total {
        return perr(
            at,
            format!(
                "the $Nodes header announced {total} nodes, the blocks hold {}; expected the counts to agree",
                st.node_tags.len()
            ),
        );
    }
    Ok(())
}

fn entity_material(st: &State, tag: i64, at: Location) -> PResult<(u32, Option<u64>)> {
    let phys = st.volumes.get(&tag).map(Vec::as_slice).unwrap_or(&[]);
    resolve_material(st, phys, tag, at)
}

/// Material and code of tets with physical tags `phys`: a named group says both;
/// else the first unnamed non-zero physical tag is the material, else `fallback`
/// (the elementary tag).
fn resolve_material(
    st: &State,
    phys: &[i64],
    fallback: i64,
    at: Location,
) -> PResult<(u32, Option<u64>)> {
    let mut named = None;
    let mut tagged = None;
    let mut code = None;
    for &p in phys {
        let g = st.groups.get(&p).copied().unwrap_or_default();
        named = named.or(g.material);
        code = code.or(g.code);
        if g == GroupName::default() && p != 0 {
            tagged = tagged.or(Some(p));
        }
    }
    let m = named.map(i64::from).or(tagged).unwrap_or(fallback);
    let m = u32::try_from(m).or_else(|_| {
        perr(
            at,
            format!("found material (physical or entity tag) {m}, expected a tag ≥ 0"),
        )
    })?;
    Ok((m, code))
}

#[inline]
fn lookup(st: &State, tag: u64, at: Location, elem: u64) -> PResult<u64> {
    match st.map.as_ref().and_then(|m| m.get(tag)) {
        Some(i) => Ok(i as u64),
        None => missing_node(st, tag, at, elem),
    }
}

#[cold]
fn missing_node(st: &State, tag: u64, at: Location, elem: u64) -> PResult<u64> {
    perr(
        at,
        format!(
            "element {elem} refers to node {tag}, which $Nodes does not define; expected one of the {} node tags",
            st.node_tags.len()
        ),
    )
}

/// Binary fast path: `n` tets of 5 little-endian u64 (tag, 4 node tags).
fn tet_block(
    block: &[u8],
    base: usize,
    st: &mut State,
    mat: u32,
    code: Option<u64>,
) -> PResult<()> {
    let rd = |ch: &[u8], k: usize| {
        let mut a = [0u8; 8];
        a.copy_from_slice(&ch[8 * k..8 * k + 8]);
        u64::from_le_bytes(a)
    };
    for (i, ch) in block.chunks_exact(40).enumerate() {
        let tag = rd(ch, 0);
        let mut t = [0u64; 4];
        for k in 0..4 {
            t[k] = lookup(
                st,
                rd(ch, k + 1),
                Location::Byte(base + 40 * i + 8 * (k + 1)),
                tag,
            )?;
        }
        st.elems.push(tag, t, mat, code);
    }
    Ok(())
}

fn elements41<S: Src>(s: &mut S, st: &mut State, progress: &Progress) -> PResult<()> {
    let nblocks = s.size("the number of element blocks")?;
    let total = s.size("the number of elements")?;
    let tat = s.at();
    let total = guard_count(total, s.min_bytes(8) * 2, s.remaining(), tat, "elements")?;
    s.size("the smallest element tag")?;
    s.size("the largest element tag")?;
    let nblocks = guard_count(
        nblocks,
        s.min_bytes(4) * 4,
        s.remaining(),
        s.at(),
        "element blocks",
    )?;
    let mut seen = 0usize;
    for _ in 0..nblocks {
        let dim = s.int("the entity dimension of an element block")?;
        let etag = s.int("the entity tag of an element block")?;
        let ty = s.int("the element type of an element block")?;
        let tyat = s.at();
        let n = s.size("the number of elements in the block")?;
        let bat = s.at();
        let skip = classify(ty, tyat, None)?;
        let nn = skip.unwrap_or(4) as u64;
        let n = guard_count(
            n,
            s.min_bytes(8) * (1 + nn),
            s.remaining(),
            bat,
            "elements in the block",
        )?;
        seen += n;
        if seen > total {
            return perr(
                bat,
                format!("element blocks hold more than the {total} elements the $Elements header announced; expected the counts to agree"),
            );
        }
        if let Some(nn) = skip {
            for _ in 0..n * (nn + 1) {
                s.size("a node tag")?;
            }
            st.ignored += n;
            continue;
        }
        if dim != 3 {
            return perr(
                tyat,
                format!("tetrahedra in an entity of dimension {dim}; expected 3"),
            );
        }
        let (mat, code) = entity_material(st, etag, bat)?;
        st.has_code |= code.is_some();
        st.elems.reserve(n);
        if let Some((block, base)) = s.raw(n * 40, "tetrahedra")? {
            tet_block(block, base, st, mat, code)?;
            progress.set(s.pos());
            continue;
        }
        for _ in 0..n {
            let tag = s.size("an element tag")?;
            let mut t = [0u64; 4];
            for v in t.iter_mut() {
                let nt = s.size("a node tag of a tetrahedron")?;
                *v = lookup(st, nt, s.at(), tag)?;
            }
            st.elems.push(tag, t, mat, code);
            if st.elems.len().is_multiple_of(65536) {
                progress.set(s.pos());
            }
        }
    }
    if seen != total {
        return perr(
            tat,
            format!("the $Elements header announced {total} elements, the blocks hold {seen}; expected the counts to agree"),
        );
    }
    Ok(())
}

fn nodes22(l: &mut Lexer<'_>, data: &[u8], st: &mut State, progress: &Progress) -> PResult<()> {
    let n = l.u64("the number of nodes")?;
    let at = l.at();
    let min = if st.binary { 28 } else { 8 };
    let n = guard_count(n, min, l.remaining(), at, "nodes")?;
    st.node_tags.reserve(n);
    st.positions.reserve(n);
    if st.binary {
        l.skip_line();
        let mut c = Cursor::new(data, l.pos(), Endian::Little);
        for _ in 0..n {
            let tag = c.i32("a node tag")?;
            let tat = c.at();
            if tag < 0 {
                return perr(tat, format!("found node tag {tag}, expected a tag ≥ 0"));
            }
            let x = c.f64("a node x coordinate")?;
            let y = c.f64("a node y coordinate")?;
            let z = c.f64("a node z coordinate")?;
            for v in [x, y, z] {
                finite(v, tat, "a node coordinate")?;
            }
            st.node_tags.push(tag as u64);
            st.positions.push([x, y, z]);
        }
        l.set_pos(c.pos);
    } else {
        for i in 0..n {
            st.node_tags.push(l.u64("a node tag")?);
            let x = l.f64("a node x coordinate")?;
            let y = l.f64("a node y coordinate")?;
            let z = l.f64("a node z coordinate")?;
            st.positions.push([x, y, z]);
            if i % 65536 == 0 {
                progress.set(l.pos());
            }
        }
    }
    Ok(())
}

fn elements22(l: &mut Lexer<'_>, data: &[u8], st: &mut State, progress: &Progress) -> PResult<()> {
    let n = l.u64("the number of elements")?;
    let at = l.at();
    let n = guard_count(n, 8, l.remaining(), at, "elements")?;
    if st.binary {
        l.skip_line();
        let mut c = Cursor::new(data, l.pos(), Endian::Little);
        let mut done = 0usize;
        while done < n {
            let hat = c.at();
            let ty = c.i32("an element type")? as i64;
            let count = c.i32("the number of elements in a block")?;
            let ntags = c.i32("the number of tags")?;
            if count <= 0 || ntags < 0 {
                return perr(
                    hat,
                    format!("found an element block of {count} elements with {ntags} tags; expected positive counts"),
                );
            }
            let skip = classify(ty, hat, None)?;
            let nn = skip.unwrap_or(4);
            let count = guard_count(
                count as u64,
                4 * (1 + ntags as u64 + nn as u64),
                c.remaining(),
                hat,
                "elements in the block",
            )?;
            done += count;
            if done > n {
                return perr(hat, format!("element blocks hold more than the {n} elements announced; expected the counts to agree"));
            }
            for _ in 0..count {
                let eat = c.at();
                let tag = c.i32("an element tag")?;
                let mut tags = [0i64; 2];
                for k in 0..ntags as usize {
                    let v = c.i32("an element tag")? as i64;
                    if k < 2 {
                        tags[k] = v;
                    }
                }
                if skip.is_some() {
                    c.take(4 * nn, "element nodes")?;
                    st.ignored += 1;
                    continue;
                }
                let mut t = [0u64; 4];
                for v in t.iter_mut() {
                    let nat = c.at();
                    let nt = c.i32("a node tag of a tetrahedron")?;
                    if nt < 0 {
                        return perr(nat, format!("found node tag {nt}, expected a tag ≥ 0"));
                    }
                    *v = lookup(st, nt as u64, nat, tag as u64)?;
                }
                let (mat, code) = material22(st, &tags[..(ntags as usize).min(2)], eat)?;
                st.has_code |= code.is_some();
                st.elems.push(tag.max(0) as u64, t, mat, code);
            }
        }
        l.set_pos(c.pos);
    } else {
        for i in 0..n {
            let tag = l.u64("an element tag")?;
            let ty = l.i64("an element type")?;
            let tyat = l.at();
            let skip = classify(ty, tyat, Some(tag))?;
            let ntags = l.u64("the number of element tags")?;
            let ntags = guard_count(ntags, 2, l.remaining(), l.at(), "element tags")?;
            let mut tags = Vec::with_capacity(ntags.min(8));
            for _ in 0..ntags {
                tags.push(l.i64("an element tag")?);
            }
            if let Some(nn) = skip {
                for _ in 0..nn {
                    l.u64("a node tag")?;
                }
                st.ignored += 1;
                continue;
            }
            let mut t = [0u64; 4];
            for v in t.iter_mut() {
                let nt = l.u64("a node tag of a tetrahedron")?;
                *v = lookup(st, nt, l.at(), tag)?;
            }
            let (mat, code) = material22(st, &tags[..tags.len().min(2)], tyat)?;
            st.has_code |= code.is_some();
            st.elems.push(tag, t, mat, code);
            if i % 65536 == 0 {
                progress.set(l.pos());
            }
        }
    }
    Ok(())
}

/// Material and code of a 2.2 element from its (physical, elementary) tags.
fn material22(st: &State, tags: &[i64], at: Location) -> PResult<(u32, Option<u64>)> {
    match tags {
        [] => Ok((0, None)),
        [p] => resolve_material(st, tags, *p, at),
        [p, e, ..] => resolve_material(st, std::slice::from_ref(p), *e, at),
    }
}

fn physical_names_text(g: &Groups) -> String {
    let mut s = format!("$PhysicalNames\n{}\n", g.keys.len());
    for (tag, name) in g.tags.iter().zip(&g.names) {
        let _ = writeln!(s, "3 {tag} \"{name}\"");
    }
    s.push_str("$EndPhysicalNames\n");
    s
}

/// Encodes a mesh (the caller checked array lengths).
pub(crate) fn write(
    mesh: &TetMesh,
    cells: CellData<'_>,
    format: MshFormat,
) -> Result<Vec<u8>, String> {
    if let Some(&m) = mesh.materials.iter().find(|&&m| m > i32::MAX as u32) {
        return Err(format!(
            "material {m} does not fit a Gmsh tag (at most {})",
            i32::MAX
        ));
    }
    let n = mesh.positions.len();
    if n >= i32::MAX as usize || mesh.tets.len() >= i32::MAX as usize {
        return Err("too many nodes or elements for Gmsh tags".into());
    }
    match format {
        MshFormat::Ascii41 => Ok(write41(mesh, cells, false)),
        MshFormat::Binary41 => Ok(write41(mesh, cells, true)),
        MshFormat::Ascii22 => Ok(write22(mesh, cells, false)),
        MshFormat::Binary22 => Ok(write22(mesh, cells, true)),
    }
}

struct Out {
    buf: Vec<u8>,
    binary: bool,
}

impl Out {
    fn text(&mut self, s: &str) {
        self.buf.extend_from_slice(s.as_bytes());
    }
    /// A number followed by `sep` in text mode.
    fn int(&mut self, v: i32, sep: char) {
        if self.binary {
            self.buf.extend_from_slice(&v.to_le_bytes());
        } else {
            let mut s = String::new();
            let _ = write!(s, "{v}{sep}");
            self.text(&s);
        }
    }
    fn size(&mut self, v: u64, sep: char) {
        if self.binary {
            self.buf.extend_from_slice(&v.to_le_bytes());
        } else {
            let mut s = String::new();
            let _ = write!(s, "{v}{sep}");
            self.text(&s);
        }
    }
    fn dbl(&mut self, v: f64, sep: char) {
        if self.binary {
            self.buf.extend_from_slice(&v.to_le_bytes());
        } else {
            let mut s = String::new();
            let _ = write!(s, "{v}{sep}");
            self.text(&s);
        }
    }
    fn end_binary(&mut self) {
        if self.binary {
            self.buf.push(b'\n');
        }
    }
}

/// A new output with the `$MeshFormat` header of `version` (and, in binary files,
/// the endianness marker `1`), up to the line that ends the marker.
fn start_file(version: &str, binary: bool, capacity: usize) -> Out {
    let mut o = Out {
        buf: Vec::with_capacity(capacity),
        binary,
    };
    o.text(&format!("$MeshFormat\n{version} {} 8\n", binary as u8));
    if binary {
        o.buf.extend_from_slice(&1i32.to_le_bytes());
        o.buf.push(b'\n');
    }
    o
}

fn write41(mesh: &TetMesh, cells: CellData<'_>, binary: bool) -> Vec<u8> {
    let n = mesh.positions.len();
    let m = mesh.tets.len();
    let cap = if binary {
        32 * n + 40 * m + 4096
    } else {
        64 * n + 48 * m + 4096
    };
    let mut o = start_file("4.1", binary, cap);
    o.text("$EndMeshFormat\n");
    let groups = groups(mesh, cells);
    o.text(&physical_names_text(&groups));
    o.text("$Entities\n");
    let bb = mesh.bounds();
    for c in [0u64, 0, 0] {
        o.size(c, ' ');
    }
    o.size(groups.keys.len() as u64, '\n');
    for (g, &tag) in groups.tags.iter().enumerate() {
        o.int(g as i32 + 1, ' ');
        for v in [
            bb.min[0], bb.min[1], bb.min[2], bb.max[0], bb.max[1], bb.max[2],
        ] {
            o.dbl(v, ' ');
        }
        o.size(1, ' ');
        o.int(tag, ' ');
        o.size(0, '\n');
    }
    o.end_binary();
    o.text("$EndEntities\n$Nodes\n");
    o.size(1, ' ');
    o.size(n as u64, ' ');
    o.size(1, ' ');
    o.size(n as u64, '\n');
    o.int(3, ' ');
    o.int(1, ' ');
    o.int(0, ' ');
    o.size(n as u64, '\n');
    for i in 0..n {
        o.size(i as u64 + 1, '\n');
    }
    for p in &mesh.positions {
        o.dbl(p[0], ' ');
        o.dbl(p[1], ' ');
        o.dbl(p[2], '\n');
    }
    o.end_binary();
    o.text("$EndNodes\n$Elements\n");
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); groups.keys.len()];
    for (t, &g) in groups.of.iter().enumerate() {
        members[g as usize].push(t as u32);
    }
    o.size(groups.keys.len() as u64, ' ');
    o.size(m as u64, ' ');
    o.size(1, ' ');
    o.size(m as u64, '\n');
    for (g, ts) in members.iter().enumerate() {
        o.int(3, ' ');
        o.int(g as i32 + 1, ' ');
        o.int(4, ' ');
        o.size(ts.len() as u64, '\n');
        for &t in ts {
            let v = mesh.tets[t as usize];
            o.size(t as u64 + 1, ' ');
            o.size(v[0] as u64 + 1, ' ');
            o.size(v[1] as u64 + 1, ' ');
            o.size(v[2] as u64 + 1, ' ');
            o.size(v[3] as u64 + 1, '\n');
        }
    }
    o.end_binary();
    o.text("$EndElements\n");
    o.buf
}

fn write22(mesh: &TetMesh, cells: CellData<'_>, binary: bool) -> Vec<u8> {
    let groups = groups(mesh, cells);
    let n = mesh.positions.len();
    let m = mesh.tets.len();
    let cap = if binary {
        28 * n + 28 * m + 256
    } else {
        64 * n + 48 * m + 256
    };
    let mut o = start_file("2.2", binary, cap);
    o.text("$EndMeshFormat\n");
    o.text(&physical_names_text(&groups));
    o.text(&format!("$Nodes\n{n}\n"));
    for (i, p) in mesh.positions.iter().enumerate() {
        o.int(i as i32 + 1, ' ');
        o.dbl(p[0], ' ');
        o.dbl(p[1], ' ');
        o.dbl(p[2], '\n');
    }
    o.end_binary();
    o.text(&format!("$EndNodes\n$Elements\n{m}\n"));
    if binary {
        o.int(4, ' ');
        o.int(m as i32, ' ');
        o.int(2, ' ');
    }
    for (t, v) in mesh.tets.iter().enumerate() {
        let g = groups.of[t] as usize;
        o.int(t as i32 + 1, ' ');
        if !binary {
            o.text("4 2 ");
        }
        o.int(groups.tags[g], ' ');
        o.int(g as i32 + 1, ' ');
        o.int(v[0] as i32 + 1, ' ');
        o.int(v[1] as i32 + 1, ' ');
        o.int(v[2] as i32 + 1, ' ');
        o.int(v[3] as i32 + 1, '\n');
    }
    o.end_binary();
    o.text("$EndElements\n");
    o.buf
}
