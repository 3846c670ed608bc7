//! Command-line interface: `resect mesh …`, `resect partition`, `resect bench`.
//!
//! Commands print through `say!` (see [`out`]), never `println!`, so a closed pipe
//! does not panic; clippy's `print_stdout` keeps it that way.
#![deny(clippy::print_stdout)]

#[macro_use]
mod out;
mod patterns;

mod bench;
mod bench_accuracy;
mod bench_surface;
mod bench_xr;
mod export;
#[cfg(feature = "gpu")]
mod export_png;
#[cfg(feature = "gpu")]
mod mirror;
mod plan_args;
mod progress;
#[cfg(feature = "gpu")]
mod render;
mod report;
#[cfg(feature = "gpu")]
mod session;
#[cfg(feature = "gpu")]
mod session_anatomy;
mod tool_surface;
#[cfg(feature = "gpu")]
mod xr;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use resect::geom::Tolerances;
use resect::mesh::{self, io, phantom, TetMesh};
use resect::partition::{self, region::RegionSet, Partition, Tool};
use resect::plan::History;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// resect — plan liver resections by partitioning a tetrahedral organ mesh with
/// cutting tools (planes and analytic shapes now; surfaces later).
#[derive(Parser, Debug)]
#[command(name = "resect", version = env!("RESECT_VERSION"), about, long_about = None)]
struct Cli {
    /// Without a command: `xr` when an OpenXR runtime with a headset is active, else
    /// `mirror`.
    #[command(subcommand)]
    cmd: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Inspect, check, convert or generate tetrahedral meshes.
    #[command(subcommand)]
    Mesh(MeshCmd),
    /// Partition a mesh with one or more tools and write the regions and a report.
    Partition(PartitionArgs),
    /// The clinical figures of a plan, per strategy: volumes, tumour left (R0),
    /// safety margins, cut-surface area.
    Report(report::ReportArgs),
    /// Export a plan for other tools: regions and cut surfaces as glTF/GLB and STL,
    /// the partitioned mesh as .msh/.vtu, labelmaps for 3D Slicer (.seg.nrrd), the
    /// report as JSON and CSV, and a PNG summary (docs/exports.md).
    Export(export::ExportArgs),
    /// Measure partition and extraction speed on phantoms and real liver meshes.
    Bench(bench::BenchArgs),
    /// Render a still image of the partitioned organ (headless, Vulkan).
    #[cfg(feature = "gpu")]
    Render(render::RenderArgs),
    /// Open the desktop mirror window: mouse and keys stand in for the pen and panel.
    #[cfg(feature = "gpu")]
    Mirror(mirror::MirrorArgs),
    /// The mirror, recording the emulated pen, panel and head to a pose file.
    #[cfg(feature = "gpu")]
    Record(mirror::RecordArgs),
    /// Replay a recorded pen-and-panel session headless and write frames and a report.
    #[cfg(feature = "gpu")]
    Replay(session::ReplayArgs),
    /// The head-mounted mode on the active OpenXR runtime (pen and panel on the controllers).
    #[cfg(feature = "gpu")]
    Xr(xr::XrArgs),
    /// Developer tasks (regenerate generated sources).
    #[command(subcommand, hide = true)]
    Dev(DevCmd),
}

#[derive(Subcommand, Debug)]
enum MeshCmd {
    /// Print counts, bounding box, volume, boundary area and quality figures (for a
    /// surface: counts, area, enclosed volume, closedness; for a centerline: counts,
    /// bounds, length, radius range).
    Info {
        /// Mesh file (.msh, .node/.ele, .mesh, .vtk, .vtu), surface (.stl, .obj, .ply,
        /// .gltf, .glb) or vessel centerline (.vtp).
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Check that the mesh is a conforming complex of positive tets (a surface: closed
    /// and consistently oriented); exit 1 if not.
    Validate {
        /// Mesh or surface file.
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Generate the built-in liver phantom (two lobes, two tumours, vessels).
    Phantom {
        /// Wanted number of tets (5,000 to 10,000,000; result within ±15 %).
        #[arg(long, default_value_t = 50_000)]
        tets: usize,
        /// Output mesh file; the format follows the extension.
        #[arg(long)]
        out: PathBuf,
        /// Also write the vessel surfaces to this file (.stl, .obj, .ply, .glb).
        #[arg(long)]
        vessels: Option<PathBuf>,
    },
    /// Convert a mesh between formats (by extension), keeping materials and region codes.
    Convert {
        /// Input mesh (.msh, .node/.ele, .mesh, .vtk, .vtu) or surface (.stl, .obj, .ply, .gltf, .glb).
        input: PathBuf,
        /// Output mesh or surface.
        output: PathBuf,
        #[command(flatten)]
        encoding: OutputArgs,
    },
}

#[derive(Args, Debug)]
struct PartitionArgs {
    /// Mesh file; omit to use the built-in phantom.
    mesh: Option<PathBuf>,
    /// A tool, repeatable, applied in order (planes and shapes mix freely):
    /// plane:PX,PY,PZ,NX,NY,NZ (inside is the side opposite the normal),
    /// sphere:CX,CY,CZ,R, ellipsoid:CX,CY,CZ,RX,RY,RZ[,QX,QY,QZ,QW] (rotation
    /// quaternion x,y,z,w; default identity), cylinder:AX,AY,AZ,BX,BY,BZ,R (capped,
    /// axis from A to B), surface:FILE[@TX,TY,TZ,QX,QY,QZ,QW,S] (a closed or open
    /// triangle surface, STL/OBJ/PLY/glTF, moved, turned by the quaternion and
    /// scaled), grid:PX,PY,PZ,NX,NY,NZ,W,H[,N] (a flat N×N grid, default 32, of
    /// W×H at P with normal N). With --plan, added after the plan's operations, in
    /// its active strategy.
    #[arg(long = "op", required_unless_present = "plan")]
    ops: Vec<String>,
    #[command(flatten)]
    plan: plan_args::PlanArgs,
    #[command(flatten)]
    anatomy: plan_args::AnatomyArgs,
    /// Hide regions matching a code pattern, as `resect render --hide` takes them
    /// (one 0, 1 or x per operation of the plan): the resected part, stored in the
    /// saved plan's trunk view and its active strategy, so `resect report` measures
    /// it. Repeatable; needs --save-plan.
    #[arg(long)]
    hide: Vec<String>,
    /// Ghost regions matching a code pattern (drawn translucent), stored as --hide
    /// is. Repeatable; needs --save-plan.
    #[arg(long)]
    ghost: Vec<String>,
    /// Output mesh with per-tet region codes (.vtu, .vtk, .msh, .mesh, .node); a .vtu
    /// also carries a legend (regions, volumes, operations, tolerances) as field data.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    encoding: OutputArgs,
    /// Write the JSON report here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Size of the phantom when no mesh is given.
    #[arg(long, default_value_t = 100_000)]
    phantom_tets: usize,
    /// Node-snapping fraction of the edge length (0 disables snapping).
    #[arg(long)]
    snap: Option<f64>,
}

/// How mesh output is encoded (the format follows the extension).
#[derive(Args, Debug, Clone, Copy, Default)]
struct OutputArgs {
    /// Binary output: Gmsh binary .msh, big-endian binary .vtk, base64 .vtu.
    #[arg(long)]
    binary: bool,
    /// zlib-compressed binary .vtu (the only format here with compression).
    #[arg(long)]
    compress: bool,
    /// Gmsh 2.2 instead of 4.1, for older pipelines (.msh only).
    #[arg(long)]
    msh22: bool,
}

impl OutputArgs {
    /// The write options for `out`, or why these flags do not apply to its format.
    fn options(self, out: &Path) -> Result<io::TetWriteOptions> {
        let ext = out
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let refuse = |flag: &str, why: &str| -> Result<io::TetWriteOptions> {
            bail!("{flag} does not apply to {}: {why}", out.display())
        };
        if self.compress && ext != "vtu" {
            return refuse("--compress", "only .vtu output is compressed");
        }
        if self.msh22 && ext != "msh" {
            return refuse("--msh22", "it selects the Gmsh .msh version");
        }
        if self.binary && matches!(ext.as_str(), "mesh" | "node" | "ele") {
            return refuse(
                "--binary",
                "Medit .mesh and TetGen .node/.ele are written as text",
            );
        }
        let msh = match (self.msh22, self.binary) {
            (false, false) => io::MshFormat::Ascii41,
            (false, true) => io::MshFormat::Binary41,
            (true, false) => io::MshFormat::Ascii22,
            (true, true) => io::MshFormat::Binary22,
        };
        Ok(io::TetWriteOptions {
            msh,
            vtk_binary: self.binary,
            vtu_binary: self.binary || self.compress,
            vtu_compress: self.compress,
        })
    }

    fn any(self) -> bool {
        self.binary || self.compress || self.msh22
    }
}

#[derive(Subcommand, Debug)]
enum DevCmd {
    /// Regenerate src/partition/cut_table.rs (or check it with --check).
    GenCutTable {
        /// Fail if the committed table differs instead of writing it.
        #[arg(long)]
        check: bool,
    },
    /// Regenerate the shipped sessions in assets/sessions.
    #[cfg(feature = "gpu")]
    SynthSessions(session::SynthArgs),
}

/// Runs the CLI and maps errors to exit code 1 (2 for usage errors, from clap).
pub fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in logs or pipes.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    let code = match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::FAILURE
        }
    };
    match out::finish() {
        None => code,
        Some(e) => {
            eprintln!("error: writing to standard output: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The command to run when none is given: the head-mounted mode if a runtime with a
/// headset is active, else the desktop mirror; says which and why.
#[cfg(feature = "gpu")]
fn default_cmd() -> Cmd {
    let (args, why) = match resect::xr::probe() {
        Ok(runtime) => (
            ["resect", "xr"],
            format!(
                "OpenXR runtime {runtime} is active: starting the head-mounted mode (resect xr)"
            ),
        ),
        Err(e) => (
            ["resect", "mirror"],
            format!("{e}: starting the desktop mirror (resect mirror)"),
        ),
    };
    say!("{why}");
    Cli::parse_from(args).cmd.expect("a subcommand was given")
}

#[cfg(not(feature = "gpu"))]
fn default_cmd() -> Cmd {
    Cli::parse_from(["resect", "--help"])
        .cmd
        .expect("--help exits")
}

/// An error and its causes on one line, each cause once: an error that already
/// prints its source (an I/O error naming the file, say) does not repeat it.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if text.contains(&s) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&s);
    }
    text
}

fn run(cli: Cli) -> Result<ExitCode> {
    let cmd = match cli.cmd {
        Some(c) => c,
        None => default_cmd(),
    };
    match cmd {
        Cmd::Mesh(m) => mesh_cmd(m),
        Cmd::Partition(a) => partition_cmd(a),
        Cmd::Report(a) => report::report_cmd(a),
        Cmd::Export(a) => export::export_cmd(a),
        Cmd::Bench(b) => bench::run(b),
        #[cfg(feature = "gpu")]
        Cmd::Render(a) => render::render_cmd(a),
        #[cfg(feature = "gpu")]
        Cmd::Mirror(a) => mirror::mirror_cmd(a),
        #[cfg(feature = "gpu")]
        Cmd::Record(a) => mirror::record_cmd(a),
        #[cfg(feature = "gpu")]
        Cmd::Replay(a) => session::replay_cmd(a),
        #[cfg(feature = "gpu")]
        Cmd::Xr(a) => xr::xr_cmd(a),
        #[cfg(feature = "gpu")]
        Cmd::Dev(DevCmd::SynthSessions(a)) => session::synth_cmd(a),
        Cmd::Dev(DevCmd::GenCutTable { check }) => {
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/partition/cut_table.rs");
            let src = partition::cut_table_gen::generate_source();
            if check {
                let old =
                    std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
                if old != src {
                    bail!(
                        "{} is stale: run `resect dev gen-cut-table`",
                        path.display()
                    );
                }
                say!("{} is up to date", path.display());
            } else {
                std::fs::write(&path, src).with_context(|| path.display().to_string())?;
                say!("wrote {}", path.display());
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// An image size `WxH` given to `option` (`--size`); each side a whole number ≥ 1.
/// (Upper bounds depend on the device: see `Renderer::check_offscreen_size`.)
pub fn parse_size(option: &str, s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("{option} {s}: expected WxH, e.g. 1280x720"))?;
    let side = |name: &str, v: &str| {
        v.parse::<u32>()
            .ok()
            .filter(|&n| n > 0)
            .with_context(|| {
                format!("{option} {s}: the {name} '{v}' is not a whole number of pixels ≥ 1 (expected WxH, e.g. 1280x720)")
            })
    };
    Ok((side("width", w)?, side("height", h)?))
}

/// Loads a mesh file, logging what was repaired, and reorders large meshes.
/// Region codes in the file are not carried into a new partition: it says so.
pub fn load_mesh(path: &Path) -> Result<TetMesh> {
    let (mut m, stored) = load_mesh_codes(path)?;
    if stored.is_some() {
        tracing::warn!(
            "{}: the file's region codes are ignored; the operations given here start from the whole mesh",
            path.display()
        );
    }
    if m.tets.len() >= mesh::order::AUTO_REORDER_TETS {
        mesh::order::reorder(&mut m);
    }
    Ok(m)
}

/// The region codes a mesh file stores, with the operations behind them.
pub struct StoredCodes {
    /// Region code per tet, in file order.
    pub codes: Vec<u64>,
    /// Operations: the length of the file's code strings when it says, else as many
    /// as the largest code needs.
    pub ops: usize,
    /// The operations' `--op` forms when the file keeps them (a partitioned `.vtu`'s
    /// legend), else empty.
    pub labels: Vec<String>,
}

impl StoredCodes {
    /// One label per operation (empty where the file names none).
    fn labels_per_op(&self) -> Vec<String> {
        let mut labels = self.labels.clone();
        labels.resize(self.ops, String::new());
        labels
    }
}

/// Loads a mesh file in file order with its region codes, if it has them, the
/// number of operations behind them and the operations' labels.
fn load_mesh_codes(path: &Path) -> Result<(TetMesh, Option<StoredCodes>)> {
    let t = Instant::now();
    let raw = io::read_tet_mesh_raw(path)?;
    let (ops, labels) = (raw.code_ops, raw.code_labels.clone());
    let (m, rep, codes) = io::assemble(raw, path)?;
    if rep.flipped > 0 {
        tracing::info!(
            "{}: flipped {} negatively oriented tets",
            path.display(),
            rep.flipped
        );
    }
    tracing::info!(
        "{}: {} vertices, {} tets in {:.0} ms",
        path.display(),
        m.positions.len(),
        m.tets.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let stored = codes.map(|codes| {
        let needed = codes
            .iter()
            .map(|c| 64 - c.leading_zeros() as usize)
            .max()
            .unwrap_or(0);
        let ops = if ops > 0 {
            ops
        } else {
            needed.max(labels.len()).max(1)
        };
        StoredCodes { codes, ops, labels }
    });
    Ok((m, stored))
}

/// A mesh file as a partition: its stored regions when it has region codes (see
/// [`stored_partition`]), else the whole mesh (reordered when large). Also says
/// whether the regions came from the file.
pub fn load_partition(path: &Path, tol: Tolerances) -> Result<(Partition, bool)> {
    let (mut mesh, stored) = load_mesh_codes(path)?;
    match stored {
        Some(s) => Ok((stored_partition(path, mesh, s, tol)?, true)),
        None => {
            if mesh.tets.len() >= mesh::order::AUTO_REORDER_TETS {
                mesh::order::reorder(&mut mesh);
            }
            Ok((Partition::new(mesh, tol)?, false))
        }
    }
}

/// The partition of `path`'s stored codes: one stored operation per character of
/// its code strings (see [`Partition::from_stored_codes`]), in file order.
fn stored_partition(
    path: &Path,
    mesh: TetMesh,
    s: StoredCodes,
    tol: Tolerances,
) -> Result<Partition> {
    let labels = s.labels_per_op();
    let part = Partition::from_stored_codes(mesh, s.codes, labels, tol)
        .with_context(|| path.display().to_string())?;
    tracing::info!(
        "{}: {} region(s) over {} operation(s) from the file's codes",
        path.display(),
        partition::region::region_stats(&part).len(),
        part.ops.len()
    );
    Ok(part)
}

/// The built-in phantom's mesh.
pub fn phantom_mesh(tets: usize) -> Result<TetMesh> {
    let t = Instant::now();
    let p = {
        let _spinner = progress::Progress::new(
            0,
            &format!("generating a phantom of about {tets} tets"),
            tets >= 1_000_000,
        );
        phantom::generate(&phantom::PhantomParams { target_tets: tets })?
    };
    tracing::info!(
        "phantom: {} tets in {:.0} ms",
        p.mesh.tets.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    Ok(p.mesh)
}

fn mesh_cmd(m: MeshCmd) -> Result<ExitCode> {
    match m {
        MeshCmd::Info { file, json } if io::is_surface_file(&file) => {
            let info = surface_info(&io::read_surface(&file)?);
            if json {
                say!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print_surface_info(&file, &info);
            }
            Ok(ExitCode::SUCCESS)
        }
        MeshCmd::Info { file, json } if io::is_centerline_file(&file) => {
            let info = centerline_info(&io::read_centerline(&file)?);
            if json {
                say!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                say!("{} (vessel centerline)", file.display());
                for (k, v) in info.as_object().into_iter().flatten() {
                    say!("  {k:<20}{v}");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        MeshCmd::Validate { file, json } if io::is_surface_file(&file) => {
            let info = surface_info(&io::read_surface(&file)?);
            let closed = info["closed"].as_bool() == Some(true);
            if json {
                say!("{}", serde_json::to_string_pretty(&info)?);
            } else if closed {
                say!(
                    "{}: valid — closed, consistently oriented surface of {} triangles enclosing {:.6}",
                    file.display(),
                    info["triangles"],
                    info["enclosed_volume"].as_f64().unwrap_or(0.0)
                );
            } else {
                let e = &info["edges"];
                say!(
                    "{}: INVALID (not a closed, consistently oriented surface)",
                    file.display()
                );
                say!(
                    "  - {} boundary edge(s), {} non-manifold edge(s), {} misoriented edge(s), {} degenerate triangle(s)",
                    e["boundary"], e["non_manifold"], e["misoriented"], e["degenerate"]
                );
            }
            Ok(if closed {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        MeshCmd::Convert {
            input,
            output,
            encoding,
        } if io::is_surface_file(&input) || io::is_surface_file(&output) => {
            if !(io::is_surface_file(&input) && io::is_surface_file(&output)) {
                bail!(
                    "{} → {}: a surface converts to a surface ({}) and a tet mesh to a tet mesh ({})",
                    input.display(),
                    output.display(),
                    io::SURFACE_EXTENSIONS,
                    io::TET_EXTENSIONS
                );
            }
            if encoding.any() {
                bail!("--binary, --compress and --msh22 apply to tet meshes; a surface's encoding follows its extension");
            }
            let surface = io::read_surface(&input)?;
            io::write_surface(&output, &surface)?;
            say!(
                "wrote {} ({} triangles)",
                output.display(),
                surface.triangles.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        MeshCmd::Info { file, json } => {
            let (mesh, stored) = load_mesh_codes(&file)?;
            let mut info = mesh_info(&mesh);
            if let Some(s) = stored {
                let part = stored_partition(&file, mesh, s, Tolerances::default())?;
                info["regions"] = region_info(&part);
                info["operations"] = part.ops.iter().map(|o| o.label.clone()).collect();
            }
            if json {
                say!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print_info(&file, &info);
            }
            Ok(ExitCode::SUCCESS)
        }
        MeshCmd::Validate { file, json } => {
            // Unchecked: duplicate tets are one of the problems validate reports.
            let (mesh, _, _) = io::assemble_unchecked(io::read_tet_mesh_raw(&file)?, &file)?;
            let rep = mesh::validate::validate(&mesh);
            if json {
                say!("{}", serde_json::to_string_pretty(&rep)?);
            } else if rep.is_valid() {
                say!(
                    "{}: valid — {} vertices, {} tets, {} boundary triangles, volume {:.6}",
                    file.display(),
                    rep.vertices,
                    rep.tets,
                    rep.boundary_faces,
                    rep.volume
                );
            } else {
                say!("{}: INVALID", file.display());
                for p in &rep.problems {
                    say!("  - {p}");
                }
            }
            Ok(if rep.is_valid() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        MeshCmd::Phantom { tets, out, vessels } => {
            let p = phantom::generate(&phantom::PhantomParams { target_tets: tets })?;
            io::write_tet_mesh(&out, &p.mesh, io::CellData::default())?;
            say!(
                "wrote {}: {} vertices, {} tets, {:.1} mL",
                out.display(),
                p.mesh.positions.len(),
                p.mesh.tets.len(),
                p.mesh.volume() / 1000.0
            );
            if let Some(v) = vessels {
                let mut all = resect::geom::TriSurface::default();
                for s in &p.vessels {
                    all.append(s);
                }
                io::write_surface(&v, &all)?;
                say!(
                    "wrote {} ({} vessel surfaces)",
                    v.display(),
                    p.vessels.len()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        MeshCmd::Convert {
            input,
            output,
            encoding,
        } => {
            let options = encoding.options(&output)?;
            let (mesh, stored) = load_mesh_codes(&input)?;
            let Some(s) = stored else {
                io::write_tet_mesh_with(&output, &mesh, io::CellData::default(), &options)?;
                say!("wrote {}", output.display());
                return Ok(ExitCode::SUCCESS);
            };
            // The regions and operations go on (a .vtu's legend; the others keep
            // the number of operations).
            let part = stored_partition(&input, mesh, s, Tolerances::default())?;
            let stats = partition::region::region_stats(&part);
            let labels = part.ops.iter().map(|o| o.label.clone()).collect();
            let legend = legend(&stats, labels, None);
            let cells = io::CellData {
                code: Some(&part.codes),
                ops: part.ops.len(),
                legend: Some(&legend),
            };
            io::write_tet_mesh_with(&output, &part.mesh, cells, &options)?;
            say!("wrote {} (with region codes)", output.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Tets and volume per region of a partition read from a file's codes, as the
/// partition report lists them (the report's code strings and volumes), and the
/// operations' labels when the file keeps them.
fn region_info(part: &Partition) -> serde_json::Value {
    let ops = part.ops.len();
    partition::region::region_stats(part)
        .into_iter()
        .map(|r| {
            serde_json::json!({
                "code": partition::region::code_string(r.code, ops),
                "tets": r.tets,
                "volume": r.volume,
                "volume_ml": r.volume / 1000.0,
            })
        })
        .collect()
}

/// Figures of a triangle surface for `mesh info` / `mesh validate`.
/// Counts, bounds, length and radius range of a centerline (`mesh info FILE.vtp`).
fn centerline_info(c: &io::Centerline) -> serde_json::Value {
    let bb = resect::geom::Aabb::from_points(&c.points);
    let length: f64 = c
        .segments()
        .map(|[a, b]| resect::geom::dist(c.points[a as usize], c.points[b as usize]))
        .sum();
    let radius = c.radius.as_ref().map(|r| {
        let lo = r.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = r.iter().copied().fold(0.0, f64::max);
        serde_json::json!({"array": c.radius_array, "min": lo, "max": hi})
    });
    serde_json::json!({
        "points": c.points.len(),
        "lines": c.lines.len(),
        "segments": c.segments().count(),
        "skipped_verts": c.ignored_verts,
        "bounds": {"min": bb.min, "max": bb.max},
        "length": length,
        "radius": radius,
    })
}

fn surface_info(s: &resect::geom::TriSurface) -> serde_json::Value {
    let bb = s.bounds();
    let edges = s.edge_report();
    serde_json::json!({
        "vertices": s.positions.len(),
        "triangles": s.triangles.len(),
        "bounds": {"min": bb.min, "max": bb.max, "diagonal": bb.diagonal()},
        "area": s.area(),
        "enclosed_volume": s.volume(),
        "closed": edges.is_closed(),
        "edges": edges,
    })
}

fn print_surface_info(file: &Path, v: &serde_json::Value) {
    say!("{} (triangle surface)", file.display());
    say!("  vertices            {}", v["vertices"]);
    say!("  triangles           {}", v["triangles"]);
    say!("  bounds min          {}", v["bounds"]["min"]);
    say!("  bounds max          {}", v["bounds"]["max"]);
    say!(
        "  area                {:.3}",
        v["area"].as_f64().unwrap_or(0.0)
    );
    let closed = v["closed"].as_bool() == Some(true);
    say!(
        "  enclosed volume     {:.3}{}",
        v["enclosed_volume"].as_f64().unwrap_or(0.0),
        if closed {
            ""
        } else {
            " (not closed: only indicative)"
        }
    );
    let e = &v["edges"];
    say!(
        "  closed              {} ({} edges: {} boundary, {} non-manifold, {} misoriented; {} degenerate triangles)",
        if closed { "yes" } else { "no" },
        e["edges"],
        e["boundary"],
        e["non_manifold"],
        e["misoriented"],
        e["degenerate"]
    );
}

/// Figures printed by `resect mesh info`.
pub fn mesh_info(mesh: &TetMesh) -> serde_json::Value {
    let (adj, _) = mesh::Adjacency::build(mesh);
    let q = mesh::quality::summarize(mesh, None);
    let bb = mesh.bounds();
    let vol = mesh.volume();
    serde_json::json!({
        "vertices": mesh.positions.len(),
        "tets": mesh.tets.len(),
        "boundary_triangles": adj.boundary_faces().len(),
        "bounds": {"min": bb.min, "max": bb.max, "diagonal": bb.diagonal()},
        "volume": vol,
        "volume_ml": vol / 1000.0,
        "boundary_area": mesh::quality::boundary_area(mesh, &adj),
        "materials": mesh.material_counts(),
        "quality": q,
    })
}

fn print_info(file: &Path, v: &serde_json::Value) {
    say!("{}", file.display());
    say!("  vertices            {}", v["vertices"]);
    say!("  tets                {}", v["tets"]);
    say!("  boundary triangles  {}", v["boundary_triangles"]);
    say!("  bounds min          {}", v["bounds"]["min"]);
    say!("  bounds max          {}", v["bounds"]["max"]);
    say!(
        "  volume              {:.3} mm³ = {:.3} mL (if units are mm)",
        v["volume"].as_f64().unwrap_or(0.0),
        v["volume_ml"].as_f64().unwrap_or(0.0)
    );
    say!(
        "  boundary area       {:.3}",
        v["boundary_area"].as_f64().unwrap_or(0.0)
    );
    say!("  materials (id, tets) {}", v["materials"]);
    if let Some(ops) = v["operations"].as_array() {
        for (k, op) in ops.iter().enumerate() {
            let op = op.as_str().unwrap_or("");
            let op = if op.is_empty() {
                "(not named in the file)"
            } else {
                op
            };
            say!("  operation {k}           {op}");
        }
    }
    if let Some(regions) = v["regions"].as_array() {
        say!("  regions (code from the file: tets, volume)");
        for r in regions {
            say!(
                "    region {}: {} tets, {:.3} mL",
                r["code"].as_str().unwrap_or(""),
                r["tets"],
                r["volume"].as_f64().unwrap_or(0.0) / 1000.0
            );
        }
    }
    let q = &v["quality"];
    say!(
        "  dihedral angles     {:.3}° … {:.3}°",
        q["min_dihedral_deg"].as_f64().unwrap_or(0.0),
        q["max_dihedral_deg"].as_f64().unwrap_or(0.0)
    );
    say!("  quality ({})", q["measure"].as_str().unwrap_or(""));
    say!(
        "    min {:.4}  mean {:.4}",
        q["min_quality"].as_f64().unwrap_or(0.0),
        q["mean_quality"].as_f64().unwrap_or(0.0)
    );
    if let Some(h) = q["quality_histogram"].as_array() {
        let total: u64 = h.iter().filter_map(|x| x.as_u64()).sum::<u64>().max(1);
        for (i, c) in h.iter().enumerate() {
            let c = c.as_u64().unwrap_or(0);
            let bar = "#".repeat(((c as f64 / total as f64) * 50.0).round() as usize);
            say!(
                "    [{:.1}, {:.1}) {:>9} {}",
                i as f64 / 10.0,
                (i + 1) as f64 / 10.0,
                c,
                bar
            );
        }
    }
    say!(
        "  slivers (dihedral < {}°) {}",
        mesh::quality::SLIVER_DIHEDRAL_DEG,
        q["slivers"]
    );
}

/// The legend a partitioned .vtu carries: regions as the report lists them, the
/// operations in their --op form (a bent grid's or a fileless surface's written as
/// OBJ beside `out`) and the tolerances.
fn legend(
    stats: &[partition::region::RegionStats],
    ops: Vec<String>,
    tol: Option<&Tolerances>,
) -> io::Legend {
    let tolerances = tol
        .and_then(|t| serde_json::to_value(t).ok())
        .and_then(|v| v.as_object().cloned())
        .unwrap_or_default()
        .into_iter()
        .filter_map(|(k, v)| Some((k, v.as_f64()?)))
        .collect();
    io::Legend {
        regions: stats
            .iter()
            .map(|r| io::RegionLegend {
                code: r.code,
                tets: r.tets,
                volume: r.volume,
            })
            .collect(),
        ops,
        tolerances,
    }
}

/// The mesh `partition` works on and how a plan names it: the argument, else the
/// plan's own mesh, else the phantom.
fn partition_mesh(
    a: &PartitionArgs,
    plan: Option<&plan_args::Loaded>,
) -> Result<(String, TetMesh)> {
    if let Some(p) = &a.mesh {
        return Ok((plan_args::mesh_spec_of_path(p), load_mesh(p)?));
    }
    let spec = plan.map_or(format!("phantom:{}", a.phantom_tets), |l| {
        l.mesh_spec().to_string()
    });
    let mesh = spec_mesh(&spec)?;
    Ok((spec, mesh))
}

/// The mesh a plan names: `phantom:N` or a file.
fn spec_mesh(spec: &str) -> Result<TetMesh> {
    match spec.strip_prefix("phantom:") {
        Some(n) => phantom_mesh(n.parse().with_context(|| {
            format!("the plan's mesh '{spec}': expected phantom:N with N a tet count")
        })?),
        None => load_mesh(Path::new(spec)),
    }
}

/// The plan `partition` applies: the opened plan's (or an empty one) with `tools`
/// added in its active strategy.
fn partition_history(plan: Option<&plan_args::Loaded>, tools: Vec<Tool>) -> Result<History> {
    let mut history = plan.map_or_else(History::default, |l| l.opened.doc.history.clone());
    for tool in tools {
        history.edit(|p| {
            p.pending = Some(tool);
            p.commit_pending()
        })?;
    }
    Ok(history)
}

/// Stores how `--hide` and `--ghost` show the regions of `part` in the plan's trunk
/// view and its active strategy, refusing a pattern that matches no region.
fn store_visibility(a: &PartitionArgs, part: &Partition, history: &mut History) -> Result<()> {
    use resect::plan::Visibility;
    if a.hide.is_empty() && a.ghost.is_empty() {
        return Ok(());
    }
    let ops = part.ops.len();
    let codes: Vec<u64> = partition::region::region_stats(part)
        .iter()
        .map(|r| r.code)
        .collect();
    let patterns = patterns::hide_and_ghost(&a.hide, &a.ghost);
    let unmatched: Vec<String> = patterns
        .iter()
        .flat_map(|p| p.unmatched(&codes, ops))
        .collect();
    if !unmatched.is_empty() {
        bail!("{}", unmatched.join("; "));
    }
    let [hide, ghost] = [patterns[0].parse(ops)?, patterns[1].parse(ops)?];
    history.amend(|plan| {
        let active = plan.active;
        for view in std::iter::once(None).chain(active.map(Some)) {
            plan.active = view;
            for &c in &codes {
                let key = plan.key(c);
                if hide.contains(c) {
                    plan.set_visibility(key, Visibility::Hidden);
                } else if ghost.contains(c) {
                    plan.set_visibility(key, Visibility::Ghosted);
                }
            }
        }
        plan.active = active;
    });
    Ok(())
}

fn partition_cmd(a: PartitionArgs) -> Result<ExitCode> {
    // A typo in a tool fails before the mesh is loaded.
    let extra = Tool::parse_all(&a.ops)?;
    if a.anatomy.any() && a.plan.save_plan.is_none() {
        bail!("--tumour and --vessels are stored in the plan: give --save-plan FILE (resect report takes them too)");
    }
    if !(a.hide.is_empty() && a.ghost.is_empty()) && a.plan.save_plan.is_none() {
        bail!("--hide and --ghost are stored in the plan: give --save-plan FILE");
    }
    let loaded = a.plan.open()?;
    let opened = loaded.as_ref().map(|l| l.path.as_path());
    if let Some(target) = &a.plan.save_plan {
        resect::plan::journal::check_target(target, opened)?;
    }
    let history = partition_history(loaded.as_ref(), extra)?;
    let tools = history.plan().tools();
    let write_options = match &a.out {
        Some(out) => a.encoding.options(out)?,
        None if a.encoding.any() => {
            bail!("--binary, --compress and --msh22 shape --out; give --out FILE")
        }
        None => io::TetWriteOptions::default(),
    };
    let t0 = Instant::now();
    let (spec, mesh) = partition_mesh(&a, loaded.as_ref())?;
    let mesh_forced = match &loaded {
        Some(l) => l.check_mesh(&spec, &mesh, a.plan.force)?,
        None => None,
    };
    let mut plan_doc = match &a.plan.save_plan {
        Some(p) => {
            let info = plan_args::MeshInfo::of(&spec, &mesh);
            let mut doc = plan_args::document(loaded.as_ref(), &info, history);
            a.anatomy.add_to(&mut doc.header.anatomy)?;
            plan_args::store_relative(&mut doc.header.anatomy, p);
            Some((p, doc))
        }
        None => None,
    };
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut tol = Tolerances::default();
    if let Some(s) = a.snap {
        if !(0.0..0.5).contains(&s) {
            bail!("--snap {s}: expected a fraction in [0, 0.5)");
        }
        tol.snap_fraction = s;
    }
    let input = (mesh.positions.len(), mesh.tets.len(), mesh.volume());
    let big = mesh.tets.len() >= 1_000_000;
    let mut part = Partition::new(mesh, tol)?;
    let bar = progress::Progress::new(tools.len() as u64, "partitioning", tools.len() > 1 || big);
    for (k, tool) in tools.iter().enumerate() {
        let st = part.apply(tool)?;
        bar.step();
        bar.suspend(|| {
            let total = st
                .timings_ms
                .iter()
                .find(|(n, _)| n == "total")
                .map_or(0.0, |x| x.1);
            say!(
                "op {k}: {} — split {} tets into {}, {} new vertices, {} snapped, degenerate {:.2} %, inside {:.2} mL, {:.1} ms{}",
                tool.describe(),
                st.tets_split,
                st.tets_created,
                st.vertices_created,
                st.vertices_snapped,
                st.degenerate_share * 100.0,
                st.inside_volume / 1000.0,
                total,
                if st.misses_mesh { format!(" ({})", st.note) } else { String::new() }
            );
            if st.refine.edges_split > 0 || st.refine.limit_hit {
                say!(
                    "op {k}: refined {} edges in {} rounds{}",
                    st.refine.edges_split,
                    st.refine.rounds,
                    if st.refine.limit_hit {
                        format!(
                            "; stopped at a limit with {} tets still deviating more than max_deviation (cut approximately)",
                            st.refine.unresolved
                        )
                    } else {
                        String::new()
                    }
                );
            }
        });
    }
    drop(bar);
    if let Some((_, doc)) = &mut plan_doc {
        store_visibility(&a, &part, &mut doc.history)?;
    }
    let t_ex = Instant::now();
    let iface = partition::interface::extract_set(&part, &RegionSet::all());
    let extract_ms = t_ex.elapsed().as_secs_f64() * 1e3;
    let mut timings = vec![
        ("load".to_string(), load_ms),
        ("extract_all".to_string(), extract_ms),
    ];
    let stats = partition::region::region_stats(&part);
    for r in &stats {
        say!(
            "region {}: {} tets, {:.3} mL",
            partition::region::code_string(r.code, part.ops.len()),
            r.tets,
            r.volume / 1000.0
        );
    }
    tracing::debug!(
        "interface of all regions: {} triangles",
        iface.triangles.len()
    );
    let hash = resect::plan::hash::partition_hash(&part);
    say!("partition hash {hash}");
    if let Some((path, doc)) = &plan_doc {
        // A damaged journal (--force) is the opened file's own.
        let damaged = loaded
            .as_ref()
            .is_some_and(|l| l.opened.damaged && resect::plan::journal::same_file(&l.path, path));
        resect::plan::journal::write_new(path, doc, damaged)?;
        say!("wrote the plan {}", path.display());
    }
    if let Some(out) = &a.out {
        let t = Instant::now();
        let ops = resect::plan::op_forms::op_forms(
            &tools,
            &resect::plan::op_forms::OpFiles::beside(out),
        )?;
        let legend = legend(&stats, ops, Some(&tol));
        let cells = io::CellData {
            code: Some(&part.codes),
            ops: part.ops.len(),
            legend: Some(&legend),
        };
        io::write_tet_mesh_with(out, &part.mesh, cells, &write_options)?;
        timings.push(("write".into(), t.elapsed().as_secs_f64() * 1e3));
        say!("wrote {}", out.display());
    }
    if let Some(r) = &a.report {
        let mut rep = partition::report::build(&part, input, &timings);
        rep["partition_hash"] = hash.clone().into();
        if let Some(forced) = mesh_forced {
            rep["mesh_forced"] = forced;
        }
        std::fs::write(r, serde_json::to_string_pretty(&rep)?)
            .with_context(|| r.display().to_string())?;
        say!("wrote {}", r.display());
    }
    Ok(ExitCode::SUCCESS)
}
