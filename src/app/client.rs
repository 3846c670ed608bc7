//! The client: one frame loop body shared by the headless replay, the desktop mirror
//! and (later) the XR mode. It owns the plan with its history, the job threads, the
//! current snapshot, the pen's interaction state and the panel, and turns one frame's
//! input into a [`Scene`].
//!
//! Never blocks: replies from the jobs are polled; a new snapshot replaces the drawn
//! one at the top of a frame; the organ's surface is rebuilt only when the snapshot or
//! the view changes.

use std::sync::Arc;

use glam::Vec3;

use super::cut_colors::{colour_cut, CutColors};
use super::gizmo;
use super::scene::{
    compact, draw_mode, organ_part, recolor, tool_gizmo, InnerSurface, OrganPart, GIZMO_COLOR,
    TUMOUR_COLOR,
};
use crate::interact::compare::{FiguresPanel, PanelTab};
use crate::interact::panel::{Command, JobStatus, PanelDriver, PanelModel};
use crate::interact::{
    Interaction, OrganSurface, PanelGeometry, Pose, Surroundings, WorldFromMesh,
};
use crate::jobs::figures::{FigureAnatomy, Figures, FiguresJob};
use crate::jobs::{JobOptions, Jobs, Preview, Reply, Snapshot};
use crate::partition::tool::Tool;
use crate::partition::Partition;
use crate::plan::journal::Autosave;
use crate::plan::{volumes, History, Plan, ViewRegion, Visibility, Volumes};
use crate::view::{Camera, DrawMode, PanelQuad, PanelUi, RegionStyle, Scene, SurfaceMesh};

/// Seconds between preview requests while a tool moves (≥ 10 Hz).
const PREVIEW_PERIOD_S: f64 = 0.08;
/// Opacity of ghosted regions.
pub const GHOST_ALPHA: f32 = 0.3;
/// Colour of the pen and the panel's body.
const DEVICE_COLOR: [f32; 4] = [0.35, 0.37, 0.42, 1.0];
/// Gizmo colour while the pen hovers or holds the tool.
const HOVER_COLOR: [f32; 4] = [1.0, 0.75, 0.35, 0.5];

/// Why Save and Open are refused without a plan file.
const NO_PLAN_FILE: &str = "no plan file: start with --plan FILE or --save-plan FILE";

/// Options of a client.
#[derive(Clone, Debug, Default)]
pub struct ClientOptions {
    /// The job threads.
    pub jobs: JobOptions,
    /// The surface the palette's Surface button places (`--tool-surface`); without
    /// one it places a geodesic sphere.
    pub tool_surface: Option<crate::partition::tool::SurfaceTool>,
    /// For tests: the figures thread waits for a message on this before each
    /// computation (see [`FiguresJob::start`]).
    pub figures_hold: Option<crossbeam_channel::Receiver<()>>,
}

/// Where the panel is and where its pointer comes from.
#[derive(Clone, Copy, Debug)]
pub enum PanelSource<'a> {
    /// The input's tracked panel, pointed at with the pen.
    Tracked,
    /// Drawn flat over the window at `rect` ([`PanelQuad::window_rect`]), pointed at
    /// with the mouse: `events` in image pixels.
    Window {
        /// Window pixels, `[min x, min y, max x, max y]`.
        rect: [f32; 4],
        /// The mouse on the panel since the last frame.
        events: &'a [crate::interact::PanelEvent],
    },
}

/// The organ surface of one (snapshot, view), kept while neither changes.
struct OrganCache {
    /// Snapshot id, view mask, anatomy version (tumour files colour the cut), the
    /// regions not shown.
    key: (u64, u64, u64, Vec<(u64, Visibility)>),
    organ: SurfaceMesh,
    styles: Vec<RegionStyle>,
}

/// A client frame's result.
pub struct FrameOut {
    /// What to draw.
    pub scene: Scene,
    /// Region key of each region id in the scene (index = id).
    pub region_keys: Vec<u64>,
    /// Milliseconds spent in [`Client::frame`].
    pub cpu_ms: f64,
    /// A partition job was running when the frame began, or the frame took up its
    /// result (and rebuilt the organ): the frame counts as one made during a job.
    pub during_job: bool,
    /// The pen grabbed a tool in this frame (a haptic pulse on the pen hand).
    pub grab_began: bool,
    /// A panel button was clicked in this frame (a pulse on the panel hand).
    pub panel_clicked: bool,
    /// The commands the window panel's buttons gave in this frame (applied already,
    /// like keys: a tool they add goes to the organ's centre); empty for a tracked
    /// panel.
    pub window_commands: Vec<Command>,
}

/// The client state.
pub struct Client {
    history: History,
    jobs: Jobs,
    snapshot: Arc<Snapshot>,
    world_from_mesh: WorldFromMesh,
    /// The head at the last frame that had one (Recentre puts the organ before it).
    head: Option<Pose>,
    bounds: crate::geom::Aabb,
    /// What the palette's buttons make tools from.
    palette: crate::interact::Palette,
    interaction: Interaction,
    panel: PanelDriver,
    job: JobStatus,
    requested: Vec<Tool>,
    preview: Option<Preview>,
    preview_sent: Option<(Tool, u64, f64)>,
    organ: Option<OrganCache>,
    /// Tumours and vessels of the snapshot with this id, each piece coded by region.
    inner: (u64, Vec<InnerSurface>),
    textures_set: Vec<(egui::TextureId, egui::epaint::ImageDelta)>,
    textures_free: Vec<egui::TextureId>,
    hovered: bool,
    surfaces: Vec<(SurfaceMesh, [f32; 4])>,
    /// A device pose was outside the usable range (logged once).
    warned_pose: bool,
    /// Milliseconds each preview took on the preview thread.
    pub preview_ms: Vec<f64>,
    /// What the client did, one line per command or job event (for reports and logs).
    pub log: Vec<String>,
    /// The plan document every completed change is journaled to.
    autosave: Option<Autosave>,
    /// How the cut surface is coloured by tumour distance (`None`: not).
    cut_colors: Option<CutColors>,
    /// The clinical figures of every view, computed off the frame thread.
    figures_job: FiguresJob,
    /// The last figures that arrived.
    figures: Option<Figures>,
    /// What the figures measure, and how many times it was changed.
    anatomy: (Arc<FigureAnatomy>, u64),
}

impl Client {
    /// A client over the unpartitioned mesh `base` whose plan starts as `plan` (its
    /// operations are partitioned by the first frame's request).
    pub fn with_plan(base: Partition, plan: Plan, options: ClientOptions) -> Client {
        Client::with_history(base, History::new(plan), options)
    }

    /// A client whose plan starts as `history` (a plan file's, with its undo and
    /// redo steps).
    pub fn with_history(base: Partition, history: History, options: ClientOptions) -> Client {
        let mut c = Client::new(base, options);
        c.history = history;
        c
    }

    /// Journals every completed change from now on to `autosave`'s plan (see
    /// [`crate::plan::journal`]); [`Client::save_plan`] saves it.
    pub fn set_autosave(&mut self, autosave: Autosave) {
        self.autosave = Some(autosave);
    }

    /// Saves the plan with its undo and redo steps over the plan file atomically
    /// and empties its journal; returns the file. An error when no plan file is set
    /// or the file system refuses (the plan in memory is unchanged either way).
    pub fn save_plan(&mut self) -> Result<std::path::PathBuf, String> {
        let a = self.autosave.as_mut().ok_or(NO_PLAN_FILE)?;
        a.save(&self.history).map_err(|e| e.to_string())?;
        let path = a.path().to_path_buf();
        self.log
            .push(format!("saved the plan to {}", path.display()));
        Ok(path)
    }

    /// Journals the history when it changed (a drag counts once it ends). A failed
    /// write goes to the panel and the log; the plan in memory is kept.
    fn autosave_change(&mut self) {
        let Some(a) = self.autosave.as_mut() else {
            return;
        };
        match a.record(&self.history) {
            Ok(Some(seq)) => tracing::info!(
                "autosaved change {seq} to {}",
                crate::plan::journal::journal_path(a.path()).display()
            ),
            Ok(None) => {}
            Err(e) => {
                let msg = format!("autosave failed: {e}");
                tracing::warn!("{msg}");
                self.log.push(msg.clone());
                self.job.error = Some(msg);
            }
        }
    }

    /// Adds a surface inside the organ drawn every frame (vessels, for instance): each
    /// piece follows the visibility of the region it lies in.
    pub fn add_surface(&mut self, s: &crate::geom::TriSurface, color: [f32; 4]) {
        self.surfaces
            .push((compact(&s.positions, &s.triangles, |_| 0), color));
        self.inner.0 = u64::MAX; // coded with the next frame's snapshot
    }

    /// The view keys of the drawn snapshot's regions whose leaf codes match `pred`
    /// (for command-line options like `--hide`, given as [`Command::SetVisibilityMany`]).
    pub fn keys_where(&self, pred: impl Fn(u64) -> bool) -> Vec<u64> {
        let plan = self.history.plan();
        let mut keys: Vec<u64> = self
            .snapshot
            .regions
            .iter()
            .filter(|r| pred(r.code))
            .map(|r| plan.key(r.code))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        keys
    }

    /// A client over the unpartitioned mesh `base`.
    pub fn new(base: Partition, options: ClientOptions) -> Client {
        let bounds = base.mesh.bounds();
        let world_from_mesh = WorldFromMesh::for_bounds(bounds.min, bounds.max);
        let anatomy = Arc::new(FigureAnatomy::of_materials(&base.mesh));
        let figures_job = FiguresJob::start(
            crate::jobs::worker_threads(options.jobs.threads),
            options.figures_hold,
        );
        let (jobs, snapshot) = Jobs::start(base, options.jobs);
        Client {
            history: History::new(Plan::default()),
            jobs,
            snapshot,
            world_from_mesh,
            head: None,
            bounds,
            palette: crate::interact::Palette {
                organ_box: bounds,
                surface: options.tool_surface,
            },
            interaction: Interaction::default(),
            panel: PanelDriver::default(),
            job: JobStatus::default(),
            requested: Vec::new(),
            preview: None,
            preview_sent: None,
            organ: None,
            inner: (u64::MAX, Vec::new()),
            textures_set: Vec::new(),
            textures_free: Vec::new(),
            hovered: false,
            surfaces: Vec::new(),
            warned_pose: false,
            preview_ms: Vec::new(),
            log: Vec::new(),
            autosave: None,
            cut_colors: Some(CutColors::default()),
            figures_job,
            figures: None,
            anatomy: (anatomy, 0),
        }
    }

    /// Measures these tumours and vessels in the figures from now on (by default the
    /// mesh's tumour materials, no surfaces).
    pub fn set_anatomy(&mut self, anatomy: FigureAnatomy) {
        self.anatomy = (Arc::new(anatomy), self.anatomy.1 + 1);
    }

    /// The last figures that arrived (perhaps of an older plan: see
    /// [`Client::figures_current`]).
    pub fn figures(&self) -> Option<&Figures> {
        self.figures.as_ref()
    }

    /// Whether the last figures are those of the current plan and drawn snapshot.
    pub fn figures_current(&self) -> bool {
        let (plan, anatomy) = (self.history.plan(), self.anatomy.1);
        self.figures
            .as_ref()
            .is_some_and(|f| f.key.is_of(self.snapshot.id, anatomy, plan))
    }

    /// Waits up to `timeout` for the partition jobs and then the figures of the
    /// current plan on the drawn snapshot (for batch callers at the end of a
    /// session, not the frame); says whether they came (not when the figures
    /// thread has stopped).
    pub fn settle_figures(&mut self, timeout: std::time::Duration) -> bool {
        let end = std::time::Instant::now() + timeout;
        while !self.figures_current() {
            let left = end.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return false;
            }
            if !self.poll_settled() {
                std::thread::sleep(std::time::Duration::from_millis(5).min(left));
                continue;
            }
            self.request_figures();
            let wait = left.min(std::time::Duration::from_millis(100));
            match self.figures_job.wait(wait) {
                Ok(Some(f)) => self.figures = Some(f),
                Ok(None) => {}
                Err(crate::jobs::figures::Stopped) => return false,
            }
        }
        true
    }

    /// Asks for the figures of the plan on the drawn snapshot once the snapshot is
    /// the plan's (they are computed on their own thread).
    fn request_figures(&mut self) {
        if self.up_to_date() {
            let anatomy = (&self.anatomy.0, self.anatomy.1);
            self.figures_job
                .request(self.history.plan(), &self.snapshot, anatomy);
        }
    }

    /// Colours the cut surface by its distance to the nearest tumour in these bands
    /// (the default), or not (`None`).
    pub fn set_cut_colors(&mut self, colors: Option<CutColors>) {
        self.cut_colors = colors;
        self.organ = None;
    }

    /// The plan.
    pub fn plan(&self) -> &Plan {
        self.history.plan()
    }

    /// The plan with its undo and redo steps.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The snapshot drawn now.
    pub fn snapshot(&self) -> &Arc<Snapshot> {
        &self.snapshot
    }

    /// Where the organ sits in the world.
    pub fn world_from_mesh(&self) -> WorldFromMesh {
        self.world_from_mesh
    }

    /// World position of the placed tool's centre (what the desktop pen's depth follows).
    pub fn pending_focus(&self) -> Option<Vec3> {
        self.history.plan().pending.as_ref().map(|t| {
            let o = crate::interact::tools::tool_frame(t).0;
            self.world_from_mesh
                .point(Vec3::new(o.x as f32, o.y as f32, o.z as f32))
        })
    }

    /// The panel's UI driver (widget positions of the last frame).
    pub fn panel(&self) -> &PanelDriver {
        &self.panel
    }

    /// Partition requests not finished.
    pub fn jobs_pending(&self) -> usize {
        self.jobs.pending()
    }

    /// Takes up the jobs' replies now (as the next frame would) and says whether the
    /// client is settled: no job runs and the snapshot is the plan's. A recorder
    /// calls it before writing a sample, to mark the sample a sync point.
    pub fn poll_settled(&mut self) -> bool {
        self.poll_jobs();
        self.request_partition();
        self.jobs.pending() == 0 && self.up_to_date()
    }

    /// Whether the drawn snapshot is the partition the plan asks for.
    pub fn up_to_date(&self) -> bool {
        self.jobs.pending() == 0 && self.snapshot.tools() == self.history.plan().tools()
    }

    /// The job status shown on the panel.
    pub fn job_status(&self) -> &JobStatus {
        &self.job
    }

    /// The latest preview.
    pub fn preview(&self) -> Option<&Preview> {
        self.preview.as_ref()
    }

    /// The current view's regions with their figures.
    pub fn regions(&self) -> Vec<ViewRegion> {
        self.history.plan().regions(&self.snapshot.regions)
    }

    /// The volumes table.
    pub fn volumes(&self) -> Volumes {
        volumes(&self.regions())
    }

    /// Applies a command as the panel would (also used by tests and the desktop keys).
    /// A drag in progress ends first, so the tool it moved is either committed by
    /// the command or stays pending, never both.
    pub fn command(&mut self, c: Command, pen_tip_mesh: Option<[f64; 3]>) {
        if self.interaction.cancel_grab() {
            self.history.end_drag();
        }
        match self.apply_command(&c, pen_tip_mesh) {
            Ok(()) => self.log.push(format!("{c:?}")),
            Err(e) => {
                self.log.push(format!("{c:?} refused: {e}"));
                self.job.error = Some(e);
            }
        }
        self.autosave_change();
    }

    fn apply_command(&mut self, c: &Command, pen_tip_mesh: Option<[f64; 3]>) -> Result<(), String> {
        match c {
            Command::AddTool(kind) => {
                let tool = self.new_tool(*kind, pen_tip_mesh);
                self.history.edit(|p| {
                    p.pending = Some(tool);
                    Ok(())
                })
            }
            Command::Partition => self
                .history
                .edit(|p| p.commit_pending())
                .map_err(|e| e.to_string()),
            Command::DiscardTool => self.history.edit(|p| {
                p.pending = None;
                Ok(())
            }),
            Command::SetVisibility { key, mode } => self.history.edit(|p| {
                p.set_visibility(*key, *mode);
                Ok(())
            }),
            Command::SetVisibilityMany { keys, mode } => self.history.edit(|p| {
                for &k in keys {
                    p.set_visibility(k, *mode);
                }
                Ok(())
            }),
            Command::SetRegionColor { key, color } => self.history.edit(|p| {
                p.set_color(*key, *color);
                Ok(())
            }),
            Command::SetStrategy(s) => self
                .history
                .edit(|p| p.set_active(*s))
                .map_err(|e| e.to_string()),
            Command::NewStrategy => self.history.edit(|p| {
                p.new_strategy();
                Ok(())
            }),
            Command::EditLast => self.history.edit(|p| {
                if p.edit_last() {
                    Ok(())
                } else {
                    Err("no operation to edit".to_string())
                }
            }),
            Command::Undo => {
                self.history.undo();
                Ok(())
            }
            Command::Redo => {
                self.history.redo();
                Ok(())
            }
            Command::Recentre => {
                let head = self.head.unwrap_or_else(default_head);
                let c = crate::geom::lerp(self.bounds.min, self.bounds.max, 0.5);
                let c = Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32);
                self.world_from_mesh = self.world_from_mesh.in_front_of(&head, c);
                Ok(())
            }
            Command::SavePlan => self.save_plan().map(|_| ()),
            Command::OpenPlan => self.open_saved_plan(),
            Command::ShowTab(tab) => {
                self.panel.set_tab(*tab);
                Ok(())
            }
        }
    }

    /// The plan as last saved to the plan file becomes the current one, as one undo
    /// step; refused when there is no plan file, it does not read, or it was made on
    /// another mesh.
    fn open_saved_plan(&mut self) -> Result<(), String> {
        let a = self.autosave.as_ref().ok_or(NO_PLAN_FILE)?;
        let path = a.path().to_path_buf();
        let saved = crate::plan::file::read(&path).map_err(|e| e.to_string())?;
        let mesh = &a.header().mesh;
        saved
            .check_mesh(&path, &mesh.path, &mesh.hash, false)
            .map_err(|e| e.to_string())?;
        let plan = saved.history.plan().clone();
        self.history.edit(|p| {
            *p = plan;
            Ok::<_, String>(())
        })?;
        self.log
            .push(format!("opened the plan saved in {}", path.display()));
        Ok(())
    }

    /// A new tool of `kind` at the pen's tip when it is within the organ's box, else
    /// at the box's centre, sized to a tenth of the box's diagonal.
    fn new_tool(&self, kind: crate::interact::ToolKind, pen_tip_mesh: Option<[f64; 3]>) -> Tool {
        let size = 0.1 * crate::geom::norm(crate::geom::sub(self.bounds.max, self.bounds.min));
        let centre = crate::geom::lerp(self.bounds.min, self.bounds.max, 0.5);
        let inside =
            |p: [f64; 3]| (0..3).all(|k| p[k] >= self.bounds.min[k] && p[k] <= self.bounds.max[k]);
        let at = pen_tip_mesh.filter(|&p| inside(p)).unwrap_or(centre);
        kind.make(at, size, &self.palette)
    }

    fn poll_jobs(&mut self) {
        let mut newest: Option<Arc<Snapshot>> = None;
        for r in self.jobs.poll() {
            match r {
                Reply::Progress { done, total, .. } => {
                    self.job.progress = done as f32 / total.max(1) as f32;
                }
                Reply::Done { snapshot, .. } => {
                    // A result the client already draws (the cached prefix a failure
                    // went back to) leaves the failure's message on the panel.
                    let drawn = newest.as_ref().unwrap_or(&self.snapshot).id;
                    if snapshot.id != drawn {
                        self.job.error = None;
                    }
                    self.job.last_ms = Some(snapshot.job_ms);
                    newest = Some(snapshot);
                }
                Reply::Failed {
                    op,
                    tool,
                    error,
                    snapshot,
                    ..
                } => {
                    self.job_failed(op, tool, &snapshot.tools(), &error);
                    newest = Some(snapshot);
                }
                Reply::Preview(p) => {
                    self.preview_ms.push(p.ms);
                    self.preview = Some(p);
                }
            }
        }
        if let Some(s) = newest {
            self.log.push(format!(
                "snapshot {} with {} operations",
                s.id,
                s.partition.ops.len()
            ));
            self.snapshot = s;
        }
        self.job.running = self.jobs.pending();
        if self.job.running == 0 {
            self.job.progress = 0.0;
        }
        if let Some(f) = self.figures_job.poll() {
            self.figures = Some(f);
        }
    }

    /// Operation `op` (`tool`, after the operations `prefix`) failed on the worker.
    /// When the plan still has it there, it leaves the plan and its tool goes back to
    /// the pen, as a correction of the current step rather than a step of its own, so
    /// Undo goes to the step before the failure instead of re-creating it. A tool
    /// being placed meanwhile is kept one Undo away. A failure of a plan that has
    /// changed since (undo, edit) is only logged: the newer plan has its own request.
    fn job_failed(&mut self, op: usize, tool: Tool, prefix: &[Tool], error: &str) {
        let plan = self.history.plan();
        let ours = plan.ops.get(op).is_some_and(|o| o.tool == tool)
            && plan.ops[..op].iter().map(|o| &o.tool).eq(prefix.iter());
        if !ours {
            self.log.push(format!(
                "operation {} failed on an earlier plan: {error}",
                op + 1
            ));
            return;
        }
        let msg = format!(
            "operation {} failed: {error}; the tool is back for editing",
            op + 1
        );
        self.log.push(msg.clone());
        self.job.error = Some(msg);
        if self.interaction.cancel_grab() {
            self.history.end_drag();
        }
        let mut fixed = self.history.plan().clone();
        let failed = fixed.remove_op(op);
        if fixed.pending.is_some() {
            // The tool being placed stays reachable: Undo gives it back.
            self.history.insert_undo_step(fixed.clone());
        }
        fixed.pending = Some(failed);
        self.history.amend(|p| *p = fixed);
    }

    /// Asks the worker for the plan's partition when it has not been asked yet.
    fn request_partition(&mut self) {
        let tools = self.history.plan().tools();
        if tools != self.requested {
            self.jobs.request_partition(tools.clone());
            self.log.push(format!(
                "partition requested with {} operations",
                tools.len()
            ));
            self.requested = tools;
        }
    }

    fn sync_jobs(&mut self, t: f64) {
        self.request_partition();
        self.request_figures();
        match self.history.plan().pending.clone() {
            Some(tool) => {
                let due = match &self.preview_sent {
                    None => true,
                    Some((last, snap, at)) => {
                        (*last != tool || *snap != self.snapshot.id) && t - at >= PREVIEW_PERIOD_S
                    }
                };
                if due {
                    self.jobs
                        .request_preview(tool.clone(), self.snapshot.clone());
                    self.preview_sent = Some((tool, self.snapshot.id, t));
                }
            }
            None => {
                self.preview = None;
                self.preview_sent = None;
            }
        }
    }

    /// One frame: polls the jobs, runs the pen and the panel on `input`, applies the
    /// panel's commands and the input's own, requests jobs, and builds the scene from
    /// the plan as those commands left it. `submit`: the scene will be drawn (the
    /// panel's texture changes go with it; otherwise they wait).
    pub fn frame(&mut self, input: &crate::interact::InputFrame, submit: bool) -> FrameOut {
        self.frame_with(input, PanelSource::Tracked, submit)
    }

    /// [`Client::frame`] with the panel where `source` says.
    pub fn frame_with(
        &mut self,
        input: &crate::interact::InputFrame,
        source: PanelSource<'_>,
        submit: bool,
    ) -> FrameOut {
        let t0 = std::time::Instant::now();
        let job_before = self.jobs.pending() > 0;
        let snapshot_before = self.snapshot.id;
        self.poll_jobs();
        let input = self.usable_input(input);
        if input.head.is_some() {
            self.head = input.head;
        }
        let wfm = self.world_from_mesh;
        let geometry = input.panel.map(|p| PanelGeometry {
            world_from_panel: p,
            pixels: self.panel.pixels(),
        });
        let pending = self.history.plan().pending.clone();
        // The organ as drawn last frame hides the panel behind it.
        let opaque = self
            .organ
            .as_ref()
            .map_or(Vec::new(), |c| opaque_ids(&c.styles));
        let world = Surroundings {
            panel: geometry.as_ref(),
            mesh_from_world: &|w| wfm.inverse_point(w),
            organ: self.organ.as_ref().map(|c| OrganSurface {
                positions: &c.organ.positions,
                indices: &c.organ.indices,
                tri_region: &c.organ.tri_region,
                opaque: &opaque,
            }),
            organ_box: self.bounds,
        };
        let upd = self
            .interaction
            .update_inner(&input, pending.as_ref(), &world);
        if upd.grab_began {
            self.history.begin_drag();
        }
        if let Some(t) = upd.tool {
            self.history.current_mut().pending = Some(t);
        }
        if upd.grab_ended {
            self.history.end_drag();
            self.log.push("tool moved".into());
        }
        self.hovered = upd.hovered || self.interaction.grabbing();
        let (events, window_rect) = match source {
            PanelSource::Tracked => (upd.panel_events.as_slice(), None),
            PanelSource::Window { rect, events } => (events, Some(rect)),
        };
        let (commands, ui_out) = self.run_panel(&input, events);
        let panel_clicked = !commands.is_empty();
        // A tracked panel's tool goes to the pen's tip; the window panel's, like a
        // key's, to the organ's centre (the tip is wherever the mouse ray ends).
        let tip = input.pen.filter(|_| window_rect.is_none()).map(|p| {
            let m = wfm.inverse_point(p.position);
            [m.x as f64, m.y as f64, m.z as f64]
        });
        let window_commands = match window_rect {
            Some(_) => commands.clone(),
            None => Vec::new(),
        };
        for c in commands {
            self.command(c, tip);
        }
        // Keys and recorded commands do not depend on where the pen is: a tool they
        // place goes to the organ's centre.
        for c in &input.commands {
            self.command(c.clone(), None);
        }
        self.sync_jobs(input.t);
        // A drag that ended or a failed job's correction.
        self.autosave_change();
        // What is drawn is the plan after this frame's commands.
        let regions = self.regions();
        let place = match window_rect {
            Some(rect) => PanelPlace::Window(rect),
            None => geometry.map_or(PanelPlace::None, PanelPlace::Tracked),
        };
        let (scene, region_keys) = self.scene(&input, place, &regions, ui_out, submit);
        FrameOut {
            scene,
            region_keys,
            cpu_ms: t0.elapsed().as_secs_f64() * 1e3,
            during_job: job_before || self.snapshot.id != snapshot_before,
            grab_began: upd.grab_began,
            panel_clicked,
            window_commands,
        }
    }

    /// Runs the panel's UI on the pen's events over the plan as it is before this
    /// frame's commands; keeps its texture changes for the next drawn frame.
    fn run_panel(
        &mut self,
        input: &crate::interact::InputFrame,
        events: &[crate::interact::PanelEvent],
    ) -> (Vec<Command>, egui::FullOutput) {
        let regions = self.regions();
        let current = self.figures_current();
        let model = PanelModel {
            plan: self.history.plan(),
            regions: &regions,
            volumes: volumes(&regions),
            job: &self.job,
            preview: self.preview.as_ref(),
            undo_redo: self.history.can_undo_redo(),
            falloff_cells: self
                .history
                .plan()
                .pending
                .as_ref()
                .and_then(crate::interact::tools::as_grid)
                .map(|_| self.interaction.falloff_cells()),
            figures: self.figures.as_ref().map(|f| FiguresPanel {
                views: &f.views,
                stale: !current,
                ms: f.ms,
            }),
        };
        let (commands, mut ui_out) = self.panel.run(input.t, events, &model);
        let delta = &mut ui_out.textures_delta;
        self.textures_set.extend(
            delta
                .set
                .drain()
                .flat_map(|(id, ds)| ds.into_iter().map(move |d| (id, d))),
        );
        self.textures_free.extend(delta.free.drain());
        (commands, ui_out)
    }

    /// The input with every device whose pose is unusable in mesh space (not finite
    /// once mapped into millimetres) treated as untracked; logged once.
    fn usable_input(&mut self, input: &crate::interact::InputFrame) -> crate::interact::InputFrame {
        let wfm = self.world_from_mesh;
        let ok = |p: &Pose| wfm.inverse_point(p.position).is_finite() && p.orientation.is_finite();
        let mut out = input.clone();
        let mut dropped = false;
        for d in [&mut out.head, &mut out.pen, &mut out.panel] {
            if d.as_ref().is_some_and(|p| !ok(p)) {
                *d = None;
                dropped = true;
            }
        }
        for e in &mut out.edges {
            if e.pen.as_ref().is_some_and(|p| !ok(p)) {
                e.pen = None;
                dropped = true;
            }
        }
        if dropped && !self.warned_pose {
            self.warned_pose = true;
            let msg = format!(
                "t = {:.3} s: a device pose is outside the usable range (not finite in mesh millimetres); it counts as untracked",
                input.t
            );
            tracing::warn!("{msg}");
            self.log.push(msg);
        }
        out
    }

    fn mesh_pose(&self, p: &Pose) -> glam::Mat4 {
        Pose::new(
            self.world_from_mesh.inverse_point(p.position),
            p.orientation,
        )
        .matrix()
    }

    /// The camera of the head pose (mesh units), or one that fits the organ.
    pub fn camera(&self, head: Option<&Pose>) -> Camera {
        let f = |x: crate::geom::P3| [x[0] as f32, x[1] as f32, x[2] as f32];
        match head {
            Some(h) => {
                let eye = self.world_from_mesh.inverse_point(h.position);
                let fwd = h.orientation * -Vec3::Z;
                let up = h.orientation * Vec3::Y;
                Camera {
                    eye: eye.into(),
                    target: (eye + fwd * 100.0).into(),
                    up: up.into(),
                    fov_y: crate::interact::desktop::HEAD_FOV_Y_DEG.to_radians(),
                    near: 10.0,
                    far: 5000.0,
                }
            }
            None => Camera::fit(f(self.bounds.min), f(self.bounds.max)),
        }
    }

    fn scene(
        &mut self,
        input: &crate::interact::InputFrame,
        place: PanelPlace,
        regions: &[ViewRegion],
        ui_out: egui::FullOutput,
        submit: bool,
    ) -> (Scene, Vec<u64>) {
        let plan = self.history.plan();
        let mask = plan.active_mask();
        let vis: Vec<(u64, Visibility)> = regions
            .iter()
            .filter(|r| r.visibility != Visibility::Shown)
            .map(|r| (r.key, r.visibility))
            .collect();
        let key = (self.snapshot.id, mask, self.anatomy.1, vis);
        if self.organ.as_ref().is_none_or(|c| c.key != key) {
            let view: Vec<(u64, DrawMode)> = regions
                .iter()
                .map(|r| (r.key, draw_mode(r.visibility, GHOST_ALPHA)))
                .collect();
            let p = &self.snapshot.partition;
            let mut part = organ_part(p, mask, &view);
            if let Some(colors) = &self.cut_colors {
                // The tumour materials' surfaces and the tumour files.
                let files = self.anatomy.0.tumour_files.iter().map(|f| &f.surface);
                let tumours: Vec<[crate::geom::P3; 3]> = self
                    .snapshot
                    .tumours
                    .iter()
                    .flat_map(|t| t.triangles.iter())
                    .map(|t| t.map(|v| p.mesh.positions[v as usize]))
                    .chain(files.flat_map(|s| {
                        s.triangles
                            .iter()
                            .map(|t| t.map(|v| s.positions[v as usize]))
                    }))
                    .collect();
                colour_cut(p, &mut part, &tumours, colors);
            }
            let OrganPart { mesh, styles } = part;
            self.organ = Some(OrganCache {
                key,
                organ: mesh,
                styles,
            });
        }
        if self.inner.0 != self.snapshot.id {
            let p = &self.snapshot.partition;
            let tumours = self.snapshot.tumours.iter();
            let vessels = self.surfaces.iter();
            let inner = tumours
                .map(|t| InnerSurface::of_material(p, t, TUMOUR_COLOR))
                .chain(vessels.map(|(m, c)| InnerSurface::placed(p, m.clone(), *c)));
            self.inner = (self.snapshot.id, inner.collect());
        }
        let mode_of = |code| draw_mode(plan.visibility_of(plan.key(code)), GHOST_ALPHA);
        let mut extra: Vec<(SurfaceMesh, [f32; 4])> = self
            .inner
            .1
            .iter()
            .flat_map(|s| s.styled(mode_of))
            .collect();
        // The tool being placed stays visible inside the organ (an x-ray).
        let xray: Vec<(SurfaceMesh, [f32; 4])> = plan
            .pending
            .iter()
            .map(|tool| {
                let color = if self.hovered {
                    HOVER_COLOR
                } else {
                    GIZMO_COLOR
                };
                (tool_gizmo(tool, &self.bounds), color)
            })
            .chain(self.dragged_point_marker())
            .chain(self.margin_marks())
            .collect();
        let upm = self.world_from_mesh.units_per_metre();
        if let Some(pen) = &input.pen {
            extra.push((gizmo::pen(self.mesh_pose(pen), upm), DEVICE_COLOR));
        }
        let corners = match place {
            PanelPlace::None => None,
            PanelPlace::Tracked(g) => {
                let m = self.mesh_pose(&g.world_from_panel);
                extra.push((gizmo::panel(m, upm), DEVICE_COLOR));
                Some((gizmo::panel_face(m, upm), None))
            }
            PanelPlace::Window(rect) => Some(([[0.0; 3]; 4], Some(rect))),
        };
        let panel = corners.map(|(corners, window_rect)| {
            let ctx = self.panel.context();
            let ui = PanelUi {
                primitives: if submit {
                    ctx.tessellate(ui_out.shapes, ui_out.pixels_per_point)
                } else {
                    Vec::new()
                },
                textures_set: if submit {
                    std::mem::take(&mut self.textures_set)
                } else {
                    Vec::new()
                },
                textures_free: if submit {
                    std::mem::take(&mut self.textures_free)
                } else {
                    Vec::new()
                },
                pixels_per_point: ui_out.pixels_per_point,
            };
            PanelQuad {
                corners,
                pixels: self.panel.pixels(),
                window_rect,
                ui: Arc::new(ui),
            }
        });
        let cache = self
            .organ
            .as_ref()
            .expect("the organ cache is filled above");
        // Colours are applied here, not cached: a new colour rebuilds nothing.
        let mut styles = cache.styles.clone();
        let colors: Vec<[f32; 4]> = regions.iter().map(|r| r.color).collect();
        recolor(&mut styles, &colors);
        let scene = Scene {
            organ: cache.organ.clone(),
            styles,
            extra,
            xray,
            camera: self.camera(input.head.as_ref()),
            panel,
        };
        (scene, regions.iter().map(|r| r.key).collect())
    }
}

impl Client {
    /// Where the active view's margins lie, while the panel compares the views and
    /// its figures are current.
    fn margin_marks(&self) -> Vec<(SurfaceMesh, [f32; 4])> {
        let compare = match self.panel.tab() {
            PanelTab::Compare => true,
            PanelTab::Regions => false,
        };
        match self.figures.as_ref() {
            Some(f) if compare && self.figures_current() => {
                super::margins::margin_marks(&f.views, self.history.plan().active)
            }
            _ => Vec::new(),
        }
    }

    /// A larger marker on the grid's control point the pen holds, if any.
    fn dragged_point_marker(&self) -> Option<(SurfaceMesh, [f32; 4])> {
        let k = self.interaction.dragged_point()?;
        let pending = self.history.plan().pending.as_ref()?;
        let g = crate::interact::tools::as_grid(pending)?;
        let p = g.points.get(k)?.map(|x| x as f32);
        let size = crate::interact::tools::grid_cell(g) as f32 * DRAGGED_MARKER_OF_CELL;
        Some((
            gizmo::point_marker(Vec3::from(p), size),
            DRAGGED_POINT_COLOR,
        ))
    }
}

/// Size of the held control point's marker, as a fraction of the grid's cell (the
/// others are 0.15).
const DRAGGED_MARKER_OF_CELL: f32 = 0.35;
/// Colour of the held control point's marker.
const DRAGGED_POINT_COLOR: [f32; 4] = [1.0, 0.45, 0.1, 0.9];

/// Where a frame's panel is drawn.
#[derive(Clone, Copy)]
enum PanelPlace {
    /// Not at all (no tracked panel).
    None,
    /// On the tracked panel.
    Tracked(PanelGeometry),
    /// Flat over the window at this rectangle.
    Window([f32; 4]),
}

/// Whether each region id is drawn opaque (index = id).
fn opaque_ids(styles: &[RegionStyle]) -> Vec<bool> {
    let mut opaque = vec![false; styles.iter().map(|s| s.id as usize + 1).max().unwrap_or(0)];
    for s in styles {
        opaque[s.id as usize] = s.mode == DrawMode::Opaque;
    }
    opaque
}

/// Where the client's default devices sit (metres, world): the head above and in
/// front of the organ looking at it, the panel held low on the left facing the head.
/// Used by the desktop emulation and the session synthesiser.
pub fn default_head() -> Pose {
    crate::interact::desktop::DesktopEmulation::default().head()
}

/// The panel's default pose: docked in the lower left of the head's view, facing it.
pub fn default_panel() -> Pose {
    crate::interact::desktop::docked_panel(&default_head())
}

/// Where the pen rests when not used: lower right of the head's view.
pub fn default_pen() -> Pose {
    let head = default_head();
    let at = head.transform_point(Vec3::new(0.14, -0.1, -0.3));
    Pose::new(at, look_rotation(at - head.position, Vec3::Y))
}

pub use crate::interact::desktop::look_rotation;
