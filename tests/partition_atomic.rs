//! Every operation is all or nothing: a failure after any step leaves the
//! partition bit-identical (its state hash, caches included), and the partition
//! then takes the same operation exactly as if nothing had happened.

use resect::geom::surface::TriSurface;
use resect::geom::Tolerances;
use resect::mesh::phantom::{generate, PhantomParams};
use resect::partition::tool::{GridTool, Placement, SurfaceTool};
use resect::partition::{Partition, PartitionError, Step, Tool};

fn prefix() -> Partition {
    let ph = generate(&PhantomParams { target_tets: 8000 }).unwrap();
    let mut p = Partition::new(ph.mesh, Tolerances::default()).unwrap();
    let b = p.mesh.bounds();
    let c = b.center();
    p.apply(&Tool::Plane {
        point: c,
        normal: [1.0, 0.3, 0.2],
    })
    .unwrap();
    p
}

/// One tool of each kind through the middle of the phantom; the sphere is small
/// so that refinement splits edges before the cut.
fn tools(p: &Partition) -> Vec<Tool> {
    let c = p.mesh.bounds().center();
    let off = |d: [f64; 3]| [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
    vec![
        Tool::Plane {
            point: off([0.0, 5.0, 0.0]),
            normal: [0.1, 1.0, 0.4],
        },
        Tool::Sphere {
            center: off([3.1, -2.2, 1.7]),
            radius: 4.0,
        },
        Tool::Ellipsoid {
            center: off([-6.0, 4.0, 2.0]),
            radii: [15.0, 9.0, 6.0],
            rotation: [0.2, 0.1, 0.3, 0.9],
        },
        Tool::Cylinder {
            a: off([-20.0, 0.0, -5.0]),
            b: off([20.0, 8.0, 5.0]),
            radius: 7.0,
        },
        // A closed surface and a bent grid (refinement, then the cut).
        Tool::Surface(SurfaceTool::new(
            "ball".into(),
            Placement::IDENTITY,
            TriSurface::geodesic_sphere(off([2.0, 1.0, -3.0]), 6.0, 6),
        )),
        {
            let g = GridTool::flat(off([0.0; 3]), [0.3, -0.2, 1.0], 30.0, 30.0, 10);
            Tool::Grid(g.dragged(44, [0.0, 0.0, 4.0], 9.0))
        },
    ]
}

#[test]
fn a_failure_after_any_step_leaves_the_partition_bit_identical() {
    let base = prefix();
    let h0 = base.state_hash();
    for tool in tools(&base) {
        let mut fresh = base.clone();
        let st = fresh.apply(&tool).unwrap().clone();
        let expect = fresh.state_hash();
        assert_ne!(expect, h0, "{tool:?} changes the partition");
        let is_plane = matches!(tool, Tool::Plane { .. });
        if matches!(tool, Tool::Sphere { .. }) {
            assert!(st.refine.edges_split > 0, "the small sphere refines first");
        }
        for step in Step::ALL {
            let mut p = base.clone();
            let r = p.apply_with_fault(&tool, Some(step)).cloned();
            if is_plane && step == Step::Refine {
                // A plane has no refinement step: the operation goes through.
                assert!(r.is_ok(), "{tool:?}");
                assert_eq!(p.state_hash(), expect);
                continue;
            }
            assert_eq!(
                r.unwrap_err(),
                PartitionError::Injected { step },
                "{tool:?} after {step:?}"
            );
            assert_eq!(p.state_hash(), h0, "{tool:?} after {step:?}: state changed");
            assert_eq!(p.ops.len(), 1);
            p.sanity_check().unwrap();
            // The same operation again, now without the fault: as on a fresh copy.
            p.apply(&tool).unwrap();
            assert_eq!(
                p.state_hash(),
                expect,
                "{tool:?} after {step:?}: retry differs"
            );
        }
    }
}

#[test]
fn refused_operations_leave_the_partition_bit_identical() {
    let mut p = prefix();
    let h0 = p.state_hash();
    let bad = Tool::Sphere {
        center: [0.0, f64::NAN, 0.0],
        radius: 1.0,
    };
    assert!(matches!(p.apply(&bad), Err(PartitionError::BadTool { .. })));
    assert_eq!(p.state_hash(), h0);
}
