//! `resect export` on a plan over the phantom with a trunk plane and two strategies
//! (a sphere, a second plane) with hidden regions: every file is read back and
//! checked against the report the same run writes — glTF nodes and extras, STL
//! triangle counts and enclosed volumes, the codes and materials of .msh/.vtu, NRRD
//! label volumes, the CSV against the JSON, and the PNG summary's panels. Bad input
//! (a missing plan, a folder that cannot be made, an unknown format, a grid too
//! large) is refused by name and leaves the folder as it was. On the real liver
//! (RAS millimetres) the labelmap lies on the mesh and its labels hold the regions.
//!
//! The export runs once per test binary (shared by the tests through a `OnceLock`).

#[path = "support/cli.rs"]
mod cli;
mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use resect::mesh::phantom::{generate, PhantomParams};
use resect::partition::Tool;
use resect::plan::colors::Rgb;
use resect::plan::file::{self, Anatomy, MeshRef, PlanDoc, PlanHeader};
use resect::plan::{History, Plan, Visibility};
use serde_json::Value;

const PHANTOM: &str = "phantom:20000";
/// Voxel edge of the labelmaps (mm).
const SPACING: f64 = 1.0;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("plan_export-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A trunk plane z = 0 with its inside (z < 0) hidden; strategy "Sphere" adds a
/// sphere around the right lobe and hides what is inside both; strategy "Left"
/// adds the plane x = -20, ghosts one side and hides another.
/// The colour the surgeon gave the trunk's remnant (its region `0xx`).
const TRUNK_REMNANT: Rgb = Rgb([0x2a, 0x9d, 0x8f]);

fn history() -> History {
    let mut h = History::new(Plan::default());
    let add = common::add_operation;
    add(
        &mut h,
        Tool::Plane {
            point: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
        },
    );
    h.edit(|p| {
        p.set_visibility(1, Visibility::Hidden);
        p.set_color(0, Some(TRUNK_REMNANT));
        p.new_strategy();
        p.strategies[0].name = "Sphere".into();
        Ok::<_, ()>(())
    })
    .unwrap();
    add(
        &mut h,
        Tool::Sphere {
            center: [30.0, 0.0, 0.0],
            radius: 25.0,
        },
    );
    h.edit(|p| {
        p.set_visibility(0b11, Visibility::Hidden);
        p.new_strategy();
        p.strategies[1].name = "Left, lateral".into();
        Ok::<_, ()>(())
    })
    .unwrap();
    add(
        &mut h,
        Tool::Plane {
            point: [-20.0, 0.0, 0.0],
            normal: [1.0, 0.0, 0.0],
        },
    );
    h.edit(|p| {
        p.set_visibility(0b100, Visibility::Ghosted);
        p.set_visibility(0b101, Visibility::Hidden);
        Ok::<_, ()>(())
    })
    .unwrap();
    h
}

fn resect(args: &[&str], dir: &Path) -> (bool, String) {
    let (code, text) = cli::resect_in(dir, args);
    (code == Some(0), text)
}

/// Writes the plan into a scratch folder; returns the folder.
fn plan_dir(name: &str) -> PathBuf {
    let d = scratch(name);
    let mesh = generate(&PhantomParams {
        target_tets: 20_000,
    })
    .unwrap()
    .mesh;
    let doc = PlanDoc {
        header: PlanHeader::new(MeshRef::of(PHANTOM, &mesh), Anatomy::from_materials(&mesh)),
        history: history(),
        journal_seq: 0,
    };
    file::write(&d.join("plan.json"), &doc).unwrap();
    d
}

/// The folder of the one export (all formats) of this binary.
fn exported() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = plan_dir("all");
        let t = std::time::Instant::now();
        let spacing = SPACING.to_string();
        let (ok, text) = resect(
            &["export", "plan.json", "--to", "out", "--spacing", &spacing],
            &d,
        );
        assert!(ok, "{text}");
        eprintln!("export: {:.1} s", t.elapsed().as_secs_f64());
        d.join("out")
    })
}

fn json(name: &str) -> Value {
    serde_json::from_slice(&std::fs::read(exported().join(name)).unwrap()).unwrap()
}

/// The region nodes of the glTF document, with their view's index in the report.
fn region_nodes(doc: &Value) -> Vec<&Value> {
    let nodes = doc["nodes"].as_array().unwrap();
    nodes
        .iter()
        .filter(|n| n["extras"]["kind"] == "region")
        .collect()
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    assert!(
        (a - b).abs() <= rel * b.abs().max(1e-9),
        "{what}: {a} against {b}"
    );
}

#[test]
fn gltf_has_a_node_per_region_and_cut_with_the_reports_volumes() {
    let doc = json("plan.gltf");
    let report = json("report.json");
    let views = report.as_array().unwrap();
    assert_eq!(views.len(), 3, "the trunk and two strategies");
    let nodes = doc["nodes"].as_array().unwrap();
    let kind = |k: &str| nodes.iter().filter(|n| n["extras"]["kind"] == k).count();
    assert_eq!(kind("strategy"), 3);
    assert_eq!(kind("region"), 2 + 4 + 4);
    assert_eq!(
        kind("cut"),
        1 + 2 + 2,
        "one per active operation of each view"
    );
    assert_eq!(nodes.len(), 1 + 3 + 10 + 5, "and the root");
    assert_eq!(doc["meshes"].as_array().unwrap().len(), 15);
    let shown = |v: &str| -> Vec<String> {
        region_nodes(&doc)
            .iter()
            .filter(|n| n["extras"]["visibility"] == v)
            .map(|n| {
                format!(
                    "{} {}",
                    n["extras"]["strategy"].as_str().unwrap(),
                    n["extras"]["code"].as_str().unwrap()
                )
            })
            .collect()
    };
    assert_eq!(shown("ghosted"), ["Left, lateral 0x1"]);
    assert_eq!(
        shown("hidden"),
        ["Trunk 1xx", "Sphere 11x", "Left, lateral 1x1"]
    );
    for n in region_nodes(&doc) {
        assert_eq!(
            n["extras"]["resected"] == true,
            n["extras"]["visibility"] == "hidden"
        );
    }
    for (s, view) in views.iter().enumerate() {
        let index = if s == 0 { Value::Null } else { (s - 1).into() };
        let mine: Vec<&Value> = region_nodes(&doc)
            .into_iter()
            .filter(|n| n["extras"]["strategy_index"] == index)
            .collect();
        let sum = |resected: bool| -> f64 {
            mine.iter()
                .filter(|n| n["extras"]["resected"] == resected)
                .map(|n| n["extras"]["volume_ml"].as_f64().unwrap())
                .sum()
        };
        let name = view["name"].as_str().unwrap();
        close(sum(true), view["resected_ml"].as_f64().unwrap(), 1e-9, name);
        close(sum(false), view["remnant_ml"].as_f64().unwrap(), 1e-9, name);
        // Colours: the one the plan gives a region, else the client's palette by
        // the region's place in the view.
        for (i, n) in mine.iter().enumerate() {
            let want = match (s, i) {
                (0, 0) => TRUNK_REMNANT.linear(),
                _ => resect::plan::colors::region_color(i),
            };
            let mesh = &doc["meshes"][n["mesh"].as_u64().unwrap() as usize];
            let material =
                &doc["materials"][mesh["primitives"][0]["material"].as_u64().unwrap() as usize];
            let color: Vec<f32> = material["pbrMetallicRoughness"]["baseColorFactor"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_f64().unwrap() as f32)
                .collect();
            assert_eq!(color, want.to_vec(), "{name} {n}");
        }
    }
    // The GLB holds the same document.
    let glb = std::fs::read(exported().join("plan.glb")).unwrap();
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let mut inner: Value = serde_json::from_slice(&glb[20..20 + len]).unwrap();
    let mut outer = doc.clone();
    outer["buffers"][0].as_object_mut().unwrap().remove("uri");
    inner["buffers"][0]["byteLength"] = outer["buffers"][0]["byteLength"].clone();
    assert_eq!(inner, outer);
}

#[test]
fn stl_files_hold_each_regions_surface_and_volume() {
    let doc = json("plan.gltf");
    let slugs = ["trunk", "sphere", "left-lateral"];
    for n in region_nodes(&doc) {
        let e = &n["extras"];
        let view = e["strategy_index"].as_u64().map_or(0, |s| s as usize + 1);
        let code = e["code"].as_str().unwrap();
        let path = exported().join(format!("{}-region-{code}.stl", slugs[view]));
        let s = resect::mesh::io::read_surface(&path).unwrap();
        let mesh = &doc["meshes"][n["mesh"].as_u64().unwrap() as usize];
        let indices =
            &doc["accessors"][mesh["primitives"][0]["indices"].as_u64().unwrap() as usize];
        assert_eq!(
            3 * s.triangles.len() as u64,
            indices["count"].as_u64().unwrap(),
            "{path:?}"
        );
        assert!(s.edge_report().is_closed(), "{path:?} is closed");
        // Coordinates are f32 in STL: the enclosed volume within 1e-5.
        close(
            s.volume() / 1000.0,
            e["volume_ml"].as_f64().unwrap(),
            1e-5,
            &path.display().to_string(),
        );
    }
}

#[test]
fn msh_and_vtu_carry_the_codes_and_materials() {
    let doc = json("plan.gltf");
    for name in ["partition.msh", "partition.vtu"] {
        let (mesh, _, codes) =
            resect::mesh::io::read_tet_mesh_with_cells(&exported().join(name)).unwrap();
        let codes = codes.unwrap_or_else(|| panic!("{name} has codes"));
        let materials: std::collections::BTreeSet<u32> = mesh.materials.iter().copied().collect();
        assert!(
            materials.contains(&2) && materials.contains(&3),
            "{name}: tumours kept"
        );
        // Each region node's volume is the volume of the tets of its code.
        for n in region_nodes(&doc) {
            let e = &n["extras"];
            let code = e["code"].as_str().unwrap();
            let matches = |c: u64| {
                code.chars().enumerate().all(|(k, ch)| match ch {
                    '1' => c >> k & 1 == 1,
                    '0' => c >> k & 1 == 0,
                    _ => true,
                })
            };
            let v: f64 = (0..mesh.tets.len())
                .filter(|&t| matches(codes[t]))
                .map(|t| mesh.tet_volume(t))
                .sum();
            close(
                v / 1000.0,
                e["volume_ml"].as_f64().unwrap(),
                1e-9,
                &format!("{name} {code}"),
            );
        }
    }
}

/// The header lines and the decompressed labels of a `.seg.nrrd`.
fn read_nrrd(path: &Path) -> (Vec<String>, Vec<u8>) {
    use std::io::Read;
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.windows(2).position(|w| w == b"\n\n").unwrap();
    let header = String::from_utf8(bytes[..end].to_vec()).unwrap();
    let mut labels = Vec::new();
    flate2::read::GzDecoder::new(&bytes[end + 2..])
        .read_to_end(&mut labels)
        .unwrap();
    (header.lines().map(String::from).collect(), labels)
}

#[test]
fn nrrd_label_volumes_match_the_regions() {
    let doc = json("plan.gltf");
    for (view, slug) in ["trunk", "sphere", "left-lateral"].iter().enumerate() {
        let (header, labels) = read_nrrd(&exported().join(format!("{slug}.seg.nrrd")));
        let field = |key: &str| -> String {
            header
                .iter()
                .find_map(|l| l.strip_prefix(key))
                .unwrap_or_else(|| panic!("{slug}: no {key}"))
                .trim()
                .to_string()
        };
        assert_eq!(field("space:"), "right-anterior-superior");
        let sizes: Vec<usize> = field("sizes:")
            .split(' ')
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(labels.len(), sizes.iter().product::<usize>());
        assert_eq!(
            field("space directions:"),
            format!("({SPACING},0,0) (0,{SPACING},0) (0,0,{SPACING})")
        );
        let regions: Vec<&Value> = region_nodes(&doc)
            .into_iter()
            .filter(|n| {
                n["extras"]["strategy_index"]
                    .as_u64()
                    .map_or(0, |s| s as usize + 1)
                    == view
            })
            .collect();
        for (i, n) in regions.iter().enumerate() {
            assert_eq!(
                field(&format!("Segment{i}_LabelValue:=")),
                (i + 1).to_string()
            );
            let voxels = labels.iter().filter(|&&l| l as usize == i + 1).count();
            let ml = voxels as f64 * SPACING.powi(3) / 1000.0;
            // At 1 mm on regions of 30 mL and more: within 1 % (a boundary layer of
            // voxels whose centres fall either way).
            let want = n["extras"]["volume_ml"].as_f64().unwrap();
            close(ml, want, 0.01, &format!("{slug} label {}", i + 1));
        }
    }
}

#[test]
fn csv_rows_carry_the_json_numbers() {
    let report = json("report.json");
    let text = std::fs::read_to_string(exported().join("report.csv")).unwrap();
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let head = r.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    let col = |row: &csv::StringRecord, c: &str| -> String {
        row[head
            .iter()
            .position(|h| h == c)
            .unwrap_or_else(|| panic!("column {c}"))]
        .to_string()
    };
    let views = report.as_array().unwrap();
    let strategy_rows: Vec<&csv::StringRecord> = rows
        .iter()
        .filter(|r| col(r, "row") == "strategy")
        .collect();
    assert_eq!(strategy_rows.len(), views.len());
    for (row, view) in strategy_rows.iter().zip(views) {
        assert_eq!(col(row, "strategy"), view["name"].as_str().unwrap());
        for f in [
            "resected_ml",
            "remnant_ml",
            "remnant_percent",
            "cut_area_cm2",
        ] {
            let v: f64 = col(row, f).parse().unwrap();
            assert_eq!(v, view[f].as_f64().unwrap(), "{f} of {}", view["name"]);
        }
        let tumours: Vec<&csv::StringRecord> = rows
            .iter()
            .filter(|r| col(r, "row") == "tumour" && col(r, "strategy") == col(row, "strategy"))
            .collect();
        let want = view["tumours"].as_array().unwrap();
        assert_eq!(tumours.len(), want.len());
        for (t, w) in tumours.iter().zip(want) {
            let v: f64 = col(t, "in_remnant_ml").parse().unwrap();
            assert_eq!(v, w["in_remnant_ml"].as_f64().unwrap());
            match w["margin_mm"].as_f64() {
                Some(m) => assert_eq!(col(t, "margin_mm").parse::<f64>().unwrap(), m),
                None => assert_eq!(col(t, "margin_mm"), ""),
            }
        }
    }
    assert_eq!(
        rows.iter().filter(|r| col(r, "row") == "region").count(),
        10
    );
}

#[test]
fn png_summary_shows_every_strategy_and_the_chart() {
    let file = std::fs::File::open(exported().join("summary.png")).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (3 * 480, 400 + 360));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let px = |x: u32, y: u32| {
        let o = ((y * info.width + x) * 3) as usize;
        [buf[o], buf[o + 1], buf[o + 2]]
    };
    for panel in 0..3 {
        let x0 = panel * 480;
        let background = px(x0 + 2, 398);
        let drawn = (0..400)
            .flat_map(|y| (x0..x0 + 480).map(move |x| (x, y)))
            .filter(|&(x, y)| px(x, y) != background)
            .count();
        assert!(drawn > 480 * 400 / 5, "panel {panel}: {drawn} pixels drawn");
    }
    // The chart: the first bar's bottom segment is the trunk's region 0, in the
    // colour the plan gives it (sRGB).
    let chart: Vec<[u8; 3]> = (400..760)
        .flat_map(|y| (0..480).map(move |x| (x, y)))
        .map(|(x, y)| px(x, y))
        .collect();
    let want = TRUNK_REMNANT.0.map(i32::from);
    let bar = chart
        .iter()
        .filter(|p| (0..3).all(|k| (p[k] as i32 - want[k]).abs() <= 1))
        .count();
    assert!(bar > 10_000, "{bar} pixels of the first region's bar");
}

#[test]
fn bad_input_is_named_and_leaves_the_folder_as_it_was() {
    let d = plan_dir("bad");
    let (ok, text) = resect(&["export", "missing.json", "--to", "out"], &d);
    assert!(!ok && text.contains("missing.json"), "{text}");
    let (ok, text) = resect(
        &["export", "plan.json", "--to", "out", "--format", "gltf,obj"],
        &d,
    );
    assert!(
        !ok && text.contains("obj") && text.contains("gltf"),
        "{text}"
    );
    std::fs::write(d.join("a-file"), "x").unwrap();
    let (ok, text) = resect(
        &[
            "export",
            "plan.json",
            "--to",
            "a-file/sub",
            "--format",
            "json",
        ],
        &d,
    );
    assert!(!ok && text.contains("a-file/sub"), "{text}");
    // A grid too fine fails after the glTF was made (formats are made in the order
    // of the list in --help): nothing is written.
    std::fs::create_dir(d.join("out")).unwrap();
    std::fs::write(d.join("out/keep.txt"), "mine").unwrap();
    let (ok, text) = resect(
        &[
            "export",
            "plan.json",
            "--to",
            "out",
            "--format",
            "gltf,nrrd,json",
            "--spacing",
            "0.001",
        ],
        &d,
    );
    assert!(!ok && text.contains("--spacing 0.001"), "{text}");
    let left: Vec<String> = std::fs::read_dir(d.join("out"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["keep.txt"]);
    let (ok, text) = resect(&["export", "plan.json", "--to", "out", "--spacing=-1"], &d);
    assert!(!ok && text.contains("--spacing -1"), "{text}");
}

#[test]
fn the_real_livers_labelmap_lies_on_its_mesh_in_ras_millimetres() {
    let d = scratch("liver");
    let mesh = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/liver-spl/liver_50k.msh");
    let mesh = mesh.to_str().unwrap();
    let (ok, text) = resect(
        &[
            "partition",
            mesh,
            "--op",
            "plane:60,10,0,1,0.2,0.1",
            "--op",
            "sphere:100,0,0,30",
            "--save-plan",
            "plan.json",
        ],
        &d,
    );
    assert!(ok, "{text}");
    let (ok, text) = resect(
        &[
            "export",
            "plan.json",
            "--to",
            "out",
            "--format",
            "gltf,nrrd",
            "--spacing",
            "1.5",
        ],
        &d,
    );
    assert!(ok, "{text}");
    let doc: Value =
        serde_json::from_slice(&std::fs::read(d.join("out/plan.gltf")).unwrap()).unwrap();
    // The organ's box from the region meshes' POSITION bounds.
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for n in region_nodes(&doc) {
        let mesh = &doc["meshes"][n["mesh"].as_u64().unwrap() as usize];
        let a = &doc["accessors"][mesh["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .unwrap() as usize];
        for k in 0..3 {
            lo[k] = lo[k].min(a["min"][k].as_f64().unwrap());
            hi[k] = hi[k].max(a["max"][k].as_f64().unwrap());
        }
    }
    let (header, labels) = read_nrrd(&d.join("out/trunk.seg.nrrd"));
    let field = |key: &str| {
        header
            .iter()
            .find_map(|l| l.strip_prefix(key))
            .unwrap()
            .trim()
            .to_string()
    };
    let origin: Vec<f64> = field("space origin:")
        .trim_matches(['(', ')'])
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let sizes: Vec<usize> = field("sizes:")
        .split(' ')
        .map(|s| s.parse().unwrap())
        .collect();
    for k in 0..3 {
        assert!(
            (origin[k] - (lo[k] + 0.75)).abs() < 1e-4,
            "axis {k}: origin {origin:?}, box from {lo:?}"
        );
        let last = origin[k] + 1.5 * (sizes[k] - 1) as f64;
        assert!(
            last <= hi[k] + 0.75 && last > hi[k] - 0.75,
            "axis {k}: the grid covers the box"
        );
    }
    let regions = region_nodes(&doc);
    assert_eq!(
        regions.len(),
        3,
        "the sphere reaches only one side of the plane"
    );
    for (i, n) in regions.iter().enumerate() {
        let want = n["extras"]["volume_ml"].as_f64().unwrap();
        let ml = labels.iter().filter(|&&l| l as usize == i + 1).count() as f64 * 1.5f64.powi(3)
            / 1000.0;
        // 1.5 mm voxels on regions of 113 to 2011 mL: within 0.16 % here; 1.5 % asked.
        close(ml, want, 0.015, &format!("liver label {}", i + 1));
    }
}

/// The files in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Strategies "Left lobe" and "left-lobe" (one slug) export to files of their own
/// (the second gets its place in the list, `left-lobe-2`); a folder standing where
/// a file goes is refused before anything is written.
#[test]
fn strategies_of_one_slug_export_to_files_of_their_own() {
    let d = scratch("slugs");
    let mesh = generate(&PhantomParams { target_tets: 8000 }).unwrap().mesh;
    let mut h = History::new(Plan::default());
    let plane = Tool::Plane {
        point: [0.0; 3],
        normal: [0.0, 0.0, 1.0],
    };
    common::add_operation(&mut h, plane);
    h.edit(|p| {
        p.set_visibility(1, Visibility::Hidden);
        for name in ["Left lobe", "left-lobe"] {
            let s = p.new_strategy();
            p.strategies[s].name = name.into();
        }
        Ok::<_, ()>(())
    })
    .unwrap();
    let doc = PlanDoc {
        header: PlanHeader::new(
            MeshRef::of("phantom:8000", &mesh),
            Anatomy::from_materials(&mesh),
        ),
        history: h,
        journal_seq: 0,
    };
    file::write(&d.join("plan.json"), &doc).unwrap();
    let args = ["export", "plan.json", "--to", "out", "--format", "stl,nrrd"];
    let (ok, text) = resect(&args, &d);
    assert!(ok, "{text}");
    let mut want: Vec<String> = ["trunk", "left-lobe", "left-lobe-2"]
        .iter()
        .flat_map(|v| {
            let stl = ["0", "1"].map(|c| format!("{v}-region-{c}.stl"));
            stl.into_iter().chain([format!("{v}.seg.nrrd")])
        })
        .collect();
    want.sort();
    assert_eq!(listing(&d.join("out")), want);
    std::fs::create_dir_all(d.join("out2/left-lobe-2.seg.nrrd")).unwrap();
    let args = [
        "export",
        "plan.json",
        "--to",
        "out2",
        "--format",
        "stl,nrrd",
    ];
    let (ok, text) = resect(&args, &d);
    assert!(
        !ok && text.contains("left-lobe-2.seg.nrrd: a folder is in the way"),
        "{text}"
    );
    assert_eq!(listing(&d.join("out2")), ["left-lobe-2.seg.nrrd"]);
}
