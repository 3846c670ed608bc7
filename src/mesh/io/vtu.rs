//! VTK XML `.vtu` unstructured grids: inline `ascii` or base64 `binary` arrays and
//! `appended` data (raw or base64), uncompressed or compressed with zlib, LZ4 or
//! LZMA (see [`vtu_blocks`]). Cell arrays give materials (the first of
//! [`super::vtk::MATERIAL_ARRAYS`] present) and codes (`code`).
//!
//! The XML subset parsed here is what VTK writes: elements, quoted attributes,
//! text, comments and processing instructions.

use super::common::{
    base64_encode, perr, require_utf8, show, Cursor, Endian, Lexer, PErr, PResult,
};
use super::vtk::{decode, type_info, CellPick, Locs, Nums};
use super::vtu_blocks::{self, Appended, Compressor, Layout};
use super::{CellData, Location, RawTetMesh};
use crate::mesh::TetMesh;
use std::fmt::Write as _;

#[derive(Debug)]
pub(super) struct Tag<'a> {
    pub name: &'a str,
    attrs: Vec<(&'a str, String)>,
    pub line: usize,
    /// Byte range of the text up to the next tag.
    text: (usize, usize),
    pub closing: bool,
    pub self_closing: bool,
}

impl Tag<'_> {
    pub(super) fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| *a == k)
            .map(|(_, v)| v.as_str())
    }
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Splits the document into tags (with the text following each).
fn tags(s: &str) -> PResult<Vec<Tag<'_>>> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut line = 1;
    let count_lines = |from: usize, to: usize| b[from..to].iter().filter(|&&c| c == b'\n').count();
    while let Some(off) = s[i..].find('<') {
        line += count_lines(i, i + off);
        i += off;
        let rest = &s[i..];
        let skip_to = |pat: &str, what: &str| -> PResult<usize> {
            rest.find(pat).map(|e| e + pat.len()).ok_or_else(|| PErr {
                at: Location::Line(line),
                msg: format!("unterminated {what}; expected \"{pat}\" (the file is truncated)"),
            })
        };
        if rest.starts_with("<!--") {
            let e = skip_to("-->", "comment")?;
            line += count_lines(i, i + e);
            i += e;
            continue;
        }
        if rest.starts_with("<?") || rest.starts_with("<!") {
            let e = skip_to(">", "declaration")?;
            line += count_lines(i, i + e);
            i += e;
            continue;
        }
        let e = skip_to(">", "tag")?;
        let inner = &rest[1..e - 1];
        let tag_line = line;
        line += count_lines(i, i + e);
        i += e;
        let closing = inner.starts_with('/');
        let inner = inner.trim_start_matches('/');
        let self_closing = inner.ends_with('/');
        let inner = inner.trim_end_matches('/');
        let name_end = inner
            .find(|c: char| c.is_whitespace())
            .unwrap_or(inner.len());
        let name = &inner[..name_end];
        if name.is_empty() {
            return perr(
                Location::Line(tag_line),
                "found an empty tag name; expected an XML element",
            );
        }
        let mut attrs = Vec::new();
        let mut a = inner[name_end..].trim_start();
        while !a.is_empty() {
            let eq = a.find('=').ok_or_else(|| PErr {
                at: Location::Line(tag_line),
                msg: format!(
                    "malformed attribute {:?} in <{name}>; expected name=\"value\"",
                    a
                ),
            })?;
            let key = a[..eq].trim();
            let v = a[eq + 1..].trim_start();
            let q = v
                .chars()
                .next()
                .filter(|c| *c == '"' || *c == '\'')
                .ok_or_else(|| PErr {
                    at: Location::Line(tag_line),
                    msg: format!(
                        "attribute {key} of <{name}> is not quoted; expected name=\"value\""
                    ),
                })?;
            let close = v[1..].find(q).ok_or_else(|| PErr {
                at: Location::Line(tag_line),
                msg: format!("attribute {key} of <{name}> has no closing quote"),
            })?;
            attrs.push((key, unescape(&v[1..1 + close])));
            a = v[close + 2..].trim_start();
        }
        let text_end = s[i..].find('<').map(|o| i + o).unwrap_or(s.len());
        out.push(Tag {
            name,
            attrs,
            line: tag_line,
            text: (i, text_end),
            closing,
            self_closing,
        });
    }
    Ok(out)
}

pub(super) struct Ctx<'a> {
    data: &'a [u8],
    layout: Layout,
    appended: Option<Appended<'a>>,
}

/// The NUL-terminated strings of a `UInt8` field-data array (the legend's texts).
fn field_texts(cx: &Ctx<'_>, t: &Tag<'_>, name: &str) -> PResult<Vec<String>> {
    let at = Location::Line(t.line);
    let n = t.attr("NumberOfTuples").unwrap_or("0");
    let n = n.trim().parse::<u64>().map_err(|_| PErr {
        at,
        msg: format!("found NumberOfTuples={n:?} in field data {name:?}, expected a count"),
    })?;
    let (bytes, _) = data_array(cx, t, n, name)?;
    let bytes: Vec<u8> = (0..bytes.len())
        .map(|i| match bytes.int(i) {
            Some(b @ 0..=255) => Ok(b as u8),
            _ => perr(
                at,
                format!(
                    "field data {name:?}: value {} is not a byte; expected NUL-terminated text",
                    i + 1
                ),
            ),
        })
        .collect::<PResult<_>>()?;
    let mut texts: Vec<String> = bytes
        .split(|&b| b == 0)
        .map(|s| String::from_utf8_lossy(s).into_owned())
        .collect();
    // The last string's NUL leaves an empty tail.
    if bytes.last() == Some(&0) {
        texts.pop();
    }
    Ok(texts)
}

pub(super) fn data_array(
    cx: &Ctx<'_>,
    t: &Tag<'_>,
    count: u64,
    what: &str,
) -> PResult<(Nums, Locs)> {
    let at = Location::Line(t.line);
    let ty = t.attr("type").ok_or_else(|| PErr {
        at,
        msg: format!("DataArray {what} has no type attribute; expected e.g. type=\"Float64\""),
    })?;
    let info = type_info(ty.as_bytes()).ok_or_else(|| PErr {
        at,
        msg: format!("found DataArray type {ty:?}, expected Int8…UInt64, Float32 or Float64"),
    })?;
    let format = t.attr("format").unwrap_or("ascii");
    let (s, e) = t.text;
    let text = &cx.data[s..e];
    match format {
        "ascii" => {
            let found = text.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty()).count();
            if (found as u64) < count {
                return perr(at, format!("DataArray {what} holds {found} values, expected {count} (counts disagree or the file is truncated)"));
            }
            let n = count as usize;
            let mut l = Lexer::new(&cx.data[..e], None);
            l.set_pos(s);
            let mut lines = Vec::with_capacity(n);
            let line = |l: &Lexer<'_>| match l.at() {
                Location::Line(x) => x as u32,
                Location::Byte(_) => 0,
            };
            let nums = if info.1 {
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    v.push(l.f64(what)?);
                    lines.push(line(&l));
                }
                Nums::F(v)
            } else {
                let mut v = Vec::with_capacity(n);
                for _ in 0..n {
                    v.push(l.i64(what)?);
                    lines.push(line(&l));
                }
                Nums::I(v)
            };
            if let Some(x) = l.token() {
                return perr(
                    l.at(),
                    format!("found {} after the {n} values of {what}; expected exactly {n} (counts disagree)", show(x)),
                );
            }
            Ok((nums, Locs::Lines(lines)))
        }
        "binary" => {
            let bytes = vtu_blocks::inline(text, cx.layout, at, what)?;
            binary_values(&bytes, cx.layout.endian, info, count, at, what)
        }
        "appended" => {
            let app = cx.appended.as_ref().ok_or_else(|| PErr {
                at,
                msg: format!("DataArray {what} is appended, but the file has no <AppendedData>"),
            })?;
            let offset = t.attr("offset").unwrap_or("");
            let offset = offset.trim().parse::<u64>().map_err(|_| PErr {
                at,
                msg: format!("DataArray {what} has offset {offset:?}; expected a byte offset into <AppendedData>"),
            })?;
            let bytes = vtu_blocks::appended(app, offset, cx.layout, at, what)?;
            binary_values(&bytes, cx.layout.endian, info, count, at, what)
        }
        other => perr(
            at,
            format!("DataArray {what} has format {other:?}; expected \"ascii\", \"binary\" or \"appended\""),
        ),
    }
}

/// `count` values of type `info` from decoded bytes.
fn binary_values(
    bytes: &[u8],
    endian: Endian,
    info: (usize, bool, bool),
    count: u64,
    at: Location,
    what: &str,
) -> PResult<(Nums, Locs)> {
    let need = count.saturating_mul(info.0 as u64);
    if (bytes.len() as u64) < need {
        return perr(
            at,
            format!(
                "{what}: the binary block holds {} bytes, expected {need} for {count} values",
                bytes.len()
            ),
        );
    }
    let mut c = Cursor::new(bytes, 0, endian);
    let n = count as usize;
    let mut ints = Vec::with_capacity(if info.1 { 0 } else { n });
    let mut floats = Vec::with_capacity(if info.1 { n } else { 0 });
    for _ in 0..n {
        match decode(&mut c, info, what).map_err(|e| PErr { at, msg: e.msg })? {
            Ok(i) if !info.1 => ints.push(i),
            Ok(i) => floats.push(i as f64),
            Err(f) => {
                if !f.is_finite() {
                    return perr(at, format!("{what}: found {f}, expected a finite number"));
                }
                floats.push(f)
            }
        }
    }
    Ok((
        if info.1 {
            Nums::F(floats)
        } else {
            Nums::I(ints)
        },
        Locs::Same(at),
    ))
}

/// Splits off `<AppendedData>` (which may be raw binary) from the XML before it.
fn split_appended(data: &[u8]) -> PResult<(&[u8], Option<Appended<'_>>)> {
    const TAG: &[u8] = b"<AppendedData";
    let Some(pos) = data.windows(TAG.len()).position(|w| w == TAG) else {
        return Ok((data, None));
    };
    let line = 1 + data[..pos].iter().filter(|&&b| b == b'\n').count();
    let at = Location::Line(line);
    let head_end = data[pos..]
        .iter()
        .position(|&b| b == b'>')
        .map(|e| pos + e)
        .ok_or_else(|| PErr {
            at,
            msg: "unterminated <AppendedData> tag; the file is truncated".into(),
        })?;
    let head = String::from_utf8_lossy(&data[pos..head_end]);
    let base64 = if head.contains("encoding=\"raw\"") || head.contains("encoding='raw'") {
        false
    } else if head.contains("encoding=\"base64\"") || head.contains("encoding='base64'") {
        true
    } else {
        return perr(
            at,
            format!(
                "found {head}>, expected <AppendedData encoding=\"raw\"> or encoding=\"base64\""
            ),
        );
    };
    let marker = data[head_end..]
        .iter()
        .position(|&b| b == b'_')
        .map(|m| head_end + m)
        .ok_or_else(|| PErr {
            at,
            msg: "<AppendedData> has no '_' before its data; expected \"_\" then the data".into(),
        })?;
    let app = Appended {
        bytes: &data[marker + 1..],
        base64,
    };
    Ok((&data[..pos], Some(app)))
}

/// A VTK XML document of one dataset type, split into tags, with how its binary
/// arrays are laid out (shared by the `.vtu` and `.vtp` readers).
pub(super) struct Doc<'a> {
    pub tags: Vec<Tag<'a>>,
    pub cx: Ctx<'a>,
    /// Where `<VTKFile>` is.
    pub root: Location,
}

/// Opens a `<VTKFile type="KIND">` document: checks the root element, its version,
/// byte order, header type and compressor.
pub(super) fn document<'a>(data: &'a [u8], kind: &str) -> PResult<Doc<'a>> {
    let (xml, appended) = split_appended(data)?;
    let s = require_utf8(xml)?;
    if s.trim().is_empty() {
        return perr(
            Location::Line(1),
            format!("empty file; expected a <VTKFile type=\"{kind}\"> document"),
        );
    }
    let tags = tags(s)?;
    let root = tags.iter().find(|t| !t.closing).ok_or_else(|| PErr {
        at: Location::Line(1),
        msg: "no XML element; expected <VTKFile>".into(),
    })?;
    let rat = Location::Line(root.line);
    if root.name != "VTKFile" {
        return perr(rat, format!("found <{}>, expected <VTKFile>", root.name));
    }
    if root.attr("type") != Some(kind) {
        return perr(
            rat,
            format!(
                "found VTKFile type {:?}, expected \"{kind}\"",
                root.attr("type").unwrap_or("")
            ),
        );
    }
    let layout = layout(root, rat)?;
    Ok(Doc {
        tags,
        cx: Ctx {
            data: xml,
            layout,
            appended,
        },
        root: rat,
    })
}

/// The version, compressor, byte order and header type `<VTKFile>` states.
fn layout(root: &Tag<'_>, rat: Location) -> PResult<Layout> {
    if let Some(v) = root.attr("version") {
        let major = v.split('.').next().and_then(|x| x.parse::<u32>().ok());
        if !matches!(major, Some(0..=2)) {
            return perr(
                rat,
                format!("found VTKFile version {v:?}, expected 0.1 to 2.x"),
            );
        }
    }
    let compressor = Compressor::parse(root.attr("compressor").unwrap_or(""), rat)?;
    let endian = match root.attr("byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => Endian::Little,
        "BigEndian" => Endian::Big,
        o => {
            return perr(
                rat,
                format!("found byte_order {o:?}, expected LittleEndian or BigEndian"),
            )
        }
    };
    let header64 = match root.attr("header_type").unwrap_or("UInt32") {
        "UInt32" => false,
        "UInt64" => true,
        o => {
            return perr(
                rat,
                format!("found header_type {o:?}, expected UInt32 or UInt64"),
            )
        }
    };
    Ok(Layout {
        endian,
        header64,
        compressor,
    })
}

impl Doc<'_> {
    /// The document's one `<Piece>`.
    pub fn piece(&self, what: &str) -> PResult<&Tag<'_>> {
        let pieces: Vec<&Tag<'_>> = self
            .tags
            .iter()
            .filter(|t| t.name == "Piece" && !t.closing)
            .collect();
        match pieces.as_slice() {
            [p] => Ok(*p),
            [] => perr(
                self.root,
                format!("no <Piece>; expected one piece with the {what}"),
            ),
            [_, p, ..] => perr(Location::Line(p.line), "a second <Piece>; expected one"),
        }
    }
}

impl Tag<'_> {
    /// The count attribute `k` (e.g. `NumberOfPoints`) of this element.
    pub(super) fn count(&self, k: &str) -> PResult<u64> {
        let at = Location::Line(self.line);
        let v = self.attr(k).ok_or_else(|| PErr {
            at,
            msg: format!("<{}> lacks {k}", self.name),
        })?;
        v.trim().parse::<u64>().map_err(|_| PErr {
            at,
            msg: format!("found {k}={v:?}, expected a count"),
        })
    }
}

/// Where cell `c` ends in a connectivity array of `len` values (after `prev`,
/// where the cell before ended), from its offsets; `what` names the cells.
pub(super) fn cell_end(
    (offsets, locs): (&Nums, &Locs),
    c: usize,
    prev: i64,
    len: usize,
    what: &str,
) -> PResult<i64> {
    let end = offsets.int(c).unwrap_or(-1);
    if end < prev || end > len as i64 {
        return perr(
            locs.at(c),
            format!(
                "found offset {end} for {what} {c}, expected a non-decreasing offset up to {len}"
            ),
        );
    }
    Ok(end)
}

pub(crate) fn read(data: &[u8]) -> PResult<RawTetMesh> {
    let doc = document(data, "UnstructuredGrid")?;
    let (tags, cx) = (&doc.tags, &doc.cx);
    let piece = doc.piece("grid")?;
    let pat = Location::Line(piece.line);
    let num = |k: &str| piece.count(k);
    let np = num("NumberOfPoints")?;
    let nc = num("NumberOfCells")?;
    // Parent section of each DataArray.
    let mut section = "";
    let mut points = None;
    let mut conn = None;
    let mut offsets = None;
    let mut types = None;
    let mut pick = CellPick::default();
    // The legend's texts resect writes: (array name, strings).
    let mut legend: Vec<(&str, Vec<String>)> = Vec::new();
    for t in tags {
        match (t.name, t.closing) {
            ("Points" | "Cells" | "CellData" | "PointData" | "FieldData", false) => {
                section = t.name
            }
            ("Points" | "Cells" | "CellData" | "PointData" | "FieldData", true) => section = "",
            ("DataArray", false) if !t.self_closing || t.attr("format") == Some("appended") => {
                let name = t.attr("Name").unwrap_or("");
                match (section, name) {
                    ("Points", _) => {
                        let comps = t.attr("NumberOfComponents").unwrap_or("1");
                        if comps != "3" {
                            return perr(
                                Location::Line(t.line),
                                format!("points have {comps} components, expected 3"),
                            );
                        }
                        points = Some(data_array(
                            cx,
                            t,
                            np.saturating_mul(3),
                            "point coordinates",
                        )?);
                    }
                    ("Cells", "connectivity") => conn = Some(t),
                    ("Cells", "offsets") => offsets = Some(data_array(cx, t, nc, "cell offsets")?),
                    ("Cells", "types") => types = Some(data_array(cx, t, nc, "cell types")?),
                    ("CellData", name) if pick.wants(name) => {
                        let at = Location::Line(t.line);
                        let comps = t.attr("NumberOfComponents").unwrap_or("1");
                        let comps = comps.trim().parse::<u64>().map_err(|_| PErr {
                            at,
                            msg: format!(
                                "found NumberOfComponents={comps:?} in {name:?}, expected a count"
                            ),
                        })?;
                        let arr = data_array(cx, t, nc.saturating_mul(comps), name)?;
                        pick.offer(name, comps, arr, at)?;
                    }
                    ("CellData", name) => pick.ignore(name),
                    // The legend only names things: one that is not resect's
                    // (another type, damaged) is passed over, not refused.
                    ("FieldData", name @ ("operations" | "region_name"))
                        if t.attr("type") == Some("UInt8") =>
                    {
                        if let Ok(texts) = field_texts(cx, t, name) {
                            legend.push((name, texts));
                        }
                    }
                    _ => {}
                }
            }
            _ => {}
        }
    }
    let (points, _) = points.ok_or_else(|| PErr {
        at: pat,
        msg: "no <Points> DataArray; expected point coordinates".into(),
    })?;
    let (offsets, oloc) = offsets.ok_or_else(|| PErr {
        at: pat,
        msg: "no offsets DataArray in <Cells>".into(),
    })?;
    let (types, tloc) = types.ok_or_else(|| PErr {
        at: pat,
        msg: "no types DataArray in <Cells>".into(),
    })?;
    let ct = conn.ok_or_else(|| PErr {
        at: pat,
        msg: "no connectivity DataArray in <Cells>".into(),
    })?;
    let nconn = offsets.int(offsets.len().wrapping_sub(1)).unwrap_or(0);
    if nconn < 0 {
        return perr(oloc.at(0), format!("found offset {nconn}, expected ≥ 0"));
    }
    let (conn, cloc) = data_array(cx, ct, nconn as u64, "cell connectivity")?;
    let npts = (points.len() / 3) as i64;
    let mut raw = RawTetMesh {
        positions: (0..points.len() / 3)
            .map(|i| {
                [
                    points.float(3 * i).unwrap_or(0.0),
                    points.float(3 * i + 1).unwrap_or(0.0),
                    points.float(3 * i + 2).unwrap_or(0.0),
                ]
            })
            .collect(),
        ..Default::default()
    };
    let mut kept = Vec::new();
    let mut prev = 0i64;
    for c in 0..nc as usize {
        let end = cell_end((&offsets, &oloc), c, prev, conn.len(), "cell")?;
        let start = prev;
        prev = end;
        let ty = types.int(c).unwrap_or(-1);
        match ty {
            10 => {
                if end - start != 4 {
                    return perr(oloc.at(c), format!("cell {c} is a tetrahedron (type 10) with {} points; expected 4", end - start));
                }
                let mut t = [0u64; 4];
                for k in 0..4 {
                    let i = start as usize + k;
                    let v = conn.int(i).unwrap_or(-1);
                    if v < 0 || v >= npts {
                        return perr(cloc.at(i), format!("cell {c} refers to point {v}; expected 0..{npts} (0-based)"));
                    }
                    t[k] = v as u64;
                }
                raw.tets.push(t);
                kept.push(c);
            }
            1..=9 | 21..=23 | 28 | 30 | 34..=37 | 68..=70 | 75..=77 => raw.ignored_elements += 1,
            _ => {
                return perr(
                    tloc.at(c),
                    format!("mixed element types: cell {c} has type {ty}; only tetrahedra (type 10) are supported as volume cells"),
                )
            }
        }
    }
    if raw.tets.is_empty() {
        return perr(
            pat,
            format!(
                "the file has no tetrahedra ({} other cell(s) skipped); expected cells of type 10",
                raw.ignored_elements
            ),
        );
    }
    pick.apply(&mut raw, &kept, nc as usize)?;
    if raw.codes.is_some() {
        for (name, texts) in legend {
            match name {
                "operations" => raw.code_labels = texts,
                _ => raw.code_ops = texts.iter().map(|t| t.len()).max().unwrap_or(0),
            }
        }
        raw.code_ops = raw.code_ops.max(raw.code_labels.len());
    }
    Ok(raw)
}

/// How the writer encodes arrays.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Enc {
    Ascii,
    /// Base64 of a UInt64 byte count and the bytes.
    Base64,
    /// Base64 of a zlib block header, then base64 of the compressed blocks.
    Zlib,
}

/// Uncompressed bytes per zlib block (VTK's readers take any size).
const BLOCK: usize = 1 << 20;

/// One `<DataArray>`: `bytes` (little-endian values) for the binary encodings,
/// `text` (one value or tuple per line) for ASCII; only the one used is built.
fn put_array(
    s: &mut String,
    (ty, name, comps): (&str, &str, usize),
    enc: Enc,
    bytes: impl FnOnce() -> Vec<u8>,
    text: impl FnOnce(&mut String),
) {
    let format = if enc == Enc::Ascii { "ascii" } else { "binary" };
    let _ = writeln!(
        s,
        "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"{format}\">"
    );
    match enc {
        Enc::Ascii => text(s),
        Enc::Base64 => {
            let data = bytes();
            let mut b = Vec::with_capacity(data.len() + 8);
            b.extend_from_slice(&(data.len() as u64).to_le_bytes());
            b.extend_from_slice(&data);
            s.push_str(&base64_encode(&b));
            s.push('\n');
        }
        Enc::Zlib => {
            let data = bytes();
            let blocks: Vec<Vec<u8>> = data.chunks(BLOCK).map(zlib).collect();
            let last = data.len() % BLOCK;
            let mut h: Vec<u64> = vec![
                blocks.len() as u64,
                BLOCK.min(data.len()) as u64,
                last as u64,
            ];
            h.extend(blocks.iter().map(|b| b.len() as u64));
            let hb: Vec<u8> = h.iter().flat_map(|v| v.to_le_bytes()).collect();
            s.push_str(&base64_encode(&hb));
            s.push_str(&base64_encode(&blocks.concat()));
            s.push('\n');
        }
    }
    s.push_str("        </DataArray>\n");
}

/// A Float64 `<DataArray>` of `comps` components.
pub(super) fn put_f64s(s: &mut String, (name, comps): (&str, usize), enc: Enc, v: &[f64]) {
    put_array(
        s,
        ("Float64", name, comps),
        enc,
        || v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        |s| {
            for row in v.chunks(comps.max(1)) {
                let row: Vec<String> = row.iter().map(f64::to_string).collect();
                let _ = writeln!(s, "{}", row.join(" "));
            }
        },
    );
}

/// An Int64 `<DataArray>` of one component.
pub(super) fn put_i64s(s: &mut String, name: &str, enc: Enc, v: &[i64]) {
    put_array(
        s,
        ("Int64", name, 1),
        enc,
        || v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        |s| lines(s, v.iter()),
    );
}

fn zlib(data: &[u8]) -> Vec<u8> {
    use std::io::Write as _;
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    // Writing to a Vec cannot fail.
    let _ = e.write_all(data);
    e.finish().unwrap_or_default()
}

/// Values one per line.
fn lines<T: std::fmt::Display>(s: &mut String, v: impl Iterator<Item = T>) {
    for x in v {
        let _ = writeln!(s, "{x}");
    }
}

/// Encodes a mesh as `.vtu` (little-endian, UInt64 headers): ASCII, base64
/// `binary`, or base64 zlib-compressed (`compress`, which implies binary).
pub(crate) fn write(mesh: &TetMesh, cells: CellData<'_>, binary: bool, compress: bool) -> Vec<u8> {
    let enc = match (binary, compress) {
        (_, true) => Enc::Zlib,
        (true, false) => Enc::Base64,
        (false, false) => Enc::Ascii,
    };
    let n = mesh.positions.len();
    let m = mesh.tets.len();
    let mut s = String::with_capacity(64 * n + 64 * m + 1024);
    let compressor = if compress {
        " compressor=\"vtkZLibDataCompressor\""
    } else {
        ""
    };
    let _ = write!(
        s,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{compressor}>\n  <UnstructuredGrid>\n"
    );
    if let Some(l) = cells.legend {
        super::legend::write(&mut s, l, cells);
    }
    let _ = write!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{m}\">\n      <Points>\n"
    );
    let le = |v: &f64| v.to_le_bytes();
    put_array(
        &mut s,
        ("Float64", "Points", 3),
        enc,
        || {
            mesh.positions
                .iter()
                .flat_map(|p| p.iter().flat_map(le))
                .collect()
        },
        |s| {
            lines(
                s,
                mesh.positions
                    .iter()
                    .map(|p| format!("{} {} {}", p[0], p[1], p[2])),
            )
        },
    );
    s.push_str("      </Points>\n      <Cells>\n");
    put_array(
        &mut s,
        ("Int64", "connectivity", 1),
        enc,
        || {
            mesh.tets
                .iter()
                .flat_map(|t| t.iter().flat_map(|&v| i64::from(v).to_le_bytes()))
                .collect()
        },
        |s| {
            lines(
                s,
                mesh.tets
                    .iter()
                    .map(|t| format!("{} {} {} {}", t[0], t[1], t[2], t[3])),
            )
        },
    );
    put_array(
        &mut s,
        ("Int64", "offsets", 1),
        enc,
        || (1..=m as i64).flat_map(|i| (4 * i).to_le_bytes()).collect(),
        |s| lines(s, (1..=m).map(|i| 4 * i)),
    );
    put_array(
        &mut s,
        ("UInt8", "types", 1),
        enc,
        || vec![10u8; m],
        |s| lines(s, (0..m).map(|_| 10)),
    );
    // Colour by region when there are regions.
    let scalars = if cells.code.is_some() {
        "code"
    } else {
        "material"
    };
    let _ = writeln!(s, "      </Cells>\n      <CellData Scalars=\"{scalars}\">");
    put_array(
        &mut s,
        ("Int32", "material", 1),
        enc,
        || {
            mesh.materials
                .iter()
                .flat_map(|&v| (v as i32).to_le_bytes())
                .collect()
        },
        |s| lines(s, mesh.materials.iter().map(|&v| v as i32)),
    );
    if let Some(c) = cells.code {
        put_array(
            &mut s,
            ("Int64", "code", 1),
            enc,
            || c.iter().flat_map(|&v| (v as i64).to_le_bytes()).collect(),
            |s| lines(s, c.iter().map(|&v| v as i64)),
        );
    }
    s.push_str("      </CellData>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    s.into_bytes()
}
