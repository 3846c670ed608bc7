//! The one-page PNG summary of `resect export`: a headless render of every view
//! (the trunk and each strategy; its shown regions opaque, ghosted and resected ones
//! translucent, tumours inside, in the client's colours), then a stacked bar chart
//! of the regions' volumes per view drawn by `plotters`, composed into one image.

use anyhow::{anyhow, Context, Result};
use plotters::coord::ranged1d::{IntoSegmentedCoord, SegmentValue, SegmentedCoord};
use plotters::coord::types::{RangedCoordf64, RangedCoordi32};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use resect::app::cut_colors::{colour_cut, CutColors};
use resect::app::scene::{organ_part, recolor, snapshot_parts, tumour_triangles, OrganPart};
use resect::plan::export::{ExportModel, ExportView};
use resect::plan::Visibility;
use resect::render::{self, Camera, Scene};
use resect::view::DrawMode;

use super::report::PlanPartition;

/// Panels per row of the summary.
const COLUMNS: usize = 3;
/// Height of the chart below the panels, pixels.
const CHART_HEIGHT: u32 = 360;
/// Opacity of ghosted and resected regions in the pictures.
const GHOST_ALPHA: f32 = 0.3;
/// The font plotters draws with (egui's own, already built in: no system fonts).
const FONT: &str = "sans-serif";

/// The summary's page size for `views` panels of `panel` pixels.
pub fn page_size(views: usize, (w, h): (u32, u32)) -> (u32, u32) {
    let cols = views.clamp(1, COLUMNS) as u32;
    let rows = views.div_ceil(COLUMNS).max(1) as u32;
    (cols * w, rows * h + CHART_HEIGHT)
}

/// The scene of view `v`: its regions (ghosted and resected ones translucent) and
/// the tumours.
fn view_scene(pp: &PlanPartition, v: &ExportView, aspect: f32) -> Scene {
    let mode = |r: &resect::plan::export::ExportRegion| match r.visibility {
        Visibility::Shown => DrawMode::Opaque,
        Visibility::Ghosted | Visibility::Hidden => DrawMode::Ghost { alpha: GHOST_ALPHA },
    };
    let regions: Vec<(u64, DrawMode)> = v.regions.iter().map(|r| (r.key, mode(r))).collect();
    let parts = snapshot_parts(&pp.part);
    let mut part = organ_part(&pp.part, v.mask, &regions);
    let colors: Vec<[f32; 4]> = v.regions.iter().map(|r| r.color).collect();
    recolor(&mut part.styles, &colors);
    // The cut coloured by its distance to the tumours, as in every other picture.
    let tumours = tumour_triangles_of(pp, &parts.tumours);
    colour_cut(&pp.part, &mut part, &tumours, &CutColors::default());
    let OrganPart { mesh, styles } = part;
    let mode_of = |code: u64| {
        regions
            .iter()
            .find(|(k, _)| *k == code & v.mask)
            .map_or(DrawMode::Hidden, |(_, m)| *m)
    };
    let extra = parts
        .tumours
        .iter()
        .flat_map(|t| t.styled(mode_of))
        .collect();
    let points: Vec<[f32; 3]> = (pp.part.mesh.positions.iter())
        .map(|p| p.map(|c| c as f32))
        .collect();
    Scene {
        organ: mesh,
        styles,
        extra,
        xray: Vec::new(),
        camera: Camera::three_quarter(&points, aspect),
        panel: None,
    }
}

/// The tumours' triangles: the mesh's tumour materials and the tumour files.
fn tumour_triangles_of(
    pp: &PlanPartition,
    materials: &[resect::app::scene::InnerSurface],
) -> Vec<[resect::geom::P3; 3]> {
    let mut tris = tumour_triangles(materials.iter().map(|t| &t.mesh));
    for f in &pp.tumour_files {
        let s = &f.surface;
        tris.extend(
            s.triangles
                .iter()
                .map(|t| t.map(|v| s.positions[v as usize])),
        );
    }
    tris
}

/// Renders every view's picture, `panel` pixels each.
fn render_views(
    pp: &PlanPartition,
    m: &ExportModel,
    panel: (u32, u32),
    gpu: &Option<String>,
) -> Result<Vec<render::Frame>> {
    let mut r = render::Renderer::new(super::render::renderer_options(gpu))?;
    r.check_offscreen_size(panel.0, panel.1)
        .context("--panel-size")?;
    let aspect = panel.0 as f32 / panel.1 as f32;
    m.views
        .iter()
        .map(|v| Ok(r.render_offscreen(&view_scene(pp, v, aspect), panel.0, panel.1)?))
        .collect()
}

/// `c` (linear, as the renderer takes it) as an sRGB plotters colour, lightened
/// towards white by `lighten` in [0, 1].
fn srgb(c: [f32; 4], lighten: f32) -> RGBColor {
    let to = |x: f32| {
        let s = resect::plan::colors::srgb_of_linear(x);
        ((s + (1.0 - s) * lighten).clamp(0.0, 1.0) * 255.0).round() as u8
    };
    RGBColor(to(c[0]), to(c[1]), to(c[2]))
}

/// Copies each frame into its cell of the RGB page `buf` (`width` pixels wide).
fn place_frames(buf: &mut [u8], width: u32, frames: &[render::Frame]) {
    for (i, f) in frames.iter().enumerate() {
        let (x0, y0) = (
            (i % COLUMNS) as u32 * f.width,
            (i / COLUMNS) as u32 * f.height,
        );
        for y in 0..f.height {
            for x in 0..f.width {
                let p = f.pixel(x, y);
                let o = (((y0 + y) * width + x0 + x) * 3) as usize;
                buf[o..o + 3].copy_from_slice(&p[..3]);
            }
        }
    }
}

/// A plotters error as the summary's.
fn chart_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("the summary chart: {e}")
}

/// A view's caption: its name and its remnant's volume and share.
fn caption(v: &ExportView) -> String {
    let total: f64 = v.regions.iter().map(|r| r.volume_ml).sum();
    let remnant: f64 = v
        .regions
        .iter()
        .filter(|r| !r.resected)
        .map(|r| r.volume_ml)
        .sum();
    let share = if total > 0.0 {
        100.0 * remnant / total
    } else {
        0.0
    };
    format!("{}: remnant {remnant:.0} mL ({share:.1} %)", v.name)
}

/// The chart's bars: per view, its regions stacked in their colours (resected
/// ones lighter), each labelled with its code and mL where it is tall enough.
fn draw_bars<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<SegmentedCoord<RangedCoordi32>, RangedCoordf64>>,
    m: &ExportModel,
    top: f64,
) -> Result<()> {
    for (i, v) in m.views.iter().enumerate() {
        let mut base = 0.0;
        for r in &v.regions {
            let (i, lo, hi) = (i as i32, base, base + r.volume_ml);
            base = hi;
            let fill = srgb(r.color, if r.resected { 0.55 } else { 0.0 });
            let corners = [
                (SegmentValue::Exact(i), lo),
                (SegmentValue::Exact(i + 1), hi),
            ];
            let mut bar = Rectangle::new(corners, fill.filled());
            bar.set_margin(0, 0, 30, 30);
            chart
                .draw_series(std::iter::once(bar))
                .map_err(chart_error)?;
            if (hi - lo) / top > 0.06 {
                let label = format!("{} {:.0}", r.code, r.volume_ml);
                let at = (SegmentValue::CenterOf(i), 0.5 * (lo + hi));
                let text = Text::new(label, at, (FONT, 14));
                chart
                    .draw_series(std::iter::once(text))
                    .map_err(chart_error)?;
            }
        }
    }
    Ok(())
}

/// The stacked bar chart of the views' region volumes into `area`.
fn draw_chart<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, m: &ExportModel) -> Result<()> {
    area.fill(&WHITE).map_err(chart_error)?;
    let totals = m
        .views
        .iter()
        .map(|v| v.regions.iter().map(|r| r.volume_ml).sum::<f64>());
    let top = totals.fold(0.0, f64::max).max(1e-9) * 1.08;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Region volumes per strategy (mL; lighter: resected)",
            (FONT, 20),
        )
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(60)
        // Segments 0..=n-1: one per view (a segmented range includes its end).
        .build_cartesian_2d((0..m.views.len() as i32 - 1).into_segmented(), 0.0..top)
        .map_err(chart_error)?;
    let names: Vec<String> = m.views.iter().map(|v| v.name.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(WHITE)
        .x_label_formatter(&|x| match x {
            SegmentValue::CenterOf(i) => names.get(*i as usize).cloned().unwrap_or_default(),
            SegmentValue::Exact(_) | SegmentValue::Last => String::new(),
        })
        .y_desc("mL")
        .label_style((FONT, 15))
        .draw()
        .map_err(chart_error)?;
    draw_bars(&mut chart, m, top)
}

/// Draws the captions over the panels and the chart below them.
fn draw_page(buf: &mut [u8], size: (u32, u32), m: &ExportModel, panel: (u32, u32)) -> Result<()> {
    let root = BitMapBackend::with_buffer(buf, size).into_drawing_area();
    for (i, v) in m.views.iter().enumerate() {
        let x = (i % COLUMNS) as i32 * panel.0 as i32 + 10;
        let y = (i / COLUMNS) as i32 * panel.1 as i32 + 8;
        let style = (FONT, 20).into_font().color(&WHITE);
        root.draw_text(&caption(v), &style, (x, y))
            .map_err(chart_error)?;
    }
    let (_, chart_area) = root.split_vertically(size.1 - CHART_HEIGHT);
    draw_chart(&chart_area, m)?;
    root.present().map_err(chart_error)?;
    Ok(())
}

/// The summary page of `m` as PNG bytes.
pub fn summary(
    pp: &PlanPartition,
    m: &ExportModel,
    panel: (u32, u32),
    gpu: &Option<String>,
) -> Result<Vec<u8>> {
    // A second registration (a second export in one process) is harmless.
    let _ =
        plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    let frames = render_views(pp, m, panel, gpu)?;
    let size = page_size(m.views.len(), panel);
    let mut rgb = vec![255u8; (size.0 * size.1 * 3) as usize];
    place_frames(&mut rgb, size.0, &frames);
    draw_page(&mut rgb, size, m, panel)?;
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().context("summary.png")?;
    w.write_image_data(&rgb).context("summary.png")?;
    w.finish().context("summary.png")?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use resect::app::cut_colors::{CUT_FAR_COLOR, CUT_NEAR_COLOR};
    use resect::partition::Tool;

    #[test]
    fn the_summarys_pictures_colour_the_cut_by_tumour_distance() {
        // The phantom cut through its tumour (as `resect render` shows it).
        let base = super::super::session::base_partition("phantom:20000").unwrap();
        let mut part = base;
        let plane = Tool::Plane {
            point: [33.5, 0.0, 0.0],
            normal: [1.0, 0.0, 0.0],
        };
        part.apply(&plane).unwrap();
        let mut plan = resect::plan::Plan::from_tools(vec![plane]).unwrap();
        plan.set_visibility(0, Visibility::Hidden);
        let model = ExportModel::build(&part, &plan);
        let pp = PlanPartition {
            part,
            plan,
            tumours: vec![resect::mesh::phantom::MAT_TUMOUR],
            tumour_files: Vec::new(),
            vessel_files: Vec::new(),
            centerline_files: Vec::new(),
        };
        let scene = view_scene(&pp, &model.views[0], 1.0);
        let colours: Vec<[f32; 4]> = scene
            .organ
            .tri_region
            .iter()
            .map(|id| scene.styles.iter().find(|s| s.id == *id).unwrap().color)
            .collect();
        let count = |c: [f32; 4]| colours.iter().filter(|&&x| x == c).count();
        assert!(
            count(CUT_NEAR_COLOR) > 20 && count(CUT_FAR_COLOR) > 20,
            "near {} far {} of {} triangles",
            count(CUT_NEAR_COLOR),
            count(CUT_FAR_COLOR),
            colours.len()
        );
    }
}
