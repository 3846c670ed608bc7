//! The UI panel: an egui frame drawn into its own image and sampled on a quad in the 3D
//! pass. Runs egui headless for several frames (a new window is invisible on its first
//! frame) and feeds every frame's texture changes to the renderer.

mod support;

use std::sync::Arc;

use resect::app::gizmo::panel_face;
use resect::render::egui::{self, Color32};
use resect::render::{Camera, PanelQuad, PanelUi, Scene, BACKGROUND_COLOR};

/// Panel image size in pixels.
const PIXELS: (u32, u32) = (250, 180);
/// The button's fill (sRGB bytes, as egui paints them).
const BUTTON: Color32 = Color32::from_rgb(230, 40, 30);

/// A 1.0 × 0.72 panel (0.25 m × 4 units per metre) facing +Z at the origin, the
/// camera that fits it, and an egui context without fade-in animations (the tests
/// want the settled colours).
fn panel_setup() -> ([[f32; 3]; 4], Camera, egui::Context) {
    let corners = panel_face(glam::Mat4::IDENTITY, 4.0);
    let camera = Camera::fit([-0.5, -0.36, 0.0], [0.5, 0.36, 0.05]);
    let ctx = egui::Context::default();
    ctx.global_style_mut(|style| style.animation_time = 0.0);
    (corners, camera, ctx)
}

/// The next egui frame, the button filled with `fill`, as a scene showing the panel.
fn panel_scene(
    ctx: &egui::Context,
    corners: [[f32; 3]; 4],
    camera: Camera,
    fill: Color32,
) -> Scene {
    let ui = PanelUi::from_output(ctx, ui_frame(ctx, fill));
    Scene {
        camera,
        panel: Some(PanelQuad {
            corners,
            pixels: PIXELS,
            window_rect: None,
            ui: Arc::new(ui),
        }),
        ..Scene::default()
    }
}

fn ui_frame(ctx: &egui::Context, fill: Color32) -> egui::FullOutput {
    let (w, h) = (PIXELS.0 as f32, PIXELS.1 as f32);
    let input = egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(w, h),
        )),
        ..Default::default()
    };
    ctx.run_ui(input, |ui| {
        egui::Window::new("Tools")
            .fixed_pos([8.0, 8.0])
            .fixed_size([w - 40.0, h - 60.0])
            .show(ui.ctx(), |ui| {
                ui.add_sized(
                    [w - 40.0, h - 60.0],
                    egui::Button::new(egui::RichText::new("CUT").size(32.0)).fill(fill),
                );
            });
    })
}

fn is_button_red(p: [u8; 4]) -> bool {
    let [r, g, b, _] = p.map(i32::from);
    (r - 230).abs() < 40 && (g - 40).abs() < 40 && (b - 30).abs() < 40
}

#[test]
fn egui_panel_is_drawn_on_a_quad_facing_the_camera() {
    let Some(mut renderer) = support::renderer() else {
        return;
    };
    let (corners, camera, ctx) = panel_setup();
    let (w, h) = (320u32, 240u32);
    let background = BACKGROUND_COLOR.map(|c| (c * 255.0).round() as u8);
    let mut frame = None;
    for _ in 0..3 {
        let scene = panel_scene(&ctx, corners, camera, BUTTON);
        frame = Some(renderer.render_offscreen(&scene, w, h).unwrap());
    }
    let frame = frame.expect("three frames rendered");

    // Where the quad lands on screen.
    let clip_from_world = camera.clip_from_world(w as f32 / h as f32);
    let screen: Vec<(f32, f32)> = corners
        .iter()
        .map(|&c| {
            let p = clip_from_world.project_point3(glam::Vec3::from(c));
            ((p.x + 1.0) * 0.5 * w as f32, (p.y + 1.0) * 0.5 * h as f32)
        })
        .collect();
    let (x0, x1) = (
        screen[0].0.max(0.0) as u32,
        screen[1].0.min(w as f32) as u32,
    );
    // corners[3] (top-left) is at the top of the screen (Y down).
    let (y0, y1) = (
        screen[3].1.max(0.0) as u32,
        screen[0].1.min(h as f32) as u32,
    );
    assert!(
        x1 > x0 + 100 && y1 > y0 + 70,
        "quad covers {x0}..{x1} × {y0}..{y1}"
    );

    let (mut inside, mut not_background, mut red) = (0usize, 0usize, 0usize);
    for y in y0 + 2..y1 - 2 {
        for x in x0 + 2..x1 - 2 {
            let p = frame.pixel(x, y);
            inside += 1;
            if p[..3]
                .iter()
                .zip(&background[..3])
                .any(|(a, b)| a.abs_diff(*b) > 6)
            {
                not_background += 1;
            }
            if is_button_red(p) {
                red += 1;
            }
        }
    }
    // (egui's dark window shadow comes close to the background in a few places.)
    assert!(
        not_background * 100 >= inside * 90,
        "the panel is opaque: {not_background} of {inside} pixels differ from the background"
    );
    // The button fills most of the window, which fills most of the panel.
    assert!(
        red * 100 >= inside * 30,
        "button colour on {red} of {inside} panel pixels"
    );
    // Outside the quad: background.
    let corner = frame.pixel(2, 2);
    assert!(
        corner
            .iter()
            .zip(&background)
            .take(3)
            .all(|(a, b)| a.abs_diff(*b) <= 2),
        "background outside the panel: {corner:?} vs {background:?}"
    );
    let outside_red = (0..w)
        .flat_map(|x| [(x, 0), (x, h - 1)])
        .filter(|&(x, y)| is_button_red(frame.pixel(x, y)))
        .count();
    assert_eq!(outside_red, 0, "nothing red outside the panel");
    support::assert_validation_clean(&renderer);
}

/// Panel frames that follow each other without a CPU wait (render_external does not
/// wait): each frame's egui buffers and panel image must still hold that frame's UI.
/// Every frame goes to its own external image; each must equal an offscreen frame of
/// the same scene, and only frames that change egui's textures wait for the GPU.
#[test]
fn panel_frames_in_flight_keep_their_own_ui() {
    let Some(mut renderer) = support::renderer() else {
        return;
    };
    let (corners, camera, ctx) = panel_setup();
    // Large enough that the GPU is still drawing one frame when the next is recorded.
    let (w, h) = (1280u32, 960u32);
    let frames = 8;
    let images = resect::render::ExternalTestImages::allocate(&renderer, frames, w, h, 1).unwrap();
    let view = camera.eye_view(w as f32 / h as f32);
    // The UIs first, so that frames are submitted back to back while the GPU is busy.
    let scenes: Vec<Scene> = (0..frames)
        .map(|k| {
            let fill = Color32::from_rgb(230, 20 + 25 * k as u8, 30);
            panel_scene(&ctx, corners, camera, fill)
        })
        .collect();
    let mut waits_after_warm_up = 0;
    {
        let target = images.target(&renderer).unwrap();
        for (k, scene) in scenes.iter().enumerate() {
            renderer
                .render_external(scene, &target, k, &[view])
                .unwrap();
            if k == 2 {
                // egui's first frames bring the font atlas; later ones only recolour.
                waits_after_warm_up = renderer.panel_waits();
            }
        }
    }
    assert_eq!(
        renderer.panel_waits(),
        waits_after_warm_up,
        "recoloured panel frames do not wait for the GPU"
    );
    let mut distinct = std::collections::HashSet::new();
    for (k, scene) in scenes.iter().enumerate().skip(2) {
        let got = images.read_layer(&mut renderer, k, 0).unwrap();
        let want = renderer.render_offscreen(scene, w, h).unwrap();
        assert!(got == want.rgba, "frame {k} shows another frame's panel");
        distinct.insert(got);
    }
    assert_eq!(distinct.len(), frames - 2, "every frame has its own colour");
    images.destroy(&renderer);
    support::assert_validation_clean(&renderer);
}
