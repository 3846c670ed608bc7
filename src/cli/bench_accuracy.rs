//! `resect bench --accuracy`: how close the inside volume of a shape cut comes to
//! the shape's analytic volume when the shape lies wholly inside the organ, and
//! what it costs (tets added, milliseconds); beside VTK's table-based clip of
//! the same spheres, measured in the same run.
//!
//! Cases per mesh: spheres of radius 40, 20, 10, 5 and 1.5 mm at the issue's
//! point (115, −8, 15) when the sphere fits there, and at up to `--positions`
//! other deterministic points that hold it (a centre fits when its distance to
//! the organ's boundary triangles exceeds the radius by a margin of one longest
//! boundary edge); a rotated 30 × 20 × 12 mm ellipsoid and one half its size; a
//! capped cylinder of radius 8 and length 30 mm and one of radius 4 and length
//! 15 mm. Medians over `--reps` runs; each case is also cut once without the
//! volume-bias correction (`raw`), to show what the correction does.

use anyhow::Result;
use resect::geom::{dist, Tolerances, P3};
use resect::mesh::{Adjacency, TetMesh};
use resect::partition::region::{set_volume, RegionSet};
use resect::partition::shape::dist_to_simplex;
use resect::partition::{Partition, Tool};
use serde_json::{json, Value};
use std::f64::consts::PI;

/// The sphere centre on the SPL liver (mm).
const LIVER_POINT: P3 = [115.0, -8.0, 15.0];

/// Sphere radii measured (mm).
const RADII: [f64; 5] = [40.0, 20.0, 10.0, 5.0, 1.5];

/// One shape placed inside a mesh, with its analytic volume.
struct Case {
    label: String,
    tool: Tool,
    exact: f64,
}

/// Distance from `c` to the boundary triangles `tris`.
pub(super) fn boundary_distance(tris: &[[P3; 3]], c: P3) -> f64 {
    tris.iter()
        .map(|t| dist_to_simplex(c, t))
        .fold(f64::INFINITY, f64::min)
}

/// The mesh's boundary triangles and its longest boundary edge.
pub(super) fn boundary(m: &TetMesh) -> (Vec<[P3; 3]>, f64) {
    let (adj, _) = Adjacency::build(m);
    let tris: Vec<[P3; 3]> = adj
        .boundary_faces()
        .iter()
        .map(|&id| m.half_face(id).map(|v| m.positions[v as usize]))
        .collect();
    let edge = tris
        .iter()
        .flat_map(|t| [dist(t[0], t[1]), dist(t[1], t[2]), dist(t[2], t[0])])
        .fold(0.0, f64::max);
    (tris, edge)
}

/// Candidate centres: the point, then tet centroids picked by a fixed
/// pseudo-random walk, each with its distance to the boundary.
pub(super) fn candidates(m: &TetMesh, tris: &[[P3; 3]], n: usize) -> Vec<(P3, f64)> {
    let mut out = vec![(LIVER_POINT, boundary_distance(tris, LIVER_POINT))];
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    for _ in 0..n {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let t = (x >> 33) as usize % m.tets.len();
        let p = m.tet_points(t);
        let c = [0, 1, 2].map(|a| (p[0][a] + p[1][a] + p[2][a] + p[3][a]) / 4.0);
        out.push((c, boundary_distance(tris, c)));
    }
    out
}

/// The cases of one mesh (see the module docs).
fn cases(m: &TetMesh, positions: usize) -> Vec<Case> {
    let (tris, margin) = boundary(m);
    let cand = candidates(m, &tris, 400);
    let fits = |reach: f64| {
        cand.iter()
            .filter(move |(_, d)| *d > reach + margin)
            .map(|c| c.0)
    };
    let at = |c: P3| format!("({:.0}, {:.0}, {:.0})", c[0], c[1], c[2]);
    let mut out = Vec::new();
    for r in RADII {
        for c in fits(r).take(positions + 1) {
            out.push(Case {
                label: format!("sphere r {r} at {}", at(c)),
                tool: Tool::Sphere {
                    center: c,
                    radius: r,
                },
                exact: 4.0 / 3.0 * PI * r * r * r,
            });
        }
    }
    for s in [1.0, 0.5] {
        let radii = [30.0 * s, 20.0 * s, 12.0 * s];
        if let Some(c) = fits(radii[0]).next() {
            out.push(Case {
                label: format!(
                    "ellipsoid {}×{}×{} at {}",
                    radii[0],
                    radii[1],
                    radii[2],
                    at(c)
                ),
                tool: Tool::Ellipsoid {
                    center: c,
                    radii,
                    rotation: [0.2, 0.3, 0.1, 0.93],
                },
                exact: 4.0 / 3.0 * PI * radii[0] * radii[1] * radii[2],
            });
        }
    }
    for (r, len) in [(8.0, 30.0), (4.0, 15.0)] {
        let axis = resect::geom::scale([0.48, 0.6, 0.64], len / 2.0);
        if let Some(c) = fits((r * r + len * len / 4.0_f64).sqrt()).next() {
            out.push(Case {
                label: format!("cylinder r {r} length {len} at {}", at(c)),
                tool: Tool::Cylinder {
                    a: resect::geom::sub(c, axis),
                    b: resect::geom::add(c, axis),
                    radius: r,
                },
                exact: PI * r * r * len,
            });
        }
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One case on one mesh: error, price and time.
fn measure(base: &Partition, case: &Case, reps: usize) -> Result<Value> {
    let mut ms = Vec::new();
    let mut last = None;
    for _ in 0..reps {
        let mut p = base.clone();
        let st = p.apply(&case.tool)?.clone();
        ms.push(
            st.timings_ms
                .iter()
                .find(|(n, _)| n == "total")
                .map_or(f64::NAN, |x| x.1),
        );
        last = Some((p, st));
    }
    let (p, st) = last.expect("at least one repetition");
    let v = set_volume(&p, &RegionSet::side(0, true));
    let err = (v - case.exact) / case.exact;
    // The same cut without the bias correction, for comparison.
    let mut raw = base.clone();
    raw.tolerances.cancel_volume_bias = false;
    raw.apply(&case.tool)?;
    let raw_err = (set_volume(&raw, &RegionSet::side(0, true)) - case.exact) / case.exact;
    Ok(json!({
        "case": case.label, "op": case.tool.cli_string(), "exact": case.exact, "volume": v,
        "error_percent": 100.0 * err, "raw_error_percent": 100.0 * raw_err, "tets_before": base.mesh.tets.len(),
        "tets_added": p.mesh.tets.len() - base.mesh.tets.len(),
        "refine_edges": st.refine.edges_split, "median_ms": median(ms),
        "offset": st.bias.map(|b| b.offset), "gap_percent": st.bias.map(|b| 100.0 * b.gap_volume / case.exact),
        "degenerate_share_new": st.degenerate_share_new,
    }))
}

/// VTK's table-based clip of a sphere case: its inside volume's error.
fn vtk_error(
    py: &std::path::Path,
    file: &std::path::Path,
    case: &Case,
    reps: usize,
) -> Option<Value> {
    if !matches!(case.tool, Tool::Sphere { .. }) {
        return None;
    }
    let v = super::bench::run_vtk(py, file, &case.tool, reps).ok()?;
    let tb = &v["table_based"];
    let vol = tb["inside_volume"].as_f64()?;
    Some(
        json!({"error_percent": 100.0 * (vol - case.exact) / case.exact, "median_ms": tb["median_ms"]}),
    )
}

/// Runs the accuracy benchmark on `meshes` (specs as `resect bench --mesh`).
pub fn run(
    meshes: &[(String, TetMesh)],
    reps: usize,
    positions: usize,
    vtk: Option<&std::path::Path>,
) -> Result<Value> {
    let mut rows = Vec::new();
    say!(
        "{:<14} {:<40} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>9}",
        "mesh",
        "case",
        "error %",
        "raw err %",
        "vtk err %",
        "offset",
        "+tets",
        "ms",
        "vtk ms"
    );
    for (spec, mesh) in meshes {
        let mut tol = Tolerances::default();
        if let Some(v) = std::env::var("XRADIUS").ok().and_then(|v| v.parse().ok()) {
            tol.max_deviation_radius_rel = v;
        }
        if std::env::var("XNOBIAS").is_ok() {
            tol.cancel_volume_bias = false;
        }
        let base = Partition::new(mesh.clone(), tol)?;
        let file = std::path::Path::new(spec);
        for case in cases(mesh, positions) {
            let mut row = measure(&base, &case, reps)?;
            let vtk = vtk
                .filter(|_| file.exists())
                .and_then(|py| vtk_error(py, file, &case, reps));
            let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
            say!(
                "{:<14} {:<40} {:>9.3} {:>9.3} {:>9.3} {:>9.4} {:>8} {:>8.1} {:>9.1}",
                short_name(spec),
                case.label,
                f(&row["error_percent"]),
                f(&row["raw_error_percent"]),
                vtk.as_ref().map_or(f64::NAN, |v| f(&v["error_percent"])),
                f(&row["offset"]),
                row["tets_added"],
                f(&row["median_ms"]),
                vtk.as_ref().map_or(f64::NAN, |v| f(&v["median_ms"])),
            );
            row["mesh"] = json!(spec);
            row["vtk_table_based"] = json!(vtk);
            rows.push(row);
        }
    }
    Ok(json!({"accuracy": rows, "tolerances": Tolerances::default()}))
}

fn short_name(spec: &str) -> String {
    let name = std::path::Path::new(spec)
        .file_stem()
        .map_or(spec.to_string(), |s| s.to_string_lossy().into_owned());
    name.chars().take(14).collect()
}
