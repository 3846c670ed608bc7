//! The legend a partitioned `.vtu` carries, so the file explains itself: each
//! region code with its report string, tets and volume, the operations in their
//! `--op` form and the tolerances, as `<FieldData>` arrays and as a comment.
//!
//! Text is stored as `UInt8` arrays of NUL-terminated strings (VTK's own layout
//! for strings) rather than `String` arrays, which meshio 5.3 refuses to read.

use super::common::code_bits;
use super::CellData;
use std::fmt::Write as _;

/// One region of a [`Legend`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RegionLegend {
    /// Location code (bit k = side of operation k).
    pub code: u64,
    /// Tets in the region.
    pub tets: usize,
    /// Volume of the region.
    pub volume: f64,
}

/// What the codes of a partitioned mesh mean.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Legend {
    /// Every region, in the report's order.
    pub regions: Vec<RegionLegend>,
    /// Each operation in its `--op` form, in order.
    pub ops: Vec<String>,
    /// Tolerances by name.
    pub tolerances: Vec<(String, f64)>,
}

/// NUL-terminated strings as the values of a `UInt8` array.
fn text_bytes<'a>(items: impl Iterator<Item = &'a str>) -> Vec<u8> {
    let mut out = Vec::new();
    for t in items {
        out.extend(t.bytes().filter(|&b| b != 0));
        out.push(0);
    }
    out
}

fn field_array<T: std::fmt::Display>(s: &mut String, ty: &str, name: &str, values: &[T]) {
    let _ = write!(
        s,
        "      <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfTuples=\"{}\" format=\"ascii\">",
        values.len()
    );
    for (i, v) in values.iter().enumerate() {
        let sep = if i == 0 { "" } else { " " };
        let _ = write!(s, "{sep}{v}");
    }
    s.push_str("</DataArray>\n");
}

/// Writes the legend's comment and `<FieldData>` (inside `<UnstructuredGrid>`).
pub(crate) fn write(s: &mut String, l: &Legend, cells: CellData<'_>) {
    let width = if cells.ops > 0 {
        cells.ops
    } else {
        l.ops.len().max(1)
    };
    let names: Vec<String> = l.regions.iter().map(|r| code_bits(r.code, width)).collect();
    // XML comments may not contain "--": operations are given without it.
    s.push_str(
        "  <!-- resect partition: cell array \"code\" is the region, bit k = side of operation k\n",
    );
    for (k, op) in l.ops.iter().enumerate() {
        let _ = writeln!(s, "       operation {k}: {}", op.replace("--", "- -"));
    }
    for (r, name) in l.regions.iter().zip(&names) {
        let _ = writeln!(
            s,
            "       code {}: region {name}, {} tets, volume {}",
            r.code, r.tets, r.volume
        );
    }
    for (name, v) in &l.tolerances {
        let _ = writeln!(s, "       tolerance {name} = {v}");
    }
    s.push_str("  -->\n    <FieldData>\n");
    let codes: Vec<u64> = l.regions.iter().map(|r| r.code).collect();
    field_array(s, "Int64", "region_code", &codes);
    field_array(
        s,
        "UInt8",
        "region_name",
        &text_bytes(names.iter().map(String::as_str)),
    );
    let tets: Vec<usize> = l.regions.iter().map(|r| r.tets).collect();
    field_array(s, "Int64", "region_tets", &tets);
    let vols: Vec<f64> = l.regions.iter().map(|r| r.volume).collect();
    field_array(s, "Float64", "region_volume", &vols);
    field_array(
        s,
        "UInt8",
        "operations",
        &text_bytes(l.ops.iter().map(String::as_str)),
    );
    for (name, v) in &l.tolerances {
        field_array(s, "Float64", &format!("tolerance_{name}"), &[*v]);
    }
    s.push_str("    </FieldData>\n");
}
