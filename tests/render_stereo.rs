//! Stereo frames and externally owned target images (what an OpenXR swapchain hands
//! the renderer), on the Vulkan device with the validation layer: both eyes see both
//! regions, the eye offset shifts the image the right way, each layer holds exactly
//! its eye's frame, and the renderer leaves the images to their owner.

mod support;

use resect::render::{Camera, ExternalTestImages, EyeView, Frame, Scene};
use support::*;

const W: u32 = 160;
const H: u32 = 120;
const IPD: f32 = 0.3;

/// Mean x of the pixels of organ region `region`.
fn centroid_x(frame: &Frame, region: u32) -> f64 {
    let value = resect::render::encode_region_id(region);
    let (mut sum, mut n) = (0.0, 0usize);
    for y in 0..frame.height {
        for x in 0..frame.width {
            if frame.id(x, y) == value {
                sum += f64::from(x);
                n += 1;
            }
        }
    }
    assert!(n > 0, "region {region} is visible");
    sum / n as f64
}

fn eyes(scene: &Scene) -> ([Camera; 2], [EyeView; 2]) {
    let aspect = W as f32 / H as f32;
    let cams = [-0.5 * IPD, 0.5 * IPD].map(|o| scene.camera.shifted_right(o));
    (cams, scene.camera.stereo(IPD, aspect))
}

#[test]
fn stereo_eyes_see_both_regions_shifted_apart_with_their_own_ids() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let scene = side_by_side();
    let (cams, views) = eyes(&scene);
    let [left, right] = renderer
        .render_stereo_offscreen(&scene, views, W, H)
        .unwrap();
    for (name, frame) in [("left", &left), ("right", &right)] {
        let (r1, r2) = (frame.region_pixels(1), frame.region_pixels(2));
        eprintln!("{name}: region 1 {r1} px, region 2 {r2} px");
        assert!(r1 > 1000 && r2 > 1000, "{name} eye sees both regions");
    }
    // The left eye sits left of the centre, so the scene appears further right to it.
    for region in [1, 2] {
        let (l, r) = (centroid_x(&left, region), centroid_x(&right, region));
        eprintln!("region {region}: centroid x left eye {l:.1}, right eye {r:.1}");
        assert!(l > r + 2.0, "region {region}: left {l:.1} vs right {r:.1}");
    }
    assert_ne!(left.ids, right.ids, "the eyes differ");
    // Each eye is exactly a mono frame from the shifted camera: ids and colour.
    for (cam, frame) in cams.iter().zip([&left, &right]) {
        let mono = renderer
            .render_offscreen(
                &Scene {
                    camera: *cam,
                    ..scene.clone()
                },
                W,
                H,
            )
            .unwrap();
        assert_eq!(mono.ids, frame.ids);
        assert_eq!(mono.rgba, frame.rgba);
    }
    assert_validation_clean(&renderer);
}

#[test]
fn external_array_images_get_one_eye_per_layer_and_stay_with_their_owner() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let scene = side_by_side();
    let (_, views) = eyes(&scene);
    // Twice: a multiview frame uses one frame slot, and each slot makes its style
    // table on first use; after two frames the allocator's state is settled.
    let stereo = renderer
        .render_stereo_offscreen(&scene, views, W, H)
        .unwrap();
    let again = renderer
        .render_stereo_offscreen(&scene, views, W, H)
        .unwrap();
    assert_eq!(again, stereo);
    let before = renderer.memory_report();
    let images = ExternalTestImages::allocate(&renderer, 3, W, H, 2).unwrap();
    {
        let target = images.target(&renderer).unwrap();
        assert_eq!((target.image_count(), target.layers()), (3, 2));
        // Twice into image 1 (the second frame finds it in COLOR_ATTACHMENT_OPTIMAL),
        // once into image 2 with the eyes swapped.
        renderer
            .render_external(&scene, &target, 1, &views)
            .unwrap();
        renderer
            .render_external(&scene, &target, 1, &views)
            .unwrap();
        renderer
            .render_external(&scene, &target, 2, &[views[1], views[0]])
            .unwrap();
        // Wrong layer count and image index are named errors, not UB.
        let err = renderer
            .render_external(&scene, &target, 0, &views[..1])
            .unwrap_err();
        assert!(
            err.to_string().contains("1 views for 2 array layers"),
            "{err}"
        );
        let err = renderer
            .render_external(&scene, &target, 3, &views)
            .unwrap_err();
        assert!(err.to_string().contains("image 3"), "{err}");
    }
    for layer in 0..2u32 {
        let pixels = images.read_layer(&mut renderer, 1, layer).unwrap();
        assert_eq!(
            pixels, stereo[layer as usize].rgba,
            "image 1, layer {layer}"
        );
        let swapped = images.read_layer(&mut renderer, 2, layer).unwrap();
        assert_eq!(
            swapped,
            stereo[1 - layer as usize].rgba,
            "image 2, layer {layer}"
        );
    }
    assert_ne!(stereo[0].rgba, stereo[1].rgba);
    // The renderer allocated nothing for the external images (same allocator state
    // once the read-back buffers are gone) and destroyed none of them: destroying
    // them here is the first and only destroy, and validation stays quiet.
    assert_eq!(renderer.memory_report().allocations, before.allocations);
    images.destroy(&renderer);
    // The renderer still works after its external images are gone.
    let again = renderer.render_offscreen(&scene, W, H).unwrap();
    assert!(again.region_pixels(1) > 1000);
    assert_validation_clean(&renderer);
}

/// A UI panel (egui, one red button) facing +Z at the origin in front of a sphere, and
/// the camera that fits it; `frame` 0 is egui's invisible sizing pass.
fn panel_scene(ctx: &resect::render::egui::Context) -> Scene {
    use resect::render::egui;
    let (w, h) = (200.0, 140.0);
    let input = egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(w, h),
        )),
        ..Default::default()
    };
    let output = ctx.run_ui(input, |ui| {
        egui::Window::new("Tools")
            .fixed_pos([8.0, 8.0])
            .show(ui.ctx(), |ui| {
                ui.add(egui::Button::new("CUT").fill(egui::Color32::from_rgb(230, 40, 30)));
            });
    });
    let corners = resect::app::gizmo::panel_face(glam::Mat4::IDENTITY, 4.0);
    Scene {
        camera: Camera::fit([-0.6, -0.45, -0.4], [0.6, 0.45, 0.1]),
        organ: sphere([0.0, 0.0, -0.3], 0.25, 1),
        panel: Some(resect::render::PanelQuad {
            corners,
            pixels: (w as u32, h as u32),
            window_rect: None,
            ui: std::sync::Arc::new(resect::render::PanelUi::from_output(ctx, output)),
        }),
        ..Scene::default()
    }
}

/// The cut phantom with every region opaque and no translucent gizmo.
fn opaque(scene: &Scene) -> Scene {
    use resect::render::DrawMode;
    let mut scene = scene.clone();
    for style in &mut scene.styles {
        if let DrawMode::Ghost { .. } = style.mode {
            style.mode = DrawMode::Opaque;
        }
    }
    scene.extra.retain(|(_, color)| color[3] >= 1.0);
    scene
}

/// Single-pass multiview stereo (one pass, view mask 0b11, 2-layer images) gives the
/// frames of one pass per eye: offscreen and into external layers, for the cut phantom
/// (opaque) and for a UI panel in front of a sphere. Translucent scenes (the phantom with
/// a ghosted lobe and its plane gizmo) take one pass per eye (see `stereo_path`).
#[test]
fn multiview_frames_equal_one_pass_per_eye_frames() {
    let Some(mut multiview) = renderer() else {
        return;
    };
    let Some(mut two_pass) = renderer_with(resect::render::RendererOptions {
        two_pass_stereo: true,
        ..Default::default()
    }) else {
        return;
    };
    use resect::render::StereoPath;
    assert!(
        multiview.device_info().multiview,
        "Vulkan 1.1+ devices have multiview"
    );
    let (ghosted, [_, inside]) = cut_phantom_scene(5_000);
    let phantom = opaque(&ghosted);
    assert_eq!(multiview.stereo_path(&phantom, 2), StereoPath::Multiview);
    assert_eq!(
        multiview.stereo_path(&ghosted, 2),
        StereoPath::OnePassPerEye
    );
    assert_eq!(two_pass.stereo_path(&phantom, 2), StereoPath::OnePassPerEye);
    let ctx = resect::render::egui::Context::default();
    ctx.global_style_mut(|style| style.animation_time = 0.0);
    let sizing_pass = panel_scene(&ctx);
    let panel = panel_scene(&ctx);
    let aspect = W as f32 / H as f32;
    let scenes = [
        ("sizing", &sizing_pass),
        ("phantom", &phantom),
        ("panel", &panel),
        ("ghosted phantom", &ghosted),
    ];
    for (name, scene) in scenes {
        let views = scene.camera.stereo(IPD, aspect);
        let one = multiview
            .render_stereo_offscreen(scene, views, W, H)
            .unwrap();
        let two = two_pass
            .render_stereo_offscreen(scene, views, W, H)
            .unwrap();
        for eye in 0..2 {
            let (a, b) = (&one[eye], &two[eye]);
            assert_eq!(a.ids, b.ids, "{name}, eye {eye}: ids");
            let (max, over) = image_difference(&a.rgba, &b.rgba, 0);
            eprintln!("{name}, eye {eye}: colour differs by at most {max} in {over} px");
            assert_eq!((max, over), (0, 0), "{name}, eye {eye}: colour");
        }
        assert_ne!(one[0].ids, one[1].ids, "{name}: the eyes differ");
    }
    let views = phantom.camera.stereo(IPD, aspect);
    let expected = multiview
        .render_stereo_offscreen(&phantom, views, W, H)
        .unwrap();
    assert!(expected.iter().all(|f| f.region_pixels(inside) > 500));
    let panel_views = panel.camera.stereo(IPD, aspect);
    let panel_frames = two_pass
        .render_stereo_offscreen(&panel, panel_views, W, H)
        .unwrap();
    for frame in &panel_frames {
        let red = frame
            .rgba
            .chunks_exact(4)
            .filter(|p| p[0] > 180 && p[1] < 90)
            .count();
        assert!(red > 50, "the panel's button is drawn: {red} px");
    }

    // External layers: one multiview pass and two single-view passes put the same
    // pixels into the same layers.
    let [left_eye, right_eye] = views;
    for renderer in [&mut multiview, &mut two_pass] {
        let images = ExternalTestImages::allocate(renderer, 1, W, H, 2).unwrap();
        {
            let target = images.target(renderer).unwrap();
            renderer
                .render_external(&phantom, &target, 0, &[left_eye, right_eye])
                .unwrap();
        }
        for layer in 0..2u32 {
            let pixels = images.read_layer(renderer, 0, layer).unwrap();
            assert_eq!(pixels, expected[layer as usize].rgba, "layer {layer}");
        }
        images.destroy(renderer);
        assert_validation_clean(renderer);
    }
}
