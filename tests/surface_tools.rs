//! Surface and grid tools: closed surfaces cut their enclosed volume, a flat grid
//! cuts as its plane, open grids extend beyond their rim along their rim's planes,
//! and every cut keeps the invariants.

mod common;

use common::{check_invariants, sample_liver};
use resect::geom::surface::TriSurface;
use resect::geom::Tolerances;
use resect::partition::region::{set_volume, RegionSet};
use resect::partition::tool::{GridTool, Placement, SurfaceTool};
use resect::partition::{Partition, Tool};

fn surface_tool(name: &str, s: TriSurface) -> Tool {
    Tool::Surface(SurfaceTool::new(name.into(), Placement::IDENTITY, s))
}

fn inside_volume(p: &Partition, k: usize) -> f64 {
    set_volume(p, &RegionSet::side(k, true))
}

#[test]
fn a_closed_surface_inside_the_liver_cuts_its_enclosed_volume() {
    let m = sample_liver();
    for (c, r, f) in [
        ([115.0, -8.0, 15.0], 30.0, 10),
        ([115.0, -8.0, 15.0], 10.0, 6),
    ] {
        let s = TriSurface::geodesic_sphere(c, r, f);
        let want = s.volume();
        let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
        let st = p.apply(&surface_tool("ball", s)).unwrap().clone();
        check_invariants(&p, &m);
        let got = inside_volume(&p, 0);
        let err = (got - want) / want;
        eprintln!(
            "r {r}: {got:.1} vs {want:.1} ({:+.3} %), refine {:?}, bias {:?}, surface {:?}",
            err * 100.0,
            st.refine,
            st.bias,
            st.surface
        );
        assert!(err.abs() < 3e-3, "r {r}: {got} vs {want} ({err:e})");
    }
}

#[test]
fn a_flat_grid_cuts_as_its_plane() {
    let m = sample_liver();
    let c = m.bounds().center();
    let n = [0.3, 1.0, -0.2];
    let mut a = Partition::new(m.clone(), Tolerances::default()).unwrap();
    let area = a
        .apply(&Tool::Plane {
            point: c,
            normal: n,
        })
        .unwrap()
        .cut_area;
    // Snapping puts vertices within half the deviation on the grid, where the
    // plane takes any within a tenth of the edge: the volumes differ by less
    // than the cut's area times the deviation.
    let dev = Tolerances::default().max_deviation(m.bounds().diagonal());
    // Wider than the liver, and a small one whose rim lies inside it: both
    // extend as the plane.
    for size in [600.0, 40.0] {
        let mut b = Partition::new(m.clone(), Tolerances::default()).unwrap();
        let g = GridTool::flat(c, n, size, size, 16);
        b.apply(&Tool::Grid(g)).unwrap();
        check_invariants(&b, &m);
        let (va, vb) = (inside_volume(&a, 0), inside_volume(&b, 0));
        eprintln!(
            "grid {size}: plane {va:.1} grid {vb:.1}, bound {:.1}",
            area * dev
        );
        assert!(
            (va - vb).abs() < area * dev,
            "grid {size}: {vb} vs the plane's {va}"
        );
    }
}
