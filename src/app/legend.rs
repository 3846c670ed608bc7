//! The legend of a picture: one row per shown or ghosted region with its colour
//! swatch, code, volume (mL) and share of the organ, drawn by egui into a panel image
//! laid flat over the picture's top-left corner ([`PanelQuad::window_rect`]).
//!
//! The legend is left out where its text would not fit: when it would take more than
//! [`MAX_WIDTH_SHARE`] of the picture's width or [`MAX_HEIGHT_SHARE`] of its height.
//! Like every panel it writes no region ids, so pixel counts are the same with it.

use super::scene::{region_color, region_ids, View};
use crate::interact::panel::srgb;
use crate::partition::region::{code_string, region_stats};
use crate::partition::Partition;
use crate::view::{DrawMode, PanelQuad, PanelUi};
use egui::{Align2, Color32, FontId, Pos2, Rect};

/// One row of the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct LegendRow {
    /// The region's colour (linear RGBA, as drawn).
    pub color: [f32; 4],
    /// Its code (one character per operation).
    pub code: String,
    /// Whether it is drawn translucent.
    pub ghosted: bool,
    /// Its volume in mm³.
    pub volume_mm3: f64,
    /// Its share of the organ's volume, in [0, 1].
    pub share: f64,
}

/// Width of the legend in pixels.
pub const LEGEND_WIDTH: u32 = 250;
/// Height of one row (and of the header) in pixels.
pub const ROW_HEIGHT: u32 = 20;
/// Padding around the rows and distance from the picture's corner, pixels.
pub const PADDING: u32 = 8;
/// Side of a colour swatch in pixels.
pub const SWATCH: f32 = 14.0;
/// Rows listed at most; further regions are summed up in one line.
const MAX_ROWS: usize = 10;
/// The legend takes at most this share of the picture's width...
pub const MAX_WIDTH_SHARE: f32 = 0.4;
/// ...and at most this share of its height.
pub const MAX_HEIGHT_SHARE: f32 = 0.5;

/// The legend's rows: every region of `p` that `view` shows or ghosts, in code order.
pub fn legend_rows(p: &Partition, view: &View) -> Vec<LegendRow> {
    let ids = region_ids(p);
    let stats = region_stats(p);
    let total: f64 = stats.iter().map(|s| s.volume).sum();
    stats
        .iter()
        .filter_map(|s| {
            let ghosted = match view.mode_of(s.code) {
                DrawMode::Hidden => return None,
                DrawMode::Ghost { .. } => true,
                DrawMode::Opaque => false,
            };
            let id = *ids.get(&s.code)?;
            Some(LegendRow {
                color: region_color(id as usize),
                code: code_string(s.code, p.ops.len()),
                ghosted,
                volume_mm3: s.volume,
                share: if total > 0.0 { s.volume / total } else { 0.0 },
            })
        })
        .collect()
}

/// Lines the legend draws below its header: the rows, or the first ones and a line
/// summing up the rest.
fn lines(rows: usize) -> usize {
    rows.min(MAX_ROWS)
}

/// Where a legend of `rows` rows goes on a `width`×`height` picture (`[min x, min y,
/// max x, max y]` in pixels, origin top-left), or `None` when there are no rows or
/// its text would not fit.
pub fn legend_rect(rows: usize, (width, height): (u32, u32)) -> Option<[f32; 4]> {
    if rows == 0 {
        return None;
    }
    let h = (2 * PADDING + ROW_HEIGHT * (1 + lines(rows) as u32)) as f32;
    let w = LEGEND_WIDTH as f32;
    let fits = w <= MAX_WIDTH_SHARE * width as f32 && h <= MAX_HEIGHT_SHARE * height as f32;
    let at = PADDING as f32;
    fits.then_some([at, at, at + w, at + h])
}

/// Rectangle of row `k` (the header is row 0) in legend pixels.
fn row_rect(k: usize) -> Rect {
    let top = (PADDING + ROW_HEIGHT * k as u32) as f32;
    Rect::from_min_max(
        Pos2::new(PADDING as f32, top),
        Pos2::new((LEGEND_WIDTH - PADDING) as f32, top + ROW_HEIGHT as f32),
    )
}

/// Rectangle of the colour swatch of line `k` (counted from 0 below the header) in
/// legend pixels.
pub fn swatch_rect(k: usize) -> [f32; 4] {
    let r = row_rect(k + 1);
    let top = r.center().y - SWATCH / 2.0;
    [r.min.x, top, r.min.x + SWATCH, top + SWATCH]
}

/// Colour of the legend's text.
const TEXT: Color32 = Color32::from_gray(225);

/// Paints the legend of `rows` with `painter`.
fn paint(painter: &egui::Painter, rows: &[LegendRow]) {
    let font = FontId::proportional(13.0);
    let text = |r: Rect, s: &str, right: bool| {
        let (pos, align) = if right {
            (Pos2::new(r.max.x, r.center().y), Align2::RIGHT_CENTER)
        } else {
            (Pos2::new(r.min.x, r.center().y), Align2::LEFT_CENTER)
        };
        painter.text(pos, align, s, font.clone(), TEXT);
    };
    // Columns: swatch and code, volume (right-aligned), share (right-aligned).
    let columns = |r: Rect| {
        let code = Rect::from_min_max(Pos2::new(r.min.x + SWATCH + 8.0, r.min.y), r.max);
        let volume = Rect::from_min_max(r.min, Pos2::new(r.max.x - 62.0, r.max.y));
        (code, volume, r)
    };
    let (code, volume, share) = columns(row_rect(0));
    text(code, "region", false);
    text(volume, "volume", true);
    text(share, "share", true);
    let shown = if rows.len() > MAX_ROWS {
        MAX_ROWS - 1
    } else {
        rows.len()
    };
    for (k, row) in rows[..shown].iter().enumerate() {
        let [x0, y0, x1, y1] = swatch_rect(k);
        let swatch = Rect::from_min_max(Pos2::new(x0, y0), Pos2::new(x1, y1));
        painter.rect_filled(swatch, 0.0, srgb(row.color));
        let (code, volume, share) = columns(row_rect(k + 1));
        let name = if row.ghosted {
            format!("{} (ghosted)", row.code)
        } else {
            row.code.clone()
        };
        text(code, &name, false);
        text(volume, &format!("{:.1} mL", row.volume_mm3 / 1000.0), true);
        text(share, &format!("{:.1} %", 100.0 * row.share), true);
    }
    if shown < rows.len() {
        let rest = &rows[shown..];
        let (code, volume, share) = columns(row_rect(shown + 1));
        let mm3: f64 = rest.iter().map(|r| r.volume_mm3).sum();
        let part: f64 = rest.iter().map(|r| r.share).sum();
        text(code, &format!("{} more", rest.len()), false);
        text(volume, &format!("{:.1} mL", mm3 / 1000.0), true);
        text(share, &format!("{:.1} %", 100.0 * part), true);
    }
}

/// The legend of `rows` as a panel laid flat over a `width`×`height` picture, or
/// `None` where [`legend_rect`] says it does not fit.
pub fn legend_panel(rows: &[LegendRow], picture: (u32, u32)) -> Option<PanelQuad> {
    let rect = legend_rect(rows.len(), picture)?;
    let pixels = ((rect[2] - rect[0]) as u32, (rect[3] - rect[1]) as u32);
    let ctx = egui::Context::default();
    let mut raw = egui::RawInput {
        screen_rect: Some(Rect::from_min_size(
            Pos2::ZERO,
            egui::vec2(pixels.0 as f32, pixels.1 as f32),
        )),
        ..Default::default()
    };
    raw.viewports
        .entry(egui::ViewportId::ROOT)
        .or_default()
        .native_pixels_per_point = Some(1.0);
    // Painted straight onto the root layer: no window, so no invisible sizing frame.
    let out = ctx.run_ui(raw, |ui| paint(ui.painter(), rows));
    Some(PanelQuad {
        corners: [[0.0; 3]; 4],
        pixels,
        window_rect: Some(rect),
        ui: std::sync::Arc::new(PanelUi::from_output(&ctx, out)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Tolerances;
    use crate::mesh::grid::box_mesh;
    use crate::partition::region::RegionSet;
    use crate::partition::Tool;

    /// The unit box cut by z = 0.25 (inside = below) and x = 0.5 (inside = left).
    fn two_cuts() -> Partition {
        let mesh = box_mesh([4, 4, 4], [0.0; 3], [1.0; 3]);
        let mut p = Partition::new(mesh, Tolerances::default()).unwrap();
        for (point, normal) in [
            ([0.5, 0.5, 0.25], [0.0, 0.0, 1.0]),
            ([0.5; 3], [1.0, 0.0, 0.0]),
        ] {
            p.apply(&Tool::Plane { point, normal }).unwrap();
        }
        p
    }

    #[test]
    fn the_rows_are_the_drawn_regions_with_their_volumes() {
        let p = two_cuts();
        let view = View {
            hidden: RegionSet::parse("11").unwrap(),
            ghosted: RegionSet::parse("0x").unwrap(),
            ..View::default()
        };
        let rows = legend_rows(&p, &view);
        let codes: Vec<&str> = rows.iter().map(|r| r.code.as_str()).collect();
        // Codes read op 0 first: "10" is below z = 0.25 and right of x = 0.5.
        assert_eq!(codes, ["00", "10", "01"]);
        let by_code = |c: &str| rows.iter().find(|r| r.code == c).unwrap();
        // The unit box: above and right 0.75 × 0.5, below and right 0.25 × 0.5.
        assert!((by_code("00").volume_mm3 - 0.375).abs() < 1e-9);
        assert!((by_code("10").volume_mm3 - 0.125).abs() < 1e-9);
        assert!((by_code("01").share - 0.375).abs() < 1e-9);
        assert!(by_code("00").ghosted && by_code("01").ghosted && !by_code("10").ghosted);
        let ids = region_ids(&p);
        assert_eq!(by_code("01").color, region_color(ids[&0b10] as usize));
        let none = View {
            hidden: RegionSet::all(),
            ..View::default()
        };
        assert!(legend_rows(&p, &none).is_empty());
    }

    #[test]
    fn the_legend_is_left_out_where_its_text_does_not_fit() {
        let rect = legend_rect(3, (1280, 720)).unwrap();
        assert_eq!(rect, [8.0, 8.0, 258.0, 104.0]);
        assert!(
            legend_rect(3, (600, 300)).is_none(),
            "250 px is over 40 % of 600"
        );
        assert!(
            legend_rect(3, (640, 170)).is_none(),
            "96 px is over half of 170"
        );
        assert!(legend_rect(0, (1280, 720)).is_none(), "no rows, no legend");
        // Many regions: ten lines at most.
        let many = legend_rect(40, (1280, 720)).unwrap();
        assert_eq!(many[3] - many[1], (2 * PADDING + 11 * ROW_HEIGHT) as f32);
        let row = LegendRow {
            color: [0.5; 4],
            code: "0".into(),
            ghosted: false,
            volume_mm3: 1000.0,
            share: 1.0,
        };
        let panel = legend_panel(std::slice::from_ref(&row), (1280, 720)).unwrap();
        assert_eq!(panel.pixels, (LEGEND_WIDTH, 2 * PADDING + 2 * ROW_HEIGHT));
        assert!(!panel.ui.primitives.is_empty(), "something is painted");
        assert!(
            !panel.ui.textures_set.is_empty(),
            "the font atlas comes with the first frame"
        );
        assert!(legend_panel(&[row], (300, 200)).is_none());
    }
}
