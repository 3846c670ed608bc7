//! glTF 2.0 (`.gltf` JSON and `.glb` binary) triangle meshes through the `gltf`
//! crate's document model. Buffers are resolved here, not by the crate's
//! `import` feature: the GLB `BIN` chunk, `data:` base64 URIs, and files relative
//! to the glTF file. Accessors are read with explicit bounds checks. Meshes of
//! the default scene are placed by their node transforms; without scenes every
//! mesh is taken as is. Primitives of every mesh are concatenated (vertices are
//! not merged).

use super::common::{base64_decode, base64_encode, perr, require_utf8, PErr, PResult};
use super::Location;
use crate::geom::{TriSurface, P3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use std::path::Path;

type Mat = [[f64; 4]; 4]; // column-major like glTF

const IDENTITY: Mat = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

fn mul(a: &Mat, b: &Mat) -> Mat {
    let mut r = [[0.0; 4]; 4];
    for c in 0..4 {
        for row in 0..4 {
            r[c][row] = (0..4).map(|k| a[k][row] * b[c][k]).sum();
        }
    }
    r
}

/// Splits a GLB container into its JSON and optional BIN chunk.
/// JSON chunk, optional BIN chunk, byte offset of the JSON.
type GlbParts<'a> = (&'a [u8], Option<&'a [u8]>, usize);

fn split_glb(data: &[u8]) -> PResult<GlbParts<'_>> {
    let u32at = |o: usize, what: &str| -> PResult<u32> {
        match data.get(o..o + 4) {
            Some(b) => Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            None => perr(
                Location::Byte(o),
                format!("unexpected end of file reading {what} (the GLB is truncated)"),
            ),
        }
    };
    let version = u32at(4, "the GLB version")?;
    if version != 2 {
        return perr(
            Location::Byte(4),
            format!("found GLB version {version}, expected 2"),
        );
    }
    let len = u32at(8, "the GLB length")? as usize;
    if len > data.len() || len < 20 {
        return perr(
            Location::Byte(8),
            format!(
                "GLB header says {len} bytes, the file has {}; expected them to agree (truncated?)",
                data.len()
            ),
        );
    }
    let data = &data[..len];
    let jlen = u32at(12, "the JSON chunk length")? as usize;
    if data.get(16..20) != Some(b"JSON") {
        return perr(
            Location::Byte(16),
            "the first GLB chunk is not JSON; expected chunk type \"JSON\"",
        );
    }
    let jend = 20usize
        .checked_add(jlen)
        .filter(|&e| e <= len)
        .ok_or_else(|| PErr {
            at: Location::Byte(12),
            msg: format!("JSON chunk of {jlen} bytes runs past the end of the {len}-byte file"),
        })?;
    let json = &data[20..jend];
    let mut bin = None;
    let b0 = (jend + 3) & !3;
    if b0 + 8 <= len {
        let blen = u32at(b0, "the BIN chunk length")? as usize;
        if data.get(b0 + 4..b0 + 8) == Some(b"BIN\0") {
            let bend = (b0 + 8)
                .checked_add(blen)
                .filter(|&e| e <= len)
                .ok_or_else(|| PErr {
                    at: Location::Byte(b0),
                    msg: format!(
                        "BIN chunk of {blen} bytes runs past the end of the {len}-byte file"
                    ),
                })?;
            bin = Some(&data[b0 + 8..bend]);
        }
    }
    Ok((json, bin, 20))
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            if let Some(Ok(v)) = s.get(i + 1..i + 3).map(|h| u8::from_str_radix(h, 16)) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn doc_error(e: gltf::Error, json_at: usize, glb: bool) -> PErr {
    let at = match &e {
        gltf::Error::Deserialize(j) if !glb => Location::Line(j.line().max(1)),
        _ if glb => Location::Byte(json_at),
        _ => Location::Line(1),
    };
    PErr {
        at,
        msg: format!("invalid glTF document: {e}; expected valid glTF 2.0 JSON"),
    }
}

/// gltf-json 1.4.1 indexes `accessors` with a primitive's POSITION index during
/// validation without a bounds check (found by `tests/io_fuzz.rs`), so accessor
/// references of primitives are checked here first.
fn precheck_accessor_refs(json: &[u8], at: Location) -> PResult<()> {
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(json) else {
        return Ok(()); // the crate reports syntax errors with their line
    };
    let n = v
        .get("accessors")
        .and_then(|a| a.as_array())
        .map_or(0, |a| a.len()) as u64;
    let meshes = v.get("meshes").and_then(|m| m.as_array());
    for (mi, mesh) in meshes.into_iter().flatten().enumerate() {
        let prims = mesh.get("primitives").and_then(|p| p.as_array());
        for (pi, prim) in prims.into_iter().flatten().enumerate() {
            let attrs = prim.get("attributes").and_then(|a| a.as_object());
            let refs = attrs
                .into_iter()
                .flatten()
                .map(|(k, v)| (k.as_str(), v))
                .chain(prim.get("indices").map(|v| ("indices", v)));
            for (name, r) in refs {
                match r.as_u64() {
                    Some(i) if i < n => {}
                    _ => {
                        return perr(
                            at,
                            format!("mesh {mi} primitive {pi}: {name} names accessor {r}, but there are {n} accessors"),
                        )
                    }
                }
            }
        }
    }
    Ok(())
}

pub(crate) fn read(data: &[u8], base: Option<&Path>) -> PResult<TriSurface> {
    if data.iter().all(|b| b.is_ascii_whitespace()) {
        return perr(
            Location::Line(1),
            "empty file; expected glTF JSON or a GLB container",
        );
    }
    let glb = data.starts_with(b"glTF");
    let (json, bin, json_at) = if glb {
        split_glb(data)?
    } else {
        (require_utf8(data)?.as_bytes(), None, 0)
    };
    let loc = if glb {
        Location::Byte(json_at)
    } else {
        Location::Line(1)
    };
    precheck_accessor_refs(json, loc)?;
    // Belt and braces: a panic inside the crate's validation becomes an error.
    let doc = std::panic::catch_unwind(|| gltf::Gltf::from_slice(json))
        .map_err(|_| PErr {
            at: loc,
            msg: "the glTF document made the gltf crate's validation fail internally; expected a valid glTF 2.0 document".into(),
        })?
        .map_err(|e| doc_error(e, json_at, glb))?;
    // Resolve buffers.
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for b in doc.buffers() {
        let bytes = match b.source() {
            gltf::buffer::Source::Bin => match bin {
                Some(x) => x.to_vec(),
                None => {
                    return perr(
                        loc,
                        format!(
                            "buffer {} refers to the GLB BIN chunk, which is missing",
                            b.index()
                        ),
                    )
                }
            },
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let Some(comma) = rest.find(',') else {
                        return perr(
                            loc,
                            format!(
                                "buffer {} has a malformed data URI; expected data:...;base64,...",
                                b.index()
                            ),
                        );
                    };
                    if !rest[..comma].ends_with(";base64") {
                        return perr(
                            loc,
                            format!(
                                "buffer {} data URI is not base64; expected ;base64,",
                                b.index()
                            ),
                        );
                    }
                    base64_decode(&rest.as_bytes()[comma + 1..]).map_err(|m| PErr {
                        at: loc,
                        msg: format!("buffer {}: {m}", b.index()),
                    })?
                } else {
                    let Some(dir) = base else {
                        return perr(loc, format!("buffer {} refers to the external file {uri:?}, which cannot be resolved from memory", b.index()));
                    };
                    let p = dir.join(percent_decode(uri));
                    std::fs::read(&p).map_err(|e| PErr {
                        at: loc,
                        msg: format!("buffer {} file {}: {e}", b.index(), p.display()),
                    })?
                }
            }
        };
        if bytes.len() < b.length() {
            return perr(
                loc,
                format!(
                    "buffer {} holds {} bytes, its byteLength says {}",
                    b.index(),
                    bytes.len(),
                    b.length()
                ),
            );
        }
        buffers.push(bytes);
    }
    let mut s = TriSurface::default();
    let mut add_mesh = |mesh: gltf::Mesh<'_>, m: &Mat| -> PResult<()> {
        for prim in mesh.primitives() {
            read_primitive(&prim, &buffers, m, &mut s, loc)?;
        }
        Ok(())
    };
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    match scene {
        Some(sc) => {
            let mut stack: Vec<(gltf::Node<'_>, Mat, usize)> =
                sc.nodes().map(|n| (n, IDENTITY, 0)).collect();
            // A node reused many times (a DAG rather than a tree) could make the
            // walk exponential; cap the number of visits.
            let mut visits = 0usize;
            while let Some((node, parent, depth)) = stack.pop() {
                visits += 1;
                if visits > 1 << 20 {
                    return perr(
                        loc,
                        "the node hierarchy expands to more than 2^20 node instances; expected a tree",
                    );
                }
                if depth > 64 {
                    return perr(
                        loc,
                        "node hierarchy deeper than 64 levels (a cycle?); expected a tree",
                    );
                }
                let local = node.transform().matrix().map(|c| c.map(|v| v as f64));
                let m = mul(&parent, &local);
                if let Some(mesh) = node.mesh() {
                    add_mesh(mesh, &m)?;
                }
                for ch in node.children() {
                    stack.push((ch, m, depth + 1));
                }
            }
        }
        None => {
            for mesh in doc.meshes() {
                add_mesh(mesh, &IDENTITY)?;
            }
        }
    }
    if s.triangles.is_empty() {
        return perr(
            loc,
            "the document holds no triangles; expected a mesh primitive in triangle mode",
        );
    }
    Ok(s)
}

/// Bytes of element `i` of an accessor, bounds-checked.
fn accessor_bytes<'b>(
    acc: &gltf::Accessor<'_>,
    buffers: &'b [Vec<u8>],
    at: Location,
) -> PResult<(&'b [u8], usize, usize)> {
    if acc.sparse().is_some() {
        return perr(
            at,
            format!(
                "accessor {} is sparse; sparse accessors are not supported",
                acc.index()
            ),
        );
    }
    let Some(view) = acc.view() else {
        return perr(at, format!("accessor {} has no buffer view", acc.index()));
    };
    let buf = buffers.get(view.buffer().index()).ok_or_else(|| PErr {
        at,
        msg: format!("buffer view {} names a missing buffer", view.index()),
    })?;
    let elem = acc.size();
    let stride = view.stride().unwrap_or(elem).max(elem);
    let vstart = view.offset();
    let vend = vstart
        .checked_add(view.length())
        .filter(|&e| e <= buf.len())
        .ok_or_else(|| PErr {
            at,
            msg: format!(
                "buffer view {} runs past the end of its {}-byte buffer",
                view.index(),
                buf.len()
            ),
        })?;
    let count = acc.count();
    let start = vstart + acc.offset();
    let need = if count == 0 {
        Some(start)
    } else {
        (count - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(start))
            .and_then(|x| x.checked_add(elem))
    };
    match need {
        Some(e) if e <= vend => Ok((&buf[start.min(vend)..vend], stride, count)),
        _ => perr(
            at,
            format!("accessor {} ({count} elements, stride {stride}) runs past the end of buffer view {}", acc.index(), view.index()),
        ),
    }
}

fn rd_u32(b: &[u8], o: usize, t: DataType) -> u32 {
    // Bounds were checked by accessor_bytes; get() keeps this panic-free anyway.
    match t {
        DataType::U8 => b.get(o).copied().unwrap_or(0) as u32,
        DataType::U16 => b
            .get(o..o + 2)
            .map(|x| u16::from_le_bytes([x[0], x[1]]) as u32)
            .unwrap_or(0),
        _ => b
            .get(o..o + 4)
            .map(|x| u32::from_le_bytes([x[0], x[1], x[2], x[3]]))
            .unwrap_or(0),
    }
}

fn read_primitive(
    prim: &gltf::Primitive<'_>,
    buffers: &[Vec<u8>],
    m: &Mat,
    s: &mut TriSurface,
    at: Location,
) -> PResult<()> {
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(());
    }
    let Some(pos) = prim.get(&gltf::Semantic::Positions) else {
        return perr(at, "a triangle primitive has no POSITION attribute");
    };
    if pos.data_type() != DataType::F32 || pos.dimensions() != Dimensions::Vec3 {
        return perr(
            at,
            format!(
                "POSITION accessor {} is {:?} {:?}; expected float VEC3",
                pos.index(),
                pos.data_type(),
                pos.dimensions()
            ),
        );
    }
    let (b, stride, count) = accessor_bytes(&pos, buffers, at)?;
    let base = s.positions.len();
    for i in 0..count {
        let o = i * stride;
        let mut p = [0.0f64; 3];
        for (k, x) in p.iter_mut().enumerate() {
            let bits = rd_u32(b, o + 4 * k, DataType::U32);
            *x = f32::from_bits(bits) as f64;
        }
        if !p.iter().all(|v| v.is_finite()) {
            return perr(
                at,
                format!(
                    "POSITION {i} of accessor {} is {p:?}; expected finite coordinates",
                    pos.index()
                ),
            );
        }
        let q: P3 = if *m == IDENTITY {
            p
        } else {
            [0, 1, 2].map(|r| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r])
        };
        if !q.iter().all(|v| v.is_finite()) {
            return perr(
                at,
                format!(
                    "POSITION {i} of accessor {} is not finite after its node transform",
                    pos.index()
                ),
            );
        }
        s.positions.push(q);
    }
    let idx: Vec<u32> = match prim.indices() {
        None => (0..count as u32).collect(),
        Some(ia) => {
            let t = ia.data_type();
            if !matches!(t, DataType::U8 | DataType::U16 | DataType::U32)
                || ia.dimensions() != Dimensions::Scalar
            {
                return perr(at, format!("index accessor {} is {t:?} {:?}; expected unsigned byte, short or int SCALAR", ia.index(), ia.dimensions()));
            }
            let (b, stride, n) = accessor_bytes(&ia, buffers, at)?;
            let mut v = Vec::with_capacity(n);
            for i in 0..n {
                let x = rd_u32(b, i * stride, t);
                if x as usize >= count {
                    return perr(at, format!("index {i} of accessor {} is {x}; expected < {count} (the POSITION count)", ia.index()));
                }
                v.push(x);
            }
            v
        }
    };
    let base = base as u32;
    let tri = |a: u32, b: u32, c: u32| [a + base, b + base, c + base];
    match mode {
        Mode::Triangles => {
            if !idx.len().is_multiple_of(3) {
                return perr(
                    at,
                    format!(
                        "triangle primitive has {} indices; expected a multiple of 3",
                        idx.len()
                    ),
                );
            }
            for c in idx.chunks_exact(3) {
                s.triangles.push(tri(c[0], c[1], c[2]));
            }
        }
        Mode::TriangleStrip => {
            for i in 2..idx.len() {
                let t = if i % 2 == 0 {
                    tri(idx[i - 2], idx[i - 1], idx[i])
                } else {
                    tri(idx[i - 1], idx[i - 2], idx[i])
                };
                s.triangles.push(t);
            }
        }
        _ => {
            for i in 2..idx.len() {
                s.triangles.push(tri(idx[0], idx[i - 1], idx[i]));
            }
        }
    }
    Ok(())
}

/// Buffer (positions f32 then u32 indices) and the JSON describing it.
fn encode(s: &TriSurface, uri: Option<String>) -> Result<(String, Vec<u8>), String> {
    let n = s.positions.len();
    let m = s.triangles.len();
    let mut bin = Vec::with_capacity(12 * n + 12 * m);
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in &s.positions {
        for k in 0..3 {
            let v = p[k] as f32;
            if !v.is_finite() {
                return Err(format!("coordinate {} does not fit a glTF float", p[k]));
            }
            lo[k] = lo[k].min(v);
            hi[k] = hi[k].max(v);
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    if n == 0 {
        lo = [0.0; 3];
        hi = [0.0; 3];
    }
    for t in &s.triangles {
        for &v in t {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut buffer = serde_json::json!({ "byteLength": bin.len() });
    if let Some(u) = uri {
        buffer["uri"] = serde_json::Value::String(u);
    }
    let json = serde_json::json!({
        "asset": { "version": "2.0", "generator": "resect" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1, "mode": 4 }] }],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3", "min": lo, "max": hi },
            { "bufferView": 1, "componentType": 5125, "count": 3 * m, "type": "SCALAR" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 12 * n, "target": 34962 },
            { "buffer": 0, "byteOffset": 12 * n, "byteLength": 12 * m, "target": 34963 }
        ],
        "buffers": [buffer]
    });
    Ok((json.to_string(), bin))
}

/// Binary glTF (coordinates rounded to f32).
pub(crate) fn write_glb(s: &TriSurface) -> Result<Vec<u8>, String> {
    let (json, bin) = encode(s, None)?;
    Ok(glb_container(json, bin))
}

/// A GLB file of a glTF JSON document and its binary buffer: the JSON chunk padded
/// with spaces and the BIN chunk with zeros to four bytes, as the format requires.
pub(crate) fn glb_container(json: String, bin: Vec<u8>) -> Vec<u8> {
    let mut j = json.into_bytes();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin;
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut o = Vec::with_capacity(total);
    o.extend_from_slice(b"glTF");
    o.extend_from_slice(&2u32.to_le_bytes());
    o.extend_from_slice(&(total as u32).to_le_bytes());
    o.extend_from_slice(&(j.len() as u32).to_le_bytes());
    o.extend_from_slice(b"JSON");
    o.extend_from_slice(&j);
    o.extend_from_slice(&(b.len() as u32).to_le_bytes());
    o.extend_from_slice(b"BIN\0");
    o.extend_from_slice(&b);
    o
}

/// glTF JSON with the buffer embedded as a base64 `data:` URI.
pub(crate) fn write_gltf(s: &TriSurface) -> Result<Vec<u8>, String> {
    let (_, bin) = encode(s, None)?;
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64_encode(&bin)
    );
    let (json, _) = encode(s, Some(uri))?;
    Ok(json.into_bytes())
}
