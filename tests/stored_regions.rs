//! A mesh file that carries region codes shows its regions: `resect render FILE`
//! draws them as `resect render MESH --op …` draws the partition that wrote them
//! (the same region-id pixel counts, with `--hide`/`--ghost` too, and the same
//! legend), `mesh info` lists the partition report's regions and volumes, in every
//! format resect writes; and codes that do not fit their operations are refused
//! naming the tet. On the 50k-tet liver sample cut by two planes.

#[path = "support/cli.rs"]
mod cli;
mod support;

use cli::{ok, resect};
use resect::app::legend::legend_rows;
use resect::app::scene::View;
use resect::geom::Tolerances;
use resect::partition::region::{region_stats, RegionSet};
use resect::partition::{Partition, Tool};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Two planes through the liver: four regions of 270 to 1580 mL.
const OPS: [&str; 2] = ["plane:58,11,0,1,0,0", "plane:58,11,0,0.6,0.8,0"];

/// Every format resect writes codes in.
const FORMATS: [&str; 5] = ["vtu", "msh", "vtk", "mesh", "node"];

fn liver() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/liver-spl/liver_50k.msh")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("resect-stored-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `resect partition` of the liver with `ops`, writing `dir/part.<ext>` for every
/// format and the report; returns the report.
fn partition_all(dir: &Path, ops: &[&str]) -> Value {
    let (report, liver) = (dir.join("report.json"), liver());
    for ext in FORMATS {
        let out = dir.join(format!("part.{ext}"));
        let mut args = vec!["partition", s(&liver)];
        for op in ops {
            args.extend(["--op", op]);
        }
        args.extend(["--out", s(&out), "--report", s(&report)]);
        ok(&args);
    }
    json(&report)
}

/// The `--ids` counts of `resect render` with `args`, written as `dir/<stem>.png`.
fn render_ids(dir: &Path, stem: &str, args: &[&str]) -> Value {
    let (png, ids) = (
        dir.join(format!("{stem}.png")),
        dir.join(format!("{stem}.json")),
    );
    let mut all = vec!["render"];
    all.extend_from_slice(args);
    all.extend(["--size", "640x480", "--out", s(&png), "--ids", s(&ids)]);
    ok(&all);
    json(&ids)
}

/// (code, tets, volume) of each region of a report or of `mesh info --json`.
fn regions(v: &Value) -> Vec<(String, u64, f64)> {
    v["regions"]
        .as_array()
        .unwrap_or_else(|| panic!("no regions in {v}"))
        .iter()
        .map(|r| {
            (
                r["code"].as_str().unwrap().to_string(),
                r["tets"].as_u64().unwrap(),
                r["volume"].as_f64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn stored_regions_render_as_the_partition_that_wrote_them() {
    if support::renderer().is_none() {
        return;
    }
    let dir = scratch("render");
    partition_all(&dir, &OPS);
    let liver = liver();
    let views: [&[&str]; 2] = [&[], &["--hide", "10", "--ghost", "00"]];
    for (v, view) in views.iter().enumerate() {
        let mut args = vec![s(&liver), "--op", OPS[0], "--op", OPS[1]];
        args.extend_from_slice(view);
        let expected = render_ids(&dir, &format!("mem{v}"), &args);
        let regions_seen = expected
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, n)| k.starts_with(['0', '1']) && n.as_u64() > Some(0))
            .count();
        assert!(
            regions_seen >= if v == 0 { 4 } else { 2 },
            "view {view:?}: {expected}"
        );
        let formats: &[&str] = if v == 0 {
            &FORMATS
        } else {
            &["vtu", "msh", "vtk"]
        };
        for ext in formats {
            let file = dir.join(format!("part.{ext}"));
            let mut args = vec![s(&file)];
            args.extend_from_slice(view);
            let got = render_ids(&dir, &format!("{ext}{v}"), &args);
            assert_eq!(got, expected, "{ext}, view {view:?}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The liver cut by `OPS` here.
fn applied_liver() -> Partition {
    let (mesh, _) = resect::mesh::io::read_tet_mesh(&liver()).unwrap();
    let mut applied = Partition::new(mesh, Tolerances::default()).unwrap();
    for op in OPS {
        applied.apply(&Tool::parse(op).unwrap()).unwrap();
    }
    applied
}

/// The stored partition of a file, made as `resect render` and `mesh info` make it.
fn stored(file: &Path) -> Partition {
    let raw = resect::mesh::io::read_tet_mesh_raw(file).unwrap();
    let mut labels = raw.code_labels.clone();
    labels.resize(raw.code_ops, String::new());
    let (mesh, _, codes) = resect::mesh::io::assemble(raw, file).unwrap();
    Partition::from_stored_codes(mesh, codes.unwrap(), labels, Tolerances::default()).unwrap()
}

#[test]
fn stored_regions_have_the_partitions_legend_and_figures() {
    let dir = scratch("legend");
    partition_all(&dir, &OPS);
    let applied = applied_liver();
    let view = View {
        hidden: RegionSet::parse("1x").unwrap(),
        ghosted: RegionSet::parse("01").unwrap(),
        ..View::default()
    };
    for ext in FORMATS {
        let p = stored(&dir.join(format!("part.{ext}")));
        assert_eq!(p.ops.len(), 2, "{ext}");
        assert_eq!(p.codes, applied.codes, "{ext}");
        assert_eq!(
            format!("{:?}", region_stats(&p)),
            format!("{:?}", region_stats(&applied)),
            "{ext}"
        );
        for v in [View::default(), view.clone()] {
            assert_eq!(legend_rows(&p, &v), legend_rows(&applied, &v), "{ext}");
        }
        for (a, b) in p.ops.iter().zip(&applied.ops) {
            assert_eq!(
                a.stats.cut_area.to_bits(),
                b.stats.cut_area.to_bits(),
                "{ext}"
            );
        }
    }
    // The .vtu keeps the operations themselves.
    let vtu = stored(&dir.join("part.vtu"));
    let labels: Vec<&str> = vtu.ops.iter().map(|o| o.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "plane:58.0,11.0,0.0,1.0,0.0,0.0",
            "plane:58.0,11.0,0.0,0.6,0.8,0.0"
        ]
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn mesh_info_lists_the_reports_regions_and_volumes() {
    let dir = scratch("info");
    let report = partition_all(&dir, &OPS);
    let expected = regions(&report);
    assert_eq!(expected.len(), 4);
    for ext in FORMATS {
        let file = dir.join(format!("part.{ext}"));
        let out = ok(&["mesh", "info", "--json", s(&file)]);
        let info: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(regions(&info), expected, "{ext}");
        let text = String::from_utf8_lossy(&ok(&["mesh", "info", s(&file)]).stdout).into_owned();
        for (code, tets, volume) in &expected {
            let line = format!("region {code}: {tets} tets, {:.3} mL", volume / 1000.0);
            assert!(text.contains(&line), "{ext}: lacks {line:?} in {text}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// An operation whose inside is empty leaves no code with its bit: the files still
/// say how many operations there were, so the names keep their last character.
#[test]
fn an_operation_that_misses_keeps_its_character_in_every_format() {
    let dir = scratch("miss");
    let report = partition_all(&dir, &[OPS[0], "plane:1000,0,0,-1,0,0"]);
    let expected = regions(&report);
    assert_eq!(
        expected.iter().map(|r| r.0.as_str()).collect::<Vec<_>>(),
        ["00", "10"],
        "the second plane lies beyond the liver, which is all outside it"
    );
    let info = |file: &Path| {
        let out = ok(&["mesh", "info", "--json", s(file)]);
        regions(&serde_json::from_slice(&out.stdout).unwrap())
    };
    let mut from = dir.join("part.msh");
    for ext in FORMATS {
        let file = dir.join(format!("part.{ext}"));
        assert_eq!(info(&file), expected, "{ext}");
        // And through every conversion in turn.
        let next = dir.join(format!("conv.{ext}"));
        ok(&["mesh", "convert", s(&from), s(&next)]);
        assert_eq!(info(&next), expected, "converted to {ext}");
        from = next;
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn codes_past_the_operations_are_refused_naming_the_tet() {
    let dir = scratch("bad");
    partition_all(&dir, &OPS);
    let text = std::fs::read_to_string(dir.join("part.vtk")).unwrap();
    assert!(text.contains("; code: 2 operations"));
    let bad = dir.join("bad.vtk");
    std::fs::write(
        &bad,
        text.replacen("; code: 2 operations", "; code: 1 operations", 1),
    )
    .unwrap();
    let first = json(&dir.join("report.json"));
    assert!(regions(&first).iter().any(|r| r.0 == "01"));
    for args in [
        vec!["mesh", "info", s(&bad)],
        vec!["render", s(&bad), "--out", "unused.png"],
    ] {
        let out = resect(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        for needle in ["bad.vtk", "operation 1", "only 1 operation"] {
            assert!(
                stderr.contains(needle),
                "{args:?}: expected {needle:?} in {stderr}"
            );
        }
        // "tet T has code C": the first tet whose code has bit 1.
        let words: Vec<&str> = stderr
            .split("region codes: tet ")
            .nth(1)
            .unwrap_or_else(|| panic!("no tet named in {stderr}"))
            .split([' ', ','])
            .collect();
        let (tet, code): (usize, u64) = (words[0].parse().unwrap(), words[3].parse().unwrap());
        let p = stored(&dir.join("part.vtk"));
        assert_eq!(p.codes[tet], code, "{stderr}");
        assert!(
            code >= 2 && p.codes[..tet].iter().all(|&c| c < 2),
            "{stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_file_without_codes_renders_whole() {
    if support::renderer().is_none() {
        return;
    }
    let dir = scratch("plain");
    let liver = liver();
    let ids = render_ids(&dir, "plain", &[s(&liver)]);
    let keys: Vec<&String> = ids.as_object().unwrap().keys().collect();
    assert_eq!(
        keys,
        ["", "background", "extra"],
        "one region, named by no operation"
    );
    let info: Value =
        serde_json::from_slice(&ok(&["mesh", "info", "--json", s(&liver)]).stdout).unwrap();
    assert!(info.get("regions").is_none() && info.get("operations").is_none());
    std::fs::remove_dir_all(&dir).ok();
}

/// Distance from `q` to the plane of `tool`.
fn plane_distance(tool: &Tool, q: [f64; 3]) -> f64 {
    let Tool::Plane { point, normal } = tool else {
        panic!("the test cuts with planes only: {tool:?}")
    };
    let n = normal.iter().map(|x| x * x).sum::<f64>().sqrt();
    ((0..3).map(|j| (q[j] - point[j]) * normal[j]).sum::<f64>() / n).abs()
}

/// The centres of the triangles of the liver sample's vessel surfaces.
fn vessel_centres() -> Vec<[f64; 3]> {
    let vessels = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/liver-spl/vessels");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&vessels)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|f| f.extension().is_some_and(|x| x == "ply"))
        .collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    let mut centres = Vec::new();
    for f in files {
        let s = resect::mesh::io::read_surface(&f).unwrap();
        for t in &s.triangles {
            let q = t.map(|v| s.positions[v as usize]);
            centres.push(std::array::from_fn(|k| (q[0][k] + q[1][k] + q[2][k]) / 3.0));
        }
    }
    centres
}

/// A vessel drawn over stored regions follows the region of the tet it lies in:
/// inside the organ, farther than the snapping's reach from the cuts, that is the
/// side the tools give (near a cut either side is right, and outside the organ a
/// stored region extends to its nearest tet, not along a plane that is not kept).
#[test]
fn vessels_lie_in_the_same_stored_regions() {
    use resect::partition::region::point_codes;
    use resect::partition::stored::{locate_points, PointTet};
    let dir = scratch("vessels");
    partition_all(&dir, &OPS);
    let applied = applied_liver();
    let tools: Vec<Tool> = OPS.iter().map(|op| Tool::parse(op).unwrap()).collect();
    let p = stored(&dir.join("part.vtu"));
    let centres = vessel_centres();
    let (by_tool, by_tet) = (point_codes(&applied, &centres), point_codes(&p, &centres));
    let located = locate_points(&p, &centres);
    // The snapping moves a cut by at most a tenth of an edge: 2 mm covers the
    // sample's longest edges near these planes.
    let reach = 2.0;
    let mut checked = 0;
    for (i, &q) in centres.iter().enumerate() {
        let far = tools.iter().all(|t| plane_distance(t, q) > reach);
        if let (true, Some(PointTet::Inside(t))) = (far, located[i]) {
            checked += 1;
            assert_eq!(p.codes[t as usize], by_tet[i], "centre {i} {q:?}");
            assert_eq!(by_tet[i], by_tool[i], "centre {i} {q:?} in tet {t}");
        }
    }
    assert!(
        checked * 2 > centres.len(),
        "{checked} of {} checked",
        centres.len()
    );
    std::fs::remove_dir_all(&dir).ok();
}
