//! Mutation fuzzing of every reader with proptest: real small files (the
//! fixtures and freshly written binary files) get byte flips, truncation,
//! duplicated/deleted lines, swapped numbers and huge counts. No reader may
//! panic; an `Ok` result must be structurally sound (and survive `validate`),
//! and an error must point inside the input. Pose files are fuzzed the same way.
//!
//! `cargo fuzz` (libFuzzer, nightly) is not installed on the project machines,
//! so this stable harness stands in for it; `IO_FUZZ_CASES` makes long runs.

use proptest::prelude::*;
use resect::geom::TriSurface;
use resect::mesh::grid::box_mesh;
use resect::mesh::io::{
    assemble, surface_from_bytes, surface_to_bytes, tet_mesh_from_bytes, tet_mesh_to_bytes, tetgen,
    CellData, IoError, Location, MshFormat, SurfaceFormat, TetFormat, TetWriteOptions,
};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

#[derive(Clone, Copy, Debug)]
enum Kind {
    Tet(TetFormat),
    TetGenNode,
    TetGenEle,
    Surface(SurfaceFormat),
    /// A pose file (JSON Lines).
    Poses,
    /// A vessel centerline (`.vtp`).
    Centerline,
}

fn fixture(p: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/io")
            .join(p),
    )
    .unwrap()
}

type Seed = (Kind, Vec<u8>, &'static str);

/// The seed files, built once per test binary.
fn seeds() -> &'static [Seed] {
    static SEEDS: std::sync::OnceLock<Vec<Seed>> = std::sync::OnceLock::new();
    SEEDS.get_or_init(make_seeds)
}

/// The head of a shipped session: its header and first samples, two with a click.
fn pose_seed() -> Vec<u8> {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sessions/figure1.poses"),
    )
    .unwrap();
    let mut lines: Vec<&str> = text.lines().take(10).collect();
    let click = text.lines().find(|l| l.contains(r#""tip":true"#)).unwrap();
    lines.push(click);
    lines.join("\n").into_bytes()
}

/// A parsed pose file is sound, and sampling it never panics; an error names a line
/// of the input.
fn check_poses(data: &[u8], what: &str) {
    use resect::interact::pose_file::{PoseFile, PoseFileError, PoseFileSource, MAX_POSITION_M};
    use resect::interact::PoseSource;
    let text = String::from_utf8_lossy(data);
    match PoseFile::parse(&text, Path::new(what)) {
        Ok(f) => {
            assert!(!f.samples.is_empty(), "{what}: Ok with no samples");
            assert!(
                f.samples.windows(2).all(|w| w[0].t < w[1].t),
                "{what}: times"
            );
            for s in &f.samples {
                for p in [s.head, s.pen, s.panel].into_iter().flatten() {
                    assert!(
                        p.position.is_finite() && p.orientation.is_normalized(),
                        "{what}"
                    );
                    assert!(p.position.abs().max_element() as f64 <= MAX_POSITION_M * 1.0001);
                }
            }
            let (t0, t1) = (f.samples[0].t, f.samples[f.samples.len() - 1].t);
            let mut src = PoseFileSource::new(f);
            for k in 0..=8 {
                src.frame(t0 + (t1 - t0) * k as f64 / 8.0);
            }
        }
        Err(PoseFileError::Parse { line, .. }) => {
            let n = text.lines().count().max(1);
            assert!(
                (1..=n).contains(&line),
                "{what}: line {line} outside 1..={n}"
            );
        }
        Err(e) => panic!("{what}: {e}"),
    }
}

fn make_seeds() -> Vec<Seed> {
    let m = box_mesh([1, 1, 2], [0.25, 0.5, 0.75], [1.0, 2.0, 3.0]);
    let codes: Vec<u64> = (0..m.tets.len() as u64).collect();
    let cells = CellData {
        code: Some(&codes),
        ..Default::default()
    };
    let w = |f: TetFormat, o: TetWriteOptions| tet_mesh_to_bytes(f, &m, cells, &o).unwrap();
    let o = TetWriteOptions::default();
    let s = TriSurface {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        triangles: vec![[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]],
    };
    let sw = |f: SurfaceFormat| surface_to_bytes(f, &s).unwrap();
    let (node, ele) = tetgen::to_bytes(&m, cells);
    vec![
        (
            Kind::Tet(TetFormat::Msh),
            fixture("tet/two_tets_41.msh"),
            "msh41 fixture",
        ),
        (
            Kind::Tet(TetFormat::Msh),
            fixture("tet/two_tets_22.msh"),
            "msh22 fixture",
        ),
        (
            Kind::Tet(TetFormat::Msh),
            w(
                TetFormat::Msh,
                TetWriteOptions {
                    msh: MshFormat::Binary41,
                    ..o
                },
            ),
            "msh41 binary",
        ),
        (
            Kind::Tet(TetFormat::Msh),
            w(
                TetFormat::Msh,
                TetWriteOptions {
                    msh: MshFormat::Binary22,
                    ..o
                },
            ),
            "msh22 binary",
        ),
        (
            Kind::Tet(TetFormat::Medit),
            fixture("tet/two_tets_flipped.mesh"),
            "medit",
        ),
        (
            Kind::Tet(TetFormat::Vtk),
            fixture("tet/two_tets_with_triangle.vtk"),
            "vtk ascii",
        ),
        (
            Kind::Tet(TetFormat::Vtk),
            w(
                TetFormat::Vtk,
                TetWriteOptions {
                    vtk_binary: true,
                    ..o
                },
            ),
            "vtk binary",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            fixture("tet/two_tets.vtu"),
            "vtu ascii",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            w(
                TetFormat::Vtu,
                TetWriteOptions {
                    vtu_binary: true,
                    ..o
                },
            ),
            "vtu binary",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            w(
                TetFormat::Vtu,
                TetWriteOptions {
                    vtu_compress: true,
                    ..o
                },
            ),
            "vtu zlib",
        ),
        (
            Kind::Tet(TetFormat::Medit),
            w(TetFormat::Medit, o),
            "medit groups",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            fixture("peers/vtk_appended_raw.vtu"),
            "vtu appended raw (VTK)",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            fixture("peers/vtk_appended_zlib.vtu"),
            "vtu appended zlib (VTK)",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            fixture("peers/vtk_appended_lz4.vtu"),
            "vtu appended lz4 (VTK)",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            fixture("peers/vtk_appended_base64_lzma.vtu"),
            "vtu appended base64 lzma (VTK)",
        ),
        (
            Kind::Tet(TetFormat::Vtu),
            fixture("peers/meshio_zlib.vtu"),
            "vtu inline zlib (meshio)",
        ),
        (
            Kind::Tet(TetFormat::Vtk),
            fixture("peers/vtk_field_binary.vtk"),
            "vtk binary with field data (VTK)",
        ),
        (
            Kind::Tet(TetFormat::Msh),
            fixture("peers/gmsh_22_binary.msh"),
            "msh22 binary (Gmsh)",
        ),
        (Kind::TetGenNode, node, "tetgen node"),
        (Kind::TetGenEle, ele, "tetgen ele"),
        (
            Kind::Surface(SurfaceFormat::StlAscii),
            fixture("surface/tetra.stl"),
            "stl ascii",
        ),
        (
            Kind::Surface(SurfaceFormat::StlBinary),
            sw(SurfaceFormat::StlBinary),
            "stl binary",
        ),
        (
            Kind::Surface(SurfaceFormat::Obj),
            fixture("surface/cube_quads.obj"),
            "obj",
        ),
        (
            Kind::Surface(SurfaceFormat::PlyAscii),
            fixture("surface/tetra_extra.ply"),
            "ply ascii",
        ),
        (
            Kind::Surface(SurfaceFormat::PlyBinary),
            sw(SurfaceFormat::PlyBinary),
            "ply binary",
        ),
        (
            Kind::Surface(SurfaceFormat::Glb),
            sw(SurfaceFormat::Glb),
            "glb",
        ),
        (
            Kind::Surface(SurfaceFormat::Gltf),
            sw(SurfaceFormat::Gltf),
            "gltf",
        ),
        (Kind::Poses, pose_seed(), "session.poses"),
        (
            Kind::Centerline,
            fixture("peers/vtk_centerline_ascii.vtp"),
            "vtp ascii (VTK)",
        ),
        (
            Kind::Centerline,
            fixture("peers/vtk_centerline_appended_raw.vtp"),
            "vtp appended raw Float32 (VTK)",
        ),
        (
            Kind::Centerline,
            fixture("peers/vtk_centerline_inline_lz4.vtp"),
            "vtp inline lz4 (VTK)",
        ),
        (
            Kind::Centerline,
            liver_centerline(),
            "vtp zlib (the liver's)",
        ),
    ]
}

/// The real liver's smallest centerline (inline zlib, UInt32 headers).
fn liver_centerline() -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/liver-spl/vessels/caudate_veins_centerline.vtp"),
    )
    .unwrap()
}

/// A centerline read is sound: polylines of two or more points within range,
/// finite points, one radius (finite, not negative) per point when any.
fn check_centerline(c: &resect::mesh::io::Centerline, what: &str) {
    let n = c.points.len();
    assert!(!c.lines.is_empty(), "{what}: Ok with no lines");
    assert!(
        c.lines
            .iter()
            .all(|l| l.len() >= 2 && l.iter().all(|&v| (v as usize) < n)),
        "{what}: bad line"
    );
    assert!(
        c.points.iter().all(|p| p.iter().all(|v| v.is_finite())),
        "{what}: non-finite point"
    );
    if let Some(r) = &c.radius {
        assert_eq!(r.len(), n, "{what}: radii per point");
        assert!(
            r.iter().all(|x| x.is_finite() && *x >= 0.0),
            "{what}: radius"
        );
    }
}

#[derive(Clone, Debug)]
enum Mutation {
    Flip(usize, u8),
    Truncate(usize),
    DupLine(usize),
    DelLine(usize),
    SwapNumbers(usize, usize),
    HugeCount(usize, u8),
    Insert(usize, Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Mutation::Flip(i, x)),
        any::<usize>().prop_map(Mutation::Truncate),
        any::<usize>().prop_map(Mutation::DupLine),
        any::<usize>().prop_map(Mutation::DelLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapNumbers(a, b)),
        (any::<usize>(), 0u8..4).prop_map(|(a, k)| Mutation::HugeCount(a, k)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..6))
            .prop_map(|(a, v)| Mutation::Insert(a, v)),
    ]
}

fn lines(b: &[u8]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut s = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            out.push(s..i + 1);
            s = i + 1;
        }
    }
    if s < b.len() {
        out.push(s..b.len());
    }
    out
}

fn numbers(b: &[u8]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() || b[i] == b'-' {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.' || b[i] == b'e') {
                i += 1;
            }
            out.push(s..i);
        } else {
            i += 1;
        }
    }
    out
}

fn apply(b: &mut Vec<u8>, m: &Mutation) {
    if b.is_empty() {
        return;
    }
    match m {
        Mutation::Flip(i, x) => {
            let i = i % b.len();
            b[i] ^= x;
        }
        Mutation::Truncate(i) => b.truncate(i % b.len()),
        Mutation::DupLine(i) => {
            let l = lines(b);
            let r = l[i % l.len()].clone();
            let dup = b[r.clone()].to_vec();
            b.splice(r.start..r.start, dup);
        }
        Mutation::DelLine(i) => {
            let l = lines(b);
            let r = l[i % l.len()].clone();
            b.drain(r);
        }
        Mutation::SwapNumbers(x, y) => {
            let n = numbers(b);
            if n.len() >= 2 {
                let (mut a, mut c) = (n[x % n.len()].clone(), n[y % n.len()].clone());
                if a.start > c.start {
                    std::mem::swap(&mut a, &mut c);
                }
                if a.end <= c.start {
                    let (ta, tc) = (b[a.clone()].to_vec(), b[c.clone()].to_vec());
                    b.splice(c, ta);
                    b.splice(a, tc);
                }
            }
        }
        Mutation::HugeCount(x, k) => {
            let n = numbers(b);
            if !n.is_empty() {
                let huge: &[u8] = [
                    &b"99999999999999"[..],
                    b"4294967297",
                    b"-1",
                    b"18446744073709551616",
                ][*k as usize];
                b.splice(n[x % n.len()].clone(), huge.iter().copied());
            }
        }
        Mutation::Insert(i, v) => {
            let i = i % (b.len() + 1);
            b.splice(i..i, v.iter().copied());
        }
    }
}

fn check_location(e: &IoError, input: &[u8], what: &str) {
    if let IoError::Parse { at, .. } = e {
        match *at {
            Location::Line(n) => {
                let nl = input.iter().filter(|&&c| c == b'\n').count();
                assert!(
                    n >= 1 && n <= nl + 2,
                    "{what}: line {n} outside 1..={} ({e})",
                    nl + 1
                );
            }
            Location::Byte(o) => assert!(
                o <= input.len(),
                "{what}: byte {o} past {} ({e})",
                input.len()
            ),
        }
    }
}

fn check_surface(s: &TriSurface, what: &str) {
    let n = s.positions.len();
    assert!(!s.triangles.is_empty(), "{what}: Ok with no triangles");
    assert!(
        s.triangles
            .iter()
            .all(|t| t.iter().all(|&v| (v as usize) < n)),
        "{what}: index out of range"
    );
    assert!(
        s.positions.iter().all(|p| p.iter().all(|v| v.is_finite())),
        "{what}: non-finite position"
    );
}

fn run(kind: Kind, data: &[u8], other: &[u8], what: &str) {
    let raw = match kind {
        Kind::Tet(f) => Some(tet_mesh_from_bytes(f, data)),
        Kind::TetGenNode => Some(tetgen::from_bytes(data, other)),
        Kind::TetGenEle => Some(tetgen::from_bytes(other, data)),
        Kind::Surface(f) => {
            match surface_from_bytes(f, data) {
                Ok(s) => check_surface(&s, what),
                Err(e) => check_location(&e, data, what),
            }
            None
        }
        Kind::Poses => {
            check_poses(data, what);
            None
        }
        Kind::Centerline => {
            match resect::mesh::io::centerline_from_bytes(data) {
                Ok(c) => check_centerline(&c, what),
                Err(e) => check_location(&e, data, what),
            }
            None
        }
    };
    match raw {
        Some(Ok(raw)) => {
            if let Ok((mesh, _, codes)) = assemble(raw, Path::new(what)) {
                assert_eq!(mesh.materials.len(), mesh.tets.len(), "{what}");
                if let Some(c) = codes {
                    assert_eq!(c.len(), mesh.tets.len(), "{what}");
                }
                let rep = resect::mesh::validate::validate(&mesh);
                assert!(rep.tets == mesh.num_tets(), "{what}");
            }
        }
        Some(Err(e)) if matches!(kind, Kind::Tet(_)) => check_location(&e, data, what),
        Some(Err(_)) | None => {}
    }
}

proptest! {
    // IO_FUZZ_CASES=100000 for a long run; the default keeps `cargo test` quick.
    #![proptest_config(ProptestConfig {
        cases: std::env::var("IO_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(512),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn readers_never_panic_on_mutated_files(seed in any::<usize>(), muts in prop::collection::vec(mutation(), 1..4)) {
        let seeds = seeds();
        let (kind, base, what) = &seeds[seed % seeds.len()];
        let mut data = base.clone();
        for m in &muts {
            apply(&mut data, m);
        }
        let other = match kind {
            Kind::TetGenNode => seeds.iter().find(|s| matches!(s.0, Kind::TetGenEle)).map(|s| s.1.clone()),
            Kind::TetGenEle => seeds.iter().find(|s| matches!(s.0, Kind::TetGenNode)).map(|s| s.1.clone()),
            _ => None,
        }
        .unwrap_or_default();
        let r = catch_unwind(AssertUnwindSafe(|| run(*kind, &data, &other, what)));
        prop_assert!(r.is_ok(), "{} panicked on mutations {:?}", what, muts);
    }
}

#[test]
fn every_seed_reads_unmutated() {
    for (kind, data, what) in seeds() {
        let ok = match *kind {
            Kind::Tet(f) => tet_mesh_from_bytes(f, data)
                .map(|_| ())
                .map_err(|e| e.to_string()),
            Kind::Surface(f) => surface_from_bytes(f, data)
                .map(|_| ())
                .map_err(|e| e.to_string()),
            Kind::TetGenNode | Kind::TetGenEle => Ok(()),
            Kind::Centerline => resect::mesh::io::centerline_from_bytes(data)
                .map(|_| ())
                .map_err(|e| e.to_string()),
            Kind::Poses => resect::interact::pose_file::PoseFile::parse(
                &String::from_utf8_lossy(data),
                Path::new(what),
            )
            .map(|_| ())
            .map_err(|e| e.to_string()),
        };
        assert!(ok.is_ok(), "{what}: {ok:?}");
    }
}
