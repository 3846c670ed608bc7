//! Plane partitioning of the real CT-derived liver sample and of the phantom:
//! every invariant after every operation, determinism across thread counts.

mod common;

use common::{check_invariants, same_partition, sample_liver};
use proptest::prelude::*;
use resect::geom::Tolerances;
use resect::mesh::{phantom, TetMesh};
use resect::partition::{Partition, Tool};

fn plane_through(m: &TetMesh, f: [f64; 3], n: [f64; 3]) -> Tool {
    let b = m.bounds();
    let p = [0, 1, 2].map(|k| b.min[k] + f[k] * (b.max[k] - b.min[k]));
    Tool::Plane {
        point: p,
        normal: n,
    }
}

#[test]
fn liver_sequence_of_planes() {
    let m = sample_liver();
    let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
    let planes = [
        ([0.5, 0.5, 0.5], [1.0, 0.0, 0.0]),
        ([0.3, 0.6, 0.4], [0.3, 1.0, -0.2]),
        ([0.6, 0.4, 0.7], [-0.5, 0.2, 1.0]),
        ([0.45, 0.45, 0.45], [1.0, 1.0, 1.0]),
        ([0.7, 0.3, 0.5], [0.0, -1.0, 0.1]),
    ];
    let mut shares = Vec::new();
    for (f, n) in planes {
        let st = p.apply(&plane_through(&m, f, n)).unwrap().clone();
        assert!(st.tets_split > 0);
        // Better than the paper's 4–7.1 % degenerate among created tets, counting
        // what the cut created (children of the mesh's own slivers are apart).
        eprintln!(
            "split {} share {:.4} new {:.4} degenerate parents {}",
            st.tets_split, st.degenerate_share, st.degenerate_share_new, st.degenerate_parents
        );
        assert!(
            st.degenerate_share_new < 0.05,
            "degenerate share {}",
            st.degenerate_share_new
        );
        shares.push(st.degenerate_share_new);
        check_invariants(&p, &m);
    }
    let mean = shares.iter().sum::<f64>() / shares.len() as f64;
    assert!(mean < 0.025, "mean degenerate share {mean}");
}

#[test]
fn liver_planes_are_deterministic_across_threads() {
    let m = sample_liver();
    let tools = [
        plane_through(&m, [0.5, 0.5, 0.5], [1.0, 0.31, 0.17]),
        plane_through(&m, [0.4, 0.5, 0.6], [0.0, 0.2, 1.0]),
    ];
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
                for t in &tools {
                    p.apply(t).unwrap();
                }
                p
            })
    };
    let a = run(1);
    let b = run(2);
    assert!(same_partition(&a, &b));
    check_invariants(&b, &m);
}

#[test]
fn phantom_planes_keep_invariants_and_materials() {
    let ph = phantom::generate(&phantom::PhantomParams {
        target_tets: 20_000,
    })
    .unwrap();
    let m = ph.mesh.clone();
    let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
    let t = &ph.tumours[0];
    // A plane through the first tumour's centre: the tumour material is split too.
    p.apply(&Tool::Plane {
        point: t.center,
        normal: [1.0, 0.2, 0.1],
    })
    .unwrap();
    check_invariants(&p, &m);
    let stats = resect::partition::region::region_stats(&p);
    let tumour_regions = stats
        .iter()
        .filter(|r| r.materials.contains_key(&t.material))
        .count();
    assert_eq!(tumour_regions, 2, "both sides hold part of the tumour");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, .. ProptestConfig::default() })]
    #[test]
    fn liver_random_planes(
        planes in prop::collection::vec(((0.2f64..0.8, 0.2f64..0.8, 0.2f64..0.8), (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)), 1..3)
    ) {
        let m = sample_liver();
        let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
        for ((x, y, z), (a, b, c)) in planes {
            if a * a + b * b + c * c < 1e-3 {
                continue;
            }
            p.apply(&plane_through(&m, [x, y, z], [a, b, c])).unwrap();
            check_invariants(&p, &m);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, .. ProptestConfig::default() })]
    #[test]
    fn phantom_random_plane_sequences(
        planes in prop::collection::vec(((0.15f64..0.85, 0.15f64..0.85, 0.15f64..0.85), (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)), 1..4)
    ) {
        let m = phantom::generate(&phantom::PhantomParams { target_tets: 8_000 }).unwrap().mesh;
        let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
        for ((x, y, z), (a, b, c)) in planes {
            if a * a + b * b + c * c < 1e-3 {
                continue;
            }
            p.apply(&plane_through(&m, [x, y, z], [a, b, c])).unwrap();
            check_invariants(&p, &m);
        }
    }
}

#[test]
fn liver_fixed_pseudo_random_planes_keep_invariants() {
    let m = sample_liver();
    let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
    // A fixed pseudo-random sequence (the proptest above covers shrinking).
    let mut s = 0x2545f4914f6cdd1du64;
    let mut r = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..3 {
        let f = [0.25 + 0.5 * r(), 0.25 + 0.5 * r(), 0.25 + 0.5 * r()];
        let n = [r() - 0.5, r() - 0.5, r() - 0.5];
        p.apply(&plane_through(&m, f, n)).unwrap();
        check_invariants(&p, &m);
    }
}
