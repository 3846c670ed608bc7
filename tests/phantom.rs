//! The built-in liver phantom: validity, size, volumes, interfaces, determinism,
//! vessels and element quality.

use resect::geom::KahanSum;
use resect::mesh::adjacency::Adjacency;
use resect::mesh::phantom::{generate, Phantom, PhantomParams, MAT_PARENCHYMA, MAT_TUMOUR};
use resect::mesh::quality::summarize;
use resect::mesh::validate::validate;
use std::collections::HashMap;
use std::sync::OnceLock;

/// Smallest dihedral angle of the tested phantoms, degrees. (A sweep from 7,500
/// to 10M tets stays above 14.6°; below 7,500 tets the lattice spacing reaches
/// the small tumour's radius and single tets dip to about 6.8°.)
const MIN_DIHEDRAL_DEG: f64 = 10.0;
/// Largest dihedral angle of the tested phantoms, degrees (sweep: below 152°).
const MAX_DIHEDRAL_DEG: f64 = 155.0;
/// Accepted organ volume, mL (the implicit encloses 1,500 mL; the mesh is an
/// inscribed polyhedron, 1,478 mL at 5k tets and 1,498 mL at 200k).
const VOLUME_ML: std::ops::RangeInclusive<f64> = 1470.0..=1500.0;

fn phantom(n: usize) -> &'static Phantom {
    static CACHE: [OnceLock<Phantom>; 3] = [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    let slot = match n {
        5_000 => 0,
        50_000 => 1,
        200_000 => 2,
        _ => panic!("no cache slot for {n}"),
    };
    CACHE[slot].get_or_init(|| generate(&PhantomParams { target_tets: n }).expect("phantom"))
}

fn material_volume(p: &Phantom, m: u32) -> f64 {
    let mut s = KahanSum::default();
    for t in 0..p.mesh.tets.len() {
        if p.mesh.materials[t] == m {
            s.add(p.mesh.tet_volume(t));
        }
    }
    let v = s.value();
    assert!((v - p.material_volume(m)).abs() <= 1e-9 * v);
    v
}

fn check(n: usize, tumour_tol: f64) {
    let p = phantom(n);
    let m = &p.mesh;
    let r = validate(m);
    assert!(r.is_valid(), "{n}: {:?}", r.problems);
    let ratio = m.tets.len() as f64 / n as f64;
    assert!((0.85..=1.15).contains(&ratio), "{n}: {} tets", m.tets.len());
    let ml = m.volume() / 1000.0;
    assert!(VOLUME_ML.contains(&ml), "{n}: volume {ml} mL");
    let counts = m.material_counts();
    assert_eq!(counts.len(), 1 + p.tumours.len(), "{counts:?}");
    assert_eq!(counts[0].0, MAT_PARENCHYMA);
    for (i, t) in p.tumours.iter().enumerate() {
        assert_eq!(t.material, MAT_TUMOUR + i as u32);
        let v = material_volume(p, t.material);
        let err = v / t.volume() - 1.0;
        assert!(
            err.abs() < tumour_tol,
            "{n}: tumour {i} volume {v} vs {}",
            t.volume()
        );
    }
    let q = summarize(m, None);
    assert!(
        q.min_dihedral_deg >= MIN_DIHEDRAL_DEG && q.max_dihedral_deg <= MAX_DIHEDRAL_DEG,
        "{n}: dihedral angles {}..{}",
        q.min_dihedral_deg,
        q.max_dihedral_deg
    );
}

#[test]
fn valid_at_5k() {
    check(5_000, 0.5);
}

#[test]
fn valid_at_50k() {
    check(50_000, 0.07);
}

#[test]
fn valid_at_200k() {
    check(200_000, 0.025);
}

/// The boundary of each tumour region (faces between a tumour tet and any other
/// tet or the outside) is closed and consistently oriented: every directed edge
/// is matched by its reverse exactly once.
#[test]
fn tumour_interfaces_are_closed() {
    for n in [5_000, 50_000] {
        let p = phantom(n);
        let m = &p.mesh;
        let (adj, bad) = Adjacency::build(m);
        assert!(bad.is_empty());
        for t in &p.tumours {
            let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
            let mut faces = 0;
            for tet in 0..m.tets.len() {
                if m.materials[tet] != t.material {
                    continue;
                }
                for f in 0..4 {
                    let other = adj.across(tet, f).map(|(u, _)| m.materials[u]);
                    if other == Some(t.material) {
                        continue;
                    }
                    // A tumour touching the organ boundary would be a modelling error.
                    assert_eq!(other, Some(MAT_PARENCHYMA), "{n}: tumour on the boundary");
                    faces += 1;
                    let v = m.face(tet, f);
                    for k in 0..3 {
                        *directed.entry((v[k], v[(k + 1) % 3])).or_default() += 1;
                    }
                }
            }
            assert!(
                faces >= 4,
                "{n}: tumour {} has {faces} interface faces",
                t.material
            );
            for (&(a, b), &c) in &directed {
                assert_eq!(c, 1, "{n}: directed edge {a}-{b} used {c} times");
                assert_eq!(directed.get(&(b, a)), Some(&1), "{n}: edge {a}-{b} open");
            }
        }
    }
}

#[test]
fn deterministic_across_runs_and_thread_counts() {
    let params = PhantomParams {
        target_tets: 50_000,
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| generate(&params).unwrap());
    let b = two.install(|| generate(&params).unwrap());
    let c = &phantom(50_000);
    assert_eq!(a.mesh, b.mesh, "1 vs 2 threads");
    assert_eq!(a.mesh, c.mesh, "repeat run");
    assert_eq!(a.vessels, b.vessels);
    let bits = |p: &Phantom| {
        p.mesh
            .positions
            .iter()
            .flatten()
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn vessels_are_closed_and_outward() {
    let p = phantom(5_000);
    assert!(p.vessels.len() >= 3);
    for (s, c) in p.vessels.iter().zip(&p.vessel_axes) {
        let v = s.volume();
        assert!(
            v > 0.9 * c.volume() && v < c.volume(),
            "{v} vs {}",
            c.volume()
        );
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &s.triangles {
            for k in 0..3 {
                *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &c) in &directed {
            assert_eq!(c, 1);
            assert_eq!(directed.get(&(b, a)), Some(&1));
        }
    }
}

/// The analytic description agrees with the mesh: boundary vertices lie on the
/// organ surface, tumour tets inside their ellipsoid with the interface
/// vertices on it, and the tumours inside the organ.
#[test]
fn analytic_description_matches_mesh() {
    let p = phantom(50_000);
    let m = &p.mesh;
    assert_eq!(p.stats.snapped, 0, "no vertex snapped at 50k");
    let (adj, _) = Adjacency::build(m);
    for id in adj.boundary_faces() {
        for v in m.half_face(id) {
            let d = resect::mesh::phantom::organ_sdf(m.positions[v as usize]);
            assert!(
                d.abs() < 1e-6,
                "boundary vertex {v} is {d} mm off the surface"
            );
        }
    }
    for t in &p.tumours {
        for tet in 0..m.tets.len() {
            if m.materials[tet] != t.material {
                continue;
            }
            for f in 0..4 {
                if adj.across(tet, f).map(|(u, _)| m.materials[u]) == Some(t.material) {
                    continue;
                }
                for v in m.face(tet, f) {
                    let d = t.sdf(m.positions[v as usize]);
                    assert!(d.abs() < 1e-6, "interface vertex {v} is {d} mm off");
                }
            }
        }
    }
    for t in &p.tumours {
        assert!(resect::mesh::phantom::organ_sdf(t.center) < -t.max_radius());
        for tet in 0..m.tets.len() {
            if m.materials[tet] == t.material {
                for q in m.tet_points(tet) {
                    assert!(t.sdf(q) < 1e-6, "tumour vertex outside its ellipsoid");
                }
            }
        }
    }
}
