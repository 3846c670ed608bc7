//! `resect bench --surface`: the surface and grid tools' speed. Per mesh: a
//! closed 2,000-triangle geodesic ball (the hierarchy's build time, the cut,
//! its inside volume against the polyhedron's), the re-partition after one
//! drag of a 32×32 grid through the organ, and the live preview of the dragged
//! grid (the jobs' vertex-count estimate) as a rate; with `--vtk`, VTK's clip
//! of the same mesh by the ball's signed distance (vtkImplicitPolyDataDistance)
//! in the same run, and the ratio.

use anyhow::Result;
use resect::geom::surface::TriSurface;
use resect::geom::Tolerances;
use resect::mesh::TetMesh;
use resect::partition::surface::ToolSurface;
use resect::partition::tool::{GridTool, Placement, SurfaceTool};
use resect::partition::{Partition, Tool};
use serde_json::json;
use std::path::Path;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_ms(f: impl FnOnce()) -> f64 {
    let t = std::time::Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e3
}

/// Median total and partition-proper milliseconds of `tool` on copies of `base`,
/// with the last operation's figures.
fn time_op(base: &Partition, tool: &Tool, reps: usize) -> (f64, f64, resect::partition::OpStats) {
    let (mut total, mut part, mut last) = (Vec::new(), Vec::new(), None);
    for _ in 0..reps {
        let mut p = base.clone();
        total.push(time_ms(|| {
            last = Some(p.apply(tool).expect("the tool applies").clone());
        }));
        let st = last.as_ref().expect("just set");
        part.push(
            st.timings_ms
                .iter()
                .find(|(n, _)| n == "partition")
                .map_or(f64::NAN, |x| x.1),
        );
    }
    (median(total), median(part), last.expect("a repetition"))
}

/// The benchmark on `meshes` (label and mesh).
pub fn run(
    meshes: &[(String, TetMesh)],
    reps: usize,
    vtk: Option<&Path>,
) -> Result<serde_json::Value> {
    let mut rows = Vec::new();
    say!(
        "{:<24} {:>9} {:>8} {:>10} {:>10} {:>9} {:>11} {:>11} {:>9} {:>9}",
        "mesh",
        "tets",
        "bvh ms",
        "ball ms",
        "ball part",
        "ball err",
        "drag ms",
        "drag part",
        "prev Hz",
        "vtk ratio"
    );
    for (spec, mesh) in meshes {
        let n = mesh.tets.len();
        let bb = mesh.bounds();
        let (c, e) = (bb.center(), bb.extent());
        let base = Partition::new(mesh.clone(), Tolerances::default())?;
        // A closed ball of 2,000 triangles, as the analytic sphere benchmark's
        // (radius 0.3 × the smallest extent, just off the centre) where the mesh
        // holds it, else the largest the deepest sampled point holds (a liver).
        let r = 0.3 * e[0].min(e[1]).min(e[2]);
        let centre = [
            c[0] + 0.0123 * e[0],
            c[1] - 0.0071 * e[1],
            c[2] + 0.0037 * e[2],
        ];
        let (tris, _) = super::bench_accuracy::boundary(mesh);
        let (centre, r) = if super::bench_accuracy::boundary_distance(&tris, centre) > 1.1 * r {
            (centre, r)
        } else {
            let (p, d) = super::bench_accuracy::candidates(mesh, &tris, 400)
                .into_iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .expect("candidates");
            (p, r.min(0.8 * d))
        };
        let ball = TriSurface::geodesic_sphere(centre, r, 10);
        let pts = ball.triangle_points();
        let bvh_ms = median(
            (0..reps)
                .map(|_| time_ms(|| drop(resect::geom::bvh::Bvh::build(&pts))))
                .collect(),
        );
        // The hierarchy with the topology and the self-intersection check.
        let prep_ms = median(
            (0..reps)
                .map(|_| time_ms(|| drop(ToolSurface::new(&ball))))
                .collect(),
        );
        let tool = Tool::Surface(SurfaceTool::new(
            "ball".into(),
            Placement::IDENTITY,
            ball.clone(),
        ));
        let (ball_ms, ball_part, ball_st) = time_op(&base, &tool, reps);
        let err = (ball_st.inside_volume - ball.volume()) / ball.volume();
        // A grid through the organ, then one drag of its middle control point.
        let normal = [1.0, 0.31, 0.17];
        let size = 1.2 * bb.diagonal();
        let grid = GridTool::flat(c, normal, size, size, 32);
        let (k, _) = grid.nearest_point(c);
        let push = 0.05 * e[0].min(e[1]).min(e[2]);
        let n_unit = resect::geom::unit(normal).expect("non-zero");
        let dragged = grid.dragged(k, resect::geom::scale(n_unit, push), 4.0 * size / 31.0);
        let mut with_grid = base.clone();
        with_grid.apply(&Tool::Grid(grid.clone()))?;
        let drag_tool = Tool::Grid(dragged);
        let (drag_ms, drag_part, drag_st) = time_op(&base, &drag_tool, reps);
        // The live preview of the dragged grid on the plan before it (jobs).
        let vols: Vec<f64> = (0..with_grid.mesh.tets.len())
            .map(|t| with_grid.mesh.tet_volume(t))
            .collect();
        let preview_ms = median(
            (0..reps)
                .map(|_| {
                    time_ms(|| {
                        std::hint::black_box(resect::jobs::preview_volume(
                            &with_grid, &drag_tool, &vols,
                        ));
                    })
                })
                .collect(),
        );
        let vtk_json = match vtk {
            None => None,
            Some(py) => {
                let dir = std::env::temp_dir()
                    .join(format!("resect-bench-surface-{}", std::process::id()));
                std::fs::create_dir_all(&dir)?;
                let mesh_file = dir.join("mesh.vtu");
                resect::mesh::io::write_tet_mesh(
                    &mesh_file,
                    &base.mesh,
                    resect::mesh::io::CellData::default(),
                )?;
                let ball_file = dir.join("ball.obj");
                resect::mesh::io::write_surface(&ball_file, &ball)?;
                let file_tool = Tool::Surface(SurfaceTool::new(
                    ball_file.display().to_string(),
                    Placement::IDENTITY,
                    ball.clone(),
                ));
                let v = super::bench::run_vtk(py, &mesh_file, &file_tool, reps)?;
                std::fs::remove_dir_all(&dir).ok();
                Some(v)
            }
        };
        let vtk_ms = vtk_json
            .as_ref()
            .and_then(|v| v["table_based"]["median_ms"].as_f64());
        let name = Path::new(spec)
            .file_name()
            .map_or(spec.clone(), |f| f.to_string_lossy().into_owned());
        say!(
            "{:<24} {:>9} {:>8.2} {:>10.2} {:>10.2} {:>8.3}% {:>11.2} {:>11.2} {:>9.1} {:>9}",
            name,
            n,
            bvh_ms,
            ball_ms,
            ball_part,
            err * 100.0,
            drag_ms,
            drag_part,
            1e3 / preview_ms,
            vtk_ms.map_or("-".into(), |v| format!("{:.3}", ball_part / v))
        );
        say!(
            "{spec}: ball prepared in {prep_ms:.2} ms; refine {:?}, bias {:?}; steps {:?}",
            ball_st.refine,
            ball_st.bias,
            ball_st.timings_ms
        );
        say!(
            "{spec}: grid drag refine {:?}; steps {:?}",
            drag_st.refine,
            drag_st.timings_ms
        );
        let segments = if spec.starts_with("phantom:") {
            Vec::new()
        } else {
            segment_rows(&base, spec)?
        };
        rows.push(json!({
            "segments": segments,
            "mesh": spec, "tets": n, "reps": reps,
            "bvh_build_ms": bvh_ms, "tool_prepare_ms": prep_ms, "ball_triangles": ball.triangles.len(), "ball_radius": r,
            "ball_total_ms": ball_ms, "ball_partition_ms": ball_part,
            "ball_inside_volume": ball_st.inside_volume, "ball_volume": ball.volume(),
            "ball_volume_error": err, "ball_tets_split": ball_st.tets_split,
            "ball_steps_ms": ball_st.timings_ms,
            "grid_drag_total_ms": drag_ms, "grid_drag_partition_ms": drag_part,
            "grid_drag_steps_ms": drag_st.timings_ms,
            "preview_ms": preview_ms, "preview_hz": 1e3 / preview_ms,
            "vtk": vtk_json,
            "ratio_ball_partition_to_vtk_table_based": vtk_ms.map(|v| ball_part / v),
        }));
    }
    Ok(json!({ "surface": rows }))
}

/// Couinaud segments VII and I of the repository's liver sample cut alone, against
/// an independent estimate of the part of each inside the mesh (the generalized
/// winding number, whole tets where the segment does not cross, 32 uniform
/// samples with their binomial error elsewhere).
fn segment_rows(base: &Partition, spec: &str) -> Result<Vec<serde_json::Value>> {
    use resect::geom::winding::{inside_volume_estimate, Winding};
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/liver-spl/segments");
    let mut out = Vec::new();
    for name in ["VII", "I"] {
        let file = dir.join(format!("segment_{name}.ply"));
        let s = resect::mesh::io::read_surface(&file)?;
        let w = Winding::new(&s);
        let m = &base.mesh;
        let (want, se) = inside_volume_estimate(
            &m.positions,
            &m.tets,
            &|x| w.at(x) > 0.5,
            &|b| w.touches(b),
            32,
        );
        let tool = Tool::Surface(SurfaceTool::new(
            file.display().to_string(),
            Placement::IDENTITY,
            s,
        ));
        let mut p = base.clone();
        let ms = time_ms(|| {
            p.apply(&tool).expect("the segment cuts");
        });
        let st = &p.ops[0].stats;
        let err = (st.inside_volume - want) / want;
        say!(
            "{spec}: segment {name}: cut {:.2} mL, estimate {:.2} ± {:.2} mL ({:+.3} %), {ms:.0} ms, {} tets split, {} refine rounds",
            st.inside_volume / 1e3,
            want / 1e3,
            se / 1e3,
            err * 100.0,
            st.tets_split,
            st.refine.rounds
        );
        out.push(json!({
            "segment": name, "cut_ml": st.inside_volume / 1e3, "estimate_ml": want / 1e3,
            "estimate_se_ml": se / 1e3, "error": err, "ms": ms,
            "tets_split": st.tets_split, "refine": st.refine,
        }));
    }
    Ok(out)
}
