//! The panel's Compare tab: the clinical figures of the trunk and each strategy side
//! by side, a column per view (the active one marked), as [`compare_table`] lays them
//! out: resected and remnant mL with the remnant's %, per tumour "R0" or the mL left and its
//! smallest margin to the cut, the cut surface's area and the vessels the cut
//! crosses. Figures of an older plan or snapshot are shown grey until the new ones
//! arrive.

use egui::{Color32, RichText};

use crate::plan::report::ViewFigures;

/// Views shown at most (the trunk, the active strategy, then the others in order).
pub const MAX_COLUMNS: usize = 4;
/// Tumours listed at most (the rest are counted).
pub const MAX_TUMOURS: usize = 3;
/// Characters of a tumour's name kept in a row label.
const NAME_CHARS: usize = 12;

pub use super::command::PanelTab;

/// The figures the panel compares.
#[derive(Clone, Copy, Debug)]
pub struct FiguresPanel<'a> {
    /// Trunk, then each strategy (may be of an older plan: see `stale`).
    pub views: &'a [ViewFigures],
    /// They are not those of the current plan and snapshot (new ones are coming).
    pub stale: bool,
    /// Milliseconds they took.
    pub ms: f64,
}

/// The table the Compare tab shows: a header row (an empty corner, then each view's
/// name, the active one marked "▶") and one row per figure, its label first.
pub fn compare_table(views: &[ViewFigures], active: Option<usize>) -> Vec<Vec<String>> {
    let shown = columns(views, active);
    let mut rows = vec![std::iter::once(String::new())
        .chain(shown.iter().map(|v| {
            let mark = if v.strategy == active { "▶ " } else { "" };
            format!("{mark}{}", v.name)
        }))
        .collect::<Vec<_>>()];
    let mut row = |label: String, cell: &dyn Fn(&ViewFigures) -> String| {
        rows.push(
            std::iter::once(label)
                .chain(shown.iter().map(|v| cell(v)))
                .collect(),
        );
    };
    row("resected mL".into(), &|v| format!("{:.1}", v.resected_ml));
    row("remnant mL (%)".into(), &|v| {
        format!("{:.1} ({:.0} %)", v.remnant_ml, v.remnant_percent)
    });
    let tumours = shown.first().map_or(0, |v| v.tumours.len());
    for k in 0..tumours.min(MAX_TUMOURS) {
        let name = short(&shown[0].tumours[k].name);
        row(format!("{name} left"), &|v| match v.tumours.get(k) {
            Some(t) if t.r0 => "R0".into(),
            Some(t) => format!("{:.2} mL", t.in_remnant_ml),
            None => String::new(),
        });
        row(
            format!("{name} margin"),
            &|v| match v.tumours.get(k).and_then(|t| t.margin_mm) {
                Some(m) => format!("{m:.1} mm"),
                None => "no cut".into(),
            },
        );
    }
    row("cut cm²".into(), &|v| format!("{:.1}", v.cut_area_cm2));
    row("vessels crossed".into(), &vessels_cell);
    rows
}

/// The count of crossings, with the smallest radius crossed.
fn vessels_cell(v: &ViewFigures) -> String {
    let smallest = v.vessels.iter().map(|c| c.radius_mm).min_by(f64::total_cmp);
    vessels_text(v.vessels.len(), smallest)
}

fn vessels_text(count: usize, smallest_radius_mm: Option<f64>) -> String {
    match smallest_radius_mm {
        Some(r) if count > 0 => format!("{count} · r {r:.1} mm"),
        _ => "none".into(),
    }
}

/// A tumour's name cut to fit a row label.
fn short(name: &str) -> String {
    let name = name
        .strip_prefix("material ")
        .map_or(name.to_string(), |m| format!("tumour m{m}"));
    if name.chars().count() > NAME_CHARS {
        let kept: String = name.chars().take(NAME_CHARS - 1).collect();
        format!("{kept}…")
    } else {
        name
    }
}

/// The views shown: the trunk, the active strategy, then the others, at most
/// [`MAX_COLUMNS`], in the plan's order.
fn columns(views: &[ViewFigures], active: Option<usize>) -> Vec<&ViewFigures> {
    let mut keep: Vec<usize> = Vec::new();
    let first = views.iter().position(|v| v.strategy.is_none());
    let act = views
        .iter()
        .position(|v| active.is_some() && v.strategy == active);
    for i in first.into_iter().chain(act).chain(0..views.len()) {
        if keep.len() < MAX_COLUMNS && !keep.contains(&i) {
            keep.push(i);
        }
    }
    keep.sort_unstable();
    keep.into_iter().map(|i| &views[i]).collect()
}

/// Draws the Compare tab; returns the table's cells as drawn.
pub fn show(
    ui: &mut egui::Ui,
    figures: Option<&FiguresPanel<'_>>,
    active: Option<usize>,
) -> Vec<Vec<String>> {
    let Some(f) = figures else {
        ui.label("computing the figures…");
        return Vec::new();
    };
    let table = compare_table(f.views, active);
    let hidden_views = f.views.len().saturating_sub(MAX_COLUMNS);
    let hidden_tumours = f
        .views
        .first()
        .map_or(0, |v| v.tumours.len().saturating_sub(MAX_TUMOURS));
    let mut note = if f.stale {
        "updating… (grey: figures of the plan before)".to_string()
    } else {
        format!("figures of every view ({:.0} ms)", f.ms)
    };
    if hidden_views > 0 || hidden_tumours > 0 {
        note +=
            &format!(" · {hidden_views} more views, {hidden_tumours} more tumours: resect report");
    }
    ui.label(RichText::new(note).small());
    let color = if f.stale {
        Color32::from_gray(120)
    } else {
        Color32::from_gray(220)
    };
    egui::Grid::new("compare")
        .striped(true)
        .spacing([10.0, 1.0])
        .show(ui, |ui| {
            for (r, row) in table.iter().enumerate() {
                for (c, cell) in row.iter().enumerate() {
                    let text = RichText::new(cell.as_str()).color(color);
                    ui.label(if r == 0 || c == 0 {
                        text.strong()
                    } else {
                        text
                    });
                }
                ui.end_row();
            }
        });
    table
}

/// Figures with known values for tests: a 10 mm cube of 2×2×2 blocks whose lower
/// half (z ≤ 5) is tumour (material 2), cut by the plane z = 5 with the inside
/// hidden in the trunk (0.5 mL resected with the whole tumour: R0, margin 0), and
/// one strategy that hides nothing (no cut, the tumour's 0.5 mL left).
#[cfg(test)]
pub(crate) fn sample_figures() -> (crate::plan::Plan, Vec<ViewFigures>) {
    use crate::plan::report::{figures_of, Tumour};
    let mut mesh = crate::mesh::grid::box_mesh([2, 2, 2], [0.0; 3], [10.0; 3]);
    for t in 0..mesh.tets.len() {
        let low = mesh.tets[t]
            .iter()
            .all(|&v| mesh.positions[v as usize][2] <= 5.0);
        if low {
            mesh.materials[t] = 2;
        }
    }
    let mut part =
        crate::partition::Partition::new(mesh, crate::geom::Tolerances::default()).unwrap();
    let plane = crate::partition::tool::Tool::Plane {
        point: [0.0, 0.0, 5.0],
        normal: [0.0, 0.0, 1.0],
    };
    part.apply(&plane).unwrap();
    let mut plan = crate::plan::Plan::from_tools(vec![plane]).unwrap();
    plan.set_visibility(1, crate::plan::Visibility::Hidden);
    plan.new_strategy();
    let views = figures_of(&part, &plan, &[Tumour::Material(2)], &[]);
    (plan, views)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_shows_each_views_figures_and_r0() {
        let (_, views) = sample_figures();
        // Known figures: the trunk resects the lower half, the tumour with it.
        assert!((views[0].resected_ml - 0.5).abs() < 1e-12, "{:?}", views[0]);
        assert!(views[0].tumours[0].r0);
        assert!(!views[1].tumours[0].r0);
        let t = compare_table(&views, Some(0));
        let rows: Vec<&str> = t.iter().map(|r| r[0].as_str()).collect();
        assert_eq!(
            rows,
            [
                "",
                "resected mL",
                "remnant mL (%)",
                "tumour m2 left",
                "tumour m2 margin",
                "cut cm²",
                "vessels crossed"
            ]
        );
        assert_eq!(t[0], ["", "Trunk", "▶ Strategy 1"]);
        assert_eq!(t[1], ["resected mL", "0.5", "0.0"]);
        assert_eq!(t[2], ["remnant mL (%)", "0.5 (50 %)", "1.0 (100 %)"]);
        assert_eq!(t[3], ["tumour m2 left", "R0", "0.50 mL"]);
        // The trunk's cut is the plane z = 5 across the cube: 1 cm², touching the
        // tumour's top; the strategy cuts nothing.
        assert_eq!(t[4], ["tumour m2 margin", "0.0 mm", "no cut"]);
        assert_eq!(t[5], ["cut cm²", "1.0", "0.0"]);
        assert_eq!(t[6], ["vessels crossed", "none", "none"]);
    }

    #[test]
    fn more_views_than_columns_keep_the_trunk_and_the_active_one() {
        let (_, views) = sample_figures();
        let views: Vec<ViewFigures> = std::iter::once(views[0].clone())
            .chain((0..6).map(|s| ViewFigures {
                strategy: Some(s),
                name: format!("Strategy {}", s + 1),
                ..views[1].clone()
            }))
            .collect();
        let header = &compare_table(&views, Some(5))[0];
        assert_eq!(
            header,
            &["", "Trunk", "Strategy 1", "Strategy 2", "▶ Strategy 6"]
        );
    }

    #[test]
    fn the_vessels_cell_counts_the_crossings_with_the_smallest_radius() {
        assert_eq!(vessels_text(0, None), "none");
        assert_eq!(vessels_text(2, Some(1.25)), "2 · r 1.2 mm");
    }

    #[test]
    fn long_tumour_names_are_cut() {
        assert_eq!(short("material 3"), "tumour m3");
        assert_eq!(short("a-very-long-tumour-file.stl"), "a-very-long…");
    }
}
