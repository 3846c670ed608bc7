//! Desktop window mode under Xvfb: frames present, the swapchain survives a resize and
//! a minimise/restore request, a screenshot of the X display shows the scene, and the
//! validation layer stays quiet.
//!
//! Xvfb has no window manager, so `set_minimized(true)` is only a request nobody
//! grants: the window keeps its size and keeps presenting. The zero-extent path itself
//! is covered by the unit test of `frame_action_inner` in `src/render/window.rs`.
//!
//! Needs `Xvfb`, `xwd` and `convert` (Debian: xvfb x11-apps imagemagick). Without them
//! the test is skipped, unless `RESECT_REQUIRE_GPU=1`.

mod support;
#[path = "support/xvfb.rs"]
mod xvfb;

use std::path::PathBuf;
use std::process::Command;

use resect::render::{run_window, screenshot_x11, FrameInfo, Scene, SceneProvider};

struct Provider {
    scene: Scene,
    /// Scene of the current frame while meshes are being swapped.
    swapped: Scene,
    display: String,
    shot: PathBuf,
    sizes: Vec<(u64, u32, u32)>,
    shot_taken_at: Option<(u32, u32)>,
    /// Redraws skipped while minimised (only with a window manager).
    skipped: u32,
}

impl SceneProvider for Provider {
    fn next_frame(&mut self, info: &FrameInfo<'_>) -> Option<&Scene> {
        self.sizes.push((info.index, info.width, info.height));
        match info.index {
            // Resize once the first frames are out; the swapchain must follow.
            20 => support::request_size(info.window, 400, 300),
            // Minimise, then restore (here or, with a window manager, from skipped_frame).
            125 => info.window.set_minimized(true),
            130 => info.window.set_minimized(false),
            // Screenshot while the window still presents (there is no compositor).
            150 if self.shot_taken_at.is_none() => {
                screenshot_x11(&self.display, &self.shot).expect("screenshot");
                self.shot_taken_at = Some((info.width, info.height));
            }
            _ => {}
        }
        if (40..120).contains(&info.index) {
            // A new organ mesh every frame while the previous frame is still in flight:
            // the old buffers must outlive it (sync validation would report otherwise).
            let shift = info.index as f32 * 1e-3;
            let mut organ = support::cuboid([-1.1, -0.6, -0.5], [-0.1 + shift, 0.6, 0.5], 1);
            organ.append(&support::cuboid(
                [0.1, -0.6, -0.5],
                [1.1, 0.6 + shift, 0.5],
                2,
            ));
            self.swapped.organ = organ;
            return Some(&self.swapped);
        }
        (info.index < 160).then_some(&self.scene)
    }

    fn skipped_frame(&mut self, window: &resect::render::winit::window::Window) {
        self.skipped += 1;
        if self.skipped == 3 {
            window.set_minimized(false);
        }
    }
}

#[test]
fn window_presents_survives_resize_and_shows_the_scene() {
    let Some(renderer) = support::renderer() else {
        return;
    };
    drop(renderer);
    let Some(xvfb) = xvfb::start_xvfb() else {
        return;
    };
    // winit reads the display from the environment; this is the only test in its binary.
    std::env::set_var("DISPLAY", &xvfb.display);
    let shot = std::env::temp_dir().join(format!("resect-window-{}.png", std::process::id()));
    let mut provider = Provider {
        scene: support::side_by_side(),
        swapped: support::side_by_side(),
        display: xvfb.display.clone(),
        shot: shot.clone(),
        sizes: Vec::new(),
        shot_taken_at: None,
        skipped: 0,
    };
    let stats = run_window(support::test_window("resect test"), &mut provider)
        .unwrap_or_else(|e| panic!("window mode on {}: {e}", xvfb.display));
    assert_eq!(stats.platform, "xlib");
    support::assert_window_run(&stats, 160, (400, 300));
    assert_eq!(stats.skipped, u64::from(provider.skipped));
    assert!(provider
        .sizes
        .first()
        .is_some_and(|s| (s.1, s.2) == (320, 240)));

    // The window sits at (0, 0) (no window manager). Compare with the offscreen image.
    let (w, h) = provider.shot_taken_at.expect("screenshot taken");
    let (sw, _sh, screen) = resect::render::load_png_rgba(&shot)
        .or_else(|_| {
            // ImageMagick may write RGB; convert it to RGBA for the loader.
            let rgba = shot.with_extension("rgba.png");
            Command::new("convert")
                .arg(&shot)
                .arg(format!("PNG32:{}", rgba.display()))
                .status()
                .expect("convert runs");
            resect::render::load_png_rgba(&rgba)
        })
        .expect("screenshot is readable");
    let Some(mut renderer) = support::renderer() else {
        return;
    };
    let expected = renderer.render_offscreen(&provider.scene, w, h).unwrap();
    let mut differing = 0;
    for y in 0..h {
        for x in 0..w {
            let i = ((y * sw + x) * 4) as usize;
            let got = &screen[i..i + 3];
            let want = &expected.pixel(x, y)[..3];
            if got.iter().zip(want).any(|(a, b)| a.abs_diff(*b) > 2) {
                differing += 1;
            }
        }
    }
    eprintln!(
        "screenshot {shot:?}: {differing} of {} window pixels differ from offscreen",
        w * h
    );
    assert!(
        differing < (w * h / 100) as usize,
        "window shows the offscreen image"
    );
    std::fs::remove_file(&shot).ok();
}
