//! The file commands as a user runs them: `partition --out` and `mesh convert` keep
//! region codes in every format, `mesh info` lists the regions exactly as the
//! partition report does, and a mesh with duplicate tets is refused with the pair.

#[path = "support/cli.rs"]
mod cli;

use cli::{ok, resect};
use std::path::{Path, PathBuf};
use std::process::Output;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("resect-cli-fmt-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// (code string, tets) per region of `mesh info --json`.
fn info_regions(file: &Path) -> Vec<(String, u64)> {
    let out = ok(&["mesh", "info", "--json", s(file)]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let regions = v["regions"]
        .as_array()
        .unwrap_or_else(|| panic!("{}: no regions in mesh info", file.display()));
    regions
        .iter()
        .map(|r| {
            (
                r["code"].as_str().unwrap().to_string(),
                r["tets"].as_u64().unwrap(),
            )
        })
        .collect()
}

/// (code string, tets) per region of a partition report, sorted by code value.
fn report_regions(report: &Path) -> Vec<(String, u64)> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    let mut r: Vec<(String, u64)> = v["regions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["code"].as_str().unwrap().to_string(),
                r["tets"].as_u64().unwrap(),
            )
        })
        .collect();
    // mesh info lists regions by code value; character k is bit k.
    let value = |c: &str| {
        c.bytes()
            .enumerate()
            .map(|(k, b)| u64::from(b == b'1') << k)
            .sum::<u64>()
    };
    r.sort_by_key(|(c, _)| value(c));
    r
}

/// `resect partition` of a small phantom with two planes (four regions) writing
/// `out`, with `extra` arguments; must succeed.
fn partition_to(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "partition",
        "--phantom-tets",
        "5000",
        "--op",
        "plane:0,0,0,1,0,0",
        "--op",
        "plane:0,0,0,0.6,0.8,0",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

#[test]
fn codes_survive_partition_out_and_convert_in_every_format() {
    let dir = scratch("codes");
    let report = dir.join("report.json");
    let first = dir.join("part.msh");
    partition_to(&first, &["--report", s(&report)]);
    let expected = report_regions(&report);
    assert_eq!(
        expected.len(),
        4,
        "two planes through the phantom make four regions"
    );
    assert_eq!(info_regions(&first), expected, "part.msh");
    for name in ["c.vtu", "c.vtk", "c.mesh", "c.node", "c.msh"] {
        let out = dir.join(name);
        let said = ok(&["mesh", "convert", s(&first), s(&out)]);
        assert!(
            String::from_utf8_lossy(&said.stdout).contains("with region codes"),
            "{name}"
        );
        assert_eq!(info_regions(&out), expected, "{name}");
    }
    for name in ["p.vtu", "p.mesh", "p.node"] {
        let out = dir.join(name);
        partition_to(&out, &[]);
        assert_eq!(info_regions(&out), expected, "{name}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_mesh_with_duplicate_tets_is_refused_by_info_and_reported_by_validate() {
    let dir = scratch("dup");
    let p = dir.join("dup.msh");
    std::fs::write(
        &p,
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n\
         $EndNodes\n$Elements\n2\n1 4 2 1 1 1 2 3 4\n2 4 2 7 1 1 2 3 4\n$EndElements\n",
    )
    .unwrap();
    for cmd in [
        &["mesh", "info", s(&p)][..],
        &["mesh", "convert", s(&p), s(&dir.join("x.vtu"))],
        &["partition", s(&p), "--op", "plane:0,0,0,1,0,0"],
    ] {
        let out = resect(cmd);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{cmd:?}: {stderr}");
        assert!(
            stderr.contains("dup.msh") && stderr.contains("tets 0 and 1"),
            "{cmd:?}: {stderr}"
        );
    }
    let out = resect(&["mesh", "validate", s(&p)]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("1 duplicate tet pair(s): [(0, 1)]"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn binary_compressed_and_msh22_output_read_back_with_the_same_regions() {
    let dir = scratch("enc");
    let report = dir.join("report.json");
    let part = |out: &Path, flags: &[&str]| {
        let mut args = vec!["--report", s(&report)];
        args.extend_from_slice(flags);
        partition_to(out, &args);
    };
    let plain = dir.join("plain.vtu");
    part(&plain, &[]);
    let expected = report_regions(&report);
    let cases: [(&str, &[&str], &[u8]); 5] = [
        (
            "z.vtu",
            &["--compress"],
            b"compressor=\"vtkZLibDataCompressor\"",
        ),
        ("b.vtu", &["--binary"], b"format=\"binary\""),
        ("b.msh", &["--binary"], b"$MeshFormat\n4.1 1 8\n"),
        ("a22.msh", &["--msh22"], b"$MeshFormat\n2.2 0 8\n"),
        ("b.vtk", &["--binary"], b"\nBINARY\n"),
    ];
    for (name, flags, marker) in cases {
        let out = dir.join(name);
        part(&out, flags);
        let bytes = std::fs::read(&out).unwrap();
        assert!(
            bytes.windows(marker.len()).any(|w| w == marker),
            "{name}: lacks {:?}",
            String::from_utf8_lossy(marker)
        );
        assert_eq!(info_regions(&out), expected, "{name}");
    }
    let z = std::fs::metadata(dir.join("z.vtu")).unwrap().len();
    let a = std::fs::metadata(&plain).unwrap().len();
    assert!(z * 2 < a, "compressed {z} bytes, ASCII {a}");
    // The legend: each code with its report string, the operations, tolerances.
    let text = std::fs::read_to_string(&plain).unwrap();
    for needle in [
        "Name=\"region_code\" NumberOfTuples=\"4\" format=\"ascii\">0 1 2 3<",
        "code 1: region 10,",
        "operation 1: plane:0.0,0.0,0.0,0.6,0.8,0.0",
        "Name=\"tolerance_snap_fraction\"",
        "<CellData Scalars=\"code\">",
    ] {
        assert!(text.contains(needle), "legend lacks {needle:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn encoding_flags_that_do_not_fit_the_format_are_refused() {
    let dir = scratch("flags");
    for (out, flag, why) in [
        ("x.msh", "--compress", "only .vtu output is compressed"),
        ("x.vtu", "--msh22", "Gmsh .msh version"),
        ("x.mesh", "--binary", "written as text"),
    ] {
        let path = dir.join(out);
        let args = [
            "partition",
            "--phantom-tets",
            "5000",
            "--op",
            "plane:0,0,0,1,0,0",
            "--out",
            s(&path),
            flag,
        ];
        let o = resect(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(flag) && stderr.contains(why), "{stderr}");
        assert!(!path.exists(), "{out} written despite the error");
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn surface_fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/io/surface")
        .join(name)
}

fn info_json(file: &Path) -> serde_json::Value {
    serde_json::from_slice(&ok(&["mesh", "info", "--json", s(file)]).stdout).unwrap()
}

#[test]
fn surfaces_are_measured_validated_and_converted() {
    let dir = scratch("surf");
    let cube = surface_fixture("cube_quads.obj");
    let v = info_json(&cube);
    assert_eq!(v["triangles"], 12, "six quads split in two");
    assert_eq!(v["closed"], true);
    assert!(
        (v["enclosed_volume"].as_f64().unwrap() - 1.0).abs() < 1e-12,
        "{v}"
    );
    assert!((v["area"].as_f64().unwrap() - 6.0).abs() < 1e-12, "{v}");
    let out = ok(&["mesh", "validate", s(&cube)]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("valid — closed"));
    // Through every surface format and back: the same figures.
    let mut previous = cube.clone();
    for name in ["c.stl", "c.ply", "c.glb", "c.gltf", "c.obj"] {
        let next = dir.join(name);
        ok(&["mesh", "convert", s(&previous), s(&next)]);
        let w = info_json(&next);
        assert_eq!(w["triangles"], 12, "{name}");
        assert_eq!(w["closed"], true, "{name}");
        assert!(
            (w["enclosed_volume"].as_f64().unwrap() - 1.0).abs() < 1e-6,
            "{name}: {w}"
        );
        previous = next;
    }
    // An open surface: the tetra without one face.
    let open = dir.join("open.obj");
    std::fs::write(
        &open,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 2 3 4\nf 1 4 3\nf 1 2 4\n",
    )
    .unwrap();
    let v = info_json(&open);
    assert_eq!(v["closed"], false);
    assert_eq!(v["edges"]["boundary"], 3);
    let out = resect(&["mesh", "validate", s(&open)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("3 boundary edge(s)"));
    // A surface is not a tet mesh.
    let out = resect(&["mesh", "convert", s(&cube), s(&dir.join("x.vtu"))]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("a surface converts to a surface"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `mesh info` of a centerline: the VTK helix fixture's counts, length and radius
/// range (tools/make_format_fixtures.py: p_i = (10 cos 0.3i, 10 sin 0.3i, 2i),
/// radius 1 + 0.1i, polylines 0–7 and 6–11).
#[test]
fn mesh_info_describes_a_centerline() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/io/peers/vtk_centerline_ascii.vtp");
    let out = ok(&["mesh", "info", "--json", s(&f)]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["points"].as_u64(), v["lines"].as_u64()),
        (Some(12), Some(2)),
        "{v}"
    );
    assert_eq!(v["segments"], 12);
    // Each helix step is the same chord: 2·10·sin(0.15) across, 2 up; 12 steps
    // (7 and 5 along the two polylines; the step 6–7 is in both).
    let step = ((20.0 * 0.15f64.sin()).powi(2) + 4.0).sqrt();
    let length = v["length"].as_f64().unwrap();
    assert!((length - 12.0 * step).abs() < 1e-9, "{v}");
    assert_eq!(v["radius"]["array"], "Radius");
    assert!(
        (v["radius"]["max"].as_f64().unwrap() - 2.1).abs() < 1e-12,
        "{v}"
    );
    let text = ok(&["mesh", "info", s(&f)]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("(vessel centerline)"));
}
