//! `resect bench`: median timings of plane and sphere partitioning and interface extraction
//! on phantoms, box meshes and mesh files, with a baseline kernel timed in the
//! same run (sequential volume sum over the same tets) so ratios survive a noisy,
//! shared machine. Prints a table and writes JSON.

use anyhow::{bail, Result};
use clap::Args;
use resect::geom::Tolerances;
use resect::mesh::{grid, TetMesh};
use resect::partition::interface::extract_set;
use resect::partition::region::RegionSet;
use resect::partition::{OpStats, Partition, Tool};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Arguments of `resect bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Meshes: `phantom:N`, `box:N` (a cube grid of about N tets) or a file path.
    /// Default: phantoms of 50k, 280k, 1M and 4M tets, the repository's 50k-tet liver
    /// (assets/liver-spl) and the files listed in RESECT_BENCH_MESHES (':'-separated).
    #[arg(long = "mesh")]
    meshes: Vec<String>,
    /// Repetitions per measurement (the median is reported).
    #[arg(long, default_value_t = 7)]
    reps: usize,
    /// Write the JSON results here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Also run tools/vtk_clip_bench.py with this Python (one that has vtk, meshio
    /// and numpy, e.g. from `pip install -r tools/requirements-peer.txt`) on the same
    /// mesh and plane, and report the ratio measured in this run.
    #[arg(long)]
    vtk: Option<PathBuf>,
    /// Also time frames after the three cuts at 1280×720: the frame thread's CPU time
    /// when nothing changed (fingerprints, recording, submit) and after a visibility
    /// change (extraction, scene build, upload), and whole offscreen frames on the
    /// Vulkan device (draw, MSAA resolve, read-back) as frames per second.
    #[arg(long)]
    render: bool,
    /// Instead of the partition benchmark: the head-mounted mode's client frame times
    /// while partition jobs run against its idle frames, on the active OpenXR runtime
    /// (`resect xr` per repetition; default mesh phantom:1000000; see
    /// docs/benchmarks.md for the xr-sim command).
    #[arg(long)]
    xr: bool,
    /// Instead of the partition benchmark: the inside volume of spheres, ellipsoids
    /// and capped cylinders wholly inside each mesh against their analytic
    /// volumes, with the tets and milliseconds the accuracy costs (and VTK's
    /// table-based clip of the same spheres with `--vtk`). Default meshes: the
    /// repository's 50k-tet liver and RESECT_BENCH_MESHES.
    #[arg(long)]
    accuracy: bool,
    /// Instead of the partition benchmark: the surface and grid tools (a closed
    /// 2,000-triangle ball, one drag of a 32×32 grid, the dragged grid's live
    /// preview; VTK's clip by the ball's signed distance with `--vtk`). Default
    /// meshes: a 1M-tet phantom, the repository's 50k-tet liver and
    /// RESECT_BENCH_MESHES.
    #[arg(long)]
    surface: bool,
    /// Points per sphere radius for `--accuracy`, besides the fixed one.
    #[arg(long, default_value_t = 2)]
    positions: usize,
    /// Session length of each `--xr` repetition (seconds of the runtime's clock).
    #[arg(long, default_value_t = 20)]
    xr_seconds: u32,
}

/// Scene building on a visibility change, and frames at 1280×720: CPU time of a frame
/// whose scene did not change (mesh fingerprints, style table, recording, submit), of
/// a frame after a visibility change (extraction and scene build, then the upload of
/// the new organ mesh), and the whole offscreen frame on the device.
#[cfg(feature = "gpu")]
fn bench_render(p: &Partition, reps: usize) -> Result<serde_json::Value> {
    use resect::app::scene::{build_scene_with, snapshot_parts, View};
    use resect::render::{FrameCpuTimes, Renderer, RendererOptions, Validation};
    // Two visibilities to switch between: region 0 ghosted, or hidden.
    let views = [
        View {
            ghosted: RegionSet::side(0, true),
            ..View::default()
        },
        View {
            hidden: RegionSet::side(0, true),
            ..View::default()
        },
    ];
    let parts = snapshot_parts(p); // once per snapshot
    let mut build = Vec::new();
    let mut scenes = [None, None];
    for k in 0..reps.max(2) {
        build.push(time_ms(|| {
            scenes[k % 2] = Some(build_scene_with(p, &parts, &views[k % 2], &[], None))
        }));
    }
    let [Some(scene), Some(other)] = scenes else {
        unreachable!("both scenes are built at least once")
    };
    let build_ms = median(build);
    let mut r = Renderer::new(RendererOptions {
        validation: Validation::Off,
        ..Default::default()
    })?;
    let cpu = |t: FrameCpuTimes| t.prepare_ms + t.record_ms + t.submit_ms;
    r.render_offscreen(&scene, 1280, 720)?; // upload and warm-up
    let (mut frames, mut cached, mut prepare, mut record, mut thread) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..reps {
        let t = Instant::now();
        r.render_offscreen(&scene, 1280, 720)?;
        frames.push(t.elapsed().as_secs_f64() * 1e3);
        let c = r.last_frame_cpu();
        cached.push(cpu(c));
        prepare.push(c.prepare_ms);
        record.push(c.record_ms + c.submit_ms);
        thread.push(c.thread_cpu_ms);
    }
    // Alternate the two scenes: every frame uploads a new organ mesh.
    let mut upload = Vec::new();
    for k in 0..reps {
        r.render_offscreen(if k % 2 == 0 { &other } else { &scene }, 1280, 720)?;
        upload.push(r.last_frame_cpu().prepare_ms);
    }
    // On a shared machine a frame is often preempted: the minimum is the undisturbed cost.
    let c_min = cached.iter().cloned().fold(f64::INFINITY, f64::min);
    let (f, c, u) = (median(frames), median(cached.clone()), median(upload));
    let c_thread = median(thread.clone());
    let changed = build_ms + u;
    say!(
        "  render: frame CPU, nothing changed {c:.3} ms (min {c_min:.3}, thread CPU clock {c_thread:.3}; prepare {:.3}, record + submit {:.3}); \
         visibility change {changed:.2} ms (extract + build {build_ms:.2}, upload {u:.2}); \
         offscreen frame 1280x720 {f:.1} ms = {:.1} fps on {} ({} triangles)",
        median(prepare),
        median(record),
        1e3 / f,
        r.device_info().name,
        scene.organ.indices.len() / 3
    );
    Ok(json!({
        "frame_cpu_cached_ms_median": c, "frame_cpu_cached_ms_min": c_min,
        "frame_cpu_cached_ms": cached, "frame_thread_cpu_cached_ms_median": c_thread,
        "frame_thread_cpu_cached_ms": thread,
        "visibility_change_ms_median": changed, "scene_build_ms_median": build_ms,
        "upload_ms_median": u, "frame_ms_median": f, "fps": 1e3 / f, "size": [1280, 720],
        "device": r.device_info().name.clone(), "triangles": scene.organ.indices.len() / 3,
    }))
}

#[cfg(not(feature = "gpu"))]
fn bench_render(_p: &Partition, _reps: usize) -> Result<serde_json::Value> {
    bail!("--render needs the gpu feature")
}

/// Runs the VTK peer script on `mesh_file` with the given plane; returns its JSON.
pub(super) fn run_vtk(
    python: &std::path::Path,
    mesh_file: &std::path::Path,
    tool: &Tool,
    reps: usize,
) -> Result<serde_json::Value> {
    let arg = match tool {
        Tool::Plane { point, normal } => format!(
            "--plane={},{},{},{},{},{}",
            point[0], point[1], point[2], normal[0], normal[1], normal[2]
        ),
        Tool::Sphere { center, radius } => {
            format!(
                "--sphere={},{},{},{}",
                center[0], center[1], center[2], radius
            )
        }
        Tool::Surface(t) => format!("--surface={}", t.path),
        // `Tool` is non-exhaustive outside the library: any other kind is refused.
        _ => bail!("the VTK comparison takes a plane, a sphere or a surface file"),
    };
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/vtk_clip_bench.py");
    let out = std::process::Command::new(python)
        .arg(&script)
        .arg("--mesh")
        .arg(mesh_file)
        .arg(arg) // `--x=…`: a leading minus is not taken for an option
        .arg("--reps")
        .arg(reps.to_string())
        .stderr(std::process::Stdio::null())
        .output()?;
    if !out.status.success() {
        bail!(
            "{} failed with {} on {}",
            script.display(),
            out.status,
            mesh_file.display()
        );
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

/// Step times of one operation, `(step, ms)`.
type Steps = Vec<(String, f64)>;

/// Applies `tool` to a fresh copy of `base` `reps` times: the wall-clock times,
/// the last operation's figures and every repetition's step times.
fn time_tool(base: &Partition, tool: &Tool, reps: usize) -> (Vec<f64>, OpStats, Vec<Steps>) {
    let (mut times, mut all, mut last) = (Vec::new(), Vec::new(), None);
    for _ in 0..reps {
        let mut p = base.clone();
        times.push(time_ms(|| {
            last = Some(p.apply(tool).expect("the tool applies").clone());
        }));
        all.push(last.as_ref().expect("just set").timings_ms.clone());
    }
    (times, last.expect("at least one repetition"), all)
}

/// The median of each named step over the repetitions (steps in the order of
/// the first repetition).
fn step_medians(reps: &[Vec<(String, f64)>]) -> Vec<(String, f64)> {
    let Some(first) = reps.first() else {
        return Vec::new();
    };
    first
        .iter()
        .map(|(name, _)| (name.clone(), median(step_per_rep(reps, name))))
        .collect()
}

/// One named step's time in each repetition (NaN where it is missing).
fn step_per_rep(reps: &[Vec<(String, f64)>], name: &str) -> Vec<f64> {
    reps.iter()
        .map(|r| r.iter().find(|(n, _)| n == name).map_or(f64::NAN, |x| x.1))
        .collect()
}

/// Steps as `name ms · name ms …`.
fn show_steps(steps: &[(String, f64)]) -> String {
    steps
        .iter()
        .map(|(n, ms)| format!("{n} {ms:.2}"))
        .collect::<Vec<_>>()
        .join(" · ")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_ms(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e3
}

fn load(spec: &str) -> Result<TetMesh> {
    if let Some(n) = spec.strip_prefix("phantom:") {
        return super::phantom_mesh(parse_count(n)?);
    }
    if let Some(n) = spec.strip_prefix("box:") {
        let k = ((parse_count(n)? as f64 / 6.0).cbrt().round() as usize).max(1);
        return Ok(grid::box_mesh([k, k, k], [0.0; 3], [100.0; 3]));
    }
    super::load_mesh(std::path::Path::new(spec))
}

fn parse_count(s: &str) -> Result<usize> {
    let s = s.trim().to_ascii_lowercase();
    let (num, mul) = if let Some(x) = s.strip_suffix('m') {
        (x, 1_000_000.0)
    } else if let Some(x) = s.strip_suffix('k') {
        (x, 1_000.0)
    } else {
        (s.as_str(), 1.0)
    };
    match num.parse::<f64>() {
        Ok(v) if v > 0.0 => Ok((v * mul) as usize),
        _ => bail!("bench mesh size '{s}': expected a count such as 50000, 280k or 1m"),
    }
}

/// Resident set size of this process in bytes (Linux), if known.
fn rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Bytes held by a partition's arrays (with the candidate index).
pub fn partition_bytes(p: &Partition) -> usize {
    p.mesh.positions.capacity() * 24
        + p.mesh.tets.capacity() * 16
        + p.mesh.materials.capacity() * 4
        + p.codes.capacity() * 8
        + p.origin.capacity() * 4
        + p.adjacency.neighbours.capacity() * 16
        + p.candidates.capacity() * 4
        + p.candidate_index().pair_of.capacity() * 4
}

/// Runs the benchmark.
pub fn run(a: BenchArgs) -> Result<ExitCode> {
    if a.xr {
        let meshes = match a.meshes.is_empty() {
            true => vec!["phantom:1000000".to_string()],
            false => a.meshes.clone(),
        };
        let v = super::bench_xr::run(&meshes, a.reps.max(1), a.xr_seconds)?;
        super::bench_xr::write_json(a.json.as_ref(), &v)?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut specs = a.meshes.clone();
    if specs.is_empty() {
        if a.surface {
            specs.push("phantom:1m".into());
        } else if !a.accuracy {
            specs = ["phantom:50k", "phantom:280k", "phantom:1m", "phantom:4m"]
                .map(String::from)
                .to_vec();
        }
        // The repository's real liver, then any larger meshes named outside it
        // (e.g. the 280k-tet SPL mesh; see docs/benchmarks.md).
        let sample =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/liver-spl/liver_50k.msh");
        specs.push(sample.display().to_string());
        if let Some(list) = std::env::var_os("RESECT_BENCH_MESHES") {
            specs.extend(std::env::split_paths(&list).map(|p| p.display().to_string()));
        }
    }
    let reps = a.reps.max(1);
    if a.accuracy {
        let meshes = specs
            .iter()
            .map(|s| Ok((s.clone(), load(s)?)))
            .collect::<Result<Vec<_>>>()?;
        let v = super::bench_accuracy::run(&meshes, reps, a.positions, a.vtk.as_deref())?;
        if let Some(path) = &a.json {
            std::fs::write(path, serde_json::to_string_pretty(&v)?)?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    if a.surface {
        let meshes = specs
            .iter()
            .map(|s| Ok((s.clone(), load(s)?)))
            .collect::<Result<Vec<_>>>()?;
        let v = super::bench_surface::run(&meshes, reps, a.vtk.as_deref())?;
        if let Some(path) = &a.json {
            std::fs::write(path, serde_json::to_string_pretty(&v)?)?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    let mut rows = Vec::new();
    say!(
        "{:<28} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>8} {:>8}",
        "mesh",
        "tets",
        "split",
        "base ms",
        "plane ms",
        "ratio",
        "extr ms",
        "3-cut ms",
        "B/tet",
        "RSS B/t"
    );
    for spec in &specs {
        let rss0 = rss_bytes().unwrap_or(0);
        let mesh = load(spec)?;
        let n = mesh.tets.len();
        let bb = mesh.bounds();
        let c = bb.center();
        let e = bb.extent();
        let base = Partition::new(mesh, Tolerances::default())?;
        // Baseline kernel: a sequential pass over all tets (volume sum).
        let mut base_t = Vec::new();
        let mut sink = 0.0;
        for _ in 0..reps {
            base_t.push(time_ms(|| {
                let mut s = 0.0;
                for t in 0..base.mesh.tets.len() {
                    s += base.mesh.tet_volume(t);
                }
                sink += s;
            }));
        }
        std::hint::black_box(sink);
        let tool = Tool::Plane {
            point: [c[0] + 0.0123 * e[0], c[1], c[2]],
            normal: [1.0, 0.31, 0.17],
        };
        let mut split = 0;
        let mut all_steps = Vec::new();
        let mut total_t = Vec::new();
        for _ in 0..reps {
            let mut p = base.clone();
            let mut steps = Vec::new();
            total_t.push(time_ms(|| {
                let st = p.apply(&tool).expect("plane applies");
                split = st.tets_split;
                steps = st.timings_ms.clone();
            }));
            all_steps.push(steps);
        }
        // The partition proper: every step but the report figures.
        let plane_t = step_per_rep(&all_steps, "partition");
        let plane_steps = step_medians(&all_steps);
        say!(
            "{spec}: plane steps, median ms: {}",
            show_steps(&plane_steps)
        );
        // A sphere of radius 0.3 × the smallest extent, just off the centre
        // (radius 30 in a 100 mm box).
        let sphere_radius = 0.3 * e[0].min(e[1]).min(e[2]);
        let sphere_center = [
            c[0] + 0.0123 * e[0],
            c[1] - 0.0071 * e[1],
            c[2] + 0.0037 * e[2],
        ];
        let sphere = Tool::Sphere {
            center: sphere_center,
            radius: sphere_radius,
        };
        let (sphere_t, sphere_stats, sphere_all) = time_tool(&base, &sphere, reps);
        let sphere_steps = step_medians(&sphere_all);
        let sphere_r = sphere_radius;
        let sphere_exact = 4.0 / 3.0 * std::f64::consts::PI * sphere_r.powi(3);
        let sphere_err = (sphere_stats.inside_volume - sphere_exact) / sphere_exact;
        let sm = median(sphere_t.clone());
        // The partition proper (refinement and every step of the cut, the
        // plane column's definition), without the report figures.
        let sphere_part = step_per_rep(&sphere_all, "partition");
        let spm = median(sphere_part.clone());
        say!(
            "{spec}: sphere r {sphere_r:.2}: median {sm:.2} ms over {reps} (min {:.2}), split {}, refine {:?}, volume error {:+.4} %",
            sphere_t.iter().cloned().fold(f64::INFINITY, f64::min),
            sphere_stats.tets_split,
            sphere_stats.refine,
            sphere_err * 100.0
        );
        say!(
            "{spec}: sphere steps, median ms: {}",
            show_steps(&sphere_steps)
        );
        // A tumour-sized sphere (10 mm) at the same centre.
        let small = Tool::Sphere {
            center: sphere_center,
            radius: 10.0,
        };
        let (small_t, small_stats, small_all) = time_tool(&base, &small, reps);
        let small_exact = 4.0 / 3.0 * std::f64::consts::PI * 1000.0;
        let small_err = (small_stats.inside_volume - small_exact) / small_exact;
        let small_pm = median(step_per_rep(&small_all, "partition"));
        let small_m = median(small_t.clone());
        say!(
            "{spec}: sphere r 10: median {small_m:.2} ms (partition {small_pm:.2}), volume error {:+.4} %, tets {:+}",
            small_err * 100.0,
            small_stats.tets_created as i64 - small_stats.tets_split as i64 + small_stats.refine.edges_split as i64
        );
        // Three cuts, then interface extraction of several region sets.
        let mut p3 = base.clone();
        let tools = [
            tool.clone(),
            Tool::Plane {
                point: [c[0], c[1] - 0.1 * e[1], c[2]],
                normal: [0.2, 1.0, -0.3],
            },
            Tool::Plane {
                point: [c[0], c[1], c[2] + 0.15 * e[2]],
                normal: [-0.1, 0.25, 1.0],
            },
        ];
        let mut three = Vec::new();
        for t in &tools {
            let mut q = p3.clone();
            three.push(time_ms(|| {
                q.apply(t).expect("plane applies");
            }));
            p3.apply(t).expect("plane applies");
        }
        let sets = [
            RegionSet::all(),
            RegionSet::side(0, true),
            RegionSet::parse("10x").expect("set"),
            RegionSet::leaf(0b101, 3),
        ];
        // Built once per snapshot on the worker (`Snapshot::make`), not per extraction.
        p3.candidate_index();
        let mut ex_t = Vec::new();
        let mut ntri = 0;
        let mut per_set = vec![Vec::new(); sets.len()];
        let mut set_tris = vec![0; sets.len()];
        for _ in 0..reps {
            for (k, s) in sets.iter().enumerate() {
                let ms = time_ms(|| ntri = extract_set(&p3, s).triangles.len());
                ex_t.push(ms);
                per_set[k].push(ms);
                set_tris[k] = ntri;
            }
        }
        let names = ["all", "inside op 0", "10x", "leaf 101"];
        let per_set: Vec<(&str, usize, f64, f64)> = names
            .iter()
            .zip(per_set)
            .zip(&set_tris)
            .map(|((&s, v), &n)| {
                (
                    s,
                    n,
                    median(v.clone()),
                    v.iter().cloned().fold(0.0, f64::max),
                )
            })
            .collect();
        say!(
            "{spec}: extraction per set (median / max ms, triangles): {}",
            per_set
                .iter()
                .map(|(s, n, med, max)| format!("{s} {med:.3} / {max:.3} ({n})"))
                .collect::<Vec<_>>()
                .join(" · ")
        );
        let per_set: Vec<serde_json::Value> = per_set
            .iter()
            .map(|(s, n, med, max)| {
                serde_json::json!({"set": s, "triangles": n, "median_ms": med, "max_ms": max})
            })
            .collect();
        let vtk = match &a.vtk {
            None => None,
            Some(py) => {
                let file = if std::path::Path::new(spec).exists() {
                    PathBuf::from(spec)
                } else {
                    let f = std::env::temp_dir()
                        .join(format!("resect-bench-{}.vtu", std::process::id()));
                    resect::mesh::io::write_tet_mesh(
                        &f,
                        &base.mesh,
                        resect::mesh::io::CellData::default(),
                    )?;
                    f
                };
                let plane = run_vtk(py, &file, &tool, reps)?;
                let sph = run_vtk(py, &file, &sphere, reps)?;
                let small = run_vtk(py, &file, &small, reps)?;
                Some((plane, sph, small))
            }
        };
        let render = if a.render {
            Some(bench_render(&p3, reps)?)
        } else {
            None
        };
        let rss1 = rss_bytes().unwrap_or(0);
        let bytes = partition_bytes(&p3) as f64 / p3.mesh.tets.len() as f64;
        let rss_per = (rss1.saturating_sub(rss0)) as f64 / p3.mesh.tets.len() as f64;
        let (bm, pm, em) = (median(base_t), median(plane_t), median(ex_t.clone()));
        let ex_max = ex_t.iter().cloned().fold(0.0, f64::max);
        let name = std::path::Path::new(spec)
            .file_name()
            .map_or(spec.clone(), |f| f.to_string_lossy().into_owned());
        say!(
            "{:<28} {:>9} {:>9} {:>9.2} {:>10.2} {:>10.2} {:>9.3} {:>9.2} {:>8.1} {:>8.1}",
            name,
            n,
            split,
            bm,
            pm,
            pm / bm,
            em,
            three.iter().sum::<f64>(),
            bytes,
            rss_per
        );
        let (vtk, vtk_sphere, vtk_small) = match vtk {
            Some((a, b, c)) => (Some(a), Some(b), Some(c)),
            None => (None, None, None),
        };
        if let Some(t) = vtk_small
            .as_ref()
            .and_then(|v| v["table_based"]["median_ms"].as_f64())
        {
            say!(
                "  sphere r=10: partition {small_pm:.2} ms, with figures {small_m:.2} ms, vtk table-based {t:.2} ms (resect/vtk {:.2}, with figures {:.2})",
                small_pm / t,
                small_m / t
            );
        }
        let (vtk_tb, vtk_cd) = vtk.as_ref().map_or((None, None), |v| {
            (
                v["table_based"]["median_ms"].as_f64(),
                v["clip_dataset"]["median_ms"].as_f64(),
            )
        });
        let vtk_sph = vtk_sphere
            .as_ref()
            .and_then(|v| v["table_based"]["median_ms"].as_f64());
        say!(
            "  sphere r={:.1}: partition {spm:.2} ms (refinement and every step, as the plane column), with figures {:.2} ms{}",
            sphere_radius,
            sm,
            vtk_sph.map_or(String::new(), |t| format!(
                ", vtk table-based {t:.2} ms (resect/vtk {:.2}, with figures {:.2})",
                spm / t,
                sm / t
            ))
        );
        if let (Some(tb), Some(cd)) = (vtk_tb, vtk_cd) {
            say!(
                "  vtk: table-based {:.2} ms (resect/vtk {:.2}), vtkClipDataSet {:.2} ms (resect/vtk {:.3}); vtk inside volume {:.1}",
                tb,
                pm / tb,
                cd,
                pm / cd,
                vtk.as_ref().and_then(|v| v["table_based"]["inside_volume"].as_f64()).unwrap_or(f64::NAN)
            );
        }
        rows.push(json!({
            "vtk": vtk, "render": render, "vtk_sphere": vtk_sphere,
            "resect_to_vtk_sphere_table_based": vtk_sph.map(|t| spm / t), "resect_with_figures_to_vtk_sphere_table_based": vtk_sph.map(|t| sm / t), "resect_to_vtk_table_based": vtk_tb.map(|t| pm / t), "resect_to_vtk_clip_dataset": vtk_cd.map(|t| pm / t),
            "mesh": name, "tets": n, "tets_split": split,
            "baseline_ms_median": bm, "plane_ms_median": pm, "plane_with_figures_ms_median": median(total_t.clone()), "plane_to_baseline": pm / bm,
            "extract_ms_median": em, "extract_ms_max": ex_max, "extract_per_set": per_set, "extract_triangles_last": ntri,
            "three_cuts_ms": three, "tets_after_three_cuts": p3.mesh.tets.len(),
            "bytes_per_tet_arrays": bytes, "rss_growth_bytes_per_tet": rss_per,
            "plane_steps_ms_median": plane_steps, "reps": reps, "threads": rayon::current_num_threads(),
            "sphere_radius": sphere_r, "sphere_ms_median": sm, "sphere_ms": sphere_t,
            "sphere_partition_ms_median": spm, "sphere_partition_ms": sphere_part,
            "sphere_volume_rel_error": sphere_err, "sphere_tets_split": sphere_stats.tets_split,
            "sphere_refine": sphere_stats.refine, "sphere_steps_ms_median": sphere_steps,
            "sphere_bias": sphere_stats.bias,
            "sphere10_ms_median": small_m, "sphere10_partition_ms_median": small_pm,
            "sphere10_volume_rel_error": small_err, "sphere10_steps_ms_median": step_medians(&small_all),
            "sphere10_vtk": vtk_small,
        }));
        drop(p3);
        drop(base);
    }
    if a.render {
        say!(
            "\n{:<28} {:>10} {:>14} {:>10} {:>12} {:>14} {:>10} {:>7}",
            "frames 1280x720",
            "triangles",
            "cpu cached ms",
            "(min)",
            "(thread cpu)",
            "vis change ms",
            "frame ms",
            "fps"
        );
        for row in &rows {
            let r = &row["render"];
            let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
            say!(
                "{:<28} {:>10} {:>14.3} {:>10.3} {:>12.3} {:>14.2} {:>10.1} {:>7.2}",
                row["mesh"].as_str().unwrap_or("?"),
                r["triangles"],
                f("frame_cpu_cached_ms_median"),
                f("frame_cpu_cached_ms_min"),
                f("frame_thread_cpu_cached_ms_median"),
                f("visibility_change_ms_median"),
                f("frame_ms_median"),
                f("fps")
            );
        }
    }
    let out = json!({ "benchmark": "resect bench", "rows": rows });
    say!("{}", serde_json::to_string(&out)?);
    if let Some(p) = a.json {
        std::fs::write(&p, serde_json::to_string_pretty(&out)?)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
