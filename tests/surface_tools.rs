//! Surface and grid tools: closed surfaces cut their enclosed volume, a flat grid
//! cuts as its plane, open grids extend beyond their rim along their rim's planes,
//! and every cut keeps the invariants.

mod common;

use common::{check_invariants, sample_liver};
use proptest::prelude::*;
use resect::geom::surface::TriSurface;
use resect::geom::Tolerances;
use resect::mesh::grid::box_mesh;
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

/// The liver's own Couinaud segment surfaces, in the sample's order.
fn segments() -> Vec<(&'static str, TriSurface)> {
    ["I", "II", "III", "IVa", "IVb", "V", "VI", "VII", "VIII"]
        .into_iter()
        .map(|n| {
            let f = common::sample_dir().join(format!("segments/segment_{n}.ply"));
            (n, resect::mesh::io::read_surface(&f).unwrap())
        })
        .collect()
}

/// Winding numbers of the segments, and the independent estimate of a part of
/// the liver (see `inside_volume_estimate`: whole tets where no segment
/// crosses, 32 uniform samples with their binomial error elsewhere).
struct Reference {
    winding: Vec<resect::geom::winding::Winding>,
}

impl Reference {
    fn new(segs: &[(&str, TriSurface)]) -> Reference {
        Reference {
            winding: segs
                .iter()
                .map(|(_, s)| resect::geom::winding::Winding::new(s))
                .collect(),
        }
    }

    /// The segments holding `x`, one bit each.
    fn mask(&self, x: [f64; 3]) -> u32 {
        self.winding
            .iter()
            .enumerate()
            .filter(|(_, w)| w.at(x) > 0.5)
            .fold(0, |m, (k, _)| m | 1 << k)
    }

    fn estimate(
        &self,
        m: &resect::mesh::TetMesh,
        inside: impl Fn(u32) -> bool + Sync,
    ) -> (f64, f64) {
        let crossed = |b: &resect::geom::Aabb| self.winding.iter().any(|w| w.touches(b));
        resect::geom::winding::inside_volume_estimate(
            &m.positions,
            &m.tets,
            &|x| inside(self.mask(x)),
            &crossed,
            32,
        )
    }
}

#[test]
fn segments_vii_and_i_cut_the_part_of_them_inside_the_liver() {
    let m = sample_liver();
    let segs = segments();
    let reference = Reference::new(&segs);
    for (name, limit) in [("VII", 5e-3), ("I", 1e-2)] {
        let k = segs.iter().position(|s| s.0 == name).unwrap();
        let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
        let st = p
            .apply(&surface_tool(name, segs[k].1.clone()))
            .unwrap()
            .clone();
        check_invariants(&p, &m);
        let got = inside_volume(&p, 0);
        let (want, se) = reference.estimate(&m, |mask| mask >> k & 1 == 1);
        let err = (got - want) / want;
        eprintln!(
            "segment {name}: cut {:.2} mL, estimate {:.2} ± {:.2} mL ({:+.3} %), stated {:.1} mL; {} tets split, {} refine rounds",
            got / 1e3,
            want / 1e3,
            se / 1e3,
            err * 100.0,
            segs[k].1.volume() / 1e3,
            st.tets_split,
            st.refine.rounds
        );
        assert!(se < 0.2 * limit * want, "the estimate is too rough: ± {se}");
        assert!(err.abs() < limit, "segment {name}: {got} vs {want} ± {se}");
    }
}

#[test]
fn nine_segments_one_after_another_cover_and_overlap_as_estimated() {
    let m = sample_liver();
    let segs = segments();
    let reference = Reference::new(&segs);
    let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
    for (name, s) in &segs {
        p.apply(&surface_tool(name, s.clone())).unwrap();
    }
    check_invariants(&p, &m);
    let whole = p.original_volume;
    let covered = resect::partition::region::volume_where(&p, |c| c != 0);
    let overlap = resect::partition::region::volume_where(&p, |c| c.count_ones() >= 2);
    let (cov_est, cov_se) = reference.estimate(&m, |mask| mask != 0);
    let (ovl_est, ovl_se) = reference.estimate(&m, |mask| mask.count_ones() >= 2);
    eprintln!(
        "nine segments cover {:.3} % of the liver (estimate {:.3} ± {:.3} %), overlap {:.3} % (estimate {:.3} ± {:.3} %); {} tets",
        100.0 * covered / whole,
        100.0 * cov_est / whole,
        100.0 * cov_se / whole,
        100.0 * overlap / whole,
        100.0 * ovl_est / whole,
        100.0 * ovl_se / whole,
        p.mesh.tets.len()
    );
    assert!(
        covered < 0.999 * whole && overlap > 1e-4 * whole,
        "gaps and overlaps are not zero"
    );
    assert!(
        (covered - cov_est).abs() < 3e-3 * whole,
        "coverage {covered} vs {cov_est} ± {cov_se}"
    );
    assert!(
        (overlap - ovl_est).abs() < 3e-3 * whole,
        "overlap {overlap} vs {ovl_est} ± {ovl_se}"
    );
}

/// The ball's triangles whose centroid lies above `z`: an open cup.
fn cup(c: [f64; 3], r: f64, z: f64) -> TriSurface {
    let ball = TriSurface::geodesic_sphere(c, r, 10);
    let keep: Vec<[u32; 3]> = ball
        .triangles
        .iter()
        .copied()
        .filter(|t| {
            t.iter()
                .map(|&v| ball.positions[v as usize][2])
                .sum::<f64>()
                / 3.0
                > z
        })
        .collect();
    let mut s = TriSurface {
        positions: ball.positions,
        triangles: keep,
    };
    s.positions.shrink_to_fit();
    s
}

#[test]
fn an_open_cup_with_its_rim_outside_cuts_what_it_holds() {
    // The liver is cut flat at the bottom (z ≈ −85.6): a ball centred there
    // holds liver above and nothing below, so the ball with its bottom cap
    // removed (the rim at z = −100, outside the liver) must hold the same.
    let m = sample_liver();
    let (c, r) = ([133.0, 2.0, -85.0], 25.0);
    let mut closed = Partition::new(m.clone(), Tolerances::default()).unwrap();
    closed
        .apply(&surface_tool("ball", TriSurface::geodesic_sphere(c, r, 10)))
        .unwrap();
    let want = inside_volume(&closed, 0);
    assert!(want > 10_000.0, "the ball holds liver: {want}");
    let mut open = Partition::new(m.clone(), Tolerances::default()).unwrap();
    let st = open
        .apply(&surface_tool("cup", cup(c, r, -100.0)))
        .unwrap()
        .clone();
    check_invariants(&open, &m);
    let s = st.surface.expect("a surface cut reports its surface");
    assert!(
        !s.closed && s.warnings.iter().any(|w| w.contains("open surface")),
        "{s:?}"
    );
    let got = inside_volume(&open, 0);
    eprintln!("cup {got:.1} vs ball {want:.1}");
    assert!((got - want).abs() < 1e-3 * want, "cup {got} vs ball {want}");
}

#[test]
fn a_holed_flat_grid_cuts_as_the_whole_grid() {
    let m = sample_liver();
    let c = m.bounds().center();
    let g = GridTool::flat(c, [0.2, -0.4, 1.0], 500.0, 500.0, 24);
    let whole = g.surface();
    // A hole of 4×4 cells in the middle, and a slit.
    let holed = TriSurface {
        positions: whole.positions.clone(),
        triangles: whole
            .triangles
            .iter()
            .enumerate()
            .filter(|(k, _)| {
                let cell = k / 2;
                let (i, j) = (cell / 23, cell % 23);
                let hole = (9..13).contains(&i) && (9..13).contains(&j);
                let slit = i == 5 && j < 15;
                !(hole || slit)
            })
            .map(|(_, t)| *t)
            .collect(),
    };
    let mut a = Partition::new(m.clone(), Tolerances::default()).unwrap();
    let area = a.apply(&Tool::Grid(g)).unwrap().cut_area;
    let mut b = Partition::new(m.clone(), Tolerances::default()).unwrap();
    b.apply(&surface_tool("holed", holed)).unwrap();
    check_invariants(&b, &m);
    let dev = Tolerances::default().max_deviation(m.bounds().diagonal());
    let (va, vb) = (inside_volume(&a, 0), inside_volume(&b, 0));
    assert!((va - vb).abs() < area * dev, "holed {vb} vs whole {va}");
}

#[test]
fn a_bent_grid_with_its_rim_inside_keeps_every_invariant() {
    let m = sample_liver();
    let c = m.bounds().center();
    let g = GridTool::flat(c, [1.0, 0.3, 0.1], 80.0, 60.0, 12);
    let (k, _) = g.nearest_point(c);
    let bent = g.dragged(k, [-15.0, 0.0, 0.0], 25.0);
    assert!(!bent.is_flat());
    let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
    let flat_in = {
        let mut q = p.clone();
        q.apply(&Tool::Grid(g)).unwrap();
        inside_volume(&q, 0)
    };
    p.apply(&Tool::Grid(bent.clone())).unwrap();
    check_invariants(&p, &m);
    // Pushing the middle against the normal takes tissue out of the inside.
    let bent_in = inside_volume(&p, 0);
    assert!(
        bent_in < flat_in && bent_in > 0.9 * flat_in,
        "{bent_in} vs flat {flat_in}"
    );
    // Saved as OBJ and read back as a surface, the bent grid cuts the same.
    let dir = std::env::temp_dir().join(format!("resect-grid-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj = dir.join("bent.obj");
    bent.write_obj(&obj).unwrap();
    let t = Tool::parse(&format!("surface:{}", obj.display())).unwrap();
    let mut q = Partition::new(m.clone(), Tolerances::default()).unwrap();
    q.apply(&t).unwrap();
    assert!(
        q.mesh.positions == p.mesh.positions && q.mesh.tets == p.mesh.tets && q.codes == p.codes,
        "the OBJ cuts bit-identically"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_tool_that_misses_the_mesh_adds_an_empty_region() {
    let m = box_mesh([4, 4, 4], [0.0; 3], [10.0; 3]);
    for tool in [
        surface_tool(
            "far",
            TriSurface::geodesic_sphere([50.0, 50.0, 50.0], 5.0, 4),
        ),
        Tool::Grid(GridTool::flat(
            [50.0, 5.0, 5.0],
            [1.0, 0.0, 0.0],
            20.0,
            20.0,
            8,
        )),
    ] {
        let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
        let st = p.apply(&tool).unwrap();
        assert_eq!(st.tets_split, 0);
        check_invariants(&p, &m);
        let inside = inside_volume(&p, 0);
        // The far ball holds nothing; the far grid leaves the box behind it.
        match &tool {
            Tool::Surface(_) => assert_eq!(inside, 0.0),
            _ => assert!((inside - 1000.0).abs() < 1e-9, "{inside}"),
        }
    }
}

#[test]
fn bad_surfaces_are_refused_or_warned_about_clearly() {
    let e = Tool::parse("surface:/nonexistent/tool.stl")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent/tool.stl") && e.contains("could not read"),
        "{e}"
    );
    let dir = std::env::temp_dir().join(format!("resect-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("ball.obj");
    resect::mesh::io::write_surface(&f, &TriSurface::geodesic_sphere([0.0; 3], 1.0, 2)).unwrap();
    let e = Tool::parse(&format!("surface:{}@1,2,3", f.display()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("8 numbers"), "{e}");
    let e = Tool::parse(&format!("surface:{}@0,0,0,0,0,0,1,0", f.display()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("scale"), "{e}");
    let e = Tool::parse("grid:0,0,0,0,0,1,10,10,1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("2 to 256"), "{e}");
    let e = Tool::parse("grid:0,0,0,0,0,0,10,10")
        .unwrap_err()
        .to_string();
    assert!(e.contains("zero length"), "{e}");
    // Two overlapping balls in one file: closed, self-intersecting, the union.
    let mut two = TriSurface::geodesic_sphere([4.0, 5.0, 5.0], 2.5, 4);
    two.append(&TriSurface::geodesic_sphere([6.0, 5.0, 5.0], 2.5, 4));
    let m = box_mesh([6, 6, 6], [0.0; 3], [10.0; 3]);
    let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
    let st = p.apply(&surface_tool("two", two)).unwrap().clone();
    check_invariants(&p, &m);
    let s = st.surface.unwrap();
    assert!(
        s.closed && s.warnings.iter().any(|w| w.contains("intersect")),
        "{s:?}"
    );
    let union = inside_volume(&p, 0);
    let one = TriSurface::geodesic_sphere([0.0; 3], 2.5, 4).volume();
    assert!(
        union > 1.2 * one && union < 2.0 * one,
        "the union: {union} (one ball {one})"
    );
    // Parsed placement moves and scales the file's surface.
    let t = Tool::parse(&format!("surface:{}@5,5,5,0,0,0,1,2", f.display())).unwrap();
    let b = t.surface().unwrap().bounds();
    assert!(
        (b.center()[0] - 5.0).abs() < 1e-9 && (b.extent()[0] - 4.0).abs() < 0.1,
        "{b:?}"
    );
    assert_eq!(Tool::parse(&t.cli_string()).unwrap(), t);
    std::fs::remove_dir_all(&dir).ok();
}

/// Runs `f` on a pool of `n` threads.
fn in_pool<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
        .install(f)
}

fn arb_surface_tool() -> impl Strategy<Value = Tool> {
    prop_oneof![
        (0.5f64..9.5, 0.5f64..9.5, 0.5f64..9.5, 0.7f64..4.0, 2u32..6).prop_map(
            |(x, y, z, r, f)| {
                surface_tool("ball", TriSurface::geodesic_sphere([x, y, z], r, f))
            }
        ),
        (
            0.5f64..9.5,
            0.5f64..9.5,
            -1.0f64..1.0,
            -1.0f64..1.0,
            4.0f64..30.0,
            -3.0f64..3.0,
            0usize..64
        )
            .prop_map(|(x, y, nx, ny, w, push, k)| {
                let g = GridTool::flat([x, y, 5.0], [nx, ny, 1.0], w, w, 8);
                Tool::Grid(g.dragged(k, [0.0, 0.0, push], 0.3 * w))
            }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    /// Random closed and open tools, mixed with a plane: conforming, positive,
    /// conserved, and the same partition on one and two threads.
    #[test]
    fn random_surfaces_keep_invariants_and_are_deterministic(
        tools in prop::collection::vec(arb_surface_tool(), 1..3),
    ) {
        let m = box_mesh([4, 4, 4], [0.0; 3], [10.0; 3]);
        let run = |n: usize| in_pool(n, || {
            let mut p = Partition::new(m.clone(), Tolerances::default()).unwrap();
            p.apply(&Tool::Plane { point: [5.0, 5.0, 5.0], normal: [1.0, 0.2, 0.1] }).unwrap();
            for t in &tools {
                p.apply(t).unwrap();
                check_invariants(&p, &m);
                prop_assert!(!p.ops.last().unwrap().stats.refine.limit_hit);
            }
            Ok(p.state_hash())
        });
        prop_assert_eq!(run(1)?, run(2)?);
    }
}
