//! VTK XML `.vtp` poly data read as vessel centerlines: the points and the
//! polylines of `<Lines>`, and a radius per point when `<PointData>` has one of
//! [`RADIUS_ARRAYS`]. Arrays are decoded as in `.vtu` files (inline `ascii` or
//! base64 `binary`, `appended` raw or base64; zlib, LZ4 or LZMA; see
//! [`super::vtu`]), with UInt32 or UInt64 headers and any integer or float type.
//!
//! `<Verts>` (the skeletons VTK writes list every point as a vertex too) are
//! skipped. `<Polys>` and `<Strips>` are surfaces, not centerlines: a file with any
//! is refused (read a vessel's surface from `.ply`, `.stl`, … instead).

use std::fmt::Write as _;

use super::common::{perr, PErr, PResult};
use super::vtk::{Locs, Nums};
use super::vtu::{self, data_array, Tag};
use super::Location;
use crate::geom::P3;

/// Point-data arrays read as the vessel's radius, in order of preference: VTK's
/// usual name, VMTK's (`vmtkcenterlines`), and the lower-case one some tools write.
pub const RADIUS_ARRAYS: [&str; 3] = ["Radius", "MaximumInscribedSphereRadius", "radius"];

/// A vessel centerline: polylines through points, with the vessel's radius at each
/// point when the file gives it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Centerline {
    /// Point positions (mm), in file order.
    pub points: Vec<P3>,
    /// Each polyline as indices into `points` (two or more).
    pub lines: Vec<Vec<u32>>,
    /// The radius at each point (mm), from the array [`Centerline::radius_array`].
    pub radius: Option<Vec<f64>>,
    /// The point-data array the radii came from (one of [`RADIUS_ARRAYS`]).
    pub radius_array: Option<String>,
    /// `<Verts>` cells skipped.
    pub ignored_verts: u64,
}

impl Centerline {
    /// Every segment (two consecutive points of a polyline) as point indices.
    pub fn segments(&self) -> impl Iterator<Item = [u32; 2]> + '_ {
        self.lines
            .iter()
            .flat_map(|l| l.windows(2).map(|w| [w[0], w[1]]))
    }
}

/// The arrays of a `.vtp` piece, gathered while walking its tags.
#[derive(Default)]
struct Arrays<'t, 'a> {
    points: Option<(Nums, Locs)>,
    /// `<Lines>` connectivity (read once the offsets say how long it is).
    connectivity: Option<&'t Tag<'a>>,
    offsets: Option<(Nums, Locs)>,
    /// Rank in [`RADIUS_ARRAYS`], name, values.
    radius: Option<(usize, &'static str, (Nums, Locs))>,
}

/// Sections of a piece whose data arrays are read or skipped.
const SECTIONS: [&str; 8] = [
    "Points",
    "Verts",
    "Lines",
    "Strips",
    "Polys",
    "PointData",
    "CellData",
    "FieldData",
];

pub(crate) fn read(data: &[u8]) -> PResult<Centerline> {
    let doc = vtu::document(data, "PolyData")?;
    let piece = doc.piece("centerline")?;
    let pat = Location::Line(piece.line);
    for cells in ["Polys", "Strips"] {
        let key = format!("NumberOf{cells}");
        let n = if piece.attr(&key).is_some() {
            piece.count(&key)?
        } else {
            0
        };
        if n > 0 {
            return perr(
                pat,
                format!(
                    "the piece has {n} {} (<{cells}>): a centerline holds lines; \
                     read a vessel's surface from .ply, .stl, .obj or .gltf instead",
                    if cells == "Polys" {
                        "polygons"
                    } else {
                        "triangle strips"
                    }
                ),
            );
        }
    }
    let np = piece.count("NumberOfPoints")?;
    let nl = piece.count("NumberOfLines")?;
    let nv = match piece.attr("NumberOfVerts") {
        Some(_) => piece.count("NumberOfVerts")?,
        None => 0,
    };
    let arrays = gather(&doc, np, nl)?;
    let (points, _) = arrays.points.ok_or_else(|| PErr {
        at: pat,
        msg: "no <Points> DataArray; expected point coordinates".into(),
    })?;
    let lines = polylines(&doc.cx, &arrays.offsets, arrays.connectivity, (np, nl), pat)?;
    let (radius, radius_array) = match arrays.radius {
        Some((_, name, values)) => (Some(radii(name, &values)?), Some(name.to_string())),
        None => (None, None),
    };
    Ok(Centerline {
        points: (0..np as usize)
            .map(|i| std::array::from_fn(|k| points.float(3 * i + k).unwrap_or(0.0)))
            .collect(),
        lines,
        radius,
        radius_array,
        ignored_verts: nv,
    })
}

/// Reads the points, the lines' offsets and a radius array; notes the lines'
/// connectivity (its length is known only from the offsets).
fn gather<'t, 'a>(doc: &'t vtu::Doc<'a>, np: u64, nl: u64) -> PResult<Arrays<'t, 'a>> {
    let mut section = "";
    let mut out = Arrays::default();
    for t in &doc.tags {
        if SECTIONS.contains(&t.name) {
            section = if t.closing { "" } else { t.name };
            continue;
        }
        let has_data = !t.self_closing || t.attr("format") == Some("appended");
        if t.name != "DataArray" || t.closing || !has_data {
            continue;
        }
        let at = Location::Line(t.line);
        let name = t.attr("Name").unwrap_or("");
        let comps = t.attr("NumberOfComponents").unwrap_or("1").trim();
        match (section, name) {
            ("Points", _) => {
                if comps != "3" {
                    return perr(at, format!("points have {comps} components, expected 3"));
                }
                let count = np.saturating_mul(3);
                out.points = Some(data_array(&doc.cx, t, count, "point coordinates")?);
            }
            ("Lines", "connectivity") => out.connectivity = Some(t),
            ("Lines", "offsets") => {
                out.offsets = Some(data_array(&doc.cx, t, nl, "line offsets")?);
            }
            ("PointData", name) => {
                let Some(rank) = RADIUS_ARRAYS.iter().position(|r| *r == name) else {
                    continue;
                };
                if out.radius.as_ref().is_some_and(|r| r.0 <= rank) {
                    continue;
                }
                if comps != "1" {
                    return perr(
                        at,
                        format!("point data {name:?} has {comps} components, expected 1 (a radius per point)"),
                    );
                }
                let values = data_array(&doc.cx, t, np, name)?;
                out.radius = Some((rank, RADIUS_ARRAYS[rank], values));
            }
            _ => {}
        }
    }
    Ok(out)
}

/// The polylines from the `<Lines>` offsets and connectivity.
fn polylines(
    cx: &vtu::Ctx<'_>,
    offsets: &Option<(Nums, Locs)>,
    connectivity: Option<&Tag<'_>>,
    (np, nl): (u64, u64),
    pat: Location,
) -> PResult<Vec<Vec<u32>>> {
    if nl == 0 {
        return perr(
            pat,
            "the piece has no lines (NumberOfLines=\"0\"); expected a centerline as <Lines>",
        );
    }
    let (offsets, oloc) = offsets.as_ref().ok_or_else(|| PErr {
        at: pat,
        msg: "no offsets DataArray in <Lines>".into(),
    })?;
    let ct = connectivity.ok_or_else(|| PErr {
        at: pat,
        msg: "no connectivity DataArray in <Lines>".into(),
    })?;
    let last = offsets.int(offsets.len().wrapping_sub(1)).unwrap_or(-1);
    if last < 0 {
        return perr(
            oloc.at(offsets.len().saturating_sub(1)),
            format!("found line offset {last}, expected ≥ 0"),
        );
    }
    let (conn, cloc) = data_array(cx, ct, last as u64, "line connectivity")?;
    let mut lines = Vec::with_capacity(nl as usize);
    let mut prev = 0i64;
    for c in 0..nl as usize {
        let end = vtu::cell_end((offsets, oloc), c, prev, conn.len(), "line")?;
        if end - prev < 2 {
            return perr(
                oloc.at(c),
                format!(
                    "line {c} has {} point(s); expected a polyline of 2 or more",
                    end - prev
                ),
            );
        }
        let line = (prev as usize..end as usize)
            .map(|i| match conn.int(i) {
                Some(v) if (0..np as i64).contains(&v) => Ok(v as u32),
                v => perr(
                    cloc.at(i),
                    format!(
                        "line {c} refers to point {}; expected 0..{np} (0-based)",
                        v.map_or("(not an integer)".to_string(), |v| v.to_string())
                    ),
                ),
            })
            .collect::<PResult<Vec<u32>>>()?;
        lines.push(line);
        prev = end;
    }
    Ok(lines)
}

/// The radii of a radius array: finite and not negative.
fn radii(name: &str, (values, locs): &(Nums, Locs)) -> PResult<Vec<f64>> {
    (0..values.len())
        .map(|i| match values.float(i) {
            Some(r) if r.is_finite() && r >= 0.0 => Ok(r),
            r => perr(
                locs.at(i),
                format!(
                    "point data {name:?}: radius {} at point {i}; expected a finite radius ≥ 0",
                    r.unwrap_or(f64::NAN)
                ),
            ),
        })
        .collect()
}

/// How [`write`] encodes the arrays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VtpEncoding {
    /// Inline ASCII.
    #[default]
    Ascii,
    /// Inline base64 (`format="binary"`).
    Binary,
    /// Inline base64, zlib-compressed.
    Zlib,
}

/// Encodes a centerline as `.vtp` (little-endian, UInt64 headers; Float64 points,
/// Int64 lines, the radius as a Float64 `Radius` point array).
pub(crate) fn write(c: &Centerline, encoding: VtpEncoding) -> Vec<u8> {
    let enc = match encoding {
        VtpEncoding::Ascii => vtu::Enc::Ascii,
        VtpEncoding::Binary => vtu::Enc::Base64,
        VtpEncoding::Zlib => vtu::Enc::Zlib,
    };
    let compressor = if encoding == VtpEncoding::Zlib {
        " compressor=\"vtkZLibDataCompressor\""
    } else {
        ""
    };
    let mut s = String::with_capacity(64 * c.points.len() + 1024);
    let _ = write!(
        s,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{compressor}>\n  <PolyData>\n    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n",
        c.points.len(),
        c.lines.len()
    );
    if let Some(r) = &c.radius {
        s.push_str("      <PointData Scalars=\"Radius\">\n");
        vtu::put_f64s(&mut s, ("Radius", 1), enc, r);
        s.push_str("      </PointData>\n");
    }
    s.push_str("      <Points>\n");
    let flat: Vec<f64> = c.points.iter().flatten().copied().collect();
    vtu::put_f64s(&mut s, ("Points", 3), enc, &flat);
    s.push_str("      </Points>\n      <Lines>\n");
    let conn: Vec<i64> = c.lines.iter().flatten().map(|&v| i64::from(v)).collect();
    vtu::put_i64s(&mut s, "connectivity", enc, &conn);
    let offsets: Vec<i64> = c
        .lines
        .iter()
        .scan(0i64, |end, l| {
            *end += l.len() as i64;
            Some(*end)
        })
        .collect();
    vtu::put_i64s(&mut s, "offsets", enc, &offsets);
    s.push_str("      </Lines>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    s.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Centerline {
        Centerline {
            points: vec![
                [0.0, 0.5, -1.25],
                [1.0, 2.0, 3.0],
                [1e-3, -7.5, 2.0],
                [4.0, 4.0, 4.0],
            ],
            lines: vec![vec![0, 1, 2], vec![2, 3]],
            radius: Some(vec![1.0, 1.5, 0.25, 2.0]),
            radius_array: Some("Radius".into()),
            ignored_verts: 0,
        }
    }

    #[test]
    fn every_encoding_reads_back_bit_for_bit() {
        for enc in [VtpEncoding::Ascii, VtpEncoding::Binary, VtpEncoding::Zlib] {
            let bytes = write(&sample(), enc);
            assert_eq!(read(&bytes).unwrap(), sample(), "{enc:?}");
        }
    }

    /// A VMTK-style file: Float32 points, Int32 cells, UInt32 headers, the
    /// inscribed-sphere radius next to another point array, and vertex cells.
    #[test]
    fn vmtk_radius_and_narrow_types_are_read() {
        let text = r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian" header_type="UInt32">
  <PolyData>
    <Piece NumberOfPoints="3" NumberOfVerts="1" NumberOfLines="1" NumberOfStrips="0" NumberOfPolys="0">
      <PointData Scalars="MaximumInscribedSphereRadius">
        <DataArray type="Float32" Name="Abscissas" format="ascii">0 1 2</DataArray>
        <DataArray type="Float32" Name="MaximumInscribedSphereRadius" format="ascii">2.5 2 1.5</DataArray>
      </PointData>
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 0 0 1 0 0 2</DataArray>
      </Points>
      <Verts>
        <DataArray type="Int32" Name="connectivity" format="ascii">1</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">1</DataArray>
      </Verts>
      <Lines>
        <DataArray type="Int32" Name="connectivity" format="ascii">0 1 2</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">3</DataArray>
      </Lines>
    </Piece>
  </PolyData>
</VTKFile>
"#;
        let c = read(text.as_bytes()).unwrap();
        assert_eq!(c.lines, vec![vec![0, 1, 2]]);
        assert_eq!(c.points[2], [0.0, 0.0, 2.0]);
        assert_eq!(c.radius, Some(vec![2.5, 2.0, 1.5]));
        assert_eq!(
            c.radius_array.as_deref(),
            Some("MaximumInscribedSphereRadius")
        );
        assert_eq!(c.ignored_verts, 1);
        // `Radius` is preferred to VMTK's name, wherever it comes.
        let both = text.replace(
            r#"Name="Abscissas" format="ascii">0 1 2"#,
            r#"Name="Radius" format="ascii">3 4 5"#,
        );
        let c = read(both.as_bytes()).unwrap();
        assert_eq!(c.radius, Some(vec![3.0, 4.0, 5.0]));
        // Without a radius array there is no radius.
        let none = text.replace("MaximumInscribedSphereRadius\" format", "Other\" format");
        assert_eq!(read(none.as_bytes()).unwrap().radius, None);
    }

    #[test]
    fn polygons_are_refused_as_a_surface() {
        let mut c = String::from_utf8(write(&sample(), VtpEncoding::Ascii)).unwrap();
        c = c.replace("NumberOfPolys=\"0\"", "NumberOfPolys=\"2\"");
        let e = read(c.as_bytes()).unwrap_err();
        assert_eq!(e.at, Location::Line(4), "{e:?}");
        assert!(
            e.msg.contains("2 polygons") && e.msg.contains(".ply"),
            "{e:?}"
        );
    }
}
