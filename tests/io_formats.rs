//! Round trips of every format (write, then read gives the same mesh bit for
//! bit), and the hand-written fixtures under `tests/fixtures/io/` read as
//! expected.

use resect::geom::TriSurface;
use resect::mesh::grid::box_mesh;
use resect::mesh::io::{
    self, assemble, read_surface, read_tet_mesh, read_tet_mesh_raw, read_tet_mesh_with_cells,
    surface_from_bytes, surface_to_bytes, tet_mesh_from_bytes, tet_mesh_to_bytes, tetgen,
    write_surface, write_surface_with, write_tet_mesh, write_tet_mesh_with, CellData, MshFormat,
    SurfaceFormat, TetFormat, TetWriteOptions,
};
use resect::mesh::TetMesh;
use std::path::{Path, PathBuf};

fn fixture(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/io")
        .join(p)
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("resect-io-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A box with non-round coordinates, three materials and codes using all 64 bits.
fn test_mesh() -> (TetMesh, Vec<u64>) {
    let mut m = box_mesh([3, 2, 2], [-1.1, 0.3, 2.7], [2.9, 1.7, 5.3]);
    for (t, mat) in m.materials.iter_mut().enumerate() {
        *mat = (t % 3) as u32 + 1;
    }
    let codes = (0..m.tets.len() as u64)
        .map(|t| t.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (t % 5))
        .collect();
    (m, codes)
}

fn same_mesh(a: &TetMesh, b: &TetMesh, what: &str) {
    assert_eq!(a.positions.len(), b.positions.len(), "{what}: vertex count");
    for (i, (p, q)) in a.positions.iter().zip(&b.positions).enumerate() {
        assert!(
            p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{what}: vertex {i} {p:?} != {q:?}"
        );
    }
    assert_eq!(a.tets, b.tets, "{what}: tets");
    assert_eq!(a.materials, b.materials, "{what}: materials");
}

fn tet_round_trip(format: TetFormat, opts: TetWriteOptions, with_codes: bool, what: &str) {
    let (mesh, codes) = test_mesh();
    let cells = CellData {
        code: Some(&codes),
        ..Default::default()
    };
    let bytes = tet_mesh_to_bytes(format, &mesh, cells, &opts).unwrap();
    let raw = tet_mesh_from_bytes(format, &bytes).unwrap_or_else(|e| panic!("{what}: {e}"));
    let (back, rep, c) = assemble(raw, Path::new(what)).unwrap();
    assert_eq!(rep.flipped, 0, "{what}: written tets are positive");
    same_mesh(&mesh, &back, what);
    if with_codes {
        assert_eq!(c.as_deref(), Some(&codes[..]), "{what}: codes");
    }
}

#[test]
fn msh41_ascii_round_trip_with_codes() {
    let o = TetWriteOptions {
        msh: MshFormat::Ascii41,
        ..Default::default()
    };
    tet_round_trip(TetFormat::Msh, o, true, "msh 4.1 ascii");
}

#[test]
fn msh41_binary_round_trip_with_codes() {
    let o = TetWriteOptions {
        msh: MshFormat::Binary41,
        ..Default::default()
    };
    tet_round_trip(TetFormat::Msh, o, true, "msh 4.1 binary");
}

#[test]
fn msh22_ascii_round_trip() {
    let o = TetWriteOptions {
        msh: MshFormat::Ascii22,
        ..Default::default()
    };
    tet_round_trip(TetFormat::Msh, o, true, "msh 2.2 ascii");
}

#[test]
fn msh22_binary_round_trip() {
    let o = TetWriteOptions {
        msh: MshFormat::Binary22,
        ..Default::default()
    };
    tet_round_trip(TetFormat::Msh, o, true, "msh 2.2 binary");
}

/// Physical names of a written `.msh` ("tag name" per line).
fn physical_names(bytes: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(bytes);
    let start = text
        .find("$PhysicalNames\n")
        .expect("a $PhysicalNames section")
        + 15;
    let end = text.find("$EndPhysicalNames").expect("its end");
    text[start..end]
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect()
}

#[test]
fn msh_group_names_spell_codes_as_the_report_does() {
    // Two operations: code 1 is "inside op 0 only", which the report prints "10".
    let mut mesh = box_mesh([1, 1, 1], [0.0; 3], [1.0; 3]);
    let n = mesh.tets.len();
    for (t, m) in mesh.materials.iter_mut().enumerate() {
        *m = if t < n / 2 { 1 } else { 2 };
    }
    let codes: Vec<u64> = (0..n as u64).map(|t| t % 2).collect();
    for msh in [MshFormat::Ascii41, MshFormat::Ascii22] {
        let o = TetWriteOptions {
            msh,
            ..Default::default()
        };
        let cells = CellData {
            code: Some(&codes),
            ops: 2,
            legend: None,
        };
        let bytes = tet_mesh_to_bytes(TetFormat::Msh, &mesh, cells, &o).unwrap();
        // One group per (material, code), each tag once.
        assert_eq!(
            physical_names(&bytes),
            [
                "3 1 \"material=1 code=00\"",
                "3 2 \"material=1 code=10\"",
                "3 3 \"material=2 code=00\"",
                "3 4 \"material=2 code=10\""
            ],
            "{msh:?}"
        );
        let raw = tet_mesh_from_bytes(TetFormat::Msh, &bytes).unwrap();
        assert_eq!(raw.codes.as_deref(), Some(&codes[..]), "{msh:?}");
        assert_eq!(raw.materials, mesh.materials, "{msh:?}");
        // Two operations, though no tet is inside the second.
        assert_eq!(raw.code_ops, 2, "{msh:?}");
    }
}

#[test]
fn msh_without_codes_names_materials_and_avoids_tag_zero() {
    let mut mesh = box_mesh([1, 1, 1], [0.0; 3], [1.0; 3]);
    for (t, m) in mesh.materials.iter_mut().enumerate() {
        *m = [0, 3][t % 2];
    }
    let bytes = tet_mesh_to_bytes(
        TetFormat::Msh,
        &mesh,
        CellData::default(),
        &TetWriteOptions::default(),
    )
    .unwrap();
    // Material 3 keeps its tag (what other readers take as the material); Gmsh
    // drops physical tag 0, so material 0 gets the next free tag and its name.
    assert_eq!(
        physical_names(&bytes),
        ["3 4 \"material=0\"", "3 3 \"material=3\""]
    );
    let raw = tet_mesh_from_bytes(TetFormat::Msh, &bytes).unwrap();
    assert_eq!(raw.materials, mesh.materials);
    assert!(raw.codes.is_none());
}

#[test]
fn msh_from_resect_before_0_2_reads_its_code_groups_msb_first() {
    // The old layout: material and code in separate groups, bits MSB first.
    let text = std::fs::read_to_string(fixture("tet/two_tets_41.msh"))
        .unwrap()
        .replace("\"tumour\"", "\"code=10\"");
    let raw = tet_mesh_from_bytes(TetFormat::Msh, text.as_bytes()).unwrap();
    // Entity 1 has groups 1 ("liver", material 1); entity 2 has group 2, now the
    // old-style code group 0b10 = 2, its material falls back to the entity tag.
    assert_eq!(raw.materials, [1, 2]);
    assert_eq!(raw.codes.as_deref(), Some(&[0, 2][..]));
}

#[test]
fn duplicate_tets_are_refused_on_load() {
    // A Gmsh 2.2 file listing the tet once per physical tag, as Gmsh writes an
    // element that two physical groups contain.
    let text =
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n\
                $EndNodes\n$Elements\n2\n1 4 2 1 1 1 2 3 4\n2 4 2 7 1 1 2 3 4\n$EndElements\n";
    let d = tmp_dir("dup");
    let p = d.join("dup.msh");
    std::fs::write(&p, text).unwrap();
    let e = read_tet_mesh(&p).unwrap_err();
    assert!(
        matches!(
            e,
            io::IoError::DuplicateTets {
                count: 1,
                first: (0, 1),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("dup.msh"), "{e}");
    // validate's path still loads it, to report the problem.
    let raw = read_tet_mesh_raw(&p).unwrap();
    assert!(io::assemble_unchecked(raw, &p).is_ok());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn medit_round_trip_with_codes() {
    tet_round_trip(TetFormat::Medit, TetWriteOptions::default(), true, "medit");
}

#[test]
fn medit_without_codes_keeps_materials_as_references() {
    let (mesh, _) = test_mesh();
    let bytes = tet_mesh_to_bytes(
        TetFormat::Medit,
        &mesh,
        CellData::default(),
        &TetWriteOptions::default(),
    )
    .unwrap();
    assert!(!String::from_utf8_lossy(&bytes).contains("resect-group"));
    let raw = tet_mesh_from_bytes(TetFormat::Medit, &bytes).unwrap();
    assert_eq!(raw.materials, mesh.materials);
    assert!(raw.codes.is_none());
}

#[test]
fn vtk_ascii_round_trip_with_codes() {
    tet_round_trip(
        TetFormat::Vtk,
        TetWriteOptions::default(),
        true,
        "vtk ascii",
    );
}

#[test]
fn vtk_binary_round_trip_with_codes() {
    let o = TetWriteOptions {
        vtk_binary: true,
        ..Default::default()
    };
    tet_round_trip(TetFormat::Vtk, o, true, "vtk binary");
}

#[test]
fn vtu_ascii_round_trip_with_codes() {
    tet_round_trip(
        TetFormat::Vtu,
        TetWriteOptions::default(),
        true,
        "vtu ascii",
    );
}

#[test]
fn vtu_binary_round_trip_with_codes() {
    let o = TetWriteOptions {
        vtu_binary: true,
        ..Default::default()
    };
    tet_round_trip(TetFormat::Vtu, o, true, "vtu binary");
}

#[test]
fn vtu_zlib_round_trip_with_codes() {
    let o = TetWriteOptions {
        vtu_compress: true,
        ..Default::default()
    };
    tet_round_trip(TetFormat::Vtu, o, true, "vtu zlib");
}

#[test]
fn tetgen_round_trip_with_codes() {
    let (mesh, codes) = test_mesh();
    let cells = CellData {
        code: Some(&codes),
        ..Default::default()
    };
    let (node, ele) = tetgen::to_bytes(&mesh, cells);
    let raw = tetgen::from_bytes(&node, &ele).unwrap();
    let (back, _, c) = assemble(raw, Path::new("tetgen")).unwrap();
    same_mesh(&mesh, &back, "tetgen");
    assert_eq!(c.as_deref(), Some(&codes[..]), "tetgen codes");
    // Without codes: one attribute, no code comment, none read back.
    let (node, ele) = tetgen::to_bytes(&mesh, CellData::default());
    assert!(ele.starts_with(format!("{} 4 1\n", mesh.tets.len()).as_bytes()));
    let raw = tetgen::from_bytes(&node, &ele).unwrap();
    assert!(raw.codes.is_none());
    assert_eq!(raw.materials, mesh.materials);
}

#[test]
fn file_round_trip_by_extension() {
    let (mesh, codes) = test_mesh();
    let d = tmp_dir("ext");
    for name in ["m.msh", "m.vtk", "m.vtu", "m.mesh", "m.node"] {
        let p = d.join(name);
        write_tet_mesh(
            &p,
            &mesh,
            CellData {
                code: Some(&codes),
                ..Default::default()
            },
        )
        .unwrap();
        let (back, _, c) = read_tet_mesh_with_cells(&p).unwrap_or_else(|e| panic!("{e}"));
        same_mesh(&mesh, &back, name);
        assert_eq!(c.as_deref(), Some(&codes[..]), "{name}");
    }
    // The .ele path reads the same pair.
    let (back, _) = read_tet_mesh(&d.join("m.ele")).unwrap();
    same_mesh(&mesh, &back, "m.ele");
    // Explicit options through the path API.
    let p = d.join("b.msh");
    let o = TetWriteOptions {
        msh: MshFormat::Binary41,
        ..Default::default()
    };
    write_tet_mesh_with(&p, &mesh, CellData::default(), &o).unwrap();
    let raw = read_tet_mesh_raw(&p).unwrap();
    assert!(raw.codes.is_none());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn unknown_extensions_are_named() {
    let e = read_tet_mesh(Path::new("x.foo")).unwrap_err();
    assert!(matches!(e, io::IoError::UnknownFormat { .. }), "{e}");
    assert!(e.to_string().contains(".msh"));
    let e = read_surface(Path::new("x.stp")).unwrap_err();
    assert!(e.to_string().contains(".stl"), "{e}");
}

#[test]
fn code_length_mismatch_is_an_error() {
    let (mesh, codes) = test_mesh();
    let e = tet_mesh_to_bytes(
        TetFormat::Vtu,
        &mesh,
        CellData {
            code: Some(&codes[1..]),
            ..Default::default()
        },
        &TetWriteOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("codes per tet"), "{e}");
}

/// Renumbers vertices by first use, as readers that merge vertices return them.
fn canonical(s: &TriSurface) -> TriSurface {
    let mut map = vec![u32::MAX; s.positions.len()];
    let mut out = TriSurface::default();
    for t in &s.triangles {
        let t2 = t.map(|v| {
            if map[v as usize] == u32::MAX {
                map[v as usize] = out.positions.len() as u32;
                out.positions.push(s.positions[v as usize]);
            }
            map[v as usize]
        });
        out.triangles.push(t2);
    }
    out
}

/// The boundary of the test box; `f32` rounds every coordinate to single precision.
fn test_surface(f32_exact: bool) -> TriSurface {
    let (m, _) = test_mesh();
    let (adj, _) = resect::mesh::Adjacency::build(&m);
    let mut s = TriSurface {
        positions: m.positions.clone(),
        triangles: Vec::new(),
    };
    for t in 0..m.num_tets() {
        for f in 0..4 {
            if adj.across(t, f).is_none() {
                s.triangles.push(m.face(t, f));
            }
        }
    }
    if f32_exact {
        for p in &mut s.positions {
            *p = p.map(|v| v as f32 as f64);
        }
    }
    canonical(&s)
}

fn same_surface(a: &TriSurface, b: &TriSurface, what: &str) {
    assert_eq!(a.triangles, b.triangles, "{what}: triangles");
    assert_eq!(a.positions.len(), b.positions.len(), "{what}: vertices");
    for (p, q) in a.positions.iter().zip(&b.positions) {
        assert!(
            p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{what}: {p:?} != {q:?}"
        );
    }
}

#[test]
fn surface_round_trips() {
    for (format, f32_exact, what) in [
        (SurfaceFormat::StlBinary, true, "stl binary"),
        (SurfaceFormat::StlAscii, false, "stl ascii"),
        (SurfaceFormat::Obj, false, "obj"),
        (SurfaceFormat::PlyBinary, false, "ply binary"),
        (SurfaceFormat::PlyAscii, false, "ply ascii"),
        (SurfaceFormat::Glb, true, "glb"),
        (SurfaceFormat::Gltf, true, "gltf"),
    ] {
        let s = test_surface(f32_exact);
        let bytes = surface_to_bytes(format, &s).unwrap();
        let back = surface_from_bytes(format, &bytes).unwrap_or_else(|e| panic!("{what}: {e}"));
        same_surface(&s, &back, what);
        assert!(
            (back.volume() - 4.0 * 1.4 * 2.6).abs() < 1e-5,
            "{what}: volume {}",
            back.volume()
        );
    }
}

#[test]
fn surface_files_by_extension() {
    let s = test_surface(true);
    let d = tmp_dir("surf");
    for name in ["s.stl", "s.obj", "s.ply", "s.glb", "s.gltf"] {
        let p = d.join(name);
        write_surface(&p, &s).unwrap();
        let back = read_surface(&p).unwrap_or_else(|e| panic!("{e}"));
        same_surface(&s, &back, name);
    }
    let p = d.join("a.stl");
    write_surface_with(&p, &s, SurfaceFormat::StlAscii).unwrap();
    assert!(std::fs::read(&p).unwrap().starts_with(b"solid"));
    same_surface(&s, &read_surface(&p).unwrap(), "ascii stl file");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn gltf_with_external_bin_file() {
    // Turn the embedded buffer into a relative file "mesh data.bin".
    let s = test_surface(true);
    let text = String::from_utf8(surface_to_bytes(SurfaceFormat::Gltf, &s).unwrap()).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let uri = json["buffers"][0]["uri"].as_str().unwrap().to_string();
    let glb = surface_to_bytes(SurfaceFormat::Glb, &s).unwrap();
    let bin_len = json["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
    let bin = &glb[glb.len() - bin_len.next_multiple_of(4)..][..bin_len];
    assert!(uri.starts_with("data:"));
    json["buffers"][0]["uri"] = serde_json::Value::String("mesh%20data.bin".into());
    let d = tmp_dir("gltf");
    std::fs::write(d.join("mesh data.bin"), bin).unwrap();
    std::fs::write(d.join("m.gltf"), json.to_string()).unwrap();
    same_surface(
        &s,
        &read_surface(&d.join("m.gltf")).unwrap(),
        "external bin",
    );
    // From memory the file cannot be found: a named error, not a panic.
    let e = surface_from_bytes(SurfaceFormat::Gltf, json.to_string().as_bytes()).unwrap_err();
    assert!(e.to_string().contains("external file"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

fn two_tets_expect(m: &TetMesh, mats: [u32; 2]) {
    assert_eq!(m.num_vertices(), 5);
    assert_eq!(m.num_tets(), 2);
    assert_eq!(m.materials, mats.to_vec());
    assert!((m.volume() - 0.5).abs() < 1e-15, "{}", m.volume());
    assert!(resect::mesh::validate::validate(m).is_valid());
}

#[test]
fn fixture_msh41_physical_tags_and_skipped_triangle() {
    let raw = read_tet_mesh_raw(&fixture("tet/two_tets_41.msh")).unwrap();
    assert_eq!(raw.ignored_elements, 1);
    let (m, _) = read_tet_mesh(&fixture("tet/two_tets_41.msh")).unwrap();
    two_tets_expect(&m, [1, 2]);
}

#[test]
fn fixture_msh22_falls_back_to_elementary_tag() {
    let raw = read_tet_mesh_raw(&fixture("tet/two_tets_22.msh")).unwrap();
    assert_eq!(raw.ignored_elements, 1);
    let (m, _) = read_tet_mesh(&fixture("tet/two_tets_22.msh")).unwrap();
    two_tets_expect(&m, [1, 7]);
}

#[test]
fn fixture_tetgen_zero_based_with_attributes() {
    let (m, _) = read_tet_mesh(&fixture("tet/two_tets.node")).unwrap();
    two_tets_expect(&m, [1, 2]);
}

#[test]
fn fixture_medit_flips_negative_tet() {
    let raw = read_tet_mesh_raw(&fixture("tet/two_tets_flipped.mesh")).unwrap();
    assert_eq!(raw.ignored_elements, 1);
    let (m, rep) = read_tet_mesh(&fixture("tet/two_tets_flipped.mesh")).unwrap();
    assert_eq!(rep.flipped, 1);
    two_tets_expect(&m, [1, 2]);
}

#[test]
fn fixture_vtk_skips_triangle_cell() {
    let raw = read_tet_mesh_raw(&fixture("tet/two_tets_with_triangle.vtk")).unwrap();
    assert_eq!(raw.ignored_elements, 1);
    let (m, _) = read_tet_mesh(&fixture("tet/two_tets_with_triangle.vtk")).unwrap();
    two_tets_expect(&m, [1, 2]);
}

#[test]
fn fixture_vtu_materials_and_codes() {
    let (m, _, c) = read_tet_mesh_with_cells(&fixture("tet/two_tets.vtu")).unwrap();
    two_tets_expect(&m, [1, 2]);
    assert_eq!(c, Some(vec![5, 6]));
}

#[test]
fn fixture_stl_ascii_merges_vertices() {
    let s = read_surface(&fixture("surface/tetra.stl")).unwrap();
    assert_eq!(s.positions.len(), 4);
    assert_eq!(s.triangles.len(), 4);
    assert!((s.volume() - 1.0 / 6.0).abs() < 1e-15);
}

#[test]
fn fixture_obj_quads_all_reference_forms() {
    let s = read_surface(&fixture("surface/cube_quads.obj")).unwrap();
    assert_eq!(s.positions.len(), 8);
    assert_eq!(s.triangles.len(), 12);
    assert!((s.volume() - 1.0).abs() < 1e-15, "{}", s.volume());
}

#[test]
fn fixture_ply_skips_extra_properties_and_elements() {
    let s = read_surface(&fixture("surface/tetra_extra.ply")).unwrap();
    assert_eq!(s.positions.len(), 4);
    assert_eq!(s.triangles.len(), 4);
    assert!((s.volume() - 1.0 / 6.0).abs() < 1e-15);
}

#[test]
fn ply_big_endian_and_float_types() {
    let mut b = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
    for p in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        for v in p {
            b.extend_from_slice(&v.to_be_bytes());
        }
    }
    b.push(3);
    for i in 0u32..3 {
        b.extend_from_slice(&i.to_be_bytes());
    }
    let s = surface_from_bytes(SurfaceFormat::PlyBinary, &b).unwrap();
    assert_eq!(s.triangles, vec![[0, 1, 2]]);
    assert_eq!(s.positions[1], [1.0, 0.0, 0.0]);
}

#[test]
fn binary_stl_whose_header_starts_with_solid() {
    let s = test_surface(true);
    let mut b = surface_to_bytes(SurfaceFormat::StlBinary, &s).unwrap();
    b[..5].copy_from_slice(b"solid");
    same_surface(
        &s,
        &surface_from_bytes(SurfaceFormat::StlBinary, &b).unwrap(),
        "solid header",
    );
}

#[test]
fn vtk_51_offsets_connectivity_layout_and_field_data() {
    let s = "# vtk DataFile Version 5.1\nvtk 5.1 layout\nASCII\nDATASET UNSTRUCTURED_GRID\n\
POINTS 5 double\n0 0 0 1 0 0 0 1 0 0 0 1 1 1 1\n\
CELLS 3 8\nOFFSETS vtktypeint64\n0 4 8\nCONNECTIVITY vtktypeint64\n0 1 2 3 1 2 3 4\n\
CELL_TYPES 2\n10\n10\n\
CELL_DATA 2\nFIELD FieldData 2\nmaterial 1 2 int\n3 4\ncode 1 2 vtktypeint64\n7 8\n";
    let raw = tet_mesh_from_bytes(TetFormat::Vtk, s.as_bytes()).unwrap();
    assert_eq!(raw.tets, vec![[0, 1, 2, 3], [1, 2, 3, 4]]);
    assert_eq!(raw.materials, vec![3, 4]);
    assert_eq!(raw.codes, Some(vec![7, 8]));
}

/// A file under `tests/fixtures/io/peers/` (made by tools/make_format_fixtures.py
/// with the real Gmsh, meshio and VTK), read raw.
fn peer(name: &str) -> io::RawTetMesh {
    read_tet_mesh_raw(&fixture(&format!("peers/{name}"))).unwrap_or_else(|e| panic!("{e}"))
}

/// Same points (bit for bit, except in ASCII files written by VTK and Gmsh,
/// which print 11 and 16 significant digits: `text` allows 1e-10 of the size),
/// and the same tets with the same materials and codes; `any_order` when the
/// writer renumbers elements (Gmsh groups them by entity).
fn same_raw(a: &io::RawTetMesh, b: &io::RawTetMesh, text: bool, any_order: bool, what: &str) {
    assert_eq!(a.positions.len(), b.positions.len(), "{what}: points");
    let tol = if text { 1e-10 } else { 0.0 };
    for (i, (p, q)) in a.positions.iter().zip(&b.positions).enumerate() {
        assert!(
            p.iter()
                .zip(q)
                .all(|(x, y)| (x - y).abs() <= tol * x.abs().max(1.0)),
            "{what}: point {i} {p:?} != {q:?}"
        );
    }
    if any_order {
        assert_eq!(cells_sorted(a), cells_sorted(b), "{what}: cells");
        return;
    }
    assert_eq!(a.tets, b.tets, "{what}: tets");
    assert_eq!(a.materials, b.materials, "{what}: materials");
    assert_eq!(a.codes, b.codes, "{what}: codes");
}

/// (tet, material, code) of every cell, sorted.
fn cells_sorted(m: &io::RawTetMesh) -> Vec<([u64; 4], u32, Option<u64>)> {
    let mut v: Vec<_> = (0..m.tets.len())
        .map(|t| (m.tets[t], m.materials[t], m.codes.as_ref().map(|c| c[t])))
        .collect();
    v.sort_unstable();
    v
}

#[test]
fn vtu_and_vtk_files_from_vtk_and_meshio_read_as_the_file_they_were_made_from() {
    let reference = peer("ref.vtu");
    assert_eq!(reference.tets.len(), 666);
    assert_eq!(reference.material_array.as_deref(), Some("material"));
    let codes = reference.codes.as_deref().expect("ref.vtu has codes");
    assert_eq!(codes.iter().max(), Some(&3), "two operations, four regions");
    for name in [
        "vtk_appended_raw.vtu",
        "vtk_appended_base64.vtu",
        "vtk_appended_zlib.vtu",
        "vtk_appended_lz4.vtu",
        "vtk_appended_base64_lzma.vtu",
        "vtk_inline_zlib.vtu",
        "vtk_field_ascii.vtk",
        "vtk_field_binary.vtk",
        "meshio_zlib.vtu",
        "meshio_lzma.vtu",
        "meshio_none.vtu",
        "meshio_binary.vtk",
    ] {
        let raw = peer(name);
        same_raw(&reference, &raw, name.contains("ascii"), false, name);
        assert_eq!(raw.material_array.as_deref(), Some("material"), "{name}");
    }
}

#[test]
fn gmsh_resaves_of_a_partitioned_msh_keep_each_tet_once_with_its_region() {
    let reference = peer("ref.vtu");
    for name in ["gmsh_22.msh", "gmsh_22_binary.msh", "gmsh_41_binary.msh"] {
        let raw = peer(name);
        same_raw(&reference, &raw, !name.contains("binary"), true, name);
        // Each tet once: assemble (which refuses duplicates) accepts it.
        assemble(raw, Path::new(name)).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn materials_named_as_meshio_and_gmsh_name_them_are_read() {
    let boxes = peer("boxes.msh");
    let mut counts = std::collections::BTreeMap::new();
    for &m in &boxes.materials {
        *counts.entry(m).or_insert(0) += 1;
    }
    assert_eq!(counts.len(), 2, "two boxes, two materials: {counts:?}");
    // meshio's gmsh:physical, with the boundary triangles first (mixed cells).
    let mixed = peer("meshio_mixed_gmsh_physical.vtu");
    assert_eq!(mixed.material_array.as_deref(), Some("gmsh:physical"));
    assert!(mixed.ignored_elements > 0, "triangles are skipped");
    assert_eq!(mixed.tets, boxes.tets);
    assert_eq!(mixed.materials, boxes.materials);
    // Gmsh's own .vtk: CellEntityIds (each box's volume tag is its physical tag).
    let g = peer("gmsh_boxes.vtk");
    assert_eq!(g.material_array.as_deref(), Some("CellEntityIds"));
    assert_eq!(g.tets.len(), boxes.tets.len());
    assert_eq!(g.materials, boxes.materials);
}

#[test]
fn unused_cell_arrays_are_listed_and_the_best_material_array_wins() {
    let text = std::fs::read_to_string(fixture("tet/two_tets.vtu")).unwrap();
    // Add meshio-style arrays beside resect's own "material".
    let extra = "<DataArray type=\"Int32\" Name=\"gmsh:physical\" format=\"ascii\">7 8</DataArray>\n\
                 <DataArray type=\"Float64\" Name=\"quality\" format=\"ascii\">0.5 0.25</DataArray>\n";
    let at = text.find("</CellData>").expect("the fixture has cell data");
    let text = format!("{}{extra}{}", &text[..at], &text[at..]);
    let raw = tet_mesh_from_bytes(TetFormat::Vtu, text.as_bytes()).unwrap();
    let plain = read_tet_mesh_raw(&fixture("tet/two_tets.vtu")).unwrap();
    assert_eq!(raw.material_array.as_deref(), Some("material"));
    assert_eq!(raw.materials, plain.materials);
    let mut ignored = raw.ignored_cell_arrays.clone();
    ignored.sort();
    assert_eq!(ignored, ["gmsh:physical", "quality"]);
}

/// VTK's centerline files (`tools/make_format_fixtures.py`): appended raw Float32
/// points with VMTK's radius name and UInt64 headers, inline LZ4, and ASCII, each
/// the helix p_i = (10 cos 0.3i, 10 sin 0.3i, 2i), radius 1 + 0.1i, as two
/// polylines (points 0–7 and 6–11).
#[test]
fn vtk_centerlines_read_as_the_helix_they_hold() {
    let cases = [
        (
            "vtk_centerline_appended_raw.vtp",
            "MaximumInscribedSphereRadius",
            1e-6,
        ),
        ("vtk_centerline_inline_lz4.vtp", "Radius", 1e-15),
        ("vtk_centerline_ascii.vtp", "Radius", 1e-15),
    ];
    for (name, array, rel) in cases {
        let c = io::read_centerline(&fixture("peers").join(name)).unwrap();
        assert_eq!(
            c.lines,
            vec![(0..8).collect::<Vec<u32>>(), (6..12).collect()],
            "{name}"
        );
        assert_eq!(c.radius_array.as_deref(), Some(array), "{name}");
        let radius = c.radius.as_ref().unwrap();
        assert_eq!((c.points.len(), radius.len()), (12, 12), "{name}");
        for (i, (p, r)) in c.points.iter().zip(radius).enumerate() {
            let a = 0.3 * i as f64;
            let want = [10.0 * a.cos(), 10.0 * a.sin(), 2.0 * i as f64];
            let d = p
                .iter()
                .zip(want)
                .map(|(x, w)| (x - w).abs())
                .fold(0.0, f64::max);
            assert!(d <= rel * 20.0, "{name}: point {i} {p:?}");
            let want = 1.0 + 0.1 * i as f64;
            assert!((r - want).abs() <= rel * 3.0, "{name}: radius {i}");
        }
    }
}

/// A centerline written as `.vtp` in each encoding reads back bit for bit, and
/// the reader names a centerline file by its extension only.
#[test]
fn centerlines_round_trip_in_every_encoding() {
    let c = io::Centerline {
        points: vec![[0.1, -2.5, 3.0], [1e-7, 4.25, -1.0 / 3.0], [7.0, 8.0, 9.5]],
        lines: vec![vec![0, 1, 2], vec![2, 0]],
        radius: Some(vec![0.5, 1.0 / 7.0, 2.0]),
        radius_array: Some("Radius".into()),
        ignored_verts: 0,
    };
    let d = tmp_dir("vtp");
    for enc in [
        io::VtpEncoding::Ascii,
        io::VtpEncoding::Binary,
        io::VtpEncoding::Zlib,
    ] {
        let p = d.join(format!("{enc:?}.vtp"));
        io::write_centerline(&p, &c, enc).unwrap();
        assert_eq!(io::read_centerline(&p).unwrap(), c, "{enc:?}");
    }
    assert!(io::is_centerline_file(Path::new("a/B.VTP")));
    assert!(!io::is_centerline_file(Path::new("a/b.vtu")));
    let e = io::read_centerline(&d.join("x.ply")).unwrap_err();
    assert!(matches!(e, io::IoError::UnknownFormat { .. }), "{e}");
}
