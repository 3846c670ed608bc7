//! The repository's real liver sample (`assets/liver-spl`, from the SPL Liver Atlas)
//! is intact (its checksums), loads through resect's readers, validates, and matches
//! the figures stated in its `sample.json` (computed by `tools/make_liver_sample.py`
//! with numpy, plus the upstream validation figures) and in its README.

mod common;

use common::sample_dir;
use resect::mesh::io::{read_centerline, read_surface, read_tet_mesh, read_tet_mesh_raw};
use resect::mesh::validate::validate;
use std::path::Path;

fn json(p: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn stated() -> serde_json::Value {
    json(&sample_dir().join("sample.json"))
}

fn ml(mm3: f64) -> f64 {
    mm3 / 1000.0
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    ((a - b) / b).abs() <= rel
}

#[test]
fn sample_files_match_their_checksums() {
    let out = std::process::Command::new("sha256sum")
        .args(["--check", "--strict", "SHA256SUMS"])
        .current_dir(sample_dir())
        .output()
        .expect("sha256sum (coreutils) runs");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // Every file of the sample is listed, so none can change unnoticed.
    let sums = std::fs::read_to_string(sample_dir().join("SHA256SUMS")).unwrap();
    let listed: std::collections::BTreeSet<String> = sums
        .lines()
        .map(|l| l.split_once("  ").expect("'hash  path' lines").1.to_owned())
        .collect();
    for sub in ["", "segments", "vessels"] {
        for e in std::fs::read_dir(sample_dir().join(sub)).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(sample_dir()).unwrap().display().to_string();
            if p.is_file() && rel != "SHA256SUMS" && rel != "README.md" {
                assert!(listed.contains(&rel), "{rel} is not in SHA256SUMS");
            }
        }
    }
}

#[test]
fn tet_mesh_loads_validates_and_matches_its_stated_figures() {
    let j = &stated()["mesh"];
    let up = &j["upstream_validation"];
    let path = sample_dir().join(j["file"].as_str().unwrap());
    let (mesh, report) = read_tet_mesh(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(report.flipped, 0, "the sample is positively oriented");
    assert_eq!(report.unused_count, 0);
    let v = validate(&mesh);
    assert!(v.is_valid(), "{:?}", v.problems);
    assert_eq!(mesh.num_vertices(), 10_121);
    assert_eq!(mesh.num_tets(), 51_472);
    assert_eq!(mesh.num_vertices() as u64, up["n_nodes"].as_u64().unwrap());
    assert_eq!(mesh.num_tets() as u64, up["n_tets"].as_u64().unwrap());
    assert_eq!(
        v.boundary_faces as u64,
        up["faces_boundary_1"].as_u64().unwrap()
    );
    assert_eq!(
        v.interior_faces as u64,
        up["faces_shared_by_2"].as_u64().unwrap()
    );
    let vol = mesh.volume();
    let stated_volume = j["volume_mm3"].as_f64().unwrap();
    assert!(
        close(vol, stated_volume, 1e-12),
        "volume {vol} vs stated {stated_volume}"
    );
    let uv = up["total_volume_mm3"].as_f64().unwrap();
    assert!(close(vol, uv, 1e-12), "volume {vol} vs upstream {uv}");
    assert!(
        (ml(vol) - 2729.64).abs() <= 0.005,
        "{} mL, the README says 2,729.64 mL",
        ml(vol)
    );
    assert_eq!(mesh.material_counts(), vec![(1, mesh.num_tets())]);
    let (lo, hi) = (0..mesh.num_tets())
        .map(|t| mesh.tet_volume(t))
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    for (ours, key) in [(lo, "min_tet_volume_mm3"), (hi, "max_tet_volume_mm3")] {
        let s = up[key].as_f64().unwrap();
        assert!(close(ours, s, 1e-9), "{key}: {ours} vs {s}");
    }
    // The boundary triangles of the file are skipped and counted.
    let raw = read_tet_mesh_raw(&path).unwrap();
    assert_eq!(
        raw.ignored_elements as u64,
        j["boundary_triangles"].as_u64().unwrap()
    );
}

/// Loads a surface of the sample and checks it against its `sample.json` entry.
fn check_surface(entry: &serde_json::Value) -> f64 {
    let file = entry["file"].as_str().unwrap();
    let s = read_surface(&sample_dir().join(file)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.triangles.len() as u64,
        entry["triangles"].as_u64().unwrap(),
        "{file}"
    );
    assert_eq!(
        s.positions.len() as u64,
        entry["vertices"].as_u64().unwrap(),
        "{file}"
    );
    let (v, sv) = (s.volume(), entry["volume_mm3"].as_f64().unwrap());
    assert!(close(v, sv, 1e-9), "{file}: volume {v} vs stated {sv}");
    let b = s.bounds();
    let sb: Vec<f64> = entry["bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // serde_json reads decimals to within an ulp or so, not always exactly.
    let ours = [b.min, b.max].concat();
    assert!(
        ours.iter().zip(&sb).all(|(a, b)| (a - b).abs() <= 1e-9),
        "{file}: bounds {ours:?}, stated {sb:?}"
    );
    v
}

#[test]
fn liver_surface_matches_its_stated_volume_and_the_tet_mesh() {
    let v = check_surface(&stated()["liver_surface"]);
    assert!((ml(v) - 2730.3).abs() <= 0.05, "{} mL", ml(v));
    let (mesh, _) = read_tet_mesh(&sample_dir().join("liver_50k.msh")).unwrap();
    // The tet mesh was made from this envelope: within 0.05 % of its volume.
    assert!(close(mesh.volume(), v, 5e-4), "{} vs {v}", mesh.volume());
}

#[test]
fn segment_surfaces_match_readme_volumes() {
    let j = stated();
    let readme = [
        ("I", 54.0),
        ("II", 255.0),
        ("III", 106.6),
        ("IVa", 179.1),
        ("IVb", 229.2),
        ("V", 397.7),
        ("VI", 394.2),
        ("VII", 552.8),
        ("VIII", 358.5),
    ];
    assert_eq!(j["segments"].as_object().unwrap().len(), readme.len());
    for (seg, vol_ml) in readme {
        let v = check_surface(&j["segments"][seg]);
        assert!(
            (ml(v) - vol_ml).abs() <= 0.05,
            "segment {seg}: {} mL vs {vol_ml}",
            ml(v)
        );
    }
}

#[test]
fn vessel_surfaces_and_centerlines_are_all_there() {
    let j = stated();
    let vessels = j["vessels"].as_object().expect("vessels in sample.json");
    let names: Vec<&str> = vessels.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "caudate_veins",
            "hepatic_vein_left",
            "hepatic_vein_middle",
            "hepatic_vein_right",
            "ivc",
            "portal_vein_left",
            "portal_vein_main",
            "portal_vein_right"
        ]
    );
    for (name, entry) in vessels {
        let v = check_surface(entry);
        assert!(
            v > 0.0,
            "{name}: a closed outward surface has positive volume"
        );
        let line = sample_dir().join(entry["centerline"].as_str().unwrap());
        let text = std::fs::read_to_string(&line).unwrap();
        assert!(text.contains("<PolyData>"), "{}", line.display());
    }
}

/// The count attribute `key` of the `<Piece>` in a VTK XML header.
fn piece_count(text: &str, key: &str) -> usize {
    let piece = &text[text.find("<Piece").expect("a <Piece>")..];
    let from = piece.find(&format!("{key}=\"")).expect(key) + key.len() + 2;
    let to = from + piece[from..].find('"').unwrap();
    piece[from..to].parse().unwrap()
}

/// Every vessel's centerline reads as the counts its XML header states (the
/// skeletons are lines of two points, each point a vertex cell too, no radius),
/// and lies within its vessel surface's bounds grown by 5 mm.
#[test]
fn every_centerline_reads_as_its_header_says() {
    let j = stated();
    for (name, entry) in j["vessels"].as_object().unwrap() {
        let path = sample_dir().join(entry["centerline"].as_str().unwrap());
        let text = std::fs::read_to_string(&path).unwrap();
        let c = read_centerline(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            c.points.len(),
            piece_count(&text, "NumberOfPoints"),
            "{name}"
        );
        assert_eq!(c.lines.len(), piece_count(&text, "NumberOfLines"), "{name}");
        assert_eq!(
            c.ignored_verts as usize,
            piece_count(&text, "NumberOfVerts"),
            "{name}"
        );
        assert!(c.lines.iter().all(|l| l.len() == 2), "{name}");
        assert_eq!(c.radius, None, "{name}: the sample has no radius array");
        let b = entry["bounds"].as_array().unwrap();
        let b: Vec<f64> = b.iter().map(|x| x.as_f64().unwrap()).collect();
        for p in &c.points {
            for k in 0..3 {
                assert!(
                    p[k] >= b[k] - 5.0 && p[k] <= b[3 + k] + 5.0,
                    "{name}: point {p:?} outside the surface's bounds {b:?}"
                );
            }
        }
    }
}
