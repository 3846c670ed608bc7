//! Bad-input corpus: one named test per failure and format family, each checking
//! the error kind, its location (line or byte) and a phrase of the message.
//! Inputs are hand-written or derived from the fixtures by one visible edit.

use resect::mesh::grid::box_mesh;
use resect::mesh::io::{
    self, assemble, surface_from_bytes, surface_to_bytes, tet_mesh_from_bytes, tet_mesh_to_bytes,
    tetgen, CellData, IoError, Location, MshFormat, SurfaceFormat, TetFormat, TetWriteOptions,
};
use std::path::Path;

fn fixture(p: &str) -> String {
    let f = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/io")
        .join(p);
    std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()))
}

/// Asserts a parse error at `at` whose message contains `phrase`.
#[track_caller]
fn parse_err<T: std::fmt::Debug>(r: Result<T, IoError>, at: Location, phrase: &str) {
    match r {
        Err(IoError::Parse { at: a, msg, path }) => {
            assert_eq!(a, at, "location of: {msg}");
            assert!(msg.contains(phrase), "message {msg:?} lacks {phrase:?}");
            assert!(!path.as_os_str().is_empty());
        }
        other => panic!("expected a parse error at {at} containing {phrase:?}, got {other:?}"),
    }
}

fn tet(f: TetFormat, b: &[u8]) -> Result<io::RawTetMesh, IoError> {
    tet_mesh_from_bytes(f, b)
}

fn msh(b: &[u8]) -> Result<io::RawTetMesh, IoError> {
    tet(TetFormat::Msh, b)
}

fn edit(src: &str, from: &str, to: &str) -> String {
    assert!(src.contains(from), "fixture lacks {from:?}");
    src.replacen(from, to, 1)
}

/// Byte offset of the first occurrence of `pat` at or after `from`.
fn find(h: &[u8], pat: &[u8], from: usize) -> usize {
    from + h[from..]
        .windows(pat.len())
        .position(|w| w == pat)
        .expect("pattern present")
}

fn small_binary(opts: TetWriteOptions, format: TetFormat) -> Vec<u8> {
    let m = box_mesh([1, 1, 1], [0.25, 0.5, 0.75], [1.0, 2.0, 3.0]);
    tet_mesh_to_bytes(format, &m, CellData::default(), &opts).unwrap()
}

fn msh41_bin() -> Vec<u8> {
    small_binary(
        TetWriteOptions {
            msh: MshFormat::Binary41,
            ..Default::default()
        },
        TetFormat::Msh,
    )
}

// ---------------------------------------------------------------- Gmsh .msh

#[test]
fn msh_empty_file() {
    parse_err(msh(b""), Location::Line(1), "empty file");
}

#[test]
fn msh_unknown_version() {
    let s = edit(&fixture("tet/two_tets_41.msh"), "4.1 0 8", "4.0 0 8");
    parse_err(msh(s.as_bytes()), Location::Line(2), "expected 2.2 or 4.1");
}

#[test]
fn msh_not_a_gmsh_file() {
    parse_err(
        msh(b"solid x\n"),
        Location::Line(1),
        "expected \"$MeshFormat\"",
    );
}

#[test]
fn msh_truncated_in_nodes() {
    let s = fixture("tet/two_tets_41.msh");
    let cut = &s[..s.find("0 0 1\n").unwrap()];
    parse_err(
        msh(cut.as_bytes()),
        Location::Line(17),
        "the file is truncated",
    );
}

#[test]
fn msh_wrong_node_count() {
    let s = edit(&fixture("tet/two_tets_41.msh"), "1 5 1 5\n", "1 6 1 6\n");
    parse_err(msh(s.as_bytes()), Location::Line(16), "announced 6 nodes");
}

#[test]
fn msh22_element_count_larger_than_entries() {
    let s = edit(
        &fixture("tet/two_tets_22.msh"),
        "$Elements\n3\n",
        "$Elements\n4\n",
    );
    parse_err(msh(s.as_bytes()), Location::Line(17), "section ended early");
}

#[test]
fn msh_node_index_out_of_range() {
    let s = edit(
        &fixture("tet/two_tets_41.msh"),
        "3 2 3 4 5\n",
        "3 2 3 4 9\n",
    );
    parse_err(msh(s.as_bytes()), Location::Line(36), "refers to node 9");
}

#[test]
fn msh22_negative_node_index() {
    let s = edit(
        &fixture("tet/two_tets_22.msh"),
        "1 1 1 2 3 4",
        "1 1 1 2 3 -4",
    );
    parse_err(msh(s.as_bytes()), Location::Line(15), "negative");
}

#[test]
fn msh_nan_coordinate() {
    let s = edit(&fixture("tet/two_tets_41.msh"), "0 1 0\n", "0 NaN 0\n");
    parse_err(msh(s.as_bytes()), Location::Line(25), "finite");
}

#[test]
fn msh_binary_inf_coordinate() {
    let mut b = msh41_bin();
    let nodes = find(&b, b"$Nodes", 0);
    let at = find(&b, &0.5f64.to_le_bytes(), nodes);
    b[at..at + 8].copy_from_slice(&f64::INFINITY.to_le_bytes());
    parse_err(msh(&b), Location::Byte(at), "finite");
}

#[test]
fn msh_mixed_element_types() {
    let s = edit(&fixture("tet/two_tets_41.msh"), "3 2 4 1\n", "3 2 5 1\n");
    parse_err(msh(s.as_bytes()), Location::Line(35), "mixed element types");
}

#[test]
fn msh_unknown_element_type() {
    let s = edit(
        &fixture("tet/two_tets_22.msh"),
        "1 15 2 0 1 1",
        "1 99 2 0 1 1",
    );
    parse_err(
        msh(s.as_bytes()),
        Location::Line(14),
        "unknown element type 99",
    );
}

#[test]
fn msh_no_tets() {
    let s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n$Elements\n1\n1 2 2 0 1 1 2 3\n$EndElements\n";
    parse_err(msh(s.as_bytes()), Location::Line(13), "no tetrahedra");
}

#[test]
fn msh_binary_big_endian_marker() {
    let mut b = msh41_bin();
    let at = find(&b, b"4.1 1 8\n", 0) + 8;
    b[at..at + 4].copy_from_slice(&[0, 0, 0, 1]);
    parse_err(msh(&b), Location::Byte(at), "big-endian");
}

#[test]
fn msh_binary_bad_marker() {
    let mut b = msh41_bin();
    let at = find(&b, b"4.1 1 8\n", 0) + 8;
    b[at] = 2;
    parse_err(msh(&b), Location::Byte(at), "endianness marker");
}

#[test]
fn msh_binary_truncated() {
    let b = msh41_bin();
    let els = find(&b, b"$Elements\n", 0) + 10;
    let cut = &b[..els + 50];
    parse_err(msh(cut), Location::Byte(els + 16), "the file is truncated");
}

#[test]
fn msh_huge_node_count_does_not_allocate() {
    let s = edit(
        &fixture("tet/two_tets_41.msh"),
        "1 5 1 5\n",
        "1 1000000000000 1 1000000000000\n",
    );
    parse_err(
        msh(s.as_bytes()),
        Location::Line(16),
        "header claims 1000000000000 nodes",
    );
}

#[test]
fn msh_binary_huge_element_count_does_not_allocate() {
    let mut b = msh41_bin();
    let at = find(&b, b"$Elements\n", 0) + 10;
    b[at + 8..at + 16].copy_from_slice(&(1u64 << 40).to_le_bytes());
    parse_err(
        msh(&b),
        Location::Byte(at + 16),
        "header claims 1099511627776 elements",
    );
}

#[test]
fn msh_non_utf8_section_name() {
    let s = fixture("tet/two_tets_41.msh").replacen("$Nodes", "$No\u{1}des", 1);
    let b = s.replacen('\u{1}', "\u{0}", 1).into_bytes();
    let mut b = b;
    let at = find(&b, b"$No\0des", 0) + 3;
    b[at] = 0xff;
    parse_err(msh(&b), Location::Line(15), "has no");
    let mut c = fixture("tet/two_tets_41.msh").into_bytes();
    let at = find(&c, b"liver", 0);
    c[at] = 0xff;
    parse_err(msh(&c), Location::Line(6), "not valid UTF-8");
}

#[test]
fn msh_duplicate_node_tag() {
    let s = edit(
        &fixture("tet/two_tets_41.msh"),
        "3 1 0 5\n1\n2\n",
        "3 1 0 5\n1\n1\n",
    );
    parse_err(msh(s.as_bytes()), Location::Line(15), "defined twice");
}

#[test]
fn msh_flat_tet_names_file_and_tet() {
    let s = edit(
        &fixture("tet/two_tets_41.msh"),
        "1 1 1\n$EndNodes",
        "0.5 0.5 0\n$EndNodes",
    );
    let raw = msh(s.as_bytes()).unwrap();
    match assemble(raw, Path::new("flat.msh")) {
        Err(IoError::Mesh { path, source }) => {
            assert_eq!(path, Path::new("flat.msh"));
            assert!(source.to_string().contains("flat"), "{source}");
        }
        other => panic!("expected a mesh error, got {other:?}"),
    }
}

#[test]
fn msh_repeated_vertex_in_tet() {
    let s = edit(
        &fixture("tet/two_tets_41.msh"),
        "3 2 3 4 5\n",
        "3 2 3 4 4\n",
    );
    let e = assemble(msh(s.as_bytes()).unwrap(), Path::new("r.msh")).unwrap_err();
    assert!(
        e.to_string().contains("r.msh") && e.to_string().contains("twice"),
        "{e}"
    );
}

// ---------------------------------------------------------------- TetGen

fn tg(node: &str, ele: &str) -> Result<io::RawTetMesh, IoError> {
    tetgen::from_bytes(node.as_bytes(), ele.as_bytes())
}

#[track_caller]
fn tg_err(node: &str, ele: &str, file: &str, at: Location, phrase: &str) {
    let r = tg(node, ele);
    if let Err(IoError::Parse { path, .. }) = &r {
        assert!(
            path.to_string_lossy().ends_with(file),
            "error names {}, expected {file}",
            path.display()
        );
    }
    parse_err(r, at, phrase);
}

#[test]
fn tetgen_empty_node_file() {
    tg_err(
        "",
        &fixture("tet/two_tets.ele"),
        ".node",
        Location::Line(1),
        "empty file",
    );
}

#[test]
fn tetgen_empty_ele_file() {
    tg_err(
        &fixture("tet/two_tets.node"),
        "# nothing\n",
        ".ele",
        Location::Line(1),
        "empty file",
    );
}

#[test]
fn tetgen_truncated_node_file() {
    let n = edit(&fixture("tet/two_tets.node"), "5 3 1 1", "6 3 1 1");
    tg_err(
        &n,
        &fixture("tet/two_tets.ele"),
        ".node",
        Location::Line(7),
        "unexpected end of file",
    );
}

#[test]
fn tetgen_extra_points_after_count() {
    let n = edit(&fixture("tet/two_tets.node"), "5 3 1 1", "4 3 1 1");
    tg_err(
        &n,
        &fixture("tet/two_tets.ele"),
        ".node",
        Location::Line(7),
        "after the 4 points",
    );
}

#[test]
fn tetgen_index_out_of_range() {
    let e = edit(&fixture("tet/two_tets.ele"), "1 1 2 3 4 2", "1 1 2 3 5 2");
    tg_err(
        &fixture("tet/two_tets.node"),
        &e,
        ".ele",
        Location::Line(4),
        "refers to point 5",
    );
}

#[test]
fn tetgen_negative_index() {
    let e = edit(&fixture("tet/two_tets.ele"), "0 0 1 2 3 1", "0 -1 1 2 3 1");
    tg_err(
        &fixture("tet/two_tets.node"),
        &e,
        ".ele",
        Location::Line(3),
        "refers to point -1",
    );
}

#[test]
fn tetgen_nan_coordinate() {
    let n = edit(&fixture("tet/two_tets.node"), "2 0 1 0", "2 0 nan 0");
    tg_err(
        &n,
        &fixture("tet/two_tets.ele"),
        ".node",
        Location::Line(5),
        "finite",
    );
}

#[test]
fn tetgen_nonconsecutive_numbers() {
    let n = edit(&fixture("tet/two_tets.node"), "3 0 0 1", "7 0 0 1");
    tg_err(
        &n,
        &fixture("tet/two_tets.ele"),
        ".node",
        Location::Line(6),
        "expected 3",
    );
}

#[test]
fn tetgen_wrong_dimension() {
    let n = edit(&fixture("tet/two_tets.node"), "5 3 1 1", "5 2 1 1");
    tg_err(
        &n,
        &fixture("tet/two_tets.ele"),
        ".node",
        Location::Line(2),
        "expected 3",
    );
}

#[test]
fn tetgen_wrong_nodes_per_tet() {
    let e = edit(&fixture("tet/two_tets.ele"), "2 4 1", "2 8 1");
    tg_err(
        &fixture("tet/two_tets.node"),
        &e,
        ".ele",
        Location::Line(2),
        "expected 4 or 10",
    );
}

#[test]
fn tetgen_huge_count() {
    let n = edit(
        &fixture("tet/two_tets.node"),
        "5 3 1 1",
        "1000000000000 3 1 1",
    );
    tg_err(
        &n,
        &fixture("tet/two_tets.ele"),
        ".node",
        Location::Line(2),
        "header claims",
    );
}

#[test]
fn tetgen_non_utf8_number() {
    let mut n = fixture("tet/two_tets.node").into_bytes();
    let at = find(&n, b"0.5 1\n2", 0);
    n[at] = 0xfe;
    let r = tetgen::from_bytes(&n, fixture("tet/two_tets.ele").as_bytes());
    parse_err(r, Location::Line(4), "not valid UTF-8");
}

// ---------------------------------------------------------------- Medit

fn medit(s: &str) -> Result<io::RawTetMesh, IoError> {
    tet(TetFormat::Medit, s.as_bytes())
}

#[test]
fn medit_empty_file() {
    parse_err(medit("  \n"), Location::Line(1), "empty file");
}

#[test]
fn medit_unknown_version() {
    let s = edit(
        &fixture("tet/two_tets_flipped.mesh"),
        "MeshVersionFormatted 2",
        "MeshVersionFormatted 9",
    );
    parse_err(medit(&s), Location::Line(1), "expected 1, 2, 3 or 4");
}

#[test]
fn medit_truncated() {
    let s = fixture("tet/two_tets_flipped.mesh");
    let cut = &s[..s.find("2 4 3 5").unwrap() + 4];
    parse_err(medit(cut), Location::Line(15), "the file is truncated");
}

#[test]
fn medit_index_out_of_range() {
    let s = edit(
        &fixture("tet/two_tets_flipped.mesh"),
        "2 4 3 5 2",
        "2 4 3 6 2",
    );
    parse_err(medit(&s), Location::Line(17), "refers to vertex 6");
}

#[test]
fn medit_negative_index() {
    let s = edit(
        &fixture("tet/two_tets_flipped.mesh"),
        "1 2 3 4 1",
        "1 -2 3 4 1",
    );
    parse_err(medit(&s), Location::Line(16), "refers to vertex -2");
}

#[test]
fn medit_inf_coordinate() {
    let s = edit(
        &fixture("tet/two_tets_flipped.mesh"),
        "1 1 1 0",
        "1 inf 1 0",
    );
    parse_err(medit(&s), Location::Line(10), "finite");
}

#[test]
fn medit_mixed_element_types() {
    let s = edit(
        &fixture("tet/two_tets_flipped.mesh"),
        "End",
        "Hexahedra\n0\nEnd",
    );
    parse_err(medit(&s), Location::Line(18), "mixed element types");
}

#[test]
fn medit_unknown_section() {
    let s = edit(
        &fixture("tet/two_tets_flipped.mesh"),
        "End",
        "Blobs\n0\nEnd",
    );
    parse_err(medit(&s), Location::Line(18), "expected a section keyword");
}

#[test]
fn medit_huge_count() {
    let s = edit(
        &fixture("tet/two_tets_flipped.mesh"),
        "Tetrahedra\n2",
        "Tetrahedra\n99999999999999",
    );
    parse_err(medit(&s), Location::Line(15), "header claims");
}

#[test]
fn medit_no_tets() {
    let s = "MeshVersionFormatted 2\nDimension 3\nVertices\n1\n0 0 0 0\nEnd\n";
    parse_err(medit(s), Location::Line(6), "no tetrahedra");
}

#[test]
fn medit_non_utf8_keyword() {
    let mut b = fixture("tet/two_tets_flipped.mesh").into_bytes();
    let at = find(&b, b"Tetrahedra", 0);
    b[at + 1] = 0xc3;
    parse_err(
        tet(TetFormat::Medit, &b),
        Location::Line(14),
        "not valid UTF-8",
    );
}

// ---------------------------------------------------------------- VTK legacy

fn vtk(s: &str) -> Result<io::RawTetMesh, IoError> {
    tet(TetFormat::Vtk, s.as_bytes())
}

fn vtk_fx() -> String {
    fixture("tet/two_tets_with_triangle.vtk")
}

#[test]
fn vtk_empty_file() {
    parse_err(vtk(""), Location::Line(1), "empty file");
}

#[test]
fn vtk_unknown_version() {
    let s = edit(&vtk_fx(), "Version 3.0", "Version 9.0");
    parse_err(vtk(&s), Location::Line(1), "expected a legacy version");
}

#[test]
fn vtk_not_unstructured() {
    let s = edit(&vtk_fx(), "UNSTRUCTURED_GRID", "POLYDATA");
    parse_err(vtk(&s), Location::Line(4), "expected UNSTRUCTURED_GRID");
}

#[test]
fn vtk_truncated() {
    let s = vtk_fx();
    let cut = &s[..s.find("4 1 2 3 4").unwrap()];
    parse_err(vtk(cut), Location::Line(8), "the file is truncated");
}

#[test]
fn vtk_index_out_of_range() {
    let s = edit(&vtk_fx(), "4 1 2 3 4", "4 1 2 3 5");
    parse_err(vtk(&s), Location::Line(11), "refers to point 5");
}

#[test]
fn vtk_negative_index() {
    let s = edit(&vtk_fx(), "4 0 1 2 3", "4 0 -1 2 3");
    parse_err(vtk(&s), Location::Line(9), "refers to point -1");
}

#[test]
fn vtk_nan_coordinate() {
    let s = edit(&vtk_fx(), "0 0 1  1 1 1", "0 0 1  1 nan 1");
    parse_err(vtk(&s), Location::Line(7), "finite");
}

#[test]
fn vtk_mixed_element_types() {
    let s = edit(&vtk_fx(), "10\n5\n", "12\n5\n");
    parse_err(vtk(&s), Location::Line(13), "mixed element types");
}

#[test]
fn vtk_wrong_cell_list_size() {
    let s = edit(&vtk_fx(), "CELLS 3 14", "CELLS 3 15");
    parse_err(
        vtk(&s),
        Location::Line(12),
        "found \"CELL_TYPES\", expected cell-list entries",
    );
}

#[test]
fn vtk_cell_type_count_mismatch() {
    let s = edit(
        &vtk_fx(),
        "CELL_TYPES 3\n10\n5\n10\n",
        "CELL_TYPES 2\n10\n5\n",
    );
    parse_err(vtk(&s), Location::Line(13), "2 types for 3 cells");
}

#[test]
fn vtk_huge_count() {
    let s = edit(&vtk_fx(), "POINTS 5 float", "POINTS 5000000000000 float");
    parse_err(vtk(&s), Location::Line(5), "header claims");
}

#[test]
fn vtk_binary_little_endian_data_is_named() {
    let mut b = small_binary(
        TetWriteOptions {
            vtk_binary: true,
            ..Default::default()
        },
        TetFormat::Vtk,
    );
    let cells = find(&b, b"CELLS 6 30\n", 0) + 11;
    for k in 0..30 {
        let at = cells + 4 * k;
        b[at..at + 4].reverse();
    }
    parse_err(tet(TetFormat::Vtk, &b), Location::Byte(cells), "big-endian");
}

#[test]
fn vtk_non_utf8_keyword() {
    let mut b = vtk_fx().into_bytes();
    let at = find(&b, b"CELL_TYPES", 0);
    b[at + 2] = 0x80;
    parse_err(
        tet(TetFormat::Vtk, &b),
        Location::Line(12),
        "not valid UTF-8",
    );
}

// ---------------------------------------------------------------- VTK XML

fn vtu(s: &str) -> Result<io::RawTetMesh, IoError> {
    tet(TetFormat::Vtu, s.as_bytes())
}

fn vtu_fx() -> String {
    fixture("tet/two_tets.vtu")
}

#[test]
fn vtu_empty_file() {
    parse_err(vtu(" \n"), Location::Line(1), "empty file");
}

#[test]
fn vtu_unknown_version() {
    let s = edit(&vtu_fx(), "version=\"0.1\"", "version=\"3.0\"");
    parse_err(vtu(&s), Location::Line(3), "expected 0.1 to 2.x");
}

#[test]
fn vtu_unknown_compressor_is_named() {
    let s = edit(
        &vtu_fx(),
        "byte_order",
        "compressor=\"vtkZstdDataCompressor\" byte_order",
    );
    parse_err(vtu(&s), Location::Line(3), "vtkZstdDataCompressor");
}

#[test]
fn vtu_appended_array_without_appended_data() {
    let s = edit(
        &vtu_fx(),
        "Name=\"offsets\" format=\"ascii\"",
        "Name=\"offsets\" format=\"appended\" offset=\"0\"",
    );
    parse_err(vtu(&s), Location::Line(13), "has no <AppendedData>");
}

fn peer_bytes(name: &str) -> Vec<u8> {
    let f = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/io/peers")
        .join(name);
    std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()))
}

/// Line of the DataArray named `name` in a `.vtu`.
fn array_line(b: &[u8], name: &str) -> usize {
    let at = find(b, format!("Name=\"{name}\"").as_bytes(), 0);
    1 + b[..at].iter().filter(|&&c| c == b'\n').count()
}

#[test]
fn vtu_appended_offset_past_the_data() {
    let b = peer_bytes("vtk_appended_raw.vtu");
    let line = array_line(&b, "material");
    let text = String::from_utf8_lossy(&b[..find(&b, b"<AppendedData", 0)]).into_owned();
    let at = text.find("Name=\"material\"").unwrap();
    let off = at + text[at..].find("offset=\"").unwrap() + 8;
    let end = off + text[off..].find('"').unwrap();
    let mut bad = b[..off].to_vec();
    bad.extend_from_slice(b"99999999");
    bad.extend_from_slice(&b[end..]);
    parse_err(tet(TetFormat::Vtu, &bad), Location::Line(line), "past the");
}

#[test]
fn vtu_corrupt_zlib_block_names_the_array_and_block() {
    let mut b = peer_bytes("vtk_appended_zlib.vtu");
    // The first compressed bytes after the appended marker and the header of the
    // array at offset 0 (the material): overwrite its zlib stream header.
    let start = find(&b, b"_", find(&b, b"<AppendedData", 0)) + 1;
    let header = 4 * 4; // UInt32 header: blocks, block size, last size, one block
    for x in &mut b[start + header..start + header + 4] {
        *x = 0xff;
    }
    let line = array_line(&b, "material");
    match tet(TetFormat::Vtu, &b) {
        Err(IoError::Parse { msg, at, .. }) => {
            assert!(msg.contains("zlib") && msg.contains("block 0"), "{msg}");
            assert!(msg.contains("material"), "{msg}");
            assert_eq!(at, Location::Line(line));
        }
        other => panic!("expected a zlib error, got {other:?}"),
    }
}

#[test]
fn vtu_forged_block_size_is_refused_before_allocating() {
    let mut b = peer_bytes("vtk_appended_lz4.vtu");
    let start = find(&b, b"_", find(&b, b"<AppendedData", 0)) + 1;
    // The last-block size of the first array: claim 4 GB from a few bytes.
    b[start + 8..start + 12].copy_from_slice(&u32::MAX.to_le_bytes());
    match tet(TetFormat::Vtu, &b) {
        Err(IoError::Parse { msg, .. }) => {
            assert!(msg.contains("no codec expands that much"), "{msg}")
        }
        other => panic!("expected a size error, got {other:?}"),
    }
}

#[test]
fn vtk_field_data_with_a_bad_string_length_is_an_error() {
    let mut b = peer_bytes("vtk_field_binary.vtk");
    let at = find(&b, b"note 1 1 string\n", 0) + 16;
    b[at] = 0x3f; // an 8-byte length follows: far past the end
    match tet(TetFormat::Vtk, &b) {
        Err(IoError::Parse { msg, .. }) => assert!(msg.contains("string"), "{msg}"),
        other => panic!("expected a string-length error, got {other:?}"),
    }
}

#[test]
fn vtu_truncated() {
    let s = vtu_fx();
    let cut = &s[..s
        .find("<DataArray type=\"Int32\" Name=\"material\"")
        .unwrap()
        + 10];
    parse_err(vtu(cut), Location::Line(17), "unterminated tag");
}

#[test]
fn vtu_index_out_of_range() {
    let s = edit(&vtu_fx(), "0 1 2 3 1 2 3 4", "0 1 2 3 1 2 3 7");
    parse_err(vtu(&s), Location::Line(12), "refers to point 7");
}

#[test]
fn vtu_negative_index() {
    let s = edit(&vtu_fx(), "0 1 2 3 1 2 3 4", "0 1 -2 3 1 2 3 4");
    parse_err(vtu(&s), Location::Line(12), "refers to point -2");
}

#[test]
fn vtu_nan_coordinate() {
    let s = edit(&vtu_fx(), "0 0 1  1 1 1", "0 0 1  1 NaN 1");
    parse_err(vtu(&s), Location::Line(8), "finite");
}

#[test]
fn vtu_mixed_element_types() {
    let s = edit(
        &vtu_fx(),
        "format=\"ascii\">10 10<",
        "format=\"ascii\">10 12<",
    );
    parse_err(vtu(&s), Location::Line(14), "mixed element types");
}

#[test]
fn vtu_wrong_counts() {
    let s = edit(&vtu_fx(), "NumberOfCells=\"2\"", "NumberOfCells=\"3\"");
    parse_err(vtu(&s), Location::Line(13), "holds 2 values, expected 3");
}

#[test]
fn vtu_huge_count() {
    let s = edit(
        &vtu_fx(),
        "NumberOfPoints=\"5\"",
        "NumberOfPoints=\"5000000000000\"",
    );
    parse_err(
        vtu(&s),
        Location::Line(7),
        "holds 15 values, expected 15000000000000",
    );
}

#[test]
fn vtu_non_utf8() {
    let mut b = vtu_fx().into_bytes();
    let at = find(&b, b"two tets", 0);
    b[at] = 0xff;
    parse_err(
        tet(TetFormat::Vtu, &b),
        Location::Line(2),
        "not valid UTF-8",
    );
}

#[test]
fn vtu_bad_base64() {
    let b = small_binary(
        TetWriteOptions {
            vtu_binary: true,
            ..Default::default()
        },
        TetFormat::Vtu,
    );
    let s = String::from_utf8(b).unwrap();
    let i = s.find("Name=\"types\"").unwrap();
    let j = i + s[i..].find('\n').unwrap() + 1;
    let bad = format!("{}!!!!{}", &s[..j], &s[j + 4..]);
    parse_err(vtu(&bad), Location::Line(17), "base64");
}

#[test]
fn vtu_binary_block_too_short() {
    let b = small_binary(
        TetWriteOptions {
            vtu_binary: true,
            ..Default::default()
        },
        TetFormat::Vtu,
    );
    let s = String::from_utf8(b).unwrap();
    // Replace the types block (6 cells) with one holding 2 bytes.
    let i = s.find("Name=\"types\"").unwrap();
    let j = i + s[i..].find('\n').unwrap() + 1;
    let k = j + s[j..].find('\n').unwrap();
    let mut blk = 2u64.to_le_bytes().to_vec();
    blk.extend_from_slice(&[10, 10]);
    let enc = resect_b64(&blk);
    let bad = format!("{}{enc}{}", &s[..j], &s[k..]);
    parse_err(
        vtu(&bad),
        Location::Line(17),
        "holds 2 bytes, expected 6 for 6 values",
    );
}

/// Test-side base64 (so the test does not trust the encoder under test).
fn resect_b64(d: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in d.chunks(3) {
        let v = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(v >> (18 - 6 * k)) as usize & 63] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

// ---------------------------------------------------------------- STL

fn stl(b: &[u8]) -> Result<resect::geom::TriSurface, IoError> {
    surface_from_bytes(SurfaceFormat::StlBinary, b)
}

fn stl_bin() -> Vec<u8> {
    let s = resect::geom::TriSurface {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        triangles: vec![[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]],
    };
    surface_to_bytes(SurfaceFormat::StlBinary, &s).unwrap()
}

#[test]
fn stl_empty_file() {
    parse_err(stl(b""), Location::Line(1), "empty file");
}

#[test]
fn stl_binary_truncated() {
    let b = stl_bin();
    parse_err(
        stl(&b[..b.len() - 7]),
        Location::Byte(80),
        "announces 4 triangles",
    );
}

#[test]
fn stl_binary_huge_count() {
    let mut b = stl_bin();
    b[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    parse_err(
        stl(&b),
        Location::Byte(80),
        "announces 4294967295 triangles",
    );
}

#[test]
fn stl_binary_zero_triangles() {
    let mut b = vec![0u8; 84];
    b[..6].copy_from_slice(b"binary");
    parse_err(stl(&b), Location::Byte(80), "0 triangles");
}

#[test]
fn stl_binary_nan_coordinate() {
    let mut b = stl_bin();
    let at = 84 + 50 + 12 + 4; // second triangle, first vertex, y
    b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    parse_err(stl(&b), Location::Byte(84 + 50 + 12), "finite");
}

#[test]
fn stl_ascii_truncated() {
    let s = fixture("surface/tetra.stl");
    let cut = &s[..s.find("endsolid").unwrap()];
    parse_err(
        stl(cut.as_bytes()),
        Location::Line(29),
        "expected \"endsolid\"",
    );
}

#[test]
fn stl_ascii_inf_coordinate() {
    let s = edit(
        &fixture("surface/tetra.stl"),
        "vertex 0 0 1\n endloop\nendfacet\nfacet normal -1",
        "vertex 0 0 -inf\n endloop\nendfacet\nfacet normal -1",
    );
    parse_err(stl(s.as_bytes()), Location::Line(6), "finite");
}

#[test]
fn stl_ascii_four_vertices() {
    let s = edit(
        &fixture("surface/tetra.stl"),
        "  vertex 0 0 1\n endloop",
        "  vertex 0 0 1\n  vertex 1 1 1\n endloop",
    );
    parse_err(stl(s.as_bytes()), Location::Line(7), "more than 3 vertices");
}

#[test]
fn stl_ascii_non_utf8() {
    let mut b = fixture("surface/tetra.stl").into_bytes();
    let at = find(&b, b"outer", 0);
    b[at] = 0xff;
    parse_err(stl(&b), Location::Line(3), "not valid UTF-8");
}

// ---------------------------------------------------------------- OBJ

fn obj(s: &str) -> Result<resect::geom::TriSurface, IoError> {
    surface_from_bytes(SurfaceFormat::Obj, s.as_bytes())
}

#[test]
fn obj_empty_file() {
    parse_err(obj(""), Location::Line(1), "no faces");
}

#[test]
fn obj_index_out_of_range() {
    parse_err(
        obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
        Location::Line(4),
        "refers to vertex 9",
    );
}

#[test]
fn obj_zero_index() {
    parse_err(
        obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
        Location::Line(4),
        "start at 1",
    );
}

#[test]
fn obj_negative_index_before_first() {
    parse_err(
        obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n"),
        Location::Line(4),
        "before the first vertex",
    );
}

#[test]
fn obj_nan_coordinate() {
    parse_err(obj("v 0 0 0\nv 1 nan 0\n"), Location::Line(2), "finite");
}

#[test]
fn obj_truncated_vertex() {
    parse_err(obj("v 0 0 0\nv 1 0"), Location::Line(2), "expected 3");
}

#[test]
fn obj_face_with_two_vertices() {
    parse_err(
        obj("v 0 0 0\nv 1 0 0\nf 1 2\n"),
        Location::Line(3),
        "at least 3",
    );
}

#[test]
fn obj_bad_index_token() {
    parse_err(
        obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf a/1 2 3\n"),
        Location::Line(4),
        "expected a vertex index",
    );
}

#[test]
fn obj_non_utf8() {
    let r = surface_from_bytes(SurfaceFormat::Obj, b"v 0 0 0\n# caf\xe9\nf 1 1 1\n");
    parse_err(r, Location::Line(2), "not valid UTF-8");
}

// ---------------------------------------------------------------- PLY

fn ply(b: &[u8]) -> Result<resect::geom::TriSurface, IoError> {
    surface_from_bytes(SurfaceFormat::PlyBinary, b)
}

fn ply_fx() -> String {
    fixture("surface/tetra_extra.ply")
}

#[test]
fn ply_empty_file() {
    parse_err(ply(b""), Location::Line(1), "empty file");
}

#[test]
fn ply_unknown_format() {
    let s = edit(
        &ply_fx(),
        "format ascii 1.0",
        "format binary_middle_endian 1.0",
    );
    parse_err(
        ply(s.as_bytes()),
        Location::Line(2),
        "expected ascii, binary_little_endian",
    );
}

#[test]
fn ply_unknown_version() {
    let s = edit(&ply_fx(), "format ascii 1.0", "format ascii 2.0");
    parse_err(ply(s.as_bytes()), Location::Line(2), "expected 1.0");
}

#[test]
fn ply_truncated_header() {
    let s = ply_fx();
    let cut = &s[..s.find("end_header").unwrap()];
    parse_err(
        ply(cut.as_bytes()),
        Location::Line(13),
        "expected \"end_header\"",
    );
}

#[test]
fn ply_binary_truncated_body() {
    let s = resect::geom::TriSurface {
        positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        triangles: vec![[0, 1, 2]],
    };
    let b = surface_to_bytes(SurfaceFormat::PlyBinary, &s).unwrap();
    let body = find(&b, b"end_header\n", 0) + 11;
    parse_err(
        ply(&b[..b.len() - 3]),
        Location::Byte(body + 73),
        "header claims 3 list entries",
    );
}

#[test]
fn ply_index_out_of_range() {
    let s = edit(&ply_fx(), "3 0 1 3\n", "3 0 1 4\n");
    parse_err(ply(s.as_bytes()), Location::Line(21), "refers to vertex 4");
}

#[test]
fn ply_negative_index() {
    let s = edit(&ply_fx(), "3 0 1 3\n", "3 0 -1 3\n");
    parse_err(ply(s.as_bytes()), Location::Line(21), "refers to vertex -1");
}

#[test]
fn ply_nan_coordinate() {
    let s = edit(&ply_fx(), "0 1 0 255", "0 nan 0 255");
    parse_err(ply(s.as_bytes()), Location::Line(17), "finite");
}

#[test]
fn ply_huge_count() {
    let s = edit(
        &ply_fx(),
        "element vertex 4",
        "element vertex 4000000000000",
    );
    parse_err(ply(s.as_bytes()), Location::Line(14), "header claims");
}

#[test]
fn ply_wrong_count_leaves_data() {
    let s = edit(&ply_fx(), "element edge 1", "element edge 0");
    parse_err(
        ply(s.as_bytes()),
        Location::Line(23),
        "after the last element",
    );
}

#[test]
fn ply_wrong_endianness_reads_out_of_range() {
    let s = resect::geom::TriSurface {
        positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        triangles: vec![[0, 1, 2]],
    };
    let mut b = surface_to_bytes(SurfaceFormat::PlyBinary, &s).unwrap();
    let at = find(&b, b"binary_little_endian", 0);
    b.splice(at..at + 20, b"binary_big_endian".iter().copied());
    let body = find(&b, b"end_header\n", 0) + 11;
    parse_err(
        ply(&b),
        Location::Byte(body + 72),
        "refers to vertex 16777216",
    );
}

#[test]
fn ply_non_utf8_header() {
    let mut b = ply_fx().into_bytes();
    let at = find(&b, b"property float y", 0) + 9;
    b[at] = 0xff;
    parse_err(ply(&b), Location::Line(6), "not valid UTF-8");
}

// ---------------------------------------------------------------- glTF

fn glb_of_triangle() -> Vec<u8> {
    let s = resect::geom::TriSurface {
        positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        triangles: vec![[0, 1, 2]],
    };
    surface_to_bytes(SurfaceFormat::Glb, &s).unwrap()
}

fn glb(b: &[u8]) -> Result<resect::geom::TriSurface, IoError> {
    surface_from_bytes(SurfaceFormat::Glb, b)
}

#[test]
fn gltf_empty_file() {
    parse_err(glb(b""), Location::Line(1), "empty file");
}

#[test]
fn gltf_bad_json_names_line() {
    parse_err(
        glb(b"{\n\"asset\": {\"version\": \"2.0\"},\n\"meshes\": [ oops ]\n}"),
        Location::Line(3),
        "invalid glTF",
    );
}

#[test]
fn gltf_non_utf8() {
    parse_err(
        glb(b"{\n\"asset\": {\"version\": \"2\xff.0\"}}"),
        Location::Line(2),
        "not valid UTF-8",
    );
}

#[test]
fn glb_unknown_version() {
    let mut b = glb_of_triangle();
    b[4] = 1;
    parse_err(glb(&b), Location::Byte(4), "expected 2");
}

#[test]
fn glb_truncated() {
    let b = glb_of_triangle();
    parse_err(glb(&b[..b.len() - 10]), Location::Byte(8), "header says");
}

#[test]
fn glb_json_chunk_past_end() {
    let mut b = glb_of_triangle();
    b[12..16].copy_from_slice(&100_000u32.to_le_bytes());
    parse_err(glb(&b), Location::Byte(12), "runs past the end");
}

#[test]
fn glb_index_out_of_range() {
    let mut b = glb_of_triangle();
    let n = b.len();
    // The last 12 bytes are the three u32 indices.
    b[n - 4..].copy_from_slice(&7u32.to_le_bytes());
    parse_err(glb(&b), Location::Byte(20), "expected < 3");
}

#[test]
fn glb_nan_position() {
    let mut b = glb_of_triangle();
    let n = b.len();
    let at = n - 12 - 36 + 4;
    b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    parse_err(glb(&b), Location::Byte(20), "finite");
}

#[test]
fn gltf_accessor_past_buffer() {
    let json = r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
"accessors":[{"bufferView":0,"componentType":5126,"count":1000,"type":"VEC3","min":[0,0,0],"max":[1,1,1]}],
"bufferViews":[{"buffer":0,"byteLength":36}],
"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}]}"#;
    parse_err(glb(json.as_bytes()), Location::Line(1), "runs past the end");
}

#[test]
fn gltf_bad_base64_uri() {
    let json = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":3,"uri":"data:application/octet-stream;base64,A*A="}]}"#;
    parse_err(glb(json.as_bytes()), Location::Line(1), "base64");
}

/// Regression (io_fuzz): gltf-json 1.4.1 panics in validation when POSITION names
/// a missing accessor.
#[test]
fn gltf_position_accessor_out_of_range_regression() {
    let json = r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":276447231}}]}],
"accessors":[{"componentType":5126,"count":1,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}]}"#;
    parse_err(
        glb(json.as_bytes()),
        Location::Line(1),
        "names accessor 276447231",
    );
}

#[test]
fn gltf_node_cycle_is_an_error() {
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
"nodes":[{"children":[1]},{"children":[0]}]}"#;
    parse_err(
        glb(json.as_bytes()),
        Location::Line(1),
        "deeper than 64 levels",
    );
}

#[test]
fn gltf_node_dag_explosion_is_bounded() {
    // Each node lists the next one twice: 2^40 paths if walked naively.
    let nodes: Vec<String> = (0..40)
        .map(|i| format!("{{\"children\":[{},{}]}}", i + 1, i + 1))
        .collect();
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{},{{}}]}}"#,
        nodes.join(",")
    );
    let t = std::time::Instant::now();
    let r = glb(json.as_bytes());
    assert!(t.elapsed().as_secs() < 10);
    assert!(r.is_err());
}

#[test]
fn msh_coordinate_too_large_for_predicates_names_file_and_vertex() {
    let s = edit(&fixture("tet/two_tets_41.msh"), "0 1 0\n", "0 1e200 0\n");
    match assemble(msh(s.as_bytes()).unwrap(), Path::new("big.msh")) {
        Err(e @ IoError::Mesh { .. }) => {
            let m = e.to_string();
            assert!(m.starts_with("big.msh: vertex 2 has coordinate"), "{m}");
        }
        other => panic!("expected a mesh error, got {other:?}"),
    }
}

#[test]
fn msh_binary_node_index_out_of_range() {
    let mut b = msh41_bin();
    // $Elements header (4 size_t) and block header (3 int, 1 size_t), then
    // the first tet: its tag, then its first node tag.
    let first_node = find(&b, b"$Elements\n", 0) + 10 + 32 + 20 + 8;
    b[first_node..first_node + 8].copy_from_slice(&999u64.to_le_bytes());
    parse_err(msh(&b), Location::Byte(first_node), "refers to node 999");
}

fn vtp(s: &str) -> Result<io::Centerline, IoError> {
    io::centerline_from_bytes(s.as_bytes())
}

/// VTK's ASCII centerline: two polylines through 12 points with a `Radius` array.
fn vtp_fx() -> String {
    fixture("peers/vtk_centerline_ascii.vtp")
}

#[test]
fn vtp_empty_file() {
    parse_err(vtp(" \n"), Location::Line(1), "type=\"PolyData\"");
}

#[test]
fn vtp_an_unstructured_grid_is_not_a_centerline() {
    parse_err(vtp(&vtu_fx()), Location::Line(3), "expected \"PolyData\"");
}

#[test]
fn vtp_polygons_are_refused_as_a_surface() {
    let s = edit(&vtp_fx(), "NumberOfPolys=\"0\"", "NumberOfPolys=\"3\"");
    parse_err(vtp(&s), Location::Line(3), "3 polygons (<Polys>)");
}

#[test]
fn vtp_no_lines() {
    let s = edit(&vtp_fx(), "NumberOfLines=\"2\"", "NumberOfLines=\"0\"");
    let s = edit(&s, "          8 14\n", "");
    parse_err(vtp(&s), Location::Line(3), "no lines");
}

#[test]
fn vtp_line_refers_past_the_points() {
    let s = edit(&vtp_fx(), "          10 11\n", "          10 12\n");
    parse_err(
        vtp(&s),
        Location::Line(40),
        "line 1 refers to point 12; expected 0..12",
    );
}

#[test]
fn vtp_line_of_one_point() {
    let s = edit(
        &vtp_fx(),
        "          6 7 6 7 8 9\n          10 11\n",
        "          6 7 6\n",
    );
    let s = edit(&s, "          8 14\n", "          8 9\n");
    parse_err(vtp(&s), Location::Line(42), "line 1 has 1 point(s)");
}

#[test]
fn vtp_counts_disagree() {
    let s = edit(&vtp_fx(), "          8 14\n", "          8 15\n");
    parse_err(
        vtp(&s),
        Location::Line(37),
        "line connectivity holds 14 values, expected 15",
    );
}

#[test]
fn vtp_negative_radius_is_named() {
    let s = edit(&vtp_fx(), "          1.6 1.7", "          -1.6 1.7");
    parse_err(
        vtp(&s),
        Location::Line(7),
        "\"Radius\": radius -1.6 at point 6",
    );
}

#[test]
fn vtp_radius_of_three_components() {
    let s = edit(
        &vtp_fx(),
        "Name=\"Radius\"",
        "Name=\"Radius\" NumberOfComponents=\"3\"",
    );
    parse_err(vtp(&s), Location::Line(5), "has 3 components, expected 1");
}

#[test]
fn vtp_truncated_zlib_block_names_the_array() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/liver-spl/vessels/caudate_veins_centerline.vtp");
    let s = std::fs::read_to_string(path).unwrap();
    // Cut the point coordinates' base64 short.
    let at = s.find("Name=\"Points\"").unwrap();
    let from = at + s[at..].find('\n').unwrap() + 1;
    let to = from + s[from..].find('\n').unwrap();
    let s = format!("{}{}", &s[..from + (to - from) / 2], &s[to..]);
    parse_err(vtp(&s), Location::Line(10), "point coordinates");
}
