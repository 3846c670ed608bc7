//! Offscreen rendering: id buffer, hidden and ghosted regions, order-independent
//! transparency, goldens. Every test runs with the validation layer and fails on any
//! validation message.

mod support;

use resect::render::{encode_region_id, DrawMode, ID_BACKGROUND, ID_XRAY};
use support::*;

const W: u32 = 160;
const H: u32 = 120;

#[test]
fn id_buffer_has_both_regions_and_background() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let frame = renderer.render_offscreen(&side_by_side(), W, H).unwrap();
    let histogram = frame.id_histogram();
    eprintln!(
        "device {:?}, msaa {}×, ids {histogram:?}",
        renderer.device_info().name,
        renderer.msaa_samples()
    );
    let r1 = frame.region_pixels(1);
    let r2 = frame.region_pixels(2);
    let background = histogram.get(&ID_BACKGROUND).copied().unwrap_or(0);
    assert!(r1 > 1000 && r2 > 1000, "both boxes visible: {histogram:?}");
    assert!(background > 1000, "background visible: {histogram:?}");
    assert_eq!(
        r1 + r2 + background,
        (W * H) as usize,
        "no other ids: {histogram:?}"
    );
    // Region 1 is the left box.
    assert_eq!(frame.id(W / 4, H / 2), encode_region_id(1));
    assert_eq!(frame.id(3 * W / 4, H / 2), encode_region_id(2));
    check_golden(&frame, "side_by_side");
    assert_validation_clean(&renderer);
}

#[test]
fn hidden_region_leaves_no_pixels() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let mut scene = side_by_side();
    scene.styles[0].mode = DrawMode::Hidden;
    let frame = renderer.render_offscreen(&scene, W, H).unwrap();
    assert_eq!(frame.region_pixels(1), 0, "{:?}", frame.id_histogram());
    assert!(frame.region_pixels(2) > 1000);
    // Where region 1 was, the colour is the background.
    let bg = frame.pixel(W / 4, H / 2);
    let expected = resect::render::BACKGROUND_COLOR.map(|c| (c * 255.0).round() as u8);
    assert!(
        image_difference(&bg, &expected, 1).1 == 0,
        "{bg:?} vs {expected:?}"
    );
    assert_validation_clean(&renderer);
}

#[test]
fn ghosted_region_shows_what_is_behind() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let mut scene = front_and_back();
    let opaque = renderer.render_offscreen(&scene, W, H).unwrap();
    assert_eq!(
        center_id(&opaque),
        encode_region_id(1),
        "front box is nearest"
    );

    scene.styles[0].mode = DrawMode::Hidden;
    let hidden = renderer.render_offscreen(&scene, W, H).unwrap();

    scene.styles[0].mode = DrawMode::Ghost { alpha: 0.4 };
    let ghost = renderer.render_offscreen(&scene, W, H).unwrap();
    assert_eq!(
        center_id(&ghost),
        encode_region_id(2),
        "ids show the region behind the ghost"
    );
    assert_eq!(ghost.region_pixels(1), 0, "ghosts write no ids");

    let (o, h, g) = (
        center_pixel(&opaque),
        center_pixel(&hidden),
        center_pixel(&ghost),
    );
    eprintln!("centre: opaque {o:?}, hidden {h:?}, ghost {g:?}");
    assert!(
        image_difference(&g, &o, 10).1 == 1,
        "ghost differs from opaque"
    );
    assert!(
        image_difference(&g, &h, 10).1 == 1,
        "ghost still contributes its colour"
    );
    // Red front box over blue back box: the ghost pixel lies between the two.
    assert!(g[0] > h[0] && g[0] < o[0], "red between: {g:?}");
    assert!(g[2] < h[2] && g[2] > o[2], "blue between: {g:?}");
    check_golden(&ghost, "ghost_front");
    assert_validation_clean(&renderer);
}

/// Three overlapping translucent layers over an opaque back wall.
fn layered_scene(reversed: bool) -> resect::render::Scene {
    let mut scene = front_and_back();
    let mut organ = cuboid([-1.0, -1.0, -1.0], [1.0, 1.0, 0.0], 2);
    organ.append(&sphere([-0.25, 0.0, 0.5], 0.45, 1));
    organ.append(&cuboid([-0.1, -0.5, 0.2], [0.7, 0.4, 0.9], 3));
    organ.append(&sphere([0.2, 0.1, 1.0], 0.3, 4));
    if reversed {
        let triangles: Vec<[u32; 3]> = organ
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        organ.indices = triangles.into_iter().rev().flatten().collect();
        organ.tri_region.reverse();
    }
    scene.organ = organ;
    scene.styles = vec![
        style(1, RED, DrawMode::Ghost { alpha: 0.5 }),
        style(2, BLUE, DrawMode::Opaque),
        style(3, GREEN, DrawMode::Ghost { alpha: 0.35 }),
        style(4, [0.9, 0.9, 0.2, 1.0], DrawMode::Ghost { alpha: 0.6 }),
    ];
    scene
}

#[test]
fn transparency_does_not_depend_on_draw_order() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let forward = renderer
        .render_offscreen(&layered_scene(false), W, H)
        .unwrap();
    let backward = renderer
        .render_offscreen(&layered_scene(true), W, H)
        .unwrap();
    let (max, over) = image_difference(&forward.rgba, &backward.rgba, 2);
    eprintln!("reversed draw order: max channel difference {max}, {over} pixels above 2");
    assert_eq!(over, 0, "max difference {max}");
    assert_eq!(forward.ids, backward.ids);
    check_golden(&forward, "oit_layers");
    assert_validation_clean(&renderer);
}

#[test]
fn extras_are_drawn_in_their_colour() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let mut scene = front_and_back();
    scene.styles[0].mode = DrawMode::Hidden;
    let before = renderer.render_offscreen(&scene, W, H).unwrap();
    scene.extra.push((sphere([0.0, 0.0, 0.8], 0.3, 0), GREEN));
    let after = renderer.render_offscreen(&scene, W, H).unwrap();
    assert_eq!(center_id(&after), resect::render::ID_EXTRA);
    let c = center_pixel(&after);
    assert!(
        c[1] > c[0] && c[1] > c[2],
        "green tumour at the centre: {c:?}"
    );
    assert!(after.region_pixels(2) < before.region_pixels(2));
    assert_validation_clean(&renderer);
}

#[test]
fn frame_png_round_trips() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let frame = renderer.render_offscreen(&side_by_side(), 64, 48).unwrap();
    let path = std::env::temp_dir().join(format!("resect-render-{}.png", std::process::id()));
    frame.save_png(&path).unwrap();
    let (w, h, rgba) = resect::render::load_png_rgba(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!((w, h), (64, 48));
    assert_eq!(rgba, frame.rgba);
    assert_validation_clean(&renderer);
}

#[test]
fn xray_meshes_show_through_opaque_surfaces_and_take_their_ids() {
    let Some(mut renderer) = renderer() else {
        return;
    };
    let mut scene = front_and_back();
    scene.styles[0].mode = DrawMode::Hidden;
    let plain = renderer.render_offscreen(&scene, W, H).unwrap();
    let tool = [0.2, 0.85, 0.3, 0.5];
    let inside = sphere([0.0, 0.0, -0.5], 0.3, 0);
    // As a ghosted extra, the sphere inside the opaque box is not seen at all.
    let mut ghosted = scene.clone();
    ghosted.extra.push((inside.clone(), tool));
    let ghosted = renderer.render_offscreen(&ghosted, W, H).unwrap();
    assert_eq!(image_difference(&ghosted.rgba, &plain.rgba, 1).1, 0);
    assert_eq!(ghosted.ids, plain.ids);
    // As an x-ray it is: its id wherever it covers, its colour blended over the box.
    let mut xray = scene.clone();
    xray.xray.push((inside, tool));
    let xray = renderer.render_offscreen(&xray, W, H).unwrap();
    assert_eq!(center_id(&xray), ID_XRAY);
    let covered = xray.ids.iter().filter(|&&id| id == ID_XRAY).count();
    assert!(covered > 100, "{:?}", xray.id_histogram());
    for (a, b) in xray.ids.iter().zip(&plain.ids) {
        assert!(a == b || *a == ID_XRAY, "x-ray changed id {b} to {a}");
    }
    let (p, x) = (center_pixel(&plain), center_pixel(&xray));
    let tint = |c: [u8; 4]| c[1] as i32 - c[2] as i32;
    assert!(tint(x) > tint(p) + 10, "tinted green: {x:?} over {p:?}");
    // In front of everything it is exactly a ghosted extra; hidden, it is fainter.
    let before = sphere([0.0, 0.0, 0.6], 0.3, 0);
    let mut front_ghost = scene.clone();
    front_ghost.extra.push((before.clone(), tool));
    let front_ghost = renderer.render_offscreen(&front_ghost, W, H).unwrap();
    let mut front_xray = scene.clone();
    front_xray.xray.push((before, tool));
    let front_xray = renderer.render_offscreen(&front_xray, W, H).unwrap();
    assert_eq!(
        image_difference(&front_xray.rgba, &front_ghost.rgba, 1).1,
        0
    );
    let front = center_pixel(&front_xray);
    assert!(
        tint(front) - tint(p) > tint(x) - tint(p),
        "hidden part fainter: front {front:?}, hidden {x:?}"
    );
    assert_validation_clean(&renderer);
}
