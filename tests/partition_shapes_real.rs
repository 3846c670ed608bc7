//! Spheres inside the phantom and the real liver: inside volume against 4/3·π·r³.

mod common;

use common::{check_invariants, sample_liver};
use resect::geom::Tolerances;
use resect::mesh::{phantom, TetMesh};
use resect::partition::region::{set_volume, RegionSet};
use resect::partition::{Partition, Tool};
use std::f64::consts::PI;

/// A point deep inside the mesh: the sampled tet centroid farthest from the boundary.
fn deep_point(m: &TetMesh) -> ([f64; 3], f64) {
    let (adj, _) = resect::mesh::Adjacency::build(m);
    let mut bv: Vec<u32> = adj
        .boundary_faces()
        .iter()
        .flat_map(|&id| m.half_face(id))
        .collect();
    bv.sort_unstable();
    bv.dedup();
    let step = (m.tets.len() / 2000).max(1);
    (0..m.tets.len())
        .step_by(step)
        .map(|t| {
            let p = m.tet_points(t);
            let c = [0, 1, 2].map(|k| (p[0][k] + p[1][k] + p[2][k] + p[3][k]) / 4.0);
            let d = bv
                .iter()
                .map(|&v| resect::geom::dist(c, m.positions[v as usize]))
                .fold(f64::INFINITY, f64::min);
            (c, d)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("mesh has tets")
}

fn sphere_error(m: &TetMesh, c: [f64; 3], r: f64) -> f64 {
    sphere_error_with(m, c, r, Tolerances::default())
}

/// The raw cut: deviation relative to the organ only, no bias correction.
fn raw() -> Tolerances {
    Tolerances {
        max_deviation_radius_rel: 1.0,
        cancel_volume_bias: false,
        ..Default::default()
    }
}

fn sphere_error_with(m: &TetMesh, c: [f64; 3], r: f64, tol: Tolerances) -> f64 {
    let mut p = Partition::new(m.clone(), tol).unwrap();
    p.apply(&Tool::Sphere {
        center: c,
        radius: r,
    })
    .unwrap();
    check_invariants(&p, m);
    let v = set_volume(&p, &RegionSet::side(0, true));
    let exact = 4.0 / 3.0 * PI * r * r * r;
    (v - exact).abs() / exact
}

#[test]
fn sphere_in_the_liver_within_its_deviation_tolerance() {
    let m = sample_liver();
    let (c, depth) = deep_point(&m);
    let r = (depth * 0.8).min(30.0);
    assert!(
        r > 15.0,
        "the liver should hold a sphere of radius > 15 mm, depth {depth}"
    );
    let e = sphere_error(&m, c, r);
    // The cut surface stays within `max_deviation` of the sphere, so the inside
    // volume is off by at most its area times that: a relative 3·dev/r. (On the
    // 280k-tet liver the error was below 0.5 %; this 50k mesh has 8 mm edges.)
    let dev = Tolerances::default().max_deviation(m.bounds().diagonal());
    let bound = 3.0 * dev / r;
    assert!(
        e < bound,
        "sphere r={r} at {c:?}: volume error {e}, bound {bound} (deviation {dev} mm)"
    );
}

#[test]
fn sphere_around_the_phantom_tumour_converges() {
    // Three phantom resolutions: the raw cut's error shrinks and is within
    // 0.5 % at 280k; with the defaults every resolution is within 0.2 %.
    let mut errs = Vec::new();
    for n in [20_000, 80_000, 280_000] {
        let ph = phantom::generate(&phantom::PhantomParams { target_tets: n }).unwrap();
        let t = &ph.tumours[0];
        let e = sphere_error(&ph.mesh, t.center, 30.0);
        assert!(e < 2e-3, "{n} tets: error {e} with the defaults");
        errs.push(sphere_error_with(&ph.mesh, t.center, 30.0, raw()));
    }
    eprintln!("phantom sphere errors of the raw cut: {errs:?}");
    assert!(errs[2] < 5e-3, "{errs:?}");
    assert!(
        errs[0] > errs[1] && errs[1] > errs[2],
        "errors do not shrink: {errs:?}"
    );
}

/// Whether a ball of radius `reach` around `c` lies inside the mesh: the nearest
/// boundary vertex is farther than `reach` plus the longest boundary edge.
fn holds(m: &TetMesh, c: [f64; 3], reach: f64) -> bool {
    let (adj, _) = resect::mesh::Adjacency::build(m);
    let faces: Vec<[u32; 3]> = adj
        .boundary_faces()
        .iter()
        .map(|&id| m.half_face(id))
        .collect();
    let pos = |v: u32| m.positions[v as usize];
    let edge = faces
        .iter()
        .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
        .map(|(a, b)| resect::geom::dist(pos(a), pos(b)))
        .fold(0.0, f64::max);
    faces
        .iter()
        .flatten()
        .all(|&v| resect::geom::dist(pos(v), c) > reach + edge)
}

/// The targets on the repository's real liver (50k tets, edges up to
/// about 8 mm), at three points inside it: spheres within 0.2 % for r ≥ 10 mm,
/// 0.5 % for r = 5 mm and 2 % for r = 1.5 mm; an ellipsoid and a capped cylinder
/// within 0.5 %. Each cut keeps every invariant.
#[test]
fn shapes_inside_the_liver_are_measured_right_at_tumour_scale() {
    let m = sample_liver();
    let points = [[115.0, -8.0, 15.0], [100.0, -31.0, 4.0], [88.0, 40.0, 54.0]];
    let mut cases: Vec<(Tool, f64, f64)> = Vec::new();
    for (r, bound) in [(20.0, 2e-3), (10.0, 2e-3), (5.0, 5e-3), (1.5, 2e-2)] {
        for c in points.iter().filter(|&&c| holds(&m, c, r)) {
            cases.push((
                Tool::Sphere {
                    center: *c,
                    radius: r,
                },
                4.0 / 3.0 * PI * r * r * r,
                bound,
            ));
        }
    }
    assert!(
        cases.len() >= 9,
        "the liver holds the spheres: {} cases",
        cases.len()
    );
    let c = points[0];
    assert!(holds(&m, c, 30.0));
    cases.push((
        Tool::Ellipsoid {
            center: c,
            radii: [30.0, 20.0, 12.0],
            rotation: [0.2, 0.3, 0.1, 0.93],
        },
        4.0 / 3.0 * PI * 30.0 * 20.0 * 12.0,
        5e-3,
    ));
    let axis = [7.2, 9.0, 9.6]; // half of a 30 mm axis
    cases.push((
        Tool::Cylinder {
            a: [c[0] - axis[0], c[1] - axis[1], c[2] - axis[2]],
            b: [c[0] + axis[0], c[1] + axis[1], c[2] + axis[2]],
            radius: 8.0,
        },
        PI * 64.0 * 30.0,
        5e-3,
    ));
    for (tool, exact, bound) in cases {
        let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
        p.apply(&tool).unwrap();
        check_invariants(&p, &m);
        let v = set_volume(&p, &RegionSet::side(0, true));
        let e = (v - exact).abs() / exact;
        eprintln!("{}: error {:.4} %", tool.cli_string(), 100.0 * e);
        assert!(
            e <= bound,
            "{}: volume error {e}, allowed {bound}",
            tool.cli_string()
        );
    }
}
