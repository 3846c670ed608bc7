//! Desktop window mode on Wayland: a headless Weston compositor, no X display. Frames
//! present through `VK_KHR_wayland_surface`, the swapchain follows a resize (which
//! Wayland may apply without a `Resized` event), the loop keeps running after the
//! window is minimised, and the validation layer stays quiet.
//!
//! Needs `weston` (Debian package weston). Without it the test is skipped, unless
//! `RESECT_REQUIRE_GPU=1`. Weston's headless backend shows nothing, so there is no
//! screenshot here; `render_window` compares the X11 window with offscreen frames.

mod support;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use resect::render::{run_window, FrameInfo, Scene, SceneProvider};

struct Weston {
    server: Option<support::Server>,
    runtime_dir: PathBuf,
}

impl Drop for Weston {
    fn drop(&mut self) {
        drop(self.server.take()); // the compositor goes before its socket's folder
        let _ = std::fs::remove_dir_all(&self.runtime_dir);
    }
}

/// Starts headless Weston on its own socket in a fresh runtime directory.
fn start_weston() -> Option<(Weston, String)> {
    let require = std::env::var("RESECT_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let runtime_dir = std::env::temp_dir().join(format!("resect-wayland-{}", std::process::id()));
    std::fs::create_dir_all(&runtime_dir).expect("runtime dir");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&runtime_dir, std::fs::Permissions::from_mode(0o700))
        .expect("runtime dir permissions");
    let socket = "resect-test".to_owned();
    let child = Command::new("weston")
        .args([
            "--backend=headless-backend.so",
            "--no-config",
            "--idle-time=0",
            "--width=800",
            "--height=600",
        ])
        .arg(format!("--socket={socket}"))
        .env("XDG_RUNTIME_DIR", &runtime_dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn();
    let child = match child {
        Ok(c) => c,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&runtime_dir);
            assert!(
                !require,
                "RESECT_REQUIRE_GPU=1 but weston cannot start: {e} (install weston)"
            );
            eprintln!("SKIPPED: cannot start weston ({e}); install weston");
            return None;
        }
    };
    let weston = Weston {
        server: Some(support::Server(child)),
        runtime_dir: runtime_dir.clone(),
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    while !runtime_dir.join(&socket).exists() {
        assert!(Instant::now() < deadline, "weston did not open its socket");
        std::thread::sleep(Duration::from_millis(50));
    }
    Some((weston, socket))
}

struct Provider {
    scene: Scene,
    sizes: Vec<(u32, u32)>,
}

impl SceneProvider for Provider {
    fn next_frame(&mut self, info: &FrameInfo<'_>) -> Option<&Scene> {
        self.sizes.push((info.width, info.height));
        match info.index {
            20 => support::request_size(info.window, 400, 300),
            // Weston hides a minimised window and sends it no frame callbacks; the loop
            // must keep running (xdg-shell has no request to restore it).
            40 => info.window.set_minimized(true),
            _ => {}
        }
        (info.index < 80).then_some(&self.scene)
    }
}

#[test]
fn window_presents_on_wayland_and_survives_resize() {
    let Some(renderer) = support::renderer() else {
        return;
    };
    drop(renderer);
    let Some((weston, socket)) = start_weston() else {
        return;
    };
    // winit chooses Wayland from the environment; this is the only test in its binary.
    std::env::remove_var("DISPLAY");
    std::env::set_var("XDG_RUNTIME_DIR", &weston.runtime_dir);
    std::env::set_var("WAYLAND_DISPLAY", &socket);
    let mut provider = Provider {
        scene: support::side_by_side(),
        sizes: Vec::new(),
    };
    let stats = run_window(support::test_window("resect wayland test"), &mut provider)
        .unwrap_or_else(|e| panic!("window mode on Wayland: {e}"));
    assert_eq!(stats.platform, "wayland");
    support::assert_window_run(&stats, 80, (400, 300));
    assert_eq!(provider.sizes.first(), Some(&(320, 240)));
}
