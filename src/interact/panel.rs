//! The panel's UI (egui): tool palette, Partition, job progress, strategies, undo and
//! redo, and below them either the volumes table and the region list with colour
//! swatches and show / ghost / hide toggles (the Regions tab) or the views' clinical
//! figures side by side (the Compare tab, [`super::compare`]).
//!
//! [`PanelDriver`] runs egui headless on the panel's pixel size; the pen's
//! [`PanelEvent`]s are its pointer. Every widget that takes a click is recorded by
//! name with its rectangle ([`PanelDriver::widget`]), so sessions can be synthesised
//! by pointing the pen at named buttons and tests can click them.

use std::collections::BTreeMap;

use egui::{Color32, Pos2, Rect, RichText};

use super::compare::{FiguresPanel, PanelTab};
use super::tools::ToolKind;
use super::PanelEvent;
use crate::jobs::Preview;
use crate::plan::{Plan, ViewRegion, Visibility, Volumes};

/// The panel image's size in pixels (one egui point per pixel).
pub const PANEL_PIXELS: (u32, u32) = (500, 360);

/// Rows of the region list shown at most (the rest are summarised).
const MAX_ROWS: usize = 8;

pub use super::command::Command;

/// State of the partition jobs, as shown on the panel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JobStatus {
    /// Requests not finished.
    pub running: usize,
    /// Progress of the current one (0..1).
    pub progress: f32,
    /// The last error, shown until the next successful job.
    pub error: Option<String>,
    /// Duration of the last finished job, milliseconds.
    pub last_ms: Option<f64>,
}

/// Everything the panel shows.
pub struct PanelModel<'a> {
    /// The plan.
    pub plan: &'a Plan,
    /// The view's regions (with their colours, as drawn).
    pub regions: &'a [ViewRegion],
    /// Volumes table.
    pub volumes: Volumes,
    /// Jobs.
    pub job: &'a JobStatus,
    /// The live preview of the placed tool.
    pub preview: Option<&'a Preview>,
    /// Whether undo / redo are possible.
    pub undo_redo: (bool, bool),
    /// The falloff of a grid drag in grid cells, while a grid is placed.
    pub falloff_cells: Option<f64>,
    /// The views' clinical figures, once computed (the Compare tab).
    pub figures: Option<FiguresPanel<'a>>,
}

/// Tool kinds whose buttons come before Partition and Discard; the rest follow
/// them, so the buttons that recorded sessions click stay where they were.
const KINDS_BEFORE_PARTITION: usize = 4;

fn tool_button(
    ui: &mut egui::Ui,
    k: ToolKind,
    commands: &mut Vec<Command>,
    layout: &mut BTreeMap<String, Rect>,
) {
    let name = format!("tool.{}", k.label().to_lowercase());
    button(
        ui,
        &name,
        egui::Button::new(k.label()),
        Command::AddTool(k),
        commands,
        layout,
    );
}

/// Runs the panel's egui frames.
pub struct PanelDriver {
    ctx: egui::Context,
    pixels: (u32, u32),
    layout: BTreeMap<String, Rect>,
    tab: PanelTab,
    /// The Compare table as the last frame drew it (empty on the Regions tab).
    compare_cells: Vec<Vec<String>>,
}

impl Default for PanelDriver {
    fn default() -> Self {
        PanelDriver::new(PANEL_PIXELS)
    }
}

fn ml(mm3: f64) -> String {
    format!("{:.1} mL", mm3 / 1000.0)
}

/// The sRGB bytes of a linear colour, as the panel image stores them.
pub fn srgb(c: [f32; 4]) -> Color32 {
    let [r, g, b] = crate::plan::colors::Rgb::of_linear(c).0;
    Color32::from_rgb(r, g, b)
}

impl PanelDriver {
    /// A driver for a panel image of `pixels`.
    pub fn new(pixels: (u32, u32)) -> PanelDriver {
        let ctx = egui::Context::default();
        // Deterministic replays: no fades. A pen points precisely: a widget takes the
        // pointer only inside its own rectangle, not a few pixels around it.
        ctx.global_style_mut(|s| {
            s.animation_time = 0.0;
            s.interaction.interact_radius = 0.0;
        });
        PanelDriver {
            ctx,
            pixels,
            layout: BTreeMap::new(),
            tab: PanelTab::default(),
            compare_cells: Vec::new(),
        }
    }

    /// The tab shown below the strategies (the "tab.regions" and "tab.compare"
    /// buttons give [`Command::ShowTab`]).
    pub fn tab(&self) -> PanelTab {
        self.tab
    }

    /// Shows `tab` from the next frame on.
    pub fn set_tab(&mut self, tab: PanelTab) {
        self.tab = tab;
    }

    /// The Compare table's cells as the last frame drew them, header row first
    /// (empty when the Regions tab was shown or no figures had arrived).
    pub fn compare_cells(&self) -> &[Vec<String>] {
        &self.compare_cells
    }

    /// The egui context (to tessellate the output).
    pub fn context(&self) -> &egui::Context {
        &self.ctx
    }

    /// The panel image size.
    pub fn pixels(&self) -> (u32, u32) {
        self.pixels
    }

    /// Centre of the named widget in the last frame (pixels), e.g. `"tool.sphere"`,
    /// `"partition"`, `"undo"`, `"strategy.new"`, `"strategy.0"`, `"strategy.trunk"`,
    /// `"region.<name>.hide"`.
    pub fn widget(&self, name: &str) -> Option<(f32, f32)> {
        self.layout.get(name).map(|r| (r.center().x, r.center().y))
    }

    /// The rectangle of each clickable widget of the last frame: name and
    /// `[min x, min y, max x, max y]` in pixels.
    pub fn widget_rects(&self) -> Vec<(String, [f32; 4])> {
        self.layout
            .iter()
            .map(|(name, r)| (name.clone(), [r.min.x, r.min.y, r.max.x, r.max.y]))
            .collect()
    }

    /// Names of the clickable widgets of the last frame.
    pub fn widget_names(&self) -> Vec<String> {
        self.layout.keys().cloned().collect()
    }

    /// One UI frame at time `t` (seconds) with the pen's events; returns the commands
    /// clicked and egui's output (for the renderer).
    pub fn run(
        &mut self,
        t: f64,
        events: &[PanelEvent],
        model: &PanelModel<'_>,
    ) -> (Vec<Command>, egui::FullOutput) {
        let mut raw = egui::RawInput {
            screen_rect: Some(Rect::from_min_size(
                Pos2::ZERO,
                egui::vec2(self.pixels.0 as f32, self.pixels.1 as f32),
            )),
            time: Some(t),
            ..Default::default()
        };
        raw.viewports
            .entry(egui::ViewportId::ROOT)
            .or_default()
            .native_pixels_per_point = Some(1.0);
        for e in events {
            let button = |pos: (f32, f32), pressed: bool| egui::Event::PointerButton {
                pos: Pos2::new(pos.0, pos.1),
                button: egui::PointerButton::Primary,
                pressed,
                modifiers: egui::Modifiers::NONE,
            };
            raw.events.push(match *e {
                PanelEvent::Move(x, y) => egui::Event::PointerMoved(Pos2::new(x, y)),
                PanelEvent::Press(x, y) => button((x, y), true),
                PanelEvent::Release(x, y) => button((x, y), false),
                PanelEvent::Leave => egui::Event::PointerGone,
            });
        }
        let mut commands = Vec::new();
        let mut layout = BTreeMap::new();
        let tab = self.tab;
        let mut cells = Vec::new();
        let out = self.ctx.run_ui(raw, |ui| {
            egui::CentralPanel::default().show(ui, |ui| {
                let mut shown = Shown {
                    commands: &mut commands,
                    layout: &mut layout,
                    tab,
                    compare_cells: &mut cells,
                };
                contents(ui, model, &mut shown);
            });
        });
        self.layout = layout;
        self.compare_cells = cells;
        (commands, out)
    }
}

/// Adds a button, records it by name, and pushes `cmd` when clicked.
fn button(
    ui: &mut egui::Ui,
    name: &str,
    widget: impl egui::Widget,
    cmd: Command,
    commands: &mut Vec<Command>,
    layout: &mut BTreeMap<String, Rect>,
) {
    let r = ui.add(widget);
    layout.insert(name.to_string(), r.rect);
    if r.clicked() {
        commands.push(cmd);
    }
}

/// What a frame's contents give back: the commands clicked, the clickable widgets
/// and the Compare table drawn; and the tab they show.
struct Shown<'a> {
    commands: &'a mut Vec<Command>,
    layout: &'a mut BTreeMap<String, Rect>,
    tab: PanelTab,
    compare_cells: &'a mut Vec<Vec<String>>,
}

fn contents(ui: &mut egui::Ui, m: &PanelModel<'_>, shown: &mut Shown<'_>) {
    let (commands, layout) = (&mut *shown.commands, &mut *shown.layout);
    let (first_kinds, last_kinds) = ToolKind::ALL.split_at(KINDS_BEFORE_PARTITION);
    ui.horizontal(|ui| {
        for &k in first_kinds {
            tool_button(ui, k, commands, layout);
        }
        let has_tool = m.plan.pending.is_some();
        button(
            ui,
            "partition",
            egui::Button::new(RichText::new("Partition").strong()).fill(if has_tool {
                Color32::from_rgb(40, 110, 60)
            } else {
                Color32::from_gray(60)
            }),
            Command::Partition,
            commands,
            layout,
        );
        button(
            ui,
            "discard",
            egui::Button::new("Discard"),
            Command::DiscardTool,
            commands,
            layout,
        );
        for &k in last_kinds {
            tool_button(ui, k, commands, layout);
        }
    });
    ui.horizontal(|ui| {
        let (u, r) = m.undo_redo;
        button(
            ui,
            "undo",
            egui::Button::new("Undo").selected(false).sense(if u {
                egui::Sense::click()
            } else {
                egui::Sense::hover()
            }),
            Command::Undo,
            commands,
            layout,
        );
        button(
            ui,
            "redo",
            egui::Button::new("Redo").sense(if r {
                egui::Sense::click()
            } else {
                egui::Sense::hover()
            }),
            Command::Redo,
            commands,
            layout,
        );
        button(
            ui,
            "edit_last",
            egui::Button::new("Edit last").sense(if m.plan.ops.is_empty() {
                egui::Sense::hover()
            } else {
                egui::Sense::click()
            }),
            Command::EditLast,
            commands,
            layout,
        );
        ui.separator();
        button(
            ui,
            "strategy.trunk",
            egui::Button::selectable(m.plan.active.is_none(), "Trunk"),
            Command::SetStrategy(None),
            commands,
            layout,
        );
        for (i, s) in m.plan.strategies.iter().enumerate() {
            button(
                ui,
                &format!("strategy.{i}"),
                egui::Button::selectable(m.plan.active == Some(i), s.name.as_str()),
                Command::SetStrategy(Some(i)),
                commands,
                layout,
            );
        }
        button(
            ui,
            "strategy.new",
            egui::Button::new("+ Strategy"),
            Command::NewStrategy,
            commands,
            layout,
        );
    });
    let job = m.job;
    if job.running > 0 {
        ui.add(
            egui::ProgressBar::new(job.progress)
                .text(format!("partitioning… ({} queued)", job.running))
                .desired_width(ui.available_width()),
        );
    } else if let Some(e) = &job.error {
        ui.colored_label(Color32::from_rgb(230, 90, 80), e);
    } else if let Some(ms) = job.last_ms {
        ui.label(format!(
            "last partition {ms:.0} ms · {} operations",
            m.plan.ops.len()
        ));
    } else {
        ui.label(format!("{} operations", m.plan.ops.len()));
    }
    match (&m.plan.pending, m.preview, m.falloff_cells) {
        (Some(_), Some(p), Some(cells)) => {
            ui.label(format!(
                "preview: {} inside, tumour {} · falloff {cells} cells",
                ml(p.inside_volume),
                ml(p.inside_tumour)
            ));
        }
        (Some(_), Some(p), None) => {
            ui.label(format!(
                "preview: {} inside the tool, tumour {}",
                ml(p.inside_volume),
                ml(p.inside_tumour)
            ));
        }
        (Some(_), None, Some(cells)) => {
            ui.label(format!("placed: grid · falloff {cells} cells"));
        }
        (Some(t), None, None) => {
            ui.label(format!("placed: {}", t.describe()));
        }
        (None, _, _) => {
            ui.label("pick a tool, place it with the pen, then Partition");
        }
    }
    ui.separator();
    match shown.tab {
        PanelTab::Compare => {
            *shown.compare_cells = super::compare::show(ui, m.figures.as_ref(), m.plan.active);
            last_row(ui, shown);
            return;
        }
        PanelTab::Regions => {}
    }
    let v = m.volumes;
    ui.label(format!(
        "resected {} · remnant {} ({:.1} %) · tumour left {}",
        ml(v.resected),
        ml(v.remnant),
        v.remnant_percent,
        ml(v.tumour_in_remnant)
    ));
    egui::Grid::new("regions").striped(true).show(ui, |ui| {
        for r in m.regions.iter().take(MAX_ROWS) {
            let color = r.color;
            // The swatch is a label that takes clicks: it lays out as before.
            button(
                ui,
                &format!("region.{}.color", r.name),
                egui::Label::new(RichText::new("■").color(srgb(color))).sense(egui::Sense::click()),
                Command::SetRegionColor {
                    key: r.key,
                    color: Some(crate::plan::colors::next_color(color)),
                },
                commands,
                layout,
            );
            ui.label(if r.name.is_empty() {
                "organ"
            } else {
                r.name.as_str()
            });
            ui.label(ml(r.volume));
            ui.label(if r.tumour_volume > 0.0 {
                format!("tumour {}", ml(r.tumour_volume))
            } else {
                String::new()
            });
            ui.horizontal(|ui| {
                for (mode, label, tag) in [
                    (Visibility::Shown, "Show", "show"),
                    (Visibility::Ghosted, "Ghost", "ghost"),
                    (Visibility::Hidden, "Hide", "hide"),
                ] {
                    button(
                        ui,
                        &format!("region.{}.{tag}", r.name),
                        egui::Button::selectable(r.visibility == mode, label),
                        Command::SetVisibility { key: r.key, mode },
                        commands,
                        layout,
                    );
                }
            });
            ui.end_row();
        }
    });
    if m.regions.len() > MAX_ROWS {
        ui.label(format!("… and {} more regions", m.regions.len() - MAX_ROWS));
    }
    last_row(ui, shown);
}

/// Recentre, Save, Open and the tabs. Last, so that nothing above moves (recorded
/// sessions click by position); Save and Open came after Recentre, to its right, so
/// it stays where it was, and the tabs after them.
fn last_row(ui: &mut egui::Ui, shown: &mut Shown<'_>) {
    let (commands, layout) = (&mut *shown.commands, &mut *shown.layout);
    ui.horizontal(|ui| {
        button(
            ui,
            "recentre",
            egui::Button::new("Recentre the organ"),
            Command::Recentre,
            commands,
            layout,
        );
        button(
            ui,
            "plan.save",
            egui::Button::new("Save"),
            Command::SavePlan,
            commands,
            layout,
        );
        button(
            ui,
            "plan.open",
            egui::Button::new("Open"),
            Command::OpenPlan,
            commands,
            layout,
        );
        ui.separator();
        for (tab, label, name) in [
            (PanelTab::Regions, "Regions", "tab.regions"),
            (PanelTab::Compare, "Compare", "tab.compare"),
        ] {
            button(
                ui,
                name,
                egui::Button::selectable(shown.tab == tab, label),
                Command::ShowTab(tab),
                commands,
                layout,
            );
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::partition::tool::Tool;

    fn model<'a>(plan: &'a Plan, regions: &'a [ViewRegion], job: &'a JobStatus) -> PanelModel<'a> {
        PanelModel {
            plan,
            regions,
            volumes: Volumes::default(),
            job,
            preview: None,
            undo_redo: (true, false),
            falloff_cells: None,
            figures: None,
        }
    }

    /// One frame; its texture changes are dropped (no renderer here).
    fn run(d: &mut PanelDriver, t: f64, events: &[PanelEvent], m: &PanelModel<'_>) -> Vec<Command> {
        let (c, mut out) = d.run(t, events, m);
        out.textures_delta.clear();
        c
    }

    fn click(d: &mut PanelDriver, t: f64, name: &str, m: &PanelModel<'_>) -> Vec<Command> {
        let (x, y) = d
            .widget(name)
            .unwrap_or_else(|| panic!("no widget {name}: {:?}", d.widget_names()));
        let c1 = run(d, t, &[PanelEvent::Move(x, y), PanelEvent::Press(x, y)], m);
        let c2 = run(d, t + 0.1, &[PanelEvent::Release(x, y)], m);
        [c1, c2].concat()
    }

    #[test]
    fn recentre_is_a_button_inside_the_panel_even_when_it_is_full() {
        let mut plan = Plan::default();
        for _ in 0..2 {
            plan.new_strategy();
        }
        let job = JobStatus {
            error: Some("a message on the status line".into()),
            ..JobStatus::default()
        };
        // More regions than the panel lists, so the "and more" line shows too.
        let regions: Vec<ViewRegion> = (0..MAX_ROWS as u64 + 3)
            .map(|key| ViewRegion {
                key,
                name: format!("{key:03b}"),
                tets: 1,
                volume: 1000.0,
                tumour_volume: 10.0,
                visibility: Visibility::Shown,
                color: crate::plan::colors::region_color(key as usize),
            })
            .collect();
        let m = model(&plan, &regions, &job);
        let mut d = PanelDriver::default();
        for k in 0..2 {
            run(&mut d, k as f64 * 0.02, &[], &m);
        }
        assert_eq!(click(&mut d, 1.0, "recentre", &m), vec![Command::Recentre]);
        assert_eq!(click(&mut d, 2.0, "plan.save", &m), vec![Command::SavePlan]);
        assert_eq!(click(&mut d, 3.0, "plan.open", &m), vec![Command::OpenPlan]);
        let (w, h) = (PANEL_PIXELS.0 as f32, PANEL_PIXELS.1 as f32);
        for (name, r) in d.widget_rects() {
            assert!(
                r[0] >= 0.0 && r[1] >= 0.0 && r[2] <= w && r[3] <= h,
                "{name} at {r:?} is outside the {w}×{h} panel"
            );
        }
    }

    /// The tabs give their commands; the Compare tab shows every view's figures as
    /// `compare_table` lays them out, R0 as "R0", marks the active view, and fits the
    /// panel with the most columns and tumours it lists.
    #[test]
    fn the_compare_tab_shows_the_figures_side_by_side_inside_the_panel() {
        use crate::interact::compare::{compare_table, sample_figures, MAX_COLUMNS};
        // More views than columns (the strategies' buttons are not what is tested).
        let (plan, two) = sample_figures();
        let views: Vec<_> = two
            .iter()
            .cloned()
            .chain((1..MAX_COLUMNS).map(|s| crate::plan::report::ViewFigures {
                strategy: Some(s),
                name: format!("Strategy {}", s + 1),
                ..two[1].clone()
            }))
            .collect();
        let mut views = views;
        for v in &mut views {
            let t = v.tumours[0].clone();
            v.tumours = vec![t.clone(), t.clone(), t];
        }
        assert_eq!(plan.active, Some(0));
        let job = JobStatus::default();
        let mut m = model(&plan, &[], &job);
        m.figures = Some(FiguresPanel {
            views: &views,
            stale: false,
            ms: 3.0,
        });
        let mut d = PanelDriver::default();
        for k in 0..2 {
            run(&mut d, k as f64 * 0.02, &[], &m);
        }
        assert_eq!(d.tab(), PanelTab::Regions);
        assert!(d.compare_cells().is_empty());
        let show = click(&mut d, 1.0, "tab.compare", &m);
        assert_eq!(show, vec![Command::ShowTab(PanelTab::Compare)]);
        d.set_tab(PanelTab::Compare);
        run(&mut d, 1.5, &[], &m);
        assert_eq!(d.tab(), PanelTab::Compare);
        let cells = d.compare_cells().to_vec();
        assert_eq!(cells, compare_table(&views, Some(0)));
        assert_eq!(cells[0][1], "Trunk");
        assert_eq!(cells[0][2], "▶ Strategy 1");
        let left = cells.iter().find(|r| r[0] == "tumour m2 left").unwrap();
        assert_eq!(left[1], "R0");
        assert_eq!(left[2], "0.50 mL");
        let (w, h) = (PANEL_PIXELS.0 as f32, PANEL_PIXELS.1 as f32);
        for (name, r) in d.widget_rects() {
            assert!(
                r[0] >= 0.0 && r[1] >= 0.0 && r[2] <= w && r[3] <= h,
                "{name} at {r:?} is outside the {w}×{h} panel"
            );
        }
        let shapes_bottom = d.context().globally_used_rect().max;
        assert!(
            shapes_bottom.x <= w && shapes_bottom.y <= h,
            "the Compare tab's contents reach {shapes_bottom:?}"
        );
        let show = click(&mut d, 2.0, "tab.regions", &m);
        assert_eq!(show, vec![Command::ShowTab(PanelTab::Regions)]);
        d.set_tab(PanelTab::Regions);
        run(&mut d, 2.5, &[], &m);
        assert_eq!(d.tab(), PanelTab::Regions);
        assert!(d.compare_cells().is_empty());
    }

    #[test]
    fn the_pens_tip_button_on_a_panel_widget_issues_its_command() {
        use crate::interact::{Button, ButtonEdge, InputFrame, Interaction, PanelGeometry, Pose};
        let plan = Plan::default();
        let job = JobStatus::default();
        let m = model(&plan, &[], &job);
        let mut d = PanelDriver::default();
        run(&mut d, 0.0, &[], &m);
        let g = PanelGeometry {
            world_from_panel: Pose::new(
                glam::Vec3::new(0.1, 1.2, -0.3),
                glam::Quat::from_rotation_y(-0.4),
            ),
            pixels: d.pixels(),
        };
        let (x, y) = d.widget("tool.sphere").unwrap();
        let pen = g.pen_pointing_at(x, y, 0.02);
        let mut i = Interaction::default();
        let mut commands = Vec::new();
        for (k, pressed) in [(1, true), (2, false)] {
            let t = k as f64 * 0.1;
            let input = InputFrame {
                t,
                pen: Some(pen),
                panel: Some(g.world_from_panel),
                edges: vec![ButtonEdge {
                    t,
                    button: Button::Tip,
                    pressed,
                    pen: Some(pen),
                }],
                ..InputFrame::default()
            };
            let world = crate::interact::Surroundings {
                panel: Some(&g),
                mesh_from_world: &|v| v,
                organ: None,
                organ_box: crate::geom::Aabb::EMPTY,
            };
            let u = i.update_inner(&input, None, &world);
            commands.extend(run(&mut d, t, &u.panel_events, &m));
        }
        assert_eq!(commands, vec![Command::AddTool(ToolKind::Sphere)]);
    }

    #[test]
    fn pen_on_a_panel_button_clicks_it() {
        let plan = Plan {
            pending: Some(Tool::Sphere {
                center: [0.0; 3],
                radius: 1.0,
            }),
            ..Plan::default()
        };
        let regions = [ViewRegion {
            key: 0,
            name: "0".into(),
            tets: 1,
            volume: 1000.0,
            tumour_volume: 0.0,
            visibility: Visibility::Shown,
            color: crate::plan::colors::region_color(0),
        }];
        let job = JobStatus::default();
        let m = model(&plan, &regions, &job);
        let mut d = PanelDriver::default();
        for k in 0..2 {
            run(&mut d, k as f64 * 0.02, &[], &m);
        }
        assert_eq!(
            click(&mut d, 1.0, "partition", &m),
            vec![Command::Partition]
        );
        assert_eq!(
            click(&mut d, 2.0, "tool.cylinder", &m),
            vec![Command::AddTool(ToolKind::Cylinder)]
        );
        assert_eq!(
            click(&mut d, 3.0, "region.0.hide", &m),
            vec![Command::SetVisibility {
                key: 0,
                mode: Visibility::Hidden
            }]
        );
        // The swatch gives the region the palette's next colour.
        assert_eq!(
            click(&mut d, 3.5, "region.0.color", &m),
            vec![Command::SetRegionColor {
                key: 0,
                color: Some(crate::plan::colors::Rgb::of_linear(
                    crate::plan::colors::region_color(1)
                )),
            }]
        );
        assert_eq!(click(&mut d, 4.0, "undo", &m), vec![Command::Undo]);
        // Redo is disabled: clicking it does nothing.
        assert!(click(&mut d, 5.0, "redo", &m).is_empty());
        // A press on one button released on another is no click.
        let (a, b) = (d.widget("undo").unwrap(), d.widget("partition").unwrap());
        let c1 = run(
            &mut d,
            6.0,
            &[PanelEvent::Move(a.0, a.1), PanelEvent::Press(a.0, a.1)],
            &m,
        );
        let c2 = run(
            &mut d,
            6.1,
            &[PanelEvent::Move(b.0, b.1), PanelEvent::Release(b.0, b.1)],
            &m,
        );
        assert!(c1.is_empty() && c2.is_empty(), "{c1:?} {c2:?}");
    }
}
