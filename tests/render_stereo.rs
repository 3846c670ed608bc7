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
    let stereo = renderer
        .render_stereo_offscreen(&scene, views, W, H)
        .unwrap();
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
