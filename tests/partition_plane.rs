//! Exact plane partitioning: invariants after every operation, analytic volumes,
//! determinism across thread counts.

mod common;

use common::{check_invariants, run_in_pool, same_partition};
use proptest::prelude::*;
use resect::geom::Tolerances;
use resect::mesh::grid::box_mesh;
use resect::mesh::TetMesh;
use resect::partition::region::{set_volume, RegionSet};
use resect::partition::{Partition, Tool};

fn plane(p: [f64; 3], n: [f64; 3]) -> Tool {
    Tool::Plane {
        point: p,
        normal: n,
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

#[test]
fn box_cut_by_axis_planes_gives_exact_volumes() {
    // 10 × 10 × 10 box of unit cubes; planes through grid vertices and between them.
    let m = box_mesh([10, 10, 10], [0.0; 3], [10.0; 3]);
    let tools = [
        plane([3.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        plane([0.0, 5.5, 0.0], [0.0, -1.0, 0.0]),
        plane([0.0, 0.0, 2.25], [0.0, 0.0, 1.0]),
    ];
    let p = apply_all(
        &m,
        &tools,
        Tolerances {
            snap_fraction: 0.0,
            ..Default::default()
        },
        true,
    );
    // Inside op 0: x < 3 → 300; inside op 1: y > 5.5 → 450; inside op 2: z < 2.25 → 225.
    let v0 = set_volume(&p, &RegionSet::side(0, true));
    let v1 = set_volume(&p, &RegionSet::side(1, true));
    let v2 = set_volume(&p, &RegionSet::side(2, true));
    assert!((v0 - 300.0).abs() < 1e-10, "{v0}");
    assert!((v1 - 450.0).abs() < 1e-10, "{v1}");
    assert!((v2 - 225.0).abs() < 1e-10, "{v2}");
    let corner = RegionSet::parse("111").unwrap();
    let vc = set_volume(&p, &corner);
    assert!((vc - 3.0 * 4.5 * 2.25).abs() < 1e-10, "{vc}");
}

#[test]
fn oblique_plane_volume_matches_analytic_without_snapping() {
    // The plane x + y + z = 7.5 cuts the 10-cube; inside volume is the simplex-like corner.
    let m = box_mesh([8, 8, 8], [0.0; 3], [10.0; 3]);
    let p = apply_all(
        &m,
        &[plane([2.5, 2.5, 2.5], [1.0, 1.0, 1.0])],
        Tolerances {
            snap_fraction: 0.0,
            ..Default::default()
        },
        true,
    );
    let v = set_volume(&p, &RegionSet::side(0, true));
    let exact = 7.5f64.powi(3) / 6.0;
    assert!((v - exact).abs() < 1e-9 * exact, "{v} vs {exact}");
}

#[test]
fn snapping_removes_slivers_and_bounds_deviation() {
    let m = box_mesh([12, 12, 12], [0.0; 3], [12.0; 3]);
    // A plane just off grid vertices produces crossings near vertices.
    let t = plane([6.01, 0.0, 0.0], [1.0, 0.02, 0.0]);
    let no_snap = apply_all(
        &m,
        std::slice::from_ref(&t),
        Tolerances {
            snap_fraction: 0.0,
            ..Default::default()
        },
        true,
    );
    let snap = apply_all(&m, std::slice::from_ref(&t), Tolerances::default(), true);
    let (a, b) = (&no_snap.ops[0].stats, &snap.ops[0].stats);
    assert!(b.vertices_snapped > 0);
    assert!(
        b.degenerate_created < a.degenerate_created.max(1),
        "snap {} vs none {}",
        b.degenerate_created,
        a.degenerate_created
    );
    assert!(b.min_dihedral_created_deg > a.min_dihedral_created_deg);
    // Snapped vertices are within snap_fraction × edge length (≤ √3) of the plane.
    let dv = (set_volume(&snap, &RegionSet::side(0, true))
        - set_volume(&no_snap, &RegionSet::side(0, true)))
    .abs();
    assert!(dv < 0.05 * 3f64.sqrt() * 144.0, "volume moved by {dv}");
}

#[test]
fn ten_plane_sequence_keeps_all_invariants() {
    let m = box_mesh([7, 6, 5], [-1.0, -2.0, -3.0], [6.0, 4.0, 2.0]);
    let tools: Vec<Tool> = (0..12)
        .map(|i| {
            let a = i as f64 * 0.7;
            plane(
                [
                    a.sin() * 2.0 + 2.5,
                    a.cos() * 1.5 + 1.0,
                    (a * 1.3).sin() - 0.5,
                ],
                [a.cos(), (a * 0.5).sin(), 0.3 + (a * 2.0).cos()],
            )
        })
        .collect();
    let p = apply_all(&m, &tools, Tolerances::default(), true);
    assert_eq!(p.ops.len(), 12);
    assert!(p.ops.iter().all(|o| o.stats.repair_rounds <= 16));
}

#[test]
fn plane_missing_the_mesh_adds_an_empty_side() {
    let m = box_mesh([3, 3, 3], [0.0; 3], [1.0; 3]);
    let p = apply_all(
        &m,
        &[plane([5.0, 0.0, 0.0], [1.0, 0.0, 0.0])],
        Tolerances::default(),
        true,
    );
    assert!(p.ops[0].stats.misses_mesh);
    assert_eq!(p.ops[0].stats.tets_split, 0);
    assert!((set_volume(&p, &RegionSet::side(0, true)) - 1.0).abs() < 1e-12);
}

#[test]
fn bad_tools_are_rejected_and_nothing_changes() {
    let m = box_mesh([2, 2, 2], [0.0; 3], [1.0; 3]);
    let mut p = Partition::new(m, Tolerances::default()).unwrap();
    assert!(p.apply(&plane([0.0; 3], [0.0; 3])).is_err());
    assert!(p
        .apply(&plane([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0]))
        .is_err());
    assert!(p.ops.is_empty());
    assert!(Tool::parse("plane:1,2,3").is_err());
    assert!(Tool::parse("plane:1,2,3,0,0,x").is_err());
    assert!(Tool::parse("cube:1,2,3,0,0,1").is_err());
    assert!(Tool::parse("plane:1,2,3,0,0,1").is_ok());
}

#[test]
fn sixty_four_ops_then_a_clear_error() {
    let m = box_mesh([2, 2, 2], [0.0; 3], [1.0; 3]);
    let mut p = Partition::new(m, Tolerances::default()).unwrap();
    for i in 0..64 {
        p.apply(&plane(
            [0.5 + 0.001 * i as f64, 0.5, 0.5],
            [1.0, 0.1 * i as f64, 0.0],
        ))
        .unwrap();
    }
    let e = p
        .apply(&plane([0.5; 3], [0.0, 0.0, 1.0]))
        .map(|_| ())
        .unwrap_err();
    assert_eq!(e, resect::partition::PartitionError::TooManyOps);
    assert!(e.to_string().contains("at most 64"));
}

#[test]
fn identical_on_one_and_two_threads() {
    let m = box_mesh([20, 20, 20], [0.0; 3], [1.0; 3]);
    let tools = vec![
        plane([0.5, 0.5, 0.5], [0.3, 0.5, 0.8]),
        plane([0.25, 0.5, 0.5], [1.0, 0.0, 0.0]),
        plane([0.4, 0.6, 0.3], [-0.2, 1.0, 0.1]),
    ];
    let a = run_in_pool(1, || apply_all(&m, &tools, Tolerances::default(), false));
    let b = run_in_pool(2, || apply_all(&m, &tools, Tolerances::default(), false));
    assert!(same_partition(&a, &b));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// Random planes, many through grid vertices, edges and faces (coordinates on a
    /// half-unit lattice and axis-aligned or diagonal normals).
    #[test]
    fn random_planes_keep_invariants(
        planes in prop::collection::vec(
            (0i32..=8, 0i32..=8, 0i32..=8, -2i32..=2, -2i32..=2, -2i32..=2, any::<bool>()),
            1..5),
        snap in prop::sample::select(vec![0.0, 0.05, 0.2]),
    ) {
        let m = box_mesh([4, 4, 4], [0.0; 3], [4.0; 3]);
        let mut p = Partition::new(m.clone(), Tolerances { snap_fraction: snap, ..Default::default() }).unwrap();
        for (x, y, z, a, b, c, jitter) in planes {
            if a == 0 && b == 0 && c == 0 {
                continue;
            }
            let j = if jitter { 0.137 } else { 0.0 };
            let t = plane([x as f64 * 0.5 + j, y as f64 * 0.5, z as f64 * 0.5], [a as f64, b as f64 + j, c as f64]);
            p.apply(&t).unwrap();
            check_invariants(&p, &m);
        }
    }
}

#[test]
fn per_region_interfaces_are_each_closed() {
    let m = box_mesh([6, 6, 6], [0.0; 3], [6.0; 3]);
    let p = apply_all(
        &m,
        &[
            plane([3.1, 0.0, 0.0], [1.0, 0.2, 0.0]),
            plane([0.0, 2.9, 0.0], [0.1, 1.0, 0.3]),
        ],
        Tolerances::default(),
        true,
    );
    let all = resect::partition::interface::extract(&p, |c| Some(c as u32));
    let mut codes: Vec<u32> = all.region.clone();
    codes.sort_unstable();
    codes.dedup();
    assert_eq!(codes.len(), 4);
    for c in codes {
        let tris: Vec<[u32; 3]> = all
            .triangles
            .iter()
            .zip(&all.region)
            .filter(|(_, r)| **r == c)
            .map(|(t, _)| *t)
            .collect();
        assert!(
            resect::partition::interface::is_closed(&tris),
            "region {c} not closed"
        );
    }
    // Hidden regions contribute nothing.
    let inside = RegionSet::side(0, true);
    let some =
        resect::partition::interface::extract(&p, |c| inside.contains(c).then_some(c as u32));
    assert!(some.region.iter().all(|c| c & 1 == 1));
    assert!(some.triangles.len() < all.triangles.len());
}
