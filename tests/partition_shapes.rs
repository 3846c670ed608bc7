//! Analytic shape partitioning (spheres, ellipsoids, capped cylinders) on box
//! meshes: analytic volumes and their convergence, special positions, tools that
//! miss the mesh, every tet on one side, invariants after every operation, and
//! determinism across thread counts.

mod common;

use common::{check_invariants, run_in_pool, same_partition};
use proptest::prelude::*;
use resect::geom::Tolerances;
use resect::mesh::grid::box_mesh;
use resect::mesh::TetMesh;
use resect::partition::region::{set_volume, RegionSet};
use resect::partition::{Partition, Tool};
use std::f64::consts::PI;

fn sphere(c: [f64; 3], r: f64) -> Tool {
    Tool::Sphere {
        center: c,
        radius: r,
    }
}

fn plane(p: [f64; 3], n: [f64; 3]) -> Tool {
    Tool::Plane {
        point: p,
        normal: n,
    }
}

fn tol(rel: f64) -> Tolerances {
    Tolerances {
        max_deviation_rel: rel,
        ..Default::default()
    }
}

fn apply_all(mesh: &TetMesh, tools: &[Tool], tol: Tolerances, check: bool) -> Partition {
    let mut p = Partition::new(mesh.clone(), tol).expect("valid mesh");
    for t in tools {
        p.apply(t).expect("apply");
        if check {
            check_invariants(&p, mesh);
        }
    }
    p
}

fn inside(p: &Partition, k: usize) -> f64 {
    set_volume(p, &RegionSet::side(k, true))
}

fn rel_err(v: f64, exact: f64) -> f64 {
    (v - exact).abs() / exact
}

/// The deviation a sphere's or cylinder's cut keeps to (their deviation scale,
/// the radius, is the same everywhere).
fn shape_deviation(p: &Partition, t: &Tool) -> f64 {
    let scale = t.shape().expect("a shape").deviation_scale([0.0; 3]);
    p.tolerances
        .shape_deviation(p.mesh.bounds().diagonal(), scale)
}

/// Every tet lies on one side of operation `k` within the deviation tolerance:
/// the shape's value at its centroid has the tet's sign, or the centroid is
/// within `tol` of the boundary.
fn sides_agree(p: &Partition, k: usize, tool: &Tool, tol: f64) {
    let shape = tool.shape().expect("a shape");
    for t in 0..p.mesh.tets.len() {
        let q = p.mesh.tet_points(t);
        let c = [0, 1, 2].map(|a| (q[0][a] + q[1][a] + q[2][a] + q[3][a]) * 0.25);
        let v = shape.value(c);
        let ins = p.codes[t] >> k & 1 == 1;
        // `clearance` bounds the distance to the boundary from below (the
        // ellipsoid's value is only a first-order distance near its boundary).
        assert!(
            shape.clearance(c) <= tol || (v < 0.0) == ins,
            "tet {t} is {} but the shape's value at its centroid is {v}",
            if ins { "inside" } else { "outside" }
        );
    }
}

/// How far the shape of operation `k` reaches across the tets to the wrong side
/// of their code, measured independently of the refinement's own bounds: the
/// shape's value (a true signed distance for spheres and cylinders) at the
/// points of a barycentric lattice in each tet. Returns the deepest wrong-side
/// distance and its tet.
fn deepest_wrong_side(p: &Partition, k: usize, tool: &Tool) -> (f64, usize) {
    const N: usize = 6;
    let shape = tool.shape().expect("a shape");
    let mut worst = (0.0f64, usize::MAX);
    for t in 0..p.mesh.tets.len() {
        let q = p.mesh.tet_points(t);
        let ins = p.codes[t] >> k & 1 == 1;
        for i in 0..=N {
            for j in 0..=N - i {
                for l in 0..=N - i - j {
                    let w = [i, j, l, N - i - j - l].map(|x| x as f64 / N as f64);
                    let x = [0, 1, 2].map(|a| (0..4).map(|c| w[c] * q[c][a]).sum::<f64>());
                    let v = shape.value(x);
                    let wrong = if ins { v } else { -v };
                    if wrong > worst.0 {
                        worst = (wrong, t);
                    }
                }
            }
        }
    }
    worst
}

/// Every tet lies on the side of its code within `max_deviation`, for spheres
/// and cylinders (thin discs included) placed so that crossings fall close to
/// vertices, where node snapping acts.
#[test]
fn every_tet_within_max_deviation_of_its_side() {
    let m = box_mesh([6, 6, 6], [0.0; 3], [4.0; 3]);
    let tools = [
        sphere([2.0, 2.0, 2.0], 1.34),
        sphere([1.97, 2.05, 2.01], 1.333),
        sphere([2.02, 1.31, 2.66], 0.71),
        Tool::Cylinder {
            a: [0.3, 0.35, 2.0],
            b: [3.7, 3.62, 2.02],
            radius: 0.68,
        },
        // A disc 0.06 thick, about five tolerances at the looser setting.
        Tool::Cylinder {
            a: [2.0, 2.0, 1.32],
            b: [2.01, 2.0, 1.38],
            radius: 1.3,
        },
    ];
    for rel in [1e-2, 3e-3] {
        for t in &tools {
            let p = apply_all(&m, std::slice::from_ref(t), tol(rel), false);
            let st = &p.ops[0].stats;
            assert!(!st.refine.limit_hit, "{t:?}: {:?}", st.refine);
            let d = shape_deviation(&p, t);
            let (depth, tet) = deepest_wrong_side(&p, 0, t);
            assert!(
                depth <= d,
                "{t:?} at max_deviation_rel {rel}: tet {tet} lies {depth:.3e} on the wrong side, \
                 more than max_deviation {d:.3e} ({} snapped, {:?})",
                st.vertices_snapped,
                st.refine
            );
        }
    }
}

#[test]
fn sphere_inside_a_box_within_half_percent_and_converging() {
    let m = box_mesh([16, 16, 16], [0.0; 3], [10.0; 3]);
    let (c, r) = ([5.1, 4.9, 5.05], 3.0);
    let exact = 4.0 / 3.0 * PI * r * r * r;
    let mut errs = Vec::new();
    for rel in [1e-3, 3e-4, 1e-4] {
        let t = sphere(c, r);
        // The raw cut: with the bias correction the error is at rounding level
        // already (see `small_spheres_are_unbiased_at_every_resolution`).
        let raw = Tolerances {
            cancel_volume_bias: false,
            ..tol(rel)
        };
        let p = apply_all(&m, std::slice::from_ref(&t), raw, true);
        let st = &p.ops[0].stats;
        assert!(
            !st.refine.limit_hit && st.refine.unresolved == 0,
            "{:?}",
            st.refine
        );
        let e = rel_err(inside(&p, 0), exact);
        eprintln!(
            "max_deviation_rel {rel:e}: volume error {:.4} %, refine {:?}, tets {}",
            e * 100.0,
            st.refine,
            p.mesh.tets.len()
        );
        sides_agree(
            &p,
            0,
            &t,
            p.tolerances.max_deviation(p.mesh.bounds().diagonal()),
        );
        errs.push(e);
    }
    assert!(
        errs[0] > errs[1] && errs[1] > errs[2],
        "errors do not shrink: {errs:?}"
    );
    // Every point of the cut is within δ of the sphere, so the error is at most
    // area × δ / volume = 3δ/r.
    assert!(errs[0] < 3.0 * 1e-3 * 10.0 * 3f64.sqrt() / r, "{errs:?}");
    assert!(
        errs[1] < 5e-3,
        "error at max_deviation_rel 3e-4: {} ≥ 0.5 %",
        errs[1]
    );
}

#[test]
fn sphere_error_shrinks_with_the_mesh() {
    let (c, r) = ([5.1, 4.9, 5.05], 3.0);
    let exact = 4.0 / 3.0 * PI * r * r * r;
    // A loose tolerance so the mesh resolution, not refinement, sets the error.
    let errs: Vec<f64> = [6, 12, 24]
        .iter()
        .map(|&n| {
            let m = box_mesh([n, n, n], [0.0; 3], [10.0; 3]);
            let p = apply_all(
                &m,
                &[sphere(c, r)],
                Tolerances {
                    max_deviation_rel: 1.0,
                    max_deviation_edge_rel: 1.0,
                    max_deviation_radius_rel: 1.0,
                    // The raw cut, whose inscribed facets converge as h².
                    cancel_volume_bias: false,
                    // Snapping at 5 % of the edge, not the default 10 %, so the
                    // linear cut's own error is what converges.
                    snap_fraction: 0.05,
                    ..Default::default()
                },
                true,
            );
            let e = rel_err(inside(&p, 0), exact);
            eprintln!("{n}³ cubes: volume error {:.4} %", e * 100.0);
            e
        })
        .collect();
    assert!(
        errs[0] > errs[1] && errs[1] > errs[2],
        "errors do not shrink: {errs:?}"
    );
    assert!(errs[2] < 5e-3, "{errs:?}");
}

/// With the default tolerances (deviation relative to the radius, bias
/// cancelled) a sphere of under two edge lengths' radius comes out within 0.2 %
/// at every resolution, far closer than the raw cut of the same mesh.
#[test]
fn small_spheres_are_unbiased_at_every_resolution() {
    let (c, r) = ([5.1, 4.9, 5.05], 3.0);
    let exact = 4.0 / 3.0 * PI * r * r * r;
    for n in [6, 12, 24] {
        let m = box_mesh([n, n, n], [0.0; 3], [10.0; 3]);
        let p = apply_all(&m, &[sphere(c, r)], Tolerances::default(), true);
        let raw = Tolerances {
            cancel_volume_bias: false,
            ..Default::default()
        };
        let q = apply_all(&m, &[sphere(c, r)], raw, false);
        let (e, e_raw) = (rel_err(inside(&p, 0), exact), rel_err(inside(&q, 0), exact));
        let bias = p.ops[0].stats.bias.expect("a sphere cut is corrected");
        eprintln!(
            "{n}³: error {:.4} % (raw {:.4} %), {bias:?}",
            e * 100.0,
            e_raw * 100.0
        );
        assert!(e < 2e-3, "{n}³ cubes: volume error {e}");
        assert!(e < e_raw, "{n}³ cubes: corrected {e} not below raw {e_raw}");
        assert!(bias.offset > 0.0 && bias.gap_volume > 0.0, "{bias:?}");
    }
}

#[test]
fn spheres_at_special_positions() {
    // Unit cubes: every integer point is a vertex.
    let m = box_mesh([8, 8, 8], [0.0; 3], [8.0; 3]);
    let cases: [(&str, [f64; 3], f64); 4] = [
        (
            "tangent to vertices (4,4,1) and (4,4,4)",
            [4.0, 4.0, 2.5],
            1.5,
        ),
        (
            "through the eight corners of a cube",
            [3.5, 3.5, 3.5],
            0.75f64.sqrt(),
        ),
        ("through vertices on the axes", [4.0, 4.0, 4.0], 2.0),
        ("centred on an edge", [4.0, 4.0, 4.5], 2.2),
    ];
    for (what, c, r) in cases {
        let t = sphere(c, r);
        let p = apply_all(&m, std::slice::from_ref(&t), Tolerances::default(), true);
        let st = &p.ops[0].stats;
        assert!(!st.misses_mesh && st.note.is_empty(), "{what}: {}", st.note);
        assert!(
            !st.refine.limit_hit && st.refine.unresolved == 0,
            "{what}: {:?}",
            st.refine
        );
        let exact = 4.0 / 3.0 * PI * r * r * r;
        let e = rel_err(inside(&p, 0), exact);
        eprintln!("{what}: volume error {:.4} %, {:?}", e * 100.0, st.refine);
        // Error bound area × δ / volume = 3δ/r (δ = 1e-3 × diagonal).
        let bound = 3.0 * p.tolerances.max_deviation(p.mesh.bounds().diagonal()) / r;
        assert!(e < bound, "{what}: volume error {e} above 3δ/r = {bound}");
        sides_agree(
            &p,
            0,
            &t,
            p.tolerances.max_deviation(p.mesh.bounds().diagonal()),
        );
    }
}

#[test]
fn sphere_smaller_than_one_tet_is_captured() {
    // Cubes of edge 4; the sphere sits inside one tet, no vertex inside it.
    let m = box_mesh([2, 2, 2], [0.0; 3], [8.0; 3]);
    let (c, r) = ([1.3, 1.1, 0.9], 0.3);
    let t = sphere(c, r);
    let p = apply_all(&m, std::slice::from_ref(&t), tol(1e-4), true);
    let st = &p.ops[0].stats;
    assert!(
        st.refine.tets_flagged >= 1 && st.refine.edges_split > 0,
        "{:?}",
        st.refine
    );
    assert!(
        !st.refine.limit_hit && st.refine.unresolved == 0,
        "{:?}",
        st.refine
    );
    let v = inside(&p, 0);
    let exact = 4.0 / 3.0 * PI * r * r * r;
    eprintln!(
        "small sphere: volume {v} vs {exact} ({:.3} %), {:?}",
        rel_err(v, exact) * 100.0,
        st.refine
    );
    assert!(v > 0.0 && rel_err(v, exact) < 0.02, "{v} vs {exact}");
    sides_agree(
        &p,
        0,
        &t,
        p.tolerances.max_deviation(p.mesh.bounds().diagonal()),
    );
}

/// A small sphere on a cube edge, with no vertex inside: the edge is crossed
/// twice, and refinement splits it between its two crossings (the shared edge
/// table's sorted bucket), putting a vertex at their midpoint inside the sphere.
#[test]
fn edge_crossed_twice_is_split_between_its_crossings() {
    let m = box_mesh([2, 2, 2], [0.0; 3], [8.0; 3]);
    let t = sphere([1.7, 0.0, 0.0], 0.3);
    let p = apply_all(&m, std::slice::from_ref(&t), tol(1e-3), true);
    let st = &p.ops[0].stats;
    eprintln!("{:?}", st.refine);
    assert!(st.refine.split_between_crossings >= 1, "{:?}", st.refine);
    assert!(!st.refine.limit_hit, "{:?}", st.refine);
    // Crossings at x = 1.4 and 2.0 on the edge (0,0,0)–(4,0,0).
    assert!(
        p.mesh
            .positions
            .iter()
            .any(|q| resect::geom::dist(*q, [1.7, 0.0, 0.0]) < 1e-12),
        "no vertex between the crossings"
    );
    let d = p.tolerances.max_deviation(p.mesh.bounds().diagonal());
    let (depth, tet) = deepest_wrong_side(&p, 0, &t);
    assert!(depth <= d, "tet {tet} lies {depth:e} on the wrong side");
    // A quarter of the ball lies in the mesh (the edge is on two boundary faces).
    let exact = PI * 0.3f64.powi(3) / 3.0;
    assert!(
        rel_err(inside(&p, 0), exact) < 0.05,
        "{} vs {exact}",
        inside(&p, 0)
    );
}

#[test]
fn sphere_larger_than_the_mesh_holds_everything() {
    let m = box_mesh([4, 4, 4], [0.0; 3], [4.0; 3]);
    let p = apply_all(
        &m,
        &[sphere([2.0, 2.0, 2.0], 100.0)],
        Tolerances::default(),
        true,
    );
    let st = &p.ops[0].stats;
    assert!(
        st.misses_mesh && st.note.contains("wholly inside"),
        "{}",
        st.note
    );
    assert_eq!(st.tets_split, 0);
    assert_eq!(st.refine.edges_split, 0);
    assert!((inside(&p, 0) - 64.0).abs() < 1e-12);
}

#[test]
fn sphere_outside_the_mesh_misses_with_an_empty_region() {
    let m = box_mesh([4, 4, 4], [0.0; 3], [4.0; 3]);
    let p = apply_all(
        &m,
        &[
            sphere([20.0, 20.0, 20.0], 2.0),
            Tool::parse("cylinder:10,10,10,12,12,12,1").unwrap(),
        ],
        Tolerances::default(),
        true,
    );
    for k in 0..2 {
        let st = &p.ops[k].stats;
        assert!(
            st.misses_mesh && st.note.contains("misses the mesh"),
            "{}",
            st.note
        );
        assert_eq!(st.tets_split, 0);
        assert_eq!(inside(&p, k), 0.0);
    }
    assert_eq!(p.mesh.tets.len(), m.tets.len());
}

#[test]
fn rotated_ellipsoid_volume_matches_analytic() {
    let m = box_mesh([16, 16, 16], [0.0; 3], [10.0; 3]);
    // 40° about (1, 1, 0)/√2.
    let (s, c) = (20f64.to_radians().sin(), 20f64.to_radians().cos());
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let t = Tool::Ellipsoid {
        center: [5.0, 5.1, 4.9],
        radii: [3.5, 2.0, 1.5],
        rotation: [s * h, s * h, 0.0, c],
    };
    let p = apply_all(&m, std::slice::from_ref(&t), Tolerances::default(), true);
    let st = &p.ops[0].stats;
    assert!(
        !st.refine.limit_hit && st.refine.unresolved == 0,
        "{:?}",
        st.refine
    );
    let (ra, rb, rc) = (3.5f64, 2.0f64, 1.5f64);
    let exact = 4.0 / 3.0 * PI * ra * rb * rc;
    let e = rel_err(inside(&p, 0), exact);
    eprintln!(
        "ellipsoid: volume error {:.4} %, {:?}",
        e * 100.0,
        st.refine
    );
    // Bound area × δ / volume, with Thomsen's area approximation (±1.1 %).
    let q = 1.6075;
    let area = 4.0
        * PI
        * (((ra * rb).powf(q) + (ra * rc).powf(q) + (rb * rc).powf(q)) / 3.0).powf(1.0 / q);
    let bound = 1.02 * area * p.tolerances.max_deviation(p.mesh.bounds().diagonal()) / exact;
    assert!(e < bound, "{e} above {bound}");
    sides_agree(
        &p,
        0,
        &t,
        p.tolerances.max_deviation(p.mesh.bounds().diagonal()),
    );
}

#[test]
fn capped_cylinder_volume_matches_analytic() {
    let m = box_mesh([16, 16, 16], [0.0; 3], [10.0; 3]);
    let (a, b, r) = ([3.0, 4.0, 2.0], [7.0, 6.0, 8.0], 1.5);
    let t = Tool::Cylinder { a, b, radius: r };
    let p = apply_all(&m, std::slice::from_ref(&t), Tolerances::default(), true);
    let st = &p.ops[0].stats;
    let len = resect::geom::dist(a, b);
    let exact = PI * r * r * len;
    let e = rel_err(inside(&p, 0), exact);
    eprintln!("cylinder: volume error {:.4} %, {:?}", e * 100.0, st.refine);
    assert!(
        !st.refine.limit_hit && st.refine.unresolved == 0,
        "{:?}",
        st.refine
    );
    let area = 2.0 * PI * r * r + 2.0 * PI * r * len;
    let bound = area * p.tolerances.max_deviation(p.mesh.bounds().diagonal()) / exact;
    assert!(e < bound, "{e} above {bound}");
    sides_agree(
        &p,
        0,
        &t,
        p.tolerances.max_deviation(p.mesh.bounds().diagonal()),
    );
}

#[test]
fn shapes_parse_check_and_describe() {
    assert_eq!(
        Tool::parse("sphere:1,2,3,4").unwrap(),
        sphere([1.0, 2.0, 3.0], 4.0)
    );
    assert_eq!(
        Tool::parse("ellipsoid:0,0,0,1,2,3").unwrap(),
        Tool::Ellipsoid {
            center: [0.0; 3],
            radii: [1.0, 2.0, 3.0],
            rotation: [0.0, 0.0, 0.0, 1.0]
        }
    );
    assert!(Tool::parse("ellipsoid:0,0,0,1,2,3,0,0,1,1").is_ok());
    assert!(Tool::parse("cylinder:0,0,0,0,0,1,0.5").is_ok());
    for bad in [
        "sphere:1,2,3",
        "sphere:1,2,3,0",
        "sphere:1,2,3,-1",
        "sphere:nan,2,3,1",
        "sphere:1,2,3,inf",
        "ellipsoid:0,0,0,1,2",
        "ellipsoid:0,0,0,1,0,3",
        "ellipsoid:0,0,0,1,2,3,0,0,0,0",
        "ellipsoid:0,0,0,1,2,3,0,0,1",
        "cylinder:0,0,0,0,0,0,1",
        "cylinder:0,0,0,0,0,1,0",
        "cylinder:0,0,0,0,0,1",
        "torus:0,0,0,1,2",
    ] {
        let e = Tool::parse(bad).expect_err(bad).to_string();
        assert!(e.len() > 20, "{bad}: {e}");
    }
    assert!(Tool::parse("cylinder:0,0,0,0,0,0,1")
        .unwrap_err()
        .to_string()
        .contains("zero length"));
    assert!(Tool::parse("ellipsoid:0,0,0,1,2,3,0,0,0,0")
        .unwrap_err()
        .to_string()
        .contains("quaternion"));
    assert!(Tool::parse("sphere:1,2,3,-1")
        .unwrap_err()
        .to_string()
        .contains("positive"));
    assert!(sphere([0.0; 3], 2.0).describe().starts_with("sphere"));
    let mut p = Partition::new(
        box_mesh([2, 2, 2], [0.0; 3], [1.0; 3]),
        Tolerances::default(),
    )
    .unwrap();
    assert!(p.apply(&sphere([0.0; 3], f64::NAN)).is_err());
    assert!(p.ops.is_empty());
}

#[test]
fn report_has_refinement_figures() {
    let m = box_mesh([2, 2, 2], [0.0; 3], [8.0; 3]);
    let p = apply_all(
        &m,
        &[sphere([1.3, 1.1, 0.9], 0.3)],
        Tolerances::default(),
        false,
    );
    let r =
        resect::partition::report::build(&p, (m.positions.len(), m.tets.len(), m.volume()), &[]);
    let op = &r["operations"][0];
    assert_eq!(op["tool"]["kind"], "sphere");
    assert!(op["refine"]["edges_split"].as_u64().unwrap() > 0);
    assert!(op["refine"]["rounds"].as_u64().unwrap() > 0);
    assert_eq!(op["note"], "");
}

/// Regression (found by `random_shapes_and_planes_keep_invariants`): a thin
/// cylinder lying on a boundary face of the box refined without end along its
/// rims before refinement followed longest-edge propagation paths and stopped at
/// edges no longer than the tolerance.
#[test]
fn thin_cylinder_on_a_boundary_face_refines_within_limits() {
    let m = box_mesh([4, 4, 4], [0.0; 3], [4.0; 3]);
    let t = Tool::Cylinder {
        a: [0.0, 3.9431933109854955, 0.0],
        b: [2.5239591997309323, 0.5059924142092375, 0.0],
        radius: 0.24474177927318747,
    };
    let p = apply_all(&m, &[t], Tolerances::default(), true);
    let st = &p.ops[0].stats;
    assert!(
        !st.refine.limit_hit && st.refine.edges_rejected == 0,
        "{:?}",
        st.refine
    );
}

/// Regression (same property test): a cylinder capped at a corner of the box
/// after a nearly axis-aligned plane cut.
#[test]
fn cylinder_capped_at_a_corner_after_a_plane_refines_within_limits() {
    let m = box_mesh([4, 4, 4], [0.0; 3], [4.0; 3]);
    let tools = [
        plane(
            [0.0, 0.0, 1.1508320129751164],
            [0.0, 0.023224992656199425, 0.1],
        ),
        Tool::Cylinder {
            a: [0.0, 0.790660312966726, 0.8692984609486887],
            b: [0.0, 0.0, 0.0],
            radius: 0.8086725228408571,
        },
    ];
    let p = apply_all(&m, &tools, tol(1e-2), true);
    let st = &p.ops[1].stats;
    assert!(
        !st.refine.limit_hit && st.refine.edges_rejected == 0,
        "{:?}",
        st.refine
    );
}

#[test]
fn identical_on_one_and_two_threads() {
    let m = box_mesh([12, 12, 12], [0.0; 3], [10.0; 3]);
    let tools = vec![
        sphere([5.1, 4.9, 5.0], 3.0),
        plane([5.0, 5.0, 5.0], [0.3, 0.5, 0.8]),
        Tool::parse("ellipsoid:4,6,5,3,1.5,1,0.2,0.1,0.3,0.9").unwrap(),
        Tool::parse("cylinder:2,2,2,8,7,6,1.2").unwrap(),
        sphere([2.0, 3.0, 2.5], 0.4),
    ];
    let a = run_in_pool(1, || apply_all(&m, &tools, Tolerances::default(), false));
    let b = run_in_pool(2, || apply_all(&m, &tools, Tolerances::default(), false));
    assert!(same_partition(&a, &b));
    check_invariants(&a, &m);
}

fn arb_tool() -> impl Strategy<Value = Tool> {
    let c = || (0.0f64..4.0, 0.0f64..4.0, 0.0f64..4.0);
    prop_oneof![
        (c(), -1.0f64..1.0, -1.0f64..1.0, 0.1f64..1.0)
            .prop_map(|((x, y, z), a, b, n)| plane([x, y, z], [a, b, n])),
        (c(), 0.2f64..3.0, any::<bool>()).prop_map(|((x, y, z), r, lattice)| {
            // Half the spheres are centred on the vertex lattice with lattice radii.
            if lattice {
                sphere([x.round(), y.round(), z.round()], r.round().max(1.0))
            } else {
                sphere([x, y, z], r)
            }
        }),
        (
            c(),
            (0.2f64..2.5, 0.2f64..2.5, 0.2f64..2.5),
            (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.1f64..1.0)
        )
            .prop_map(
                |((x, y, z), (a, b, cc), (qx, qy, qz, qw))| Tool::Ellipsoid {
                    center: [x, y, z],
                    radii: [a, b, cc],
                    rotation: [qx, qy, qz, qw],
                }
            ),
        (c(), c(), 0.2f64..1.5).prop_filter_map(
            "axis of zero length",
            |((ax, ay, az), (bx, by, bz), r)| {
                let t = Tool::Cylinder {
                    a: [ax, ay, az],
                    b: [bx, by, bz],
                    radius: r,
                };
                (resect::geom::dist([ax, ay, az], [bx, by, bz]) > 0.1).then_some(t)
            }
        ),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, .. ProptestConfig::default() })]

    /// Random sequences mixing planes and shapes keep every invariant, and
    /// refinement ends within its limits. (A looser `max_deviation_rel` than the
    /// default keeps the cases fast: the shapes are as large as the mesh, and a
    /// cylinder's rims are refined down to edges of about 3 × max_deviation.)
    #[test]
    fn random_shapes_and_planes_keep_invariants(
        tools in prop::collection::vec(arb_tool(), 1..4),
        rel in prop::sample::select(vec![1e-2, 3e-3]),
    ) {
        let m = box_mesh([4, 4, 4], [0.0; 3], [4.0; 3]);
        // Needles of radius 0.2 in unit tets: a deviation of 2 % of that radius
        // would take more tets than the refinement budget; 10 % keeps the cases
        // within it (the default is measured on the livers).
        let tol = Tolerances { max_deviation_radius_rel: 0.1, ..tol(rel) };
        let mut p = Partition::new(m.clone(), tol).unwrap();
        for t in &tools {
            p.apply(t).unwrap();
            check_invariants(&p, &m);
            // Every tet on its side within δ, sampled independently of the
            // refinement's bounds (spheres and cylinders, whose values are true
            // distances; the ellipsoid's is only first-order near the boundary).
            if matches!(t, Tool::Sphere { .. } | Tool::Cylinder { .. }) {
                let d = shape_deviation(&p, t);
                let (depth, tet) = deepest_wrong_side(&p, p.ops.len() - 1, t);
                prop_assert!(depth <= d, "{t:?}: tet {tet} lies {depth:e} on the wrong side (δ {d:e})");
            }
            prop_assert!(!p.ops.last().unwrap().stats.refine.limit_hit, "{:?}", p.ops.last().unwrap().stats.refine);
        }
    }

    /// The same sequences give bit-identical partitions on one and two threads.
    #[test]
    fn random_sequences_are_deterministic(tools in prop::collection::vec(arb_tool(), 1..3)) {
        let m = box_mesh([4, 4, 4], [0.0; 3], [4.0; 3]);
        let a = run_in_pool(1, || apply_all(&m, &tools, Tolerances::default(), false));
        let b = run_in_pool(2, || apply_all(&m, &tools, Tolerances::default(), false));
        prop_assert!(same_partition(&a, &b));
    }
}
