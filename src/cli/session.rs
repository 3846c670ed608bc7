//! `resect replay` and `resect dev synth-sessions`: sessions driven by pose files.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

use resect::app::client::{Client, ClientOptions};
use resect::app::replay::{plan_json, replay, view_json, ReplayOptions};
use resect::app::synth::{Robot, SESSIONS, SESSION_MESH};
use resect::geom::Tolerances;
use resect::interact::pose_file::{PoseFile, PoseFileSource};
use resect::partition::{report, Partition};
use resect::plan::op_forms::OpFiles;
use resect::render::{Renderer, RendererOptions, Validation};

/// `resect replay`.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The pose file (see the README's "Pose files").
    pub session: PathBuf,
    /// Mesh file or `phantom:N`; default: the session's own mesh, else the phantom.
    pub mesh: Option<String>,
    /// Output directory for frames, report.json and frames.json.
    #[arg(long, default_value = "out/replay")]
    pub out: PathBuf,
    /// Save every N-th frame as PNG (0: only the last).
    #[arg(long, default_value_t = 30)]
    pub every: u64,
    /// Session frames per second (above 0, at most 1000).
    #[arg(long, default_value_t = 30.0, value_parser = parse_fps)]
    pub fps: f64,
    /// Frame size.
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Run the client without drawing (no GPU needed; frame times only).
    #[arg(long)]
    pub no_render: bool,
    /// GPU to use (substring of its name).
    #[arg(long)]
    pub gpu: Option<String>,
    /// --plan starts the session from a plan instead of the header's operations;
    /// --save-plan journals every change and writes the plan the replay ended with.
    #[command(flatten)]
    pub plan: super::plan_args::PlanArgs,
    /// The Surface button's surface (default: the one the pose file's header names).
    #[command(flatten)]
    pub tool_surface: super::tool_surface::ToolSurfaceArgs,
    /// Tumour and vessel surfaces the panel's figures measure (and the scene draws),
    /// besides the mesh's tumour materials and the plan's own files.
    #[command(flatten)]
    pub anatomy: super::plan_args::AnatomyArgs,
}

/// `resect dev synth-sessions`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Directory to write the sessions to.
    #[arg(long, default_value = "assets/sessions")]
    pub out: PathBuf,
}

/// Loads `phantom:N` or a mesh file as an unpartitioned partition.
pub fn base_partition(spec: &str) -> Result<Partition> {
    let mesh = match spec.strip_prefix("phantom:") {
        Some(n) => {
            let n: usize = n
                .replace('_', "")
                .parse()
                .with_context(|| format!("mesh '{spec}': expected phantom:N with N a tet count"))?;
            super::phantom_mesh(n)?
        }
        None => super::load_mesh(Path::new(spec))?,
    };
    Ok(Partition::new(mesh, Tolerances::default())?)
}

fn parse_fps(s: &str) -> std::result::Result<f64, String> {
    let fps: f64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a number of frames per second"))?;
    resect::app::replay::check_fps(fps)
}

/// `resect replay`.
pub fn replay_cmd(a: ReplayArgs) -> Result<ExitCode> {
    let size = super::parse_size("--size", &a.size)?;
    let file = PoseFile::read(&a.session)?;
    // The header's operations were checked when the file was read.
    let seed = resect::partition::Tool::parse_all(&file.header.ops)
        .with_context(|| format!("{}: header ops", a.session.display()))?;
    let plan = resect::plan::Plan::from_tools(seed)
        .with_context(|| format!("{}: header ops", a.session.display()))?;
    resect::app::replay::frame_count(file.duration(), a.fps)
        .map_err(anyhow::Error::msg)
        .with_context(|| a.session.display().to_string())?;
    let tool_surface = super::tool_surface::ToolSurfaceArgs::load(
        a.tool_surface.spec(file.header.tool_surface.as_deref()),
    )?;
    let mut loaded = a.plan.open()?;
    let spec = a
        .mesh
        .clone()
        .or_else(|| file.header.mesh.clone())
        .or_else(|| loaded.as_ref().map(|l| l.mesh_spec().to_string()))
        .unwrap_or_else(|| "phantom:100000".into());
    let base = base_partition(&spec)?;
    if let Some(l) = &loaded {
        l.check_mesh(&spec, &base.mesh, a.plan.force)?;
    }
    let mut info = super::plan_args::MeshInfo::of(&spec, &base.mesh);
    let history = loaded.as_ref().map_or_else(
        || resect::plan::History::new(plan),
        |l| l.opened.doc.history.clone(),
    );
    let input = (
        base.mesh.positions.len(),
        base.mesh.tets.len(),
        base.original_volume,
    );
    std::fs::create_dir_all(&a.out).with_context(|| a.out.display().to_string())?;
    let mut renderer = if a.no_render {
        None
    } else {
        Some(Renderer::new(RendererOptions {
            gpu_name: a.gpu.clone(),
            validation: Validation::FromEnv,
            ..RendererOptions::default()
        })?)
    };
    if let Some(r) = &renderer {
        r.check_offscreen_size(size.0, size.1)
            .with_context(|| format!("--size {}", a.size))?;
    }
    let options = ClientOptions {
        tool_surface,
        ..ClientOptions::default()
    };
    let mut client = Client::with_history(base, history, options);
    let target = a.plan.save_plan.as_deref();
    a.anatomy
        .attach(&mut client, loaded.as_mut(), &mut info, a.plan.force)?;
    super::plan_args::start_autosave_opt(&mut client, target, loaded.as_ref(), &info)?;
    let mut source = PoseFileSource::new(file);
    let opts = ReplayOptions {
        fps: a.fps,
        every: a.every,
        out: Some(a.out.clone()),
        size,
    };
    let t = std::time::Instant::now();
    let spinner =
        super::progress::Progress::new(0, &format!("replaying {}", a.session.display()), true);
    let outcome = replay(&mut client, &mut source, renderer.as_mut(), &opts)?;
    drop(spinner);
    super::plan_args::save_at_end(&mut client, target.is_some())?;
    let wall = t.elapsed().as_secs_f64();
    if let Some(r) = &renderer {
        let v = r.validation_report();
        anyhow::ensure!(
            v.errors == 0,
            "the Vulkan validation layer reported {} errors",
            v.errors
        );
    }
    let session = serde_json::json!({
        "file": a.session.display().to_string(),
        "mesh": spec,
        "frames": outcome.frames,
        "hold_frames": outcome.hold_frames,
        "frame_times_ms": outcome.frame_times_ms,
        "preview_ms": outcome.preview_ms,
        "log": client.log,
    });
    let report_path = a.out.join("report.json");
    let rep = session_report(&mut client, input, ("replay", wall), session, &report_path)?;
    if let Some(f) = client.figures() {
        say!(
            "clinical figures of {} views in {:.0} ms on the figures thread",
            f.views.len(),
            f.ms
        );
    }
    let plan = client.plan();
    std::fs::write(&report_path, serde_json::to_string_pretty(&rep)?)
        .with_context(|| report_path.display().to_string())?;
    let frames_path = a.out.join("frames.json");
    std::fs::write(&frames_path, serde_json::to_string_pretty(&outcome.drawn)?)
        .with_context(|| frames_path.display().to_string())?;
    let v = client.volumes();
    say!(
        "{}: {} frames ({} held for jobs), {} operations, {} drawn",
        a.session.display(),
        outcome.frames,
        outcome.hold_frames,
        plan.ops.len(),
        outcome.drawn.len()
    );
    say!(
        "resected {:.1} mL, remnant {:.1} mL ({:.1} %), tumour left {:.2} mL",
        v.resected / 1000.0,
        v.remnant / 1000.0,
        v.remnant_percent,
        v.tumour_in_remnant / 1000.0
    );
    let ft = outcome.frame_times_ms;
    say!(
        "client frame ms: idle p50 {:.2} p99 {:.2} ({} frames); during jobs p50 {:.2} p99 {:.2} ({} frames)",
        ft.idle.p50, ft.idle.p99, ft.idle.frames, ft.busy.p50, ft.busy.p99, ft.busy.frames
    );
    let pv = outcome.preview_ms;
    say!(
        "live previews: {} computed, p50 {:.1} ms, p99 {:.1} ms on the preview thread",
        pv.frames,
        pv.p50,
        pv.p99
    );
    say!(
        "wrote {} and {}",
        report_path.display(),
        frames_path.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The report of a session (the replay schema, also `resect xr`'s): the partition's
/// report of the client's settled snapshot, its plan and view, the clinical figures
/// of every view (waited for), and `session`. Tools without a form of their own go
/// beside `report_path` as OBJ (`report-op3.obj`).
pub(super) fn session_report(
    client: &mut Client,
    input: (usize, usize, f64),
    (mode, wall_s): (&str, f64),
    session: serde_json::Value,
    report_path: &Path,
) -> Result<serde_json::Value> {
    // First: waiting for the figures settles the partition jobs too.
    let figures = super::session_anatomy::figures_json(client)?;
    let snap = client.snapshot().clone();
    let mut rep = report::build(&snap.partition, input, &[(mode.into(), wall_s * 1e3)]);
    rep["plan"] = plan_json(client.plan(), &OpFiles::beside(report_path))?;
    rep["view"] = view_json(client);
    rep["figures"] = figures;
    rep["session"] = session;
    Ok(rep)
}

/// `resect dev synth-sessions`.
pub fn synth_cmd(a: SynthArgs) -> Result<ExitCode> {
    std::fs::create_dir_all(&a.out).with_context(|| a.out.display().to_string())?;
    for (name, note, script) in SESSIONS {
        let base = base_partition(SESSION_MESH)?;
        let mut robot = Robot::new(Client::new(base, ClientOptions::default()));
        script(&mut robot);
        let (file, client) = robot.finish(SESSION_MESH, note);
        let path = a.out.join(name);
        file.write(&path)?;
        say!(
            "wrote {} ({:.1} s, {} operations: {})",
            path.display(),
            file.duration(),
            client.plan().ops.len(),
            client.log.join("; ")
        );
    }
    Ok(ExitCode::SUCCESS)
}
