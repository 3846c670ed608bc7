//! Clinical figures on constructed cases with known answers: a box organ of
//! 20 × 20 × 40 mm with a cube or sphere tumour (material 2) and plane cuts whose
//! resected side is hidden. Volumes, tumour left in the remnant, R0, the smallest
//! margin with where it is, and the cut area follow from the geometry by hand.

#[path = "support/cli.rs"]
mod cli;

use resect::geom::Tolerances;
use resect::mesh::grid::box_mesh;
use resect::mesh::TetMesh;
use resect::partition::{Partition, Tool};
use resect::plan::report::{figures, ViewFigures};
use resect::plan::{Plan, Visibility};

/// The box organ, `n` cells along x and y (twice along z), with material 2 on the
/// tets for which `tumour(centroid, corners)` holds.
fn organ(n: usize, tumour: impl Fn(&[[f64; 3]; 4]) -> bool) -> TetMesh {
    let mut m = box_mesh([n, n, 2 * n], [0.0; 3], [20.0, 20.0, 40.0]);
    for t in 0..m.tets.len() {
        let corners = m.tets[t].map(|v| m.positions[v as usize]);
        if tumour(&corners) {
            m.materials[t] = 2;
        }
    }
    m
}

/// The cube [6, 14]³ (grid-aligned on a 2 mm grid).
fn cube_tumour(n: usize) -> TetMesh {
    organ(n, |c| {
        let centroid: Vec<f64> = (0..3)
            .map(|k| c.iter().map(|p| p[k]).sum::<f64>() / 4.0)
            .collect();
        centroid.iter().all(|&x| (6.0..=14.0).contains(&x))
    })
}

/// The figures of the trunk view after one plane, its inside (bit 1) hidden.
fn cut(mesh: TetMesh, plane: Tool) -> ViewFigures {
    let mut part = Partition::new(mesh, Tolerances::default()).unwrap();
    part.apply(&plane).unwrap();
    let mut plan = Plan::from_tools(vec![plane]).unwrap();
    plan.set_visibility(1, Visibility::Hidden);
    let mut views = figures(&part, &plan, &[2]);
    assert_eq!(views.len(), 1, "the trunk only");
    views.remove(0)
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
        "{what}: {a} against {b}"
    );
}

#[test]
fn a_parallel_cut_above_a_cube_tumour() {
    // Plane z = 21 (through the middle of a cell layer): the resected part is
    // z < 21, the tumour's top face is at z = 14.
    let v = cut(
        cube_tumour(10),
        Tool::Plane {
            point: [0.0, 0.0, 21.0],
            normal: [0.0, 0.0, 1.0],
        },
    );
    close(v.resected_ml, 20.0 * 20.0 * 21.0 / 1000.0, "resected");
    close(v.remnant_ml, 20.0 * 20.0 * 19.0 / 1000.0, "remnant");
    close(v.remnant_percent, 100.0 * 19.0 / 40.0, "remnant share");
    close(v.cut_area_cm2, 4.0, "cut area");
    let t = &v.tumours[0];
    close(t.volume_ml, 0.512, "tumour volume");
    assert!(t.r0 && t.in_remnant_ml == 0.0, "{t:?}");
    close(t.margin_mm.unwrap(), 7.0, "margin");
    let [on_tumour, on_cut] = t.margin_at.unwrap();
    close(on_tumour[2], 14.0, "the margin starts on the tumour's top");
    close(on_cut[2], 21.0, "and ends on the cut");
    assert!((6.0..=14.0).contains(&on_tumour[0]) && (6.0..=14.0).contains(&on_tumour[1]));
}

#[test]
fn a_tilted_cut_is_closest_to_the_cubes_top_edge() {
    // Plane y/2 + z = 30: the resected part lies below it; its area over the
    // 20 × 20 footprint is 400 · √(1 + 1/4) mm², and the cube's nearest points are
    // on its edge y = z = 14, at (30 − 7 − 14) / √1.25 mm.
    let v = cut(
        cube_tumour(10),
        Tool::Plane {
            point: [0.0, 0.0, 30.0],
            normal: [0.0, 0.5, 1.0],
        },
    );
    close(
        v.resected_ml,
        10.0,
        "resected: 20 · ∫(30 − y/2) dy over [0, 20]",
    );
    close(v.remnant_percent, 37.5, "remnant share");
    close(v.cut_area_cm2, 4.0 * 1.25f64.sqrt(), "cut area");
    let t = &v.tumours[0];
    assert!(t.r0);
    close(t.margin_mm.unwrap(), 9.0 / 1.25f64.sqrt(), "margin");
    let [p, _] = t.margin_at.unwrap();
    close(p[1], 14.0, "on the top edge: y");
    close(p[2], 14.0, "on the top edge: z");
}

#[test]
fn a_cut_through_the_tumour_leaves_part_of_it_and_no_margin() {
    let v = cut(
        cube_tumour(10),
        Tool::Plane {
            point: [0.0, 0.0, 11.0],
            normal: [0.0, 0.0, 1.0],
        },
    );
    let t = &v.tumours[0];
    close(
        t.in_remnant_ml,
        8.0 * 8.0 * 3.0 / 1000.0,
        "tumour above z = 11",
    );
    assert!(!t.r0);
    assert_eq!(t.margin_mm, Some(0.0));
}

#[test]
fn a_sphere_tumour_at_a_known_distance_from_a_plane() {
    // Ball of radius 5 about (10, 10, 10), meshed as the tets inside it, 1 mm grid;
    // the plane z = 21.5 is 11.5 from the centre, so the margin is 6.5 mm from the
    // ball, and a little more from its tets (within a cell's size).
    let mesh = organ(20, |c| {
        c.iter()
            .all(|p| resect::geom::dist(*p, [10.0, 10.0, 10.0]) <= 5.0)
    });
    let v = cut(
        mesh,
        Tool::Plane {
            point: [0.0, 0.0, 21.5],
            normal: [0.0, 0.0, 1.0],
        },
    );
    let t = &v.tumours[0];
    assert!(t.r0);
    let m = t.margin_mm.unwrap();
    assert!((6.5..=7.5).contains(&m), "margin {m}");
    let [p, q] = t.margin_at.unwrap();
    assert!(
        resect::geom::dist([p[0], p[1], 0.0], [10.0, 10.0, 0.0]) <= 2.0,
        "closest below the top of the ball: {p:?}"
    );
    close(q[2], 21.5, "on the cut");
    close(v.cut_area_cm2, 4.0, "cut area");
    // The ball's volume, to a cell's worth of voxels.
    let ball = 4.0 / 3.0 * std::f64::consts::PI * 125.0 / 1000.0;
    assert!(
        t.volume_ml > 0.6 * ball && t.volume_ml < ball,
        "{}",
        t.volume_ml
    );
}

/// `resect report PLAN --json` gives the library's figures for the plan's own mesh.
#[test]
fn the_command_line_reports_the_plans_figures() {
    use resect::mesh::phantom::{generate, PhantomParams};
    use resect::plan::file::{self, Anatomy, MeshRef, PlanDoc, PlanHeader};
    let mesh = generate(&PhantomParams { target_tets: 8000 }).unwrap().mesh;
    let tools = vec![
        Tool::Plane {
            point: [0.0, 0.0, 0.0],
            normal: [1.0, 0.0, 0.2],
        },
        Tool::Sphere {
            center: [30.0, 0.0, 0.0],
            radius: 25.0,
        },
    ];
    let mut plan = Plan::from_tools(tools.clone()).unwrap();
    plan.set_visibility(0b01, Visibility::Hidden);
    plan.new_strategy();
    plan.set_visibility(0b11, Visibility::Hidden);
    let mut part = Partition::new(mesh.clone(), Tolerances::default()).unwrap();
    for t in &tools {
        part.apply(t).unwrap();
    }
    let tumours: Vec<u32> = Anatomy::from_materials(&mesh)
        .tumours
        .iter()
        .filter_map(|t| t.material())
        .collect();
    assert_eq!(tumours, vec![2, 3], "the phantom's two tumours");
    let want = serde_json::to_value(figures(&part, &plan, &tumours)).unwrap();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan_report-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let doc = PlanDoc {
        header: PlanHeader::new(
            MeshRef::of("phantom:8000", &mesh),
            Anatomy::from_materials(&mesh),
        ),
        history: resect::plan::History::new(plan),
        journal_seq: 0,
    };
    file::write(&dir.join("p.json"), &doc).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_resect"))
        .args(["report", "p.json", "--json", "r.json"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("Strategy 1") && text.contains("tumour material 3 margin"),
        "{text}"
    );
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    assert_eq!(got, want);
    assert!(got[0]["resected_ml"].as_f64().unwrap() > 0.0);
}

/// A closed UV sphere of radius `r` about `c`, outward, with poles on the z axis.
fn uv_sphere(c: [f64; 3], r: f64, rings: usize, segments: usize) -> resect::geom::TriSurface {
    use std::f64::consts::PI;
    let mut positions = vec![[c[0], c[1], c[2] + r]];
    for i in 1..rings {
        let theta = PI * i as f64 / rings as f64;
        for j in 0..segments {
            let phi = 2.0 * PI * j as f64 / segments as f64;
            positions.push([
                c[0] + r * theta.sin() * phi.cos(),
                c[1] + r * theta.sin() * phi.sin(),
                c[2] + r * theta.cos(),
            ]);
        }
    }
    positions.push([c[0], c[1], c[2] - r]);
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let south = (positions.len() - 1) as u32;
    let mut triangles = Vec::new();
    for j in 0..segments {
        triangles.push([0, ring(1, j), ring(1, j + 1)]);
        triangles.push([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b) = (ring(i, j), ring(i, j + 1));
            let (d, e) = (ring(i + 1, j), ring(i + 1, j + 1));
            triangles.push([a, d, e]);
            triangles.push([a, e, b]);
        }
    }
    resect::geom::TriSurface {
        positions,
        triangles,
    }
}

/// The trunk's figures of a surface tumour after one plane, its inside hidden.
fn cut_surface_tumour(plane: Tool, tumour: &resect::geom::TriSurface) -> ViewFigures {
    use resect::plan::report::{figures_of, Tumour};
    let mut part = Partition::new(organ(20, |_| false), Tolerances::default()).unwrap();
    part.apply(&plane).unwrap();
    let mut plan = Plan::from_tools(vec![plane]).unwrap();
    plan.set_visibility(1, Visibility::Hidden);
    let t = [Tumour::Surface {
        name: "ball.stl",
        surface: tumour,
    }];
    figures_of(&part, &plan, &t, &[]).remove(0)
}

#[test]
fn a_sphere_surface_tumour_at_a_known_distance_from_a_plane() {
    // Radius 4 about (10, 10, 10): its north pole (14) is 7.5 below the plane
    // z = 21.5, and the whole ball is on the resected side (z < 21.5).
    let ball = uv_sphere([10.0, 10.0, 10.0], 4.0, 24, 48);
    assert!(ball.edge_report().is_closed() && ball.volume() > 0.0);
    let plane = |z: f64, nz: f64| Tool::Plane {
        point: [0.0, 0.0, z],
        normal: [0.0, 0.0, nz],
    };
    let v = cut_surface_tumour(plane(21.5, 1.0), &ball);
    let t = &v.tumours[0];
    assert_eq!((t.name.as_str(), t.material), ("ball.stl", None));
    close(t.volume_ml, ball.volume() / 1000.0, "enclosed volume");
    assert!(t.r0 && t.in_remnant_ml == 0.0, "{t:?}");
    close(t.margin_mm.unwrap(), 7.5, "margin from the pole");
    let [p, q] = t.margin_at.unwrap();
    close(p[2], 14.0, "on the pole");
    close(q[2], 21.5, "on the cut");
    // The same ball on the kept side of z = 30 (its inside, z > 30, hidden): all of
    // it left, 16 mm from the cut.
    let v = cut_surface_tumour(plane(30.0, -1.0), &ball);
    let t = &v.tumours[0];
    assert!(!t.r0, "{t:?}");
    close(t.in_remnant_ml, t.volume_ml, "all of it in the remnant");
    close(t.margin_mm.unwrap(), 16.0, "margin");
    // Cut at z = 11 (below resected): the cap above it, of height 3, is left:
    // π h² (3r − h) / 3 = 27π mm³ for the ball, a little less for the facets.
    let v = cut_surface_tumour(plane(11.0, 1.0), &ball);
    let t = &v.tumours[0];
    assert!(!t.r0 && t.margin_mm == Some(0.0), "{t:?}");
    let cap = 27.0 * std::f64::consts::PI / 1000.0;
    let rel = (t.in_remnant_ml - cap).abs() / cap;
    assert!(rel < 0.04, "cap {} mL against {cap} mL", t.in_remnant_ml);
}

/// `--tumour` and `--vessels` files are stored in a saved plan by path and content
/// hash, the report measures the tumour from them, and a changed file is refused
/// unless `--force`.
#[test]
fn tumour_files_are_kept_in_the_plan_and_measured() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan_report-files");
    std::fs::create_dir_all(&dir).unwrap();
    let mesh_path = dir.join("box.vtu");
    resect::mesh::io::write_tet_mesh(&mesh_path, &organ(10, |_| false), Default::default())
        .unwrap();
    let ball = uv_sphere([10.0, 10.0, 10.0], 4.0, 16, 32);
    let ball_path = dir.join("ball.ply");
    resect::mesh::io::write_surface(&ball_path, &ball).unwrap();
    let run = |args: &[&str]| cli::resect_in(&dir, args);
    let (code, text) = run(&[
        "partition",
        "box.vtu",
        "--op",
        "plane:0,0,30,0,0,1",
        "--save-plan",
        "p.json",
        "--tumour",
        "ball.ply",
        "--vessels",
        "ball.ply",
    ]);
    assert_eq!(code, Some(0), "{text}");
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("p.json")).unwrap()).unwrap();
    let hash =
        resect::plan::hash::surface_hash(&resect::mesh::io::read_surface(&ball_path).unwrap());
    for list in ["tumours", "vessels"] {
        let refs = plan["anatomy"][list].as_array().unwrap();
        let file = refs.iter().find(|r| r["source"] == "file").expect(list);
        assert!(
            file["path"].as_str().unwrap().ends_with("ball.ply"),
            "{file}"
        );
        assert_eq!(file["hash"], hash.as_str(), "{list}");
    }
    let (code, text) = run(&["report", "p.json", "--json", "r.json"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("tumour ball.ply left"), "{text}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    let t = &r[0]["tumours"][0];
    assert_eq!(t["name"], "ball.ply");
    // Nothing is hidden in a plan made by partition: the whole ball is left, and
    // there is no cut surface to measure a margin to.
    assert_eq!(t["r0"], false);
    assert_eq!(t["in_remnant_ml"], t["volume_ml"]);
    let enclosed = ball.volume() / 1000.0;
    assert!(
        (t["volume_ml"].as_f64().unwrap() - enclosed).abs() < 1e-12,
        "{t}"
    );
    assert!(t["margin_mm"].is_null(), "{t}");
    // A changed file is refused, naming it and both hashes; --force uses it.
    let moved = uv_sphere([10.0, 10.0, 11.0], 4.0, 16, 32);
    resect::mesh::io::write_surface(&ball_path, &moved).unwrap();
    refused_unless_forced(&dir, "ball.ply", &hash);
    // partition refuses the files without a plan to keep them in.
    let args = [
        "partition",
        "box.vtu",
        "--op",
        "plane:0,0,30,0,0,1",
        "--tumour",
        "ball.ply",
    ];
    refused(&dir, &args, "--save-plan");
}

/// `resect ARGS` in `dir` fails, saying `phrase`.
#[track_caller]
fn refused(dir: &std::path::Path, args: &[&str], phrase: &str) {
    let (code, text) = cli::resect_in(dir, args);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains(phrase), "{text}");
}

/// `resect report p.json` in `dir` refuses the changed `file`, naming it and the
/// `hash` the plan recorded, and uses it with `--force`.
#[track_caller]
fn refused_unless_forced(dir: &std::path::Path, file: &str, hash: &str) {
    let (code, text) = cli::resect_in(dir, &["report", "p.json"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains(file) && text.contains(hash) && text.contains("--force"),
        "{text}"
    );
    let (code, text) = cli::resect_in(dir, &["report", "p.json", "--force"]);
    assert_eq!(code, Some(0), "{text}");
}

/// The point `s` mm along the straight vessel's axis from where it crosses the cut
/// z = 21.5 at (9, 11, 21.5), 40° from the cut's normal in the xz plane.
fn straight_axis(s: f64) -> [f64; 3] {
    let tilt = 40f64.to_radians();
    let dir = [tilt.sin(), 0.0, tilt.cos()];
    std::array::from_fn(|k| [9.0, 11.0, 21.5][k] + s * dir[k])
}

/// An open tube of radius `r` (`segments` sides) from `a` to `b`.
fn tube(a: [f64; 3], b: [f64; 3], r: f64, segments: usize) -> resect::geom::TriSurface {
    let axis = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let len = resect::geom::norm(axis);
    let w = axis.map(|x| x / len);
    let helper = if w[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let u = resect::geom::unit(resect::geom::cross(w, helper)).unwrap();
    let v = resect::geom::cross(w, u);
    let mut positions = Vec::new();
    for end in [a, b] {
        for j in 0..segments {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            let (c, s) = (r * phi.cos(), r * phi.sin());
            positions.push(std::array::from_fn(|k| end[k] + c * u[k] + s * v[k]));
        }
    }
    let n = segments as u32;
    let triangles = (0..n)
        .flat_map(|j| {
            let k = (j + 1) % n;
            [[j, k, n + k], [j, n + k, n + j]]
        })
        .collect();
    resect::geom::TriSurface {
        positions,
        triangles,
    }
}

#[test]
fn a_straight_vessel_crossing_a_plane_cut_at_a_known_point_and_angle() {
    use resect::plan::report::{figures_of, Vessel};
    // The cut z = 21.5 across the box organ; a tube of radius 1.5 through
    // (9, 11, 21.5), its axis 50° from the plane (40° from the normal), in the xz plane.
    let (part, plan) = cut_at_21_5();
    let at = [9.0, 11.0, 21.5];
    let end = straight_axis;
    let (r, sides) = (1.5, 64);
    let vessel = tube(end(-6.0), end(7.0), r, sides);
    // A second tube that stays below the cut is not crossed.
    let below = tube([4.0, 4.0, 2.0], [4.0, 4.0, 12.0], 1.0, 16);
    let vessels = [
        Vessel {
            name: "tube.ply",
            surface: &vessel,
        },
        Vessel {
            name: "below.ply",
            surface: &below,
        },
    ];
    let v = figures_of(&part, &plan, &[], &vessels).remove(0);
    assert_eq!(v.vessels.len(), 1, "{:?}", v.vessels);
    let c = &v.vessels[0];
    assert_eq!(c.vessel, "tube.ply");
    for (got, want) in c.point.iter().zip(at) {
        close(*got, want, "the crossing's centre");
    }
    // The polygon's apothem and vertex radius bound the tube's radius.
    let apothem = r * (std::f64::consts::PI / sides as f64).cos();
    assert!(
        c.radius_mm >= apothem - 1e-9 && c.radius_mm <= r + 1e-9,
        "radius {}",
        c.radius_mm
    );
    assert!((c.angle_deg - 50.0).abs() < 0.5, "angle {}", c.angle_deg);
    assert!(!c.branching, "an ellipse");
    // The loop is the ellipse of semi-axes r and r / sin 50°.
    let (a, b) = (r / 50f64.to_radians().sin(), r);
    let h = ((a - b) / (a + b)).powi(2);
    let ellipse =
        std::f64::consts::PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
    assert!(
        (c.loop_mm - ellipse).abs() < 0.01 * ellipse,
        "loop {} against {ellipse}",
        c.loop_mm
    );
}

/// The cut z = 21.5 across the 20-cell box organ, its lower side hidden: the trunk
/// view's partition and plan.
fn cut_at_21_5() -> (Partition, Plan) {
    let mut part = Partition::new(organ(20, |_| false), Tolerances::default()).unwrap();
    let plane = Tool::Plane {
        point: [0.0, 0.0, 21.5],
        normal: [0.0, 0.0, 1.0],
    };
    part.apply(&plane).unwrap();
    let mut plan = Plan::from_tools(vec![plane]).unwrap();
    plan.set_visibility(1, Visibility::Hidden);
    (part, plan)
}

/// The centerline crossings of the trunk view of `cut_at_21_5`, with the vessel
/// surfaces `surfaces` given beside the centerlines (paired by name).
fn centerline_figures(
    centerlines: &[(&str, &resect::mesh::io::Centerline)],
    surfaces: &[(&str, &resect::geom::TriSurface)],
) -> Vec<resect::plan::centerlines::CenterlineCrossing> {
    use resect::plan::centerlines::{paired_surface, CenterlineVessel};
    use resect::plan::report::{figures_with, Measured, Vessel};
    let (part, plan) = cut_at_21_5();
    let vessels: Vec<Vessel<'_>> = surfaces
        .iter()
        .map(|&(name, surface)| Vessel { name, surface })
        .collect();
    let lines: Vec<CenterlineVessel<'_>> = centerlines
        .iter()
        .map(|&(name, centerline)| CenterlineVessel {
            name,
            centerline,
            surface: paired_surface(name, &vessels),
        })
        .collect();
    let measured = Measured {
        tumours: &[],
        vessels: &[],
        centerlines: &lines,
    };
    figures_with(&part, &plan, &measured).remove(0).centerlines
}

/// The straight vessel of the surface test as a centerline: its axis from 6 mm
/// below the crossing at (9, 11, 21.5) to 7 mm above, 50° to the cut, through a
/// middle point 2.5 mm above; radii 1, 2 and 3 mm at the three points when `radius`.
fn straight_centerline(radius: bool) -> resect::mesh::io::Centerline {
    let p = straight_axis;
    resect::mesh::io::Centerline {
        points: vec![p(-6.0), p(2.5), p(7.0)],
        lines: vec![vec![0, 1, 2]],
        radius: radius.then(|| vec![1.0, 2.0, 3.0]),
        radius_array: radius.then(|| "Radius".to_string()),
        ignored_verts: 0,
    }
}

/// Writes `c` as `.vtp` in `enc` into a scratch folder and reads it back.
fn through_vtp(
    c: &resect::mesh::io::Centerline,
    name: &str,
    enc: resect::mesh::io::VtpEncoding,
) -> resect::mesh::io::Centerline {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan_report-vtp");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}-{enc:?}.vtp"));
    resect::mesh::io::write_centerline(&path, c, enc).unwrap();
    resect::mesh::io::read_centerline(&path).unwrap()
}

#[test]
fn a_straight_centerline_crossing_a_plane_cut_at_a_known_point_and_angle() {
    use resect::mesh::io::VtpEncoding;
    use resect::plan::centerlines::RadiusFrom;
    for enc in [VtpEncoding::Ascii, VtpEncoding::Zlib] {
        let line = through_vtp(&straight_centerline(true), "straight", enc);
        let x = centerline_figures(&[("straight_centerline.vtp", &line)], &[]);
        assert_eq!(x.len(), 1, "{enc:?}: {x:?}");
        let c = &x[0];
        assert_eq!(c.vessel, "straight_centerline.vtp");
        assert_eq!((c.line, c.segment), (0, 0));
        for (got, want) in c.point.iter().zip([9.0, 11.0, 21.5]) {
            assert!((got - want).abs() <= 1e-9, "{enc:?}: point {:?}", c.point);
        }
        assert!((c.angle_deg - 50.0).abs() <= 1e-6, "angle {}", c.angle_deg);
        // 6 of the 8.5 mm from radius 1 to radius 2.
        let want = 1.0 + 6.0 / 8.5;
        assert!((c.radius_mm.unwrap() - want).abs() <= 1e-9, "{c:?}");
        assert_eq!(c.radius_from, RadiusFrom::Array);
        assert_eq!(c.radius_source.as_deref(), Some("Radius"));
    }
}

#[test]
fn without_a_radius_array_the_radius_comes_from_the_vessel_surface_or_is_unknown() {
    use resect::mesh::io::VtpEncoding;
    use resect::plan::centerlines::RadiusFrom;
    let line = through_vtp(&straight_centerline(false), "bare", VtpEncoding::Zlib);
    assert_eq!(line.radius, None);
    let end = straight_axis;
    let (r, sides) = (1.5, 64);
    let surface = tube(end(-6.0), end(7.0), r, sides);
    let other = tube([4.0, 4.0, 2.0], [4.0, 4.0, 12.0], 1.0, 16);
    let x = centerline_figures(
        &[("tube_centerline.vtp", &line)],
        &[("other.ply", &other), ("tube.ply", &surface)],
    );
    assert_eq!(x.len(), 1, "{x:?}");
    assert_eq!(x[0].radius_from, RadiusFrom::Surface);
    assert_eq!(x[0].radius_source.as_deref(), Some("tube.ply"));
    // On the axis, the nearest points of the 64-sided tube are its facets' middles.
    let apothem = r * (std::f64::consts::PI / sides as f64).cos();
    let got = x[0].radius_mm.unwrap();
    assert!(got >= apothem - 1e-9 && got <= r + 1e-9, "radius {got}");
    // Named for no surface given: unknown.
    let x = centerline_figures(&[("vein_centerline.vtp", &line)], &[("tube.ply", &surface)]);
    assert_eq!(x.len(), 1, "{x:?}");
    assert_eq!(
        (x[0].radius_mm, x[0].radius_from),
        (None, RadiusFrom::Unknown)
    );
    assert_eq!(x[0].radius_source, None);
}

#[test]
fn a_centerline_missing_the_cut_gives_nothing_and_one_crossing_twice_gives_two() {
    use resect::mesh::io::Centerline;
    // Below the cut, and beside the organ across z = 21.5 (no cut surface there).
    let below = Centerline {
        points: vec![[4.0, 4.0, 2.0], [4.0, 4.0, 12.0], [6.0, 5.0, 21.0]],
        lines: vec![vec![0, 1, 2]],
        ..Default::default()
    };
    let beside = Centerline {
        points: vec![[25.0, 5.0, 10.0], [25.0, 5.0, 30.0]],
        lines: vec![vec![0, 1]],
        ..Default::default()
    };
    let x = centerline_figures(&[("below.vtp", &below), ("beside.vtp", &beside)], &[]);
    assert!(x.is_empty(), "{x:?}");
    // A U: up through the cut at x = 5, over, and down through it at x = 15, the
    // way down at 45° to the cut.
    let u = Centerline {
        points: vec![
            [5.0, 10.0, 18.5],
            [5.0, 10.0, 24.5],
            [12.0, 10.0, 24.5],
            [15.0, 10.0, 21.5],
            [18.0, 10.0, 18.5],
        ],
        lines: vec![vec![0, 1, 2, 3, 4]],
        ..Default::default()
    };
    let x = centerline_figures(&[("u.vtp", &u)], &[]);
    assert_eq!(x.len(), 2, "{x:?}");
    let want = [([5.0, 10.0, 21.5], 90.0, 0), ([15.0, 10.0, 21.5], 45.0, 2)];
    for (c, (point, angle, segment)) in x.iter().zip(want) {
        for (g, w) in c.point.iter().zip(point) {
            assert!((g - w).abs() <= 1e-9, "{c:?}");
        }
        assert!((c.angle_deg - angle).abs() <= 1e-6, "{c:?}");
        // The way down meets the cut at its segments' shared vertex: once.
        assert!(c.segment == segment || c.segment == segment + 1, "{c:?}");
    }
}

/// The real liver cut by the plane z = 10 mm (its lower side hidden), with the
/// centerlines of the middle hepatic vein and of the IVC and their surfaces: each
/// segment of the vein's centerline that straddles the plane crosses the cut there,
/// inside the vein's surface, with the radius the distance to that surface. The IVC
/// runs along the liver's back, outside it (its centerline lies 0.6 mm and more
/// outside the envelope): the cut, inside the organ, does not cross it.
#[test]
fn the_liver_cut_crosses_the_middle_hepatic_vein_inside_it_and_not_the_ivc() {
    use resect::geom::{dist, distance::closest_on_triangle};
    use resect::plan::centerlines::{paired_surface, CenterlineVessel, RadiusFrom};
    use resect::plan::report::{figures_with, Measured, Vessel};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/liver-spl");
    let (mesh, _) = resect::mesh::io::read_tet_mesh(&dir.join("liver_50k.msh")).unwrap();
    let read = |name: &str| {
        let surface = resect::mesh::io::read_surface(&dir.join(format!("vessels/{name}.ply")));
        let line = dir.join(format!("vessels/{name}_centerline.vtp"));
        (
            surface.unwrap(),
            resect::mesh::io::read_centerline(&line).unwrap(),
        )
    };
    let (vein, vein_line) = read("hepatic_vein_middle");
    let (ivc, ivc_line) = read("ivc");
    let z = 10.0;
    let plane = Tool::Plane {
        point: [0.0, 0.0, z],
        normal: [0.0, 0.0, 1.0],
    };
    let mut part = Partition::new(mesh, Tolerances::default()).unwrap();
    part.apply(&plane).unwrap();
    let mut plan = Plan::from_tools(vec![plane]).unwrap();
    plan.set_visibility(1, Visibility::Hidden);
    let vessels = [
        Vessel {
            name: "hepatic_vein_middle.ply",
            surface: &vein,
        },
        Vessel {
            name: "ivc.ply",
            surface: &ivc,
        },
    ];
    let named = |name, centerline| CenterlineVessel {
        name,
        centerline,
        surface: paired_surface(name, &vessels),
    };
    let lines = [
        named("hepatic_vein_middle_centerline.vtp", &vein_line),
        named("ivc_centerline.vtp", &ivc_line),
    ];
    let measured = Measured {
        tumours: &[],
        vessels: &vessels,
        centerlines: &lines,
    };
    let v = figures_with(&part, &plan, &measured).remove(0);
    assert!(
        v.centerlines
            .iter()
            .all(|c| c.vessel != "ivc_centerline.vtp"),
        "{:?}",
        v.centerlines
    );
    // Where the vein's segments straddle z = 10, by hand.
    let p = &vein_line.points;
    let want: Vec<[f64; 3]> = vein_line
        .segments()
        .filter(|&[a, b]| (p[a as usize][2] - z) * (p[b as usize][2] - z) < 0.0)
        .map(|[a, b]| {
            let (a, b) = (p[a as usize], p[b as usize]);
            let s = (z - a[2]) / (b[2] - a[2]);
            std::array::from_fn(|k| a[k] + s * (b[k] - a[k]))
        })
        .collect();
    assert!(!want.is_empty());
    assert_eq!(
        v.centerlines.len(),
        want.len(),
        "{:?} against {want:?}",
        v.centerlines
    );
    // The exact winding number of the vein's surface (1 inside, 0 outside) and the
    // distance to it, over every triangle.
    let tris = vein.triangle_points();
    let winding = |p| -> f64 {
        tris.iter()
            .map(|t| resect::geom::winding::triangle_winding(p, t))
            .sum()
    };
    let to_surface = |p| {
        tris.iter()
            .map(|t| dist(p, closest_on_triangle(p, t)))
            .fold(f64::INFINITY, f64::min)
    };
    for (c, w) in v.centerlines.iter().zip(&want) {
        assert_eq!(c.vessel, "hepatic_vein_middle_centerline.vtp");
        // The cut surface is the tets' faces, within rounding snaps of the plane.
        assert!(dist(c.point, *w) < 0.05, "{c:?} against {w:?}");
        assert!(winding(c.point) > 0.5, "{c:?} lies outside the vein");
        assert_eq!(c.radius_from, RadiusFrom::Surface);
        let r = c.radius_mm.unwrap();
        assert!((r - to_surface(c.point)).abs() < 1e-9, "{c:?}");
        assert!(c.angle_deg > 0.0 && c.angle_deg <= 90.0, "{c:?}");
    }
}

/// `--vessels FILE.vtp` next to its vessel's surface: the saved plan keeps the
/// centerline's path and content hash; `resect report` prints its crossing (text
/// and JSON) with the radius from the surface, `resect export` writes it as a
/// `centerline` row of report.csv; a changed centerline is refused unless `--force`,
/// and a centerline given as a tumour is refused.
#[test]
fn centerline_files_are_kept_in_the_plan_and_reported_everywhere() {
    use resect::mesh::io::{write_centerline, VtpEncoding};
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan_report-centerlines");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    resect::mesh::io::write_tet_mesh(
        &dir.join("box.vtu"),
        &organ(20, |_| false),
        Default::default(),
    )
    .unwrap();
    let line = straight_centerline(false);
    write_centerline(&dir.join("tube_centerline.vtp"), &line, VtpEncoding::Zlib).unwrap();
    let end = straight_axis;
    resect::mesh::io::write_surface(&dir.join("tube.ply"), &tube(end(-6.0), end(7.0), 1.5, 64))
        .unwrap();
    let run = |args: &[&str]| cli::resect_in(&dir, args);
    let (code, text) = run(&[
        "partition",
        "box.vtu",
        "--op",
        "plane:0,0,21.5,0,0,1",
        "--save-plan",
        "p.json",
        "--vessels",
        "tube_centerline.vtp",
        "--vessels",
        "tube.ply",
    ]);
    assert_eq!(code, Some(0), "{text}");
    // Hide the plane's lower side.
    let mut doc = resect::plan::file::read(&dir.join("p.json")).unwrap();
    doc.history
        .edit(|p| {
            p.set_visibility(1, Visibility::Hidden);
            Ok::<_, ()>(())
        })
        .unwrap();
    resect::plan::file::write(&dir.join("p.json"), &doc).unwrap();
    let hash = resect::plan::hash::centerline_hash(&line);
    let refs = &doc.header.anatomy.vessels;
    assert!(
        refs.iter().any(
            |r| matches!(r, resect::plan::file::AnatomyRef::File { path, hash: Some(h), .. }
            if path.ends_with("tube_centerline.vtp") && *h == hash)
        ),
        "{refs:?}"
    );
    let (code, text) = run(&["report", "p.json", "--json", "r.json"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("cut crosses tube_centerline.vtp (centerline) at 9.0,11.0,21.5")
            && text.contains("(to tube.ply), at 50° to the cut")
            && text.contains("cut crosses tube.ply (surface)"),
        "{text}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    let c = &r[0]["centerlines"][0];
    assert_eq!(c["vessel"], "tube_centerline.vtp", "{r}");
    assert_eq!(c["radius_from"], "surface");
    assert_eq!(c["radius_source"], "tube.ply");
    let radius = c["radius_mm"].as_f64().unwrap();
    assert!((radius - 1.5).abs() < 0.01, "{c}");
    // The export's CSV: one vessel row (the surface) and one centerline row.
    let (code, text) = run(&["export", "p.json", "--to", "out", "--format", "csv"]);
    assert_eq!(code, Some(0), "{text}");
    let csv = std::fs::read_to_string(dir.join("out/report.csv")).unwrap();
    let mut rd = ::csv::Reader::from_reader(csv.as_bytes());
    let head = rd.headers().unwrap().clone();
    let col = |c: &str| {
        head.iter()
            .position(|h| h == c)
            .unwrap_or_else(|| panic!("{c}: {csv}"))
    };
    let rows: Vec<::csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    let kinds: Vec<&str> = rows.iter().map(|r| &r[col("row")]).collect();
    assert_eq!(kinds.iter().filter(|k| **k == "vessel").count(), 1, "{csv}");
    let line_row = rows
        .iter()
        .find(|r| &r[col("row")] == "centerline")
        .expect("a centerline row");
    assert_eq!(&line_row[col("vessel")], "tube_centerline.vtp");
    assert_eq!(line_row[col("radius_mm")].parse::<f64>().unwrap(), radius);
    assert_eq!(&line_row[col("radius_from")], "surface");
    assert!((line_row[col("point_2")].parse::<f64>().unwrap() - 21.5).abs() < 1e-9);
    // A changed centerline is refused, naming it and its recorded hash.
    let mut moved = line.clone();
    moved.points[0][0] += 0.5;
    write_centerline(&dir.join("tube_centerline.vtp"), &moved, VtpEncoding::Ascii).unwrap();
    refused_unless_forced(&dir, "tube_centerline.vtp", &hash);
    // A centerline is no tumour.
    let args = [
        "report",
        "p.json",
        "--force",
        "--tumour",
        "tube_centerline.vtp",
    ];
    refused(&dir, &args, "not a tumour surface");
}

/// A box-organ plan `p.json` in a fresh folder `name` (one plane, its inside hidden:
/// partition's `--hide`), and the folder.
fn box_plan(name: &str, extra: &[&str]) -> (std::path::PathBuf, Option<i32>, String) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["p.json", "p.json.journal"] {
        let _ = std::fs::remove_file(dir.join(f));
    }
    resect::mesh::io::write_tet_mesh(&dir.join("box.vtu"), &cube_tumour(10), Default::default())
        .unwrap();
    let mut args = vec![
        "partition",
        "box.vtu",
        "--op",
        "plane:0,0,30,0,0,1",
        "--save-plan",
        "p.json",
    ];
    args.extend_from_slice(extra);
    let (code, text) = cli::resect_in(&dir, &args);
    (dir, code, text)
}

/// A tumour the report cannot measure is refused, saying why, never reported R0: a
/// material the mesh lacks, a surface wholly outside the organ, an open surface.
#[test]
fn tumours_that_cannot_be_measured_are_refused() {
    use resect::plan::file::{self, AnatomyRef};
    let (dir, code, text) = box_plan("plan_report-refused", &[]);
    assert_eq!(code, Some(0), "{text}");
    let mut doc = file::read(&dir.join("p.json")).unwrap();
    doc.header.anatomy.tumours = vec![AnatomyRef::Material { material: 9 }];
    file::write(&dir.join("p.json"), &doc).unwrap();
    refused(
        &dir,
        &["report", "p.json"],
        "anatomy.tumours[0]: material 9 is not in the mesh (its materials are 1, 2)",
    );
    // A ball 1 m away: another frame.
    let far = uv_sphere([1000.0, 1000.0, 1000.0], 4.0, 8, 16);
    resect::mesh::io::write_surface(&dir.join("far.ply"), &far).unwrap();
    let (_, code, text) = box_plan("plan_report-refused", &["--tumour", "far.ply"]);
    assert_eq!(code, Some(0), "{text}");
    refused(
        &dir,
        &["report", "p.json"],
        "far.ply lies wholly outside the organ",
    );
    // The upper half of a ball: open along its equator (16 edges).
    let mut half = uv_sphere([10.0, 10.0, 10.0], 4.0, 8, 16);
    half.triangles.retain(|t| {
        t.iter()
            .all(|&v| half.positions[v as usize][2] >= 10.0 - 1e-9)
    });
    resect::mesh::io::write_surface(&dir.join("half.ply"), &half).unwrap();
    let args = ["--tumour", "half.ply"];
    let (_, code, text) = box_plan("plan_report-refused", &args);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("half.ply") && text.contains("has 16 open edges"),
        "{text}"
    );
    // Also in a plan that names it.
    doc.header.anatomy.tumours = vec![AnatomyRef::File {
        path: dir.join("half.ply").display().to_string(),
        hash: None,
        relative: None,
    }];
    file::write(&dir.join("p.json"), &doc).unwrap();
    refused(&dir, &["report", "p.json"], "has 16 open edges");
}

/// `partition --hide` stores the resected part in the saved plan, so its report
/// measures it: the plane z = 30 with its inside hidden resects 20 × 20 × 30 mm of
/// the box (12 mL) and leaves the cube tumour [6, 14]³ 16 mm below the cut (R0).
#[test]
fn partition_hide_is_the_saved_plans_resected_part() {
    let (dir, code, text) = box_plan("plan_report-hide", &["--hide", "1", "--ghost", "0"]);
    assert_eq!(code, Some(0), "{text}");
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("p.json")).unwrap()).unwrap();
    let modes: Vec<(&str, &str)> = plan["plan"]["visibility"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e["region"].as_str().unwrap(), e["mode"].as_str().unwrap()))
        .collect();
    assert_eq!(modes, [("o0-", "ghosted"), ("o0+", "hidden")], "{plan}");
    let (code, text) = cli::resect_in(&dir, &["report", "p.json", "--json", "r.json"]);
    assert_eq!(code, Some(0), "{text}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    close(r[0]["resected_ml"].as_f64().unwrap(), 12.0, "resected");
    close(r[0]["remnant_ml"].as_f64().unwrap(), 4.0, "remnant");
    let t = &r[0]["tumours"][0];
    assert_eq!(t["r0"], true, "{t}");
    close(t["margin_mm"].as_f64().unwrap(), 16.0, "margin");
    // A pattern matching no region is refused, naming the regions there are.
    let (_, code, text) = box_plan("plan_report-hide", &["--hide", "11"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("--hide '11' matches no region (the regions are 0, 1)"),
        "{text}"
    );
}

/// A closed prism from z = `z0` to `z1` over the cross-section of two branches of a
/// Y just where they merge: the union of the discs of radius 2.5 about (x ± 2, y),
/// `n` points around it (the union is star-shaped about (x, y)).
fn merged_branches(x: f64, y: f64, (z0, z1): (f64, f64), n: usize) -> resect::geom::TriSurface {
    let (c, r) = (2.0f64, 2.5f64);
    let reach = |phi: f64| {
        let (cs, sn) = (phi.cos(), phi.sin());
        let along = |cx: f64| cx * cs + (r * r - cx * cx * sn * sn).max(0.0).sqrt();
        along(c).max(along(-c))
    };
    let mut positions = Vec::new();
    for z in [z0, z1] {
        for j in 0..n {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / n as f64;
            let d = reach(phi);
            positions.push([x + d * phi.cos(), y + d * phi.sin(), z]);
        }
    }
    positions.push([x, y, z0]);
    positions.push([x, y, z1]);
    let (bottom, top) = (2 * n as u32, 2 * n as u32 + 1);
    let mut triangles = Vec::new();
    for j in 0..n as u32 {
        let (k, n) = ((j + 1) % n as u32, n as u32);
        triangles.extend([
            [j, k, n + k],
            [j, n + k, n + j],
            [bottom, k, j],
            [top, n + j, n + k],
        ]);
    }
    resect::geom::TriSurface {
        positions,
        triangles,
    }
}

/// Where the cut meets a Y's two branches as they merge, the loop has a waist: it
/// is flagged branching, with the radius of a circle of its area, not the waist's
/// half-width (1.5 mm) and a near-zero angle.
#[test]
fn a_cut_where_two_branches_merge_is_flagged_branching() {
    use resect::plan::report::{figures_of, Vessel};
    let (part, plan) = cut_at_21_5();
    let y = merged_branches(10.0, 10.0, (15.0, 28.0), 128);
    assert!(y.edge_report().is_closed());
    let vessels = [Vessel {
        name: "y.ply",
        surface: &y,
    }];
    let v = figures_of(&part, &plan, &[], &vessels).remove(0);
    assert_eq!(v.vessels.len(), 1, "{:?}", v.vessels);
    let c = &v.vessels[0];
    assert!(c.branching, "{c:?}");
    // The union of two discs of radius 2.5 whose centres are 4 apart.
    let lens = 2.0 * 6.25 * (0.8f64).acos() - 2.0 * 3.0;
    let union = 2.0 * std::f64::consts::PI * 6.25 - lens;
    let want = (union / std::f64::consts::PI).sqrt();
    assert!(
        (c.radius_mm - want).abs() < 0.01 * want,
        "radius {} against {want}",
        c.radius_mm
    );
}

/// Without vessels the report prints no vessel crossings (none given is not none
/// crossed); a vessel named by a mesh material is refused, not skipped.
#[test]
fn vessels_by_material_are_refused_and_no_vessels_print_no_crossings() {
    use resect::plan::file::{self, AnatomyRef};
    let (dir, code, text) = box_plan("plan_report-no-vessels", &["--hide", "1"]);
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = cli::resect_in(&dir, &["report", "p.json"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("resected (mL)") && !text.contains("vessel crossings"),
        "{text}"
    );
    let mut doc = file::read(&dir.join("p.json")).unwrap();
    doc.header.anatomy.vessels = vec![AnatomyRef::Material { material: 2 }];
    file::write(&dir.join("p.json"), &doc).unwrap();
    refused(
        &dir,
        &["report", "p.json"],
        "anatomy.vessels[0]: material 2: vessels are measured from surface or centerline files",
    );
}

/// A plan keeps its files' paths relative to itself too: moved with them, it still
/// finds them; a file gone from both places is named with the plan entry and both
/// paths tried.
#[test]
fn a_plan_moved_with_its_files_finds_them_beside_it() {
    let moved = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan_report-moved");
    let _ = std::fs::remove_dir_all(&moved);
    let first = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("plan_report-to-move");
    std::fs::create_dir_all(first.join("anatomy")).unwrap();
    let ball = uv_sphere([10.0, 10.0, 10.0], 4.0, 8, 16);
    resect::mesh::io::write_surface(&first.join("anatomy/ball.ply"), &ball).unwrap();
    let (dir, code, text) = box_plan("plan_report-to-move", &["--tumour", "anatomy/ball.ply"]);
    assert_eq!(code, Some(0), "{text}");
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("p.json")).unwrap()).unwrap();
    assert_eq!(
        plan["anatomy"]["tumours"][1]["relative"], "anatomy/ball.ply",
        "{plan}"
    );
    std::fs::rename(&dir, &moved).unwrap();
    // The mesh moved too: give it.
    let (code, text) = cli::resect_in(&moved, &["report", "p.json", "box.vtu"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("tumour ball.ply left"), "{text}");
    std::fs::remove_file(moved.join("anatomy/ball.ply")).unwrap();
    let (code, text) = cli::resect_in(&moved, &["report", "p.json", "box.vtu", "--force"]);
    assert_eq!(code, Some(1), "{text}");
    let tried = [dir.join("anatomy/ball.ply"), moved.join("anatomy/ball.ply")];
    assert!(
        text.contains("anatomy.tumours[1]: the file is neither at")
            && tried
                .iter()
                .all(|p| text.contains(&p.display().to_string())),
        "{text}"
    );
}

/// The report's table keeps its columns aligned whatever the labels' lengths, and
/// a change to the plan's own mesh file is named as such (not as "the mesh given").
#[test]
fn the_table_is_aligned_and_a_changed_own_mesh_is_named() {
    let (dir, code, text) = box_plan("plan_report-table", &["--hide", "1"]);
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = cli::resect_in(&dir, &["report", "p.json"]);
    assert_eq!(code, Some(0), "{text}");
    let table: Vec<&str> = text.lines().filter(|l| !l.contains(" INFO ")).collect();
    assert!(
        table
            .iter()
            .any(|l| l.starts_with("tumour material 2 margin (mm)")),
        "{text}"
    );
    let widths: Vec<usize> = table.iter().map(|l| l.chars().count()).collect();
    assert!(widths.iter().all(|&w| w == widths[0]), "{widths:?}\n{text}");
    resect::mesh::io::write_tet_mesh(
        &dir.join("box.vtu"),
        &organ(10, |_| false),
        Default::default(),
    )
    .unwrap();
    let (code, text) = cli::resect_in(&dir, &["report", "p.json"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("the plan's own mesh")
            && text.contains("box.vtu changed")
            && !text.contains("the mesh given"),
        "{text}"
    );
}
