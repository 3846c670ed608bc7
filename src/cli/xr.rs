//! `resect xr`: the head-mounted mode on the active OpenXR runtime.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

use resect::app::client::{Client, ClientOptions};
use resect::interact::panel::Command;
use resect::plan::{Plan, Visibility};
use resect::xr::{profiles::Hands, XrOptions};

use super::render::{renderer_options, Patterns};
use super::session::{base_partition, session_report};

/// Arguments of `resect xr`.
#[derive(Args, Debug)]
pub struct XrArgs {
    /// Mesh file or `phantom:N` (default: the built-in phantom of 100,000 tets).
    pub mesh: Option<String>,
    /// Tools applied before the session starts (see `resect partition --help`).
    #[arg(long = "op")]
    pub ops: Vec<String>,
    /// Hide regions matching a code pattern (see `resect render --help`). Repeatable.
    #[arg(long)]
    pub hide: Vec<String>,
    /// Ghost regions matching a code pattern. Repeatable.
    #[arg(long)]
    pub ghost: Vec<String>,
    /// Hold the pen in the left hand (the panel in the right).
    #[arg(long)]
    pub left_handed: bool,
    /// Show the left eye in a desktop window too (needs a display: X11 or Wayland);
    /// closing the window ends the session.
    #[arg(long)]
    pub mirror: bool,
    /// Ask the runtime to end the session after this many frames.
    #[arg(long)]
    pub frames: Option<u64>,
    /// Read the submitted images back and write them (PNG per eye) and frames.json here.
    #[arg(long)]
    pub dump: Option<PathBuf>,
    /// With --dump: every N-th frame (at least 1).
    #[arg(long, default_value_t = 30)]
    pub every: u64,
    /// Where report.json goes (the replay's schema).
    #[arg(long, default_value = "out/xr")]
    pub out: PathBuf,
    /// The plan to start from and to autosave to (--save-plan defaults to --plan).
    #[command(flatten)]
    pub plan: super::plan_args::PlanArgs,
    /// The Surface button's surface.
    #[command(flatten)]
    pub tool_surface: super::tool_surface::ToolSurfaceArgs,
    /// Tumour and vessel surfaces the panel's figures measure (and the scene draws),
    /// besides the mesh's tumour materials and the plan's own files.
    #[command(flatten)]
    pub anatomy: super::plan_args::AnatomyArgs,
    #[command(flatten)]
    pub cut: super::render::CutColorArgs,
}

/// The plan, the view patterns and the client, checked before anything is loaded
/// where possible.
fn prepare(a: &XrArgs) -> Result<(Client, (usize, usize, f64), String)> {
    super::plan_args::refuse_scene_options(&a.plan, &a.ops, &a.hide, &a.ghost)?;
    let tools = resect::partition::Tool::parse_all(&a.ops)?;
    let ops = tools.len();
    let patterns = |option, values| Patterns { option, values };
    let hidden = patterns("--hide", &a.hide).parse(ops)?;
    let ghosted = patterns("--ghost", &a.ghost).parse(ops)?;
    let plan = Plan::from_tools(tools)?;
    let tool_surface = super::tool_surface::ToolSurfaceArgs::load(a.tool_surface.spec(None))?;
    anyhow::ensure!(
        a.every > 0,
        "--every 0: expected at least 1 (every N-th frame)"
    );
    let mut loaded = a.plan.open()?;
    let spec = a
        .mesh
        .clone()
        .or_else(|| loaded.as_ref().map(|l| l.mesh_spec().to_string()))
        .unwrap_or_else(|| "phantom:100000".into());
    let base = base_partition(&spec)?;
    if let Some(l) = &loaded {
        l.check_mesh(&spec, &base.mesh, a.plan.force)?;
    }
    let mut info = super::plan_args::MeshInfo::of(&spec, &base.mesh);
    let input = (
        base.mesh.positions.len(),
        base.mesh.tets.len(),
        base.original_volume,
    );
    let history = loaded.as_ref().map_or_else(
        || resect::plan::History::new(plan),
        |l| l.opened.doc.history.clone(),
    );
    let options = ClientOptions {
        tool_surface,
        ..ClientOptions::default()
    };
    let mut client = Client::with_history(base, history, options);
    client.set_cut_colors(a.cut.colors()?);
    let target = a.plan.save_plan.as_ref().or(a.plan.plan.as_ref());
    a.anatomy
        .attach(&mut client, loaded.as_mut(), &mut info, a.plan.force)?;
    super::plan_args::start_autosave_opt(
        &mut client,
        target.map(|p| p.as_path()),
        loaded.as_ref(),
        &info,
    )?;
    if !(a.hide.is_empty() && a.ghost.is_empty()) {
        // The patterns name regions of the first partition: wait for it.
        while !client.poll_settled() {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        for (set, mode) in [(hidden, Visibility::Hidden), (ghosted, Visibility::Ghosted)] {
            let keys = client.keys_where(|c| set.contains(c));
            if !keys.is_empty() {
                client.command(Command::SetVisibilityMany { keys, mode }, None);
            }
        }
    }
    Ok((client, input, spec))
}

/// `resect xr`.
pub fn xr_cmd(a: XrArgs) -> Result<ExitCode> {
    let (mut client, input, spec) = prepare(&a)?;
    std::fs::create_dir_all(&a.out).with_context(|| a.out.display().to_string())?;
    if let Some(d) = &a.dump {
        std::fs::create_dir_all(d).with_context(|| d.display().to_string())?;
    }
    let opts = XrOptions {
        hands: Hands::new(a.left_handed),
        frames: a.frames,
        dump: a.dump.clone().map(|d| (d, a.every)),
        renderer: renderer_options(&None),
        mirror: a.mirror,
    };
    let start = std::time::Instant::now();
    let outcome = resect::xr::run(&mut client, &opts)?;
    super::plan_args::save_at_end(
        &mut client,
        a.plan.plan.is_some() || a.plan.save_plan.is_some(),
    )?;
    let wall = start.elapsed().as_secs_f64();
    say!(
        "{}: {} frames ({} focused, {} drawn), profile {}; {}",
        outcome.runtime,
        outcome.frames,
        outcome.focused_frames,
        outcome.rendered_frames,
        outcome.profile.as_deref().unwrap_or("none"),
        outcome.ended
    );
    let ft = outcome.frame_times_ms;
    say!(
        "client frame ms: idle p50 {:.2} p99 {:.2} ({} frames); during jobs p50 {:.2} p99 {:.2} ({} frames)",
        ft.idle.p50, ft.idle.p99, ft.idle.frames, ft.busy.p50, ft.busy.p99, ft.busy.frames
    );
    let session = serde_json::json!({
        "mode": "xr",
        "mesh": spec,
        "runtime": outcome.runtime,
        "system": outcome.system,
        "vulkan": outcome.vulkan,
        "extensions": outcome.extensions,
        "profile": outcome.profile,
        "swapchain": outcome.swapchain,
        "frames": outcome.frames,
        "focused_frames": outcome.focused_frames,
        "rendered_frames": outcome.rendered_frames,
        "frame_times_ms": outcome.frame_times_ms,
        "ended": outcome.ended,
        "validation": { "errors": outcome.validation.0, "warnings": outcome.validation.1 },
        "mirror": outcome.mirror,
        "depth_layer": outcome.depth_layer,
        "log": client.log,
    });
    let report_path = a.out.join("report.json");
    let rep = session_report(&mut client, input, ("xr", wall), session, &report_path)?;
    std::fs::write(&report_path, serde_json::to_string_pretty(&rep)?)
        .with_context(|| report_path.display().to_string())?;
    if let Some(d) = &a.dump {
        let frames_path = d.join("frames.json");
        std::fs::write(&frames_path, serde_json::to_string_pretty(&outcome.dumped)?)
            .with_context(|| frames_path.display().to_string())?;
        say!("wrote {} frames into {}", outcome.dumped.len(), d.display());
    }
    let (errors, _) = outcome.validation;
    anyhow::ensure!(
        errors == 0,
        "the Vulkan validation layer reported {errors} errors: {}",
        outcome.validation_messages.join("; ")
    );
    let v = client.volumes();
    say!(
        "{} operations; resected {:.1} mL, remnant {:.1} mL ({:.1} %); wrote {}",
        client.plan().ops.len(),
        v.resected / 1000.0,
        v.remnant / 1000.0,
        v.remnant_percent,
        report_path.display()
    );
    Ok(ExitCode::SUCCESS)
}
