//! `resect mirror` (the desktop window: mouse and keys stand in for pen and panel)
//! and `resect record` (the same, writing the emulated devices to a pose file).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;

use resect::app::client::{Client, ClientOptions, FrameOut};
use resect::app::frames::{run_frames, FrameTarget, Tick, WindowPanelInput};
use resect::interact::desktop::{DesktopEmulation, MouseButton};
use resect::interact::panel::Command;
use resect::interact::pose_file::{Header, PoseWriter, Sample};
use resect::interact::{InputFrame, ToolKind};
use resect::partition::region::RegionSet;
use resect::plan::{History, Plan, Visibility};
use resect::render::{self, DesktopWindow, Renderer};

use super::plan_args;
use super::render::{
    load_scene_base, renderer_options, visibility_patterns, SceneArgs, StoredRegions,
};

/// Arguments of `resect mirror`.
#[derive(Args, Debug)]
pub struct MirrorArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Close after this many frames (for scripted runs).
    #[arg(long)]
    pub frames: Option<u64>,
    /// On closing, wait for running jobs and write the plan, the view and the
    /// clinical figures here (JSON, the `plan`, `view` and `figures` of a replay's
    /// report).
    #[arg(long)]
    pub report: Option<PathBuf>,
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
}

/// Arguments of `resect record`.
#[derive(Args, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    pub mirror: MirrorArgs,
    /// The pose file to write.
    #[arg(long)]
    pub out: PathBuf,
}

const TITLE: &str = "resect — mirror (left: pen tip · right: scale (grid: falloff) · Shift/middle drag: orbit · wheel: pen depth · Ctrl+wheel: zoom · 1–6: tools · P: partition · Ctrl+Z/Y: undo/redo · Esc: quit)";

/// The `--hide` and `--ghost` options: their sets and, to report patterns that match
/// no region, their text.
struct InitialView {
    hidden: RegionSet,
    ghosted: RegionSet,
    args: SceneArgs,
}

impl InitialView {
    /// Gives the sets to the client's first partition as commands with the next
    /// frame's input (so a recording carries them); a pattern that matches no region
    /// is reported on stderr (the window stays open: the panel can fix it).
    fn apply(self, client: &Client, emu: &mut DesktopEmulation) {
        let ops = client.plan().ops.len();
        let codes: Vec<u64> = client.snapshot().regions.iter().map(|r| r.code).collect();
        for p in visibility_patterns(&self.args) {
            for msg in p.unmatched(&codes, ops) {
                tracing::warn!("{msg}");
            }
        }
        for (set, mode) in [
            (self.hidden, Visibility::Hidden),
            (self.ghosted, Visibility::Ghosted),
        ] {
            let keys = client.keys_where(|c| set.contains(c));
            if !keys.is_empty() {
                emu.command(Command::SetVisibilityMany { keys, mode });
            }
        }
    }
}

/// The desktop mirror as the shared loop's frame target: the window paces frames
/// and shows them, the mouse and keys (the desktop emulation) are the pose source,
/// the panel is drawn flat over the window.
struct Mirror {
    window: DesktopWindow,
    renderer: Renderer,
    emu: DesktopEmulation,
    start: Instant,
    frames: Option<u64>,
    quit: bool,
    writer: Option<PoseWriter>,
    last_t: f64,
    /// `--hide` / `--ghost`, applied once the first partition is in.
    initial: Option<InitialView>,
    /// The client was settled at the previous frame.
    settled: bool,
    /// The snapshot drawn at the previous frame.
    snapshot_seen: u64,
    /// The frame being made is a sync point of the recording.
    sync: bool,
    error: Option<std::io::Error>,
}

impl FrameTarget for Mirror {
    type Source = DesktopEmulation;
    type Error = render::RenderError;

    fn next(&mut self, client: &mut Client) -> Result<Tick, render::RenderError> {
        for e in self.window.pump(&mut self.renderer)? {
            self.window_event(&e);
        }
        let presented = self.window.stats().frames;
        let done = self.frames.is_some_and(|n| presented >= n);
        if self.window.closed() || self.quit || done || self.error.is_some() {
            return Ok(Tick::End);
        }
        let Some(size) = self.window.begin_frame(&mut self.renderer)? else {
            return Ok(Tick::Wait);
        };
        self.emu.size = size;
        self.emu.set_focus(client.pending_focus());
        let t = self.start.elapsed().as_secs_f64().max(self.last_t + 1e-6);
        self.last_t = t;
        // Settled now (a job's result taken up) after a job ran: the recorded sample
        // is a sync point, so a replay meets the same plan and snapshot here.
        let settled = client.poll_settled();
        let snapshot = client.snapshot().id;
        // A job may start and end between two samples: a new snapshot counts too.
        self.sync = settled && (!self.settled || snapshot != self.snapshot_seen);
        self.settled = settled;
        self.snapshot_seen = snapshot;
        if settled {
            if let Some(initial) = self.initial.take() {
                initial.apply(client, &mut self.emu);
            }
        }
        Ok(Tick::Frame { t, draw: true })
    }

    fn source(&mut self) -> &mut DesktopEmulation {
        &mut self.emu
    }

    fn window_panel(&mut self) -> Option<WindowPanelInput> {
        let rect = self.emu.window_panel().expect("docked in run").rect();
        Some((rect, self.emu.take_panel_events()))
    }

    fn show(
        &mut self,
        _client: &Client,
        input: &InputFrame,
        out: &FrameOut,
    ) -> Result<(), render::RenderError> {
        if let Some(w) = &mut self.writer {
            // The panel's clicks first, as the client applied them: a replay, with no
            // panel to click, applies the same commands in the same order.
            let mut commands = out.window_commands.clone();
            commands.extend(input.commands.iter().cloned());
            let s = Sample {
                t: input.t,
                head: input.head,
                pen: input.pen,
                panel: input.panel,
                buttons: input.buttons,
                sync: self.sync,
                commands,
            };
            if let Err(e) = w.push(&s) {
                self.error = Some(e);
            }
        }
        self.window.present(&mut self.renderer, &out.scene, None)
    }
}

impl Mirror {
    /// The mouse and keys.
    fn window_event(&mut self, e: &winit::event::WindowEvent) {
        use winit::event::{ElementState, MouseScrollDelta, WindowEvent};
        use winit::keyboard::{Key, NamedKey};
        match e {
            WindowEvent::CursorMoved { position, .. } => {
                self.emu.mouse_moved(position.x as f32, position.y as f32)
            }
            WindowEvent::ModifiersChanged(m) => {
                self.emu.shift = m.state().shift_key();
                self.emu.ctrl = m.state().control_key();
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let b = match button {
                    winit::event::MouseButton::Left => MouseButton::Left,
                    winit::event::MouseButton::Right => MouseButton::Right,
                    winit::event::MouseButton::Middle => MouseButton::Middle,
                    _ => return,
                };
                self.emu.mouse_button(b, *state == ElementState::Pressed);
            }
            WindowEvent::MouseWheel { delta, .. } => self.emu.wheel(match delta {
                MouseScrollDelta::LineDelta(_, y) => *y,
                MouseScrollDelta::PixelDelta(p) => (p.y / 40.0) as f32,
            }),
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                let cmd = match &event.logical_key {
                    Key::Named(NamedKey::Escape) => {
                        self.quit = true;
                        None
                    }
                    Key::Named(NamedKey::Delete) => Some(Command::DiscardTool),
                    Key::Character(s) => match (s.to_lowercase().as_str(), self.emu.ctrl) {
                        ("z", true) => Some(Command::Undo),
                        ("y", true) => Some(Command::Redo),
                        ("p", _) => Some(Command::Partition),
                        (d, false) => d
                            .parse::<usize>()
                            .ok()
                            .and_then(|k| ToolKind::ALL.get(k.wrapping_sub(1)).copied())
                            .map(Command::AddTool),
                        _ => None,
                    },
                    _ => None,
                };
                if let Some(c) = cmd {
                    // With the next frame's input, so a recording carries it.
                    self.emu.command(c);
                }
            }
            _ => {}
        }
    }
}

/// The scene to load when a plan names its mesh and the command line does not.
fn scene_for_plan(scene: &SceneArgs, loaded: Option<&plan_args::Loaded>) -> Result<SceneArgs> {
    let mut scene = scene.clone();
    if let (None, Some(l)) = (&scene.mesh, loaded) {
        match l.mesh_spec().strip_prefix("phantom:") {
            Some(n) => {
                scene.phantom_tets = n.parse().with_context(|| {
                    format!("the plan's mesh '{}': expected phantom:N", l.mesh_spec())
                })?
            }
            None => scene.mesh = Some(PathBuf::from(l.mesh_spec())),
        }
    }
    Ok(scene)
}

fn run(a: MirrorArgs, record: Option<PathBuf>) -> Result<ExitCode> {
    plan_args::refuse_scene_options(&a.plan, &a.scene.ops, &a.scene.hide, &a.scene.ghost)?;
    let mut loaded = a.plan.open()?;
    let a = MirrorArgs {
        scene: scene_for_plan(&a.scene, loaded.as_ref())?,
        ..a
    };
    let [hide, ghost] = visibility_patterns(&a.scene);
    let ops = a.scene.ops.len();
    let initial = InitialView {
        hidden: hide.parse(ops)?,
        ghosted: ghost.parse(ops)?,
        args: a.scene.clone(),
    };
    // A typo in a tool fails before the mesh is loaded.
    let plan = Plan::from_tools(resect::partition::Tool::parse_all(&a.scene.ops)?)?;
    let tool_surface = super::tool_surface::ToolSurfaceArgs::load(a.tool_surface.spec(None))?;
    let (base, vessels) = load_scene_base(&a.scene, StoredRegions::Ignored)?;
    let mesh_spec = match &a.scene.mesh {
        Some(p) => plan_args::mesh_spec_of_path(p),
        None => format!("phantom:{}", a.scene.phantom_tets),
    };
    if let Some(l) = &loaded {
        l.check_mesh(&mesh_spec, &base.mesh, a.plan.force)?;
    }
    let mut info = plan_args::MeshInfo::of(&mesh_spec, &base.mesh);
    let history = loaded
        .as_ref()
        .map_or_else(|| History::new(plan), |l| l.opened.doc.history.clone());
    let options = ClientOptions {
        tool_surface,
        ..ClientOptions::default()
    };
    let mut client = Client::with_history(base, history, options);
    client.set_cut_colors(a.scene.cut.colors()?);
    let target = a.plan.save_plan.clone().or(a.plan.plan.clone());
    a.anatomy
        .attach(&mut client, loaded.as_mut(), &mut info, a.plan.force)?;
    plan_args::start_autosave_opt(&mut client, target.as_deref(), loaded.as_ref(), &info)?;
    for v in &vessels {
        client.add_surface(v, resect::app::scene::VESSEL_COLOR);
    }
    let writer = match &record {
        Some(p) => {
            let note = match &a.plan.plan {
                Some(p) => format!(
                    "recorded in the desktop mirror, starting from the plan {} (replay with --plan)",
                    p.display()
                ),
                None => "recorded in the desktop mirror".into(),
            };
            let mut h = Header::new(Some(mesh_spec), Some(note));
            h.ops = a.scene.ops.clone();
            h.tool_surface = a.tool_surface.for_header();
            Some(PoseWriter::create(p, &h)?)
        }
        None => None,
    };
    let opts = render::WindowOptions {
        title: TITLE.into(),
        renderer: renderer_options(&a.scene.gpu),
        ..render::WindowOptions::default()
    };
    let window = DesktopWindow::connect(opts)?;
    let renderer = window.renderer()?;
    let mut emu = DesktopEmulation::default();
    emu.dock_panel(client.panel().pixels());
    let mut m = Mirror {
        window,
        renderer,
        emu,
        start: Instant::now(),
        frames: a.frames,
        quit: false,
        writer,
        last_t: -1.0,
        initial: Some(initial),
        settled: false,
        snapshot_seen: 0,
        sync: false,
        error: None,
    };
    let ran = run_frames(&mut client, &mut m, &mut |_, _| {});
    let stats = m.window.close(&mut m.renderer);
    ran?;
    plan_args::save_at_end(&mut client, target.is_some())?;
    if let Some(e) = m.error.take() {
        return Err(e).context("writing the pose file");
    }
    if let (Some(w), Some(p)) = (m.writer.take(), &record) {
        w.finish().with_context(|| p.display().to_string())?;
        say!("recorded {} frames to {}", stats.frames, p.display());
    }
    if let Some(path) = &a.report {
        write_report(&mut client, path)?;
    }
    say!(
        "mirror: {} frames presented, {} operations in the plan",
        stats.frames,
        client.plan().ops.len()
    );
    Ok(ExitCode::SUCCESS)
}

/// Waits until the client is settled and its figures are the plan's, then writes
/// its plan, view and figures to `path`.
fn write_report(client: &mut Client, path: &std::path::Path) -> Result<()> {
    let start = Instant::now();
    while !client.poll_settled() {
        anyhow::ensure!(
            start.elapsed().as_secs() < 600,
            "a partition job has not finished in 600 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let rep = serde_json::json!({
        "plan": resect::app::replay::plan_json(
            client.plan(),
            &resect::plan::op_forms::OpFiles::beside(path),
        )?,
        "view": resect::app::replay::view_json(client),
        "figures": super::session_anatomy::figures_json(client)?,
    });
    std::fs::write(path, serde_json::to_string_pretty(&rep)?)
        .with_context(|| path.display().to_string())
}

/// `resect mirror`.
pub fn mirror_cmd(a: MirrorArgs) -> Result<ExitCode> {
    run(a, None)
}

/// `resect record`.
pub fn record_cmd(a: RecordArgs) -> Result<ExitCode> {
    run(a.mirror, Some(a.out))
}
