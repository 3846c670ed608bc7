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
        .flat_map(|&id| m.face((id / 4) as usize, (id % 4) as usize))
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
    let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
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
    // Three phantom resolutions: the error shrinks and is within 0.5 % at 280k.
    let mut errs = Vec::new();
    for n in [20_000, 80_000, 280_000] {
        let ph = phantom::generate(&phantom::PhantomParams { target_tets: n }).unwrap();
        let t = &ph.tumours[0];
        errs.push(sphere_error(&ph.mesh, t.center, 30.0));
    }
    eprintln!("phantom sphere errors: {errs:?}");
    assert!(errs[2] < 5e-3, "{errs:?}");
    assert!(
        errs[0] > errs[1] && errs[1] > errs[2],
        "errors do not shrink: {errs:?}"
    );
}
